//! The scene and render stages together: camera mapping, depth, mesh and URDF objects,
//! determinism.

use std::path::Path;

mod common;

use graspsim::physics::World;
use graspsim::render::{self, Camera, CameraFile, Frame};
use graspsim::scene::{MeshCache, Suite};

fn suite_from(dir: &Path, toml: &str) -> Suite {
    let path = dir.join("suite.toml");
    std::fs::write(&path, toml).unwrap();
    Suite::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn settle_and_render(suite: &Suite, scene: usize, cache: &MeshCache) -> (World, Frame) {
    let mut world =
        World::build(suite, &suite.scenes[scene], cache).unwrap_or_else(|e| panic!("{e}"));
    let report = world.settle(&suite.spec.physics);
    assert!(report.at_rest, "scene did not settle: {report:?}");
    assert!(report.fell_off.is_empty(), "{report:?}");
    world.update_queries();
    let frame = render::render(
        &world,
        &Camera::from(&suite.spec.camera),
        &suite.spec.render,
        suite.spec.camera.noise.as_ref(),
        7,
    );
    (world, frame)
}

fn centroid(frame: &Frame, id: u32) -> Option<[f32; 2]> {
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for v in 0..frame.camera.height_px {
        for u in 0..frame.camera.width_px {
            if frame.mask_at(u, v) == id {
                su += u as f32;
                sv += v as f32;
                n += 1.0;
            }
        }
    }
    (n > 0.0).then(|| [su / n, sv / n])
}

// A non-square image, off-centre camera and non-unit scale, so a swapped axis, a flipped sign or
// a half-pixel error cannot hide.
const MARKERS: &str = r#"
name = "markers"
[camera]
width_px = 200
height_px = 150
m_per_px = 0.0015
center_m = [0.01, -0.02]
height_m = 0.5
[[scenes]]
name = "markers"
[[scenes.objects]]
shape = "box"
size_m = [0.006, 0.006, 0.006]
x_m = 0.07
y_m = 0.0295
[[scenes.objects]]
shape = "box"
size_m = [0.006, 0.006, 0.006]
x_m = -0.0995
y_m = 0.01
[[scenes.objects]]
shape = "box"
size_m = [0.006, 0.006, 0.006]
x_m = -0.0005
y_m = -0.0905
[[scenes.objects]]
shape = "box"
size_m = [0.006, 0.006, 0.037]
x_m = 0.1203
y_m = 0.071
"#;

#[test]
fn markers_appear_where_camera_json_predicts_and_depth_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let suite = suite_from(dir.path(), MARKERS);
    let (world, frame) = settle_and_render(&suite, 0, &MeshCache::default());
    frame.write_dir(&dir.path().join("out")).unwrap();
    let file: CameraFile =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/camera.json")).unwrap())
            .unwrap();
    for (i, o) in world.objects.iter().enumerate() {
        let t = world.physics.bodies[o.body].translation();
        let [pu, pv] = file.camera.world_to_pixel(t.x, t.y);
        let [cu, cv] =
            centroid(&frame, o.mask_id).unwrap_or_else(|| panic!("marker {i} not in the image"));
        // Markers 0-2 sit on pixel boundaries, so their 4-pixel blobs are centred exactly; marker 3
        // sits off the grid, where a blob's centroid can be half a pixel away.
        let tol = if i < 3 { 0.05 } else { 0.55 };
        assert!(
            (pu - cu).abs() < tol && (pv - cv).abs() < tol,
            "marker {i}: predicted ({pu}, {pv}), seen ({cu}, {cv})"
        );
        // The inverse mapping lands back on the marker.
        let [x, y] = file.camera.pixel_to_world(cu, cv);
        let tol_m = tol * file.camera.m_per_px + 1e-5;
        assert!((x - t.x).abs() < tol_m && (y - t.y).abs() < tol_m);
    }
    // The tall marker's top is 37 mm above the table.
    let [u, v] = file
        .camera
        .world_to_pixel(0.1203, 0.071)
        .map(|c| c.round() as u32);
    let d = frame.height_at(u, v);
    assert!((d - 0.037).abs() < 0.001, "height {d}");
    assert!(
        frame.height_at(2, 2).abs() < 1e-6,
        "the table is at height 0"
    );
    // Depth is the distance from the camera, as a depth camera reports it.
    let depth = frame.depth_at(u, v);
    assert!(
        (depth - (file.camera.height_m - 0.037)).abs() < 0.001,
        "depth {depth}"
    );
    // The 16-bit depth PNG keeps it to its 0.1 mm step.
    let (w, h, back) =
        graspsim::image_io::read_depth_png(&dir.path().join("out/depth.png")).unwrap();
    assert_eq!((w, h), (200, 150));
    assert!((back[frame.index(u, v)] - depth).abs() <= 0.00005 + 1e-6);
}

