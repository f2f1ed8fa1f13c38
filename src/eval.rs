//! `eval`: scores a detector's predictions on a Cornell-format dataset with the rectangle metric.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::cornell::{CornellError, Dataset, Split};
use crate::grasp::{rectangle_score, Grasp, RectScore};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Dataset(#[from] CornellError),
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Predictions {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// One line of a predictions file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prediction {
    pub image: String,
    /// Best first.
    pub grasps: Vec<Grasp>,
}

/// Reads a predictions file (JSON lines).
pub fn read_predictions(path: &Path) -> Result<Vec<(usize, Prediction)>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|e| EvalError::Io {
        path: path.into(),
        source: e,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let p: Prediction = serde_json::from_str(line).map_err(|e| EvalError::Predictions {
            path: path.into(),
            line: i + 1,
            message: format!(
                "not valid JSON for a prediction line {{\"image\": ..., \"grasps\": [...]}}: {e}"
            ),
        })?;
        if let Some(g) = p
            .grasps
            .iter()
            .find(|g| !g.is_finite() || g.w <= 0.0 || g.h <= 0.0)
        {
            return Err(EvalError::Predictions {
                path: path.into(),
                line: i + 1,
                message: format!("grasp {g:?} needs finite numbers and positive w and h"),
            });
        }
        out.push((i + 1, p));
    }
    Ok(out)
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ImageResult {
    pub image: String,
    pub predicted: usize,
    /// The top-ranked grasp's score against the positives.
    pub top1: Option<RectScore>,
    pub top1_pass: bool,
    pub top_k_pass: bool,
    /// Rank (0-based) of the first correct grasp among the top K.
    pub first_correct_rank: Option<usize>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    pub dataset: PathBuf,
    pub predictions: PathBuf,
    pub split: Option<Split>,
    pub top_k: usize,
    pub images: usize,
    pub top1_correct: usize,
    pub top_k_correct: usize,
    pub top1_accuracy: f64,
    pub top_k_accuracy: f64,
    /// Images of the evaluated set with no prediction line: counted as misses.
    pub missing: Vec<String>,
    pub per_image: Vec<ImageResult>,
}

impl EvalReport {
    pub fn summary(&self) -> String {
        let mut s = format!(
            "images {}\ntop-1 accuracy      {:6.2} % ({}/{})\ntop-{} accuracy      {:6.2} % ({}/{})\n",
            self.images,
            100.0 * self.top1_accuracy,
            self.top1_correct,
            self.images,
            self.top_k,
            100.0 * self.top_k_accuracy,
            self.top_k_correct,
            self.images,
        );
        if !self.missing.is_empty() {
            s.push_str(&format!(
                "missing predictions ({}, counted as misses): {}\n",
                self.missing.len(),
                self.missing.join(", ")
            ));
        }
        s
    }
}

/// Scores `predictions` on the images of `data_dir` (or on the test fold of `split`).
pub fn evaluate(
    data_dir: &Path,
    predictions: &Path,
    top_k: usize,
    split: Option<Split>,
) -> Result<EvalReport, EvalError> {
    let ds = Dataset::open(data_dir)?;
    let preds = read_predictions(predictions)?;
    let mut by_sample: HashMap<usize, &Prediction> = HashMap::new();
    for (line, p) in &preds {
        let idx = ds.find(&p.image).ok_or_else(|| EvalError::Predictions {
            path: predictions.into(),
            line: *line,
            message: format!(
                "image {:?} is not in the dataset {}",
                p.image,
                data_dir.display()
            ),
        })?;
        if by_sample.insert(idx, p).is_some() {
            return Err(EvalError::Predictions {
                path: predictions.into(),
                line: *line,
                message: format!("a second line for image {:?}", p.image),
            });
        }
    }
    let indices: Vec<usize> = match &split {
        Some(s) => ds.split(s)?.0,
        None => (0..ds.samples.len()).collect(),
    };
    let top_k = top_k.max(1);
    let mut per_image = Vec::with_capacity(indices.len());
    let mut missing = Vec::new();
    for &i in &indices {
        let sample = &ds.samples[i];
        let grasps: &[Grasp] = by_sample
            .get(&i)
            .map(|p| p.grasps.as_slice())
            .unwrap_or(&[]);
        if !by_sample.contains_key(&i) {
            missing.push(sample.image.clone());
        }
        let scores: Vec<RectScore> = grasps
            .iter()
            .take(top_k)
            .map(|g| rectangle_score(g, &sample.positives))
            .collect();
        let first_correct_rank = scores.iter().position(|s| s.pass);
        per_image.push(ImageResult {
            image: sample.image.clone(),
            predicted: grasps.len(),
            top1: scores.first().copied(),
            top1_pass: first_correct_rank == Some(0),
            top_k_pass: first_correct_rank.is_some(),
            first_correct_rank,
        });
    }
    let images = per_image.len();
    let top1_correct = per_image.iter().filter(|r| r.top1_pass).count();
    let top_k_correct = per_image.iter().filter(|r| r.top_k_pass).count();
    let frac = |n: usize| {
        if images == 0 {
            0.0
        } else {
            n as f64 / images as f64
        }
    };
    Ok(EvalReport {
        dataset: data_dir.into(),
        predictions: predictions.into(),
        split,
        top_k,
        images,
        top1_correct,
        top_k_correct,
        top1_accuracy: frac(top1_correct),
        top_k_accuracy: frac(top_k_correct),
        missing,
        per_image,
    })
}
