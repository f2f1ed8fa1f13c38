//! Fuzzing every parser of outside data with generated and mutated inputs: suites, object URDFs,
//! meshes (OBJ and STL), gripper configs, Cornell rectangle files, prediction lines, external
//! detector answers and MCAP recordings. Each must answer with a value or an error, never a panic
//! (a panic fails the test; proptest shrinks it to a minimal input). Deterministic: a fixed seed
//! and `GRASPSIM_FUZZ_CASES` cases per target (default 200, so that CI stays quick; set it higher
//! for a longer search).

mod common;

use std::path::Path;
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn cases() -> u32 {
    std::env::var("GRASPSIM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

fn runner(target: &str) -> TestRunner {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    };
    let mut seed = [7u8; 32];
    for (i, b) in target.bytes().enumerate() {
        seed[i % 32] ^= b;
    }
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &seed))
}

/// Values that break naive parsers and physics.
const NASTY: &[&str] = &[
    "0",
    "-1",
    "1e30",
    "-1e30",
    "nan",
    "inf",
    "-inf",
    "1e-9",
    "99999999999",
    "\"x\"",
    "[]",
    "{}",
    "0.0",
    "-0.0",
    "1e-45",
    "3.4e38",
    "true",
    "\"\"",
    "[1,2]",
    "[[1]]",
];

/// A mutation of `base`: numbers replaced by nasty values, lines dropped or repeated, bytes
/// flipped, the text cut short.
fn mutated(base: &'static str) -> impl Strategy<Value = String> {
    let edits = prop::collection::vec(
        (0usize..6, any::<usize>(), 0..NASTY.len(), any::<u8>()),
        1..6,
    );
    edits.prop_map(move |edits| {
        let mut s = base.to_string();
        for (kind, at, nasty, byte) in edits {
            if s.is_empty() {
                break;
            }
            let pos = at % s.len();
            let pos = (0..=pos)
                .rev()
                .find(|p| s.is_char_boundary(*p))
                .unwrap_or(0);
            match kind {
                // Replace the number (or word) at pos.
                0 | 1 => {
                    let end = s[pos..]
                        .find(|c: char| c.is_whitespace() || ",]}\"=".contains(c))
                        .map_or(s.len(), |e| pos + e);
                    s.replace_range(pos..end, NASTY[nasty]);
                }
                2 => {
                    let lines: Vec<&str> = s.lines().collect();
                    let k = at % lines.len().max(1);
                    s = lines
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != k)
                        .map(|(_, l)| *l)
                        .collect::<Vec<_>>()
                        .join("\n");
                }
                3 => {
                    let lines: Vec<&str> = s.lines().collect();
                    let k = at % lines.len().max(1);
                    let mut out = lines.clone();
                    out.insert(k, lines.get(k).copied().unwrap_or(""));
                    s = out.join("\n");
                }
                4 => {
                    let mut b = s.into_bytes();
                    let p = at % b.len();
                    b[p] = byte;
                    s = String::from_utf8_lossy(&b).into_owned();
                }
                _ => s.truncate(pos),
            }
        }
        s
    })
}

fn text_or_mutation(base: &'static str) -> impl Strategy<Value = String> {
    prop_oneof![1 => ".{0,300}", 4 => mutated(base)]
}

const SUITE: &str = r#"name = "f"
seed = 3
[camera]
width_px = 64
height_px = 64
m_per_px = 0.004
center_m = [0.0, 0.0]
height_m = 1.0
[[scenes]]
name = "a"
repeat = 2
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.04, 0.03]
mass_kg = 0.2
yaw_deg = 30
x_m = 0.01
[[scenes.objects]]
shape = "cylinder"
radius_m = 0.02
height_m = 0.08
roll_deg = 90
[[scenes.generate]]
family = "polyhedra"
count = 1
"#;

