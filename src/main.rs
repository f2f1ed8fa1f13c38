//! The `graspsim` command line: parses flags and hands each command to the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use graspsim::cornell::{Split, SplitKind};
use graspsim::gripper::Gripper;
use graspsim::render::{self, Camera};
use graspsim::scene::{MeshCache, Suite, World};
use graspsim::trial::GraspPose;

#[derive(Parser)]
#[command(name = "graspsim", version, about = "Validate robotic grasps in simulation", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List a suite's scenes and their objects.
    Scenes {
        /// Suite file (TOML).
        suite: PathBuf,
    },
    /// Settle one scene and write rgb.png, depth.png, mask.png and camera.json.
    Render {
        /// Suite file (TOML).
        suite: PathBuf,
        /// Scene name or index (default: the first).
        #[arg(long)]
        scene: Option<String>,
        /// Output folder.
        #[arg(long, default_value = "logs/render")]
        out: PathBuf,
        /// Seed for domain randomisation (default: the suite's seed mixed with the scene index).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Score predicted grasps against a Cornell-format dataset with the rectangle metric.
    Eval {
        /// Dataset folder (pcdNNNNr.png, pcdNNNNcpos.txt, ...).
        data_dir: PathBuf,
        /// Predictions, one JSON line per image, grasps best first.
        #[arg(long)]
        predictions: PathBuf,
        /// Also report whether any of the top K grasps is correct (the paper's multigrasp measure).
        #[arg(long, default_value_t = 5)]
        top_k: usize,
        /// Evaluate only the test fold of an image-wise or object-wise split.
        #[arg(long, value_enum)]
        split: Option<SplitKind>,
        #[arg(long, default_value_t = 5)]
        folds: usize,
        #[arg(long, default_value_t = 0)]
        fold: usize,
        /// Write per-image results as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Settle a scene and carry out one grasp in physics; prints the outcome as JSON.
    Try {
        /// Suite file (TOML).
        suite: PathBuf,
        /// Scene name or index.
        #[arg(long)]
        scene: String,
        /// An image rectangle: u,v,theta_deg,h,w (pixels, degrees).
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "world",
            required_unless_present = "world"
        )]
        grasp: Option<Vec<f32>>,
        /// A world grasp: x,y,yaw_deg,opening_m.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        world: Option<Vec<f32>>,
        /// Gripper config (default: the suite's, else robots/parallel_jaw.toml).
        #[arg(long)]
        gripper: Option<PathBuf>,
        /// Extra folders for the URDF's package:// URIs.
        #[arg(long)]
        package_path: Vec<PathBuf>,
        /// Record the trial to MCAP.
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// Run many world-frame grasps on single objects: one JSON line per object in (its spec,
    /// pose and grasps), one per grasp out (outcome, reason, figures, settled pose, wall ms).
    Trials(TrialsArgs),
    /// Label a suite by physics: execute many candidate grasps per scene, keep the ones that held
    /// as positives; writes a Cornell-format folder (resumable).
    Label(LabelArgs),
    /// Train a grasp-identification CNN on a Cornell-format dataset (from `label`, or Cornell's).
    Train(TrainArgs),
    /// Detect grasps on an RGB image, or on every image of a folder (a Cornell-format dataset:
    /// the JSON is then the predictions file `eval` reads).
    Detect(DetectArgs),
    /// The main job: run a suite end to end (detect, execute, judge, record to MCAP, report).
    Run(RunArgs),
    /// Look into a recording: list its trials, export one as pictures, or re-run them all.
    Replay(ReplayArgs),
    /// Combine the reports of a sharded run into one, equal to the unsharded run's.
    Merge(MergeArgs),
    /// What every stage costs here, with 1 and 2 workers, against the goals (run from the
    /// repository root: it uses scenes/default.toml and the bundled model).
    Bench {
        /// Fewer scenes and repetitions (about 20 s instead of a minute or two).
        #[arg(long)]
        quick: bool,
        /// JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Every shard's report.json (OUT/shard-*/report.json).
    #[arg(required = true)]
    reports: Vec<PathBuf>,
    /// Where to write the merged report.json.
    #[arg(long, default_value = "logs/run")]
    out: PathBuf,
    /// As for `run`: exit with status 4 if physical success dropped by more than --max-drop
    /// points from this report.
    #[arg(long)]
    baseline: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0)]
    max_drop: f32,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("action").required(true).args(["list", "export", "verify"])))]
