//! The cached ground truth of an evaluation suite: each scene's positive rectangles and settled
//! poses, small enough to commit, so that `run` never labels at start-up.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{LabelSettings, SceneRecord};
use crate::grasp::Grasp;
use crate::scene::world::ObjectPose;
use crate::scene::Suite;

#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("{}: the suite names no ground_truth file", path.display())]
    NotConfigured { path: PathBuf },
    #[error("cannot read the ground truth {}: {source}; regenerate it with `{command}`", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
        command: String,
    },
    #[error("{}: {message}; regenerate it with `{command}`", path.display())]
    Stale {
        path: PathBuf,
        message: String,
        command: String,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    pub scene: String,
    pub positives: Vec<Grasp>,
    pub negatives: usize,
    pub settled_poses: Vec<ObjectPose>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub suite: String,
    pub suite_hash: String,
    pub settings: LabelSettings,
    pub scenes: Vec<SceneTruth>,
}

/// The command that regenerates a suite's ground truth.
pub fn regenerate_command(suite: &Suite) -> String {
    format!(
        "graspsim label {} --out logs/label/{} --update-ground-truth",
        suite.path.display(),
        suite.spec.name
    )
}

/// Where the suite keeps its ground truth.
pub fn path(suite: &Suite) -> Result<PathBuf, TruthError> {
    suite
        .spec
        .ground_truth
        .as_deref()
        .map(|p| suite.resolve(p))
        .ok_or_else(|| TruthError::NotConfigured {
            path: suite.path.clone(),
        })
}

impl GroundTruth {
    pub fn from_records(suite: &Suite, settings: &LabelSettings, records: &[SceneRecord]) -> Self {
        GroundTruth {
            suite: suite.spec.name.clone(),
            suite_hash: suite.hash.clone(),
            settings: settings.clone(),
            scenes: records
                .iter()
                .map(|r| SceneTruth {
                    scene: r.scene.clone(),
                    positives: r.positives.clone(),
                    negatives: r.candidates.iter().filter(|c| !c.outcome.success).count(),
                    settled_poses: r.settled_poses.clone(),
                })
                .collect(),
        }
    }

    /// Reads the suite's ground truth and checks it belongs to this very suite file, with every
    /// scene present.
    pub fn load(suite: &Suite) -> Result<GroundTruth, TruthError> {
        let path = path(suite)?;
        let command = regenerate_command(suite);
        let text = std::fs::read_to_string(&path).map_err(|source| TruthError::Read {
            path: path.clone(),
            source,
            command: command.clone(),
        })?;
        let stale = |message: String| TruthError::Stale {
            path: path.clone(),
            message,
            command: command.clone(),
        };
        let gt: GroundTruth =
            serde_json::from_str(&text).map_err(|e| stale(format!("malformed ({e})")))?;
        if gt.suite_hash != suite.hash {
            return Err(stale(format!(
                "it was labelled from another version of {}",
                suite.path.display()
            )));
        }
        if let Some(s) = suite.scenes.iter().find(|s| gt.scene(&s.name).is_none()) {
            return Err(stale(format!("scene {:?} has no ground truth", s.name)));
        }
        Ok(gt)
    }

    pub fn scene(&self, name: &str) -> Option<&SceneTruth> {
        self.scenes.iter().find(|s| s.scene == name)
    }

    pub fn save(&self, path: &Path) -> Result<(), TruthError> {
        let json = serde_json::to_string(self).expect("ground truth serialises");
        crate::util::write_atomic(path, json.as_bytes()).map_err(|source| TruthError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}
