//! Training the identification CNN on a Cornell-format dataset (ours from `label`, or Cornell's):
//! positive and negative rectangles become patches, split by scene so that validation objects
//! are never trained on; SGD with momentum, learning rate decayed in stages (§5.3), augmentation,
//! balanced classes, best-validation checkpoint.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor, Var, D};
use candle_nn::Optimizer;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cornell::{Dataset, Split, SplitKind};
use crate::grasp::Grasp;
use crate::model::{Arch, Channels, Model, ModelCard, ModelError, PatchSource, PATCH};
use crate::util::Progress;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Cornell(#[from] crate::cornell::CornellError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{0}")]
    Data(String),
}

impl From<candle_core::Error> for TrainError {
    fn from(e: candle_core::Error) -> Self {
        TrainError::Model(ModelError::Candle(e))
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TrainConfig {
    pub arch: Arch,
    pub channels: Channels,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub momentum: f64,
    pub weight_decay: f64,
    /// The learning rate is multiplied by `decay_factor` every `decay_every` epochs.
    pub decay_every: usize,
    pub decay_factor: f64,
    /// Patches per class per epoch at most (all of the smaller class when it has fewer).
    pub max_per_class: usize,
    /// Validation: this fold of a 5-fold object-wise (scene-wise) split.
    pub val_fold: usize,
    pub augment: bool,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            arch: Arch::Graspingnet,
            channels: Channels::Rgb,
            epochs: 30,
            batch_size: 64,
            learning_rate: 0.01,
            momentum: 0.9,
            weight_decay: 5e-4,
            decay_every: 10,
            decay_factor: 0.1,
            max_per_class: 20_000,
            val_fold: 0,
            augment: true,
            seed: 1,
        }
    }
}

/// One epoch's figures (a row of `curves.csv`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpochStats {
    pub epoch: usize,
    pub learning_rate: f64,
    pub train_loss: f32,
    pub train_accuracy: f32,
    pub val_loss: f32,
    /// Mean of the per-class accuracies (the validation set is not balanced).
    pub val_accuracy: f32,
    pub val_positive_accuracy: f32,
    pub val_negative_accuracy: f32,
    pub seconds: f32,
}

impl EpochStats {
    /// One line for the terminal.
    pub fn line(&self) -> String {
        format!(
            "epoch {:3}  lr {:.0e}  train loss {:.4} acc {:.3}  val loss {:.4} acc {:.3} (+ {:.3}, - {:.3})",
            self.epoch,
            self.learning_rate,
            self.train_loss,
            self.train_accuracy,
            self.val_loss,
            self.val_accuracy,
            self.val_positive_accuracy,
            self.val_negative_accuracy,
        )
    }
}

/// SGD with momentum and weight decay (candle-nn's `SGD` has neither):
/// v ← μ·v + (g + λ·w), w ← w − η·v.
pub struct MomentumSgd {
    vars: Vec<(Var, Tensor)>,
    lr: f64,
    momentum: f64,
    weight_decay: f64,
}

impl Optimizer for MomentumSgd {
    type Config = (f64, f64, f64);

    fn new(
        vars: Vec<Var>,
        (lr, momentum, weight_decay): Self::Config,
    ) -> candle_core::Result<Self> {
        let vars = vars
            .into_iter()
            .map(|v| {
                let z = v.zeros_like()?;
                Ok((v, z))
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(MomentumSgd {
            vars,
            lr,
            momentum,
            weight_decay,
        })
    }

    fn step(&mut self, grads: &candle_core::backprop::GradStore) -> candle_core::Result<()> {
        for (var, velocity) in &mut self.vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                // Detached: tensors derived from a variable record how they were made, and a
                // velocity kept across steps would keep every earlier step's graph alive.
                let w = var.as_tensor().detach();
                let g = (g.detach() + (&w * self.weight_decay)?)?;
                *velocity = ((&*velocity * self.momentum)? + g)?.detach();
                var.set(&(w - (&*velocity * self.lr)?)?)?;
            }
        }
        Ok(())
    }

    fn learning_rate(&self) -> f64 {
        self.lr
    }

