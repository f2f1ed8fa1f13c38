//! Stage 3's first half (§3 and §5.2–5.3 of the paper): the patch a grasp rectangle cuts from the
//! image, and the small CNNs that score it.

pub mod fast;
pub mod net;
pub mod patch;

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

pub use fast::FastNet;
pub use net::{Arch, Net};
pub use patch::{Channels, PatchSource, PATCH};

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error("network: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("network input: {0}")]
    Input(String),
}

/// What is known about a weights file, stored beside it as `NAME.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ModelCard {
    pub arch: Arch,
    pub channels: Channels,
    pub parameters: usize,
    /// Everything else the trainer records (data, epochs, accuracies, date, commit).
    #[serde(flatten)]
    pub training: serde_json::Map<String, serde_json::Value>,
}

/// A network with its weights.
pub struct Model {
    pub arch: Arch,
    pub channels: Channels,
    pub varmap: VarMap,
    pub net: Net,
    /// Inference path for the final GraspingNet (built by [`Model::freeze`]).
    pub fast: Option<FastNet>,
}

/// A model read from its file, with the file's SHA-256 (runs record which weights they used).
#[derive(Clone)]
pub struct LoadedModel {
    pub path: PathBuf,
    pub sha256: String,
    pub model: std::sync::Arc<Model>,
}

impl LoadedModel {
    pub fn read(path: &Path) -> Result<LoadedModel, ModelError> {
        let model = std::sync::Arc::new(Model::load(path)?);
        let bytes = std::fs::read(path).map_err(|e| ModelError::File {
            path: path.into(),
            message: format!("cannot read the model: {e}"),
        })?;
        Ok(LoadedModel {
            path: path.into(),
            sha256: crate::util::sha256_hex(&bytes),
            model,
        })
    }
}

/// The card path of a weights path: `models/x.safetensors` → `models/x.json`.
pub fn card_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

