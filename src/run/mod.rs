//! The main job: every scene of a suite goes through the pipeline ([`crate::pipeline`]): prepared,
//! a detector proposes grasps on its frame, the best (or each of the top K, each in a fresh copy of
//! the settled scene) is executed, the scene is judged physically and by the rectangle metric
//! against the cached ground truth, and recorded. Also `try`: one given grasp down the same path.

pub mod report;
pub mod review;
pub mod sampled;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::detect::{self, DetectInput, DetectorSettings, PerWorker};
use crate::grasp::{Grasp, GraspPose, RectScore};
use crate::gripper::Gripper;
use crate::label::truth::{GroundTruth, SceneTruth, TruthError};
use crate::model::LoadedModel;
use crate::physics::SettleReport;
use crate::pipeline::clear::{self, Attempt, ClearSettings, Round, RoundEnd};
use crate::pipeline::record::{family_of, ReadInputError, RunIdentity, SceneContext};
use crate::pipeline::{self, Executed, FaultedGrasp, PrepareError, Prepared};
use crate::record::{InOrder, RecordError, Recorder, SceneRecording};
use crate::scene::{MeshCache, Scene, Suite};
use crate::trial::uncertainty::{grasp_seed, Robustness, Sampling};
use crate::trial::Outcome;
use crate::util::Progress;
pub use report::Report;

#[derive(Debug, Clone, Default)]
pub struct RunConfig {
    pub detector: String,
    pub top_k: usize,
    pub seed: u64,
    pub clearing: Clearing,
    /// Seconds an external detector may take per image (default
    /// [`DetectorSettings::new`]'s).
    pub detector_timeout_s: Option<f32>,
    /// Each executed grasp also tried under uncertainty (`--samples N`); none: once.
    pub sampling: Option<Sampling>,
    /// A detector given as code, used instead of the one `detector` names.
    pub custom_detector: Option<detect::CustomDetector>,
}

/// Which scenes `run` clears ([`crate::pipeline::clear`]) instead of grasping once.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Clearing {
    /// Every scene, not only those with a pile or packed arrangement.
    pub every_scene: bool,
    pub settings: ClearSettings,
}

impl Clearing {
    pub fn applies_to(&self, scene: &Scene) -> bool {
        self.every_scene || scene.clutter.is_some()
    }
}

/// What happened in one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneResult {
    pub scene: String,
    pub index: usize,
    /// The family of the scene's first object ("mesh", "urdf" or the shape for explicit ones).
    pub family: String,
    /// Ranked detections.
    pub grasps: Vec<Grasp>,
    pub executed: Vec<Executed>,
    /// Any executed grasp held (the paper's multigrasp count when K > 1).
    pub success: bool,
    /// The rectangle metric under the same rule: the best of the executed rectangles against the
    /// ground-truth positives (for K = 1, the top one); `None` when the suite has no ground
    /// truth (physical success only).
    pub rectangle: Option<RectScore>,
    /// 0 also without ground truth (then `rectangle` is `None`).
    pub ground_truth_positives: usize,
    pub detect_ms: f32,
    pub trial_ms: f32,
    /// A settled pose differs from the one the ground truth was labelled on (the scene is then
    /// not the labelled scene; rapier is deterministic, so this flags a changed simulator).
    pub drifted: bool,
    /// Why the simulation cannot be trusted for this scene (it did not come to rest before the
    /// trial); such a scene never counts as a success.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
    /// Executed grasps that ended in a simulation fault: each is that grasp failing.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faulted_grasps: Vec<FaultedGrasp>,
    /// A cleared scene's round: every attempt in order (the fields above describe its first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub round: Option<Round>,
    /// A one-object scene's object: its mass as simulated and its friction coefficient (the
    /// report groups success by them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f32>,
    /// Under uncertainty (`--samples N`): the best executed grasp's probability of success and
    /// its Wilson 95 % interval (a cleared scene's: its first attempt's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_success: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_success_ci95: Option<(f32, f32)>,
}

