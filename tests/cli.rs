//! The `graspsim` binary end to end: good runs write what they promise, bad input gets a clear
//! message and a non-zero exit code, never a panic.

mod common;

use std::path::Path;
use std::process::Output;

use common::graspsim;

use graspsim::cornell::{write_sample, SampleData};
use graspsim::grasp::Grasp;

/// Runs and expects success, showing stderr otherwise.
fn succeeds(args: &[&str], dir: &Path) -> Output {
    let out = graspsim(args, dir);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs and expects failure whose stderr names every `needle`.
fn fails_with(args: &[&str], dir: &Path, needles: &[&str]) {
    let out = graspsim(args, dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: message lacks {n:?}: {err}");
    }
}

const GOOD: &str = "name = \"t\"\n[[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\n";

#[test]
fn render_writes_the_four_files_and_scenes_lists_objects() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), GOOD).unwrap();
    succeeds(
        &["render", "s.toml", "--scene", "cube", "--out", "o"],
        dir.path(),
    );
    for f in ["rgb.png", "depth.png", "mask.png", "camera.json"] {
        assert!(dir.path().join("o").join(f).is_file(), "{f} missing");
    }
    let rgb = image::open(dir.path().join("o/rgb.png")).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (224, 224));
    let out = graspsim(&["scenes", "s.toml"], dir.path());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("cube") && text.contains("box, 50 × 50 × 50 mm"),
        "{text}"
    );
}

#[test]
fn bad_suites_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        ("malformed.toml", "name = \"t\"\n[[scenes]\nname = 1\n", &["malformed.toml", "line 2"]),
        ("shape.toml", &GOOD.replace("\"box\"", "\"teapot\""), &["shape.toml", "unknown shape \"teapot\""]),
        ("negative.toml", &GOOD.replace("[0.05, 0.05, 0.05]", "[0.05, -0.05, 0.05]"), &["negative.toml", "size_m[1]", "positive"]),
        ("nan.toml", &format!("{GOOD}x_m = nan\n"), &["nan.toml", "x_m", "finite"]),
        ("typo.toml", &GOOD.replace("size_m", "sise_m"), &["typo.toml", "sise_m"]),
        (
            "mesh.toml",
            "name = \"t\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"nowhere/thing.obj\"\n",
            &["mesh.toml", "not found", "nowhere/thing.obj"],
        ),
        ("family.toml", "name = \"t\"\n[[scenes]]\nname = \"g\"\n[[scenes.generate]]\nfamily = \"dragons\"\n", &["unknown family \"dragons\"", "boxes"]),
        ("empty.toml", "name = \"t\"\n", &["empty.toml", "no scenes"]),
        ("noobj.toml", "name = \"t\"\n[[scenes]]\nname = \"x\"\n", &["no objects"]),
        ("cam.toml", &format!("{GOOD}[camera]\nwidth_px = 0\nheight_px = 10\nm_per_px = 0.001\ncenter_m = [0, 0]\nheight_m = 1\n"), &["image size"]),
    ];
    for (name, text, needles) in cases {
        std::fs::write(dir.path().join(name), text).unwrap();
        fails_with(&["render", name, "--out", "o"], dir.path(), needles);
    }
    fails_with(&["render", "absent.toml"], dir.path(), &["absent.toml"]);
    std::fs::write(dir.path().join("s.toml"), GOOD).unwrap();
    fails_with(
        &["render", "s.toml", "--scene", "nope"],
        dir.path(),
        &["no scene named or numbered \"nope\""],
    );
}

