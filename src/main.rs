//! The `graspsim` command line: parses flags and hands each command to the library.

use std::path::Path;
use std::process::ExitCode;

mod args;
mod terminal;

use anyhow::{Context, Result};
use clap::Parser;

use args::{Cli, Command, DetectArgs, RunArgs};
use graspsim::physics::describe;
use graspsim::run::{report, sampled, Report};
use graspsim::scene::suite::Shard;
use graspsim::scene::{MeshCache, Suite};
use graspsim::util::TerminalBar;
use graspsim::{detect, label, replay, util};

// candle allocates and frees large buffers per layer; glibc's malloc returned them to the kernel
// and page-faulted them back (measured: 40 s of system time against 67 s of user time).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `print!` that returns a write error instead of panicking, so a reader that went away
/// (`graspsim … | head`) ends the command quietly.
macro_rules! out {
    ($($t:tt)*) => { terminal::emit(format_args!($($t)*))? };
}

/// `println!` the same way.
macro_rules! outln {
    () => { terminal::emit(format_args!("\n"))? };
    ($($t:tt)*) => { terminal::emit(format_args!("{}\n", format_args!($($t)*)))? };
}

fn write_out(path: &Path, text: &str) -> Result<()> {
    util::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// `value` as pretty JSON when `json`, else its text.
fn json_or<T: serde::Serialize>(
    json: bool,
    value: &T,
    text: impl FnOnce() -> String,
) -> Result<String> {
    Ok(if json {
        serde_json::to_string_pretty(value)? + "\n"
    } else {
        text()
    })
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_env("GRASPSIM_LOG")
        .unwrap_or_else(|_| "warn".into());
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .without_time()
        .init();
    match dispatch(Cli::parse().command) {
        Ok(code) => code,
        // What was asked for was written until the reader stopped reading: as `cat | head`.
        Err(e) if terminal::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", terminal::said_once(&e));
            ExitCode::from(1)
        }
    }
}