impl SceneResult {
    /// The executed grasp's samples that set the scene's `p_success`: the best p, the best rank
    /// among equals.
    pub fn best_sampled(&self) -> Option<&Robustness> {
        self.executed
            .iter()
            .filter_map(|e| e.robustness.as_ref())
            .fold(None, |best: Option<&Robustness>, r| match best {
                Some(b) if b.p_success >= r.p_success => Some(b),
                _ => Some(r),
            })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Truth(#[from] TruthError),
    #[error(transparent)]
    Detect(#[from] detect::DetectError),
    #[error("scene {scene}: {source}")]
    Prepare { scene: String, source: PrepareError },
    #[error("scene {scene}: {source}")]
    SceneDetect {
        scene: String,
        source: detect::DetectError,
    },
    #[error(transparent)]
    Input(#[from] ReadInputError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Image(#[from] crate::image_io::ImageIoError),
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error("{0}")]
    BadGrasp(String),
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
}

/// A finished scene and its images: one, or one per attempt of a clearing round.
pub type SceneImages = (SceneResult, Vec<image::RgbImage>);

/// What a run gives back: the scenes it finished, in suite order, with their images.
pub struct RunOutput {
    pub results: Vec<SceneImages>,
    /// Stopped early (Ctrl-C): `results` holds the scenes finished before.
    pub interrupted: bool,
}

/// Receives each finished scene's recording with its position in the suite (from any thread).
pub type RecordSink<'a> = &'a (dyn Fn(usize, Vec<SceneRecording>) + Sync);

/// What every scene of one run shares.
struct SuiteRun<'a> {
    suite: &'a Suite,
    gripper: &'a Gripper,
    cache: &'a MeshCache,
    cfg: &'a RunConfig,
    /// `None`: the suite names no ground truth, and only physics judges.
    truth: Option<&'a GroundTruth>,
    detector_name: String,
    record: bool,
}

/// A scene's ground-truth positives, when there is a ground truth.
fn positives(truth: Option<&SceneTruth>) -> Option<&[Grasp]> {
    truth.map(|t| t.positives.as_slice())
}

/// Whether the settled poses differ from those the ground truth was labelled on.
fn drifted(prepared: &Prepared, truth: Option<&SceneTruth>) -> bool {
    let Some(truth) = truth else {
        return false;
    };
    prepared
        .world
        .object_poses()
        .iter()
        .zip(&truth.settled_poses)
        .any(|(a, b)| (0..3).any(|k| (a.position_m[k] - b.position_m[k]).abs() > 1e-3))
}

/// A finished scene: its result, the images for the contact sheets (one per attempt of a
/// clearing round), and its recordings.
type SceneDone = (SceneResult, Vec<image::RgbImage>, Vec<SceneRecording>);

impl SuiteRun<'_> {
    /// The scene settled and rendered, with its cached ground truth if the suite has one.
    fn prepare(&self, scene: &Scene) -> Result<(Prepared, Option<&SceneTruth>), RunError> {
        let prepared =
            pipeline::prepare(self.suite, scene, self.cache, None).map_err(|source| {
                RunError::Prepare {
                    scene: scene.name.clone(),
                    source,
                }
            })?;
        let truth = self.truth.map(|t| {
            t.scene(&scene.name)
                .expect("GroundTruth::load checked every scene")
        });
        Ok((prepared, truth))
    }

    /// One scene through the pipeline: prepare → detect → execute each of the top K → judge →
    /// record.
    fn scene(&self, det: &PerWorker, scene: &Scene) -> Result<SceneDone, RunError> {
        if self.cfg.clearing.applies_to(scene) {
            return self.round(det, scene);
        }
        let (prepared, truth) = self.prepare(scene)?;
        let input = DetectInput::from_frame(&prepared.frame, crate::label::sample_id(scene.index));
        let detect_seed = crate::util::mix_seed(self.cfg.seed, scene.index as u64);
        let k = self.cfg.top_k.max(1);
        let detection = detect_on(det, scene, &input, k, detect_seed)?;
        let started = std::time::Instant::now();
        let protocol = &self.suite.spec.trial;
        let mut tapes = Vec::new();
        let executed: Vec<Executed> = detection
            .grasps
            .iter()
            .take(k)
            .enumerate()
            .map(|(rank, g)| {
                let pose = prepared.frame.grasp_pose(g);
                let outcome = if self.record {
                    let (outcome, tape) =
                        pipeline::execute_taped(&prepared, self.gripper, &pose, protocol);
                    tapes.push(tape);
                    outcome
                } else {
                    pipeline::execute(&prepared, self.gripper, &pose, protocol)
                };
                let robustness = self.sampled(&prepared, scene, rank, &pose, &outcome);
                Executed {
                    rank,
                    grasp: *g,
                    outcome,
                    robustness,
                }
            })
            .collect();
        let trial_ms = started.elapsed().as_secs_f32() * 1000.0;
        let verdict = pipeline::judge(prepared.not_at_rest(), &executed, positives(truth));
        let recording = self.record.then(|| {
            let ctx = SceneContext {
                suite: self.suite,
                scene,
                prepared: &prepared,
                detector: &self.detector_name,
                detect_seed,
                truth: positives(truth),
            };
            let log = vec![
                prepared.settle_line(),
                format!(
                    "{}: {} rectangle(s) in {:.1} ms, {} evaluated",
                    self.detector_name,
                    detection.grasps.len(),
                    detection.millis,
                    detection.evaluations
                ),
            ];
            let trials = ctx.trials(&executed, tapes, verdict.success);
            ctx.recording(Some(&detection), log, trials)
        });
        let executed = summarised(executed);
        let result = SceneResult {
            scene: scene.name.clone(),
            index: scene.index,
            family: family_of(scene),
            success: verdict.success,
            grasps: detection.grasps,
            executed,
            rectangle: verdict.rectangle,
            ground_truth_positives: positives(truth).map_or(0, <[Grasp]>::len),
            detect_ms: detection.millis,
            trial_ms,
            drifted: drifted(&prepared, truth),
            fault: verdict.fault,
            faulted_grasps: verdict.faulted,
            round: None,
            mass_kg: (scene.objects.len() == 1).then(|| prepared.world.objects[0].mass_kg),
            friction: (scene.objects.len() == 1).then(|| scene.objects[0].friction),
            p_success: None,
            p_success_ci95: None,
        }
        .with_p();
        Ok((
            result,
            vec![prepared.frame.rgb],
            recording.into_iter().collect(),
        ))
    }

    /// One clearing round ([`crate::pipeline::clear`]): look, grasp the top detection, take away
    /// what was held, settle, look again, until the table is clear, K attempts in a row fail or
    /// nothing is detected. The scene's result describes the first attempt; the round all.
    fn round(&self, det: &PerWorker, scene: &Scene) -> Result<SceneDone, RunError> {
        let started = std::time::Instant::now();
        let (prepared, truth) = self.prepare(scene)?;
        let settings = self.cfg.clearing.settings;
        let ctx = SceneContext {
            suite: self.suite,
            scene,
            prepared: &prepared,
            detector: &self.detector_name,
            detect_seed: crate::util::mix_seed(self.cfg.seed, scene.index as u64),
            truth: positives(truth),
        };
        let placed = prepared.world.objects.len();
        let mut world = prepared.world.clone();
        let (mut attempts, mut images, mut recordings) = (Vec::new(), Vec::new(), Vec::new());
        let mut first: Option<(crate::detect::Detection, Executed)> = None;
        let mut failures = 0;
        let mut log = vec![prepared.settle_line()];
        let end = loop {
            if world.objects.is_empty() {
                break RoundEnd::Cleared;
            }
            if attempts.len() >= settings.attempt_limit(placed) {
                break RoundEnd::AttemptLimit;
            }
            let index = attempts.len();
            let frame = if index == 0 {
                prepared.frame.clone()
            } else {
                clear::look(&world, self.suite, prepared.render_seed)
            };
            let input = DetectInput::from_frame(&frame, crate::label::sample_id(scene.index));
            let seed = clear::attempt_seed(ctx.detect_seed, index);
            let detection = detect_on(det, scene, &input, 1, seed)?;
            let Some(&grasp) = detection.grasps.first() else {
                images.push(frame.rgb);
                break RoundEnd::NoDetection;
            };
            let pose = frame.grasp_pose(&grasp);
            let settled = world.object_poses();
            let objects_before = world.objects.len();
            let (outcome, tape) = if self.record {
                let (o, t) = pipeline::execute_taped_in(
                    &mut world,
                    self.gripper,
                    &pose,
                    &self.suite.spec.trial,
                );
                (o, Some(t))
            } else {
                let o = crate::trial::run(&mut world, self.gripper, &pose, &self.suite.spec.trial);
                (o, None)
            };
            let after = clear::after_attempt(&mut world, &outcome, self.suite);
            let attempt = Attempt {
                index,
                grasp,
                grasp_world: pose,
                outcome: outcome.clone(),
                objects_before,
                removed: after.removed,
                knocked_off: after.knocked_off,
                detect_ms: detection.millis,
                unsettled: !after.settle.at_rest,
            };
            // Under uncertainty the first attempt is sampled, each sample from the scene it met.
            let robustness = (index == 0)
                .then(|| self.sampled(&prepared, scene, 0, &pose, &outcome))
                .flatten();
            if let Some(tape) = tape {
                let mut trial = ctx.trial_from(
                    0,
                    Some(grasp),
                    pose,
                    &outcome,
                    outcome.success,
                    tape,
                    settled,
                );
                trial.record.attempt = Some(index);
                trial.record.robustness = robustness.clone();
                if index > 0 {
                    // The ground truth is of the first image only.
                    trial.record.rectangle = None;
                }
                log.push(format!(
                    "attempt {index}: {} object(s); {}: {} rectangle(s) in {:.1} ms",
                    objects_before,
                    self.detector_name,
                    detection.grasps.len(),
                    detection.millis
                ));
                recordings.push(ctx.recording_of(
                    &frame,
                    Some(&detection),
                    std::mem::take(&mut log),
                    vec![trial],
                ));
            }
            images.push(frame.rgb);
            if index == 0 {
                first = Some((
                    detection,
                    Executed {
                        rank: 0,
                        grasp,
                        outcome: outcome.clone(),
                        robustness: robustness.map(|r| r.summary()),
                    },
                ));
            }
            let faulted = outcome.reason.is_fault();
            failures = if clear::failed(&outcome) {
                failures + 1
            } else {
                0
            };
            attempts.push(attempt);
            if faulted {
                break RoundEnd::Fault;
            }
            if failures >= settings.max_failures.max(1) {
                break RoundEnd::Failures;
            }
        };
        let round = Round {
            placed,
            cleared: attempts.iter().filter(|a| a.removed.is_some()).count(),
            attempts,
            end,
        };
        let (grasps, executed, detect_first_ms) = match first {
            Some((d, e)) => (d.grasps, vec![e], d.millis),
            None => (Vec::new(), Vec::new(), 0.0),
        };
        let verdict = pipeline::judge(prepared.not_at_rest(), &executed, positives(truth));
        let result = SceneResult {
            scene: scene.name.clone(),
            index: scene.index,
            family: family_of(scene),
            success: verdict.success,
            grasps,
            executed,
            rectangle: verdict.rectangle,
            ground_truth_positives: positives(truth).map_or(0, <[Grasp]>::len),
            detect_ms: detect_first_ms,
            trial_ms: started.elapsed().as_secs_f32() * 1000.0,
            drifted: drifted(&prepared, truth),
            fault: verdict.fault,
            faulted_grasps: verdict.faulted,
            round: Some(round),
            mass_kg: None,
            friction: None,
            p_success: None,
            p_success_ci95: None,
        }
        .with_p();
        Ok((result, images, recordings))
    }
}

impl SuiteRun<'_> {
    /// An executed grasp's samples under the run's uncertainty (none when it does not sample),
    /// seeded from the suite's seed, the scene's place and the grasp's rank.
    fn sampled(
        &self,
        prepared: &Prepared,
        scene: &Scene,
        rank: usize,
        pose: &GraspPose,
        outcome: &Outcome,
    ) -> Option<Robustness> {
        let sampling = self.cfg.sampling.as_ref()?;
        Some(pipeline::execute::execute_samples(
            prepared,
            self.gripper,
            pose,
            &self.suite.spec,
            sampling,
            grasp_seed(self.suite.spec.seed, scene.index, rank),
            outcome,
        ))
    }
}