#[test]
fn bad_meshes_and_urdfs_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("flat.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::fs::write(d.join("junk.stl"), "solid x\n this is not an stl\n").unwrap();
    std::fs::write(
        d.join("bad.urdf"),
        "<robot name=\"r\"><link name=\"a\"><collision>",
    )
    .unwrap();
    std::fs::write(d.join("nomesh.urdf"), "<robot name=\"r\"><link name=\"a\"><collision><geometry><mesh filename=\"gone.stl\"/></geometry></collision></link></robot>").unwrap();
    let box_link = |inertial: &str| {
        format!("<robot name=\"r\"><link name=\"a\">{inertial}<collision><geometry><box size=\"0.03 0.03 0.03\"/></geometry></collision></link></robot>")
    };
    std::fs::write(d.join("rod.urdf"), box_link("<inertial><mass value=\"0.1\"/><inertia ixx=\"1e-4\" iyy=\"1e-5\" izz=\"1e-5\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>")).unwrap();
    std::fs::write(d.join("neg.urdf"), box_link("<inertial><mass value=\"-0.1\"/><inertia ixx=\"1e-5\" iyy=\"1e-5\" izz=\"1e-5\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>")).unwrap();
    let suite = |shape: &str, path: &str| {
        format!("name = \"t\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"{shape}\"\npath = \"{path}\"\ncollision = \"hull\"\n")
            .replace("collision = \"hull\"\n", if shape == "mesh" { "collision = \"hull\"\n" } else { "" })
    };
    for (i, (shape, path, needles)) in [
        ("mesh", "flat.obj", vec!["flat.obj", "no volume"]),
        ("mesh", "junk.stl", vec!["junk.stl", "STL"]),
        ("urdf", "bad.urdf", vec!["bad.urdf", "malformed URDF"]),
        (
            "urdf",
            "nomesh.urdf",
            vec!["nomesh.urdf", "gone.stl", "not found"],
        ),
        (
            "urdf",
            "rod.urdf",
            vec!["rod.urdf", "<inertia>", "triangle inequality"],
        ),
        (
            "urdf",
            "neg.urdf",
            vec!["neg.urdf", "mass must be positive"],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let name = format!("s{i}.toml");
        let mut text = suite(shape, path);
        if path == "rod.urdf" {
            // A tensor no rigid body has is refused when the suite asks for the file's as written
            // (by default the geometry's moments stand in, with a warning: `real_files` below).
            text += "inertia = \"as_written\"\n";
        }
        std::fs::write(d.join(&name), text).unwrap();
        fails_with(&["render", &name], d, &needles);
        // `scenes` loads every object as `render` and `label` would: found before any work.
        fails_with(&["scenes", &name], d, &needles);
    }
    std::fs::write(d.join("empty.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    std::fs::write(d.join("e.toml"), suite("mesh", "empty.obj")).unwrap();
    fails_with(&["scenes", "e.toml"], d, &["empty.obj", "no triangles"]);
    // A mesh's size is shown in millimetres (OBJ coordinates are metres).
    let cube = "v 0 0 0\nv 0.03 0 0\nv 0 0.02 0\nv 0 0 0.01\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(d.join("tet.obj"), cube).unwrap();
    std::fs::write(d.join("t.toml"), suite("mesh", "tet.obj")).unwrap();
    let out = succeeds(&["scenes", "t.toml"], d);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("30 × 20 × 10 mm"), "{text}");
}

#[test]
fn a_reader_that_goes_away_ends_the_command_quietly() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), GOOD).unwrap();
    let gripper = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/parallel_jaw.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args([
            "try",
            "s.toml",
            "--scene",
            "cube",
            "--grasp",
            "111.5,111.5,0,20,70",
        ])
        .arg("--gripper")
        .arg(&gripper)
        .current_dir(dir.path())
        .env("GRASPSIM_CACHE", dir.path().join("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // `| head` that has read enough: the pipe's reading end closes before the outcome is printed.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
    assert_eq!(out.status.code(), Some(0), "{err}");
}

fn dataset(dir: &Path) {
    let rgb = image::RgbImage::new(64, 64);
    let pos = [Grasp::new(30.0, 30.0, 0.0, 10.0, 20.0)];
    for n in 0..3 {
        write_sample(
            dir,
            n,
            &SampleData {
                rgb: &rgb,
                depth_m: None,
                positives: &pos,
                negatives: &[],
                scene_json: None,
            },
        )
        .unwrap();
    }
}

#[test]
fn eval_scores_predictions_and_lists_missing_images() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dataset(&d.join("data"));
    // Image 0: right at once. Image 1: wrong first, right second. Image 2: no line.
    std::fs::write(
        d.join("p.jsonl"),
        concat!(
            "{\"image\": \"pcd0000r.png\", \"grasps\": [{\"x\": 31, \"y\": 30, \"theta_deg\": 5, \"h\": 10, \"w\": 20, \"score\": 0.9}]}\n",
            "{\"image\": \"pcd0001r.png\", \"grasps\": [{\"x\": 30, \"y\": 30, \"theta_deg\": 60, \"h\": 10, \"w\": 20}, {\"x\": 29, \"y\": 31, \"theta_deg\": -10, \"h\": 10, \"w\": 20}]}\n",
        ),
    )
    .unwrap();
    let out = graspsim(
        &[
            "eval",
            "data",
            "--predictions",
            "p.jsonl",
            "--top-k",
            "2",
            "--json",
            "r.json",
        ],
        d,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    common::assert_succeeded(&out);
    assert!(
        text.contains("(1/3)") && text.contains("(2/3)") && text.contains("pcd0002r.png"),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    assert_eq!(report["per_image"][1]["first_correct_rank"], 1);
    assert_eq!(report["missing"][0], "pcd0002r.png");
}

#[test]
fn eval_rejects_bad_predictions_and_datasets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dataset(&d.join("data"));
    fails_with(
        &["eval", "data", "--predictions", "absent.jsonl"],
        d,
        &["absent.jsonl"],
    );
    let bad_predictions = |name: &str, text: &str, needles: &[&str]| {
        std::fs::write(d.join(name), text).unwrap();
        fails_with(&["eval", "data", "--predictions", name], d, needles);
    };
    bad_predictions(
        "bad.jsonl",
        "{\"image\": \"pcd0000r.png\", \"grasps\": [\n",
        &["bad.jsonl:1", "JSON"],
    );
    bad_predictions(
        "unknown.jsonl",
        "\n{\"image\": \"other.png\", \"grasps\": []}\n",
        &["unknown.jsonl:2", "other.png", "not in the dataset"],
    );
    std::fs::write(d.join("data/pcd0001cpos.txt"), "1 2\n3 4\n5 oops\n7 8\n").unwrap();
    fails_with(
        &["eval", "data", "--predictions", "unknown.jsonl"],
        d,
        &["pcd0001cpos.txt:3", "not a number"],
    );
    std::fs::write(d.join("data/pcd0001cpos.txt"), "1 2\n3 4\n5 6\n").unwrap();
    fails_with(
        &["eval", "data", "--predictions", "unknown.jsonl"],
        d,
        &["pcd0001cpos.txt", "multiple of 4"],
    );
    std::fs::remove_file(d.join("data/pcd0001cpos.txt")).unwrap();
    fails_with(
        &["eval", "data", "--predictions", "unknown.jsonl"],
        d,
        &["pcd0001cpos.txt", "missing"],
    );
    std::fs::create_dir_all(d.join("empty")).unwrap();
    fails_with(
        &["eval", "empty", "--predictions", "unknown.jsonl"],
        d,
        &["no Cornell images"],
    );
}

#[test]
fn try_prints_the_outcome_and_rejects_bad_grasps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), GOOD).unwrap();
    let gripper = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/parallel_jaw.toml");
    let g = gripper.to_str().unwrap();
    // Image rectangle at the image centre, 70 px (= 70 mm) opening.
    let out = succeeds(
        &[
            "try",
            "s.toml",
            "--scene",
            "cube",
            "--grasp",
            "111.5,111.5,0,20,70",
            "--gripper",
            g,
            "--record",
            "t.mcap",
        ],
        d,
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"]["reason"], "held", "{v}");
    assert_eq!(v["outcome"]["success"], true);
    // The recorded trial is the printed one, and replays bit for bit.
    let rec = graspsim::record::read::Recording::open(&d.join("t.mcap")).unwrap();
    let trials = rec.trials().unwrap();
    assert_eq!(trials.len(), 1);
    let printed: Vec<graspsim::physics::world::ObjectPose> =
        serde_json::from_value(v["outcome"]["final_poses"].clone()).unwrap();
    assert_eq!(trials[0].outcome.final_poses, printed);
    assert!(rec.on("/world").count() > 30);
    let out = succeeds(&["replay", "t.mcap", "--verify"], d);
    assert!(String::from_utf8_lossy(&out.stdout).contains("all reproduce"));
    // The suite has no ground truth: the rectangle is not judged, and the table says so; the
    // table and the JSON number the rank alike.
    let table =
        String::from_utf8_lossy(&succeeds(&["replay", "t.mcap", "--list"], d).stdout).to_string();
    assert!(
        table.contains("no ground truth") && !table.contains("0.00"),
        "{table}"
    );
    let rows: serde_json::Value =
        serde_json::from_slice(&succeeds(&["replay", "t.mcap", "--list", "--json"], d).stdout)
            .unwrap();
    assert_eq!(
        (
            rows[0]["rank"].as_u64(),
            rows[0]["no_ground_truth"].as_bool()
        ),
        (Some(0), Some(true)),
        "{rows}"
    );
    assert!(
        table
            .lines()
            .nth(1)
            .is_some_and(|l| l.split_whitespace().nth(3) == Some("0")),
        "{table}"
    );
    let try_fails = |flag: &str, value: &str, gripper: &str, needles: &[&str]| {
        fails_with(
            &[
                "try",
                "s.toml",
                "--scene",
                "cube",
                flag,
                value,
                "--gripper",
                gripper,
            ],
            d,
            needles,
        );
    };
    try_fails("--grasp", "1,2,3", g, &["5 numbers"]);
    try_fails("--world", "0,0,0,-0.07", g, &["positive opening"]);
    try_fails("--world", "0,0,0,0.07", "none.toml", &["none.toml"]);
}

