//! `replay` on a recorded run: the list, a trial exported as pictures, re-verification that
//! passes on a fresh recording and fails on an edited one, notes on a changed model or gripper,
//! and files cut short at any byte.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::graspsim;

use graspsim::record::read::Recording;
use graspsim::scene::{MeshCache, Suite};

const SUITE: &str = r#"name = "replayed"
seed = 5
ground_truth = "gt.json"
gripper = "grip/parallel_jaw.toml"
[[scenes]]
name = "cube"
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.04, 0.05]
yaw_deg = 30
mass_kg = 0.1
"#;

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A labelled one-scene suite with its own copies of the gripper and the model, and a recorded
/// pso-cnn run of it (top 2) in `out/run.mcap`.
fn recorded() -> (tempfile::TempDir, PathBuf) {
    recorded_with(&[])
}

/// [`recorded`] with more flags for `run`.
fn recorded_with(extra: &[&str]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("grip")).unwrap();
    std::fs::create_dir_all(d.join("models")).unwrap();
    for f in ["parallel_jaw.toml", "parallel_jaw.urdf"] {
        std::fs::copy(common::repo(&format!("robots/{f}")), d.join("grip").join(f)).unwrap();
    }
    for f in ["graspingnet.safetensors", "graspingnet.json"] {
        std::fs::copy(
            common::repo(&format!("models/{f}")),
            d.join("models").join(f),
        )
        .unwrap();
    }
    std::fs::write(d.join("s.toml"), SUITE).unwrap();
    let suite = Suite::load(&d.join("s.toml")).unwrap();
    let g = graspsim::gripper::Gripper::load(
        &d.join("grip/parallel_jaw.toml"),
        &[],
        &MeshCache::default(),
    )
    .unwrap();
    common::label_ground_truth(&suite, &g, d, 12);
    let run = [
        "run",
        "s.toml",
        "--top-k",
        "2",
        "--out",
        "out",
        "--model",
        "models/graspingnet.safetensors",
    ];
    ok(&graspsim(&[&run[..], extra].concat(), d));
    let path = d.join("out/run.mcap");
    (dir, path)
}