fn dispatch(cmd: Command) -> Result<ExitCode> {
    let cache = MeshCache::from_env();
    match cmd {
        Command::Scenes(a) => out!("{}", describe(&Suite::load(&a.suite)?, &cache, a.strict)?),
        Command::Render(a) => {
            let suite = Suite::load(&a.suite)?;
            let scene = suite.scene(a.scene.as_deref().unwrap_or("0"))?;
            let p = graspsim::pipeline::prepare(&suite, scene, &cache, a.seed)?;
            if let Some(why) = p.not_at_rest() {
                eprintln!("warning: {why}");
            }
            p.frame.write_dir(&a.out)?;
            let (name, line, out) = (&scene.name, p.settle_line(), a.out.display());
            outln!("scene {name:?}: {line}; wrote {out}/{{rgb,depth,mask}}.png and camera.json");
        }
        Command::Eval(a) => {
            let report = graspsim::eval::evaluate(&a.data_dir, &a.predictions, a.top_k, a.split())?;
            out!("{}", report.summary());
            if let Some(path) = &a.json {
                write_out(path, &serde_json::to_string_pretty(&report)?)?;
            }
        }
        Command::Try(a) => {
            let given = a.given().map_err(anyhow::Error::msg)?;
            let suite = Suite::load(&a.suite)?;
            let scene = suite.scene(&a.scene)?;
            let gripper = a.gripper.load(Some(&suite), &cache)?;
            if let Some(sa) = a.sampling.sampling(&suite)? {
                let run = || sampled::try_samples(&suite, scene, &gripper, &cache, given, &sa);
                let s = a.jobs.pool()?.install(run)?;
                outln!("{}", serde_json::to_string_pretty(&s)?);
                return Ok(ExitCode::SUCCESS);
            }
            let cl = command_line();
            let record = a.record.as_deref().map(|p| (p, cl.as_str()));
            let tried = graspsim::run::try_grasp(&suite, scene, &gripper, &cache, given, record)?;
            if let Some(p) = &tried.recording {
                eprintln!("recorded {}", p.display());
            }
            outln!("{}", serde_json::to_string_pretty(&tried)?);
        }
        Command::Trials(a) => {
            use graspsim::trial::batch;
            let mut b = batch::Batch::load(&a.input)?;
            let suite = a.suite.as_deref().map(Suite::load).transpose()?;
            b.sampling = a.sampling.choose(suite.as_ref())?;
            let settings = suite.as_ref().map(|s| s.spec.clone()).unwrap_or_default();
            let gripper = a.gripper.load(suite.as_ref(), &cache)?;
            let (bar, geometry) = (TerminalBar::new("objects"), a.geometry.as_deref());
            let pool = a.jobs.pool()?;
            let results =
                batch::run_batch(&b, &settings, &gripper, &cache, &pool, geometry, &|| {
                    util::Progress::inc(&bar, 1)
                })?;
            drop(bar);
            let (held, n) = (results.iter().filter(|r| r.success).count(), b.lines.len());
            eprintln!("{} grasps on {n} objects: {held} held", results.len());
            let text = batch::to_json_lines(&results);
            match &a.out {
                Some(p) => write_out(p, &text)?,
                None => out!("{text}"),
            }
        }
        Command::Label(a) => return label_command(a, &cache),
        Command::Train(a) => {
            let bar = TerminalBar::new("batches");
            let w = a.jobs.pool()?.install(|| {
                graspsim::train::train_to_file(&a.data_dir, &a.out, &a.config(), &bar)
            })?;
            drop(bar);
            let acc = (100.0 * w.val_accuracy, 100.0 * w.train_accuracy);
            outln!(
                "best epoch {} of {}: validation accuracy {:.1} % (train {:.1} %); wrote {}, its card, {} and {}",
                w.best_epoch, w.epochs, acc.0, acc.1,
                w.weights.display(), w.curves_csv.display(), w.curves_png.display()
            );
        }
        Command::Detect(a) => detect_command(a)?,
        Command::Run(a) => return run(a, &cache),
        Command::Replay(a) => {
            let rec = graspsim::record::read::Recording::open(&a.file)?;
            if let Some(why) = &rec.truncated {
                eprintln!(
                    "note: {} is incomplete ({why}); reading what it holds",
                    a.file.display()
                );
            }
            if a.list {
                let rows = replay::list(&rec)?;
                out!("{}", json_or(a.json, &rows, || replay::list_table(&rows))?);
            }
            if let (Some(n), Some(dir)) = (a.trial, &a.export) {
                outln!("{}", replay::export(&rec, n, dir)?.summary(n, dir));
            }
            if a.verify {
                let bar = TerminalBar::new("trials");
                let inputs = replay::VerifyInputs {
                    package_path: a.package_path.clone(),
                };
                let v = a
                    .jobs
                    .pool()?
                    .install(|| replay::verify(&rec, &inputs, &bar))?;
                drop(bar);
                out!("{}", json_or(a.json, &v, || v.summary())?);
                if !v.mismatches.is_empty() {
                    return Ok(ExitCode::from(5));
                }
            }
        }
        Command::Gripper(a) => {
            let g = graspsim::gripper::Gripper::load(&a.config, &a.package_path, &cache)?;
            graspsim::image_io::write_png(&a.picture, &g.picture())?;
            outln!("{}wrote {}", g.describe(), a.picture.display());
        }
        Command::Merge(a) => return merge_command(a),
        Command::Bench(a) => {
            let inputs = graspsim::bench::BenchInputs::bundled(Path::new(".")).context(
                "bench runs from the repository root (it needs scenes/default.toml, robots/ and models/)",
            )?;
            let r = graspsim::bench::bench(&inputs, a.quick, &|m| eprintln!("bench: {m}"))?;
            out!("{}", json_or(a.json, &r, || r.table())?);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn merge_command(a: args::MergeArgs) -> Result<ExitCode> {
    let shards = report::read_all(&a.reports)?;
    let base = a.baseline.read()?;
    let rep = report::merge(shards)?;
    out!("{}", rep.table());
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let path = a.out.join("report.json");
    write_out(&path, &serde_json::to_string_pretty(&rep)?)?;
    let page = graspsim::run::review_merged(&a.out, &rep, base.as_ref())?;
    outln!(
        "wrote {} and {} from {} shard reports",
        path.display(),
        page.display(),
        a.reports.len()
    );
    for r in &rep.recordings {
        outln!("  recording: {r}");
    }
    if let Some(code) = regression_check(base.as_ref(), a.baseline.max_drop, &rep)? {
        return Ok(code);
    }
    Ok(if rep.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

fn label_command(a: args::LabelArgs, cache: &MeshCache) -> Result<ExitCode> {
    let shard = a.check()?;
    let whole = Suite::load(&a.suite)?;
    let suite = shard.map_or_else(|| whole.clone(), |s| whole.shard(s));
    let gripper = a.gripper.load(Some(&suite), cache)?;
    let truth_path = a
        .update_ground_truth
        .then(|| label::truth::path(&suite))
        .transpose()?;
    let mut settings = label::LabelSettings::new(a.candidates, a.seed.unwrap_or(suite.spec.seed));
    settings.sampling = a.sampling.sampling(&suite)?;
    let bar = TerminalBar::new("candidates");
    let labelled = a
        .jobs
        .pool()?
        .install(|| label::label_suite(&suite, &gripper, cache, &a.out, &settings, &bar))?;
    drop(bar);
    out!("{}", labelled.stats.summary());
    let stats = label::stats_file(&suite);
    outln!(
        "wrote {} (Cornell format; {stats} has the statistics)",
        a.out.display()
    );
    if !labelled.stats.skipped.is_empty() {
        let (n, of) = (labelled.stats.skipped.len(), suite.scenes.len());
        eprintln!("error: {n} of {of} scenes could not be labelled (listed above); the others are complete");
        if truth_path.is_some() {
            eprintln!("the ground truth was not updated: it needs every scene");
        }
        return Ok(ExitCode::from(2));
    }
    if let Some(path) = truth_path {
        let truth =
            label::truth::GroundTruth::from_records(&suite, &gripper, &settings, &labelled.records);
        truth.save(&path)?;
        outln!("updated the ground truth {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn detect_command(a: DetectArgs) -> Result<()> {
    use detect::batch::{self, Target};
    a.check()?;
    let camera = a
        .camera
        .as_deref()
        .map(graspsim::render::CameraFile::read)
        .transpose()?;
    let model = a.detector.model()?.map(|m| m.model);
    let mut settings = detect::DetectorSettings::new(a.max_opening_px);
    settings.external_timeout_s = a.detector.detector_timeout_s;
    let make = || detect::by_name(&a.detector.detector, model.clone(), &settings);
    let target = if a.input.is_dir() {
        Target::Folder {
            dir: &a.input,
            use_depth: a.depth.is_some(),
        }
    } else {
        Target::Image {
            rgb: &a.input,
            depth: a.depth.as_deref().filter(|p| !p.as_os_str().is_empty()),
        }
    };
    let pre = batch::Preprocess {
        crop: a.crop,
        resize: a.resize,
    };
    let req = batch::Request {
        camera: camera.as_ref(),
        pre,
        k: a.top_k,
        seed: a.seed,
    };
    let bar = TerminalBar::new("images");
    let (found, detection) = a
        .jobs
        .pool()?
        .install(|| batch::detect_target(target, req, &make, &bar))?;
    drop(bar);
    let lines: String = found.iter().map(batch::ImageDetection::json_line).collect();
    match &a.json {
        Some(p) => write_out(p, &lines)?,
        None => out!("{lines}"),
    }
    let st = batch::stats(&found);
    eprintln!(
        "{}: {} image(s), {:.1} ms median, {:.1} ms p95, {:.0} CNN evaluations per image",
        a.detector.detector, st.images, st.median_ms, st.p95_ms, st.mean_evaluations
    );
    if let Some(p) = &a.overlay {
        graspsim::image_io::write_png(p, &batch::overlay(&a.input, &found[0].grasps)?)?;
    }
    if let (Some(p), Some(d)) = (&a.trace, &detection) {
        graspsim::image_io::write_png(p, &batch::trace_chart(&d.trace))?;
    }
    Ok(())
}

fn run(a: RunArgs, cache: &MeshCache) -> Result<ExitCode> {
    a.check()?;
    let baseline = a.baseline.read()?;
    let shard = Shard::choose(a.shard.shard.as_deref())?;
    let suite = Suite::load(&a.suite)?;
    let (suite, out_dir) = match shard {
        Some(s) => (suite.shard(s), a.out.join(s.tag())),
        None => (suite, a.out.clone()),
    };
    if let Some(s) = shard {
        eprintln!(
            "shard {s}: {} scene(s) into {}",
            suite.scenes.len(),
            out_dir.display()
        );
    }
    let gripper = a.gripper.load(Some(&suite), cache)?;
    let job = graspsim::run::RunJob {
        model: a.detector.model()?,
        detector: a.detector.detector.clone(),
        detector_timeout_s: Some(a.detector.detector_timeout_s),
        top_k: a.top_k,
        seed: a.seed,
        out_dir,
        record: !a.no_record,
        command_line: command_line(),
        clearing: graspsim::run::Clearing {
            every_scene: a.clear,
            settings: graspsim::pipeline::clear::ClearSettings {
                max_failures: a.max_failures,
            },
        },
        sampling: a.sampling.sampling(&suite)?,
        suite,
        gripper,
        baseline: baseline.clone(),
        custom_detector: None,
    };
    util::stop_on_ctrl_c();
    let bar = TerminalBar::new("scenes");
    let done = a.jobs.pool()?.install(|| job.run(cache, &bar))?;
    drop(bar);
    let rep = &done.report;
    if rep.interrupted {
        eprintln!(
            "interrupted: {} of {} scenes finished; reporting those",
            rep.scenes.len(),
            job.suite.scenes.len()
        );
    }
    out!("{}{}", rep.table(), done.summary());
    if let Some(note) = rep.unjudged_note(&a.suite, &job.suite.spec.name) {
        eprintln!("note: {note}");
    }
    if rep.interrupted {
        return Ok(ExitCode::from(130));
    }
    Ok(regression_check(baseline.as_ref(), a.baseline.max_drop, rep)?.unwrap_or(ExitCode::SUCCESS))
}

/// Prints the comparison with the baseline; `Some(4)` when success dropped too far.
fn regression_check(
    baseline: Option<&Report>,
    max_drop: f32,
    rep: &Report,
) -> Result<Option<ExitCode>> {
    let Some(baseline) = baseline else {
        return Ok(None);
    };
    let r = report::compare(baseline, rep, max_drop);
    out!("{}", r.summary());
    if r.regressed {
        eprintln!(
            "error: physical success dropped {:.1} points, more than --max-drop {max_drop:.1}",
            r.drop_points
        );
        return Ok(Some(ExitCode::from(4)));
    }
    Ok(None)
}