/// Parses a suite and, when it parses, builds its first scene (no settling: building is where
/// shapes are made and checked).
fn suite_target(dir: &Path, text: &str) {
    let path = dir.join("s.toml");
    if let Ok(suite) = graspsim::scene::Suite::from_toml(text, &path) {
        if let Some(scene) = suite.scenes.first() {
            let _ = graspsim::physics::World::build(
                &suite,
                scene,
                &graspsim::scene::MeshCache {
                    dir: Some(dir.join("cache")),
                },
            );
        }
    }
}

#[test]
fn fuzz_suites() {
    let dir = tempfile::tempdir().unwrap();
    // The mutations start from a suite that parses and builds.
    let suite = graspsim::scene::Suite::from_toml(SUITE, &dir.path().join("s.toml")).unwrap();
    graspsim::physics::World::build(
        &suite,
        &suite.scenes[0],
        &graspsim::scene::MeshCache::default(),
    )
    .unwrap();
    runner("suite")
        .run(&text_or_mutation(SUITE), |text| {
            suite_target(dir.path(), &text);
            Ok(())
        })
        .unwrap();
}

const OBJ: &str = "v 0 0 0\nv 0.04 0 0\nv 0 0.04 0\nv 0 0 0.04\nv 0.04 0.04 0.04\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 2 5 4\nf 3 4 5\n";

#[test]
fn fuzz_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let suite = |file: &str, collision: &str| {
        format!(
            "name = \"m\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"{file}\"\ncollision = \"{collision}\"\nmass_kg = 0.1\n"
        )
    };
    std::fs::write(d.join("m.obj"), OBJ).unwrap();
    let s = graspsim::scene::Suite::from_toml(&suite("m.obj", "hull"), &d.join("s.toml")).unwrap();
    graspsim::physics::World::build(&s, &s.scenes[0], &graspsim::scene::MeshCache::default())
        .unwrap();
    runner("obj")
        .run(&text_or_mutation(OBJ), |text| {
            std::fs::write(d.join("m.obj"), &text).unwrap();
            suite_target(d, &suite("m.obj", "hull"));
            Ok(())
        })
        .unwrap();
    // STL: binary, so bytes flipped, cut and random.
    let stl = {
        let mut b = vec![0u8; 80];
        b.extend(2u32.to_le_bytes());
        for tri in [
            [[0.0f32, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]],
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.05, 0.0, 0.0]],
        ] {
            b.extend([0u8; 12]);
            for v in tri {
                for c in v {
                    b.extend(c.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    };
    let bytes = prop_oneof![
        prop::collection::vec(any::<u8>(), 0..400),
        (
            prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
            any::<usize>()
        )
            .prop_map(move |(flips, cut)| {
                let mut b = stl.clone();
                for (at, v) in flips {
                    let n = b.len();
                    b[at % n] = v;
                }
                b.truncate(cut % (b.len() + 1));
                b
            }),
    ];
    runner("stl")
        .run(&bytes, |b| {
            std::fs::write(d.join("m.stl"), &b).unwrap();
            suite_target(d, &suite("m.stl", "hull"));
            Ok(())
        })
        .unwrap();
}

const URDF: &str = r#"<?xml version="1.0"?>
<robot name="o">
  <link name="body">
    <inertial><mass value="0.2"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.04 0.04 0.06"/></geometry><material name="m"><color rgba="0.8 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.04 0.04 0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.04" rpy="1.57 0 0"/><geometry><cylinder radius="0.01" length="0.05"/></geometry></collision>
  </link>
</robot>
"#;

#[test]
fn fuzz_object_urdfs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("o.urdf"), URDF).unwrap();
    let ok = "name = \"u\"\n[[scenes]]\nname = \"u\"\n[[scenes.objects]]\nshape = \"urdf\"\npath = \"o.urdf\"\n";
    let s = graspsim::scene::Suite::from_toml(ok, &d.join("s.toml")).unwrap();
    graspsim::physics::World::build(&s, &s.scenes[0], &graspsim::scene::MeshCache::default())
        .unwrap();
    let suite = "name = \"u\"\n[[scenes]]\nname = \"u\"\n[[scenes.objects]]\nshape = \"urdf\"\npath = \"o.urdf\"\n";
    runner("urdf")
        .run(&text_or_mutation(URDF), |text| {
            std::fs::write(d.join("o.urdf"), &text).unwrap();
            suite_target(d, suite);
            Ok(())
        })
        .unwrap();
}