impl Model {
    /// A fresh network with seeded He-normal weights (candle's own initialisers draw from an
    /// unseeded generator).
    pub fn new(arch: Arch, channels: Channels, seed: u64) -> Result<Model, ModelError> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let net = Net::new(arch, channels.count(), vb, seed)?;
        let mut names: Vec<(String, candle_core::Var)> = varmap
            .data()
            .lock()
            .expect("varmap")
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        names.sort_by(|a, b| a.0.cmp(&b.0));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (name, var) in names {
            let shape = var.shape().clone();
            let n = shape.elem_count();
            let values: Vec<f32> = if name.ends_with("running_var")
                || (name.contains(".bn.") && name.ends_with("weight"))
            {
                vec![1.0; n]
            } else if name.ends_with("weight") && shape.rank() >= 2 {
                let fan_in: usize = shape.dims()[1..].iter().product();
                let std = (2.0 / fan_in as f32).sqrt();
                (0..n)
                    .map(|_| {
                        let z: f32 = StandardNormal.sample(&mut rng);
                        z * std
                    })
                    .collect()
            } else {
                vec![0.0; n]
            };
            var.set(&Tensor::from_vec(values, shape, &Device::Cpu)?)?;
        }
        Ok(Model {
            arch,
            channels,
            varmap,
            net,
            fast: None,
        })
    }

    /// Loads `weights` (safetensors) with the architecture its card names.
    pub fn load(weights: &Path) -> Result<Model, ModelError> {
        let card = Self::read_card(weights)?;
        let mut m = Model::new(card.arch, card.channels, 0)?;
        let file_err = |message: String| ModelError::File {
            path: weights.to_path_buf(),
            message,
        };
        if !weights.is_file() {
            return Err(file_err("no such weights file".into()));
        }
        m.varmap.load(weights).map_err(|e| {
            file_err(format!(
                "not weights of a {} network: {e}",
                card.arch.name()
            ))
        })?;
        m.freeze()?;
        Ok(m)
    }

    pub fn read_card(weights: &Path) -> Result<ModelCard, ModelError> {
        let path = card_path(weights);
        let text = std::fs::read_to_string(&path).map_err(|e| ModelError::File {
            path: path.clone(),
            message: format!(
                "cannot read the model card ({e}); it names the architecture of {}",
                weights.display()
            ),
        })?;
        serde_json::from_str(&text).map_err(|e| ModelError::File {
            path,
            message: format!("malformed model card: {e}"),
        })
    }

    /// Builds the inference fast path from the current weights; call after training changes them.
    pub fn freeze(&mut self) -> Result<(), ModelError> {
        self.fast = FastNet::from_net(&self.net, self.channels.count())?;
        Ok(())
    }

    pub fn parameter_count(&self) -> usize {
        self.varmap
            .data()
            .lock()
            .expect("varmap")
            .iter()
            .filter(|(k, _)| !k.contains("running_"))
            .map(|(_, v)| v.elem_count())
            .sum()
    }

    /// Writes the weights and the card, each whole or not at all.
    pub fn save(&self, weights: &Path, card: &ModelCard) -> Result<(), ModelError> {
        let err = |path: &Path, message: String| ModelError::File {
            path: path.to_path_buf(),
            message,
        };
        let tmp = weights.with_extension("safetensors.partial");
        self.varmap
            .save(&tmp)
            .map_err(|e| err(&tmp, format!("cannot write: {e}")))?;
        std::fs::rename(&tmp, weights).map_err(|e| err(weights, format!("cannot write: {e}")))?;
        let json = serde_json::to_string_pretty(card).expect("card serialises");
        let cp = card_path(weights);
        crate::util::write_atomic(&cp, json.as_bytes())
            .map_err(|e| err(&cp, format!("cannot write: {e}")))
    }

    /// Reference path: probabilities through candle, in evaluation mode.
    pub fn probabilities_reference(
        &self,
        patches: &[f32],
        n: usize,
    ) -> Result<Vec<f32>, ModelError> {
        if n == 0 {
            return Ok(Vec::new());
        }
        let x = Tensor::from_slice(
            patches,
            (n, self.channels.count(), PATCH, PATCH),
            &Device::Cpu,
        )?;
        Ok(self.net.probabilities(&x)?)
    }

    /// Probability of "graspable" for `n` patches (N × C × 24 × 24): the fast path where there is
    /// one, else the reference.
    /// Patches per second at batch 256 through the reference path, and through the fast path
    /// where the architecture has one, measured on 4,096 patches (for the model card).
    pub fn throughput(&self) -> (f32, Option<f32>) {
        let per = self.channels.count() * PATCH * PATCH;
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
            let _ = self.probabilities_reference(&x, 256);
        });
        let fast = self.fast.as_ref().map(|f| {
            time(&|| {
                let _ = f.probabilities(&x, 256);
            })
        });
        (reference, fast)
    }

    pub fn probabilities(&self, patches: &[f32], n: usize) -> Result<Vec<f32>, ModelError> {
        let per = self.channels.count() * PATCH * PATCH;
        if patches.len() != n * per {
            return Err(ModelError::Input(format!(
                "{} values for {n} patches of {per}",
                patches.len()
            )));
        }
        match &self.fast {
            // Large batches are split over the current rayon pool, 64 patches a task.
            Some(f) if n >= 128 => {
                use rayon::prelude::*;
                let per = self.channels.count() * PATCH * PATCH;
                Ok(patches[..n * per]
                    .par_chunks(64 * per)
                    .flat_map_iter(|c| f.probabilities(c, c.len() / per))
                    .collect())
            }
            Some(f) => Ok(f.probabilities(patches, n)),
            None => self.probabilities_reference(patches, n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_patches(n: usize, c: usize, seed: u64) -> Vec<f32> {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * c * PATCH * PATCH)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect()
    }

    #[test]
    fn every_arch_maps_patches_to_two_logits() {
        for arch in [Arch::AlexnetS, Arch::GraspingnetV1, Arch::Graspingnet] {
            for ch in [Channels::Rgb, Channels::Rgbd, Channels::RgbContext] {
                let m = Model::new(arch, ch, 1).unwrap();
                let x = Tensor::from_vec(
                    random_patches(3, ch.count(), 2),
                    (3, ch.count(), PATCH, PATCH),
                    &Device::Cpu,
                )
                .unwrap();
                for train in [false, true] {
                    let y = m.net.forward_t(&x, train).unwrap();
                    assert_eq!(y.dims(), &[3, 2], "{arch:?} {ch:?}");
                }
            }
        }
        // The final GraspingNet's size as documented (docs/detector.md: ~644k parameters).
        let n = Model::new(Arch::Graspingnet, Channels::Rgb, 1)
            .unwrap()
            .parameter_count();
        assert!((640_000..650_000).contains(&n), "{n}");
    }

    #[test]
    fn the_final_net_has_the_documented_feature_map_sizes() {
        let m = Model::new(Arch::Graspingnet, Channels::Rgb, 1).unwrap();
        let Net::Graspingnet { convs, .. } = &m.net else {
            panic!()
        };
        let mut x = Tensor::zeros((1, 3, PATCH, PATCH), DType::F32, &Device::Cpu).unwrap();
        let mut sides = Vec::new();
        for c in convs {
            x = candle_core::Module::forward(&c.conv, &x).unwrap();
            sides.push(x.dims()[2]);
        }
        assert_eq!(sides, vec![22, 11, 6, 3, 2, 1, 1, 1]);
    }

    #[test]
    fn batch_norm_uses_batch_statistics_in_training_and_running_ones_in_evaluation() {
        let m = Model::new(Arch::Graspingnet, Channels::Rgb, 3).unwrap();
        let Net::Graspingnet { convs, .. } = &m.net else {
            panic!()
        };
        let bn = &convs[0].bn;
        // Inputs far from the running statistics (mean 0, var 1): a constant offset of 5.
        let x = (Tensor::randn(0f32, 1.0, (8, 32, 4, 4), &Device::Cpu).unwrap() + 5.0).unwrap();
        let before = bn
            .running_mean()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let train = candle_core::ModuleT::forward_t(bn, &x, true).unwrap();
        // Batch statistics: the output is centred.
        let mean: f32 = train.mean_all().unwrap().to_scalar().unwrap();
        assert!(mean.abs() < 1e-3, "{mean}");
        let after = bn
            .running_mean()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(
            after.iter().zip(&before).all(|(a, b)| a > b),
            "running mean moved"
        );
        // Running statistics (now mean ~0.5): the output keeps most of the offset.
        let eval = candle_core::ModuleT::forward_t(bn, &x, false).unwrap();
        let mean: f32 = eval.mean_all().unwrap().to_scalar().unwrap();
        assert!(mean > 3.0, "{mean}");
    }

    #[test]
    fn the_fast_path_takes_six_channel_context_patches() {
        let mut m = Model::new(Arch::Graspingnet, Channels::RgbContext, 5).unwrap();
        m.freeze().unwrap();
        assert!(m.fast.is_some());
        let n = 8;
        let p = random_patches(n, 6, 3);
        let a = m.probabilities_reference(&p, n).unwrap();
        let b = m.probabilities(&p, n).unwrap();
        for (r, f) in a.iter().zip(&b) {
            assert!((r - f).abs() < 1e-5, "{r} vs {f}");
        }
    }

    #[test]
    fn save_then_load_gives_identical_outputs_and_the_fast_path_equals_the_reference() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        let mut m = Model::new(Arch::Graspingnet, Channels::Rgb, 7).unwrap();
        // Non-trivial BatchNorm statistics, as training leaves them.
        let Net::Graspingnet { convs, .. } = &m.net else {
            panic!()
        };
        let x = Tensor::from_vec(
            random_patches(16, 3, 9),
            (16, 3, PATCH, PATCH),
            &Device::Cpu,
        )
        .unwrap();
        for _ in 0..3 {
            m.net.forward_t(&x, true).unwrap();
        }
        assert!(
            convs[3]
                .bn
                .running_var()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap()
                != 64.0
        );
        // Non-trivial BatchNorm scale and shift (γ = 1, β = 0 at initialisation would let a fast
        // path that forgot to fold them in pass).
        let mut touched = 0;
        for (name, var) in m.varmap.data().lock().unwrap().iter() {
            let shape = var.shape().clone();
            if name.ends_with("bn.weight") {
                var.set(&(Tensor::rand(0.5f32, 1.5, shape, &Device::Cpu).unwrap()))
                    .unwrap();
                touched += 1;
            } else if name.ends_with("bn.bias") {
                var.set(&(Tensor::rand(-0.3f32, 0.3, shape, &Device::Cpu).unwrap()))
                    .unwrap();
                touched += 1;
            }
        }
        assert!(touched >= 2, "BatchNorm scale and shift found by name");
        m.freeze().unwrap();
        let card = ModelCard {
            arch: m.arch,
            channels: m.channels,
            parameters: m.parameter_count(),
            training: Default::default(),
        };
        m.save(&path, &card).unwrap();
        let loaded = Model::load(&path).unwrap();
        // 160 patches: the parallel branch of the fast path (batches of 128 and more) too.
        let n = 160;
        let p = random_patches(n, 3, 11);
        let a = m.probabilities_reference(&p, n).unwrap();
        let b = loaded.probabilities_reference(&p, n).unwrap();
        assert_eq!(a, b);
        let fast = loaded.probabilities(&p, n).unwrap();
        assert_eq!(fast.len(), n);
        let serial = loaded
            .fast
            .as_ref()
            .unwrap()
            .probabilities(&p[..40 * 3 * PATCH * PATCH], 40);
        for (r, f) in a.iter().zip(&serial) {
            assert!((r - f).abs() < 1e-5, "serial: {r} vs {f}");
        }
        assert!(loaded.fast.is_some());
        for (r, f) in a.iter().zip(&fast) {
            assert!((r - f).abs() < 1e-5, "{r} vs {f}");
        }
        assert!(
            a.iter().any(|v| (v - a[0]).abs() > 1e-4),
            "outputs vary with input"
        );
    }
}