#[test]
fn label_writes_a_dataset_and_its_ground_truth_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let gripper = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/parallel_jaw.toml");
    let with_gt = format!("ground_truth = \"gt.json\"\n{GOOD}");
    std::fs::write(d.join("s.toml"), with_gt).unwrap();
    let label = |extra: &[&str]| {
        let mut args = vec!["label", "s.toml", "--gripper", gripper];
        if !extra.contains(&"--candidates") {
            args.extend(["--candidates", "4"]);
        }
        args.extend_from_slice(extra);
        args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let run = |args: Vec<String>| graspsim(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
    let out = run(label(&["--out", "o", "--update-ground-truth"]));
    let text = String::from_utf8_lossy(&out.stdout);
    common::assert_succeeded(&out);
    assert!(
        text.contains("1 of 1 scenes labelled") && text.contains("candidates 4"),
        "{text}"
    );
    assert!(d.join("o/pcd0000cpos.txt").is_file() && d.join("o/label-stats.json").is_file());
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("gt.json")).unwrap()).unwrap();
    assert_eq!(gt["scenes"][0]["scene"], "cube");

    let bad = |args: Vec<String>, needles: &[&str]| {
        fails_with(
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
            d,
            needles,
        )
    };
    std::fs::write(d.join("blocker"), "a file").unwrap();
    bad(
        label(&["--out", "blocker/sub"]),
        &["cannot write to", "blocker"],
    );
    bad(
        label(&["--out", "o2", "--candidates", "0"]),
        &["at least 1"],
    );
    // Resuming a folder with other settings is refused.
    bad(
        label(&["--out", "o", "--candidates", "5"]),
        &["other settings"],
    );
    std::fs::write(d.join("empty.toml"), "name = \"e\"\n").unwrap();
    fails_with(
        &["label", "empty.toml", "--out", "o3", "--gripper", gripper],
        d,
        &["no scenes"],
    );

    // A scene whose object rolls off the table: the others are labelled, it is listed, exit 2.
    let edge = format!(
        "{GOOD}[[scenes]]\nname = \"edge\"\n[[scenes.objects]]\nshape = \"sphere\"\n\
         radius_m = 0.03\nx_m = 0.33\n"
    );
    std::fs::write(d.join("s.toml"), edge).unwrap();
    let out = run(label(&["--out", "o4"]));
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("skipped edge") && text.contains("fell off"),
        "{text}"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("could not be labelled"));
    assert!(d.join("o4/pcd0000.scene.json").is_file() && !d.join("o4/pcd0001r.png").exists());
}

