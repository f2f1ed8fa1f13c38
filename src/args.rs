//! The command line's flags: every command and flag defined once, with its help text. The
//! binary's own module (the library never sees clap).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use graspsim::gripper::Gripper;
use graspsim::model::LoadedModel;
use graspsim::scene::suite::Shard;
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::uncertainty::Sampling;

use graspsim::cornell::SplitKind;

#[derive(Parser)]
#[command(
    name = "graspsim",
    version,
    about = "Validate robotic grasps in simulation"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Args)]
pub struct GripperArgs {
    /// Gripper config (default: the suite's, else robots/parallel_jaw.toml).
    #[arg(long)]
    pub gripper: Option<PathBuf>,
    /// Extra folders for the URDF's package:// URIs.
    #[arg(long)]
    pub package_path: Vec<PathBuf>,
}

#[derive(Args)]
pub struct Jobs {
    /// Worker threads (default: one per core). Results do not depend on it (but timings).
    #[arg(long)]
    pub jobs: Option<usize>,
}

#[derive(Args)]
pub struct DetectorArgs {
    /// pso-cnn, grid-cnn, antipodal, random, or external:<command>. Quote an external command
    /// that has arguments or spaces, as one shell word: --detector "external:python3 det.py --gpu".
    #[arg(long, default_value = "pso-cnn")]
    pub detector: String,
    /// Seconds an external detector may take for one image (its first includes loading a model)
    /// before it is stopped and the run ends with an error.
    #[arg(long, default_value_t = 30.0, value_name = "S", value_parser = positive_seconds)]
    pub detector_timeout_s: f32,
    /// CNN weights for pso-cnn and grid-cnn (the card NAME.json beside them names the network).
    #[arg(long, default_value = "models/graspingnet.safetensors")]
    pub model: PathBuf,
}

/// A number of seconds above zero (and below a day: `Duration` takes no infinity).
fn positive_seconds(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v > 0.0 && v <= 86_400.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a number of seconds above 0 (at most 86400)"
        )),
    }
}

#[derive(Args)]
pub struct ShardArg {
    /// Shard I of N (0-based: 0/4 … 3/4). Default: from SLURM_ARRAY_TASK_ID/_COUNT or
    /// JOB_COMPLETION_INDEX + GRASPSIM_SHARD_COUNT when set.
    #[arg(long)]
    pub shard: Option<String>,
}

#[derive(Args)]
pub struct Baseline {
    /// A previous report.json: exit with status 4 if physical success dropped by more than
    /// --max-drop points, listing the scenes that went from success to failure.
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0)]
    pub max_drop: f32,
}

#[derive(Subcommand)]
pub enum Command {
    /// List a suite's scenes and their objects, each loaded as a world takes it, with what its
    /// files state that could not be used (warnings; errors with --strict).
    Scenes(ScenesArgs),
    /// Settle one scene and write rgb.png, depth.png, mask.png and camera.json.
    Render(RenderArgs),
    /// Score predicted grasps against a Cornell-format dataset with the rectangle metric.
    Eval(EvalArgs),
    /// Settle a scene and carry out one grasp in physics, as `run` does; prints JSON.
    Try(TryArgs),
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
    /// What graspsim reads from a hand's config and URDF (palm, fingers, which limit is open, the
    /// axes, stroke, force, speed, TCP, masses), and a picture of it open and closed.
    Gripper(GripperCmdArgs),
    /// Combine the reports of a sharded run into one, equal to the unsharded run's.
    Merge(MergeArgs),
    /// What every stage costs here, with 1 and 2 workers, against the goals (run from the
    /// repository root: it uses scenes/default.toml and the bundled model).
    Bench(BenchArgs),
}

#[derive(Args)]
pub struct ScenesArgs {
    pub suite: PathBuf,
    /// Make every warning about what a file states (a missing material library or texture, a
    /// tensor no rigid body has, a likely placeholder tensor) an error, as the suite key
    /// `strict = true` does.
    #[arg(long)]
    pub strict: bool,
}