struct ReplayArgs {
    /// A recording written by `run` or `try --record` (a killed run's .part file too).
    file: PathBuf,
    /// One line per trial: scene, detector, outcome, reason, IoU, rectangle pass, times.
    #[arg(long)]
    list: bool,
    /// With --list or --verify: JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// The trial to export (its number in --list).
    #[arg(long, requires = "export")]
    trial: Option<usize>,
    /// Export trial --trial N as pictures into this folder: annotated.png, pso.png,
    /// frames/frame_NNNN.png (side and top views) and trial.gif.
    #[arg(long, requires = "trial")]
    export: Option<PathBuf>,
    /// Re-run every trial from what the file records and compare outcomes and final poses bit
    /// for bit; exit 5 on any mismatch.
    #[arg(long)]
    verify: bool,
    /// Worker threads for --verify.
    #[arg(long)]
    jobs: Option<usize>,
    /// Extra folders for the gripper URDF's package:// URIs.
    #[arg(long)]
    package_path: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Suite file.
    #[arg(default_value = "scenes/default.toml")]
    suite: PathBuf,
    /// pso-cnn, grid-cnn, antipodal, random, or external:<command>.
    #[arg(long, default_value = "pso-cnn")]
    detector: String,
    /// CNN weights for pso-cnn and grid-cnn.
    #[arg(long, default_value = "models/graspingnet.safetensors")]
    model: PathBuf,
    /// Execute each of the top K grasps in a fresh copy of the settled scene; the scene succeeds
    /// if any holds (the paper's multigrasp count).
    #[arg(long, default_value_t = 1)]
    top_k: usize,
    /// Output folder (report.json, contact_sheet.png, run.mcap).
    #[arg(long, default_value = "logs/run")]
    out: PathBuf,
    /// Do not write the MCAP recording.
    #[arg(long)]
    no_record: bool,
    /// Run shard I of N (0-based: 0/4 … 3/4) into OUT/shard-00I-of-00N/; `graspsim merge`
    /// combines the shards' reports. Default: from SLURM_ARRAY_TASK_ID/_COUNT or
    /// JOB_COMPLETION_INDEX + GRASPSIM_SHARD_COUNT when set.
    #[arg(long)]
    shard: Option<String>,
    /// Worker threads (default: all cores). The report does not depend on it (but timings).
    #[arg(long)]
    jobs: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A previous report.json: exit with status 4 if physical success dropped by more than
    /// --max-drop points, listing the scenes that went from success to failure.
    #[arg(long)]
    baseline: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0)]
    max_drop: f32,
    /// Gripper config (default: the suite's, else robots/parallel_jaw.toml).
    #[arg(long)]
    gripper: Option<PathBuf>,
    /// Extra folders for the URDF's package:// URIs.
    #[arg(long)]
    package_path: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct LabelArgs {
    /// Suite file (TOML).
    suite: PathBuf,
    /// Output folder; a folder labelled before with the same suite and settings is resumed.
    #[arg(long)]
    out: PathBuf,
    /// Candidate grasps executed per scene.
    #[arg(long, default_value_t = 96)]
    candidates: usize,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Seed of the candidate draw (default: the suite's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Also write the suite's cached ground truth (its `ground_truth` file) from the result.
    #[arg(long)]
    update_ground_truth: bool,
    /// Label shard I of N (0-based) of the scenes into the same --out; afterwards an unsharded
    /// `label … --update-ground-truth` finds them done and writes the ground truth. Default:
    /// from SLURM_ARRAY_TASK_ID/_COUNT or JOB_COMPLETION_INDEX + GRASPSIM_SHARD_COUNT when set.
    #[arg(long)]
    shard: Option<String>,
    /// Gripper config (default: the suite's, else robots/parallel_jaw.toml).
    #[arg(long)]
    gripper: Option<PathBuf>,
    /// Extra folders for the URDF's package:// URIs.
    #[arg(long)]
    package_path: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// Dataset folder.
    data_dir: PathBuf,
    /// Network (§3 of the paper).
    #[arg(long, value_enum, default_value = "graspingnet")]
    arch: graspsim::model::Arch,
    /// Weights file to write; the card (NAME.json) and curves (NAME.curves.csv/.png) go beside.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 30)]
    epochs: usize,
    /// Multiply the learning rate by 0.1 every this many epochs (the paper: 60).
    #[arg(long, default_value_t = 10)]
    decay_every: usize,
    #[arg(long, default_value_t = 0.01)]
    learning_rate: f64,
    #[arg(long, default_value_t = 64)]
    batch_size: usize,
    /// Patches per class per epoch at most.
    #[arg(long, default_value_t = 20000)]
    max_per_class: usize,
    /// Add height above the table (from depth) as a fourth input channel.
    #[arg(long)]
    depth: bool,
    /// Turn off augmentation (translation, rotation, scaling, flips, brightness).
    #[arg(long)]
    no_augment: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

#[derive(clap::Args)]
struct DetectArgs {
    /// An image (PNG), e.g. a Cornell pcdNNNNr.png, or a folder of them.
    input: PathBuf,
    /// Depth for a single image (16-bit PNG in 0.1 mm, or a float TIFF in metres); for a
    /// folder, `--depth` alone uses each image's pcdNNNNd file.
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    depth: Option<PathBuf>,
    /// pso-cnn, grid-cnn, antipodal, random, or external:<command>.
    #[arg(long, default_value = "pso-cnn")]
    detector: String,
    /// CNN weights (the card NAME.json beside them names the architecture).
    #[arg(long, default_value = "models/graspingnet.safetensors")]
    model: PathBuf,
    /// Rectangles per image, best first (multigrasp).
    #[arg(long, default_value_t = 5)]
    top_k: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Crop a square this size at the image centre first (§5.2: 300 for Cornell's 640×480) …
    #[arg(long)]
    crop: Option<u32>,
    /// … and resize it to this.
    #[arg(long, default_value_t = 224)]
    resize: u32,
    /// The widest opening the gripper has, in pixels of the detector's input.
    #[arg(long, default_value_t = 80.0)]
    max_opening_px: f32,
    /// camera.json of the image (from `render`), for depth and external detectors.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Write the predictions (JSON lines) here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw the rectangles on the image (single image only).
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Plot the swarm's best score per iteration (pso-cnn, single image only).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Worker threads for a folder (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

// candle allocates and frees large buffers per layer; glibc's malloc returned them to the kernel
// and page-faulted them back (measured: 40 s of system time against 67 s of user time).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("GRASPSIM_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .without_time()
        .init();
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn dispatch(cmd: Command) -> Result<ExitCode> {
    match cmd {
        Command::Scenes { suite } => {
            let suite = Suite::load(&suite)?;
            print!("{}", graspsim::scene::suite::describe(&suite));
        }
        Command::Render {
            suite,
            scene,
            out,
            seed,
        } => {
            let suite = Suite::load(&suite)?;
            let scene = suite.scene(scene.as_deref().unwrap_or("0"))?;
            let mut world = World::build(&suite, scene, &MeshCache::from_env())?;
            let settle = world.settle(&suite.spec.physics);
            if !settle.fell_off.is_empty() {
                eprintln!(
                    "warning: objects fell off the table: {}",
                    settle.fell_off.join(", ")
                );
            }
            if !settle.at_rest {
                eprintln!(
                    "warning: the scene did not come to rest in {:.1} s (still moving: {})",
                    settle.time_s,
                    settle.moving.join(", ")
                );
            }
            world.update_queries();
            let camera = Camera::from(&suite.spec.camera);
            let seed = seed.unwrap_or_else(|| {
                graspsim::scene::suite::mix_seed(suite.spec.seed, scene.index as u64)
            });
            let frame = render::render(&world, &camera, &suite.spec.render, seed);
            frame.write_dir(&out)?;
            println!(
                "scene {:?}: settled in {:.2} s; wrote {}/{{rgb,depth,mask}}.png and camera.json",
                scene.name,
                settle.time_s,
                out.display()
            );
        }
        Command::Eval {
            data_dir,
            predictions,
            top_k,
            split,
            folds,
            fold,
            json,
        } => {
            let split = split.map(|kind| Split { kind, folds, fold });
            let report = graspsim::eval::evaluate(&data_dir, &predictions, top_k, split)?;
            print!("{}", report.summary());
            if let Some(path) = json {
                let text =
                    serde_json::to_string_pretty(&report).context("serialising the report")?;
                graspsim::util::write_atomic(&path, text.as_bytes())
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
        Command::Try {
            suite,
            scene,
            grasp,
            world,
            gripper,
            package_path,
            record,
        } => {
            let suite = Suite::load(&suite)?;
            let scene = suite.scene(&scene)?;
            let cache = MeshCache::from_env();
            let gripper_path = gripper.unwrap_or_else(|| suite.gripper_path());
            let gripper = Gripper::load(&gripper_path, &package_path, &cache)?;
            let camera = Camera::from(&suite.spec.camera);
            if grasp.as_ref().is_some_and(|g| g.len() != 5)
                || world.as_ref().is_some_and(|w| w.len() != 4)
            {
                anyhow::bail!("--grasp takes 5 numbers u,v,theta_deg,h,w and --world 4 numbers x,y,yaw_deg,opening_m");
            }
            let pose = match (grasp, world) {
                (Some(g), _) => {
                    let rect = graspsim::grasp::Grasp::new(g[0], g[1], g[2], g[3], g[4]);
                    GraspPose::from_rectangle(&rect, &camera)
                }
                (None, Some(v)) => GraspPose {
                    x_m: v[0],
                    y_m: v[1],
                    yaw_deg: v[2],
                    opening_m: v[3],
                    fingertip_z_m: None,
                },
                (None, None) => {
                    anyhow::bail!("give --grasp u,v,theta_deg,h,w or --world x,y,yaw_deg,opening_m")
                }
            };
            if [pose.x_m, pose.y_m, pose.yaw_deg, pose.opening_m]
                .iter()
                .any(|v| !v.is_finite())
                || pose.opening_m <= 0.0
            {
                anyhow::bail!(
                    "the grasp needs finite numbers and a positive opening, got {pose:?}"
                );
            }
            let (outcome, settle) = match &record {
                None => {
                    let mut w = World::build(&suite, scene, &cache)?;
                    let settle = w.settle(&suite.spec.physics);
                    let outcome = graspsim::trial::run(&mut w, &gripper, &pose, &suite.spec.trial);
                    (outcome, settle)
                }
                Some(path) => {
                    let prepared = graspsim::label::prepare(&suite, scene, &cache)
                        .map_err(|m| anyhow::anyhow!("scene {}: {m}", scene.name))?;
                    let (outcome, rec) =
                        graspsim::run::record_one(&suite, scene, &prepared, &gripper, &pose);
                    let cfg = graspsim::run::RunConfig {
                        detector: "given".into(),
                        top_k: 1,
                        seed: 0,
                    };
                    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
                    let info = graspsim::run::RecordingInfo {
                        suite: &suite,
                        gripper: &gripper,
                        detector: "given",
                        model: None,
                        model_sha256: None,
                        cfg: &cfg,
                        command_line: &command_line,
                    };
                    let (metadata, attachments) = info.metadata()?;
                    let mut r = graspsim::record::Recorder::create(path, metadata, &attachments)?;
                    r.write_scene(&rec)?;
                    r.finish()?;
                    eprintln!("recorded {}", path.display());
                    (outcome, prepared.settle)
                }
            };
            let json = serde_json::json!({ "scene": scene.name, "grasp": pose, "settle": settle, "outcome": outcome });
            println!("{}", serde_json::to_string_pretty(&json)?);
        }
        Command::Trials(a) => trials(a)?,
        Command::Label(a) => return label(a),
        Command::Train(a) => train_command(a)?,
        Command::Detect(a) => detect(a)?,
        Command::Run(a) => return run(a),
        Command::Replay(a) => return replay(a),
        Command::Merge(a) => return merge(a),
        Command::Bench { quick, json } => {
            let inputs = graspsim::bench::BenchInputs::bundled(Path::new("."))
                .context("bench runs from the repository root (it needs scenes/default.toml, robots/ and models/)")?;
            let r = graspsim::bench::bench(&inputs, quick, &|m| eprintln!("bench: {m}"))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                print!("{}", r.table());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct TrialsArgs {
    /// Input: one JSON object per line, `{"id", "object": {…suite object…} | "family" + "seed",
    /// "pose": {"position_m", "orientation"}?, "settle": "in_place"|"drop", "grasps": [{"x_m",
    /// "y_m", "yaw_deg", "opening_m", "fingertip_z_m"?, "kind"?}]}`; paths relative to the file.
    input: PathBuf,
    /// Output JSON lines, one per grasp (default: standard output). Written whole or not at all.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Take the table, physics and trial protocol from this suite (default: the defaults).
    #[arg(long)]
    suite: Option<PathBuf>,
    /// Gripper config (default: the suite's, else robots/parallel_jaw.toml).
    #[arg(long)]
    gripper: Option<PathBuf>,
    /// Extra folders for the URDF's package:// URIs.
    #[arg(long)]
    package_path: Vec<PathBuf>,
    /// Worker threads (default: one per core). Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Also write each object's collision geometry (body frame) as DIR/ID.json, so that another
    /// simulator can build the same object.
    #[arg(long)]
    geometry: Option<PathBuf>,
}

fn trials(a: TrialsArgs) -> Result<()> {
    use graspsim::trial::batch;
    let b = batch::Batch::load(&a.input)?;
    let (settings, gripper_path) = match &a.suite {
        Some(p) => {
            let s = Suite::load(p)?;
            let g = s.gripper_path();
            (s.spec, g)
        }
        None => (
            graspsim::scene::SuiteSpec::default(),
            PathBuf::from("robots/parallel_jaw.toml"),
        ),
    };
    let cache = MeshCache::from_env();
    let gripper = Gripper::load(&a.gripper.unwrap_or(gripper_path), &a.package_path, &cache)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()?;
    let bar = graspsim::util::progress_bar(b.lines.len() as u64, "objects");
    let results = batch::run_batch(
        &b,
        &settings,
        &gripper,
        &cache,
        &pool,
        a.geometry.as_deref(),
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    let text = batch::to_json_lines(&results);
    let held = results.iter().filter(|r| r.success).count();
    eprintln!(
        "{} grasps on {} objects: {held} held",
        results.len(),
        b.lines.len()
    );
    match &a.out {
        Some(p) => graspsim::util::write_atomic(p, text.as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}

fn label(a: LabelArgs) -> Result<ExitCode> {
    use graspsim::label::{self, truth::GroundTruth, LabelSettings};
    let LabelArgs {
        suite,
        out,
        candidates,
        jobs,
        seed,
        update_ground_truth,
        gripper,
        package_path,
        shard,
    } = a;
    if candidates == 0 {
        anyhow::bail!("--candidates must be at least 1");
    }
    let shard =
        graspsim::scene::suite::Shard::choose(shard.as_deref()).map_err(anyhow::Error::msg)?;
    if shard.is_some() && update_ground_truth {
        anyhow::bail!(
            "--update-ground-truth needs every scene: label the shards without it, then run the same \
             label command unsharded with it (it finds the shards' scenes done)"
        );
    }
    let suite = Suite::load(&suite)?;
    let suite = match shard {
        Some(s) => {
            eprintln!(
                "shard {s}: {} of the suite's scenes",
                suite.shard(s).scenes.len()
            );
            suite.shard(s)
        }
        None => suite,
    };
    let cache = MeshCache::from_env();
    let gripper = Gripper::load(
        &gripper.unwrap_or_else(|| suite.gripper_path()),
        &package_path,
        &cache,
    )?;
    let truth_path = if update_ground_truth {
        Some(label::truth::path(&suite)?)
    } else {
        None
    };
    let settings = LabelSettings::new(candidates, seed.unwrap_or(suite.spec.seed));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    let progress = graspsim::util::progress_bar(0, "candidates");
    let labelled =
        pool.install(|| label::label_suite(&suite, &gripper, &cache, &out, &settings, &progress))?;
    progress.finish_and_clear();
    print!("{}", labelled.stats.summary());
    println!(
        "wrote {} (Cornell format; {} has the statistics)",
        out.display(),
        label::stats_file(&suite)
    );
    if !labelled.stats.skipped.is_empty() {
        eprintln!(
            "error: {} of {} scenes could not be labelled (listed above); the others are complete",
            labelled.stats.skipped.len(),
            suite.scenes.len()
        );
        if truth_path.is_some() {
            eprintln!("the ground truth was not updated: it needs every scene");
        }
        return Ok(ExitCode::from(2));
    }
    if let Some(path) = truth_path {
        GroundTruth::from_records(&suite, &settings, &labelled.records).save(&path)?;
        println!("updated the ground truth {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn train_command(a: TrainArgs) -> Result<()> {
    let cfg = graspsim::train::TrainConfig {
        arch: a.arch,
        channels: if a.depth {
            graspsim::model::Channels::Rgbd
        } else {
            graspsim::model::Channels::Rgb
        },
        epochs: a.epochs,
        batch_size: a.batch_size,
        learning_rate: a.learning_rate,
        decay_every: a.decay_every,
        max_per_class: a.max_per_class,
        augment: !a.no_augment,
        seed: a.seed,
        ..Default::default()
    };
    train(&a.data_dir, &a.out, &cfg, a.jobs)
}

fn train(
    data_dir: &std::path::Path,
    out: &std::path::Path,
    cfg: &graspsim::train::TrainConfig,
    jobs: Option<usize>,
) -> Result<()> {
    use graspsim::model::ModelCard;
    use graspsim::train;
    if cfg.epochs == 0 || cfg.batch_size < 2 {
        anyhow::bail!("--epochs must be at least 1 and --batch-size at least 2");
    }
    if out.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        anyhow::bail!("--out must name a .safetensors file, got {}", out.display());
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    let progress = graspsim::util::progress_bar(0, "batches");
    let stem = out.with_extension("");
    let csv_path = stem.with_extension("curves.csv");
    // Every epoch's state is kept beside the output; a stopped training resumes from it.
    let checkpoint = stem.with_extension("checkpoint");
    let mut first = true;
    let trained = pool.install(|| {
        train::train(
            data_dir,
            cfg,
            Some(&checkpoint),
            &progress,
            &mut |history, best| {
                let e = history.last().expect("an epoch just finished");
                if first && history.len() > 1 {
                    graspsim::util::say(
                        &progress,
                        format!(
                            "resumed after epoch {} from {}.json",
                            history.len() - 1,
                            checkpoint.display()
                        ),
                    );
                }
                first = false;
                let mark = if best { "  best" } else { "" };
                graspsim::util::say(&progress, format!("{}{mark}", e.line()));
                // Curves so far, so that a long run can be watched.
                graspsim::util::write_atomic(&csv_path, train::curves_csv(history).as_bytes())
                    .map_err(|e| {
                        train::TrainError::Data(format!("cannot write {}: {e}", csv_path.display()))
                    })
            },
        )
    })?;
    progress.finish_and_clear();
    let best = &trained.history[trained.best_epoch - 1];
    let (reference, fast) = pool.install(|| throughput(&trained.model));
    let serde_json::Value::Object(info) = serde_json::json!({
        "data": data_dir.display().to_string(),
        "train_images_positives_negatives": trained.train_set,
        "val_images_positives_negatives": trained.val_set,
        "epochs": cfg.epochs,
        "best_epoch": trained.best_epoch,
        "train_accuracy": best.train_accuracy,
        "val_accuracy": best.val_accuracy,
        "val_positive_accuracy": best.val_positive_accuracy,
        "val_negative_accuracy": best.val_negative_accuracy,
        "train_seconds": trained.history.iter().map(|e| e.seconds).sum::<f32>(),
        "config": cfg,
        "patches_per_s_reference_batch256": reference,
        "patches_per_s_fast_batch256": fast,
        "date": graspsim::util::now_rfc3339(),
        "git_commit": graspsim::util::git_commit(),
        "graspsim_version": graspsim::VERSION,
    }) else {
        unreachable!("json! of a map is an object")
    };
    let card = ModelCard {
        arch: cfg.arch,
        channels: cfg.channels,
        parameters: trained.model.parameter_count(),
        training: info,
    };
    trained.model.save(out, &card)?;
    train::remove_checkpoint(&checkpoint);
    let png = stem.with_extension("curves.png");
    graspsim::render::write_png(&png, &train::curves_png(&trained.history, cfg.arch.name()))?;
    println!(
        "best epoch {} of {}: validation accuracy {:.1} % (train {:.1} %); wrote {}, its card, {} and {}",
        trained.best_epoch,
        cfg.epochs,
        100.0 * best.val_accuracy,
        100.0 * best.train_accuracy,
        out.display(),
        csv_path.display(),
        png.display()
    );
    Ok(())
}

fn detect(a: DetectArgs) -> Result<()> {
    use graspsim::detect::{self, batch, DetectorSettings};
    let pre = batch::Preprocess {
        crop: a.crop,
        resize: a.resize,
    };
    if a.top_k == 0 {
        anyhow::bail!("--top-k must be at least 1");
    }
    if !(a.max_opening_px.is_finite() && a.max_opening_px > 0.0) {
        anyhow::bail!("--max-opening-px must be a positive number");
    }
    let camera = match &a.camera {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            let file: graspsim::render::CameraFile = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a camera.json", p.display()))?;
            Some(file.camera)
        }
        None => None,
    };
    if a.trace.is_some() && a.detector != "pso-cnn" {
        anyhow::bail!("--trace needs the pso-cnn detector (the others keep no swarm)");
    }
    let needs_model = matches!(a.detector.as_str(), "pso-cnn" | "grid-cnn");
    let model = if needs_model {
        Some(std::sync::Arc::new(graspsim::model::Model::load(&a.model)?))
    } else {
        None
    };
    let settings = DetectorSettings::new(a.max_opening_px);
    // Fails early on an unknown name.
    detect::by_name(&a.detector, model.clone(), &settings)?;
    let make = || detect::by_name(&a.detector, model.clone(), &settings);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    if a.input.is_dir() {
        if a.overlay.is_some() || a.trace.is_some() {
            anyhow::bail!("--overlay and --trace draw one image: give an image, not a folder");
        }
        let images = batch::folder_images(&a.input).map_err(anyhow::Error::msg)?;
        let progress = graspsim::util::progress_bar(0, "images");
        let use_depth = a.depth.is_some();
        let found = pool
            .install(|| {
                batch::detect_all(
                    &images,
                    use_depth,
                    camera.as_ref(),
                    pre,
                    a.top_k,
                    a.seed,
                    &make,
                    &progress,
                )
            })
            .map_err(anyhow::Error::msg)?;
        progress.finish_and_clear();
        let lines: String = found
            .iter()
            .map(|d| serde_json::json!({"image": d.image, "grasps": d.grasps}).to_string() + "\n")
            .collect();
        match &a.json {
            Some(p) => graspsim::util::write_atomic(p, lines.as_bytes())
                .with_context(|| format!("cannot write {}", p.display()))?,
            None => print!("{lines}"),
        }
        let st = batch::stats(&found);
        eprintln!(
            "{}: {} images, {:.1} ms median, {:.1} ms p95, {:.0} CNN evaluations per image",
            a.detector, st.images, st.median_ms, st.p95_ms, st.mean_evaluations
        );
        return Ok(());
    }
    let depth_path = a.depth.filter(|p| !p.as_os_str().is_empty());
    let loaded = batch::load(&a.input, depth_path.as_deref(), camera.as_ref(), pre)
        .map_err(anyhow::Error::msg)?;
    let input = detect::DetectInput {
        id: a
            .input
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default(),
        rgb: &loaded.rgb,
        depth: loaded.depth.as_deref().map(|d| (d, loaded.camera_height_m)),
        camera,
        rgb_path: pre.crop.is_none().then(|| a.input.clone()),
        depth_path: if pre.crop.is_none() {
            depth_path.clone()
        } else {
            None
        },
    };
    let mut det = make()?;
    let found = pool.install(|| det.detect(&input, a.top_k, a.seed))?;
    let grasps: Vec<_> = found
        .grasps
        .iter()
        .map(|g| loaded.to_file_pixels(g))
        .collect();
    let name = a
        .input
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let line = serde_json::json!({"image": name, "grasps": grasps}).to_string();
    match &a.json {
        Some(p) => graspsim::util::write_atomic(p, format!("{line}\n").as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?,
        None => println!("{line}"),
    }
    eprintln!(
        "{}: {} rectangles in {:.1} ms, {} CNN evaluations",
        a.detector,
        grasps.len(),
        found.millis,
        found.evaluations
    );
    if let Some(p) = &a.overlay {
        let src = image::open(&a.input)
            .with_context(|| format!("cannot read {}", a.input.display()))?
            .to_rgb8();
        let scale = 2u32;
        let mut img = image::imageops::resize(
            &src,
            src.width() * scale,
            src.height() * scale,
            image::imageops::FilterType::Nearest,
        );
        use graspsim::draw;
        for (i, g) in grasps.iter().enumerate().rev() {
            let (jaw, open, width) = if i == 0 {
                (draw::RED, draw::BLUE, 2)
            } else {
                (draw::YELLOW, draw::GREY, 1)
            };
            draw::grasp(&mut img, g, scale as f32, jaw, open, width);
        }
        graspsim::render::write_png(p, &img)?;
    }
    if let Some(p) = &a.trace {
        let pts = found
            .trace
            .iter()
            .enumerate()
            .map(|(i, t)| (i as f32, t.gbest_score))
            .collect();
        let chart = graspsim::draw::line_chart(
            "PSO: best score per iteration",
            "iteration (initialisation rounds first)",
            "gbest score",
            &[graspsim::draw::Series {
                name: "gbest".into(),
                color: graspsim::draw::BLUE,
                points: pts,
            }],
        );
        graspsim::render::write_png(p, &chart)?;
    }
    Ok(())
}

/// Patches per second through the model at batch 256 (reference path, and the fast path where the
/// architecture has one), measured on 4,096 patches.
fn throughput(model: &graspsim::model::Model) -> (f32, Option<f32>) {
    let per = model.channels.count() * graspsim::model::PATCH * graspsim::model::PATCH;
    let x: Vec<f32> = (0..256 * per)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
        .collect();
    let time = |f: &dyn Fn()| {
        f();
        let t = std::time::Instant::now();
        for _ in 0..16 {
            f();
        }
        4096.0 / t.elapsed().as_secs_f32()
    };
    let reference = time(&|| {
        let _ = model.probabilities_reference(&x, 256);
    });
    let fast = model.fast.as_ref().map(|f| {
        time(&|| {
            let _ = f.probabilities(&x, 256);
        })
    });
    (reference, fast)
}

fn run(a: RunArgs) -> Result<ExitCode> {
    use graspsim::run::{self, report, Report, RunConfig};
    if a.top_k == 0 {
        anyhow::bail!("--top-k must be at least 1");
    }
    let baseline = read_report(a.baseline.as_deref(), "baseline")?;
    let shard =
        graspsim::scene::suite::Shard::choose(a.shard.as_deref()).map_err(anyhow::Error::msg)?;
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
    let cache = MeshCache::from_env();
    let gripper = Gripper::load(
        &a.gripper.clone().unwrap_or_else(|| suite.gripper_path()),
        &a.package_path,
        &cache,
    )?;
    let needs_model = matches!(a.detector.as_str(), "pso-cnn" | "grid-cnn");
    let (model, model_hash) = if needs_model {
        let bytes = std::fs::read(&a.model)
            .with_context(|| format!("cannot read the model {}", a.model.display()))?;
        (
            Some(std::sync::Arc::new(graspsim::model::Model::load(&a.model)?)),
            Some(graspsim::util::sha256_hex(&bytes)),
        )
    } else {
        (None, None)
    };
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let cfg = RunConfig {
        detector: a.detector.clone(),
        top_k: a.top_k,
        seed: a.seed,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    let mcap_path = run::recording_path(&out_dir);
    let recorder = if a.no_record {
        None
    } else {
        let meta = run::RecordingInfo {
            suite: &suite,
            gripper: &gripper,
            detector: &a.detector,
            model: needs_model.then_some(a.model.as_path()),
            model_sha256: model_hash.as_deref(),
            cfg: &cfg,
            command_line: &command_line,
        };
        let (metadata, attachments) = meta.metadata()?;
        let r = graspsim::record::Recorder::create(&mcap_path, metadata, &attachments)?;
        Some(std::sync::Mutex::new(graspsim::record::InOrder::new(r)))
    };
    stop_on_ctrl_c();
    let progress = graspsim::util::progress_bar(0, "scenes");
    let sink = |position: usize, scene: graspsim::record::SceneRecording| {
        if let Some(r) = &recorder {
            r.lock()
                .expect("the recorder lock is never poisoned")
                .push(position, scene);
        }
    };
    let sink_ref: &(dyn Fn(usize, graspsim::record::SceneRecording) + Sync) = &sink;
    let output = pool.install(|| {
        run::run_suite(
            &suite,
            &gripper,
            model,
            &cfg,
            &cache,
            &progress,
            recorder.is_some().then_some(sink_ref),
        )
    })?;
    progress.finish_and_clear();
    let (scenes, images): (Vec<_>, Vec<_>) = output.results.into_iter().unzip();
    let recording = match recorder {
        Some(r) => {
            let line = format!(
                "run finished: {} scene(s){}",
                scenes.len(),
                if output.interrupted {
                    ", interrupted"
                } else {
                    ""
                }
            );
            let p = r
                .into_inner()
                .expect("the recorder lock is never poisoned")
                .finish(&line)?;
            Some(p.display().to_string())
        }
        None => None,
    };
    if output.interrupted {
        eprintln!(
            "interrupted: {} of {} scenes finished; reporting those",
            scenes.len(),
            suite.scenes.len()
        );
    }
    let rep = Report {
        graspsim_version: graspsim::VERSION.into(),
        git_commit: graspsim::util::git_commit(),
        command_line,
        suite: suite.spec.name.clone(),
        suite_hash: suite.hash.clone(),
        detector: a.detector.clone(),
        model: needs_model.then(|| a.model.display().to_string()),
        model_sha256: model_hash,
        top_k: a.top_k,
        seed: a.seed,
        rows: report::rows(&scenes),
        scenes,
        interrupted: output.interrupted,
        recording,
        shard,
        recordings: Vec::new(),
    };
    print!("{}", rep.table());
    let (json_path, sheet_path) = run::output_paths(&out_dir);
    graspsim::util::write_atomic(&json_path, serde_json::to_string_pretty(&rep)?.as_bytes())
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    graspsim::render::write_png(&sheet_path, &report::contact_sheet(&rep.scenes, &images))?;
    println!("wrote {} and {}", json_path.display(), sheet_path.display());
    if let Some(r) = &rep.recording {
        println!("recorded {r} (open it in Foxglove, or `graspsim replay {r} --list`)");
    }
    if rep.interrupted {
        return Ok(ExitCode::from(130));
    }
    if let Some(code) = regression_check(baseline.as_ref(), &rep, a.max_drop) {
        return Ok(code);
    }
    Ok(ExitCode::SUCCESS)
}

/// The first Ctrl-C lets the scenes in hand finish and the run report them (and close its
/// recording); a second one quits at once.
fn stop_on_ctrl_c() {
    let result = ctrlc::set_handler(|| {
        if graspsim::util::interrupted() {
            eprintln!("\nstopped");
            std::process::exit(130);
        }
        graspsim::util::interrupt();
        eprintln!("\nstopping after the scenes in hand (Ctrl-C again to quit now)");
    });
    if let Err(e) = result {
        tracing::warn!("cannot catch Ctrl-C: {e}");
    }
}

fn replay(a: ReplayArgs) -> Result<ExitCode> {
    use graspsim::replay;
    let rec = graspsim::record::read::Recording::open(&a.file)?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "note: {} is incomplete ({why}); reading what it holds",
            a.file.display()
        );
    }
    if a.list {
        let rows = replay::list(&rec)?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            print!("{}", replay::list_table(&rows));
        }
    }
    if let (Some(n), Some(dir)) = (a.trial, &a.export) {
        let e = replay::export(&rec, n, dir)?;
        println!(
            "exported trial {n} to {}: {}{}{} frames{}",
            dir.display(),
            if e.annotated.is_some() {
                "annotated.png, "
            } else {
                ""
            },
            if e.pso_plot.is_some() {
                "pso.png, "
            } else {
                ""
            },
            e.frames.len(),
            if e.gif.is_some() { ", trial.gif" } else { "" }
        );
    }
    if a.verify {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(a.jobs.unwrap_or(0))
            .build()
            .context("cannot start worker threads")?;
        let progress = graspsim::util::progress_bar(0, "trials");
        let inputs = replay::VerifyInputs {
            package_path: a.package_path.clone(),
        };
        let v = pool.install(|| replay::verify(&rec, &inputs, &progress))?;
        progress.finish_and_clear();
        if a.json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            for n in &v.notes {
                println!("note: {n}");
            }
            for m in &v.mismatches {
                println!("trial {} ({}): {}", m.trial, m.scene, m.what);
            }
            println!(
                "{} trial(s) re-run: {}",
                v.trials,
                if v.mismatches.is_empty() {
                    "all reproduce bit for bit".to_string()
                } else {
                    format!("{} mismatch(es)", v.mismatches.len())
                }
            );
        }
        if !v.mismatches.is_empty() {
            return Ok(ExitCode::from(5));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn read_report(
    path: Option<&std::path::Path>,
    what: &str,
) -> Result<Option<graspsim::run::Report>> {
    let Some(p) = path else { return Ok(None) };
    let text = std::fs::read_to_string(p)
        .with_context(|| format!("cannot read the {what} {}", p.display()))?;
    Ok(Some(serde_json::from_str(&text).with_context(|| {
        format!("{}: not a graspsim report.json", p.display())
    })?))
}

/// Prints the comparison with the baseline; `Some(4)` when success dropped too far.
fn regression_check(
    baseline: Option<&graspsim::run::Report>,
    rep: &graspsim::run::Report,
    max_drop: f32,
) -> Option<ExitCode> {
    let base = baseline?;
    let r = graspsim::run::report::compare(base, rep, max_drop);
    println!(
        "against the baseline: physical success {:+.1} points",
        -r.drop_points
    );
    for s in &r.newly_failing {
        println!("  newly failing: {s}");
    }
    if r.regressed {
        eprintln!(
            "error: physical success dropped {:.1} points, more than --max-drop {:.1}",
            r.drop_points, max_drop
        );
        return Some(ExitCode::from(4));
    }
    None
}

fn merge(a: MergeArgs) -> Result<ExitCode> {
    let baseline = read_report(a.baseline.as_deref(), "baseline")?;
    let mut shards = Vec::new();
    for p in &a.reports {
        shards.push(read_report(Some(p), "report")?.expect("a path was given"));
    }
    let rep = graspsim::run::report::merge(shards).map_err(anyhow::Error::msg)?;
    print!("{}", rep.table());
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let path = a.out.join("report.json");
    graspsim::util::write_atomic(&path, serde_json::to_string_pretty(&rep)?.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!(
        "wrote {} from {} shard reports",
        path.display(),
        a.reports.len()
    );
    for r in &rep.recordings {
        println!("  recording: {r}");
    }
    if let Some(code) = regression_check(baseline.as_ref(), &rep, a.max_drop) {
        return Ok(code);
    }
    Ok(if rep.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}