#[test]
fn detect_and_train_reject_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), GOOD).unwrap();
    succeeds(&["render", "s.toml", "--out", "r"], d);
    succeeds(
        &[
            "detect",
            "r/rgb.png",
            "--detector",
            "antipodal",
            "--json",
            "p.jsonl",
            "--overlay",
            "o.png",
        ],
        d,
    );
    let line = std::fs::read_to_string(d.join("p.jsonl")).unwrap();
    let v: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(v["image"], "rgb.png");
    assert!(!v["grasps"].as_array().unwrap().is_empty());
    assert!(image::open(d.join("o.png")).unwrap().width() == 448);

    fails_with(
        &["detect", "r/rgb.png", "--detector", "bogus"],
        d,
        &["unknown detector"],
    );
    fails_with(
        &["detect", "r/rgb.png", "--model", "missing.safetensors"],
        d,
        &["missing.json", "model card"],
    );
    fails_with(
        &["detect", "nothing.png", "--detector", "random"],
        d,
        &["nothing.png"],
    );
    fails_with(
        &[
            "detect",
            "r/rgb.png",
            "--detector",
            "random",
            "--crop",
            "500",
        ],
        d,
        &["does not fit"],
    );
    fails_with(
        &[
            "detect",
            "r/rgb.png",
            "--detector",
            "antipodal",
            "--trace",
            "t.png",
        ],
        d,
        &["pso-cnn"],
    );
    fails_with(&["train", "r", "--out", "m.bin"], d, &[".safetensors"]);
    fails_with(
        &["train", "r", "--out", "m.safetensors"],
        d,
        &["no Cornell images"],
    );
    assert!(!d.join("m.safetensors").exists());
}

