//! Objects come to rest, and at a rest: a shallow cone parry merges into one face, and a
//! balance on a corner.

use graspsim::physics::{SettleReport, World};
use graspsim::scene::{MeshCache, Suite};
use rapier3d::math::Vector;

fn settle(toml: &str, scene: usize) -> (World, SettleReport) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("suite.toml");
    std::fs::write(&path, toml).unwrap();
    let suite = Suite::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut world = World::build(&suite, &suite.scenes[scene], &MeshCache::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let report = world.settle(&suite.spec.physics);
    (world, report)
}

/// A 4 cm lens whose underside is a cone 0.6 mm deep with its tip off the middle: the cone's
/// triangles differ by under 1.5°, so parry makes them one face under one triangle's normal,
/// whose rim hovers over the tip.
fn lens_points() -> String {
    let mut pts = vec![[0.004, -0.003, -0.0006]];
    for i in 0..24 {
        let a = i as f32 / 24.0 * std::f32::consts::TAU;
        for (r, z) in [(0.02, 0.0), (0.016, 0.008), (0.008, 0.014)] {
            pts.push([r * a.cos(), r * a.sin(), z]);
        }
    }
    pts.push([0.0, 0.0, 0.017]);
    let list: Vec<String> = pts
        .iter()
        .map(|p| format!("[{}, {}, {}]", p[0], p[1], p[2]))
        .collect();
    format!("[{}]", list.join(", "))
}

#[test]
fn a_lens_on_a_shallow_cone_comes_to_rest_in_every_placement() {
    // Dropped level at five headings and tilted 4° two ways: each once rocked on the tip for the
    // full settle (the face's clipped rim held no load).
    let placements = [
        "yaw_deg = 0.0",
        "yaw_deg = 50.0",
        "yaw_deg = 130.0",
        "yaw_deg = 200.0",
        "yaw_deg = 290.0",
        "roll_deg = 4.0",
        "pitch_deg = -4.0",
    ];
    let mut toml = String::from("name = \"lens\"\n");
    for (k, p) in placements.iter().enumerate() {
        toml += &format!(
            "[[scenes]]\nname = \"lens-{k}\"\n[[scenes.objects]]\nshape = \"hull\"\n\
             points_m = {}\nmass_kg = 0.05\n{p}\n",
            lens_points()
        );
    }
    for (k, p) in placements.iter().enumerate() {
        let (world, r) = settle(&toml, k);
        assert!(r.at_rest && r.fell_off.is_empty(), "placed {p}: {r:?}");
        // On the tip and the rim, not balanced on the tip alone: tilted by the cone's slope
        // (0.6 mm over 20–24 mm, about 1.6°), so the underside is within 2° of level.
        let up = world.object_pose(0).rotation * Vector::Z;
        assert!(up.z > 2f32.to_radians().cos(), "placed {p}: up {up:?}");
        assert!(
            up.z < 0.5f32.to_radians().cos(),
            "placed {p}: level on the tip, {up:?}"
        );
    }
}

#[test]
fn a_cube_dropped_on_its_corner_is_tipped_off_it_onto_a_face() {
    // Corner down, centre of mass exactly above it (rotated 45° about x, then 35.26° about y):
    // still by every velocity test, and no real cube stays there.
    let toml = "name = \"corner\"\n[[scenes]]\nname = \"c\"\n[[scenes.objects]]\n\
                shape = \"box\"\nsize_m = [0.04, 0.04, 0.04]\nroll_deg = 45.0\n\
                pitch_deg = 35.264389\n";
    let (world, r) = settle(toml, 0);
    assert!(r.at_rest, "{r:?}");
    assert_eq!(r.tipped, vec![world.objects[0].name.clone()], "{r:?}");
    let pose = world.object_pose(0);
    // On a face: one of the cube's axes vertical, its centre 2 cm up.
    let vertical = [Vector::X, Vector::Y, Vector::Z]
        .map(|a| (pose.rotation * a).z.abs())
        .into_iter()
        .fold(0.0, f32::max);
    assert!(vertical > 0.999, "not on a face: {pose:?}");
    assert!((pose.translation.z - 0.02).abs() < 0.0005, "{pose:?}");
}

#[test]
fn a_pear_made_of_vhacd_hulls_comes_to_rest_in_every_placement() {
    // The bundled pear mesh, decomposed into convex parts: upright at three headings, lying on
    // its side at two, and dropped leaning 60°.
    let placements = [
        "yaw_deg = 0.0",
        "yaw_deg = 120.0",
        "yaw_deg = 240.0",
        "roll_deg = 90.0",
        "roll_deg = 90.0\nyaw_deg = 75.0",
        "pitch_deg = 60.0\nz_m = 0.06",
    ];
    let pear = format!("{}/scenes/objects/pear.obj", env!("CARGO_MANIFEST_DIR"));
    let mut toml = String::from("name = \"pear\"\n");
    for (k, p) in placements.iter().enumerate() {
        toml += &format!(
            "[[scenes]]\nname = \"pear-{k}\"\n[[scenes.objects]]\nshape = \"mesh\"\n\
             path = \"{pear}\"\ncollision = \"vhacd\"\n{p}\n"
        );
    }
    for (k, p) in placements.iter().enumerate() {
        let (_, r) = settle(&toml, k);
        assert!(r.at_rest && r.fell_off.is_empty(), "placed {p}: {r:?}");
    }
}

#[test]
fn a_bent_object_of_six_convex_parts_comes_to_rest_in_every_placement() {
    // A banana-like object of our own (tests/fixtures/bent_parts.obj): 18 cm along a bent axis,
    // six convex parts, 92 vertices, 66 g. A scanned banana decomposed by VHACD was still
    // moving at the settle limit in all of three placements.
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bent_parts.obj");
    let placements = [
        "yaw_deg = 0.0",
        "yaw_deg = 70.0",
        "yaw_deg = 160.0",
        "roll_deg = 90.0",
        "roll_deg = -90.0\nyaw_deg = 30.0",
        "roll_deg = 180.0",
    ];
    let mut toml = String::from("name = \"bent\"\n");
    for (k, p) in placements.iter().enumerate() {
        toml += &format!(
            "[[scenes]]\nname = \"bent-{k}\"\n[[scenes.objects]]\nshape = \"mesh\"\n\
             path = {:?}\ncollision = \"parts\"\nmass_kg = 0.066\nfriction = 0.5\n{p}\n",
            fixture.display().to_string()
        );
    }
    for (k, p) in placements.iter().enumerate() {
        let (_, r) = settle(&toml, k);
        assert!(r.at_rest && r.fell_off.is_empty(), "placed {p}: {r:?}");
    }
}
