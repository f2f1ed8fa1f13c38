//! The three identification networks of the paper's §3, in candle. Each takes N × C × 24 × 24
//! patches and gives N × 2 logits (class 1 = graspable).

use candle_core::{DType, Module, ModuleT, Result, Tensor, D};
use candle_nn::{batch_norm, conv2d, linear, BatchNorm, Conv2d, Conv2dConfig, Linear, VarBuilder};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

/// Which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arch {
    /// Simplified AlexNet: 3 conv + 3 max-pool + 2 fully connected.
    AlexnetS,
    /// First GraspingNet: conv 3/5/7 (32/64/128), BatchNorm before ReLU, no pooling, 2 FC.
    GraspingnetV1,
    /// Final GraspingNet: 8 conv-BN-ReLU, global average pooling, 1×1 expand and reduce.
    Graspingnet,
}

impl std::str::FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Arch, String> {
        Arch::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                format!("unknown network {s:?}: use alexnet-s, graspingnet-v1 or graspingnet")
            })
    }
}

impl Arch {
    pub const ALL: [Arch; 3] = [Arch::AlexnetS, Arch::GraspingnetV1, Arch::Graspingnet];

    pub fn name(self) -> &'static str {
        match self {
            Arch::AlexnetS => "alexnet-s",
            Arch::GraspingnetV1 => "graspingnet-v1",
            Arch::Graspingnet => "graspingnet",
        }
    }
}

/// Dropout with its own seeded generator: candle's draws from the thread's unseeded RNG, which
/// would make training irreproducible.
pub struct Dropout {
    p: f32,
    rng: Mutex<ChaCha8Rng>,
}

impl Dropout {
    pub fn new(p: f32, seed: u64) -> Dropout {
        use rand::SeedableRng;
        Dropout {
            p,
            rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
        }
    }

    /// Where its generator stands (to resume training exactly).
    pub fn word_pos(&self) -> u128 {
        self.rng.lock().expect("dropout rng").get_word_pos()
    }

    pub fn set_word_pos(&self, pos: u128) {
        self.rng.lock().expect("dropout rng").set_word_pos(pos)
    }

    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        if !train || self.p == 0.0 {
            return Ok(x.clone());
        }
        let n = x.elem_count();
        let keep = 1.0 / (1.0 - self.p);
        let mut rng = self.rng.lock().expect("dropout rng");
        let mask: Vec<f32> = (0..n)
            .map(|_| {
                if rng.random::<f32>() < self.p {
                    0.0
                } else {
                    keep
                }
            })
            .collect();
        x * Tensor::from_vec(mask, x.shape(), x.device())?
    }
}

/// conv → BatchNorm → ReLU.
pub struct ConvBn {
    pub conv: Conv2d,
    pub bn: BatchNorm,
}

impl ConvBn {
    fn new(
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        pad: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let cfg = Conv2dConfig {
            padding: pad,
            stride,
            ..Default::default()
        };
        Ok(ConvBn {
            conv: conv2d(cin, cout, k, cfg, vb.pp("conv"))?,
            bn: batch_norm(cout, 1e-5, vb.pp("bn"))?,
        })
    }

    fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        self.bn.forward_t(&self.conv.forward(x)?, train)?.relu()
    }
}

#[allow(clippy::large_enum_variant)] // one per model, never moved in bulk
pub enum Net {
    AlexnetS {
        convs: Vec<Conv2d>,
        fc1: Linear,
        drop: Dropout,
        fc2: Linear,
    },
    GraspingnetV1 {
        convs: Vec<ConvBn>,
        fc1: Linear,
        drop: Dropout,
        fc2: Linear,
    },
    Graspingnet {
        convs: Vec<ConvBn>,
        drop1: Dropout,
        expand: Conv2d,
        drop2: Dropout,
        reduce: Conv2d,
    },
}

/// Layer widths of the final GraspingNet: (out channels, stride). conv1 is 3×3 valid; the rest
/// 3×3 with padding 1, so with 24×24 input the maps are
/// 22² → 11² → 6² → 3² → 2² → 1² → 1² → 1² (conv7 and conv8 see a 1×1 map: only their centre taps
/// touch data, the rest meets the zero padding).
pub const GRASPINGNET_LAYERS: [(usize, usize); 8] = [
    (32, 1),
    (64, 2),
    (64, 2),
    (64, 2),
    (128, 2),
    (128, 2),
    (128, 2),
    (128, 2),
];
/// Channels of the 1×1 expand layer.
pub const GRASPINGNET_EXPAND: usize = 256;

impl Net {
    /// The dropout layers, input side first.
    pub fn dropouts(&self) -> Vec<&Dropout> {
        match self {
            Net::AlexnetS { drop, .. } | Net::GraspingnetV1 { drop, .. } => vec![drop],
            Net::Graspingnet { drop1, drop2, .. } => vec![drop1, drop2],
        }
    }

