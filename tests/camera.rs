//! The pinhole camera: its mapping against a known scene, its sensor noise, a grasp found on its
//! image carried out where the rectangle was, `camera.json` in `CameraInfo` terms, bad settings.

mod common;

use std::path::Path;

use common::{graspsim, gripper, repo};
use graspsim::detect::{self, DetectInput, DetectorSettings};
use graspsim::physics::World;
use graspsim::render::{self, Camera, Frame};
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::{self, Reason};

/// A 4 cm cube 8 cm right of and 5 cm above (in the image) the optical axis.
const CUBE_X: f32 = 0.08;
const CUBE_Y: f32 = 0.05;
const SIDE: f32 = 0.04;

fn suite(dir: &Path, camera: &str) -> Suite {
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"pinhole\"\n[camera]\n{camera}\n[[scenes]]\nname = \"cube\"\n\
             [[scenes.objects]]\nshape = \"box\"\nsize_m = [{SIDE}, {SIDE}, {SIDE}]\nmass_kg = 0.1\n\
             x_m = {CUBE_X}\ny_m = {CUBE_Y}\n"
        ),
    )
    .unwrap();
    Suite::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

const PINHOLE: &str = "model = \"pinhole\"\nwidth_px = 640\nheight_px = 480\nfx = 600.0\n\
                       fy = 600.0\ncx = 330.0\ncy = 235.0\ncenter_m = [0.0, 0.0]\nheight_m = 0.6";

fn settle_and_render(s: &Suite, seed: u64) -> (World, Frame) {
    let mut world = World::build(s, &s.scenes[0], &MeshCache::default()).unwrap();
    assert!(world.settle(&s.spec.physics).at_rest);
    world.update_queries();
    let camera = Camera::from(&s.spec.camera);
    let frame = render::render(
        &world,
        &camera,
        &s.spec.render,
        s.spec.camera.noise.as_ref(),
        seed,
    );
    (world, frame)
}

/// The `antipodal` detector's best rectangle on `frame`, as `run` would detect it.
fn antipodal(frame: &Frame, g: &graspsim::gripper::Gripper) -> graspsim::grasp::Grasp {
    let settings = DetectorSettings::new(frame.camera.m_to_px(g.max_opening_m));
    let mut det = detect::by_name("antipodal", None, &settings).unwrap();
    det.detect(&DetectInput::from_frame(frame, "cube".into()), 1, 0)
        .unwrap()
        .grasps[0]
}

/// Where the intrinsics put world point (x, y, z): u = cx + fx·x / (H − z), v = cy − fy·y / (H − z).
fn predicted(x: f32, y: f32, z: f32) -> [f32; 2] {
    let d = 0.6 - z;
    [330.0 + 600.0 * x / d, 235.0 - 600.0 * y / d]
}

#[test]
fn a_cubes_corners_land_where_the_intrinsics_put_them() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PINHOLE);
    let (world, frame) = settle_and_render(&s, 1);
    let p = world.object_pose(0).translation;
    assert!(
        (p.x - CUBE_X).abs() < 1e-3 && (p.y - CUBE_Y).abs() < 1e-3,
        "{p:?}"
    );
    assert_eq!((frame.camera.width_px, frame.camera.height_px), (640, 480));
    // The silhouette's edges, half a pixel beyond its outermost pixel centres.
    let (mut u0, mut u1, mut v0, mut v1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for v in 0..480 {
        for u in 0..640 {
            if frame.mask_at(u, v) == 1 {
                u0 = u0.min(u as f32 - 0.5);
                u1 = u1.max(u as f32 + 0.5);
                v0 = v0.min(v as f32 - 0.5);
                v1 = v1.max(v as f32 + 0.5);
            }
        }
    }
    let h = SIDE / 2.0;
    // Away from the optical axis the top face's far corner bounds the silhouette (it is nearer
    // the camera); towards it, the bottom's near corner does.
    let far = predicted(p.x + h, p.y + h, 2.0 * h);
    let near = predicted(p.x - h, p.y - h, 0.0);
    for (got, want, what) in [
        (u1, far[0], "right edge (top face)"),
        (v0, far[1], "upper edge (top face)"),
        (u0, near[0], "left edge (bottom)"),
        (v1, near[1], "lower edge (bottom)"),
    ] {
        assert!(
            (got - want).abs() <= 0.5,
            "{what}: {got} px, the intrinsics say {want}"
        );
    }
    // Depth is the distance from the image plane: the top face 0.56 m, the table 0.6 m.
    let [uc, vc] = predicted(p.x, p.y, 2.0 * h);
    let top = frame.depth_at(uc.round() as u32, vc.round() as u32);
    assert!((top - 0.56).abs() < 1e-3, "top face depth {top}");
    assert!((frame.depth_at(330, 300) - 0.6).abs() < 1e-4);
    // Both ways: the pixel of a point seen at its depth maps back to the point.
    let cam = frame.camera;
    let [x, y] = cam.pixel_to_world_at_depth(uc, vc, 0.56);
    assert!((x - p.x).abs() < 1e-5 && (y - p.y).abs() < 1e-5);
    let [u, v] = cam.project(x, y, 0.04);
    assert!((u - uc).abs() < 1e-3 && (v - vc).abs() < 1e-3);
    // Without noise, every pixel that sees something has depth.
    assert!(frame
        .depth_m
        .iter()
        .zip(&frame.mask)
        .all(|(&d, &m)| d > 0.0 || m == 0));
}