/// The executed grasps as a report keeps them: their samples counted, not listed.
fn summarised(executed: Vec<Executed>) -> Vec<Executed> {
    executed
        .into_iter()
        .map(|e| Executed {
            robustness: e.robustness.map(|r| r.summary()),
            ..e
        })
        .collect()
}

impl SceneResult {
    /// Sets `p_success` from the executed grasps' samples.
    fn with_p(mut self) -> SceneResult {
        let best = self.best_sampled().map(|r| (r.p_success, r.p_success_ci95));
        (self.p_success, self.p_success_ci95) = (best.map(|b| b.0), best.map(|b| b.1));
        self
    }
}

/// Runs the suite on the current rayon pool; results in suite order whatever its size. Scenes not
/// yet started when [`crate::util::interrupted`] turns true are left out.
pub fn run_suite(
    suite: &Suite,
    gripper: &Gripper,
    model: Option<Arc<crate::model::Model>>,
    cfg: &RunConfig,
    cache: &MeshCache,
    progress: &dyn Progress,
    record: Option<RecordSink>,
) -> Result<RunOutput, RunError> {
    // A suite that names no ground truth is judged by physics alone; one that names a missing or
    // stale file is still an error (it says which command regenerates it).
    let truth = match GroundTruth::load(suite, gripper) {
        Ok(t) => Some(t),
        Err(TruthError::NotConfigured { .. }) => None,
        Err(e) => return Err(e.into()),
    };
    let camera = crate::render::Camera::from(&suite.spec.camera);
    let mut settings = DetectorSettings::new(camera.m_to_px(gripper.max_opening_m));
    if let Some(t) = cfg.detector_timeout_s {
        settings.external_timeout_s = t;
    }
    let run = SuiteRun {
        suite,
        gripper,
        cache,
        cfg,
        truth: truth.as_ref(),
        detector_name: match &cfg.custom_detector {
            Some(c) => c.name.clone(),
            None => detect::by_name(&cfg.detector, model.clone(), &settings)?.name(),
        },
        record: record.is_some(),
    };
    progress.set_length(suite.scenes.len() as u64);
    let make = || match &cfg.custom_detector {
        Some(c) => (c.make)(),
        None => detect::by_name(&cfg.detector, model.clone(), &settings),
    };
    let workers = PerWorker::new(&make);
    // The first failing scene stops those not yet started, so a broken detector is reported
    // once and a hung one costs one timeout.
    let failed = AtomicBool::new(false);
    let results: Vec<Result<Option<SceneImages>, RunError>> = suite
        .scenes
        .par_iter()
        .enumerate()
        .map(|(position, scene)| {
            if crate::util::interrupted() || failed.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let (result, rgb, recordings) = run.scene(&workers, scene).inspect_err(|_| {
                failed.store(true, Ordering::Relaxed);
            })?;
            if let Some(sink) = record {
                sink(position, recordings);
            }
            progress.inc(1);
            Ok(Some((result, rgb)))
        })
        .collect();
    let mut out = RunOutput {
        results: Vec::new(),
        interrupted: false,
    };
    for r in results {
        match r? {
            Some(x) => out.results.push(x),
            None => out.interrupted = true,
        }
    }
    Ok(out)
}

