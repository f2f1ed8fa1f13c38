//! What a recording holds of one scene and its trials, built in one place for `run` and
//! `try --record`.

use std::path::{Path, PathBuf};

use super::{Executed, Prepared, Tape};
use crate::detect::Detection;
use crate::grasp::{rectangle_score, Grasp, GraspPose};
use crate::gripper::Gripper;
use crate::record::{Attachment, RunMetadata, SceneRecording, TrialRecord, TrialTape};
use crate::scene::suite::Scene;
use crate::scene::Suite;

/// What every trial record of one scene shares.
pub struct SceneContext<'a> {
    pub suite: &'a Suite,
    pub scene: &'a Scene,
    pub prepared: &'a Prepared,
    pub detector: &'a str,
    pub detect_seed: u64,
    /// The scene's ground-truth positives (empty when it has none); `None` without a ground
    /// truth, when no rectangle is judged.
    pub truth: Option<&'a [Grasp]>,
}

/// The family of a scene's first object ("mesh", "urdf" or the shape for explicit ones).
pub fn family_of(scene: &Scene) -> String {
    match (scene.objects.first(), scene.specs.first()) {
        (Some(o), _) if o.family.is_some() => o.family.clone().unwrap_or_default(),
        (_, Some(spec)) => spec.shape.clone(),
        _ => "empty".into(),
    }
}

impl SceneContext<'_> {
    /// One trial's record: `rectangle` is the image rectangle when the grasp came from one.
    pub fn trial(
        &self,
        rank: usize,
        rectangle: Option<Grasp>,
        pose: GraspPose,
        executed: &crate::trial::Outcome,
        scene_success: bool,
        tape: Tape,
    ) -> TrialTape {
        let settled = self.prepared.world.object_poses();
        self.trial_from(
            rank,
            rectangle,
            pose,
            executed,
            scene_success,
            tape,
            settled,
        )
    }

    /// [`Self::trial`] from a world in another state than the prepared one (a clearing round's
    /// later attempts): `settled` is where its objects stood.
    #[allow(clippy::too_many_arguments)]
    pub fn trial_from(
        &self,
        rank: usize,
        rectangle: Option<Grasp>,
        pose: GraspPose,
        executed: &crate::trial::Outcome,
        scene_success: bool,
        tape: Tape,
        settled: Vec<crate::physics::ObjectPose>,
    ) -> TrialTape {
        TrialTape {
            record: TrialRecord {
                suite: self.suite.spec.name.clone(),
                suite_sha256: self.suite.hash.clone(),
                scene: self.scene.name.clone(),
                scene_index: self.scene.index,
                family: family_of(self.scene),
                detector: self.detector.to_string(),
                rank,
                grasp: rectangle,
                grasp_world: pose,
                outcome: executed.clone(),
                rectangle: rectangle
                    .zip(self.truth)
                    .map(|(g, t)| rectangle_score(&g, t)),
                scene_success,
                settled_poses: settled,
                detect_seed: self.detect_seed,
                attempt: None,
                robustness: None,
            },
            bodies: tape.bodies,
            snapshots: tape.snapshots,
        }
    }

    /// The trial records of a detector's executed rectangles, with their tapes in rank order.
    pub fn trials(
        &self,
        executed: &[Executed],
        tapes: Vec<Tape>,
        scene_success: bool,
    ) -> Vec<TrialTape> {
        executed
            .iter()
            .zip(tapes)
            .map(|(e, tape)| {
                let pose = self.prepared.frame.grasp_pose(&e.grasp);
                let mut t =
                    self.trial(e.rank, Some(e.grasp), pose, &e.outcome, scene_success, tape);
                t.record.robustness = e.robustness.clone();
                t
            })
            .collect()
    }

    /// The scene's recording: image, depth, detections (if a detector ran), truth, log, trials.
    pub fn recording(
        &self,
        detection: Option<&Detection>,
        log: Vec<String>,
        trials: Vec<TrialTape>,
    ) -> SceneRecording {
        self.recording_of(&self.prepared.frame, detection, log, trials)
    }

    /// [`Self::recording`] of another image of the scene (a clearing round's later attempts).
    pub fn recording_of(
        &self,
        frame: &crate::render::Frame,
        detection: Option<&Detection>,
        log: Vec<String>,
        trials: Vec<TrialTape>,
    ) -> SceneRecording {
        SceneRecording {
            scene: self.scene.name.clone(),
            rgb_png: crate::image_io::png_bytes_fast(&frame.rgb),
            width: frame.rgb.width(),
            height: frame.rgb.height(),
            depth_m: frame.depth_m.clone(),
            detections: detection.map(|d| d.grasps.clone()).unwrap_or_default(),
            truth: self.truth.unwrap_or_default().to_vec(),
            pso: detection.map(|d| d.trace.clone()).unwrap_or_default(),
            detect_ms: detection.map_or(0.0, |d| d.millis),
            log,
            trials,
            camera: Some(frame.camera),
        }
    }
}

/// What a recording's metadata says of the run that made it.
pub struct RunIdentity<'a> {
    pub suite: &'a Suite,
    pub gripper: &'a Gripper,
    pub detector: &'a str,
    /// The model file and its SHA-256, for detectors that use one.
    pub model: Option<(&'a Path, &'a str)>,
    pub top_k: usize,
    pub seed: u64,
    pub command_line: &'a str,
}

#[derive(Debug, thiserror::Error)]
#[error("cannot read {}: {source}", path.display())]
pub struct ReadInputError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

impl RunIdentity<'_> {
    /// The metadata record, and the suite and gripper files as attachments (what `replay
    /// --verify` rebuilds the scenes from).
    pub fn metadata(&self) -> Result<(RunMetadata, Vec<Attachment>), ReadInputError> {
        let read = |p: &Path| {
            std::fs::read(p).map_err(|source| ReadInputError {
                path: p.to_path_buf(),
                source,
            })
        };
        let suite_bytes = read(&self.suite.path)?;
        let gripper_bytes = read(&self.gripper.config_path)?;
        let m = RunMetadata {
            graspsim_version: crate::VERSION.into(),
            git_commit: crate::util::git_commit().unwrap_or_default(),
            command_line: self.command_line.into(),
            started: crate::util::now_rfc3339(),
            suite: self.suite.spec.name.clone(),
            suite_path: self.suite.path.display().to_string(),
            suite_sha256: self.suite.hash.clone(),
            detector: self.detector.into(),
            model: self
                .model
                .map(|(p, _)| p.display().to_string())
                .unwrap_or_default(),
            model_sha256: self.model.map(|(_, h)| h.to_string()).unwrap_or_default(),
            gripper: self.gripper.config_path.display().to_string(),
            gripper_sha256: crate::util::sha256_hex(&gripper_bytes),
            top_k: self.top_k,
            seed: self.seed,
            shard: self.suite.shard.map(|s| s.to_string()).unwrap_or_default(),
        };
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