    fn set_learning_rate(&mut self, lr: f64) {
        self.lr = lr;
    }
}

impl MomentumSgd {
    pub fn velocities(&self) -> Vec<Tensor> {
        self.vars.iter().map(|(_, v)| v.clone()).collect()
    }

    pub fn set_velocities(&mut self, v: Vec<Tensor>) -> Result<(), TrainError> {
        if v.len() != self.vars.len() {
            return Err(TrainError::Data(format!(
                "the checkpoint holds {} velocities for {} variables",
                v.len(),
                self.vars.len()
            )));
        }
        for ((_, slot), t) in self.vars.iter_mut().zip(v) {
            *slot = t;
        }
        Ok(())
    }
}

/// Where training stood after an epoch: enough to go on exactly as if never stopped. The
/// tensors (weights, running statistics, velocities, the best weights so far) go to
/// `PREFIX.safetensors`, the rest to `PREFIX.json`, written after them.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Checkpoint {
    /// What was being trained: data folder, configuration, split sizes.
    fingerprint: String,
    epochs_done: usize,
    rng_word_pos: u128,
    dropout_word_pos: Vec<u128>,
    pos_order: Vec<u32>,
    neg_order: Vec<u32>,
    best: Option<(f32, usize)>,
    history: Vec<EpochStats>,
}

/// `PREFIX.json`, and the tensors of epoch `epoch`: `PREFIX.epoch-0007.safetensors`. The JSON
/// is written last and names its epoch, so a run killed while saving leaves the previous
/// epoch's pair intact.
fn checkpoint_paths(prefix: &Path, epoch: usize) -> (std::path::PathBuf, std::path::PathBuf) {
    let mut t = prefix.as_os_str().to_owned();
    t.push(format!(".epoch-{epoch:04}.safetensors"));
    let mut j = prefix.as_os_str().to_owned();
    j.push(".json");
    (t.into(), j.into())
}

/// Removes a finished training's checkpoint.
pub fn remove_checkpoint(prefix: &Path) {
    let (_, j) = checkpoint_paths(prefix, 0);
    if let Some(c) = std::fs::read_to_string(&j)
        .ok()
        .and_then(|t| serde_json::from_str::<Checkpoint>(&t).ok())
    {
        let _ = std::fs::remove_file(checkpoint_paths(prefix, c.epochs_done).0);
    }
    let _ = std::fs::remove_file(j);
}

/// A labelled rectangle of one image.
#[derive(Debug, Clone, Copy)]
struct Item {
    image: usize,
    grasp: Grasp,
    positive: bool,
}

/// Patches and labels, loaded once.
pub struct PatchSet {
    sources: Vec<PatchSource>,
    items: Vec<Item>,
    pub images: usize,
    pub positives: usize,
    pub negatives: usize,
}

impl PatchSet {
    fn load(ds: &Dataset, indices: &[usize], channels: Channels) -> Result<PatchSet, TrainError> {
        let mut sources = Vec::with_capacity(indices.len());
        let mut items = Vec::new();
        for (k, &i) in indices.iter().enumerate() {
            let s = &ds.samples[i];
            let rgb = s.load_rgb()?;
            let depth = if channels == Channels::Rgbd {
                s.load_depth()?
            } else {
                None
            };
            // Height above the table needs the camera's height: ours record it; for Cornell's,
            // whose depth is relative to no known camera, the table is read off the border.
            let camera_height = |w: u32, h: u32, d: &[f32]| {
                s.camera_height_m
                    .unwrap_or_else(|| crate::image_io::border_depth(w, h, d))
            };
            let src = PatchSource::new(
                &rgb,
                depth
                    .as_ref()
                    .map(|(w, h, d)| (d.as_slice(), camera_height(*w, *h, d))),
                channels,
            );
            sources.push(src);
            items.extend(s.positives.iter().map(|g| Item {
                image: k,
                grasp: *g,
                positive: true,
            }));
            items.extend(s.negatives.iter().map(|g| Item {
                image: k,
                grasp: *g,
                positive: false,
            }));
        }
        let positives = items.iter().filter(|i| i.positive).count();
        Ok(PatchSet {
            images: sources.len(),
            negatives: items.len() - positives,
            positives,
            sources,
            items,
        })
    }