/// `det`'s worker's detector on one image of `scene`.
fn detect_on(
    det: &PerWorker,
    scene: &Scene,
    input: &DetectInput,
    k: usize,
    seed: u64,
) -> Result<crate::detect::Detection, RunError> {
    det.with(|d| d.detect(input, k, seed))
        .and_then(|r| r)
        .map_err(|source| RunError::SceneDetect {
            scene: scene.name.clone(),
            source,
        })
}

/// Where a run records: `DIR/run.mcap` (`run.mcap.part` while it runs).
pub fn recording_path(dir: &Path) -> PathBuf {
    dir.join("run.mcap")
}

/// Where a run writes: `DIR/report.json`, `DIR/contact_sheet.png`.
pub fn output_paths(dir: &Path) -> (PathBuf, PathBuf) {
    (dir.join("report.json"), dir.join("contact_sheet.png"))
}

/// A whole `run`: what to run and where to write.
pub struct RunJob {
    pub suite: Suite,
    pub gripper: Gripper,
    pub detector: String,
    /// The model, for detectors that use one.
    pub model: Option<LoadedModel>,
    pub top_k: usize,
    pub seed: u64,
    pub out_dir: PathBuf,
    pub record: bool,
    pub command_line: String,
    pub clearing: Clearing,
    pub detector_timeout_s: Option<f32>,
    /// The report the review page compares with (`--baseline`).
    pub baseline: Option<Report>,
    /// Each executed grasp also tried under uncertainty (`--samples N`).
    pub sampling: Option<Sampling>,
    /// A detector given as code (`detector` is then its name in the outputs).
    pub custom_detector: Option<detect::CustomDetector>,
}