/// Copies a recording, letting `edit` change any message (topic, data).
fn rewrite(rec: &Recording, to: &Path, mut edit: impl FnMut(&str, &mut Vec<u8>)) {
    let file = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let mut ids = std::collections::BTreeMap::new();
    for (id, c) in &rec.channels {
        let schema = w
            .add_schema(&c.schema_name, &c.schema_encoding, &c.schema)
            .unwrap();
        let new = w
            .add_channel(schema, &c.topic, &c.message_encoding, &Default::default())
            .unwrap();
        ids.insert(*id, new);
    }
    for (name, m) in &rec.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: m.clone(),
        })
        .unwrap();
    }
    for a in &rec.attachments {
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: std::borrow::Cow::Borrowed(&a.data),
        })
        .unwrap();
    }
    for m in &rec.messages {
        let mut data = m.data.clone();
        edit(&rec.channels[&m.channel].topic, &mut data);
        let header = mcap::records::MessageHeader {
            channel_id: ids[&m.channel],
            sequence: m.sequence,
            log_time: m.log_time_ns,
            publish_time: m.log_time_ns,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

/// Copies a recording with its first `/trial` message edited as JSON.
fn edit_first_trial(rec: &Recording, to: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut edit = Some(edit);
    rewrite(rec, to, |topic, data| {
        if topic == "/trial" {
            if let Some(edit) = edit.take() {
                let mut v: serde_json::Value = serde_json::from_slice(data).unwrap();
                edit(&mut v);
                *data = serde_json::to_vec(&v).unwrap();
            }
        }
    });
}

#[test]
fn replay_lists_exports_and_verifies_a_recording() {
    let (dir, path) = recorded();
    let d = dir.path();
    let file = path.to_str().unwrap();

    let text = ok(&graspsim(&["replay", file, "--list"], d));
    assert!(text.contains("cube") && text.contains("pso-cnn"), "{text}");
    let rows: serde_json::Value =
        serde_json::from_str(&ok(&graspsim(&["replay", file, "--list", "--json"], d))).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["trial"], 2);

    ok(&graspsim(
        &["replay", file, "--trial", "1", "--export", "pics"],
        d,
    ));
    for f in [
        "annotated.png",
        "pso.png",
        "trial.gif",
        "frames/frame_0000.png",
    ] {
        assert!(d.join("pics").join(f).is_file(), "{f} missing");
    }
    let frames = std::fs::read_dir(d.join("pics/frames")).unwrap().count();
    // A trial lasts more than a simulated second; /world is sampled at 30 Hz.
    let rec = Recording::open(&path).unwrap();
    let sim_s = rec.trials().unwrap()[0].outcome.sim_time_s;
    assert!(
        frames as f32 >= sim_s * 30.0 && sim_s > 1.0,
        "{frames} frames for {sim_s} s"
    );
    let gif = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(d.join("pics/trial.gif")).unwrap(),
    ))
    .unwrap();
    use image::AnimationDecoder;
    assert_eq!(gif.into_frames().count(), frames);
    let bad = graspsim(&["replay", file, "--trial", "9", "--export", "x"], d);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("there is no trial 9"));

    let text = ok(&graspsim(&["replay", file, "--verify"], d));
    assert!(text.contains("all reproduce bit for bit"), "{text}");

    // A /trial whose recorded lift was edited no longer reproduces, and says where.
    let edited = d.join("edited.mcap");
    edit_first_trial(&rec, &edited, |v| {
        v["outcome"]["lift_m"] = serde_json::json!(0.5)
    });
    let out = graspsim(&["replay", edited.to_str().unwrap(), "--verify"], d);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(5), "{text}");
    assert!(
        text.contains("trial 1 (cube): lift_m: recorded 0.5"),
        "{text}"
    );

    // Another model: said, and the physics still checked. Another gripper: refused, said why.
    std::fs::write(d.join("models/graspingnet.safetensors"), b"retrained").unwrap();
    let text = ok(&graspsim(&["replay", file, "--verify"], d));
    assert!(text.contains("recorded with another model"), "{text}");
    let toml = std::fs::read_to_string(d.join("grip/parallel_jaw.toml")).unwrap();
    std::fs::write(
        d.join("grip/parallel_jaw.toml"),
        format!("{toml}\n# changed\n"),
    )
    .unwrap();
    let out = graspsim(&["replay", file, "--verify"], d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("recorded with another gripper"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn a_recording_cut_at_any_byte_lists_its_complete_trials() {
    let (dir, path) = recorded();
    let bytes = std::fs::read(&path).unwrap();
    let full = Recording::from_bytes(&path, &bytes)
        .unwrap()
        .trials()
        .unwrap();
    assert_eq!(full.len(), 2);
    // Cuts at every 97th byte and around the chunk ends: never a panic, and what is listed is
    // the start of the full list.
    let mut listed_some = false;
    for cut in (0..bytes.len())
        .step_by(97)
        .chain([bytes.len() - 1, bytes.len() / 2])
    {
        match Recording::from_bytes(&path, &bytes[..cut]) {
            Ok(rec) => {
                let trials = rec.trials().unwrap();
                assert!(trials.len() <= full.len());
                assert_eq!(trials[..], full[..trials.len()]);
                // Only the closing magic bytes can go missing from a file read as complete.
                assert!(!rec.complete || cut >= bytes.len() - 8);
                listed_some |= !trials.is_empty();
            }
            Err(e) => assert!(cut < 64, "cut at {cut}: {e}"),
        }
    }
    assert!(listed_some, "no cut kept a trial");
    // The binary on a cut file: a note, the trials it holds, no panic.
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 200]).unwrap();
    let out = graspsim(&["replay", cut.to_str().unwrap(), "--list"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.contains("incomplete"), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("cube"));
}

#[test]
fn a_sampled_run_records_every_sample_and_verify_re_runs_them() {
    let (dir, path) = recorded_with(&["--samples", "4", "--uncertainty", "typical"]);
    let d = dir.path();
    let file = path.to_str().unwrap();
    let text = ok(&graspsim(&["replay", file, "--list"], d));
    assert!(
        text.contains("p (samples)") && text.contains("(4)"),
        "{text}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&ok(&graspsim(&["replay", file, "--list", "--json"], d))).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/report.json")).unwrap()).unwrap();
    for (row, e) in rows
        .as_array()
        .unwrap()
        .iter()
        .zip(report["scenes"][0]["executed"].as_array().unwrap())
    {
        assert_eq!(row["p_success"], e["robustness"]["p_success"], "{row} {e}");
        assert_eq!(row["samples"], 4);
    }
    // Two grasps, three samples each after the nominal one.
    let text = ok(&graspsim(&["replay", file, "--verify"], d));
    assert!(
        text.contains("2 trial(s) and 6 sample(s) under uncertainty re-run: all reproduce"),
        "{text}"
    );
    // A sample whose recorded lift was edited no longer reproduces, and says which.
    let rec = Recording::open(&path).unwrap();
    let edited = d.join("edited.mcap");
    edit_first_trial(&rec, &edited, |v| {
        v["robustness"]["trials"][1]["outcome"]["lift_m"] = serde_json::json!(0.5)
    });
    let out = graspsim(&["replay", edited.to_str().unwrap(), "--verify"], d);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(5), "{text}");
    assert!(
        text.contains("trial 1 (cube): sample 2: lift_m: recorded 0.5"),
        "{text}"
    );
}