    /// The patches of `items` (with augmentation drawn from `rng` when given) and their labels.
    fn batch(&self, items: &[Item], rng: Option<&mut ChaCha8Rng>) -> (Vec<f32>, Vec<u32>) {
        let len = self.sources[0].channels.count() * PATCH * PATCH;
        let mut out = vec![0.0f32; items.len() * len];
        let mut rng = rng;
        for (it, o) in items.iter().zip(out.chunks_mut(len)) {
            let mut g = it.grasp;
            let mut flip = false;
            let mut gain = 1.0f32;
            if let Some(r) = rng.as_deref_mut() {
                // Small perturbations keep the label: translation, rotation, scaling; the grasp is
                // symmetric, so a half turn (a flipped patch) is the same grasp.
                g.x += r.random_range(-2.0..2.0);
                g.y += r.random_range(-2.0..2.0);
                g.theta_deg = crate::grasp::wrap_angle_deg(g.theta_deg + r.random_range(-6.0..6.0));
                let s: f32 = r.random_range(0.92..1.08);
                g.w *= s;
                g.h *= r.random_range(0.92..1.08);
                flip = r.random_bool(0.5);
                gain = r.random_range(0.85..1.15);
            }
            self.sources[it.image].patch_into(&g, o);
            if flip {
                for c in o.chunks_mut(PATCH * PATCH) {
                    c.reverse();
                }
            }
            if gain != 1.0 {
                o.iter_mut().for_each(|v| *v *= gain);
            }
        }
        let labels = items.iter().map(|i| i.positive as u32).collect();
        (out, labels)
    }
}

/// Called after every epoch with the figures so far and whether this epoch is the best yet.
pub type OnEpoch<'a> = dyn FnMut(&[EpochStats], bool) -> Result<(), TrainError> + 'a;

/// What training produced.
pub struct Trained {
    /// The best-validation weights.
    pub model: Model,
    pub history: Vec<EpochStats>,
    pub best_epoch: usize,
    pub train_set: (usize, usize, usize),
    pub val_set: (usize, usize, usize),
}

fn evaluate(model: &Model, set: &PatchSet) -> Result<(f32, f32, f32, f32), TrainError> {
    let (mut loss_sum, mut n) = (0.0f64, 0usize);
    let (mut tp, mut np, mut tn, mut nn) = (0usize, 0usize, 0usize, 0usize);
    for chunk in set.items.chunks(256) {
        let (x, y) = set.batch(chunk, None);
        let p = model.probabilities_reference(&x, chunk.len())?;
        for (pi, yi) in p.iter().zip(&y) {
            let q = if *yi == 1 { *pi } else { 1.0 - *pi };
            loss_sum += -(q.max(1e-7) as f64).ln();
            n += 1;
            if *yi == 1 {
                np += 1;
                tp += (*pi >= 0.5) as usize;
            } else {
                nn += 1;
                tn += (*pi < 0.5) as usize;
            }
        }
    }
    let pos = tp as f32 / np.max(1) as f32;
    let neg = tn as f32 / nn.max(1) as f32;
    Ok((
        (loss_sum / n.max(1) as f64) as f32,
        (pos + neg) / 2.0,
        pos,
        neg,
    ))
}

