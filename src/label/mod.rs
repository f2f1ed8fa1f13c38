//! Ground truth by physics, as the Jacquard dataset made it: on each settled scene, many candidate
//! rectangles are executed by the gripper; the ones that held become positives, the rest
//! negatives, written in Cornell's format with a `scene.json` saying everything that happened.

pub mod sample;
pub mod truth;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::util::Progress;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cornell::{self, SampleData};
use crate::grasp::Grasp;
use crate::gripper::Gripper;
use crate::physics::{ObjectPose, SettleReport};
use crate::pipeline::{self, Prepared};
use crate::render::Camera;
use crate::scene::spec::ObjectSpec;
use crate::scene::suite::Scene;
use crate::scene::{MeshCache, SceneError, Suite};
use crate::trial::uncertainty::{grasp_seed, Sampling};
use crate::trial::{Outcome, Reason};
use crate::util::mix_seed;
pub use sample::{Candidate, CandidateKind};
use truth::Inputs;

pub use cornell::MANIFEST;
/// Statistics over the whole folder, rewritten at the end of every `label` run.
pub const STATS: &str = "label-stats.json";

/// `label-stats.json`, or `label-stats.shard-001-of-004.json` for a shard of the suite.
pub fn stats_file(suite: &Suite) -> String {
    match suite.shard {
        None => STATS.into(),
        Some(s) => format!("label-stats.{}.json", s.tag()),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Cornell(#[from] cornell::CornellError),
    #[error("cannot write to {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Mismatch { path: PathBuf, message: String },
}

/// Candidate grasps `label` executes per scene unless told otherwise.
pub const DEFAULT_CANDIDATES: usize = 96;

/// What decides the labels besides the suite; a folder is resumed only with the same settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelSettings {
    pub candidates: usize,
    /// Share of candidates drawn uniformly (the rest fitted to objects).
    pub uniform_fraction: f32,
    /// Jaw (finger pad) sizes drawn from, metres.
    pub jaw_m: Vec<f32>,
    /// Extra opening beyond the object's extent, drawn from this range, metres.
    pub margin_m: [f32; 2],
    /// Seed of the candidate draw; the scene index is mixed in.
    pub seed: u64,
    /// Robust labels (`label --samples N`): a candidate that held is a positive only when its p
    /// under this uncertainty reaches the threshold, and a negative otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<Sampling>,
}

impl LabelSettings {
    pub fn new(candidates: usize, seed: u64) -> LabelSettings {
        LabelSettings {
            candidates,
            uniform_fraction: 0.25,
            jaw_m: vec![0.015, 0.02, 0.025],
            margin_m: [0.006, 0.02],
            seed,
            sampling: None,
        }
    }
}

/// One executed candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    pub grasp: Grasp,
    pub kind: CandidateKind,
    pub outcome: Outcome,
    /// Under robust labelling, a candidate that held: its p over the samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_success: Option<f32>,
}

impl CandidateRecord {
    /// A positive label: it held, and under robust labelling its p reached the threshold.
    pub fn positive(&self, settings: &LabelSettings) -> bool {
        let threshold = settings.sampling.as_ref().map(|s| s.robust_threshold);
        self.outcome.success && threshold.is_none_or(|t| self.p_success.unwrap_or(0.0) >= t)
    }
}

/// `pcdNNNN.scene.json`: the scene, how it settled, and every candidate's outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SceneRecord {
    /// Object-wise splits keep a group in one fold; each scene holds its own object instances.
    pub group: String,
    pub suite: String,
    pub suite_hash: String,
    pub scene: String,
    pub index: usize,
    pub families: Vec<Option<String>>,
    pub objects: Vec<ObjectSpec>,
    pub settle: SettleReport,
    pub settled_poses: Vec<ObjectPose>,
    pub render_seed: u64,
    pub camera: Camera,
    pub settings: LabelSettings,
    pub candidates: Vec<CandidateRecord>,
    /// The successes, near-duplicates thinned: what `cpos.txt` holds.
    pub positives: Vec<Grasp>,
    /// Wall time to settle, render and execute every candidate.
    pub wall_s: f32,
    pub graspsim_version: String,
}