/// What a finished `run` wrote.
pub struct Finished {
    pub report: Report,
    pub report_path: PathBuf,
    pub contact_sheet_path: PathBuf,
    pub review_path: PathBuf,
    /// The folder of per-round contact sheets (`rounds/NAME.png`), when scenes were cleared.
    pub round_sheets: Option<PathBuf>,
}

impl Finished {
    /// Where the outputs are, for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "wrote {}, {} and {} (open it in a browser)\n",
            self.report_path.display(),
            self.contact_sheet_path.display(),
            self.review_path.display()
        );
        if let Some(d) = &self.round_sheets {
            s += &format!(
                "each round's attempts, in order: {}/SCENE.png\n",
                d.display()
            );
        }
        if let Some(r) = &self.report.recording {
            s += &format!("recorded {r} (open it in Foxglove, or `graspsim replay {r} --list`)\n");
        }
        s
    }
}

impl RunJob {
    /// Runs the suite, records it (unless told not to), writes `report.json` and the contact
    /// sheet. An interrupted run reports and records the scenes it finished.
    pub fn run(&self, cache: &MeshCache, progress: &dyn Progress) -> Result<Finished, RunError> {
        std::fs::create_dir_all(&self.out_dir).map_err(|source| RunError::Write {
            path: self.out_dir.clone(),
            source,
        })?;
        let cfg = RunConfig {
            detector: self.detector.clone(),
            top_k: self.top_k,
            seed: self.seed,
            clearing: self.clearing,
            detector_timeout_s: self.detector_timeout_s,
            sampling: self.sampling.clone(),
            custom_detector: self.custom_detector.clone(),
        };
        let recorder = if self.record {
            let identity = RunIdentity {
                suite: &self.suite,
                gripper: &self.gripper,
                detector: &self.detector,
                model: self
                    .model
                    .as_ref()
                    .map(|m| (m.path.as_path(), m.sha256.as_str())),
                top_k: self.top_k,
                seed: self.seed,
                command_line: &self.command_line,
            };
            let (metadata, attachments) = identity.metadata()?;
            let r = Recorder::create(&recording_path(&self.out_dir), &metadata, &attachments)?;
            Some(Mutex::new(InOrder::new(r)))
        } else {
            None
        };
        let sink = |position: usize, scene: Vec<SceneRecording>| {
            if let Some(r) = &recorder {
                r.lock()
                    .expect("the recorder lock is never poisoned")
                    .push(position, scene);
            }
        };
        let sink_ref: RecordSink = &sink;
        let output = match run_suite(
            &self.suite,
            &self.gripper,
            self.model.as_ref().map(|m| m.model.clone()),
            &cfg,
            cache,
            progress,
            recorder.is_some().then_some(sink_ref),
        ) {
            Ok(o) => o,
            Err(e) => {
                if let Some(r) = recorder {
                    r.into_inner()
                        .expect("the recorder lock is never poisoned")
                        .abandon();
                }
                return Err(e);
            }
        };
        let (scenes, images): (Vec<_>, Vec<_>) = output.results.into_iter().unzip();
        let max_failures = scenes
            .iter()
            .any(|s| s.round.is_some())
            .then_some(self.clearing.settings.max_failures);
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
        let threshold = self
            .sampling
            .as_ref()
            .map_or(crate::trial::uncertainty::ROBUST_THRESHOLD, |s| {
                s.robust_threshold
            });
        let report = Report {
            graspsim_version: crate::VERSION.into(),
            git_commit: crate::util::git_commit(),
            command_line: self.command_line.clone(),
            suite: self.suite.spec.name.clone(),
            suite_hash: self.suite.hash.clone(),
            detector: self.detector.clone(),
            model: self.model.as_ref().map(|m| m.path.display().to_string()),
            model_sha256: self.model.as_ref().map(|m| m.sha256.clone()),
            top_k: self.top_k,
            seed: self.seed,
            rows: report::rows_at(&scenes, threshold),
            by_property: report::property_rows_at(&scenes, threshold),
            scenes,
            interrupted: output.interrupted,
            recording,
            shard: self.suite.shard,
            recordings: Vec::new(),
            max_failures,
            sampling: self.sampling.clone(),
        };
        let (report_path, contact_sheet_path) = output_paths(&self.out_dir);
        let json = serde_json::to_string_pretty(&report).expect("the report serialises");
        crate::util::write_atomic(&report_path, json.as_bytes()).map_err(|source| {
            RunError::Write {
                path: report_path.clone(),
                source,
            }
        })?;
        let firsts: Vec<image::RgbImage> = images
            .iter()
            .map(|v| v.first().cloned().unwrap_or_default())
            .collect();
        crate::image_io::write_png(
            &contact_sheet_path,
            &report::contact_sheet(&report.scenes, &firsts),
        )?;
        let rounds_dir = self.out_dir.join("rounds");
        let mut round_sheets = None;
        for (s, imgs) in report.scenes.iter().zip(&images) {
            if let Some(round) = &s.round {
                std::fs::create_dir_all(&rounds_dir).map_err(|source| RunError::Write {
                    path: rounds_dir.clone(),
                    source,
                })?;
                crate::image_io::write_png(
                    &rounds_dir.join(format!("{}.png", s.scene)),
                    &report::round_sheet(&s.scene, round, imgs),
                )?;
                round_sheets = Some(rounds_dir.clone());
            }
        }
        let review_path = self.review(&report, &firsts)?;
        Ok(Finished {
            report,
            report_path,
            contact_sheet_path,
            review_path,
            round_sheets,
        })
    }