#[derive(Args)]
pub struct RenderArgs {
    pub suite: PathBuf,
    /// Scene name or index (default: the first).
    #[arg(long)]
    pub scene: Option<String>,
    #[arg(long, default_value = "logs/render")]
    pub out: PathBuf,
    /// Seed for domain randomisation (default: the suite's seed mixed with the scene index).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Args)]
pub struct EvalArgs {
    /// Dataset folder (pcdNNNNr.png, pcdNNNNcpos.txt, ...).
    pub data_dir: PathBuf,
    /// Predictions, one JSON line per image, grasps best first.
    #[arg(long)]
    pub predictions: PathBuf,
    /// Also report whether any of the top K grasps is correct (the paper's multigrasp).
    #[arg(long, default_value_t = 5)]
    pub top_k: usize,
    /// Evaluate only the test fold of an image-wise or object-wise split.
    /// image (images shuffled into folds) or object (an object's images in one fold).
    #[arg(long)]
    pub split: Option<SplitKind>,
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    #[arg(long, default_value_t = 0)]
    pub fold: usize,
    /// Write per-image results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args)]
pub struct TryArgs {
    pub suite: PathBuf,
    /// Scene name or index.
    #[arg(long)]
    pub scene: String,
    /// An image rectangle: u,v,theta_deg,h,w (pixels, degrees).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "world",
        required_unless_present_any = ["world", "pose"]
    )]
    pub grasp: Option<Vec<f32>>,
    /// A world grasp: x,y,yaw_deg,opening_m.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "pose"
    )]
    pub world: Option<Vec<f32>>,
    /// A grasp from any direction: the hand's frame as 16 numbers (a 4 × 4 transform, row by
    /// row) or 7 (x,y,z,qx,qy,qz,qw), in --convention's terms; with --opening.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "grasp",
        requires = "opening"
    )]
    pub pose: Option<Vec<f32>>,
    /// The opening (m) of a --pose grasp.
    #[arg(long)]
    pub opening: Option<f32>,
    /// Whose frame --pose is: graspsim (at the TCP, x closing, −z approaching), acronym,
    /// contact-graspnet, graspgen-franka, graspgen-robotiq-2f-140 or graspnet
    /// (docs/grasp-frames.md).
    #[arg(long, default_value = "graspsim")]
    pub convention: String,
    #[command(flatten)]
    pub gripper: GripperArgs,
    /// Record the trial to MCAP (one sample only).
    #[arg(long, conflicts_with = "samples")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub sampling: SamplingArgs,
    #[command(flatten)]
    pub jobs: Jobs,
}

#[derive(Args)]
pub struct SamplingArgs {
    /// Try each executed grasp N times, each in a fresh copy of the settled scene with its own
    /// draw of the uncertainty (sample 0 is the nominal trial): p_success with its 95 % interval
    /// (default: the suite's [uncertainty] samples, else 1, the nominal trial alone).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100000))]
    pub samples: Option<u32>,
    /// The uncertainty the samples draw from: none, calibrated (~1 mm / 1°), typical (~3 mm /
    /// 3°, friction and mass ±20 %) or harsh (~6 mm / 6°, ±35 %, objects nudged) (default: the
    /// suite's [uncertainty], else typical).
    #[arg(long, value_name = "PRESET")]
    pub uncertainty: Option<String>,
    /// A grasp is robust when its p reaches this (default: the suite's, else 0.9).
    #[arg(long, value_name = "P")]
    pub robust_threshold: Option<f32>,
}

impl SamplingArgs {
    /// What to sample for `suite`: these flags over its [uncertainty].
    pub fn sampling(&self, suite: &Suite) -> Result<Option<Sampling>> {
        self.choose(Some(suite))
    }

    /// [`Self::sampling`] where there may be no suite.
    pub fn choose(&self, suite: Option<&Suite>) -> Result<Option<Sampling>> {
        Sampling::choose(
            suite.and_then(|s| s.spec.uncertainty.as_ref()),
            self.samples.map(|n| n as usize),
            self.uncertainty.as_deref(),
            self.robust_threshold,
        )
        .map_err(anyhow::Error::msg)
    }
}

#[derive(Args)]
pub struct TrialsArgs {
    /// One JSON object per line: `{"id", "object": {…} | "family" + "seed", "pose"?,
    /// "settle": "in_place"|"drop", "grasps": [{"x_m", "y_m", "yaw_deg", "opening_m",
    /// "fingertip_z_m"?, "kind"?}]}`; paths relative to the file.
    pub input: PathBuf,
    /// Output JSON lines (default: standard output). Written whole or not at all.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Take the table, physics and trial protocol from this suite (default: the defaults).
    #[arg(long)]
    pub suite: Option<PathBuf>,
    #[command(flatten)]
    pub gripper: GripperArgs,
    #[command(flatten)]
    pub jobs: Jobs,
    /// Also write each object's collision geometry as DIR/ID.json for another simulator.
    #[arg(long)]
    pub geometry: Option<PathBuf>,
    /// For lines without their own `samples` and `uncertainty`.
    #[command(flatten)]
    pub sampling: SamplingArgs,
}

