//! Grasps from any direction: a grasp frame tried in physics where it is given, the approach
//! along the frame's axis with the table in the approach check, the conventions of the field's
//! datasets mapped onto the hand, and the ways in (`try --pose`, `trials` lines with frames).

mod common;
use common::{gripper, repo};

use std::path::Path;

use graspsim::grasp::convention::{pose_from_matrix, Convention};
use graspsim::grasp::GraspPose;
use graspsim::gripper::Gripper;
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::{self, Outcome, Reason};
use rapier3d::math::{Pose, Rotation, Vector};

fn suite(dir: &Path, objects: &str) -> Suite {
    common::one_scene_suite(dir, objects)
}

/// A 6 cm × 20 cm bottle of 0.5 kg, standing at the origin.
const BOTTLE: &str = "[[scenes.objects]]\nshape = \"cylinder\"\nradius_m = 0.03\nheight_m = 0.2\n\
                      mass_kg = 0.5\n";

/// `graspsim try SUITE --scene bottle ARGS…` in `dir`.
fn try_in(dir: &Path, suite: &Path, args: &[&str]) -> std::process::Output {
    let mut all = vec!["try", suite.to_str().unwrap(), "--scene", "bottle"];
    all.extend_from_slice(args);
    common::graspsim(&all, dir)
}

/// `graspsim trials` on `lines` (written to `dir`/grasps.jsonl): its output, and each result
/// line when it succeeded.
fn trials_on(
    dir: &Path,
    lines: &[serde_json::Value],
) -> (std::process::Output, Vec<serde_json::Value>) {
    let input = dir.join("grasps.jsonl");
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&input, text).unwrap();
    let out = common::graspsim(&["trials", input.to_str().unwrap()], dir);
    let results = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    (out, results)
}

fn settled(suite: &Suite) -> World {
    let mut w = World::build(suite, &suite.scenes[0], &MeshCache::default()).unwrap();
    let s = w.settle(&suite.spec.physics);
    assert!(s.at_rest, "{s:?}");
    w
}

fn attempt(suite: &Suite, g: &Gripper, grasp: &GraspPose) -> Outcome {
    let mut w = settled(suite);
    trial::check_grasp(grasp, &suite.spec.table, g).unwrap();
    trial::run(&mut w, g, grasp, &suite.spec.trial)
}

/// The canonical frame of a hand coming from −x towards +x, level, closing along world y, its
/// TCP at height `z_m`.
fn from_the_side(z_m: f32, opening_m: f32) -> GraspPose {
    // Canonical x (closing) = world y; canonical −z (approach) = world +x; so z = −x, y = −z.
    let r = Rotation::from_mat3(&rapier3d::glamx::Mat3::from_cols(
        Vector::Y,
        -Vector::Z,
        -Vector::X,
    ));
    GraspPose::from_frame([0.0, 0.0, z_m], r.to_array(), opening_m)
}

#[test]
fn a_standing_bottle_gripped_from_the_side_at_mid_height_holds() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), BOTTLE);
    let g = gripper();
    let grasp = from_the_side(0.10, 0.075);
    assert!((grasp.approach_from_vertical_deg() - 90.0).abs() < 1e-3);
    let o = attempt(&s, &g, &grasp);
    assert!(o.success, "{o:?}");
    assert_eq!(o.reason, Reason::Held);
    assert!((o.grasp_height_m - 0.10).abs() < 1e-6, "{o:?}");
    // Its closing width is the bottle's diameter.
    assert!((o.closing_width_m - 0.06).abs() < 0.003, "{o:?}");
}

#[test]
fn the_same_side_grasp_low_enough_that_the_fingers_pass_below_the_table_top_meets_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), BOTTLE);
    let g = gripper();
    // The fingers are 2 cm across the approach: with the TCP 5 mm above the table they pass
    // 5 mm below its top (and the 4 cm palm 15 mm).
    let o = attempt(&s, &g, &from_the_side(0.005, 0.075));
    assert!(!o.success);
    assert_eq!(o.reason, Reason::ApproachCollision, "{o:?}");
    assert_eq!(o.touched.as_deref(), Some("table"), "{o:?}");
}