#[test]
fn try_takes_negative_world_numbers() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), GOOD).unwrap();
    let out = succeeds(
        &[
            "try",
            "s.toml",
            "--scene",
            "cube",
            "--world",
            "-0.001,0.0,-30,0.07",
            "--gripper",
            common::repo("robots/parallel_jaw.toml").to_str().unwrap(),
        ],
        dir.path(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["grasp"]["yaw_deg"], -30.0);
    assert!((v["grasp"]["x_m"].as_f64().unwrap() + 0.001).abs() < 1e-6);
}

#[test]
fn trials_runs_every_grasp_in_order_the_same_on_any_thread_count_and_exports_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let input = concat!(
        r#"{"id":"cube","object":{"shape":"box","size_m":[0.05,0.05,0.05]},"mass_kg":0.1,"grasps":[{"x_m":0,"y_m":0,"yaw_deg":0,"opening_m":0.07,"kind":"centred"},{"x_m":0.08,"y_m":0,"yaw_deg":0,"opening_m":0.07}]}"#,
        "\n",
        r#"{"id":"poly","family":"polyhedra","seed":3,"pose":{"position_m":[0.0,0.0,0.05],"orientation":[0,0,0,1]},"settle":"drop","grasps":[{"x_m":0,"y_m":0,"yaw_deg":45,"opening_m":0.08}]}"#,
        "\n"
    );
    std::fs::write(dir.path().join("in.jsonl"), input).unwrap();
    let mut outs = Vec::new();
    for jobs in ["1", "2"] {
        let out = format!("out{jobs}.jsonl");
        succeeds(
            &[
                "trials",
                "in.jsonl",
                "--jobs",
                jobs,
                "--out",
                &out,
                "--geometry",
                "geo",
                "--gripper",
                common::repo("robots/parallel_jaw.toml").to_str().unwrap(),
            ],
            dir.path(),
        );
        let text = std::fs::read_to_string(dir.path().join(&out)).unwrap();
        let rows: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0]["id"], "cube");
        assert_eq!(rows[0]["kind"], "centred");
        assert_eq!(rows[0]["outcome"]["reason"], "held");
        assert_eq!(rows[1]["outcome"]["reason"], "empty");
        assert_eq!(rows[2]["id"], "poly");
        assert!(rows[0]["grasp"]["fingertip_z_m"].as_f64().unwrap() > 0.0);
        // Timings aside, the rows are the same whatever the thread count.
        outs.push(
            rows.into_iter()
                .map(|mut r| {
                    r["outcome"]["wall_ms"] = 0.into();
                    r
                })
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(outs[0], outs[1]);
    let geo: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("geo/cube.json")).unwrap())
            .unwrap();
    assert_eq!(geo["parts"][0]["kind"], "hull");
    assert_eq!(geo["parts"][0]["points_m"].as_array().unwrap().len(), 8);
    assert!((geo["mass_kg"].as_f64().unwrap() - 0.1).abs() < 1e-6);
}

