//! graspsim against independent simulators: the small cross-check (tools/crosscheck/) runs the
//! same grasps on the same objects in PyBullet (and MuJoCo, where the `mujoco` package is
//! installed) and must agree at least as often as it did when the physics was last changed, less
//! 5 points (docs/physics.md, "Physics you can trust").

mod common;

/// Agreement of the small set with PyBullet (84 grasps on 14 objects: 96.4 % when measured on
/// physics revision 5 with resting poses checked; 95.2 % before), less 5 points.
const MIN_AGREEMENT_PCT: f64 = 91.4;
/// graspsim against both references on the grasps where they agree (74 of the 84: 97.3 % when
/// measured), less 5 points.
const MIN_CONSENSUS_AGREEMENT_PCT: f64 = 92.3;

/// The Python that `GRASPSIM_PYTHON` names, when it has pybullet (on CI it must).
fn python_with_pybullet() -> Option<String> {
    let Ok(python) = std::env::var("GRASPSIM_PYTHON") else {
        common::skipped("GRASPSIM_PYTHON not set: the PyBullet cross-check is left to .ci/run");
        return None;
    };
    let has_pybullet = std::process::Command::new(&python)
        .args(["-c", "import pybullet, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_pybullet {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI's Python ({python}) lacks pybullet: .ci/run installs it"
        );
        common::skipped(&format!(
            "{python} has no pybullet: the cross-check is left to .ci/run"
        ));
        return None;
    }
    Some(python)
}

/// Runs the small cross-check with `args` into a fresh folder; it must succeed.
fn small_crosscheck(python: &str, args: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(python)
        .arg(common::repo("tools/crosscheck/crosscheck.py"))
        .args([
            "--small",
            "--graspsim",
            env!("CARGO_BIN_EXE_graspsim"),
            "--out",
        ])
        .arg(dir.path())
        .args(args)
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    dir
}

