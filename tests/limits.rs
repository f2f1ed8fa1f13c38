//! Nothing silently wrong: a grasp no hand can make is an error naming the limit (or, for an
//! opening past the stroke, run at the hand's widest and said so); the relabel hint carries the
//! flags that made the labels differ and, followed, mends the run; the bundled hand is found
//! from any folder; a TCP behind the palm is a warning.

mod common;
use common::{graspsim, repo};

use std::path::Path;

const CUBE: &str = "name = \"t\"\n[[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\n";

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn grasps_no_hand_can_make_name_the_limit_and_a_wide_opening_says_it_was_narrowed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), CUBE).unwrap();
    for (world, needle) in [
        ("5,5,0,0.05", "off the table"),
        ("-1e30,0,0,0.05", "-1e30"),
        ("0,0.31,0,0.05", "±0.3"),
    ] {
        let arg = format!("--world={world}");
        let out = graspsim(&["try", "s.toml", "--scene", "cube", &arg], d);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{world}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{world}: {err}"
        );
    }
    // A rectangle with a negative opening is named in its own terms, not as a world grasp.
    let out = graspsim(
        &[
            "try",
            "s.toml",
            "--scene",
            "cube",
            "--grasp",
            "111,111,20,20,-5",
        ],
        d,
    );
    let err = stderr(&out);
    assert!(
        err.contains("w = -5 px") && !err.contains("GraspPose"),
        "{err}"
    );
    // 0.5 m on an 80 mm hand: run at 80 mm, and the answer says so.
    let out = graspsim(
        &["try", "s.toml", "--scene", "cube", "--world", "0,0,0,0.5"],
        d,
    );
    common::assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let opening = v["grasp"]["opening_m"].as_f64().unwrap();
    assert!((opening - 0.08).abs() < 1e-4, "{v}");
    assert!(
        v["note"]
            .as_str()
            .unwrap()
            .contains("wider than the hand opens"),
        "{v}"
    );
    // Within the stroke: no note.
    let out = graspsim(
        &["try", "s.toml", "--scene", "cube", "--world", "0,0,0,0.07"],
        d,
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("note").is_none(), "{v}");
}

#[test]
fn the_relabel_hint_carries_the_gripper_and_following_it_mends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("mine.toml"),
        CUBE.replace(
            "name = \"t\"\n",
            "name = \"mine\"\nground_truth = \"gt.json\"\n",
        ),
    )
    .unwrap();
    let pivot = repo("robots/pivot_jaw.toml");
    let pivot = pivot.to_str().unwrap();
    common::assert_succeeded(&graspsim(
        &[
            "label",
            "mine.toml",
            "--out",
            "labels",
            "--candidates",
            "8",
            "--update-ground-truth",
        ],
        d,
    ));
    let run = |d: &Path| {
        graspsim(
            &[
                "run",
                "mine.toml",
                "--gripper",
                pivot,
                "--detector",
                "antipodal",
                "--no-record",
                "--out",
                "o",
            ],
            d,
        )
    };
    let out = run(d);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    let start = err.find("`graspsim label").expect("a command to run") + 1;
    let command = &err[start..start + err[start..].find('`').unwrap()];
    assert!(
        command.contains(&format!("--gripper {pivot}")) && command.contains("--candidates 8"),
        "{command}"
    );
    let args: Vec<&str> = command.split_whitespace().skip(1).collect();
    common::assert_succeeded(&graspsim(&args, d));
    common::assert_succeeded(&run(d));
}

#[test]
fn the_bundled_hand_is_found_from_any_folder() {
    // Run from a folder with no robots/ in it: the default hand comes from graspsim's checkout.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), CUBE).unwrap();
    let out = graspsim(
        &["try", "s.toml", "--scene", "cube", "--world", "0,0,0,0.07"],
        d,
    );
    common::assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"]["reason"], "held", "{v}");
}

#[test]
fn a_tcp_behind_the_palm_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(
        repo("robots/parallel_jaw.urdf"),
        d.join("parallel_jaw.urdf"),
    )
    .unwrap();
    let config = std::fs::read_to_string(repo("robots/parallel_jaw.toml")).unwrap();
    let tcp = config
        .lines()
        .find(|l| l.starts_with("tcp_m"))
        .expect("the bundled config states tcp_m");
    std::fs::write(
        d.join("behind.toml"),
        config.replace(tcp, "tcp_m = [0.0, 0.0, 0.2]"),
    )
    .unwrap();
    let g = graspsim::gripper::Gripper::load(
        &d.join("behind.toml"),
        &[],
        &graspsim::scene::MeshCache::default(),
    )
    .unwrap();
    assert!(
        g.warnings.iter().any(|w| w.contains("behind the palm")),
        "{:?}",
        g.warnings
    );
    let bundled = graspsim::gripper::Gripper::load(
        &repo("robots/parallel_jaw.toml"),
        &[],
        &graspsim::scene::MeshCache::default(),
    )
    .unwrap();
    assert!(bundled.warnings.is_empty(), "{:?}", bundled.warnings);
}

#[test]
fn a_grasp_that_pushes_the_object_from_between_the_pads_is_pushed_away_not_slipped() {
    // A candidate `label` tried on `default`: the fingers close past a standing cylinder, one
    // pad pushing it aside, and meet (0.1 mm apart), the cylinder against one pad, nothing lifted.
    let out = graspsim(
        &[
            "try",
            "scenes/default.toml",
            "--scene",
            "cylinders-000",
            "--grasp",
            "97.06377,76.26193,11.837425,19.999998,80.0",
        ],
        &repo("."),
    );
    common::assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let o = &v["outcome"];
    assert_eq!(o["reason"], "pushed_away", "{v}");
    assert!(o["closing_width_m"].as_f64().unwrap() < 0.002, "{v}");
    assert!(o["lift_m"].as_f64().unwrap().abs() < 0.001, "{v}");
}
