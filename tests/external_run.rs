//! `run --detector external:…` as a new user meets it: one detector process per worker however
//! many scenes, a detector that dies or hangs reported once (and a hung one costs one timeout),
//! every message said once, and no stray recording left by a run that failed at its start.

mod common;
use std::path::Path;
use std::time::{Duration, Instant};

use common::{graspsim, gripper, label_ground_truth, repo};

use graspsim::scene::Suite;

/// Six small boxes: more scenes than workers, so rayon splits the work many ways.
fn suite_text() -> String {
    let mut s = String::from("name = \"ext\"\nseed = 2\nground_truth = \"gt.json\"\n");
    for i in 0..6 {
        s += &format!(
            "[[scenes]]\nname = \"box-{i}\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.04, 0.05, 0.05]\nyaw_deg = {}\nmass_kg = 0.1\n",
            15 * i
        );
    }
    s
}

/// A labelled suite in a fresh folder.
fn labelled() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), suite_text()).unwrap();
    let suite = Suite::load(&dir.path().join("s.toml")).unwrap();
    label_ground_truth(&suite, &gripper(), dir.path(), 2);
    dir
}

/// A shell detector that notes its start in `starts.txt`, answers `good` requests with a
/// rectangle at the image centre, then runs `then`.
fn detector(dir: &Path, name: &str, good: usize, then: &str) -> String {
    let p = dir.join(name);
    std::fs::write(
        &p,
        format!(
            "echo start >> {starts}\nn=0\nwhile read -r line; do\n  n=$((n+1))\n  if [ $n -gt {good} ]; then\n    {then}\n  fi\n  echo '{{\"grasps\": [{{\"x\": 111.5, \"y\": 111.5, \"theta_deg\": 0, \"h\": 20, \"w\": 70}}]}}'\ndone\n",
            starts = dir.join("starts.txt").display()
        ),
    )
    .unwrap();
    format!("external:sh {}", p.display())
}

fn run(dir: &Path, detector: &str, jobs: &str, extra: &[&str]) -> std::process::Output {
    let g = repo("robots/parallel_jaw.toml");
    let mut args = vec![
        "run",
        "s.toml",
        "--detector",
        detector,
        "--gripper",
        g.to_str().unwrap(),
        "--jobs",
        jobs,
        "--out",
        "o",
    ];
    args.extend_from_slice(extra);
    graspsim(&args, dir)
}

fn starts(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("starts.txt"))
        .unwrap_or_default()
        .lines()
        .count()
}

#[test]
fn an_external_detector_is_one_process_per_worker() {
    let dir = labelled();
    let d = dir.path();
    for jobs in [1, 2] {
        let _ = std::fs::remove_file(d.join("starts.txt"));
        let det = detector(d, "good.sh", 1_000_000, ":");
        let out = run(d, &det, &jobs.to_string(), &["--no-record"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let n = starts(d);
        assert!(
            (1..=jobs).contains(&n),
            "--jobs {jobs} on 6 scenes started {n} detector processes"
        );
    }
    // Six scenes make one row of six tiles, not eight columns with two blank.
    let sheet = image::open(d.join("o/contact_sheet.png")).unwrap();
    assert_eq!(sheet.width(), 6 * 224);
}

#[test]
fn a_detector_that_fails_is_reported_once_and_leaves_no_stray_file() {
    let dir = labelled();
    let d = dir.path();
    let said_once = |err: &str, needle: &str| {
        assert_eq!(
            err.matches(needle).count(),
            1,
            "{needle:?} not said once: {err}"
        );
        let errors = err.lines().filter(|l| l.starts_with("error:")).count();
        assert_eq!(errors, 1, "{err}");
        assert!(!err.contains("panicked"), "{err}");
    };

    // Dies on its third request: one error, naming the scene it was given; at most one
    // process per worker ever started (each may die on its own third request).
    let det = detector(
        d,
        "dies.sh",
        2,
        "echo 'Traceback: the detector died' >&2; exit 1",
    );
    let out = run(d, &det, "2", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    said_once(&err, "closed its output without answering");
    assert!(err.contains("scene box-"), "{err}");
    assert!(starts(d) <= 2, "{} processes: {err}", starts(d));
    assert!(err.matches("Traceback").count() <= 2, "{err}");
    // Scenes were recorded before it died: they stay readable in the `.part`, never renamed as
    // a finished recording.
    assert!(!d.join("o/run.mcap").exists());

    // Hangs on its first request: both workers wait out one timeout together, once.
    let det = detector(d, "hangs.sh", 0, "sleep 60");
    let started = Instant::now();
    let out = run(d, &det, "2", &["--detector-timeout-s", "6"]);
    let took = started.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    said_once(&err, "no answer within 6.0 s");
    assert!(
        took < Duration::from_secs(11),
        "took {took:?}: more than one timeout"
    );
    // It failed before the first scene was recorded: nothing is left behind.
    assert!(!d.join("o/run.mcap.part").exists() && !d.join("o/run.mcap").exists());

    // Logs on stdout: the message quotes the line once and says where logs belong.
    let det = detector(d, "chatty.sh", 0, "echo 'debug: got pcd0000'; exit 0");
    let out = run(d, &det, "1", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    said_once(&err, "debug: got pcd0000");
    assert!(err.contains("logging belongs on standard error"), "{err}");

    // A rectangle with no opening: the field and the rule, not a Debug dump.
    let zero = "echo '{\"grasps\": [{\"x\": 1, \"y\": 1, \"theta_deg\": 0, \"h\": 20, \"w\": 0}]}'; exit 0";
    let out = run(d, &detector(d, "zero.sh", 0, zero), "1", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    said_once(&err, "with w = 0: w (the opening, pixels) must be above 0");
    assert!(!err.contains("Grasp {"), "{err}");

    // No ground truth: said once, and no recording started.
    std::fs::remove_file(d.join("gt.json")).unwrap();
    let out = run(d, "antipodal", "1", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    said_once(&err, "No such file or directory");
    assert!(!d.join("o/run.mcap.part").exists());
}