fn write_l_shape_obj(path: &Path) {
    // An L of two 3 × 1 × 2 cm blocks (non-convex), as a closed mesh, in centimetres.
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for (ox, oy, sx, sy) in [(0.0, 0.0, 3.0, 1.0), (0.0, 1.0, 1.0, 2.0)] {
        let b = verts.len();
        for k in 0..8 {
            verts.push([
                ox + sx * (k & 1) as f32,
                oy + sy * ((k >> 1) & 1) as f32,
                2.0 * ((k >> 2) & 1) as f32,
            ]);
        }
        for f in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            faces.push([b + f[0], b + f[1], b + f[2]]);
            faces.push([b + f[0], b + f[2], b + f[3]]);
        }
    }
    let mut s = String::from("# L shape\n");
    for v in &verts {
        s.push_str(&format!("v {} {} {}\n", v[0] - 1.5, v[1] - 1.5, v[2] - 1.0));
    }
    for f in &faces {
        s.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    std::fs::write(path, s).unwrap();
}

fn write_box_stl(path: &Path, half: f32) {
    let c = |x: f32, y: f32, z: f32| stl_io::Vector::new([x * half, y * half, z * half]);
    let quads = [
        [
            (-1., -1., -1.),
            (-1., 1., -1.),
            (1., 1., -1.),
            (1., -1., -1.),
        ],
        [(-1., -1., 1.), (1., -1., 1.), (1., 1., 1.), (-1., 1., 1.)],
        [
            (-1., -1., -1.),
            (1., -1., -1.),
            (1., -1., 1.),
            (-1., -1., 1.),
        ],
        [(-1., 1., -1.), (-1., 1., 1.), (1., 1., 1.), (1., 1., -1.)],
        [
            (-1., -1., -1.),
            (-1., -1., 1.),
            (-1., 1., 1.),
            (-1., 1., -1.),
        ],
        [(1., -1., -1.), (1., 1., -1.), (1., 1., 1.), (1., -1., 1.)],
    ];
    let mut tris = Vec::new();
    for q in quads {
        let p: Vec<_> = q.iter().map(|&(x, y, z)| c(x, y, z)).collect();
        for t in [[0, 1, 2], [0, 2, 3]] {
            tris.push(stl_io::Triangle {
                normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                vertices: [p[t[0]], p[t[1]], p[t[2]]],
            });
        }
    }
    let mut f = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
}

#[test]
fn obj_stl_and_urdf_objects_load_settle_and_render() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("objects/meshes")).unwrap();
    write_l_shape_obj(&dir.path().join("objects/l.obj"));
    write_box_stl(&dir.path().join("objects/meshes/cube.stl"), 0.015);
    std::fs::write(
        dir.path().join("objects/thing.urdf"),
        r#"<?xml version="1.0"?>
<robot name="thing">
  <material name="teal"><color rgba="0.1 0.6 0.6 1"/></material>
  <link name="body">
    <inertial><mass value="0.2"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/cube.stl"/></geometry><material name="teal"/></visual>
    <collision><geometry><mesh filename="meshes/cube.stl" scale="1 1 1"/></geometry></collision>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.01 0.01"/></geometry></collision>
  </link>
</robot>"#,
    )
    .unwrap();
    let suite = suite_from(
        dir.path(),
        r#"
name = "files"
[[scenes]]
name = "files"
[[scenes.objects]]
shape = "mesh"
path = "objects/l.obj"
scale = 0.01
x_m = -0.05
[[scenes.objects]]
shape = "mesh"
path = "objects/meshes/cube.stl"
collision = "hull"
x_m = 0.05
y_m = 0.05
[[scenes.objects]]
shape = "urdf"
path = "objects/thing.urdf"
x_m = 0.04
y_m = -0.05
"#,
    );
    let cache = MeshCache {
        dir: Some(dir.path().join("cache")),
    };
    let (world, frame) = settle_and_render(&suite, 0, &cache);
    for o in &world.objects {
        let c = centroid(&frame, o.mask_id);
        assert!(c.is_some(), "{} not rendered", o.name);
    }
    // The URDF's mass and colour were used.
    assert!(
        (world.objects[2].mass_kg - 0.2).abs() < 1e-4,
        "{}",
        world.objects[2].mass_kg
    );
    assert_eq!(world.objects[2].color, [0.1, 0.6, 0.6]);
    // The L rests on its 2 cm side: its top is 2 cm up, and its notch shows the table.
    let [u, v] = frame
        .camera
        .world_to_pixel(-0.05 + 0.005, 0.005)
        .map(|c| c.round() as u32);
    assert_eq!(
        frame.mask_at(u, v),
        0,
        "the L's concave corner must be empty"
    );
    let t = world.physics.bodies[world.objects[0].body].translation();
    let [u, v] = frame
        .camera
        .world_to_pixel(t.x - 0.01, t.y - 0.01)
        .map(|c| c.round() as u32);
    assert!(
        (frame.height_at(u, v) - 0.02).abs() < 0.001,
        "L top at {}",
        frame.height_at(u, v)
    );
    // The decomposition was cached on disk.
    let cached = std::fs::read_dir(dir.path().join("cache/vhacd"))
        .unwrap()
        .count();
    assert!(cached >= 2, "{cached} cache files");
}

const BOXES: &str = r#"
name = "det"
seed = 3
[render]
randomize = true
[[scenes]]
name = "pile"
[[scenes.generate]]
family = "boxes"
count = 3
[[scenes.generate]]
family = "cylinders"
count = 2
"#;

