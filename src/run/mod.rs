//! The main job: every scene of a suite is settled and rendered, a detector proposes grasps on the
//! image, the best (or each of the top K, each in a fresh copy of the settled scene) is carried
//! out in physics, and both the physical outcome and the rectangle metric against the cached
//! ground truth are reported.

pub mod report;

use std::path::PathBuf;
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::detect::{self, DetectInput, Detector, DetectorSettings};
use crate::grasp::{rectangle_score, Grasp, RectScore};
use crate::gripper::Gripper;
use crate::label::{self, truth::GroundTruth};
use crate::model::Model;
use crate::record::{BodyGeometry, SceneRecording, Snapshot, TrialRecord, TrialTape};
use crate::scene::{MeshCache, Suite};
use crate::trial::{self, GraspPose, Outcome};
pub use report::Report;

#[derive(Debug, Clone)]
pub struct RunConfig {
    pub detector: String,
    pub top_k: usize,
    pub seed: u64,
}

/// One executed grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Executed {
    pub rank: usize,
    pub grasp: Grasp,
    pub outcome: Outcome,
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
    /// The top-ranked rectangle against the ground-truth positives.
    pub rectangle: RectScore,
    pub ground_truth_positives: usize,
    pub detect_ms: f32,
    pub trial_ms: f32,
    /// A settled pose differs from the one the ground truth was labelled on (the scene is then
    /// not the labelled scene; rapier is deterministic, so this flags a changed simulator).
    pub drifted: bool,
    /// Why the simulation cannot be trusted for this scene (it did not come to rest before the
    /// trial, or an executed trial faulted); such a scene never counts as a success.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Truth(#[from] label::truth::TruthError),
    #[error(transparent)]
    Detect(#[from] detect::DetectError),
    #[error("scene {scene}: {message}")]
    Scene { scene: String, message: String },
}

fn family_of(s: &crate::scene::Scene) -> String {
    let Some(o) = s.objects.first() else {
        return "empty".into();
    };
    match &o.family {
        Some(f) => f.clone(),
        None => s.specs[0].shape.clone(),
    }
}

/// What a run gives back: the scenes it finished, in suite order, with their images.
pub struct RunOutput {
    pub results: Vec<(SceneResult, image::RgbImage)>,
    /// Stopped early (Ctrl-C): `results` holds the scenes finished before.
    pub interrupted: bool,
}

/// Receives each finished scene's recording with its position in the suite (from any thread).
pub type RecordSink<'a> = &'a (dyn Fn(usize, SceneRecording) + Sync);

