//! The run's bookkeeping: cached ground truth that knows what it was made from, scenes that never
//! came to rest kept out of it, `try` on the run's path, and files that are not recordings.

mod common;
use common::{graspsim, label_ground_truth, repo};

use std::path::Path;

use graspsim::gripper::Gripper;
use graspsim::label::truth::{GroundTruth, TruthError, PHYSICS_REVISION};
use graspsim::record::read::Recording;
use graspsim::run::{try_grasp, GivenGrasp};
use graspsim::scene::{MeshCache, Suite};

/// A 4 cm cube as an OBJ mesh.
const CUBE_OBJ: &str = "v -0.02 -0.02 -0.02\nv 0.02 -0.02 -0.02\nv 0.02 0.02 -0.02\nv -0.02 0.02 -0.02\n\
v -0.02 -0.02 0.02\nv 0.02 -0.02 0.02\nv 0.02 0.02 0.02\nv -0.02 0.02 0.02\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// A suite of one mesh cube, with its gripper copied beside it so that the test may edit both.
fn mesh_suite(d: &Path, extra: &str) -> (Suite, Gripper) {
    for f in ["parallel_jaw.toml", "parallel_jaw.urdf"] {
        std::fs::copy(repo(&format!("robots/{f}")), d.join(f)).unwrap();
    }
    std::fs::write(d.join("cube.obj"), CUBE_OBJ).unwrap();
    let toml = format!(
        "name = \"t\"\nseed = 3\nground_truth = \"gt.json\"\ngripper = \"parallel_jaw.toml\"\n{extra}\n\
         [[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"cube.obj\"\n\
         collision = \"hull\"\nmass_kg = 0.1\n"
    );
    std::fs::write(d.join("s.toml"), toml).unwrap();
    let suite = Suite::load(&d.join("s.toml")).unwrap();
    let g = Gripper::load(&d.join("parallel_jaw.toml"), &[], &MeshCache::default()).unwrap();
    (suite, g)
}

fn stale_message(r: Result<GroundTruth, TruthError>) -> String {
    match r {
        Err(e @ TruthError::Stale { .. }) => e.to_string(),
        Err(e) => panic!("expected a stale ground truth, got {e}"),
        Ok(_) => panic!("expected a stale ground truth, it loaded"),
    }
}

#[test]
fn cached_ground_truth_is_stale_when_the_gripper_or_a_mesh_changed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (suite, g) = mesh_suite(d, "");
    label_ground_truth(&suite, &g, d, 4);
    assert!(GroundTruth::load(&suite, &g).is_ok());

    // A weaker hand: the same suite file, another experiment.
    let toml = std::fs::read_to_string(d.join("parallel_jaw.toml")).unwrap();
    std::fs::write(
        d.join("parallel_jaw.toml"),
        toml.replace("max_force_n = 40.0", "max_force_n = 2.0"),
    )
    .unwrap();
    let weak = Gripper::load(&d.join("parallel_jaw.toml"), &[], &MeshCache::default()).unwrap();
    let m = stale_message(GroundTruth::load(&suite, &weak));
    assert!(m.contains("gripper") && m.contains("graspsim label"), "{m}");
    std::fs::write(d.join("parallel_jaw.toml"), toml).unwrap();
    assert!(GroundTruth::load(&suite, &g).is_ok(), "restored");

    // An edited mesh.
    std::fs::write(d.join("cube.obj"), CUBE_OBJ.replace("0.02", "0.021")).unwrap();
    let m = stale_message(GroundTruth::load(&suite, &g));
    assert!(m.contains("cube.obj"), "{m}");
    std::fs::write(d.join("cube.obj"), CUBE_OBJ).unwrap();

    // Labelled by an older build whose physics code differed (same settings, same files).
    let path = d.join("gt.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
    old["inputs"]["physics_revision"] = serde_json::json!(PHYSICS_REVISION - 1);
    std::fs::write(&path, serde_json::to_string(&old).unwrap()).unwrap();
    let m = stale_message(GroundTruth::load(&suite, &g));
    assert!(m.contains("physics revision"), "{m}");
    std::fs::write(&path, text).unwrap();
    assert!(GroundTruth::load(&suite, &g).is_ok(), "restored");

    // Other physics settings.
    let (changed, _) = mesh_suite(d, "[trial]\nlift_height_m = 0.15\n");
    let m = stale_message(GroundTruth::load(&changed, &g));
    assert!(m.contains("suite"), "{m}");
}