fn run_once(suite: &Suite, threads: usize, seed: u64) -> (Vec<u8>, Vec<[f32; 3]>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut world = World::build(suite, &suite.scenes[0], &MeshCache::default()).unwrap();
        world.settle(&suite.spec.physics);
        world.update_queries();
        let frame = render::render(
            &world,
            &Camera::from(&suite.spec.camera),
            &suite.spec.render,
            suite.spec.camera.noise.as_ref(),
            seed,
        );
        let poses = world.object_poses().iter().map(|p| p.position_m).collect();
        (frame.rgb.into_raw(), poses)
    })
}

#[test]
fn settling_and_rendering_are_bit_identical_across_runs_and_threads() {
    let dir = tempfile::tempdir().unwrap();
    let suite = suite_from(dir.path(), BOXES);
    let a = run_once(&suite, 1, 11);
    let b = run_once(&suite, 2, 11);
    assert_eq!(a.1, b.1);
    assert!(a.0 == b.0, "images differ");
    // Domain randomisation follows the seed.
    let c = run_once(&suite, 2, 12);
    assert!(
        a.0 != c.0,
        "a different seed must change the randomised image"
    );
}

#[test]
fn the_same_suite_text_generates_the_same_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let a = suite_from(dir.path(), BOXES);
    let b = suite_from(dir.path(), &BOXES.replace("seed = 3", "seed = 4"));
    let again = suite_from(dir.path(), BOXES);
    assert_eq!(a.scenes[0].objects, again.scenes[0].objects);
    assert_ne!(a.scenes[0].objects, b.scenes[0].objects);
}

#[test]
fn every_family_settles_on_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let mut toml = String::from("name = \"families\"\nseed = 5\n");
    for (f, _) in graspsim::scene::family::FAMILIES {
        toml.push_str(&format!(
            "[[scenes]]\nname = \"{f}\"\n[[scenes.generate]]\nfamily = \"{f}\"\ncount = 2\n"
        ));
    }
    let suite = suite_from(dir.path(), &toml);
    for (i, scene) in suite.scenes.iter().enumerate() {
        let mut world = World::build(&suite, scene, &MeshCache::default()).unwrap();
        let r = world.settle(&suite.spec.physics);
        assert!(
            r.at_rest && r.fell_off.is_empty() && r.unstable.is_empty(),
            "family {}: {r:?}",
            scene.name
        );
        assert_eq!(world.objects.len(), 2, "scene {i}");
    }
}

#[test]
fn an_object_dropped_off_the_table_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let suite = suite_from(
        dir.path(),
        "name = \"off\"\n[[scenes]]\nname = \"off\"\n[[scenes.objects]]\nshape = \"sphere\"\nradius_m = 0.02\nx_m = 0.5\n",
    );
    let mut world = World::build(&suite, &suite.scenes[0], &MeshCache::default()).unwrap();
    let r = world.settle(&suite.spec.physics);
    assert_eq!(r.fell_off, vec!["object-0".to_string()]);
}

/// An L standing on end: a 2 × 2 × 10 cm post, its link frame at the bottom face, and a 6 cm arm
/// along +x at its top; the URDF's inertial origin at `com`.
fn ell_urdf(dir: &Path, name: &str, com: [f32; 3]) -> String {
    let [x, y, z] = com;
    std::fs::write(
        dir.join(format!("{name}.urdf")),
        format!(
            r#"<?xml version="1.0"?>
<robot name="ell"><link name="ell">
  <inertial><origin xyz="{x} {y} {z}"/><mass value="0.2"/>
    <inertia ixx="2e-4" iyy="1.9e-4" izz="5e-5" ixy="0" ixz="0" iyz="0"/></inertial>
  <collision><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision>
  <collision><origin xyz="0.04 0 0.09"/><geometry><box size="0.06 0.02 0.02"/></geometry></collision>
</link></robot>"#
        ),
    )
    .unwrap();
    format!(
        "\n[[scenes]]\nname = \"{name}\"\n[[scenes.objects]]\nshape = \"urdf\"\npath = \"{name}.urdf\"\n"
    )
}