    /// Writes the review page: the images from the run, the trials' key moments from its
    /// recording, the ground truth's positives where the suite has a current one.
    fn review(&self, report: &Report, images: &[image::RgbImage]) -> Result<PathBuf, RunError> {
        let pictures = match &report.recording {
            Some(path) => {
                let rec = crate::record::read::Recording::open(Path::new(path))?;
                crate::replay::scene_pictures(&rec, review::STRIP_PX)?
            }
            None => Default::default(),
        };
        let truth = GroundTruth::load(&self.suite, &self.gripper).ok();
        let pages: Vec<review::ScenePage> = report
            .scenes
            .iter()
            .zip(images)
            .map(|(s, img)| review::ScenePage {
                image: (img.width() > 0).then_some(img),
                strip: pictures.get(&s.scene).and_then(|p| p.strip.as_ref()),
                positives: truth
                    .as_ref()
                    .and_then(|t| t.scene(&s.scene))
                    .map_or(&[], |t| t.positives.as_slice()),
            })
            .collect();
        review::write(&self.out_dir, report, &pages, self.baseline.as_ref())
    }
}

/// The review page of a merged report (`merge`), its pictures from the shards' recordings; a
/// recording that is not where its report says leaves its scenes' cards without pictures, and
/// the ground truth's rectangles are not drawn (a merged report does not say where its suite is).
pub fn review_merged(
    dir: &Path,
    report: &Report,
    baseline: Option<&Report>,
) -> Result<PathBuf, RunError> {
    let mut pictures = std::collections::BTreeMap::new();
    for r in report
        .recordings
        .iter()
        .map(Path::new)
        .filter(|p| p.exists())
    {
        let rec = crate::record::read::Recording::open(r)?;
        pictures.append(&mut crate::replay::scene_pictures(&rec, review::STRIP_PX)?);
    }
    let pages: Vec<review::ScenePage> = report
        .scenes
        .iter()
        .map(|s| {
            let p = pictures.get(&s.scene);
            review::ScenePage {
                image: p.and_then(|p| p.image.as_ref()),
                strip: p.and_then(|p| p.strip.as_ref()),
                positives: &[],
            }
        })
        .collect();
    review::write(dir, report, &pages, baseline)
}