#[test]
fn a_grasp_found_on_the_pinhole_image_is_carried_out_where_the_rectangle_was() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PINHOLE);
    let (mut world, frame) = settle_and_render(&s, 1);
    let g = gripper();
    let rect = antipodal(&frame, &g);
    let pose = frame.grasp_pose(&rect);
    // The rectangle's centre sees the top face, so the grasp goes to the point under it there
    // (on the table plane it would be 7 % further out) …
    let [u, v] = frame.camera.project(pose.x_m, pose.y_m, SIDE);
    assert!(
        (u - rect.x).abs() < 0.01 && (v - rect.y).abs() < 0.01,
        "{pose:?} {rect:?}"
    );
    let c = world.object_pose(0).translation;
    assert!(
        (pose.x_m - c.x).abs() < 0.01 && (pose.y_m - c.y).abs() < 0.01,
        "{pose:?} is not over the cube at {c:?}"
    );
    // … the opening is the rectangle's width at the depth of that face, wider than the cube …
    let opening_px_at_top = pose.opening_m * 600.0 / 0.56;
    assert!(
        (opening_px_at_top - rect.w).abs() < 0.05,
        "{pose:?} {rect:?}"
    );
    assert!(pose.opening_m > SIDE && pose.opening_m <= g.max_opening_m);
    // … and it holds.
    let o = trial::run(&mut world, &g, &pose, &s.spec.trial);
    assert_eq!(o.reason, Reason::Held, "{o:?}");
}

#[test]
fn sensor_noise_makes_holes_at_edges_and_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), &format!("{PINHOLE}\n[camera.noise]\n"));
    let (_, a) = settle_and_render(&s, 3);
    let (_, b) = settle_and_render(&s, 3);
    assert_eq!(a.depth_m, b.depth_m);
    assert_eq!(a.rgb, b.rgb);
    let (_, c) = settle_and_render(&s, 4);
    assert_ne!(a.depth_m, c.depth_m);
    let (w, h) = (640usize, 480usize);
    // Holes: on the silhouette (an object pixel next to a table pixel), and nowhere on the
    // table far from it.
    let mut edge = 0;
    let mut edge_holes = 0;
    for v in 1..h - 1 {
        for u in 1..w - 1 {
            let i = v * w + u;
            let on_edge =
                a.mask[i] == 1 && [i - 1, i + 1, i - w, i + w].iter().any(|&j| a.mask[j] == 0);
            if on_edge {
                edge += 1;
                edge_holes += (a.depth_m[i] == 0.0) as usize;
            }
        }
    }
    assert!(edge > 100);
    assert!(
        edge_holes * 10 >= edge * 9,
        "{edge_holes} holes on {edge} edge pixels"
    );
    // A patch of bare table left of and below the cube.
    let table: Vec<f32> = (250..400)
        .flat_map(|v| (200..300).map(move |u| (u, v)))
        .map(|(u, v)| a.depth_m[v * w + u])
        .collect();
    assert!(table.iter().all(|&d| d > 0.0));
    // The table's depth: 0.6 m with σ = 1.4 mm · 0.6² ≈ 0.5 mm, in 1 mm steps.
    let mean = table.iter().sum::<f32>() / table.len() as f32;
    let sd = (table.iter().map(|d| (d - mean).powi(2)).sum::<f32>() / table.len() as f32).sqrt();
    assert!((mean - 0.6).abs() < 2e-4, "mean {mean}");
    assert!(sd > 2e-4 && sd < 1e-3, "σ {sd}");
    assert!(table
        .iter()
        .all(|d| ((d / 0.001) - (d / 0.001).round()).abs() < 1e-3));
    // Colour noise: the clean render differs.
    let clean = suite(dir.path(), PINHOLE);
    let (_, d) = settle_and_render(&clean, 3);
    assert_ne!(d.rgb, a.rgb);
}