#[test]
fn a_urdf_inertial_origin_moves_the_settled_pose_as_pybullet_says() {
    // PyBullet 3.2 on the same files (loadURDF with URDF_USE_INERTIA_FROM_FILE, 240 Hz, friction
    // 0.8, 4 s): with the centre of mass where the shape puts it (15 mm out, beyond the post's
    // 1 cm half-width) the L topples onto its arm's end, its post's axis at (0.80, 0, 0.60); with
    // it low in the post (a heavy base) or at the link origin (no <origin>), it stands.
    let dir = tempfile::tempdir().unwrap();
    let coms = [[0.015, 0.0, 0.066], [0.004, 0.0, 0.04], [0.0; 3]];
    let mut toml = String::from("name = \"ells\"\n");
    for (name, com) in ["shape-centre", "heavy-base", "no-origin"].iter().zip(coms) {
        toml += &ell_urdf(dir.path(), name, com);
    }
    let suite = suite_from(dir.path(), &toml);
    let cache = MeshCache::default();
    let mut axes = Vec::new();
    for (k, com) in coms.iter().enumerate() {
        let (world, _) = settle_and_render(&suite, k, &cache);
        let body = &world.physics.bodies[world.objects[0].body];
        let mp = body.mass_properties().local_mprops;
        assert!((mp.local_com - rapier3d::math::Vector::from(*com)).length() < 1e-6);
        // The tensor as written (the principal moments, whichever order the solver gives them).
        let mut moments = mp.principal_inertia().to_array();
        moments.sort_by(f32::total_cmp);
        for (got, want) in moments.iter().zip([5e-5, 1.9e-4, 2e-4]) {
            assert!((got / want - 1.0).abs() < 1e-3, "moments {moments:?}");
        }
        axes.push(world.object_pose(0).rotation * rapier3d::math::Vector::Z);
    }
    let fallen = axes[0];
    assert!(
        (fallen - rapier3d::math::Vector::new(0.8, 0.0, 0.6)).length() < 0.05,
        "the toppled post's axis is {fallen:?}"
    );
    for (k, up) in axes.iter().enumerate().skip(1) {
        assert!(up.z > 0.999, "L {k} fell: its post's axis is {up:?}");
    }
}

/// A 5 × 5 × 5 cm box URDF of 0.1 kg stating `inertia`.
fn box_urdf_stating(dir: &Path, name: &str, inertia: &str, size: [f32; 3], mass: f32) -> String {
    let [x, y, z] = size;
    std::fs::write(
        dir.join(format!("{name}.urdf")),
        format!(
            r#"<robot name="{name}"><link name="{name}">
  <inertial><mass value="{mass}"/><inertia {inertia} ixy="0" ixz="0" iyz="0"/></inertial>
  <collision><geometry><box size="{x} {y} {z}"/></geometry></collision>
</link></robot>"#
        ),
    )
    .unwrap();
    format!(
        "\n[[scenes]]\nname = \"{name}\"\n[[scenes.objects]]\nshape = \"urdf\"\npath = \"{name}.urdf\"\n"
    )
}

fn sorted_moments(world: &World) -> [f32; 3] {
    let body = &world.physics.bodies[world.objects[0].body];
    let mut m = body
        .mass_properties()
        .local_mprops
        .principal_inertia()
        .to_array();
    m.sort_by(f32::total_cmp);
    m
}

#[test]
fn a_tensor_no_rigid_body_has_takes_the_geometrys_moments_with_a_warning_unless_asked() {
    // PyBullet's random objects all state `ixx 1, iyy 1, izz 0`; PyBullet ignores a file's tensor
    // unless asked, and so does graspsim's default where the tensor is impossible.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let impossible = r#"ixx="1" iyy="1" izz="0""#;
    let mut toml = String::from("name = \"tensors\"\n");
    toml += &box_urdf_stating(d, "cube", impossible, [0.05; 3], 0.1);
    // The 0.8 mm plate graspsim simulated before the tensor check came in.
    toml += &box_urdf_stating(d, "plate", impossible, [0.016, 0.016, 0.0008], 0.002);
    let suite = suite_from(d, &toml);
    let cache = MeshCache::default();
    for k in 0..2 {
        let w = checked_warnings(&suite, k, &cache);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("principal moments must all be positive")
                && w[0].contains("geometry's moments")
                && w[0].contains("as_written"),
            "{w:?}"
        );
    }
    let (world, _) = settle_and_render(&suite, 0, &cache);
    // A 5 cm cube of 0.1 kg: m (a² + a²) / 12 on every axis, at the stated mass.
    let want = 0.1 * 2.0 * 0.05f32.powi(2) / 12.0;
    for m in sorted_moments(&world) {
        assert!((m / want - 1.0).abs() < 1e-3, "{m} against {want}");
    }
    assert!((world.objects[0].mass_kg - 0.1).abs() < 1e-6);
    let (plate, _) = settle_and_render(&suite, 1, &cache);
    let up = plate.object_pose(0).rotation * rapier3d::math::Vector::Z;
    assert!(up.z.abs() > 0.999, "the plate is not flat: {up:?}");
    // Asked for as written: refused as before, naming the file and the tensor.
    let as_written = suite_from(d, &toml.replacen("\n", "\ninertia = \"as_written\"\n", 1));
    let err = World::build(&as_written, &as_written.scenes[0], &cache)
        .err()
        .expect("as_written refuses the tensor")
        .to_string();
    assert!(
        err.contains("cube.urdf") && err.contains("principal moments must all be positive"),
        "{err}"
    );
    // `from_geometry` on the object says so: no warning, the same moments.
    let from_geometry = suite_from(
        d,
        &toml.replacen(
            "path = \"cube.urdf\"\n",
            "path = \"cube.urdf\"\ninertia = \"from_geometry\"\n",
            1,
        ),
    );
    assert!(checked_warnings(&from_geometry, 0, &cache).is_empty());
    let (world, _) = settle_and_render(&from_geometry, 0, &cache);
    assert!((sorted_moments(&world)[0] / want - 1.0).abs() < 1e-3);
}

