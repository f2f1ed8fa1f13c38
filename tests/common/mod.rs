//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};

use graspsim::gripper::Gripper;
use graspsim::scene::MeshCache;

/// A path inside the repository.
#[allow(dead_code)] // not every test file needs it
pub fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The bundled parallel-jaw gripper.
#[allow(dead_code)]
pub fn gripper() -> Gripper {
    Gripper::load(
        &repo("robots/parallel_jaw.toml"),
        &[],
        &MeshCache::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// A one-scene suite `t` in `dir` whose scene `s` holds `objects` (TOML `[[scenes.objects]]`).
#[allow(dead_code)]
pub fn one_scene_suite(dir: &Path, objects: &str) -> graspsim::scene::Suite {
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        format!("name = \"t\"\n[[scenes]]\nname = \"s\"\n{objects}"),
    )
    .unwrap();
    graspsim::scene::Suite::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the `graspsim` binary in `dir` (its mesh cache there too).
#[allow(dead_code)]
pub fn graspsim(args: &[&str], dir: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_graspsim"))
        .args(args)
        .current_dir(dir)
        .env("GRASPSIM_CACHE", dir.join("cache"))
        .output()
        .unwrap()
}

/// Panics with the process's output unless it exited with success.
#[allow(dead_code)]
pub fn assert_succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Labels `suite` with `candidates` per scene into `dir/labels` and writes its ground truth to
/// `dir/gt.json` (where the test suites' `ground_truth` points).
#[allow(dead_code)]
pub fn label_ground_truth(
    suite: &graspsim::scene::Suite,
    g: &Gripper,
    dir: &Path,
    candidates: usize,
) {
    use graspsim::label::{self, truth::GroundTruth, LabelSettings};
    let settings = LabelSettings::new(candidates, 1);
    let labelled = label::label_suite(
        suite,
        g,
        &MeshCache::default(),
        &dir.join("labels"),
        &settings,
        &graspsim::util::Silent,
    )
    .unwrap();
    GroundTruth::from_records(suite, g, &settings, &labelled.records)
        .save(&dir.join("gt.json"))
        .unwrap();
}

/// `f` on a pool of `threads` workers (what `--jobs` sets).
#[allow(dead_code)]
pub fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// `run_suite` on a pool of `threads` workers, with every wall-clock timing zeroed so that two
/// runs' results can be compared whole.
#[allow(dead_code)]
pub fn run_untimed(
    suite: &graspsim::scene::Suite,
    g: &Gripper,
    cfg: &graspsim::run::RunConfig,
    threads: usize,
) -> Vec<graspsim::run::SceneResult> {
    on_threads(threads, || {
        graspsim::run::run_suite(
            suite,
            g,
            None,
            cfg,
            &MeshCache::default(),
            &graspsim::util::Silent,
            None,
        )
    })
    .unwrap_or_else(|e| panic!("{e}"))
    .results
    .into_iter()
    .map(|(mut r, _)| {
        r.detect_ms = 0.0;
        r.trial_ms = 0.0;
        for a in r
            .round
            .iter_mut()
            .flat_map(|round| round.attempts.iter_mut())
        {
            a.detect_ms = 0.0;
            a.outcome.wall_ms = 0.0;
        }
        for e in &mut r.executed {
            e.outcome.wall_ms = 0.0;
        }
        r
    })
    .collect()
}

/// Says on the terminal, past the test harness's capture (a direct write to stderr, which
/// libtest does not capture, unlike `eprintln!`), that a test or part of it did not run and why:
/// `cargo test` would otherwise print `ok` for it and keep the reason for `--nocapture`.
#[allow(dead_code)]
pub fn skipped(why: &str) {
    use std::io::Write;
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    let _ = writeln!(std::io::stderr(), "SKIPPED (in part) {test}: {why}");
}
