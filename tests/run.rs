//! The main job on a small suite: ground truth from `label`, the same report with 1 and 2
//! threads, the report's rows agreeing with its scenes, and the regression check.

mod common;
use common::gripper;

use graspsim::gripper::Gripper;
use graspsim::label::{self, truth::GroundTruth, LabelSettings};
use graspsim::run::{self, report, RunConfig, SceneResult};
use graspsim::scene::{MeshCache, Suite};

const SUITE: &str = r#"name = "small"
seed = 9
ground_truth = "gt.json"
[[scenes]]
name = "cube"
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.04, 0.05]
yaw_deg = 30
mass_kg = 0.1
[[scenes]]
name = "wide"
[[scenes.objects]]
shape = "box"
size_m = [0.11, 0.1, 0.04]
"#;

fn run_with(threads: usize, suite: &Suite, g: &Gripper) -> Vec<SceneResult> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let cfg = RunConfig {
        detector: "antipodal".into(),
        top_k: 2,
        seed: 0,
    };
    let bar = indicatif::ProgressBar::hidden();
    pool.install(|| run::run_suite(suite, g, None, &cfg, &MeshCache::default(), &bar))
        .unwrap_or_else(|e| panic!("{e}"))
        .into_iter()
        .map(|(mut r, _)| {
            r.detect_ms = 0.0;
            r.trial_ms = 0.0;
            for e in &mut r.executed {
                e.outcome.wall_ms = 0.0;
            }
            r
        })
        .collect()
}

#[test]
fn a_run_repeats_over_thread_counts_and_its_report_adds_up() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, SUITE).unwrap();
    let suite = Suite::load(&path).unwrap();
    let g = gripper();
    // Without ground truth, the run says how to make it.
    let e = run::run_suite(
        &suite,
        &g,
        None,
        &RunConfig {
            detector: "antipodal".into(),
            top_k: 1,
            seed: 0,
        },
        &MeshCache::default(),
        &indicatif::ProgressBar::hidden(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("graspsim label"), "{e}");

    let settings = LabelSettings::new(12, 1);
    let labelled = label::label_suite(
        &suite,
        &g,
        &MeshCache::default(),
        &dir.path().join("labels"),
        &settings,
        &indicatif::ProgressBar::hidden(),
    )
    .unwrap();
    GroundTruth::from_records(&suite, &settings, &labelled.records)
        .save(&dir.path().join("gt.json"))
        .unwrap();

    let one = run_with(1, &suite, &g);
    let two = run_with(2, &suite, &g);
    assert_eq!(one, two);
    assert_eq!(one.len(), 2);
    // The cube is grasped; the 10 cm block is wider than the stroke every way.
    assert!(one[0].success, "{:?}", one[0]);
    assert!(!one[1].success && one[1].ground_truth_positives == 0);
    assert_eq!(one[0].executed.len(), 2);

    let rows = report::rows(&one);
    let all = rows.last().unwrap();
    assert_eq!((all.family.as_str(), all.scenes), ("all", 2));
    assert_eq!(all.physical_success_pct, 50.0);
    assert_eq!(
        all.both_pass + all.both_fail + all.rectangle_only + all.physics_only,
        2
    );
    assert_eq!(all.without_ground_truth, 1);

    // A baseline where both held: the cube still holds, the block newly fails, 50 points down.
    let make = |scenes: Vec<SceneResult>| report::Report {
        graspsim_version: "t".into(),
        git_commit: None,
        command_line: String::new(),
        suite: "small".into(),
        suite_hash: suite.hash.clone(),
        detector: "antipodal".into(),
        model: None,
        model_sha256: None,
        top_k: 2,
        seed: 0,
        rows: report::rows(&scenes),
        scenes,
    };
    let mut better = one.clone();
    better[1].success = true;
    let r = report::compare(&make(better), &make(one.clone()), 10.0);
    assert_eq!(r.newly_failing, vec!["wide".to_string()]);
    assert!(r.regressed && (r.drop_points - 50.0).abs() < 1e-4);
    assert!(!report::compare(&make(one.clone()), &make(one), 0.0).regressed);
}
