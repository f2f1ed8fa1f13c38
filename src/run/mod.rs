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
use crate::scene::{MeshCache, Suite};
use crate::trial::Outcome;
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

fn family_of(suite: &Suite, index: usize) -> String {
    let s = &suite.scenes[index];
    let Some(o) = s.objects.first() else {
        return "empty".into();
    };
    match &o.family {
        Some(f) => f.clone(),
        None => s.specs[0].shape.clone(),
    }
}

/// Runs the suite on the current rayon pool; results in suite order whatever its size.
pub fn run_suite(
    suite: &Suite,
    gripper: &Gripper,
    model: Option<Arc<Model>>,
    cfg: &RunConfig,
    cache: &MeshCache,
    progress: &indicatif::ProgressBar,
) -> Result<Vec<(SceneResult, image::RgbImage)>, RunError> {
    let truth = GroundTruth::load(suite)?;
    let camera = crate::render::Camera::from(&suite.spec.camera);
    let settings = DetectorSettings::new(camera.m_to_px(gripper.max_opening_m));
    detect::by_name(&cfg.detector, model.clone(), &settings)?;
    progress.set_length(suite.scenes.len() as u64);
    let results: Vec<Result<(SceneResult, image::RgbImage), RunError>> = suite
        .scenes
        .par_iter()
        .map_init(
            || detect::by_name(&cfg.detector, model.clone(), &settings),
            |det, scene| {
                let det: &mut Box<dyn Detector> = det.as_mut().map_err(|e| RunError::Scene {
                    scene: scene.name.clone(),
                    message: e.to_string(),
                })?;
                let prepared =
                    label::prepare(suite, scene, cache).map_err(|m| RunError::Scene {
                        scene: scene.name.clone(),
                        message: m,
                    })?;
                let gt = truth
                    .scene(&scene.name)
                    .expect("checked by GroundTruth::load");
                let drifted = prepared
                    .world
                    .object_poses()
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
                let detection = det.detect(
                    &input,
                    cfg.top_k.max(1),
                    crate::scene::suite::mix_seed(cfg.seed, scene.index as u64),
                )?;
                let t = std::time::Instant::now();
                let executed: Vec<Executed> = detection
                    .grasps
                    .iter()
                    .take(cfg.top_k.max(1))
                    .enumerate()
                    .map(|(rank, g)| {
                        let mut outcome = label::execute(&prepared, gripper, g, suite);
                        outcome.final_poses.clear();
                        Executed {
                            rank,
                            grasp: *g,
                            outcome,
                        }
                    })
                    .collect();
                let trial_ms = t.elapsed().as_secs_f32() * 1000.0;
                let top = detection.grasps.first().copied();
                let rectangle = match top {
                    Some(g) => rectangle_score(&g, &gt.positives),
                    None => rectangle_score(&Grasp::new(0.0, 0.0, 0.0, 1.0, 1.0), &[]),
                };
                progress.inc(1);
                let result = SceneResult {
                    scene: scene.name.clone(),
                    index: scene.index,
                    family: family_of(suite, scene.index),
                    success: executed.iter().any(|e| e.outcome.success),
                    grasps: detection.grasps,
                    executed,
                    rectangle,
                    ground_truth_positives: gt.positives.len(),
                    detect_ms: detection.millis,
                    trial_ms,
                    drifted,
                };
                Ok((result, prepared.frame.rgb))
            },
        )
        .collect();
    results.into_iter().collect()
}

/// Where a run writes: `DIR/report.json`, `DIR/contact_sheet.png`.
pub fn output_paths(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    (dir.join("report.json"), dir.join("contact_sheet.png"))
}
