//! Labelling by physics: Cornell output that reads back, determinism over thread counts and
//! re-execution, resuming, and scenes that cannot be labelled.

mod common;
use common::gripper;

use std::path::Path;

use graspsim::cornell::Dataset;
use graspsim::label::truth::PHYSICS_REVISION;
use graspsim::label::{self, LabelSettings, Labelled, SceneRecord};
use graspsim::scene::{MeshCache, Suite};

/// A cube and a lying cylinder, one per scene.
const SMALL: &str = r#"name = "small"
seed = 5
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
radius_m = 0.02
height_m = 0.1
roll_deg = 90
yaw_deg = -20
"#;

fn suite(dir: &Path, text: &str) -> Suite {
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    Suite::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn label_with(threads: usize, suite: &Suite, out: &Path, settings: &LabelSettings) -> Labelled {
    common::on_threads(threads, || {
        label::label_suite(
            suite,
            &gripper(),
            &MeshCache::default(),
            out,
            settings,
            &graspsim::util::Silent,
        )
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The record without wall-clock times, which are the only thing allowed to differ.
fn timeless(r: &SceneRecord) -> String {
    let mut r = r.clone();
    r.wall_s = 0.0;
    for c in &mut r.candidates {
        c.outcome.wall_ms = 0.0;
    }
    serde_json::to_string(&r).unwrap()
}

#[test]
fn labels_read_back_repeat_over_thread_counts_and_hold_again() {
    let tmp = tempfile::tempdir().unwrap();
    let s = suite(tmp.path(), SMALL);
    let settings = LabelSettings::new(16, 3);
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    let a = label_with(1, &s, &one, &settings);
    let b = label_with(2, &s, &two, &settings);
    assert_eq!(a.records.len(), 2);
    for (ra, rb) in a.records.iter().zip(&b.records) {
        assert_eq!(timeless(ra), timeless(rb), "scene {}", ra.scene);
        for f in ["cpos.txt", "cneg.txt", "r.png", "d.tiff", "mask.png"] {
            let name = format!("{}{f}", label::sample_id(ra.index));
            assert_eq!(
                std::fs::read(one.join(&name)).unwrap(),
                std::fs::read(two.join(&name)).unwrap(),
                "{name}"
            );
        }
    }
    // Both kinds of candidate were drawn and the cube has grasps that hold.
    let cube = &a.records[0];
    assert_eq!(cube.candidates.len(), 16);
    assert_eq!(
        cube.candidates
            .iter()
            .filter(|c| c.kind == label::CandidateKind::Uniform)
            .count(),
        4
    );
    assert!(!cube.positives.is_empty());
    assert!(a.stats.successes > 0 && a.stats.successes < a.stats.candidates);

    // The Cornell files read back through our reader, group and rectangles intact.
    let ds = Dataset::open(&one).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ds.samples.len(), 2);
    for (sample, rec) in ds.samples.iter().zip(&a.records) {
        assert_eq!(sample.group.as_deref(), Some(rec.scene.as_str()));
        // The camera's height travels with the sample (training turns depth into height with it).
        assert_eq!(sample.camera_height_m, Some(rec.camera.height_m));
        assert_eq!(sample.positives.len(), rec.positives.len());
        let failures = rec.candidates.iter().filter(|c| !c.outcome.success).count();
        assert_eq!(sample.negatives.len(), failures);
        for (p, q) in sample.positives.iter().zip(&rec.positives) {
            assert!(
                (p.x - q.x).abs() < 0.02 && (p.w - q.w).abs() < 0.02,
                "{p:?} {q:?}"
            );
            assert!(graspsim::grasp::angle_diff_deg(p.theta_deg, q.theta_deg) < 0.1);
        }
    }

    // Every labelled positive, executed again on a freshly prepared scene, holds the same way.
    let g = gripper();
    for rec in &a.records {
        let scene = s.scene(&rec.scene).unwrap();
        let prepared = graspsim::pipeline::prepare(&s, scene, &MeshCache::default(), None).unwrap();
        assert_eq!(prepared.world.object_poses(), rec.settled_poses);
        for p in &rec.positives {
            let pose = prepared.camera.grasp_pose(p);
            let mut again = graspsim::pipeline::execute(&prepared, &g, &pose, &s.spec.trial);
            assert!(again.success, "{}: {p:?} → {again:?}", rec.scene);
            let first = rec
                .candidates
                .iter()
                .find(|c| c.grasp == *p)
                .unwrap()
                .outcome
                .clone();
            again.final_poses.clear();
            again.wall_ms = first.wall_ms;
            assert_eq!(again, first);
        }
    }
}

#[test]
fn a_finished_folder_is_resumed_and_an_interrupted_sample_is_not_read() {
    let tmp = tempfile::tempdir().unwrap();
    let s = suite(tmp.path(), SMALL);
    let out = tmp.path().join("out");
    let settings = LabelSettings::new(4, 1);
    let first = label_with(2, &s, &out, &settings);
    let again = label_with(2, &s, &out, &settings);
    assert_eq!((again.stats.resumed, again.stats.labelled), (2, 2));
    assert_eq!(
        timeless(&first.records[1]),
        timeless(&again.records[1]),
        "resumed records are the ones on disk"
    );
    // Other settings are refused rather than mixed into the folder.
    let bar = graspsim::util::Silent;
    let e = label::label_suite(
        &s,
        &gripper(),
        &MeshCache::default(),
        &out,
        &LabelSettings::new(5, 1),
        &bar,
    )
    .err()
    .expect("mismatched settings are an error")
    .to_string();
    assert!(e.contains("other settings"), "{e}");
    // So is other physics, a code default included: the labels would describe another experiment.
    let mut other = s.clone();
    other.spec.physics.solver_iterations += 1;
    let e = label::label_suite(
        &other,
        &gripper(),
        &MeshCache::default(),
        &out,
        &settings,
        &bar,
    )
    .err()
    .expect("other physics is an error")
    .to_string();
    assert!(e.contains("physics"), "{e}");
    // And a folder an older build labelled, its physics code different under the same settings.
    let manifest = out.join("label.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
    old["inputs"]["physics_revision"] = serde_json::json!(PHYSICS_REVISION - 1);
    std::fs::write(&manifest, serde_json::to_string(&old).unwrap()).unwrap();
    let e = label::label_suite(&s, &gripper(), &MeshCache::default(), &out, &settings, &bar)
        .err()
        .expect("another physics revision is an error")
        .to_string();
    assert!(e.contains("physics revision"), "{e}");
    std::fs::write(&manifest, text).unwrap();

    // A scene whose scene.json is missing (the run stopped while writing it) is not a sample,
    // and the next run labels it again.
    std::fs::remove_file(out.join("pcd0001.scene.json")).unwrap();
    let ds = Dataset::open(&out).unwrap();
    assert_eq!(ds.samples.len(), 1);
    let redo = label_with(1, &s, &out, &settings);
    assert_eq!((redo.stats.resumed, redo.stats.labelled), (1, 2));
    assert_eq!(Dataset::open(&out).unwrap().samples.len(), 2);
}

#[test]
fn a_scene_that_falls_off_the_table_is_skipped_and_leaves_no_files() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!(
        "{SMALL}[[scenes]]\nname = \"edge\"\n[[scenes.objects]]\nshape = \"sphere\"\n\
         radius_m = 0.03\nx_m = 0.33\ny_m = 0.0\n"
    );
    let mut s = suite(tmp.path(), &text);
    s.scenes.remove(1);
    let out = tmp.path().join("out");
    let l = label_with(2, &s, &out, &LabelSettings::new(4, 1));
    assert_eq!(l.stats.skipped.len(), 1, "{:?}", l.stats);
    assert_eq!(l.stats.skipped[0].scene, "edge");
    assert!(l.stats.skipped[0].reason.contains("fell off"));
    let edge = label::sample_id(s.scenes[1].index);
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with(&edge)));
}

#[test]
fn shards_labelled_into_one_folder_equal_one_unsharded_labelling() {
    use graspsim::scene::suite::Shard;
    let tmp = tempfile::tempdir().unwrap();
    let s = suite(tmp.path(), SMALL);
    let settings = LabelSettings::new(6, 3);
    let whole = label_with(2, &s, &tmp.path().join("whole"), &settings);
    let parts = tmp.path().join("parts");
    let a = label_with(1, &s.shard(Shard::new(0, 2).unwrap()), &parts, &settings);
    let b = label_with(1, &s.shard(Shard::new(1, 2).unwrap()), &parts, &settings);
    assert_eq!((a.records.len(), b.records.len()), (1, 1));
    assert!(parts.join("label-stats.shard-000-of-002.json").is_file());
    assert!(parts.join("label-stats.shard-001-of-002.json").is_file());
    // The unsharded command afterwards finds every scene done and has the same records.
    let resumed = label_with(2, &s, &parts, &settings);
    let t = |l: &Labelled| l.records.iter().map(timeless).collect::<Vec<_>>();
    assert_eq!(t(&resumed), t(&whole));
}