/// Labels one prepared scene: samples candidates, executes them (in parallel on the current rayon
/// pool; results in candidate order), thins the positives.
pub fn label_scene(
    suite: &Suite,
    scene: &Scene,
    prepared: &Prepared,
    gripper: &Gripper,
    settings: &LabelSettings,
    progress: &dyn Progress,
) -> SceneRecord {
    let started = Instant::now();
    let camera = &prepared.camera;
    let px = |m: f32| camera.m_to_px(m);
    let params = sample::SampleParams {
        count: settings.candidates,
        uniform_fraction: settings.uniform_fraction,
        jaw_px: settings.jaw_m.iter().map(|&m| px(m)).collect(),
        max_opening_px: px(gripper.max_opening_m),
        margin_px: (px(settings.margin_m[0]), px(settings.margin_m[1])),
        width: camera.width_px,
        height: camera.height_px,
    };
    let blobs = crate::detect::foreground::blobs(&prepared.frame.mask, camera.width_px);
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(settings.seed, scene.index as u64));
    let candidates = sample::sample(&blobs, &params, &mut rng);
    let records: Vec<CandidateRecord> = candidates
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let pose = prepared.frame.grasp_pose(&c.grasp);
            let mut outcome = pipeline::execute(prepared, gripper, &pose, &suite.spec.trial);
            // Only a candidate that held can be a robust positive, so only those are sampled.
            let p_success =
                settings
                    .sampling
                    .as_ref()
                    .filter(|_| outcome.success)
                    .map(|sampling| {
                        let seed = grasp_seed(settings.seed, scene.index, i);
                        let r = pipeline::execute::execute_samples(
                            prepared,
                            gripper,
                            &pose,
                            &suite.spec,
                            sampling,
                            seed,
                            &outcome,
                        );
                        r.p_success
                    });
            outcome.final_poses.clear();
            progress.inc(1);
            CandidateRecord {
                grasp: c.grasp,
                kind: c.kind,
                outcome,
                p_success,
            }
        })
        .collect();
    let successes: Vec<Grasp> = records
        .iter()
        .filter(|r| r.positive(settings))
        .map(|r| r.grasp)
        .collect();
    let positives = sample::thin(&successes, px(0.004), 10.0, px(0.006));
    SceneRecord {
        group: scene.name.clone(),
        suite: suite.spec.name.clone(),
        suite_hash: suite.hash.clone(),
        scene: scene.name.clone(),
        index: scene.index,
        families: scene.objects.iter().map(|o| o.family.clone()).collect(),
        objects: scene.specs.clone(),
        settle: prepared.settle.clone(),
        settled_poses: prepared.world.object_poses(),
        render_seed: prepared.render_seed,
        camera: *camera,
        settings: settings.clone(),
        candidates: records,
        positives,
        wall_s: started.elapsed().as_secs_f32(),
        graspsim_version: crate::VERSION.to_string(),
    }
}

/// The `label.json` manifest.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Manifest {
    suite: String,
    suite_path: PathBuf,
    /// The suite, gripper, files and resolved settings (physics defaults included): a folder
    /// labelled under other physics is not resumed.
    #[serde(default)]
    inputs: Option<Inputs>,
    settings: LabelSettings,
    scenes: usize,
}

/// A scene that could not be labelled.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Skipped {
    pub scene: String,
    pub reason: String,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Statistics of a labelled folder.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LabelStats {
    pub suite: String,
    pub scenes: usize,
    pub labelled: usize,
    /// Scenes found already done and reused.
    pub resumed: usize,
    pub skipped: Vec<Skipped>,
    pub candidates: usize,
    pub successes: usize,
    pub success_rate: f32,
    /// Success rate per candidate kind.
    pub success_rate_by_kind: BTreeMap<String, f32>,
    /// Outcome reasons, counted over every candidate.
    pub reasons: BTreeMap<String, usize>,
    pub positives_per_scene_mean: f32,
    pub positives_per_scene_min: usize,
    pub positives_per_scene_max: usize,
    pub scenes_without_positives: Vec<String>,
    /// Under robust labelling: candidates that held but whose p fell short of the threshold
    /// (labelled negative).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub robust_rejected: usize,
    /// Mean wall time per scene (settle, render, every trial).
    pub seconds_per_scene: f32,
    /// Candidates executed per second of wall time in this run (NaN when all were resumed).
    pub trials_per_second: f32,
    pub jobs: usize,
}