/// Trains on `data_dir`; `on_epoch` sees the figures of every epoch so far (the last is the one
/// just finished; a resumed training's include the epochs before the interruption).
///
/// With `checkpoint`, the state after every epoch is saved under that prefix, and a checkpoint
/// of the same training found there is resumed: the result is bit for bit the uninterrupted
/// one. A checkpoint of another training is an error.
pub fn train(
    data_dir: &Path,
    cfg: &TrainConfig,
    checkpoint: Option<&Path>,
    progress: &dyn Progress,
    on_epoch: &mut OnEpoch,
) -> Result<Trained, TrainError> {
    let ds = Dataset::open(data_dir)?;
    let (val_idx, train_idx) = ds.split(&Split {
        kind: SplitKind::Object,
        folds: 5,
        fold: cfg.val_fold,
    })?;
    if train_idx.is_empty() || val_idx.is_empty() {
        return Err(TrainError::Data(format!(
            "{}: {} images cannot be split into training and validation scenes; label more scenes",
            data_dir.display(),
            ds.samples.len()
        )));
    }
    let train_set = PatchSet::load(&ds, &train_idx, cfg.channels)?;
    let val_set = PatchSet::load(&ds, &val_idx, cfg.channels)?;
    if train_set.positives == 0 || train_set.negatives == 0 {
        return Err(TrainError::Data(format!(
            "{}: training needs both classes; found {} positive and {} negative rectangles",
            data_dir.display(),
            train_set.positives,
            train_set.negatives
        )));
    }
    let mut model = Model::new(cfg.arch, cfg.channels, cfg.seed)?;
    let trainable: Vec<Var> = {
        let data = model.varmap.data().lock().expect("varmap");
        let mut named: Vec<(&String, &Var)> = data
            .iter()
            .filter(|(k, _)| !k.contains("running_"))
            .collect();
        named.sort_by(|a, b| a.0.cmp(b.0));
        named.into_iter().map(|(_, v)| v.clone()).collect()
    };
    let mut opt = MomentumSgd::new(
        trainable,
        (cfg.learning_rate, cfg.momentum, cfg.weight_decay),
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let (pos, neg): (Vec<Item>, Vec<Item>) = train_set.items.iter().partition(|i| i.positive);
    // Orders as indices, so that a checkpoint can hold them (a shuffle depends on the length
    // only: the same draws as shuffling the items themselves).
    let mut pos_order: Vec<u32> = (0..pos.len() as u32).collect();
    let mut neg_order: Vec<u32> = (0..neg.len() as u32).collect();
    let per_class = pos.len().min(neg.len()).min(cfg.max_per_class);
    let batches_per_epoch = (2 * per_class).div_ceil(cfg.batch_size);
    progress.set_length((cfg.epochs * batches_per_epoch) as u64);
    let mut history = Vec::new();
    let mut best: Option<(f32, usize, Snapshot)> = None;
    let fingerprint = crate::util::sha256_hex(
        format!(
            "{}|{:?}|{:?}|{:?}",
            data_dir.display(),
            serde_json::to_string(cfg).expect("config serialises"),
            (train_set.images, train_set.positives, train_set.negatives),
            (val_set.images, val_set.positives, val_set.negatives)
        )
        .as_bytes(),
    );
    let mut first_epoch = 1;
    if let Some(prefix) = checkpoint {
        if let Some(c) = load_checkpoint(prefix, &fingerprint, &model, &mut opt)? {
            rng.set_word_pos(c.rng_word_pos);
            for (d, w) in model.net.dropouts().iter().zip(&c.dropout_word_pos) {
                d.set_word_pos(*w);
            }
            pos_order = c.pos_order;
            neg_order = c.neg_order;
            best = c.best.map(|(a, e)| (a, e, c.best_weights.clone()));
            history = c.state.history;
            first_epoch = c.state.epochs_done + 1;
            progress.inc(((first_epoch - 1) * batches_per_epoch) as u64);
        }
    }
    for epoch in first_epoch..=cfg.epochs {
        let started = Instant::now();
        let lr = cfg.learning_rate
            * cfg
                .decay_factor
                .powi(((epoch - 1) / cfg.decay_every.max(1)) as i32);
        opt.set_learning_rate(lr);
        pos_order.shuffle(&mut rng);
        neg_order.shuffle(&mut rng);
        let mut items: Vec<Item> = pos_order[..per_class]
            .iter()
            .map(|&i| pos[i as usize])
            .chain(neg_order[..per_class].iter().map(|&i| neg[i as usize]))
            .collect();
        items.shuffle(&mut rng);
        let (mut loss_sum, mut correct, mut seen) = (0.0f64, 0usize, 0usize);
        for chunk in items.chunks(cfg.batch_size) {
            if chunk.len() < 2 {
                // BatchNorm divides by zero on a batch of one at the 1×1 layers.
                continue;
            }
            let (x, y) = train_set.batch(chunk, cfg.augment.then_some(&mut rng));
            let xt = Tensor::from_vec(
                x,
                (chunk.len(), cfg.channels.count(), PATCH, PATCH),
                &Device::Cpu,
            )?;
            let yt = Tensor::from_vec(y.clone(), chunk.len(), &Device::Cpu)?;
            let logits = model.net.forward_t(&xt, true)?;
            let loss = candle_nn::loss::cross_entropy(&logits, &yt)?;
            opt.backward_step(&loss)?;
            let pred: Vec<u32> = logits.argmax(D::Minus1)?.to_vec1()?;
            correct += pred.iter().zip(&y).filter(|(a, b)| a == b).count();
            seen += chunk.len();
            loss_sum += loss.to_scalar::<f32>()? as f64 * chunk.len() as f64;
            progress.inc(1);
        }
        let (val_loss, val_acc, vpos, vneg) = evaluate(&model, &val_set)?;
        let stats = EpochStats {
            epoch,
            learning_rate: lr,
            train_loss: (loss_sum / seen.max(1) as f64) as f32,
            train_accuracy: correct as f32 / seen.max(1) as f32,
            val_loss,
            val_accuracy: val_acc,
            val_positive_accuracy: vpos,
            val_negative_accuracy: vneg,
            seconds: started.elapsed().as_secs_f32(),
        };
        let improved = best.as_ref().is_none_or(|(a, _, _)| val_acc > *a);
        if improved {
            let snapshot = snapshot(&model);
            best = Some((val_acc, epoch, snapshot));
        }
        history.push(stats.clone());
        if let Some(prefix) = checkpoint {
            let state = Checkpoint {
                fingerprint: fingerprint.clone(),
                epochs_done: epoch,
                rng_word_pos: rng.get_word_pos(),
                dropout_word_pos: model.net.dropouts().iter().map(|d| d.word_pos()).collect(),
                pos_order: pos_order.clone(),
                neg_order: neg_order.clone(),
                best: best.as_ref().map(|(a, e, _)| (*a, *e)),
                history: history.clone(),
            };
            save_checkpoint(prefix, &state, &model, &opt, best.as_ref().map(|b| &b.2))?;
        }
        on_epoch(&history, improved)?;
    }
    let (_, best_epoch, weights) = best.expect("at least one epoch");
    restore(&model, &weights)?;
    model.freeze()?;
    Ok(Trained {
        model,
        history,
        best_epoch,
        train_set: (train_set.images, train_set.positives, train_set.negatives),
        val_set: (val_set.images, val_set.positives, val_set.negatives),
    })
}

/// Every variable's values, by name.
type Snapshot = Vec<(String, Tensor)>;

struct Loaded {
    state: Checkpoint,
    rng_word_pos: u128,
    dropout_word_pos: Vec<u128>,
    pos_order: Vec<u32>,
    neg_order: Vec<u32>,
    best: Option<(f32, usize)>,
    best_weights: Snapshot,
}

fn save_checkpoint(
    prefix: &Path,
    state: &Checkpoint,
    model: &Model,
    opt: &MomentumSgd,
    best: Option<&Snapshot>,
) -> Result<(), TrainError> {
    let (tensors, json) = checkpoint_paths(prefix, state.epochs_done);
    let mut all: std::collections::HashMap<String, Tensor> = snapshot(model)
        .into_iter()
        .map(|(k, t)| (format!("var.{k}"), t))
        .collect();
    for (i, v) in opt.velocities().into_iter().enumerate() {
        all.insert(format!("velocity.{i:05}"), v);
    }
    for (k, t) in best.into_iter().flatten() {
        all.insert(format!("best.{k}"), t.clone());
    }
    all.insert(
        "epochs_done".into(),
        Tensor::new(&[state.epochs_done as u32], &Device::Cpu)?,
    );
    let mut tmp = tensors.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = std::path::PathBuf::from(tmp);
    let write_err =
        |p: &Path, e: String| TrainError::Data(format!("cannot write {}: {e}", p.display()));
    candle_core::safetensors::save(&all, &tmp).map_err(|e| write_err(&tmp, e.to_string()))?;
    std::fs::rename(&tmp, &tensors).map_err(|e| write_err(&tensors, e.to_string()))?;
    let text = serde_json::to_string(state).expect("checkpoint serialises");
    crate::util::write_atomic(&json, text.as_bytes())
        .map_err(|e| write_err(&json, e.to_string()))?;
    if state.epochs_done > 1 {
        let _ = std::fs::remove_file(checkpoint_paths(prefix, state.epochs_done - 1).0);
    }
    Ok(())
}

fn load_checkpoint(
    prefix: &Path,
    fingerprint: &str,
    model: &Model,
    opt: &mut MomentumSgd,
) -> Result<Option<Loaded>, TrainError> {
    let (_, json) = checkpoint_paths(prefix, 0);
    let Ok(text) = std::fs::read_to_string(&json) else {
        return Ok(None);
    };
    let bad = |m: String| {
        TrainError::Data(format!(
            "{}: {m}; delete it (and its .epoch-*.safetensors) to start afresh",
            json.display(),
        ))
    };
    let state: Checkpoint =
        serde_json::from_str(&text).map_err(|e| bad(format!("not a training checkpoint ({e})")))?;
    let tensors = checkpoint_paths(prefix, state.epochs_done).0;
    if state.fingerprint != fingerprint {
        return Err(bad(
            "a checkpoint of another training (other data or settings)".into(),
        ));
    }
    let all = candle_core::safetensors::load(&tensors, &Device::Cpu)
        .map_err(|e| bad(format!("its tensors do not load ({e})")))?;
    let done = all
        .get("epochs_done")
        .and_then(|t| t.to_vec1::<u32>().ok())
        .and_then(|v| v.first().copied());
    if done != Some(state.epochs_done as u32) {
        return Err(bad("its tensors belong to another epoch".into()));
    }
    let mut vars: Snapshot = Vec::new();
    let mut best_weights: Snapshot = Vec::new();
    let mut velocities: Vec<(String, Tensor)> = Vec::new();
    for (k, t) in all {
        if let Some(n) = k.strip_prefix("var.") {
            vars.push((n.to_string(), t));
        } else if let Some(n) = k.strip_prefix("best.") {
            best_weights.push((n.to_string(), t));
        } else if k.starts_with("velocity.") {
            velocities.push((k, t));
        }
    }
    velocities.sort_by(|a, b| a.0.cmp(&b.0));
    restore(model, &vars)?;
    opt.set_velocities(velocities.into_iter().map(|(_, t)| t).collect())?;
    Ok(Some(Loaded {
        rng_word_pos: state.rng_word_pos,
        dropout_word_pos: state.dropout_word_pos.clone(),
        pos_order: state.pos_order.clone(),
        neg_order: state.neg_order.clone(),
        best: state.best,
        best_weights,
        state,
    }))
}

fn snapshot(model: &Model) -> Snapshot {
    let data = model.varmap.data().lock().expect("varmap");
    data.iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().copy().expect("copy")))
        .collect()
}