#[test]
fn a_placeholder_tensor_is_flagged_and_kept_unless_the_suite_says_from_geometry() {
    // The same 1e-3 kg·m² on every axis whatever the object: a 66 g banana-sized box's own
    // moments are 1.8e-5 to 1.9e-4, so the statement is 5 to 57 times too large.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut toml = String::from("name = \"placeholder\"\n");
    let placeholder = r#"ixx="1e-3" iyy="1e-3" izz="1e-3""#;
    toml += &box_urdf_stating(d, "banana", placeholder, [0.18, 0.04, 0.04], 0.066);
    // A tensor close to the geometry's (the 5 cm cube's 4.2e-5) is not flagged.
    toml += &box_urdf_stating(
        d,
        "real",
        r#"ixx="4e-5" iyy="4.5e-5" izz="4e-5""#,
        [0.05; 3],
        0.1,
    );
    let suite = suite_from(d, &toml);
    let cache = MeshCache::default();
    let w = checked_warnings(&suite, 0, &cache);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("banana.urdf")
            && w[0].contains("placeholder")
            && w[0].contains("from_geometry"),
        "{w:?}"
    );
    assert!(checked_warnings(&suite, 1, &cache).is_empty());
    // Taken as written (it is a rigid body's) ...
    let (world, _) = settle_and_render(&suite, 0, &cache);
    for m in sorted_moments(&world) {
        assert!((m / 1e-3 - 1.0).abs() < 1e-3, "{m}");
    }
    // ... unless the suite says otherwise.
    let fixed = suite_from(
        d,
        &toml.replacen("\n", "\ninertia = \"from_geometry\"\n", 1),
    );
    assert!(checked_warnings(&fixed, 0, &cache).is_empty());
    let (world, _) = settle_and_render(&fixed, 0, &cache);
    let m = sorted_moments(&world);
    let smallest = 0.066 * 2.0 * 0.04f32.powi(2) / 12.0;
    assert!((m[0] / smallest - 1.0).abs() < 1e-3, "{m:?}");
    // `graspsim scenes` shows the flag; strict makes it an error.
    let path = d.join("suite.toml");
    std::fs::write(&path, &toml).unwrap();
    let out = common::graspsim(&["scenes", "suite.toml"], d);
    let listing = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && listing.contains("placeholder"),
        "{listing}"
    );
    let out = common::graspsim(&["scenes", "suite.toml", "--strict"], d);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn thin_parts_down_to_half_a_millimetre_settle_flat() {
    // (name, shape lines, thickness): a 16 × 16 × 0.8 mm plate, a card (dropped flat and, from
    // 3 cm, tilted 20°), a coin and a 0.5 mm washer.
    let parts = [
        (
            "plate",
            "shape = \"box\"\nsize_m = [0.016, 0.016, 0.0008]\nmass_kg = 0.0016",
            0.0008,
        ),
        (
            "card",
            "shape = \"box\"\nsize_m = [0.0856, 0.054, 0.0008]\nyaw_deg = 30.0",
            0.0008,
        ),
        (
            "tilted-card",
            "shape = \"box\"\nsize_m = [0.0856, 0.054, 0.0008]\nroll_deg = 20.0\nz_m = 0.03",
            0.0008,
        ),
        (
            "coin",
            "shape = \"cylinder\"\nradius_m = 0.0121\nheight_m = 0.00175\nmass_kg = 0.0057",
            0.00175,
        ),
        (
            "washer",
            "shape = \"cylinder\"\nradius_m = 0.008\nheight_m = 0.0005\nmass_kg = 0.0008",
            0.0005,
        ),
    ];
    let mut toml = String::from("name = \"thin\"\n");
    for (name, lines, _) in &parts {
        toml += &format!("[[scenes]]\nname = \"{name}\"\n[[scenes.objects]]\n{lines}\n");
    }
    let dir = tempfile::tempdir().unwrap();
    let suite = suite_from(dir.path(), &toml);
    let cache = MeshCache::default();
    for (k, (name, _, thickness)) in parts.iter().enumerate() {
        let (world, frame) = settle_and_render(&suite, k, &cache);
        let pose = world.object_pose(0);
        let up = pose.rotation * rapier3d::math::Vector::Z;
        assert!(up.z > 0.9995, "{name} is not flat: its normal is {up:?}");
        let z = world.physics.bodies[world.objects[0].body]
            .center_of_mass()
            .z;
        assert!(
            (z - thickness / 2.0).abs() < 0.0002,
            "{name}'s middle at {:.2} mm, not {:.2}",
            z * 1000.0,
            thickness * 500.0
        );
        // The camera sees it, at its height.
        let [u, v] = frame
            .camera
            .world_to_pixel(pose.translation.x, pose.translation.y)
            .map(|c| c.round() as u32);
        assert_eq!(frame.mask_at(u, v), world.objects[0].mask_id, "{name}");
        assert!((frame.height_at(u, v) - thickness).abs() < 0.0003, "{name}");
    }
    // Below half a millimetre: refused, saying the limit.
    let foil = "name = \"f\"\n[[scenes]]\nname = \"foil\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.02, 0.02, 0.0003]\n";
    let suite = suite_from(dir.path(), foil);
    let err = World::build(&suite, &suite.scenes[0], &cache)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("at least 0.5 mm"), "{err}");
}