#[derive(Args)]
pub struct LabelArgs {
    pub suite: PathBuf,
    /// Output folder; one labelled before with the same suite and settings is resumed.
    #[arg(long)]
    pub out: PathBuf,
    /// Candidate grasps executed per scene.
    #[arg(long, default_value_t = graspsim::label::DEFAULT_CANDIDATES)]
    pub candidates: usize,
    /// Seed of the candidate draw (default: the suite's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also write the suite's cached ground truth (its `ground_truth` file). Needs every
    /// scene: label shards without it, then run the same command unsharded with it.
    #[arg(long)]
    pub update_ground_truth: bool,
    /// Robust labels: a candidate that held is a positive only when its p over N samples
    /// reaches the robust threshold (see --samples, --uncertainty, --robust-threshold).
    #[command(flatten)]
    pub sampling: SamplingArgs,
    #[command(flatten)]
    pub shard: ShardArg,
    #[command(flatten)]
    pub gripper: GripperArgs,
    #[command(flatten)]
    pub jobs: Jobs,
}

#[derive(Args)]
pub struct TrainArgs {
    pub data_dir: PathBuf,
    /// Network (§3 of the paper): alexnet-s, graspingnet-v1 or graspingnet.
    #[arg(long, default_value = "graspingnet")]
    pub arch: graspsim::model::Arch,
    /// Weights file to write; the card (NAME.json) and curves (NAME.curves.csv/.png) go beside.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Multiply the learning rate by 0.1 every this many epochs (the paper: 60).
    #[arg(long, default_value_t = 10)]
    pub decay_every: usize,
    #[arg(long, default_value_t = 0.01)]
    pub learning_rate: f64,
    #[arg(long, default_value_t = 64)]
    pub batch_size: usize,
    /// Patches per class per epoch at most.
    #[arg(long, default_value_t = 20000)]
    pub max_per_class: usize,
    /// Add height above the table (from depth) as a fourth input channel.
    #[arg(long)]
    pub depth: bool,
    /// Add the rectangle's surroundings, unmasked at twice its size, as three more channels.
    #[arg(long, conflicts_with = "depth")]
    pub context: bool,
    /// Turn off augmentation (translation, rotation, scaling, flips, brightness).
    #[arg(long)]
    pub no_augment: bool,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub jobs: Jobs,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("action").required(true).args(["list", "export", "verify"])))]
pub struct ReplayArgs {
    /// A recording written by `run` or `try --record` (a killed run's .part file too).
    pub file: PathBuf,
    /// One line per trial: scene, detector, outcome, reason, IoU, rectangle pass, times.
    #[arg(long)]
    pub list: bool,
    /// With --list or --verify: JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The trial to export (its number in --list).
    #[arg(long, requires = "export")]
    pub trial: Option<usize>,
    /// Export trial --trial N as pictures into this folder: annotated.png, pso.png,
    /// frames/frame_NNNN.png (side and top views) and trial.gif.
    #[arg(long, requires = "trial")]
    pub export: Option<PathBuf>,
    /// Re-run every trial from what the file records and compare outcomes and final poses
    /// bit for bit; exit 5 on any mismatch.
    #[arg(long)]
    pub verify: bool,
    #[command(flatten)]
    pub jobs: Jobs,
    /// Extra folders for the gripper URDF's package:// URIs.
    #[arg(long)]
    pub package_path: Vec<PathBuf>,
}

#[derive(Args)]
pub struct GripperCmdArgs {
    /// The hand's config (TOML), e.g. robots/panda_hand.toml.
    pub config: PathBuf,
    /// Extra folders for the URDF's package:// URIs.
    #[arg(long)]
    pub package_path: Vec<PathBuf>,
    /// Where to write the picture (side and below, open and closed).
    #[arg(long, default_value = "logs/gripper.png")]
    pub picture: PathBuf,
}