fn restore(model: &Model, weights: &[(String, Tensor)]) -> Result<(), TrainError> {
    let data = model.varmap.data().lock().expect("varmap");
    for (k, t) in weights {
        if let Some(v) = data.get(k) {
            v.set(t)?;
        }
    }
    Ok(())
}

/// `curves.csv` text.
pub fn curves_csv(history: &[EpochStats]) -> String {
    let mut s = String::from(
        "epoch,learning_rate,train_loss,train_accuracy,val_loss,val_accuracy,val_positive_accuracy,val_negative_accuracy,seconds\n",
    );
    for e in history {
        s += &format!(
            "{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.2}\n",
            e.epoch,
            e.learning_rate,
            e.train_loss,
            e.train_accuracy,
            e.val_loss,
            e.val_accuracy,
            e.val_positive_accuracy,
            e.val_negative_accuracy,
            e.seconds
        );
    }
    s
}

/// The paper's Fig. 7: accuracy and loss per epoch.
pub fn curves_png(history: &[EpochStats], title: &str) -> image::RgbImage {
    use crate::draw::{line_chart, Series, BLUE, GREEN, RED, YELLOW};
    let pts = |f: fn(&EpochStats) -> f32| history.iter().map(|e| (e.epoch as f32, f(e))).collect();
    line_chart(
        title,
        "epoch",
        "accuracy / loss",
        &[
            Series {
                name: "train accuracy".into(),
                color: BLUE,
                points: pts(|e| e.train_accuracy),
            },
            Series {
                name: "val accuracy".into(),
                color: GREEN,
                points: pts(|e| e.val_accuracy),
            },
            Series {
                name: "train loss".into(),
                color: YELLOW,
                points: pts(|e| e.train_loss),
            },
            Series {
                name: "val loss".into(),
                color: RED,
                points: pts(|e| e.val_loss),
            },
        ],
    )
}