/// A 6 × 6 × 2 cm box as an OBJ whose top face carries `top` (a material with a texture map
/// over the face, or one of several flat materials by group).
fn write_box_obj(dir: &Path, name: &str, top_halves: bool) {
    let (a, h) = (0.03f32, 0.01f32);
    let mut obj = format!("mtllib {name}.mtl\n");
    for (x, y, z) in [
        (-a, -a, -h),
        (a, -a, -h),
        (a, a, -h),
        (-a, a, -h),
        (-a, -a, h),
        (a, -a, h),
        (a, a, h),
        (-a, a, h),
        (0.0, -a, h),
        (0.0, a, h),
    ] {
        obj += &format!("v {x} {y} {z}\n");
    }
    obj += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n";
    // Sides and bottom in the first material, at one texture coordinate.
    obj += "usemtl first\n";
    for f in [
        [1, 3, 2],
        [1, 4, 3],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 4, 8],
        [3, 8, 7],
        [4, 1, 5],
        [4, 5, 8],
    ] {
        obj += &format!("f {}/5 {}/5 {}/5\n", f[0], f[1], f[2]);
    }
    if top_halves {
        // Two groups: the top's left half in the first material, its right half in the second.
        obj += "g left\nusemtl first\nf 5/5 9/5 10/5\nf 5/5 10/5 8/5\n";
        obj += "g right\nusemtl second\nf 9/5 6/5 7/5\nf 9/5 7/5 10/5\n";
    } else {
        obj += "f 5/1 6/2 7/3\nf 5/1 7/3 8/4\n";
    }
    std::fs::write(dir.join(format!("{name}.obj")), obj).unwrap();
    let mtl = if top_halves {
        "newmtl first\nKd 0.9 0.2 0.15\nnewmtl second\nKd 0.15 0.3 0.9\n".to_string()
    } else {
        format!("newmtl first\nKd 1 1 1\nmap_Kd {name}.png\n")
    };
    std::fs::write(dir.join(format!("{name}.mtl")), mtl).unwrap();
}

#[test]
fn textured_and_multi_material_objs_render_as_they_look() {
    let dir = tempfile::tempdir().unwrap();
    // A checkerboard of 4 × 4-texel squares, red and blue.
    let tex = image::RgbImage::from_fn(16, 16, |x, y| {
        if (x / 4 + y / 4) % 2 == 0 {
            image::Rgb([220, 40, 40])
        } else {
            image::Rgb([40, 40, 220])
        }
    });
    tex.save(dir.path().join("checker.png")).unwrap();
    write_box_obj(dir.path(), "checker", false);
    write_box_obj(dir.path(), "halves", true);
    let toml = "name = \"looks\"\n[[scenes]]\nname = \"checker\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"checker.obj\"\ncollision = \"hull\"\n\
                [[scenes]]\nname = \"halves\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"halves.obj\"\ncollision = \"hull\"\n";
    let suite = suite_from(dir.path(), toml);
    let cache = MeshCache::default();
    // Pixels of the top face (its middle 5 × 5 cm), as (r, g, b) and x in metres.
    let top = |k: usize| {
        let (world, frame) = settle_and_render(&suite, k, &cache);
        let t = world.object_pose(0).translation;
        let mut px = Vec::new();
        for v in 0..frame.camera.height_px {
            for u in 0..frame.camera.width_px {
                let [x, y] = frame.camera.pixel_to_world(u as f32, v as f32);
                if (x - t.x).abs() < 0.025 && (y - t.y).abs() < 0.025 {
                    assert_eq!(frame.mask_at(u, v), 1);
                    let c = frame.rgb.get_pixel(u, v).0.map(i32::from);
                    px.push((c, x - t.x));
                }
            }
        }
        px
    };
    let checker = top(0);
    let red = checker.iter().filter(|(c, _)| c[0] > c[2] + 60).count();
    let blue = checker.iter().filter(|(c, _)| c[2] > c[0] + 60).count();
    // A flat colour would put every pixel on one side; the texture puts about half on each
    // (bilinear blending grey-ish at the squares' borders).
    let n = checker.len();
    assert!(n > 1500, "{n} top pixels");
    assert!(
        red > n * 3 / 10 && blue > n * 3 / 10,
        "red {red}, blue {blue} of {n}"
    );
    // Two groups, two materials: the left half red, the right half blue (1 mm from the seam).
    let halves = top(1);
    for (c, x) in &halves {
        if *x < -0.001 {
            assert!(c[0] > c[2] + 60, "left half pixel {c:?}");
        } else if *x > 0.001 {
            assert!(c[2] > c[0] + 60, "right half pixel {c:?}");
        }
    }
    // A texture the MTL names that is not there (a checkout without its large files): the object
    // loads in its material's Kd, with one warning naming the texture; `strict` makes it an error.
    std::fs::remove_file(dir.path().join("checker.png")).unwrap();
    let warnings = checked_warnings(&suite, 0, &cache);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("checker.png") && warnings[0].contains("Kd"),
        "{warnings:?}"
    );
    let plain = top(0);
    let white = plain
        .iter()
        .filter(|(c, _)| c.iter().all(|v| *v > 150))
        .count();
    assert!(white > plain.len() * 9 / 10, "{white} of {}", plain.len());
    let strict = suite_from(dir.path(), &toml.replacen("\n", "\nstrict = true\n", 1));
    let err = World::build(&strict, &strict.scenes[0], &cache)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("checker.png") && err.contains("strict"),
        "{err}"
    );
}