#[test]
fn fuzz_gripper_configs() {
    // The bundled hand and the Panda-style one (mesh collision through package://, q = 0 closed,
    // +z approach), the Robotiq-style one (force and speed from the URDF) and the pivoting-jaw
    // one (revolute jaws, one mimicking the other: mutated mimics, limits and efforts).
    for hand in ["parallel_jaw", "panda_hand", "robotiq_2f85", "pivot_jaw"] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let read = |ext: &str| -> &'static str {
            Box::leak(
                std::fs::read_to_string(common::repo(&format!("robots/{hand}.{ext}")))
                    .unwrap()
                    .into_boxed_str(),
            )
        };
        let (toml, urdf) = (read("toml"), read("urdf"));
        let load = |t: &str, u: &str| {
            std::fs::write(d.join(format!("{hand}.toml")), t).unwrap();
            std::fs::write(d.join(format!("{hand}.urdf")), u).unwrap();
            let _ = graspsim::gripper::Gripper::load(
                &d.join(format!("{hand}.toml")),
                &[common::repo("robots")],
                &graspsim::scene::MeshCache {
                    dir: Some(d.join("cache")),
                },
            );
        };
        runner(&format!("gripper-toml-{hand}"))
            .run(&text_or_mutation(toml), |t| {
                load(&t, urdf);
                Ok(())
            })
            .unwrap();
        runner(&format!("gripper-urdf-{hand}"))
            .run(&text_or_mutation(urdf), |u| {
                load(toml, &u);
                Ok(())
            })
            .unwrap();
    }
}

const CPOS: &str =
    "253.0 319.7\n309.0 324.0\n307.4 344.2\n251.4 340.0\n10 10\n20 10\n20 20\n10 20\n";

#[test]
fn fuzz_cornell_rectangles_predictions_and_answers() {
    runner("cornell")
        .run(&text_or_mutation(CPOS), |text| {
            let _ = graspsim::cornell::parse_rectangles(&text, Path::new("pcd0100cpos.txt"));
            Ok(())
        })
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let pred = "{\"image\": \"pcd0100r.png\", \"grasps\": [{\"x\": 10.5, \"y\": 20, \"theta_deg\": 30, \"h\": 20, \"w\": 40, \"score\": 0.9}]}\n{\"image\": \"pcd0101r.png\", \"grasps\": []}\n";
    runner("predictions")
        .run(&text_or_mutation(pred), |text| {
            let p = dir.path().join("p.jsonl");
            std::fs::write(&p, &text).unwrap();
            let _ = graspsim::eval::read_predictions(&p);
            Ok(())
        })
        .unwrap();
    let answer = "{\"grasps\": [{\"x\": 100, \"y\": 120.5, \"theta_deg\": -45, \"h\": 20, \"w\": 50, \"score\": 0.7}, {\"x\": 1, \"y\": 2, \"theta_deg\": 0, \"h\": 3, \"w\": 4}]}";
    runner("answers")
        .run(&(text_or_mutation(answer), 0usize..5), |(text, k)| {
            if let Ok(g) = graspsim::detect::external::parse_answer(&text, k) {
                prop_assert!(g.len() <= k.max(1));
                prop_assert!(g.iter().all(|r| r.is_finite() && r.w > 0.0 && r.h > 0.0));
            }
            Ok(())
        })
        .unwrap();
}

