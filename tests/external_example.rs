//! The example external detectors — examples/detectors/depth_antipodal.py (numpy only) and
//! depth_antipodal.rs (the `image` and `serde_json` crates only) — run from
//! `run --detector external:…` and their grasps hold, as CI runs them.

mod common;
use common::{graspsim, gripper, label_ground_truth, repo};

use graspsim::scene::Suite;

const SUITE: &str = r#"name = "ext"
seed = 4
ground_truth = "gt.json"
[[scenes]]
name = "cube"
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.04, 0.05]
yaw_deg = 30
mass_kg = 0.1
[[scenes]]
name = "can"
[[scenes.objects]]
shape = "cylinder"
radius_m = 0.025
height_m = 0.08
mass_kg = 0.1
"#;

/// A Python with numpy: `GRASPSIM_PYTHON` (what `.ci/run` sets up), else `python3`.
fn python_with_numpy() -> Option<String> {
    let python = std::env::var("GRASPSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&python)
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(python)
}

#[test]
fn the_python_example_detector_runs_from_run_and_its_grasps_hold() {
    let Some(python) = python_with_numpy() else {
        assert!(
            std::env::var("CI").is_err(),
            "CI must provide a Python with numpy (GRASPSIM_PYTHON)"
        );
        common::skipped("no Python with numpy: the example detector is left to CI");
        return;
    };
    runs_and_holds(&format!(
        "external:{python} {}",
        repo("examples/detectors/depth_antipodal.py").display()
    ));
}

#[test]
fn the_rust_example_detector_runs_from_run_and_its_grasps_hold() {
    // `cargo test` builds the examples next to the test binaries: target/PROFILE/examples.
    let exe = std::env::current_exe().unwrap();
    let examples = exe.parent().unwrap().parent().unwrap().join("examples");
    let detector = examples.join(format!("depth_antipodal{}", std::env::consts::EXE_SUFFIX));
    assert!(
        detector.exists(),
        "{} not built: a whole `cargo test` builds the examples, or `cargo build --example \
         depth_antipodal`",
        detector.display()
    );
    runs_and_holds(&format!("external:{}", detector.display()));
}

/// `run` with `detector` on the cube and the can, top-2: both scenes hold.
fn runs_and_holds(detector: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), SUITE).unwrap();
    let suite = Suite::load(&d.join("s.toml")).unwrap();
    label_ground_truth(&suite, &gripper(), d, 8);
    let g = repo("robots/parallel_jaw.toml");
    let out = graspsim(
        &[
            "run",
            "s.toml",
            "--detector",
            detector,
            "--top-k",
            "2",
            "--gripper",
            g.to_str().unwrap(),
            "--no-record",
            "--out",
            "o",
        ],
        d,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/report.json")).unwrap()).unwrap();
    for s in report["scenes"].as_array().unwrap() {
        assert_eq!(s["grasps"].as_array().unwrap().len(), 2, "{s}");
        assert_eq!(s["success"], true, "{}: {}", s["scene"], s["executed"]);
    }
}
