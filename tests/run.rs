//! The main job on a small suite: ground truth from `label`, the same report with 1 and 2
//! threads, the report's rows agreeing with its scenes, and the regression check.

mod common;
use common::gripper;

use graspsim::gripper::Gripper;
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
    let cfg = RunConfig {
        detector: "antipodal".into(),
        top_k: 2,
        seed: 0,
        ..RunConfig::default()
    };
    common::run_untimed(suite, g, &cfg, threads)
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
            ..RunConfig::default()
        },
        &MeshCache::default(),
        &graspsim::util::Silent,
        None,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("graspsim label"), "{e}");

    common::label_ground_truth(&suite, &g, dir.path(), 12);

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
    // By property: the 100 g cube and the 220 g block (500 kg/m³) fall in two mass bins, and
    // both in one friction bin (0.8).
    assert_eq!(one[0].mass_kg.map(|m| (m * 1000.0).round()), Some(100.0));
    let by = report::property_rows(&one);
    let names: Vec<(&str, usize)> = by.iter().map(|r| (r.family.as_str(), r.scenes)).collect();
    assert_eq!(
        names,
        [
            ("mass 50–150 g", 1),
            ("mass 150–400 g", 1),
            ("friction ≥ 0.7", 2)
        ]
    );
    assert_eq!(by[0].physical_success_pct, 100.0);
    assert_eq!(by[1].physical_success_pct, 0.0);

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
        by_property: report::property_rows(&scenes),
        scenes,
        interrupted: false,
        recording: None,
        shard: None,
        recordings: Vec::new(),
        max_failures: None,
        sampling: None,
    };
    let mut better = one.clone();
    better[1].success = true;
    let r = report::compare(&make(better), &make(one.clone()), 10.0);
    assert_eq!(r.newly_failing, vec!["wide".to_string()]);
    assert!(r.regressed && (r.drop_points - 50.0).abs() < 1e-4);
    assert!(!report::compare(&make(one.clone()), &make(one), 0.0).regressed);
}

/// Labels the small suite into `dir` (ground truth `gt.json` beside it) and loads it.
fn labelled_suite(dir: &std::path::Path, g: &Gripper) -> Suite {
    let path = dir.join("s.toml");
    std::fs::write(&path, SUITE).unwrap();
    let suite = Suite::load(&path).unwrap();
    common::label_ground_truth(&suite, g, dir, 12);
    suite
}