#[test]
fn render_writes_a_cornell_sized_image_with_its_camera_info() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let suite = repo("scenes/cornell-like.toml");
    let o = graspsim(
        &[
            "render",
            suite.to_str().unwrap(),
            "--scene",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rgb = image::open(out.join("rgb.png")).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (640, 480));
    let cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("camera.json")).unwrap()).unwrap();
    let k = cam["camera_info"]["K"].as_array().unwrap();
    let k: Vec<f64> = k.iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(k, vec![615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0]);
    assert_eq!(cam["camera_info"]["P"].as_array().unwrap().len(), 12);
    assert_eq!(cam["camera_info"]["distortion_model"], "plumb_bob");
    // The depth has holes (noise on): some pixel that sees the table or an object reads 0.
    let depth = image::open(out.join("depth.png")).unwrap().into_luma16();
    assert!(depth.pixels().any(|p| p.0[0] == 0));
    assert!(depth.pixels().filter(|p| p.0[0] > 0).count() > 600 * 400);
}

#[test]
fn bad_camera_settings_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (camera, says) in [
        (
            "model = \"pinhole\"\nwidth_px = 64\nheight_px = 48\ncenter_m = [0.0, 0.0]\nheight_m = 0.6",
            "needs `fx`",
        ),
        (
            "width_px = 64\nheight_px = 48\nfx = 500.0\ncenter_m = [0.0, 0.0]\nheight_m = 0.6",
            "need `model = \"pinhole\"`",
        ),
        (
            "model = \"pinhole\"\nwidth_px = 64\nheight_px = 48\nfov_deg = 200.0\ncenter_m = [0.0, 0.0]\nheight_m = 0.6",
            "fov_deg",
        ),
        (
            "model = \"kinect-v1\"\ncenter_m = [0.0, 0.0]\nheight_m = 0.6\n[camera.noise]\nsteep_deg = 0.0",
            "steep_deg",
        ),
    ] {
        let path = dir.path().join("s.toml");
        std::fs::write(
            &path,
            format!("name = \"bad\"\n[camera]\n{camera}\n[[scenes]]\nname = \"a\"\n[[scenes.objects]]\nshape = \"sphere\"\nradius_m = 0.02\n"),
        )
        .unwrap();
        let e = Suite::load(&path).expect_err("refused").to_string();
        assert!(e.contains(says), "{camera}: {e}");
    }
    // A preset gives its size and intrinsics.
    let s = suite(
        dir.path(),
        "model = \"kinect-v1\"\ncenter_m = [0.0, 0.0]\nheight_m = 0.6",
    );
    let cam = Camera::from(&s.spec.camera);
    assert_eq!((cam.width_px, cam.height_px), (640, 480));
    let k = cam.intrinsics.unwrap();
    assert_eq!((k.fx, k.fy, k.cx, k.cy), (525.0, 525.0, 319.5, 239.5));
    assert!((cam.m_per_px - 0.6 / 525.0).abs() < 1e-9);
}