#[test]
fn trials_with_a_bad_line_names_the_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = r#"{"id":"cube","object":{"shape":"box","size_m":[0.05,0.05,0.05]},"grasps":[]}"#;
    for (bad, needle) in [
        (r#"{"id":"x","grasps":[]}"#, "either `object` or `family`"),
        (
            r#"{"id":"x","object":{"shape":"box","size_m":[0.05,0.05,0.05]},"grasps":[{"x_m":0,"y_m":0,"yaw_deg":0,"opening_m":-1}]}"#,
            "positive opening",
        ),
        (
            r#"{"id":"x","family":"teapots","grasps":[]}"#,
            "unknown family",
        ),
        ("not json", "in.jsonl:2"),
        // Grasps no hand can make: fingertips under the table top, a grasp off the table.
        (
            r#"{"id":"x","object":{"shape":"box","size_m":[0.05,0.05,0.05]},"grasps":[{"x_m":0,"y_m":0,"yaw_deg":0,"opening_m":0.07,"fingertip_z_m":-0.5}]}"#,
            "below the table top",
        ),
        (
            r#"{"id":"x","object":{"shape":"box","size_m":[0.05,0.05,0.05]},"grasps":[{"x_m":5,"y_m":0,"yaw_deg":0,"opening_m":0.07}]}"#,
            "off the table",
        ),
    ] {
        std::fs::write(dir.path().join("in.jsonl"), format!("{good}\n{bad}\n")).unwrap();
        fails_with(
            &[
                "trials",
                "in.jsonl",
                "--out",
                "o.jsonl",
                "--gripper",
                common::repo("robots/parallel_jaw.toml").to_str().unwrap(),
            ],
            dir.path(),
            &[needle],
        );
        assert!(!dir.path().join("o.jsonl").exists());
    }
}

#[test]
fn an_object_urdf_with_several_mesh_collisions_and_origins_loads() {
    let dir = tempfile::tempdir().unwrap();
    // Two tetrahedra, one of them shifted and turned: a multi-part object as real URDFs ship them.
    let tet = "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nv 0 0 0.03\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(dir.path().join("a.obj"), tet).unwrap();
    std::fs::write(
        dir.path().join("o.urdf"),
        r#"<robot name="o"><link name="o"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
<collision><geometry><mesh filename="a.obj"/></geometry></collision>
<collision><origin xyz="0.04 0 0" rpy="0 0 0.5"/><geometry><mesh filename="a.obj"/></geometry></collision>
</link></robot>"#,
    )
    .unwrap();
    for collision in ["parts", "hull", "vhacd"] {
        let input = format!(
            r#"{{"id":"o","object":{{"shape":"urdf","path":"o.urdf","collision":"{collision}"}},"grasps":[]}}"#
        );
        std::fs::write(dir.path().join("in.jsonl"), input + "\n").unwrap();
        succeeds(
            &[
                "trials",
                "in.jsonl",
                "--geometry",
                "geo",
                "--gripper",
                common::repo("robots/parallel_jaw.toml").to_str().unwrap(),
            ],
            dir.path(),
        );
        let geo: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("geo/o.json")).unwrap())
                .unwrap();
        let parts = geo["parts"].as_array().unwrap();
        assert!(parts.len() >= 2, "{collision}: {} parts", parts.len());
    }
    // And it renders: the camera sees both parts (no panic building the visual mesh).
    std::fs::write(
        dir.path().join("s.toml"),
        "name = \"t\"\n[[scenes]]\nname = \"o\"\n[[scenes.objects]]\nshape = \"urdf\"\npath = \"o.urdf\"\n",
    )
    .unwrap();
    succeeds(&["render", "s.toml", "--out", "r"], dir.path());
}

#[test]
fn bench_quick_reports_ordered_percentiles() {
    // From the repository root, as its message asks; `--quick` times four images per detector.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(["bench", "--quick", "--json"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    common::assert_succeeded(&out);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = report["rows"].as_array().unwrap();
    let value = |measure: &str, jobs: &str| {
        rows.iter()
            .find(|r| r["measure"] == measure)
            .unwrap_or_else(|| panic!("no row {measure:?}: {rows:?}"))[jobs]
            .as_f64()
            .unwrap()
    };
    for name in ["pso-cnn", "grid-cnn"] {
        for jobs in ["jobs_1", "jobs_2"] {
            for (low, high) in [
                (
                    format!("{name} median per image"),
                    format!("{name} p95 per image"),
                ),
                (
                    format!("{name} CNN evaluations, median"),
                    format!("{name} CNN evaluations, p95"),
                ),
            ] {
                let (m, p) = (value(&low, jobs), value(&high, jobs));
                assert!(m > 0.0 && p >= m, "{name} {jobs}: {low} {m} > {high} {p}");
            }
        }
    }
}