#[test]
fn a_recorded_run_decodes_on_every_channel_and_agrees_with_its_report() {
    use foxglove::messages::{
        CompressedImage, FrameTransforms, ImageAnnotations, Log, RawImage, SceneUpdate,
    };
    use foxglove::Decode;
    use graspsim::record::{read::Recording, PsoMessage, Topic, TrialRecord};

    let dir = tempfile::tempdir().unwrap();
    let g = gripper();
    labelled_suite(dir.path(), &g);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args([
            "run", "s.toml", "--top-k", "2", "--out", "out", "--jobs", "2",
        ])
        .arg("--gripper")
        .arg(common::repo("robots/parallel_jaw.toml"))
        .arg("--model")
        .arg(common::repo("models/graspingnet.safetensors"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let report: report::Report =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    let path = dir.path().join("out/run.mcap");
    assert!(!dir.path().join("out/run.mcap.part").exists());
    // The file is valid for the mcap crate's own reader, summary and all.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.channels.len(), Topic::ALL.len());
    let stream_count = mcap::MessageStream::new(&bytes)
        .unwrap()
        .inspect(|m| assert!(m.is_ok()))
        .count();

    let rec = Recording::open(&path).unwrap();
    assert!(rec.complete && rec.truncated.is_none());
    assert_eq!(rec.messages.len(), stream_count);
    let meta = &rec.metadata["graspsim"];
    for key in [
        "graspsim_version",
        "git_commit",
        "suite_sha256",
        "model_sha256",
        "command_line",
    ] {
        assert!(meta.contains_key(key), "metadata lacks {key}");
    }
    assert_eq!(meta["suite_sha256"], report.suite_hash);
    assert_eq!(meta["model_sha256"], report.model_sha256.clone().unwrap());
    assert!(rec.attachments.iter().any(|a| a.name == "suite.toml"));

    for topic in Topic::ALL {
        let msgs: Vec<_> = rec.on(topic.name()).collect();
        assert!(!msgs.is_empty(), "{} is empty", topic.name());
        for m in msgs {
            let d = m.data.as_slice();
            match topic {
                Topic::CameraRgb => {
                    let img = CompressedImage::decode(d).unwrap();
                    assert_eq!(img.format, "png");
                    let png = image::load_from_memory(&img.data).unwrap();
                    assert_eq!((png.width(), png.height()), (224, 224));
                }
                Topic::CameraDepth => {
                    let img = RawImage::decode(d).unwrap();
                    assert_eq!(img.encoding, "32FC1");
                    assert_eq!(img.data.len(), (img.step * img.height) as usize);
                }
                Topic::Annotations => {
                    let a = ImageAnnotations::decode(d).unwrap();
                    assert!(!a.points.is_empty());
                }
                Topic::World => {
                    let u = SceneUpdate::decode(d).unwrap();
                    // The table, an object and the gripper's palm and two fingers.
                    assert_eq!(u.entities.len(), 5);
                    assert!(u.entities.iter().any(|e| e.id == "gripper/palm"));
                }
                Topic::Tf => {
                    let t = FrameTransforms::decode(d).unwrap();
                    assert_eq!(t.transforms.len(), 5);
                }
                Topic::Pso => {
                    let p: PsoMessage = serde_json::from_slice(d).unwrap();
                    assert!(!p.step.particles.is_empty());
                }
                Topic::Trial => {
                    serde_json::from_slice::<TrialRecord>(d).unwrap();
                }
                Topic::Log => {
                    assert!(!Log::decode(d).unwrap().message.is_empty());
                }
                Topic::CameraCalibration => unreachable!("not in Topic::ALL"),
            }
        }
        let info = rec
            .channels
            .values()
            .find(|c| c.topic == topic.name())
            .unwrap();
        if info.message_encoding == "json" {
            let schema: serde_json::Value = serde_json::from_slice(&info.schema).unwrap();
            assert_eq!(info.schema_encoding, "jsonschema");
            assert!(schema["properties"].is_object(), "{}", info.topic);
        } else {
            assert!(
                info.schema_name.starts_with("foxglove."),
                "{}",
                info.schema_name
            );
        }
    }

    // /world runs at 30 Hz or more through every trial, and log time never goes back.
    let times: Vec<u64> = rec.on("/world").map(|m| m.log_time_ns).collect();
    let gaps: Vec<u64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d < 400_000_000)
        .collect();
    assert!(gaps.iter().all(|&d| d > 0 && d <= 34_000_000), "{gaps:?}");
    assert!(rec
        .messages
        .windows(2)
        .all(|w| w[0].log_time_ns <= w[1].log_time_ns));

    // A reader that is not ours: Python's mcap with mcap-protobuf-support, which .ci/run sets up
    // and names in GRASPSIM_PYTHON.
    match std::env::var("GRASPSIM_PYTHON") {
        Ok(python) => {
            let out = std::process::Command::new(python)
                .arg(common::repo(".ci/read_mcap.py"))
                .arg(&path)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{text}{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(text.contains("messages decoded by Python mcap"), "{text}");
        }
        Err(_) => common::skipped("GRASPSIM_PYTHON not set: the Python reader is left to .ci/run"),
    }

    // /trial says what report.json says, trial by trial, in the same order.
    let trials = rec.trials().unwrap();
    let executed: Vec<_> = report
        .scenes
        .iter()
        .flat_map(|s| s.executed.iter().map(move |e| (s, e)))
        .collect();
    assert_eq!(trials.len(), executed.len());
    assert_eq!(trials.len(), 4);
    for (t, (s, e)) in trials.iter().zip(&executed) {
        assert_eq!((t.scene.as_str(), t.rank), (s.scene.as_str(), e.rank));
        assert_eq!(t.grasp, Some(e.grasp));
        assert_eq!(t.outcome, e.outcome);
        assert_eq!(t.scene_success, s.success);
        assert!(!t.outcome.final_poses.is_empty());
    }
    // The scene's rectangle metric is the multigrasp one: any of its executed rectangles passes.
    for s in &report.scenes {
        let any = trials
            .iter()
            .filter(|t| t.scene == s.scene)
            .any(|t| t.rectangle.is_some_and(|r| r.pass));
        assert_eq!(any, s.rectangle.is_some_and(|r| r.pass), "{}", s.scene);
    }
}

#[test]
fn ctrl_c_stops_a_run_that_then_reports_and_records_what_it_finished() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let child = spawn_unseen_run(&dir, &out_dir, "3", std::process::Stdio::piped());
    // Interrupt once the first scene is in the recording.
    let part = out_dir.join("run.mcap.part");
    let first = std::fs::metadata(&part).map(|m| m.len()).unwrap_or(0);
    let t = std::time::Instant::now();
    while std::fs::metadata(&part).map(|m| m.len()).unwrap_or(0) <= first.max(60_000) {
        assert!(t.elapsed().as_secs() < 120, "no scene was recorded");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && !err.contains("panicked"),
        "{err}"
    );
    let report: report::Report =
        serde_json::from_slice(&std::fs::read(out_dir.join("report.json")).unwrap()).unwrap();
    assert!(report.interrupted);
    assert!(!report.scenes.is_empty() && report.scenes.len() < 64);
    let rec = graspsim::record::read::Recording::open(&out_dir.join("run.mcap")).unwrap();
    assert!(rec.complete);
    let executed: usize = report.scenes.iter().map(|s| s.executed.len()).sum();
    assert_eq!(rec.trials().unwrap().len(), executed);
}

const FIVE: &str = r#"name = "five"
seed = 3
ground_truth = "gt.json"
[[scenes]]
name = "box"
repeat = 3
[[scenes.generate]]
family = "boxes"
[[scenes]]
name = "cyl"
repeat = 2
[[scenes.generate]]
family = "cylinders"
"#;

/// Timings and command lines aside, a report as a JSON value.
fn without_timings(mut r: report::Report) -> serde_json::Value {
    for s in &mut r.scenes {
        s.detect_ms = 0.0;
        s.trial_ms = 0.0;
        for e in &mut s.executed {
            e.outcome.wall_ms = 0.0;
        }
    }
    for row in r.rows.iter_mut().chain(&mut r.by_property) {
        row.mean_detect_ms = 0.0;
        row.mean_trial_ms = 0.0;
    }
    let mut v = serde_json::to_value(&r).unwrap();
    for k in ["command_line", "recording", "recordings", "shard"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn four_shards_merged_equal_the_unsharded_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), FIVE).unwrap();
    let suite = Suite::load(&d.join("s.toml")).unwrap();
    let g = gripper();
    common::label_ground_truth(&suite, &g, d, 8);
    let grip = common::repo("robots/parallel_jaw.toml");
    let graspsim = |args: &[&str], env: &[(&str, &str)]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_graspsim"))
            .args(args)
            .arg("--gripper")
            .arg(&grip)
            .envs(env.iter().copied())
            .current_dir(d)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let run = ["run", "s.toml", "--detector", "antipodal", "--top-k", "2"];
    graspsim(&[&run[..], &["--out", "whole"]].concat(), &[]);
    // Shards from the flag, from Slurm's array variables and from an Indexed Job's.
    graspsim(
        &[&run[..], &["--out", "parts", "--shard", "0/4"]].concat(),
        &[],
    );
    graspsim(
        &[&run[..], &["--out", "parts", "--shard", "1/4"]].concat(),
        &[],
    );
    graspsim(
        &[&run[..], &["--out", "parts"]].concat(),
        &[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
    );
    graspsim(
        &[&run[..], &["--out", "parts"]].concat(),
        &[("JOB_COMPLETION_INDEX", "3"), ("GRASPSIM_SHARD_COUNT", "4")],
    );
    let read = |p: &str| -> report::Report {
        serde_json::from_slice(&std::fs::read(d.join(p)).unwrap()).unwrap()
    };
    let parts: Vec<report::Report> = (0..4)
        .map(|i| read(&format!("parts/shard-{i:03}-of-004/report.json")))
        .collect();
    // Round-robin: 5 scenes deal 2, 1, 1, 1.
    let sizes: Vec<usize> = parts.iter().map(|r| r.scenes.len()).collect();
    assert_eq!(sizes, vec![2, 1, 1, 1]);
    for (i, p) in parts.iter().enumerate() {
        assert!(d
            .join(format!("parts/shard-{i:03}-of-004/run.mcap"))
            .is_file());
        assert_eq!(p.shard.unwrap().index, i);
    }
    let merged = report::merge(parts.clone()).unwrap();
    assert_eq!(merged.recordings.len(), 4);
    let whole = read("whole/report.json");
    assert_eq!(without_timings(merged), without_timings(whole.clone()));
    // The merge command writes the same; a missing or doubled shard is refused.
    let paths: Vec<String> = (0..4)
        .map(|i| format!("parts/shard-{i:03}-of-004/report.json"))
        .collect();
    let mut args = vec!["merge"];
    args.extend(paths.iter().map(String::as_str));
    args.extend(["--out", "merged"]);
    let out = common::graspsim(&args, d);
    common::assert_succeeded(&out);
    assert_eq!(
        without_timings(read("merged/report.json")),
        without_timings(whole.clone())
    );
    // Its review page has every scene, with pictures read back from the shards' recordings.
    let page = std::fs::read_to_string(d.join("merged/report.html")).unwrap();
    assert_eq!(page.matches("<article class=\"card").count(), 5);
    let pictures: Vec<String> = std::fs::read_dir(d.join("merged/review"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        pictures
            .iter()
            .filter(|n| n.ends_with(".trial.png"))
            .count(),
        5
    );
    assert_eq!(pictures.len(), 10, "{pictures:?}");
    let e = report::merge(parts[..3].to_vec()).unwrap_err();
    assert!(e.0.contains("shard 3/4 is missing"), "{e}");
    let e = report::merge(vec![
        parts[0].clone(),
        parts[0].clone(),
        parts[2].clone(),
        parts[3].clone(),
    ])
    .unwrap_err();
    assert!(e.0.contains("given twice"), "{e}");
    let e = report::merge(vec![whole]).unwrap_err();
    assert!(e.0.contains("not a shard"), "{e}");
}

#[test]
fn a_run_killed_outright_leaves_a_recording_of_its_finished_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let mut child = spawn_unseen_run(&dir, &out_dir, "2", std::process::Stdio::null());
    let part = out_dir.join("run.mcap.part");
    let t = std::time::Instant::now();
    // Two scenes' worth of recording, then SIGKILL: no handler runs, nothing is closed.
    while std::fs::metadata(&part).map(|m| m.len()).unwrap_or(0) < 150_000 {
        assert!(t.elapsed().as_secs() < 120, "nothing was recorded");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let rec = graspsim::record::read::Recording::open(&part).unwrap();
    assert!(!rec.complete && rec.truncated.is_some());
    let trials = rec.trials().unwrap();
    assert!(!trials.is_empty());
    // Scenes in suite order from the first, each one's trials ranked from the best.
    let mut scenes: Vec<&str> = trials.iter().map(|t| t.scene.as_str()).collect();
    scenes.dedup();
    let suite = Suite::load(&common::repo("scenes/unseen.toml")).unwrap();
    for (i, name) in scenes.iter().enumerate() {
        assert_eq!(*name, suite.scenes[i].name);
        let ranks: Vec<usize> = trials
            .iter()
            .filter(|t| t.scene == *name)
            .map(|t| t.rank)
            .collect();
        assert_eq!(ranks, (0..ranks.len()).collect::<Vec<_>>());
    }
    assert!(!out_dir.join("run.mcap").exists() && !out_dir.join("report.json").exists());
}

/// `run` on the unseen suite with antipodal, one worker, in the background.
fn spawn_unseen_run(
    dir: &tempfile::TempDir,
    out_dir: &std::path::Path,
    top_k: &str,
    stderr: std::process::Stdio,
) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .arg("run")
        .arg(common::repo("scenes/unseen.toml"))
        .args([
            "--detector",
            "antipodal",
            "--top-k",
            top_k,
            "--jobs",
            "1",
            "--out",
        ])
        .arg(out_dir)
        .arg("--gripper")
        .arg(common::repo("robots/parallel_jaw.toml"))
        .env("GRASPSIM_CACHE", dir.path().join("cache"))
        .stdout(std::process::Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

#[test]
fn a_suite_without_ground_truth_runs_on_physics_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The small suite less its `ground_truth` line: a user's own objects, never labelled.
    std::fs::write(
        d.join("s.toml"),
        SUITE.replace("ground_truth = \"gt.json\"\n", ""),
    )
    .unwrap();
    let g = common::repo("robots/parallel_jaw.toml");
    let out = common::graspsim(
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
        d,
    );
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{err}");
    assert!(
        text.contains("no ground truth: physical success only"),
        "{text}"
    );
    // The columns the note calls empty are empty ("-"), not 0, in the terminal and on the page.
    let all = text
        .lines()
        .find(|l| l.starts_with("all "))
        .unwrap_or_else(|| panic!("{text}"));
    let cells: Vec<&str> = all.split_whitespace().collect();
    assert_eq!(&cells[3..9], ["-"; 6], "{all}");
    let page = std::fs::read_to_string(d.join("o/report.html")).unwrap();
    let row = &page[page.find("<tr data-family=\"all\">").unwrap()..];
    let row = &row[..row.find("</tr>").unwrap()];
    assert_eq!(row.matches("<td>–</td>").count(), 4, "{row}");
    assert!(
        err.contains("graspsim label s.toml") && err.contains("--update-ground-truth"),
        "{err}"
    );
    let report: report::Report =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/report.json")).unwrap()).unwrap();
    // Physics judged both scenes as with ground truth: the cube held, the wide block did not.
    let held: Vec<bool> = report.scenes.iter().map(|s| s.success).collect();
    assert_eq!(held, [true, false]);
    assert!(report.scenes.iter().all(|s| s.rectangle.is_none()));
    let all = report.overall();
    assert_eq!((all.unjudged, all.rectangle_accuracy_pct), (2, None));
    assert_eq!(all.physical_success_pct, 50.0);
    // The recording is complete and says the rectangles were not judged.
    let list = common::graspsim(&["replay", "o/run.mcap", "--list"], d);
    let listed = String::from_utf8_lossy(&list.stdout);
    assert!(
        list.status.success() && listed.matches("no ground truth").count() == 2,
        "{listed}"
    );
}

#[test]
fn a_shard_of_a_suite_with_meshes_is_judged_against_its_cached_ground_truth() {
    // The ground truth depends on every file the suite loads; a shard loads only some of them,
    // and was once refused as stale ("labelled with objects/cross.obj, which is no longer
    // loaded").
    let dir = tempfile::tempdir().unwrap();
    let suite = common::repo("scenes/unseen.toml");
    let o = common::graspsim(
        &[
            "run",
            suite.to_str().unwrap(),
            "--shard",
            "7/8",
            "--detector",
            "antipodal",
            "--no-record",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let text = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{text}");
    let r = report::read(&dir.path().join("out/shard-007-of-008/report.json")).unwrap();
    assert!(r.overall().unjudged == 0 && r.overall().scenes > 0, "{r:?}");
}