fn report_of(dir: &tempfile::TempDir) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.path().join("report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_small_crosscheck_agrees_with_pybullet() {
    let Some(python) = python_with_pybullet() else {
        return;
    };
    let has_mujoco = std::process::Command::new(&python)
        .args(["-c", "import mujoco"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        has_mujoco || std::env::var_os("CI").is_none(),
        "CI's Python ({python}) lacks mujoco: .ci/run installs it"
    );
    let min = MIN_AGREEMENT_PCT.to_string();
    let mut args = vec!["--min-agreement", min.as_str()];
    if has_mujoco {
        args.push("--mujoco");
    }
    let report = report_of(&small_crosscheck(&python, &args));
    assert!(report["grasps"].as_u64().unwrap() >= 60, "{report}");
    assert!(report["agreement_pct"].as_f64().unwrap() >= MIN_AGREEMENT_PCT);
    if has_mujoco {
        let mj = &report["mujoco"];
        let consensus = &mj["graspsim_vs_consensus"];
        assert!(
            consensus["grasps"].as_u64().unwrap() >= 40,
            "the two references agree on too few grasps to judge by: {mj}"
        );
        let pct = consensus["agreement_pct"].as_f64().unwrap();
        assert!(
            pct >= MIN_CONSENSUS_AGREEMENT_PCT,
            "graspsim agrees with PyBullet and MuJoCo, where they agree, on {pct:.1} % \
             (at least {MIN_CONSENSUS_AGREEMENT_PCT} %)"
        );
    }
}

/// The small set with every object's mass and friction drawn and every other centre of mass
/// moved (`--properties`: 102 grasps on 17 objects, 96.1 % against PyBullet when measured on physics
/// revision 5 with resting poses checked; 95.1 % before, 90.2 % on revision 3 without the thin
/// parts' PyBullet margin), less 5 points.
const MIN_PROPERTIES_AGREEMENT_PCT: f64 = 91.1;

#[test]
fn the_small_crosscheck_across_properties_reports_each_stratum() {
    let Some(python) = python_with_pybullet() else {
        return;
    };
    let dir = small_crosscheck(&python, &["--properties"]);
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    let report = report_of(&dir);
    assert!(
        report["agreement_pct"].as_f64().unwrap() >= MIN_PROPERTIES_AGREEMENT_PCT,
        "{report}"
    );
    // The objects carry drawn properties: masses and frictions spread, centres of mass moved,
    // the thin parts in.
    let lines: Vec<serde_json::Value> = read("objects.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let frictions: Vec<f64> = lines
        .iter()
        .map(|l| l["friction"].as_f64().unwrap())
        .collect();
    assert!(frictions.iter().any(|f| *f < 0.5) && frictions.iter().any(|f| *f > 0.75));
    assert!(
        lines
            .iter()
            .filter(|l| l["com_offset_m"].is_array())
            .count()
            >= 5
    );
    assert!(lines.iter().any(|l| l["id"] == "thin-card"));
    // Every grasp falls in one stratum, and the strata span several mass and friction bins.
    let strata = report["strata"].as_array().unwrap();
    let grasps: u64 = strata.iter().map(|c| c["grasps"].as_u64().unwrap()).sum();
    assert_eq!(grasps, report["grasps"].as_u64().unwrap());
    assert!(strata.len() >= 4, "{strata:?}");
}

/// The small set with the real Robotiq 2F-85 (`--hand`): both references load its description
/// themselves (gears, equalities for the mimics; PyBullet through its URDF reader, which keeps
/// the joints' limits) and run the grasps graspsim ran. Measured with the physics and hand of
/// this revision (5: two hulls meet at the separating axes' depth; resting poses checked):
/// 86.9 % against PyBullet, 94.4 % against both references where they agree, the references
/// 84.5 % with each other (before the resting-pose check 85.7, 94.3 and 83.3 %; with PyBullet's
/// fingers unlimited 79.8, 90.1 and 84.5 %); each less 5 points.
const MIN_2F85_AGREEMENT_PCT: f64 = 81.9;
const MIN_2F85_CONSENSUS_PCT: f64 = 89.4;
const MIN_2F85_REFERENCES_PCT: f64 = 79.5;

#[test]
fn the_small_crosscheck_runs_the_real_2f85_in_both_references() {
    let Some(python) = python_with_pybullet() else {
        return;
    };
    let has_deps = std::process::Command::new(&python)
        .args(["-c", "import mujoco, scipy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_deps {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI's Python ({python}) lacks mujoco or scipy: .ci/run installs them"
        );
        return;
    }
    let hand = common::repo("robots/robotiq_2f85_ros.toml");
    let dir = small_crosscheck(&python, &["--mujoco", "--hand", hand.to_str().unwrap()]);
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    let report = report_of(&dir);
    // graspsim said where it put the hand and how it drove it, grasp by grasp.
    let rows: Vec<serde_json::Value> = read("graspsim.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(rows.len() >= 60, "{}", rows.len());
    for r in &rows {
        assert_eq!(
            r["hand"]["finger_joints"][0], "robotiq_85_left_knuckle_joint",
            "{r}"
        );
    }
    let pct = |v: &serde_json::Value| v["agreement_pct"].as_f64().unwrap();
    let mj = &report["mujoco"];
    assert!(pct(&report) >= MIN_2F85_AGREEMENT_PCT, "{report}");
    assert!(
        pct(&mj["graspsim_vs_consensus"]) >= MIN_2F85_CONSENSUS_PCT,
        "{mj}"
    );
    assert!(
        pct(&mj["pybullet_vs_mujoco"]) >= MIN_2F85_REFERENCES_PCT,
        "{mj}"
    );
}

/// A cube stood exactly on a corner under its centre of mass: PyBullet's own settling calls that
/// at rest (still by every velocity test), a balance no real cube keeps. The cross-check's
/// resting poses must be rests: `Bullet.rest` tips it off the corner onto a face, and
/// `balanced_on_a_point` tells a corner or an edge from a face (and leaves a ball alone).
const BALANCED_CUBE: &str = r#"
import json, math, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import crosscheck as cc
h = 0.02
geo = {"id": "cube", "mass_kg": 0.2, "friction": 0.8, "center_of_mass_m": [0, 0, 0],
       "principal_inertia_kgm2": [5.3e-5] * 3, "inertia_frame": [0, 0, 0, 1],
       "parts": [{"kind": "hull", "points_m": [[x * h, y * h, z * h] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]}]}
axis = np.cross([1, 1, 1], [0, 0, -1]) / math.sqrt(2)
turn = math.acos(-1 / math.sqrt(3))
on_corner = {"position_m": [0, 0, h * math.sqrt(3)], "orientation": [*(axis * math.sin(turn / 2)), math.cos(turn / 2)]}
edge_turn = math.pi / 4
on_edge = {"position_m": [0, 0, h * math.sqrt(2)], "orientation": [math.sin(edge_turn / 2), 0, 0, math.cos(edge_turn / 2)]}
on_face = {"position_m": [0, 0, h], "orientation": [0, 0, 0, 1]}
ball = {"parts": [{"kind": "ball", "center_m": [0, 0, 0], "radius_m": h}]}
sim = cc.Bullet()
sim.reset_world()
sim.add_object(geo, on_corner)
settled = sim.settle()
plain = cc.balanced_on_a_point(geo, sim.body_pose())
sim.reset_world()
sim.add_object(geo, on_corner)
rest, at_rest = sim.rest(geo)
print(json.dumps({"corner": cc.balanced_on_a_point(geo, on_corner), "edge": cc.balanced_on_a_point(geo, on_edge),
                  "face": cc.balanced_on_a_point(geo, on_face), "ball": cc.balanced_on_a_point(ball, on_face),
                  "plain_settle_at_rest": settled, "plain_settle_balanced": plain,
                  "rest": at_rest, "rest_balanced": cc.balanced_on_a_point(geo, rest),
                  "rest_height_m": rest["position_m"][2]}))
"#;

#[test]
fn the_crosscheck_tips_a_cube_balanced_on_a_corner_onto_a_face() {
    let Some(python) = python_with_pybullet() else {
        return;
    };
    let out = std::process::Command::new(&python)
        .args(["-c", BALANCED_CUBE])
        .arg(common::repo("tools/crosscheck"))
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(r["corner"], true, "{r}");
    assert_eq!(r["edge"], true, "{r}");
    assert_eq!(r["face"], false, "{r}");
    assert_eq!(r["ball"], false, "{r}");
    // What the check is for: PyBullet alone calls the corner a rest.
    assert_eq!(r["plain_settle_at_rest"], true, "{r}");
    assert_eq!(r["plain_settle_balanced"], true, "{r}");
    assert_eq!(r["rest"], true, "{r}");
    assert_eq!(r["rest_balanced"], false, "{r}");
    // On a face: its centre half a side up, plus Bullet's ~1 mm margin.
    let z = r["rest_height_m"].as_f64().unwrap();
    assert!((0.0195..0.0225).contains(&z), "{r}");
}
