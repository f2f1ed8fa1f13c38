//! The fault catalogue (docs/robustness.md), run on the binary: every bad input gets its exit
//! code and a message that names the problem, never a panic. (More cases of the catalogue live in
//! tests/cli.rs, tests/replay.rs and tests/run.rs; the catalogue names the test of each.)

mod common;

use std::process::Command;

use common::graspsim;

const BOX: &str = "name = \"t\"\n[[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\n";

struct Case {
    name: &'static str,
    files: Vec<(&'static str, Vec<u8>)>,
    args: Vec<String>,
    code: i32,
    /// Substrings of stderr (stdout for exit code 0).
    needles: Vec<&'static str>,
}

fn case(
    name: &'static str,
    files: &[(&'static str, &str)],
    args: &[&str],
    code: i32,
    needles: &[&'static str],
) -> Case {
    Case {
        name,
        files: files
            .iter()
            .map(|(f, t)| (*f, t.as_bytes().to_vec()))
            .collect(),
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        needles: needles.to_vec(),
    }
}

#[test]
fn every_catalogued_bad_input_gets_a_clear_message_and_its_exit_code() {
    let gripper = common::repo("robots/parallel_jaw.toml");
    let g = gripper.to_str().unwrap();
    // A suite without `ground_truth` runs on physics alone (`run::a_suite_without_ground_truth…`);
    // one naming a file that is not there is an error.
    let names_missing_truth = BOX.replace(
        "name = \"t\"\n",
        "name = \"t\"\nground_truth = \"gt.json\"\n",
    );
    let render = |f: &str| {
        vec!["render", f, "--out", "o"]
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let mut cases = vec![
        case("a suite that expands to too many scenes",
            &[("big.toml", &BOX.replace("name = \"cube\"\n", "name = \"cube\"\nrepeat = 5000000\n"))],
            &[], 1, &["at most 1000000 scenes", "split it"]),
        case("an object thinner than 0.5 mm",
            &[("tiny.toml", &BOX.replace("[0.05, 0.05, 0.05]", "[0.05, 0.05, 0.0003]"))],
            &[], 1, &["tiny.toml", "at least 0.5 mm"]),
        case("an object larger than 1 m",
            &[("huge.toml", &BOX.replace("[0.05, 0.05, 0.05]", "[2.0, 0.05, 0.05]"))],
            &[], 1, &["huge.toml", "at most 1 m"]),
        case("an object of a million kilograms",
            &[("heavy.toml", &format!("{BOX}mass_kg = 1e6\n"))],
            &[], 1, &["heavy.toml", "mass", "kg"]),
        case("a mesh of one triangle",
            &[("tri.obj", "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"),
              ("tri.toml", "name = \"t\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"tri.obj\"\ncollision = \"hull\"\nmass_kg = 0.1\n")],
            &[], 1, &["tri.obj"]),
        case("an empty mesh file",
            &[("empty.obj", ""),
              ("empty.toml", "name = \"t\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"empty.obj\"\nmass_kg = 0.1\n")],
            &[], 1, &["empty.obj"]),
    ];
    // The suite cases render their first suite file.
    for c in cases.iter_mut() {
        if c.args.is_empty() {
            let suite = c
                .files
                .iter()
                .rev()
                .find(|(f, _)| f.ends_with(".toml"))
                .unwrap()
                .0;
            c.args = render(suite);
        }
    }
    let flood = "head -c 17000000 /dev/zero | tr '\\0' 'a'";
    cases.extend([
        case(
            "an external detector that answers one endless line",
            &[
                ("flood.sh", &format!("#!/bin/sh\nread line\n{flood}\n")),
                ("img.png", ""),
            ],
            &[],
            1,
            &["longer than 16 MiB"],
        ),
        case(
            "a file that is not a recording",
            &[("notes.mcap", "these are not the bytes you are looking for")],
            &["replay", "notes.mcap", "--list"],
            1,
            &["notes.mcap", "not an MCAP file"],
        ),
        case(
            "a shard that does not exist",
            &[("s.toml", BOX)],
            &["run", "s.toml", "--shard", "4/4", "--gripper", g],
            1,
            &["shard 4 of 4 does not exist"],
        ),
        case(
            "a shard written wrongly",
            &[("s.toml", BOX)],
            &["run", "s.toml", "--shard", "two", "--gripper", g],
            1,
            &["--shard takes I/N"],
        ),
        case(
            "a cluster environment without the shard count",
            &[("s.toml", BOX)],
            &["run", "s.toml", "--gripper", g],
            1,
            &["GRASPSIM_SHARD_COUNT"],
        ),
        case(
            "a run whose suite names a ground truth that is not there",
            &[("s.toml", &names_missing_truth)],
            &[
                "run",
                "s.toml",
                "--detector",
                "antipodal",
                "--gripper",
                g,
                "--out",
                "o",
            ],
            1,
            &[
                "cannot read the ground truth",
                "gt.json",
                "graspsim label s.toml",
            ],
        ),
        case(
            "merging a report that is not a shard's",
            &[("r.json", "{}")],
            &["merge", "r.json"],
            1,
            &["r.json", "not a graspsim report.json"],
        ),
        case(
            "bench away from the repository",
            &[],
            &["bench", "--quick"],
            1,
            &["repository root"],
        ),
        case(
            "--top-k 0",
            &[("s.toml", BOX)],
            &["run", "s.toml", "--top-k", "0"],
            1,
            &["--top-k must be at least 1"],
        ),
    ]);
    for mut c in cases {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for (f, bytes) in &c.files {
            std::fs::write(d.join(f), bytes).unwrap();
        }
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspsim"));
        cmd.current_dir(d).env("GRASPSIM_CACHE", d.join("cache"));
        if c.name.starts_with("an external detector") {
            image::RgbImage::new(32, 32)
                .save(d.join("img.png"))
                .unwrap();
            c.args = ["detect", "img.png", "--detector", "external:sh flood.sh"]
                .map(String::from)
                .to_vec();
        }
        if c.name.starts_with("a gripper URDF") {
            std::fs::create_dir_all(d.join("grip")).unwrap();
            std::fs::copy(
                common::repo("robots/parallel_jaw.toml"),
                d.join("grip/parallel_jaw.toml"),
            )
            .unwrap();
            let urdf = std::fs::read_to_string(common::repo("robots/parallel_jaw.urdf")).unwrap();
            let broken = urdf.replace(
                "<child link=\"left_finger\"/>",
                "<child link=\"lost_finger\"/>",
            );
            assert_ne!(broken, urdf);
            std::fs::write(d.join("grip/parallel_jaw.urdf"), broken).unwrap();
        }
        if c.name.starts_with("a cluster environment") {
            cmd.env("JOB_COMPLETION_INDEX", "1");
        }
        let out = cmd.args(&c.args).output().unwrap();
        let text = if c.code == 0 {
            &out.stdout
        } else {
            &out.stderr
        };
        let text = String::from_utf8_lossy(text);
        let all = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!all.contains("panicked"), "{}: panicked: {all}", c.name);
        assert_eq!(out.status.code(), Some(c.code), "{}: {all}", c.name);
        for n in &c.needles {
            assert!(text.contains(n), "{}: message lacks {n:?}: {text}", c.name);
        }
    }
}

/// `try` at the world origin with the given opening: the printed outcome.
fn try_outcome(
    dir: &std::path::Path,
    suite: &str,
    scene: &str,
    opening: &str,
) -> serde_json::Value {
    let g = common::repo("robots/parallel_jaw.toml");
    let world = format!("0,0,0,{opening}");
    let out = graspsim(
        &[
            "try",
            suite,
            "--scene",
            scene,
            "--world",
            &world,
            "--gripper",
            g.to_str().unwrap(),
        ],
        dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["outcome"].clone()
}

#[test]
fn odd_but_valid_objects_get_outcomes_with_reasons() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 20 kg is within what graspsim simulates, far beyond the 2 × 40 N grip.
    std::fs::write(d.join("heavy.toml"), format!("{BOX}mass_kg = 20\n")).unwrap();
    let o = try_outcome(d, "heavy.toml", "cube", "0.07");
    assert_eq!(
        (&o["success"], &o["reason"]),
        (&serde_json::json!(false), &serde_json::json!("slipped")),
        "{o}"
    );
    // A 5 mm bead: a sensible outcome with a reason, whatever it is.
    std::fs::write(
        d.join("bead.toml"),
        BOX.replace("[0.05, 0.05, 0.05]", "[0.005, 0.005, 0.005]"),
    )
    .unwrap();
    assert!(try_outcome(d, "bead.toml", "cube", "0.03")["reason"].is_string());
    // A non-manifold mesh (an open box with a stray face): decomposed, settled, grasped.
    let open = "v 0 0 0\nv 0.05 0 0\nv 0.05 0.05 0\nv 0 0.05 0\nv 0 0 0.05\nv 0.05 0 0.05\nv 0.05 0.05 0.05\nv 0 0.05 0.05\n\
                f 1 2 3\nf 1 3 4\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 5 6 7\nf 6 7 8\nf 6 8 1\n";
    std::fs::write(d.join("open.obj"), open).unwrap();
    std::fs::write(
        d.join("open.toml"),
        "name = \"t\"\n[[scenes]]\nname = \"m\"\n[[scenes.objects]]\nshape = \"mesh\"\npath = \"open.obj\"\nmass_kg = 0.1\n",
    )
    .unwrap();
    assert!(try_outcome(d, "open.toml", "m", "0.07")["reason"].is_string());
}