#[test]
fn a_top_down_grasp_given_as_a_frame_is_the_rectangle_paths_trial_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let can = "[[scenes.objects]]\nshape = \"cylinder\"\nradius_m = 0.025\nheight_m = 0.08\n\
               mass_kg = 0.1\n";
    let s = suite(dir.path(), can);
    let g = gripper();
    for yaw in [0.0f32, 30.0, -75.0] {
        let top_down = GraspPose {
            x_m: 0.002,
            y_m: -0.001,
            yaw_deg: yaw,
            opening_m: 0.07,
            fingertip_z_m: None,
            frame: None,
        };
        let rect = attempt(&s, &g, &top_down);
        assert!(rect.success, "{rect:?}");
        let frame = GraspPose::from_frame(
            [0.002, -0.001, rect.grasp_height_m],
            g.palm_rotation(yaw).to_array(),
            0.07,
        );
        let framed = attempt(&s, &g, &frame);
        let strip = |o: &Outcome| Outcome {
            wall_ms: 0.0,
            ..o.clone()
        };
        assert_eq!(strip(&framed), strip(&rect), "yaw {yaw}");
    }
}

/// Where a hand's pads are, in the world, with its TCP at `tcp` and the hand open: the middle
/// of each pad's inner face.
fn pads_in_world(g: &Gripper, tcp: &Pose) -> [Vector; 2] {
    std::array::from_fn(|i| {
        let p = g.pad_path(i, 1)[0];
        *tcp * Pose::from_translation(-g.tcp) * p
    })
}