/// Runs the suite on the current rayon pool; results in suite order whatever its size. Scenes not
/// yet started when [`crate::util::interrupted`] turns true are left out.
pub fn run_suite(
    suite: &Suite,
    gripper: &Gripper,
    model: Option<Arc<Model>>,
    cfg: &RunConfig,
    cache: &MeshCache,
    progress: &indicatif::ProgressBar,
    record: Option<RecordSink>,
) -> Result<RunOutput, RunError> {
    let truth = GroundTruth::load(suite)?;
    let camera = crate::render::Camera::from(&suite.spec.camera);
    let settings = DetectorSettings::new(camera.m_to_px(gripper.max_opening_m));
    let detector_name = detect::by_name(&cfg.detector, model.clone(), &settings)?.name();
    progress.set_length(suite.scenes.len() as u64);
    let results: Vec<Result<Option<(SceneResult, image::RgbImage)>, RunError>> = suite
        .scenes
        .par_iter()
        .enumerate()
        .map_init(
            || detect::by_name(&cfg.detector, model.clone(), &settings),
            |det, (position, scene)| {
                if crate::util::interrupted() {
                    return Ok(None);
                }
                let scene_err = |message: String| RunError::Scene {
                    scene: scene.name.clone(),
                    message,
                };
                let det: &mut Box<dyn Detector> =
                    det.as_mut().map_err(|e| scene_err(e.to_string()))?;
                let prepared = label::prepare(suite, scene, cache).map_err(scene_err)?;
                let gt = truth
                    .scene(&scene.name)
                    .expect("checked by GroundTruth::load");
                let settled = prepared.world.object_poses();
                let drifted = settled
                    .iter()
                    .zip(&gt.settled_poses)
                    .any(|(a, b)| (0..3).any(|k| (a.position_m[k] - b.position_m[k]).abs() > 1e-3));
                let frame = &prepared.frame;
                let input = DetectInput {
                    id: crate::label::sample_id(scene.index),
                    rgb: &frame.rgb,
                    depth: Some((&frame.depth_m, camera.height_m)),
                    camera: Some(camera),
                    rgb_path: None,
                    depth_path: None,
                };
                let detect_seed = crate::scene::suite::mix_seed(cfg.seed, scene.index as u64);
                let detection = det.detect(&input, cfg.top_k.max(1), detect_seed)?;
                let family = family_of(scene);
                let t = std::time::Instant::now();
                let mut tapes = Vec::new();
                let executed: Vec<Executed> = detection
                    .grasps
                    .iter()
                    .take(cfg.top_k.max(1))
                    .enumerate()
                    .map(|(rank, g)| {
                        let pose = GraspPose::from_rectangle(g, &camera);
                        let mut world = prepared.world.clone();
                        let outcome = if record.is_some() {
                            let (outcome, bodies, snapshots) =
                                record_trial(&mut world, gripper, &pose, suite);
                            tapes.push((rank, bodies, snapshots));
                            outcome
                        } else {
                            trial::run(&mut world, gripper, &pose, &suite.spec.trial)
                        };
                        Executed {
                            rank,
                            grasp: *g,
                            outcome,
                        }
                    })
                    .collect();
                let trial_ms = t.elapsed().as_secs_f32() * 1000.0;
                let rectangle = match detection.grasps.first() {
                    Some(g) => rectangle_score(g, &gt.positives),
                    None => rectangle_score(&Grasp::new(0.0, 0.0, 0.0, 1.0, 1.0), &[]),
                };
                let fault = if !prepared.settle.at_rest {
                    Some(format!(
                        "the scene did not come to rest before the trial (still moving: {})",
                        prepared.settle.moving.join(", ")
                    ))
                } else {
                    executed
                        .iter()
                        .find(|e| e.outcome.reason.is_fault())
                        .map(|e| {
                            format!(
                                "grasp {} ended in a simulation fault: {:?}",
                                e.rank + 1,
                                e.outcome.reason
                            )
                        })
                };
                let success = fault.is_none() && executed.iter().any(|e| e.outcome.success);
                if let Some(sink) = record {
                    let trials = tapes
                        .into_iter()
                        .map(|(rank, bodies, snapshots)| {
                            let e = &executed[rank];
                            TrialTape {
                                record: TrialRecord {
                                    suite: suite.spec.name.clone(),
                                    suite_sha256: suite.hash.clone(),
                                    scene: scene.name.clone(),
                                    scene_index: scene.index,
                                    family: family.clone(),
                                    detector: detector_name.clone(),
                                    rank,
                                    grasp: e.grasp,
                                    grasp_world: GraspPose::from_rectangle(&e.grasp, &camera),
                                    outcome: e.outcome.clone(),
                                    rectangle: rectangle_score(&e.grasp, &gt.positives),
                                    scene_success: success,
                                    settled_poses: settled.clone(),
                                    detect_seed,
                                },
                                bodies,
                                snapshots,
                            }
                        })
                        .collect();
                    let s = &prepared.settle;
                    sink(
                        position,
                        SceneRecording {
                            scene: scene.name.clone(),
                            rgb_png: crate::render::png_bytes_fast(&frame.rgb),
                            width: frame.rgb.width(),
                            height: frame.rgb.height(),
                            depth_m: frame.depth_m.clone(),
                            detections: detection.grasps.clone(),
                            truth: gt.positives.clone(),
                            pso: detection.trace.clone(),
                            detect_ms: detection.millis,
                            log: vec![
                                format!(
                                    "{} object(s) settled in {:.2} s{}{}",
                                    prepared.world.objects.len(),
                                    s.time_s,
                                    if s.at_rest { "" } else { " (still moving)" },
                                    if s.assisted { " (damped)" } else { "" },
                                ),
                                format!(
                                    "{}: {} rectangle(s) in {:.1} ms, {} evaluated",
                                    detector_name,
                                    detection.grasps.len(),
                                    detection.millis,
                                    detection.evaluations
                                ),
                            ],
                            trials,
                        },
                    );
                }
                progress.inc(1);
                let result = SceneResult {
                    scene: scene.name.clone(),
                    index: scene.index,
                    family,
                    success,
                    grasps: detection.grasps,
                    executed,
                    rectangle,
                    ground_truth_positives: gt.positives.len(),
                    detect_ms: detection.millis,
                    trial_ms,
                    drifted,
                    fault,
                };
                Ok(Some((result, prepared.frame.rgb)))
            },
        )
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

/// One trial with the world sampled for `/world` at [`crate::record::WORLD_HZ`] (and at its end).
pub fn record_trial(
    world: &mut crate::scene::World,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &Suite,
) -> (Outcome, Vec<BodyGeometry>, Vec<Snapshot>) {
    let dt = world.physics.integration_parameters.dt;
    let stride = ((1.0 / (crate::record::WORLD_HZ * dt)).floor() as u64).max(1);
    let t0 = world.time_s;
    let mut bodies: Vec<BodyGeometry> = Vec::new();
    let mut snapshots = Vec::new();
    let mut first_step = None;
    let outcome = trial::run_observed(world, gripper, pose, &suite.spec.trial, &mut |w, h| {
        if bodies.is_empty() {
            bodies = crate::record::world::geometry(w, Some(h));
        }
        let s0 = *first_step.get_or_insert(w.steps);
        if w.steps - s0 >= stride * snapshots.len() as u64 {
            snapshots.push(crate::record::world::snapshot(w, &bodies, w.time_s - t0));
        }
    });
    // The state the outcome was judged on.
    if snapshots.last().is_some_and(|s| s.t_s < world.time_s - t0) {
        snapshots.push(crate::record::world::snapshot(
            world,
            &bodies,
            world.time_s - t0,
        ));
    }
    (outcome, bodies, snapshots)
}

/// One grasp on one prepared scene with its recording (`try --record`): the trial, the image with
/// the rectangle, the world through the trial.
pub fn record_one(
    suite: &Suite,
    scene: &crate::scene::Scene,
    prepared: &label::Prepared,
    gripper: &Gripper,
    pose: &GraspPose,
) -> (Outcome, SceneRecording) {
    let camera = prepared.camera;
    let [u, v] = camera.world_to_pixel(pose.x_m, pose.y_m);
    let rect = Grasp::new(
        u,
        v,
        pose.yaw_deg,
        camera.m_to_px(0.02),
        camera.m_to_px(pose.opening_m),
    );
    let truth = GroundTruth::load(suite)
        .ok()
        .and_then(|t| t.scene(&scene.name).map(|s| s.positives.clone()))
        .unwrap_or_default();
    let mut world = prepared.world.clone();
    let (outcome, bodies, snapshots) = record_trial(&mut world, gripper, pose, suite);
    let record = TrialRecord {
        suite: suite.spec.name.clone(),
        suite_sha256: suite.hash.clone(),
        scene: scene.name.clone(),
        scene_index: scene.index,
        family: family_of(scene),
        detector: "given".into(),
        rank: 0,
        grasp: rect,
        grasp_world: *pose,
        outcome: outcome.clone(),
        rectangle: rectangle_score(&rect, &truth),
        scene_success: outcome.success,
        settled_poses: prepared.world.object_poses(),
        detect_seed: 0,
    };
    let frame = &prepared.frame;
    let recording = SceneRecording {
        scene: scene.name.clone(),
        rgb_png: crate::render::png_bytes_fast(&frame.rgb),
        width: frame.rgb.width(),
        height: frame.rgb.height(),
        depth_m: frame.depth_m.clone(),
        detections: vec![rect],
        truth,
        pso: Vec::new(),
        detect_ms: 0.0,
        log: Vec::new(),
        trials: vec![TrialTape {
            record,
            bodies,
            snapshots,
        }],
    };
    (outcome, recording)
}

/// Where a run records: `DIR/run.mcap` (`run.mcap.part` while it runs).
pub fn recording_path(dir: &std::path::Path) -> PathBuf {
    dir.join("run.mcap")
}

/// What a recording's metadata record says of the run that made it.
pub struct RecordingInfo<'a> {
    pub suite: &'a Suite,
    pub gripper: &'a Gripper,
    pub detector: &'a str,
    pub model: Option<&'a std::path::Path>,
    pub model_sha256: Option<&'a str>,
    pub cfg: &'a RunConfig,
    pub command_line: &'a str,
}