#[derive(Args)]
pub struct MergeArgs {
    /// Every shard's report.json (OUT/shard-*/report.json).
    #[arg(required = true)]
    pub reports: Vec<PathBuf>,
    /// Where to write the merged report.json.
    #[arg(long, default_value = "logs/run")]
    pub out: PathBuf,
    #[command(flatten)]
    pub baseline: Baseline,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Fewer scenes and repetitions (about 20 s instead of a minute or two).
    #[arg(long)]
    pub quick: bool,
    /// JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct DetectArgs {
    /// An image (PNG), e.g. a Cornell pcdNNNNr.png, or a folder of them.
    pub input: PathBuf,
    /// Depth for a single image (16-bit PNG in 0.1 mm, or a float TIFF in metres); for a
    /// folder, `--depth` alone uses each image's pcdNNNNd file.
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    pub depth: Option<PathBuf>,
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Rectangles per image, best first (multigrasp).
    #[arg(long, default_value_t = 5)]
    pub top_k: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Crop a square this size at the image centre first (§5.2: 300 for Cornell's 640×480) …
    #[arg(long)]
    pub crop: Option<u32>,
    /// … and resize it to this.
    #[arg(long, default_value_t = 224)]
    pub resize: u32,
    /// The widest opening the gripper has, in pixels of the detector's input.
    #[arg(long, default_value_t = 80.0)]
    pub max_opening_px: f32,
    /// camera.json of the image (from `render`), for depth and external detectors.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Write the predictions (JSON lines) here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the rectangles on the image (single image only).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Plot the swarm's best score per iteration (pso-cnn, single image only).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    #[command(flatten)]
    pub jobs: Jobs,
}

#[derive(Args)]
pub struct RunArgs {
    #[arg(default_value = "scenes/default.toml")]
    pub suite: PathBuf,
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Execute each of the top K grasps in a fresh copy of the settled scene; the scene succeeds
    /// if any holds, and its rectangle passes if any passes (the paper's multigrasp count).
    #[arg(long, default_value_t = 1)]
    pub top_k: usize,
    /// Output folder (report.json, contact_sheet.png, run.mcap).
    #[arg(long, default_value = "logs/run")]
    pub out: PathBuf,
    /// Do not write the MCAP recording.
    #[arg(long)]
    pub no_record: bool,
    /// Clear every scene (grasp, take away what was held, look again, until the table is clear),
    /// not only those with a pile or packed arrangement, which are always cleared.
    #[arg(long)]
    pub clear: bool,
    /// Failed grasps in a row that end a clearing round (VGN uses 2).
    #[arg(long, default_value_t = 2, value_name = "K")]
    pub max_failures: usize,
    /// With --shard I/N the run writes into OUT/shard-00I-of-00N/; `graspsim merge` combines them.
    #[command(flatten)]
    pub shard: ShardArg,
    #[command(flatten)]
    pub jobs: Jobs,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub baseline: Baseline,
    #[command(flatten)]
    pub gripper: GripperArgs,
    #[command(flatten)]
    pub sampling: SamplingArgs,
}

impl TrainArgs {
    pub fn config(&self) -> graspsim::train::TrainConfig {
        use graspsim::model::Channels;
        graspsim::train::TrainConfig {
            arch: self.arch,
            epochs: self.epochs,
            batch_size: self.batch_size,
            learning_rate: self.learning_rate,
            decay_every: self.decay_every,
            max_per_class: self.max_per_class,
            seed: self.seed,
            channels: if self.depth {
                Channels::Rgbd
            } else if self.context {
                Channels::RgbContext
            } else {
                Channels::Rgb
            },
            augment: !self.no_augment,
            ..Default::default()
        }
    }
}

impl TryArgs {
    /// The grasp of `--grasp` or `--world`.
    pub fn given(&self) -> Result<graspsim::run::GivenGrasp, String> {
        use graspsim::grasp::convention::{pose_from_matrix, pose_from_quaternion, Convention};
        use graspsim::run::GivenGrasp;
        let usage = "--grasp takes 5 numbers u,v,theta_deg,h,w, --world 4 numbers \
                     x,y,yaw_deg,opening_m, and --pose 16 (a 4 × 4, row by row) or 7 \
                     (x,y,z,qx,qy,qz,qw)";
        if let Some(p) = &self.pose {
            let frame = match p.len() {
                16 => pose_from_matrix(&std::array::from_fn(|r| {
                    std::array::from_fn(|c| p[4 * r + c])
                }))?,
                7 => pose_from_quaternion([p[0], p[1], p[2]], [p[3], p[4], p[5], p[6]])?,
                _ => return Err(usage.into()),
            };
            let convention = Convention::parse(&self.convention)?;
            let opening = self.opening.ok_or("--pose needs --opening (m)")?;
            return Ok(GivenGrasp::World(convention.grasp(&frame, opening)));
        }
        match (&self.grasp, &self.world) {
            (Some(g), _) if g.len() == 5 => Ok(GivenGrasp::Rectangle(graspsim::grasp::Grasp::new(
                g[0], g[1], g[2], g[3], g[4],
            ))),
            (None, Some(v)) if v.len() == 4 => Ok(GivenGrasp::World(graspsim::grasp::GraspPose {
                x_m: v[0],
                y_m: v[1],
                yaw_deg: v[2],
                opening_m: v[3],
                fingertip_z_m: None,
                frame: None,
            })),
            _ => Err(usage.into()),
        }
    }
}

impl Jobs {
    pub fn pool(&self) -> Result<rayon::ThreadPool> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(self.jobs.unwrap_or(0))
            .build()
            .context("cannot start worker threads")
    }
}