impl LabelStats {
    fn from_records(
        suite: &Suite,
        records: &[SceneRecord],
        resumed: usize,
        skipped: Vec<Skipped>,
        run_trials: usize,
        run_s: f32,
    ) -> LabelStats {
        let candidates: usize = records.iter().map(|r| r.candidates.len()).sum();
        let successes: usize = records
            .iter()
            .flat_map(|r| &r.candidates)
            .filter(|c| c.outcome.success)
            .count();
        let mut reasons = BTreeMap::new();
        let mut by_kind: BTreeMap<String, (usize, usize)> = BTreeMap::new();
        for c in records.iter().flat_map(|r| &r.candidates) {
            *reasons.entry(reason_name(c.outcome.reason)).or_insert(0) += 1;
            let k = by_kind.entry(kind_name(c.kind)).or_default();
            k.0 += c.outcome.success as usize;
            k.1 += 1;
        }
        let pos: Vec<usize> = records.iter().map(|r| r.positives.len()).collect();
        let ratio = |a: usize, b: usize| {
            if b == 0 {
                f32::NAN
            } else {
                a as f32 / b as f32
            }
        };
        LabelStats {
            suite: suite.spec.name.clone(),
            scenes: suite.scenes.len(),
            labelled: records.len(),
            resumed,
            skipped,
            candidates,
            successes,
            success_rate: ratio(successes, candidates),
            success_rate_by_kind: by_kind
                .into_iter()
                .map(|(k, (s, n))| (k, ratio(s, n)))
                .collect(),
            reasons,
            positives_per_scene_mean: ratio(pos.iter().sum(), pos.len()),
            positives_per_scene_min: pos.iter().copied().min().unwrap_or(0),
            positives_per_scene_max: pos.iter().copied().max().unwrap_or(0),
            scenes_without_positives: records
                .iter()
                .filter(|r| r.positives.is_empty())
                .map(|r| r.scene.clone())
                .collect(),
            robust_rejected: records
                .iter()
                .flat_map(|r| r.candidates.iter().map(move |c| (r, c)))
                .filter(|(r, c)| c.outcome.success && !c.positive(&r.settings))
                .count(),
            seconds_per_scene: records.iter().map(|r| r.wall_s).sum::<f32>()
                / records.len().max(1) as f32,
            trials_per_second: if run_trials == 0 {
                f32::NAN
            } else {
                run_trials as f32 / run_s
            },
            jobs: rayon::current_num_threads(),
        }
    }

    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} of {} scenes labelled ({} resumed, {} skipped)\n",
            self.suite,
            self.labelled,
            self.scenes,
            self.resumed,
            self.skipped.len()
        );
        s += &format!(
            "candidates {}  successes {} ({:.1} %)  by kind: {}\n",
            self.candidates,
            self.successes,
            100.0 * self.success_rate,
            self.success_rate_by_kind
                .iter()
                .map(|(k, v)| format!("{k} {:.1} %", 100.0 * v))
                .collect::<Vec<_>>()
                .join(", ")
        );
        s += &format!(
            "reasons: {}\n",
            self.reasons
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        s += &format!(
            "positives per scene: mean {:.1}, min {}, max {}; scenes with none: {}\n",
            self.positives_per_scene_mean,
            self.positives_per_scene_min,
            self.positives_per_scene_max,
            if self.scenes_without_positives.is_empty() {
                "none".to_string()
            } else {
                self.scenes_without_positives.join(", ")
            }
        );
        if self.robust_rejected > 0 {
            s += &format!(
                "held but not robust (labelled negative): {}\n",
                self.robust_rejected
            );
        }
        s += &format!("time per scene {:.2} s", self.seconds_per_scene);
        if self.trials_per_second.is_finite() {
            s += &format!(
                "; {:.1} candidates/s with {} threads",
                self.trials_per_second, self.jobs
            );
        }
        s.push('\n');
        for k in &self.skipped {
            s += &format!("skipped {}: {}\n", k.scene, k.reason);
        }
        s
    }
}