fn load(config: &str) -> Gripper {
    Gripper::load(&repo(config), &[], &MeshCache::default()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn each_conventions_known_pose_puts_the_hand_where_its_own_gripper_model_is() {
    let identity = pose_from_matrix(&[
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
    .unwrap();
    // ACRONYM's and Contact-GraspNet's Franka hand (and GraspGen's): the hand's base at the
    // origin, fingers along ±x reaching up +z to 0.112 m, the contact baseline at 0.1034 m.
    let panda = load("robots/panda_hand.toml");
    for c in [
        Convention::Acronym,
        Convention::ContactGraspnet,
        Convention::GraspgenFranka,
    ] {
        let grasp = c.grasp(&identity, 0.08);
        let f = grasp.frame.unwrap();
        let tcp = Pose::from_parts(
            Vector::new(grasp.x_m, grasp.y_m, f.z_m),
            Rotation::from_array(f.rotation),
        );
        // Our Franka hand's own base link lands on the convention's origin, approaching along
        // its z; Franka's description closes along its hand link's y, the convention along x.
        let base = panda.palm_link_pose(tcp);
        assert!(base.translation.length() < 0.002, "{c:?}: {base:?}");
        assert!(
            (base.rotation * Vector::Z - Vector::Z).length() < 1e-3,
            "{c:?}"
        );
        assert!((base.rotation * Vector::Y).x.abs() > 0.999, "{c:?}");
        let [a, b] = pads_in_world(&panda, &tcp);
        for p in [a, b] {
            // On the closing line (y = 0) within the fingers' reach (ACRONYM's 0.066–0.112 m).
            assert!(p.y.abs() < 0.005, "{c:?}: {p:?}");
            assert!((0.066..0.112).contains(&p.z), "{c:?}: {p:?}");
        }
        assert!(
            (a.x.abs() - 0.04).abs() < 0.002 && a.x * b.x < 0.0,
            "{c:?}: {a:?} {b:?}"
        );
    }
    // GraspGen's Robotiq 2F-140: its contact points at x = ±0.068, z = 0.195 m, in a closing
    // region 6 cm deep about them.
    let robotiq = load("robots/robotiq_2f140_ros.toml");
    let grasp = Convention::GraspgenRobotiq2f140.grasp(&identity, robotiq.max_opening_m);
    let f = grasp.frame.unwrap();
    let tcp = Pose::from_parts(
        Vector::new(grasp.x_m, grasp.y_m, f.z_m),
        Rotation::from_array(f.rotation),
    );
    let base = robotiq.palm_link_pose(tcp);
    assert!(base.translation.length() < 0.003, "{base:?}");
    for p in pads_in_world(&robotiq, &tcp) {
        // Within its closing region: 6 cm along the approach about z = 0.195 m.
        assert!((0.165..0.225).contains(&p.z), "{p:?}");
        assert!((p.x.abs() - 0.068).abs() < 0.01, "{p:?}");
    }
    // graspnetAPI: the grasp point between the fingers at the origin, approaching along +x,
    // closing along y: the pads either side of the origin along y, reaching along +x.
    let g = gripper();
    let grasp = Convention::Graspnet.grasp(&identity, 0.06);
    let f = grasp.frame.unwrap();
    assert!(f.z_m.abs() < 1e-6 && grasp.x_m.abs() < 1e-6);
    let tcp = Pose::from_parts(Vector::ZERO, Rotation::from_array(f.rotation));
    assert!((tcp.rotation * -Vector::Z - Vector::X).length() < 1e-5);
    let [a, b] = pads_in_world(&g, &tcp);
    assert!(
        a.y * b.y < 0.0 && a.x.abs() < 0.02 && a.z.abs() < 1e-3,
        "{a:?} {b:?}"
    );
}

#[test]
fn try_takes_a_4x4_pose_and_trials_take_lines_with_frames() {
    let dir = tempfile::tempdir().unwrap();
    let suite = dir.path().join("s.toml");
    std::fs::write(
        &suite,
        format!("name = \"t\"\n[[scenes]]\nname = \"bottle\"\n{BOTTLE}"),
    )
    .unwrap();
    // graspnet's frame from the side: approach +x (its x), closing along y, at mid-height.
    let pose = "1,0,0,0,0,1,0,0,0,0,1,0.1,0,0,0,1";
    let graspnet = [
        "--pose",
        pose,
        "--opening",
        "0.075",
        "--convention",
        "graspnet",
    ];
    let out = try_in(dir.path(), &suite, &graspnet);
    common::assert_succeeded(&out);
    let tried: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(tried["outcome"]["success"], true, "{tried}");
    assert!(tried["grasp"]["frame"]["z_m"].as_f64().unwrap() > 0.09);
    // Recorded, it replays bit for bit.
    let rec = dir.path().join("side.mcap");
    let mut recorded = graspnet.to_vec();
    recorded.extend(["--record", rec.to_str().unwrap()]);
    common::assert_succeeded(&try_in(dir.path(), &suite, &recorded));
    let verify = common::graspsim(&["replay", rec.to_str().unwrap(), "--verify"], dir.path());
    common::assert_succeeded(&verify);
    assert!(String::from_utf8_lossy(&verify.stdout).contains("all reproduce bit for bit"));
    // Not a rotation, an unknown convention: refused naming why.
    let stretched = "2,0,0,0,0,1,0,0,0,0,1,0.1,0,0,0,1";
    for (args, why) in [
        (
            [
                "--pose",
                stretched,
                "--opening",
                "0.075",
                "--convention",
                "graspsim",
            ],
            "not a rotation",
        ),
        (
            [
                "--pose",
                pose,
                "--opening",
                "0.075",
                "--convention",
                "franka",
            ],
            "unknown grasp-frame",
        ),
    ] {
        let out = try_in(dir.path(), &suite, &args);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(why), "{err}");
    }

    // The same grasp as a `trials` line, and as position + quaternion in graspsim's frame.
    let q = Rotation::from_mat3(&rapier3d::glamx::Mat3::from_cols(
        Vector::Y,
        -Vector::Z,
        -Vector::X,
    ))
    .to_array();
    let bottle = serde_json::json!({"shape": "cylinder", "radius_m": 0.03, "height_m": 0.2,
                                    "mass_kg": 0.5});
    let line = serde_json::json!({"id": "bottle", "object": bottle, "grasps": [
        {"pose_4x4": [[1,0,0,0],[0,1,0,0],[0,0,1,0.1],[0,0,0,1]], "convention": "graspnet",
         "opening_m": 0.075},
        {"position_m": [0.0, 0.0, 0.1], "quaternion": q, "opening_m": 0.075},
    ]});
    let (out, results) = trials_on(dir.path(), &[line]);
    common::assert_succeeded(&out);
    assert_eq!(results.len(), 2);
    for r in &results {
        assert_eq!(r["success"], true, "{r}");
    }
    // One grasp written two ways: one trial.
    let (a, b) = (&results[0]["outcome"], &results[1]["outcome"]);
    assert_eq!(a["reason"], b["reason"]);
    let lift = |o: &serde_json::Value| o["lift_m"].as_f64().unwrap();
    assert!((lift(a) - lift(b)).abs() < 1e-3, "{a} {b}");
    // A line mixing a frame with a top-down grasp's numbers names the grasp.
    let mixed = serde_json::json!({"id": "bottle", "object": bottle, "grasps": [
        {"position_m": [0.0, 0.0, 0.1], "quaternion": q, "x_m": 0.0, "opening_m": 0.075}]});
    let (out, _) = trials_on(dir.path(), &[mixed]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("grasp 0") && err.contains("takes no x_m"),
        "{err}"
    );
}

/// Writes `values` as a float64 `.npy` of `shape` (numpy's default dtype).
fn write_npy(path: &Path, shape: &[u64], values: &[f64]) {
    use npyz::WriterBuilder;
    let mut file = std::fs::File::create(path).unwrap();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(&mut file)
        .begin_nd()
        .unwrap();
    w.extend(values.iter().copied()).unwrap();
    w.finish().unwrap();
}

#[test]
fn trials_read_grasp_sets_as_numpy_files_in_the_world_or_the_objects_frame() {
    let dir = tempfile::tempdir().unwrap();
    // Two graspnet-frame poses from the side: at mid-height (holds) and from above the bottle's
    // top, 30 cm up (closes on nothing).
    let side = |z: f64| {
        [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, z, 0.0, 0.0, 0.0, 1.0,
        ]
    };
    let poses: Vec<f64> = side(0.1).into_iter().chain(side(0.3)).collect();
    write_npy(&dir.path().join("poses.npy"), &[2, 4, 4], &poses);
    // graspnetAPI's (N, 17): score, width, height, depth, R, t, object id; in the object's
    // frame, the bottle's centre 10 cm up.
    let mut g17 = vec![0.9, 0.075, 0.02, 0.02];
    g17.extend([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    g17.extend([0.0, 0.0, 0.0, 0.0]);
    write_npy(&dir.path().join("graspnet.npy"), &[1, 17], &g17);
    let bottle = serde_json::json!({"shape": "cylinder", "radius_m": 0.03, "height_m": 0.2,
                                    "mass_kg": 0.5});
    let lines = [
        serde_json::json!({"id": "world", "object": bottle,
            "grasp_file": {"path": "poses.npy", "convention": "graspnet", "opening_m": 0.075}}),
        serde_json::json!({"id": "object", "object": bottle,
            "pose": {"position_m": [0.0, 0.0, 0.1], "orientation": [0.0, 0.0, 0.0, 1.0]},
            "grasp_file": {"path": "graspnet.npy", "frame": "object"}}),
    ];
    let (out, results) = trials_on(dir.path(), &lines);
    common::assert_succeeded(&out);
    let held: Vec<(String, bool)> = results
        .iter()
        .map(|r| {
            (
                r["kind"].as_str().unwrap_or("").to_string(),
                r["success"] == true,
            )
        })
        .collect();
    assert_eq!(
        held,
        [
            ("file:0".to_string(), true),
            ("file:1".to_string(), false),
            ("file:0".to_string(), true)
        ],
        "{results:?}"
    );
    // The graspnet grasp's width is its opening; its frame put in the world by the line's pose.
    assert_eq!(
        results[2]["grasp"]["opening_m"].as_f64().unwrap() as f32,
        0.075
    );
    assert!((results[2]["outcome"]["grasp_height_m"].as_f64().unwrap() - 0.1).abs() < 1e-3);

    // An (N, 4, 4) file without its convention, and a wrong shape, are named.
    write_npy(&dir.path().join("odd.npy"), &[2, 3], &[0.0; 6]);
    for (file, why) in [
        (
            serde_json::json!({"path": "poses.npy", "opening_m": 0.075}),
            "needs `convention`",
        ),
        (
            serde_json::json!({"path": "odd.npy", "convention": "acronym", "opening_m": 0.075}),
            "shape [2, 3]",
        ),
    ] {
        let line = serde_json::json!({"id": "bad", "object": bottle, "grasp_file": file});
        let (out, _) = trials_on(dir.path(), &[line]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(why), "{err}");
    }
}