/// The warnings an object's files raise, as `graspsim scenes` lists them.
fn checked_warnings(suite: &Suite, scene: usize, cache: &MeshCache) -> Vec<String> {
    let s = &suite.scenes[scene];
    graspsim::physics::CheckedObject::new(suite, s, &s.objects[0], cache)
        .unwrap_or_else(|e| panic!("{e}"))
        .warnings
}

#[test]
fn an_obj_naming_a_missing_material_library_loads_in_its_colour_with_one_warning() {
    // Exporters leave stale `mtllib` lines (PyBullet's Franka hand names `hand.obj.mtl`, which
    // nobody ships): a collision mesh's look does not matter, and a visual one takes its colour.
    let dir = tempfile::tempdir().unwrap();
    write_box_obj(dir.path(), "stale", true);
    std::fs::remove_file(dir.path().join("stale.mtl")).unwrap();
    let toml = "name = \"stale\"\n[[scenes]]\nname = \"s\"\n[[scenes.objects]]\nshape = \"mesh\"\n\
                path = \"stale.obj\"\ncollision = \"hull\"\ncolor = [0.1, 0.7, 0.2]\n";
    let suite = suite_from(dir.path(), toml);
    let cache = MeshCache::default();
    let warnings = checked_warnings(&suite, 0, &cache);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("stale.obj") && warnings[0].contains("mtllib"),
        "{warnings:?}"
    );
    let (world, frame) = settle_and_render(&suite, 0, &cache);
    let t = world.object_pose(0).translation;
    let [u, v] = frame.camera.world_to_pixel(t.x, t.y);
    let c = frame.rgb.get_pixel(u.round() as u32, v.round() as u32).0;
    assert!(c[1] > c[0] + 60 && c[1] > c[2] + 60, "{c:?}");
    // `graspsim scenes` lists it; `--strict` refuses the suite, naming the file.
    let path = dir.path().join("suite.toml");
    let out = common::graspsim(&["scenes", path.to_str().unwrap()], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let listing = String::from_utf8_lossy(&out.stdout);
    assert!(
        listing.contains("warning:") && listing.contains("stale.obj"),
        "{listing}"
    );
    let out = common::graspsim(&["scenes", path.to_str().unwrap(), "--strict"], dir.path());
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("stale.obj") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn a_colour_the_suite_states_wins_over_the_material_the_file_carries() {
    // A scanner's export in Blender's default grey (Kd 0.8) given a blue `color`: blue, as the
    // order of defaults says (suite over file over graspsim's defaults); without `color` the
    // file's materials show.
    let dir = tempfile::tempdir().unwrap();
    write_box_obj(dir.path(), "halves", true);
    std::fs::write(
        dir.path().join("halves.mtl"),
        "newmtl first\nKd 0.8 0.8 0.8\nnewmtl second\nKd 0.8 0.8 0.8\n",
    )
    .unwrap();
    let object =
        "[[scenes.objects]]\nshape = \"mesh\"\npath = \"halves.obj\"\ncollision = \"hull\"\n";
    let toml = format!(
        "name = \"colours\"\n[[scenes]]\nname = \"stated\"\n{object}color = [0.2, 0.3, 0.8]\n\
         [[scenes]]\nname = \"file\"\n{object}"
    );
    let suite = suite_from(dir.path(), &toml);
    let cache = MeshCache::default();
    let middle = |k: usize| {
        let (world, frame) = settle_and_render(&suite, k, &cache);
        let t = world.object_pose(0).translation;
        let [u, v] = frame.camera.world_to_pixel(t.x + 0.01, t.y);
        frame
            .rgb
            .get_pixel(u.round() as u32, v.round() as u32)
            .0
            .map(i32::from)
    };
    let stated = middle(0);
    assert!(stated[2] > stated[0] + 60, "stated colour: {stated:?}");
    let file = middle(1);
    assert!(
        (file[2] - file[0]).abs() < 30 && file[0] > 120,
        "the file's grey: {file:?}"
    );
}

/// The eight corners and twelve triangles of a 4 cm cube (corner at the origin).
fn cube_mesh() -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
    let a = 0.04;
    let v = vec![
        [0.0, 0.0, 0.0],
        [a, 0.0, 0.0],
        [a, a, 0.0],
        [0.0, a, 0.0],
        [0.0, 0.0, a],
        [a, 0.0, a],
        [a, a, a],
        [0.0, a, a],
    ];
    let f = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    (v, f)
}