/// A small recording made without physics: a built (unsettled) scene as its world, two trials.
fn recording() -> &'static Vec<u8> {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        use graspsim::record::*;
        let dir = tempfile::tempdir().unwrap();
        let suite = graspsim::scene::Suite::from_toml(SUITE, &dir.path().join("s.toml")).unwrap();
        let cache = graspsim::scene::MeshCache {
            dir: Some(dir.path().join("cache")),
        };
        let world = graspsim::physics::World::build(&suite, &suite.scenes[0], &cache).unwrap();
        let bodies = world::geometry(&world, None);
        let snapshots = (0..5)
            .map(|k| world::snapshot(&world, &bodies, k as f32 / 30.0))
            .collect();
        let rect = graspsim::grasp::Grasp::new(30.0, 30.0, 10.0, 5.0, 12.0);
        let outcome: graspsim::trial::Outcome = serde_json::from_value(serde_json::json!({
            "success": true, "reason": "held", "object": "a-0", "closing_width_m": 0.04,
            "peak_grip_force_n": 10.0, "slip_mm": 0.1, "lift_m": 0.2, "grasp_height_m": 0.05,
            "sim_time_s": 4.0, "wall_ms": 20.0
        }))
        .unwrap();
        let record = TrialRecord {
            suite: "f".into(),
            suite_sha256: suite.hash.clone(),
            scene: "a-000".into(),
            scene_index: 0,
            family: "box".into(),
            detector: "given".into(),
            rank: 0,
            grasp: Some(rect),
            grasp_world: graspsim::trial::GraspPose {
                x_m: 0.0,
                y_m: 0.0,
                yaw_deg: 10.0,
                opening_m: 0.05,
                fingertip_z_m: None,
                frame: None,
            },
            outcome,
            rectangle: Some(graspsim::grasp::rectangle_score(&rect, &[rect])),
            scene_success: true,
            settled_poses: world.object_poses(),
            detect_seed: 1,
            attempt: None,
            robustness: None,
        };
        let tape = TrialTape {
            record,
            bodies,
            snapshots,
        };
        let mut png = std::io::Cursor::new(Vec::new());
        image::RgbImage::new(64, 64)
            .write_to(&mut png, image::ImageFormat::Png)
            .unwrap();
        let scene = SceneRecording {
            scene: "a-000".into(),
            rgb_png: png.into_inner(),
            width: 64,
            height: 64,
            depth_m: vec![1.0; 64 * 64],
            detections: vec![rect],
            truth: vec![rect],
            pso: Vec::new(),
            detect_ms: 1.0,
            log: vec!["made for fuzzing".into()],
            camera: None,
            trials: vec![
                tape.clone(),
                TrialTape {
                    record: TrialRecord {
                        rank: 1,
                        ..tape.record.clone()
                    },
                    ..tape
                },
            ],
        };
        let path = dir.path().join("r.mcap");
        let mut r = Recorder::create(&path, &RunMetadata::default(), &[]).unwrap();
        r.write_scene(&scene).unwrap();
        r.finish().unwrap();
        std::fs::read(&path).unwrap()
    })
}

#[test]
fn fuzz_recordings() {
    let base = recording().clone();
    let full = graspsim::record::read::Recording::from_bytes(Path::new("r.mcap"), &base).unwrap();
    assert_eq!(full.trials().unwrap().len(), 2);
    let dir = tempfile::tempdir().unwrap();
    let mutations = (
        prop::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        any::<usize>(),
        any::<bool>(),
    );
    runner("mcap")
        .run(&mutations, |(flips, cut, do_cut)| {
            let mut b = base.clone();
            for (at, v) in flips {
                let n = b.len();
                b[at % n] = v;
            }
            if do_cut {
                b.truncate(cut % (b.len() + 1));
            }
            if let Ok(rec) = graspsim::record::read::Recording::from_bytes(Path::new("r.mcap"), &b)
            {
                let _ = rec.trials();
                if let Ok(rows) = graspsim::replay::list(&rec) {
                    if !rows.is_empty() {
                        let _ = graspsim::replay::export(&rec, 1, &dir.path().join("x"));
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}