    pub fn new(arch: Arch, channels: usize, vb: VarBuilder, seed: u64) -> Result<Net> {
        let p = crate::model::PATCH;
        Ok(match arch {
            Arch::AlexnetS => {
                let widths = [(channels, 32), (32, 64), (64, 128)];
                let mut convs = Vec::new();
                for (i, (cin, cout)) in widths.iter().enumerate() {
                    let cfg = Conv2dConfig {
                        padding: 1,
                        ..Default::default()
                    };
                    convs.push(conv2d(
                        *cin,
                        *cout,
                        3,
                        cfg,
                        vb.pp(format!("conv{}", i + 1)),
                    )?);
                }
                // 24 → 12 → 6 → 3 after the three pools.
                Net::AlexnetS {
                    convs,
                    fc1: linear(128 * 3 * 3, 256, vb.pp("fc1"))?,
                    drop: Dropout::new(0.5, seed),
                    fc2: linear(256, 2, vb.pp("fc2"))?,
                }
            }
            Arch::GraspingnetV1 => {
                let layers = [(channels, 32, 3), (32, 64, 5), (64, 128, 7)];
                let mut convs = Vec::new();
                for (i, (cin, cout, k)) in layers.iter().enumerate() {
                    convs.push(ConvBn::new(
                        *cin,
                        *cout,
                        *k,
                        1,
                        0,
                        vb.pp(format!("conv{}", i + 1)),
                    )?);
                }
                // Valid convolutions: 24 → 22 → 18 → 12.
                let side = p - 2 - 4 - 6;
                Net::GraspingnetV1 {
                    convs,
                    fc1: linear(128 * side * side, 128, vb.pp("fc1"))?,
                    drop: Dropout::new(0.5, seed),
                    fc2: linear(128, 2, vb.pp("fc2"))?,
                }
            }
            Arch::Graspingnet => {
                let mut convs = Vec::new();
                let mut cin = channels;
                for (i, &(cout, stride)) in GRASPINGNET_LAYERS.iter().enumerate() {
                    let pad = if i == 0 { 0 } else { 1 };
                    convs.push(ConvBn::new(
                        cin,
                        cout,
                        3,
                        stride,
                        pad,
                        vb.pp(format!("conv{}", i + 1)),
                    )?);
                    cin = cout;
                }
                let one = Conv2dConfig::default();
                Net::Graspingnet {
                    convs,
                    drop1: Dropout::new(0.2, seed),
                    expand: conv2d(cin, GRASPINGNET_EXPAND, 1, one, vb.pp("expand"))?,
                    drop2: Dropout::new(0.2, seed ^ 0x5eed),
                    reduce: conv2d(GRASPINGNET_EXPAND, 2, 1, one, vb.pp("reduce"))?,
                }
            }
        })
    }

    /// Logits, N × 2. `train` switches BatchNorm to batch statistics and turns dropout on.
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        match self {
            Net::AlexnetS {
                convs,
                fc1,
                drop,
                fc2,
            } => {
                let mut x = x.clone();
                for c in convs {
                    x = c.forward(&x)?.relu()?.max_pool2d(2)?;
                }
                let x = fc1.forward(&x.flatten_from(1)?)?.relu()?;
                fc2.forward(&drop.forward_t(&x, train)?)
            }
            Net::GraspingnetV1 {
                convs,
                fc1,
                drop,
                fc2,
            } => {
                let mut x = x.clone();
                for c in convs {
                    x = c.forward_t(&x, train)?;
                }
                let x = fc1.forward(&x.flatten_from(1)?)?.relu()?;
                fc2.forward(&drop.forward_t(&x, train)?)
            }
            Net::Graspingnet {
                convs,
                drop1,
                expand,
                drop2,
                reduce,
            } => {
                let mut x = x.clone();
                for c in convs {
                    x = c.forward_t(&x, train)?;
                }
                // Global average pooling keeps N × C × 1 × 1 for the 1×1 convolutions.
                let x = x.mean_keepdim(D::Minus1)?.mean_keepdim(D::Minus2)?;
                let x = expand.forward(&drop1.forward_t(&x, train)?)?.relu()?;
                let x = reduce.forward(&drop2.forward_t(&x, train)?)?;
                x.flatten_from(1)
            }
        }
    }

    /// Probability of "graspable" per patch.
    pub fn probabilities(&self, x: &Tensor) -> Result<Vec<f32>> {
        let p = candle_nn::ops::softmax(&self.forward_t(x, false)?, D::Minus1)?;
        p.narrow(1, 1, 1)?
            .flatten_all()?
            .to_dtype(DType::F32)?
            .to_vec1()
    }
}