#[test]
fn a_scene_that_never_came_to_rest_holds_no_ground_truth_and_the_report_gives_the_ceiling() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 50 ms is not enough for anything to come to rest.
    let (suite, g) = mesh_suite(
        d,
        "[physics]\nsettle_max_s = 0.05\nsettle_assist_after_s = 1.0\n",
    );
    label_ground_truth(&suite, &g, d, 8);
    let gt = GroundTruth::load(&suite, &g).unwrap();
    let s = &gt.scenes[0];
    assert!(s.positives.is_empty(), "{:?}", s.positives);
    assert!(
        s.excluded
            .as_deref()
            .unwrap_or("")
            .contains("did not come to rest"),
        "{:?}",
        s.excluded
    );
    assert_eq!(gt.graspable(), 0);

    let out = graspsim(
        &[
            "run",
            "s.toml",
            "--detector",
            "antipodal",
            "--no-record",
            "--out",
            "o",
        ],
        d,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("graspable scenes (a ground-truth grasp holds): 0 of 1"),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/report.json")).unwrap()).unwrap();
    let all = report["rows"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(all["ceiling_pct"], 0.0);
    assert_eq!(report["scenes"][0]["success"], false);
}

#[test]
fn try_goes_down_the_run_path_and_records_no_made_up_rectangle_for_a_world_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (suite, g) = mesh_suite(d, "");
    let cache = MeshCache::default();
    let scene = suite.scene("cube").unwrap();
    let path = d.join("t.mcap");
    let pose = graspsim::grasp::GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: None,
        frame: None,
    };
    let tried = try_grasp(
        &suite,
        scene,
        &g,
        &cache,
        GivenGrasp::World(pose),
        Some((&path, "test")),
    )
    .unwrap();
    assert!(tried.outcome.success, "{:?}", tried.outcome);
    let rec = Recording::open(&path).unwrap();
    let trials = rec.trials().unwrap();
    assert_eq!(trials.len(), 1);
    assert_eq!(
        trials[0].grasp, None,
        "no rectangle is made up for a world grasp"
    );
    assert_eq!(trials[0].rectangle, None);
    assert_eq!(trials[0].grasp_world, pose);
    // The same trial without recording: the same outcome (one path, observed or not).
    let plain = try_grasp(&suite, scene, &g, &cache, GivenGrasp::World(pose), None).unwrap();
    assert_eq!(plain.outcome.reason, tried.outcome.reason);
    assert_eq!(
        plain.outcome.lift_m.to_bits(),
        tried.outcome.lift_m.to_bits()
    );

    // A scene whose object falls off the table is refused by try as by run.
    std::fs::write(
        d.join("off.toml"),
        "name = \"off\"\n[[scenes]]\nname = \"edge\"\n[[scenes.objects]]\nshape = \"sphere\"\n\
         radius_m = 0.03\nx_m = 0.33\n",
    )
    .unwrap();
    let out = graspsim(
        &[
            "try",
            "off.toml",
            "--scene",
            "edge",
            "--world",
            "0,0,0,0.07",
            "--gripper",
            "parallel_jaw.toml",
        ],
        d,
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fell off"), "{err}");
}

#[test]
fn replay_refuses_files_that_are_not_mcap_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let png =
        std::fs::read(repo("models/graspingnet.curves.png")).unwrap_or(b"\x89PNG\r\n".to_vec());
    for (name, bytes, needle) in [
        ("empty.mcap", Vec::new(), "empty"),
        ("cut.mcap", b"\x89MC".to_vec(), "magic"),
        ("image.mcap", png, "not an MCAP file"),
    ] {
        std::fs::write(d.join(name), &bytes).unwrap();
        let out = graspsim(&["replay", name, "--list"], d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: exited 0");
        assert!(err.contains(needle), "{name}: {err}");
    }
}