impl GripperArgs {
    /// `--gripper`, else the suite's, else the bundled one.
    pub fn load(&self, suite: Option<&Suite>, cache: &MeshCache) -> Result<Gripper> {
        let default = suite.map_or_else(graspsim::scene::suite::default_gripper_path, |s| {
            s.gripper_path()
        });
        let path = self.gripper.as_ref().unwrap_or(&default);
        let loaded = Gripper::load(path, &self.package_path, cache);
        if self.gripper.is_none() && suite.is_none_or(|s| s.spec.gripper.is_none()) {
            // Say which hand was meant and how to choose another.
            return loaded.with_context(|| {
                format!(
                    "the default hand, {}, could not be loaded: give --gripper HAND.toml (or \
                     `gripper` in the suite)",
                    path.display()
                )
            });
        }
        Ok(loaded?)
    }
}

impl DetectorArgs {
    /// The model, for a detector that needs one.
    pub fn model(&self) -> Result<Option<LoadedModel>> {
        Ok(if graspsim::detect::needs_model(&self.detector) {
            Some(LoadedModel::read(&self.model)?)
        } else {
            None
        })
    }
}

impl EvalArgs {
    pub fn split(&self) -> Option<graspsim::cornell::Split> {
        self.split.map(|kind| graspsim::cornell::Split {
            kind,
            folds: self.folds,
            fold: self.fold,
        })
    }
}

impl Baseline {
    /// The `--baseline` report, where one is named.
    pub fn read(&self) -> Result<Option<graspsim::run::Report>> {
        Ok(self
            .baseline
            .as_deref()
            .map(graspsim::run::report::read)
            .transpose()?)
    }
}

impl LabelArgs {
    /// The shard to label, after the checks no flag's type makes.
    pub fn check(&self) -> Result<Option<Shard>> {
        if self.candidates == 0 {
            anyhow::bail!("--candidates must be at least 1");
        }
        let shard = Shard::choose(self.shard.shard.as_deref())?;
        if shard.is_some() && self.update_ground_truth {
            anyhow::bail!(
                "--update-ground-truth needs every scene: label the shards without it, then run \
                 the same label command unsharded with it (it finds the shards' scenes done)"
            );
        }
        Ok(shard)
    }
}

impl DetectArgs {
    /// The checks no flag's type makes.
    pub fn check(&self) -> Result<()> {
        if self.top_k == 0 || !(self.max_opening_px.is_finite() && self.max_opening_px > 0.0) {
            anyhow::bail!("--top-k must be at least 1 and --max-opening-px a positive number");
        }
        if self.trace.is_some() && self.detector.detector != "pso-cnn" {
            anyhow::bail!("--trace needs the pso-cnn detector (the others keep no swarm)");
        }
        if self.input.is_dir() && (self.overlay.is_some() || self.trace.is_some()) {
            anyhow::bail!("--overlay and --trace draw one image: give an image, not a folder");
        }
        Ok(())
    }
}

impl RunArgs {
    /// The checks no flag's type makes.
    pub fn check(&self) -> Result<()> {
        if self.top_k == 0 {
            anyhow::bail!("--top-k must be at least 1");
        }
        if self.max_failures == 0 {
            anyhow::bail!("--max-failures must be at least 1");
        }
        Ok(())
    }
}