/// What [`train_to_file`] wrote.
pub struct Written {
    pub best_epoch: usize,
    pub epochs: usize,
    pub val_accuracy: f32,
    pub train_accuracy: f32,
    pub weights: PathBuf,
    pub curves_csv: PathBuf,
    pub curves_png: PathBuf,
}

/// `graspsim train`: trains on `data_dir` and writes the weights to `out` (a `.safetensors`
/// path) with its card (`NAME.json`), the curves (`NAME.curves.csv`, rewritten every epoch so a
/// long run can be watched, and `NAME.curves.png`). Every epoch's state is kept beside the output
/// (`NAME.checkpoint`); a stopped training resumes from it and the checkpoint is removed at the
/// end. Runs on the current rayon pool.
pub fn train_to_file(
    data_dir: &Path,
    out: &Path,
    cfg: &TrainConfig,
    progress: &dyn Progress,
) -> Result<Written, TrainError> {
    if cfg.epochs == 0 || cfg.batch_size < 2 {
        return Err(TrainError::Data(
            "--epochs must be at least 1 and --batch-size at least 2".into(),
        ));
    }
    if out.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        return Err(TrainError::Data(format!(
            "--out must name a .safetensors file, got {}",
            out.display()
        )));
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| TrainError::Data(format!("cannot create {}: {e}", dir.display())))?;
    }
    let stem = out.with_extension("");
    let csv_path = stem.with_extension("curves.csv");
    let checkpoint = stem.with_extension("checkpoint");
    let mut first = true;
    let trained = train(
        data_dir,
        cfg,
        Some(&checkpoint),
        progress,
        &mut |history, best| {
            let Some(e) = history.last() else {
                return Ok(());
            };
            if first && history.len() > 1 {
                progress.say(format!(
                    "resumed after epoch {} from {}.json",
                    history.len() - 1,
                    checkpoint.display()
                ));
            }
            first = false;
            let mark = if best { "  best" } else { "" };
            progress.say(format!("{}{mark}", e.line()));
            crate::util::write_atomic(&csv_path, curves_csv(history).as_bytes())
                .map_err(|e| TrainError::Data(format!("cannot write {}: {e}", csv_path.display())))
        },
    )?;
    let best = &trained.history[trained.best_epoch - 1];
    let (reference, fast) = trained.model.throughput();
    let info = serde_json::json!({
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
        "date": crate::util::now_rfc3339(),
        "git_commit": crate::util::git_commit(),
        "graspsim_version": crate::VERSION,
    });
    let card = ModelCard {
        arch: cfg.arch,
        channels: cfg.channels,
        parameters: trained.model.parameter_count(),
        training: match info {
            serde_json::Value::Object(m) => m,
            _ => Default::default(),
        },
    };
    trained.model.save(out, &card)?;
    remove_checkpoint(&checkpoint);
    let png = stem.with_extension("curves.png");
    crate::image_io::write_png(&png, &curves_png(&trained.history, cfg.arch.name()))
        .map_err(|e| TrainError::Data(e.to_string()))?;
    Ok(Written {
        best_epoch: trained.best_epoch,
        epochs: cfg.epochs,
        val_accuracy: best.val_accuracy,
        train_accuracy: best.train_accuracy,
        weights: out.to_path_buf(),
        curves_csv: csv_path,
        curves_png: png,
    })
}