/// The grasp `try` carries out.
#[derive(Debug, Clone, Copy)]
pub enum GivenGrasp {
    /// An image rectangle, pixels.
    Rectangle(Grasp),
    /// A world grasp (no rectangle: none is made up for it).
    World(GraspPose),
}

/// What `try` found.
#[derive(Debug, Clone, Serialize)]
pub struct Tried {
    pub scene: String,
    pub grasp: GraspPose,
    pub settle: SettleReport,
    pub outcome: Outcome,
    /// Why the result cannot be trusted (the scene never came to rest), as `run` would judge it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<PathBuf>,
    /// What was tried differs from what was given, and why (an opening past the stroke).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The world grasp of a given one (a rectangle through the scene's camera), checked against the
/// table and the hand ([`crate::trial::check_grasp`]): an opening past the stroke is tried at
/// the hand's widest, and the note says so.
fn given_pose(
    prepared: &Prepared,
    given: GivenGrasp,
    suite: &Suite,
    gripper: &Gripper,
) -> Result<(Option<Grasp>, GraspPose, Option<String>), RunError> {
    let (rectangle, mut pose) = match given {
        GivenGrasp::Rectangle(g) => (Some(g), prepared.frame.grasp_pose(&g)),
        GivenGrasp::World(p) => (None, p),
    };
    let [x, y, yaw, opening] = [pose.x_m, pose.y_m, pose.yaw_deg, pose.opening_m];
    if [x, y, yaw, opening].iter().any(|v| !v.is_finite()) || opening <= 0.0 {
        let what = match rectangle {
            Some(g) => format!(
                "the rectangle u = {}, v = {}, θ = {}°, h = {}, w = {} px (w is the opening)",
                g.x, g.y, g.theta_deg, g.h, g.w
            ),
            None => format!("x = {x} m, y = {y} m, yaw = {yaw}°, opening = {opening} m"),
        };
        return Err(RunError::BadGrasp(format!(
            "the grasp needs finite numbers and a positive opening, got {what}"
        )));
    }
    let note =
        crate::trial::check_grasp(&pose, &suite.spec.table, gripper).map_err(RunError::BadGrasp)?;
    if note.is_some() {
        pose.opening_m = gripper.max_opening_m;
    }
    Ok((rectangle, pose, note))
}

/// `try`: one given grasp on one scene, down the same path as `run` (same preparation and settle
/// checks, same execution, same recording when `record` names a file).
pub fn try_grasp(
    suite: &Suite,
    scene: &Scene,
    gripper: &Gripper,
    cache: &MeshCache,
    given: GivenGrasp,
    record: Option<(&Path, &str)>,
) -> Result<Tried, RunError> {
    let prepared = prepare_for_try(suite, scene, cache)?;
    try_prepared(suite, scene, &prepared, gripper, given, record)
}

/// The scene `try` starts from: prepared as `run` prepares it.
pub fn prepare_for_try(
    suite: &Suite,
    scene: &Scene,
    cache: &MeshCache,
) -> Result<Prepared, RunError> {
    pipeline::prepare(suite, scene, cache, None).map_err(|source| RunError::Prepare {
        scene: scene.name.clone(),
        source,
    })
}

/// As [`try_grasp`] on a scene already prepared (each call on a fresh copy of it), for callers
/// that try many grasps on one settled scene.
pub fn try_prepared(
    suite: &Suite,
    scene: &Scene,
    prepared: &Prepared,
    gripper: &Gripper,
    given: GivenGrasp,
    record: Option<(&Path, &str)>,
) -> Result<Tried, RunError> {
    let (rectangle, pose, note) = given_pose(prepared, given, suite, gripper)?;
    let protocol = &suite.spec.trial;
    let fault = prepared.not_at_rest();
    let (outcome, recording) = match record {
        None => (pipeline::execute(prepared, gripper, &pose, protocol), None),
        Some((path, command_line)) => {
            let (outcome, tape) = pipeline::execute_taped(prepared, gripper, &pose, protocol);
            // The ground truth is shown where there is a current one; a suite without one (or
            // with a stale one) still records.
            let truth = GroundTruth::load(suite, gripper)
                .ok()
                .and_then(|t| t.scene(&scene.name).map(|s| s.positives.clone()));
            let ctx = SceneContext {
                suite,
                scene,
                prepared,
                detector: "given",
                detect_seed: 0,
                truth: truth.as_deref(),
            };
            let success = fault.is_none() && outcome.success;
            let trial = ctx.trial(0, rectangle, pose, &outcome, success, tape);
            let mut scene_rec = ctx.recording(None, vec![prepared.settle_line()], vec![trial]);
            scene_rec.detections = rectangle.into_iter().collect();
            let identity = RunIdentity {
                suite,
                gripper,
                detector: "given",
                model: None,
                top_k: 1,
                seed: 0,
                command_line,
            };
            let (metadata, attachments) = identity.metadata()?;
            let mut r = Recorder::create(path, &metadata, &attachments)?;
            r.write_scene(&scene_rec)?;
            r.finish()?;
            (outcome, Some(path.to_path_buf()))
        }
    };
    Ok(Tried {
        scene: scene.name.clone(),
        grasp: pose,
        settle: prepared.settle.clone(),
        outcome,
        fault,
        recording,
        note,
    })
}