#[test]
fn a_pinhole_runs_recording_carries_its_calibration_and_camera_frame() {
    use foxglove::messages::{CameraCalibration, FrameTransforms};
    use foxglove::Decode;
    use graspsim::record::read::Recording;

    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PINHOLE);
    let text = std::fs::read_to_string(dir.path().join("s.toml")).unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        text.replace(
            "name = \"pinhole\"\n",
            "name = \"pinhole\"\nground_truth = \"gt.json\"\n",
        ),
    )
    .unwrap();
    let s = Suite::load(&dir.path().join("s.toml")).unwrap_or_else(|e| panic!("{e} {s:?}"));
    common::label_ground_truth(&s, &gripper(), dir.path(), 8);
    let g = repo("robots/parallel_jaw.toml");
    let out = graspsim(
        &[
            "run",
            "s.toml",
            "--detector",
            "antipodal",
            "--gripper",
            g.to_str().unwrap(),
            "--out",
            "o",
        ],
        dir.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The contact sheet keeps the 4:3 image's shape: a 224 px tile holds it 168 px high, with
    // 28 px of the sheet's white above and below.
    let sheet = image::open(dir.path().join("o/contact_sheet.png"))
        .unwrap()
        .into_rgb8();
    let label_h = 14;
    for u in [10, 112, 200] {
        assert_eq!(
            sheet.get_pixel(u, label_h + 10).0,
            [255, 255, 255],
            "letterbox at {u}"
        );
        assert_ne!(
            sheet.get_pixel(u, label_h + 112).0,
            [255, 255, 255],
            "image at {u}"
        );
    }
    let rec = Recording::open(&dir.path().join("o/run.mcap")).unwrap();
    let cal: Vec<_> = rec.on("/camera/calibration").collect();
    assert_eq!(cal.len(), 1);
    let c = CameraCalibration::decode(&cal[0].data[..]).unwrap();
    assert_eq!(
        (c.width, c.height, c.frame_id.as_str()),
        (640, 480, "camera")
    );
    assert_eq!(
        c.k,
        vec![600.0, 0.0, 330.0, 0.0, 600.0, 235.0, 0.0, 0.0, 1.0]
    );
    let camera_frame = rec
        .on("/tf")
        .filter_map(|m| FrameTransforms::decode(&m.data[..]).ok())
        .flat_map(|t| t.transforms)
        .find(|t| t.child_frame_id == "camera")
        .expect("the camera frame on /tf");
    let p = camera_frame.translation.unwrap();
    assert_eq!((p.x, p.y, p.z), (0.0, 0.0, 0.6f32 as f64));
    // An orthographic run has no calibration channel: tests/run.rs counts its channels.
}

#[test]
fn a_tilted_camera_sees_the_cube_where_its_pose_says_and_its_grasp_holds() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(
        dir.path(),
        "model = \"pinhole\"\nwidth_px = 640\nheight_px = 480\nfx = 600.0\ncenter_m = [0.08, 0.05]\n\
         height_m = 0.5\ntilt_deg = 25.0",
    );
    let (mut world, frame) = settle_and_render(&s, 1);
    let cam = frame.camera;
    let p = world.object_pose(0).translation;
    // The cube's top centre is where the camera looks; its depth is its distance along the axis.
    let [u, v] = cam.project(p.x, p.y, SIDE);
    assert!(
        (u - 319.5).abs() < 2.0 && (v - 239.5).abs() < 25.0,
        "{u} {v}"
    );
    let (o, _) = cam.ray(u, v);
    let t = 25f32.to_radians();
    let axis = [0.0, t.sin(), -t.cos()];
    let want = (p.x - o[0]) * axis[0] + (p.y - o[1]) * axis[1] + (SIDE - o[2]) * axis[2];
    let got = frame.depth_at(u.round() as u32, v.round() as u32);
    assert!((got - want).abs() < 2e-3, "depth {got}, geometry {want}");
    assert!((frame.height_at(u.round() as u32, v.round() as u32) - SIDE).abs() < 2e-3);
    let g = gripper();
    let pose = frame.grasp_pose(&antipodal(&frame, &g));
    assert!(
        (pose.x_m - p.x).abs() < 0.01 && (pose.y_m - p.y).abs() < 0.01,
        "{pose:?} is not over the cube at {p:?}"
    );
    assert!(
        pose.opening_m > SIDE && pose.opening_m <= g.max_opening_m,
        "{pose:?}"
    );
    let o = trial::run(&mut world, &g, &pose, &s.spec.trial);
    assert_eq!(o.reason, Reason::Held, "{o:?}");
}