fn reason_name(r: Reason) -> String {
    serde_json::to_value(r)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

fn kind_name(k: CandidateKind) -> String {
    serde_json::to_value(k)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// The sample number of a scene: its index in the suite.
pub fn sample_id(index: usize) -> String {
    format!("pcd{index:04}")
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> LabelError + '_ {
    move |source| LabelError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// What `label_suite` produced.
pub struct Labelled {
    pub stats: LabelStats,
    /// Every labelled scene's record, in suite order (skipped scenes absent).
    pub records: Vec<SceneRecord>,
}

/// Labels every scene of `suite` into `out` (Cornell format), reusing scenes already done with the
/// same suite and settings. Parallel on the current rayon pool; the files do not depend on its
/// size.
pub fn label_suite(
    suite: &Suite,
    gripper: &Gripper,
    cache: &MeshCache,
    out: &Path,
    settings: &LabelSettings,
    progress: &dyn Progress,
) -> Result<Labelled, LabelError> {
    std::fs::create_dir_all(out).map_err(write_err(out))?;
    let manifest_path = out.join(MANIFEST);
    let manifest = Manifest {
        suite: suite.spec.name.clone(),
        suite_path: suite.path.clone(),
        inputs: Some(Inputs::of(suite, gripper)),
        settings: settings.clone(),
        scenes: suite.scenes.len(),
    };
    if manifest_path.is_file() {
        let text = std::fs::read_to_string(&manifest_path).map_err(write_err(&manifest_path))?;
        let old: Manifest = serde_json::from_str(&text).map_err(|e| LabelError::Mismatch {
            path: manifest_path.clone(),
            message: format!("not a graspsim label manifest ({e}); use an empty folder"),
        })?;
        let now = manifest.inputs.as_ref().expect("set above");
        let why = match &old.inputs {
            None => {
                Some("it was labelled by an older graspsim that did not record its inputs".into())
            }
            Some(inputs) => inputs.difference(now),
        }
        .or_else(|| {
            (old.settings != manifest.settings)
                .then(|| "other settings (candidates, jaws, margins, seed or samples)".into())
        });
        if let Some(why) = why {
            return Err(LabelError::Mismatch {
                path: manifest_path,
                message: format!(
                    "this folder was labelled from {} (suite {}) and cannot be resumed: {why}; \
                     use another --out or remove the folder",
                    old.suite_path.display(),
                    old.suite
                ),
            });
        }
    }
    let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
    crate::util::write_atomic(&manifest_path, json.as_bytes())
        .map_err(write_err(&manifest_path))?;

    // Scenes already done are read back, not redone.
    let mut done: BTreeMap<usize, SceneRecord> = BTreeMap::new();
    for scene in &suite.scenes {
        let path = out.join(format!("{}.scene.json", sample_id(scene.index)));
        if let Ok(text) = std::fs::read_to_string(&path) {
            let r: SceneRecord = serde_json::from_str(&text).map_err(|e| LabelError::Mismatch {
                path: path.clone(),
                message: format!("unreadable scene record ({e}); delete it to relabel"),
            })?;
            if r.scene == scene.name && r.suite_hash == suite.hash && r.settings == *settings {
                done.insert(scene.index, r);
            }
        }
    }
    let resumed = done.len();
    let todo: Vec<&Scene> = suite
        .scenes
        .iter()
        .filter(|s| !done.contains_key(&s.index))
        .collect();
    progress.set_length((todo.len() * settings.candidates) as u64);
    let started = Instant::now();
    let results: Vec<Result<Result<SceneRecord, Skipped>, LabelError>> = todo
        .par_iter()
        .map(|scene| {
            let prepared = match pipeline::prepare(suite, scene, cache, None) {
                Ok(p) => p,
                Err(e) => {
                    let reason = e.to_string();
                    progress.inc(settings.candidates as u64);
                    progress.say(format!("skipping scene {}: {reason}", scene.name));
                    return Ok(Err(Skipped {
                        scene: scene.name.clone(),
                        reason,
                    }));
                }
            };
            let record = label_scene(suite, scene, &prepared, gripper, settings, progress);
            write_scene(out, &prepared, &record)?;
            Ok(Ok(record))
        })
        .collect();
    let run_s = started.elapsed().as_secs_f32();
    let mut skipped = Vec::new();
    let mut run_trials = 0;
    for r in results {
        match r? {
            Ok(rec) => {
                run_trials += rec.candidates.len();
                done.insert(rec.index, rec);
            }
            Err(s) => skipped.push(s),
        }
    }
    let records: Vec<SceneRecord> = done.into_values().collect();
    let stats = LabelStats::from_records(suite, &records, resumed, skipped, run_trials, run_s);
    let stats_path = out.join(stats_file(suite));
    let json = serde_json::to_string_pretty(&stats).expect("stats serialise");
    crate::util::write_atomic(&stats_path, json.as_bytes()).map_err(write_err(&stats_path))?;
    Ok(Labelled { stats, records })
}

/// Writes one scene: Cornell files, the mask, then `scene.json` last.
fn write_scene(out: &Path, prepared: &Prepared, record: &SceneRecord) -> Result<(), LabelError> {
    let id = sample_id(record.index);
    let mask_path = out.join(format!("{id}mask.png"));
    crate::image_io::write_png(&mask_path, &prepared.frame.mask_image()).map_err(|e| {
        LabelError::Write {
            path: mask_path.clone(),
            source: std::io::Error::other(e.to_string()),
        }
    })?;
    let negatives: Vec<Grasp> = record
        .candidates
        .iter()
        .filter(|c| !c.positive(&record.settings))
        .map(|c| c.grasp)
        .collect();
    let json = serde_json::to_string(record).expect("scene record serialises");
    cornell::write_sample(
        out,
        record.index as u32,
        &SampleData {
            rgb: &prepared.frame.rgb,
            depth_m: Some(&prepared.frame.depth_m),
            positives: &record.positives,
            negatives: &negatives,
            scene_json: Some(&json),
        },
    )?;
    Ok(())
}