/// (name, media type, bytes) of a file a recording carries.
pub type AttachedFile = (String, String, Vec<u8>);

impl RecordingInfo<'_> {
    /// The metadata record, and the suite and gripper files as attachments (what `replay
    /// --verify` rebuilds the scenes from).
    pub fn metadata(&self) -> Result<(crate::record::RunMetadata, Vec<AttachedFile>), RunError> {
        let read = |p: &std::path::Path| {
            std::fs::read(p).map_err(|e| RunError::Scene {
                scene: "-".into(),
                message: format!("cannot read {}: {e}", p.display()),
            })
        };
        let suite_bytes = read(&self.suite.path)?;
        let gripper_bytes = read(&self.gripper.config_path)?;
        let mut m = crate::record::RunMetadata::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("graspsim_version", crate::VERSION.into());
        put("git_commit", crate::util::git_commit().unwrap_or_default());
        put("command_line", self.command_line.into());
        put("started", crate::util::now_rfc3339());
        put("suite", self.suite.spec.name.clone());
        put("suite_path", self.suite.path.display().to_string());
        put("suite_sha256", self.suite.hash.clone());
        put("detector", self.detector.into());
        put(
            "model",
            self.model
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        );
        put("model_sha256", self.model_sha256.unwrap_or_default().into());
        put("gripper", self.gripper.config_path.display().to_string());
        put("gripper_sha256", crate::util::sha256_hex(&gripper_bytes));
        put("top_k", self.cfg.top_k.to_string());
        put("seed", self.cfg.seed.to_string());
        put(
            "shard",
            self.suite.shard.map(|s| s.to_string()).unwrap_or_default(),
        );
        let toml = "application/toml".to_string();
        Ok((
            m,
            vec![
                ("suite.toml".into(), toml.clone(), suite_bytes),
                ("gripper.toml".into(), toml, gripper_bytes),
            ],
        ))
    }
}

/// Where a run writes: `DIR/report.json`, `DIR/contact_sheet.png`.
pub fn output_paths(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    (dir.join("report.json"), dir.join("contact_sheet.png"))
}