#[test]
fn files_other_simulators_load_load_here_with_a_stated_reading() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (v, mut f) = cube_mesh();
    // A binary STL with zero-area triangles (two corners the same, all three the same), as
    // exporters write for slivers: they carry no surface and are ignored.
    f.extend([[0, 0, 1], [2, 2, 2]]);
    let mut stl = vec![0u8; 80];
    stl.extend((f.len() as u32).to_le_bytes());
    for t in &f {
        stl.extend([0f32; 3].iter().flat_map(|c| c.to_le_bytes()));
        for &i in t {
            stl.extend(v[i].iter().flat_map(|c| c.to_le_bytes()));
        }
        stl.extend([0u8; 2]);
    }
    std::fs::write(d.join("slivers.stl"), stl).unwrap();
    // An OBJ with relative (negative) indices and no normals.
    let mut obj = String::from("o cube\n");
    for p in &v {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &cube_mesh().1 {
        obj += &format!(
            "f {} {} {}\n",
            t[0] as i32 - 8,
            t[1] as i32 - 8,
            t[2] as i32 - 8
        );
    }
    std::fs::write(d.join("relative.obj"), obj).unwrap();
    // An articulated URDF (a box with a capsule lid on a continuous hinge), its colour a
    // `<material>` named at the top: the box alone, with a warning naming what was left out.
    std::fs::write(
        d.join("lidded.urdf"),
        r#"<robot name="lidded"><material name="red"><color rgba="0.9 0.1 0.1 1"/></material>
<link name="base"><visual><geometry><box size="0.05 0.05 0.05"/></geometry><material name="red"/></visual>
<collision><geometry><box size="0.05 0.05 0.05"/></geometry></collision></link>
<link name="lid"><collision><geometry><capsule radius="0.01" length="0.05"/></geometry></collision></link>
<joint name="hinge" type="continuous"><parent link="base"/><child link="lid"/><origin xyz="0 0 0.04"/><axis xyz="1 0 0"/></joint>
</robot>"#,
    )
    .unwrap();
    // A capsule link: URDF's capsule is along z, `length` its straight part.
    std::fs::write(
        d.join("capsule.urdf"),
        r#"<robot name="c"><link name="c"><collision><geometry><capsule radius="0.015" length="0.06"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let mut toml = String::from("name = \"readings\"\n");
    for (shape, path) in [
        ("mesh", "slivers.stl"),
        ("mesh", "relative.obj"),
        ("urdf", "lidded.urdf"),
        ("urdf", "capsule.urdf"),
    ] {
        toml += &format!(
            "[[scenes]]\nname = \"{path}\"\n[[scenes.objects]]\nshape = \"{shape}\"\npath = \"{path}\"\n"
        );
        if shape == "mesh" {
            toml += "collision = \"hull\"\n";
        }
    }
    toml += "roll_deg = 90.0\n";
    let suite = suite_from(d, &toml);
    let cache = MeshCache::default();
    for k in 0..2 {
        assert!(checked_warnings(&suite, k, &cache).is_empty());
        let (world, _) = settle_and_render(&suite, k, &cache);
        // The 4 cm cube at 500 kg/m³: 32 g.
        assert!((world.objects[0].mass_kg - 0.032).abs() < 1e-4, "scene {k}");
    }
    let w = checked_warnings(&suite, 2, &cache);
    assert!(
        w.len() == 1 && w[0].contains("\"lid\"") && w[0].contains("hinge"),
        "{w:?}"
    );
    let (world, frame) = settle_and_render(&suite, 2, &cache);
    let t = world.object_pose(0).translation;
    assert!(t.z < 0.03, "the lid was built in: {t:?}");
    let [u, px_v] = frame.camera.world_to_pixel(t.x, t.y);
    let c = frame.rgb.get_pixel(u.round() as u32, px_v.round() as u32).0;
    assert!(c[0] > c[1] + 80, "the named material's red: {c:?}");
    let (world, _) = settle_and_render(&suite, 3, &cache);
    // Laid on its side: its radius up.
    assert!((world.object_pose(0).translation.z - 0.015).abs() < 0.002);
}

#[test]
fn a_trials_batch_takes_its_settings_suites_inertia_key() {
    // `trials --suite S.toml` reads its settings from S: its `inertia` reaches the batch's objects
    // as it reaches a suite's own.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    box_urdf_stating(
        d,
        "banana",
        r#"ixx="1e-3" iyy="1e-3" izz="1e-3""#,
        [0.18, 0.04, 0.04],
        0.066,
    );
    let line = r#"{"id":"b","object":{"shape":"urdf","path":"banana.urdf"},"grasps":[]}"#;
    let batch = graspsim::trial::batch::Batch::parse(line, &d.join("in.jsonl")).unwrap();
    let smallest = |settings: &graspsim::scene::SuiteSpec| {
        let suite = batch.suite_for(0, settings).unwrap();
        let world = World::build(&suite, &suite.scenes[0], &MeshCache::default()).unwrap();
        sorted_moments(&world)[0]
    };
    let as_stated = smallest(&Default::default());
    assert!((as_stated / 1e-3 - 1.0).abs() < 1e-3, "{as_stated}");
    let settings: graspsim::scene::SuiteSpec =
        toml::from_str("name = \"s\"\ninertia = \"from_geometry\"\n").unwrap();
    let geometric = 0.066 * 2.0 * 0.04f32.powi(2) / 12.0;
    let got = smallest(&settings);
    assert!(
        (got / geometric - 1.0).abs() < 1e-3,
        "{got} against {geometric}"
    );
}
