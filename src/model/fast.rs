//! Inference for the final GraspingNet without candle's per-layer overhead: BatchNorm folded into
//! the convolution weights at load, channels-last activations, one im2col and one GEMM (the
//! `gemm` crate candle itself uses) per layer, single-threaded so that callers can run one per
//! worker. Outputs equal the reference path to rounding (tested to 1e-5).

use candle_core::{Result, Tensor};

use super::net::{ConvBn, Net};
use super::PATCH;

struct Layer {
    /// (ky, kx, cin) × cout, row-major.
    weights: Vec<f32>,
    /// The centre tap only, cin × cout: what a 3×3 padded convolution reduces to on a 1×1 map.
    centre: Vec<f32>,
    bias: Vec<f32>,
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    pad: usize,
}

pub struct FastNet {
    layers: Vec<Layer>,
    expand: (Vec<f32>, Vec<f32>, usize),
    reduce: (Vec<f32>, Vec<f32>, usize),
    channels: usize,
}

fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

/// Conv weights (cout, cin, k, k) → (ky, kx, cin) × cout, each output channel scaled.
fn reorder(w: &[f32], cout: usize, cin: usize, k: usize, scale: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0; k * k * cin * cout];
    for (o, so) in scale.iter().enumerate().take(cout) {
        for i in 0..cin {
            for ky in 0..k {
                for kx in 0..k {
                    let src = ((o * cin + i) * k + ky) * k + kx;
                    let dst = ((ky * k + kx) * cin + i) * cout + o;
                    out[dst] = w[src] * so;
                }
            }
        }
    }
    out
}

fn fold(c: &ConvBn, stride: usize, pad: usize) -> Result<Layer> {
    let w = c.conv.weight();
    let (cout, cin, k, _) = w.dims4()?;
    let wv = to_vec(w)?;
    let b = match c.conv.bias() {
        Some(b) => to_vec(b)?,
        None => vec![0.0; cout],
    };
    let mean = to_vec(c.bn.running_mean())?;
    let var = to_vec(c.bn.running_var())?;
    let (gamma, beta) = match c.bn.weight_and_bias() {
        Some((g, b)) => (to_vec(g)?, to_vec(b)?),
        None => (vec![1.0; cout], vec![0.0; cout]),
    };
    let eps = c.bn.eps() as f32;
    let scale: Vec<f32> = (0..cout)
        .map(|o| gamma[o] / (var[o] + eps).sqrt())
        .collect();
    let bias = (0..cout)
        .map(|o| (b[o] - mean[o]) * scale[o] + beta[o])
        .collect();
    let weights = reorder(&wv, cout, cin, k, &scale);
    let c0 = (k / 2 * k + k / 2) * cin * cout;
    let centre = weights[c0..c0 + cin * cout].to_vec();
    Ok(Layer {
        weights,
        centre,
        bias,
        cin,
        cout,
        k,
        stride,
        pad,
    })
}

fn pointwise(c: &candle_nn::Conv2d) -> Result<(Vec<f32>, Vec<f32>, usize)> {
    let (cout, cin, _, _) = c.weight().dims4()?;
    let w = reorder(&to_vec(c.weight())?, cout, cin, 1, &vec![1.0; cout]);
    let b = match c.bias() {
        Some(b) => to_vec(b)?,
        None => vec![0.0; cout],
    };
    Ok((w, b, cout))
}

/// out (m × n) = a (m × k) · b (k × n), all row-major.
fn matmul(out: &mut [f32], a: &[f32], b: &[f32], m: usize, k: usize, n: usize) {
    assert!(out.len() >= m * n && a.len() >= m * k && b.len() >= k * n);
    // SAFETY: the slices hold the sizes asserted above, with the strides given (row-major).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

fn bias_relu(x: &mut [f32], bias: &[f32], relu: bool) {
    for row in x.chunks_mut(bias.len()) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v += b;
            if relu && *v < 0.0 {
                *v = 0.0;
            }
        }
    }
}

impl FastNet {
    /// Folds a trained final GraspingNet; `None` for the other architectures.
    pub fn from_net(net: &Net, channels: usize) -> Result<Option<FastNet>> {
        let Net::Graspingnet {
            convs,
            expand,
            reduce,
            ..
        } = net
        else {
            return Ok(None);
        };
        let mut layers = Vec::new();
        for (i, c) in convs.iter().enumerate() {
            let (_, stride) = super::net::GRASPINGNET_LAYERS[i];
            layers.push(fold(c, stride, if i == 0 { 0 } else { 1 })?);
        }
        Ok(Some(FastNet {
            layers,
            expand: pointwise(expand)?,
            reduce: pointwise(reduce)?,
            channels,
        }))
    }

    /// Probability of "graspable" for `n` planar patches (N × C × 24 × 24).
    pub fn probabilities(&self, patches: &[f32], n: usize) -> Vec<f32> {
        let c = self.channels;
        let (mut h, mut w) = (PATCH, PATCH);
        // Channels-last.
        let mut x = vec![0.0f32; n * h * w * c];
        for b in 0..n {
            for ch in 0..c {
                for p in 0..h * w {
                    x[(b * h * w + p) * c + ch] = patches[(b * c + ch) * h * w + p];
                }
            }
        }
        let mut cols = Vec::new();
        for l in &self.layers {
            let ho = (h + 2 * l.pad - l.k) / l.stride + 1;
            let wo = (w + 2 * l.pad - l.k) / l.stride + 1;
            let rows = n * ho * wo;
            let mut y = vec![0.0f32; rows * l.cout];
            if h == 1 && w == 1 && l.pad == l.k / 2 {
                matmul(&mut y, &x, &l.centre, rows, l.cin, l.cout);
            } else {
                let kk = l.k * l.k * l.cin;
                cols.clear();
                cols.resize(rows * kk, 0.0);
                for b in 0..n {
                    for oy in 0..ho {
                        for ox in 0..wo {
                            let row = &mut cols[((b * ho + oy) * wo + ox) * kk..][..kk];
                            for ky in 0..l.k {
                                let iy = (oy * l.stride + ky) as isize - l.pad as isize;
                                if iy < 0 || iy >= h as isize {
                                    continue;
                                }
                                for kx in 0..l.k {
                                    let ix = (ox * l.stride + kx) as isize - l.pad as isize;
                                    if ix < 0 || ix >= w as isize {
                                        continue;
                                    }
                                    let src = ((b * h + iy as usize) * w + ix as usize) * l.cin;
                                    row[(ky * l.k + kx) * l.cin..][..l.cin]
                                        .copy_from_slice(&x[src..src + l.cin]);
                                }
                            }
                        }
                    }
                }
                matmul(&mut y, &cols, &l.weights, rows, kk, l.cout);
            }
            bias_relu(&mut y, &l.bias, true);
            x = y;
            h = ho;
            w = wo;
        }
        // Global average pooling.
        let cl = self.layers.last().map_or(c, |l| l.cout);
        let mut pooled = vec![0.0f32; n * cl];
        for b in 0..n {
            for p in 0..h * w {
                for ch in 0..cl {
                    pooled[b * cl + ch] += x[(b * h * w + p) * cl + ch];
                }
            }
        }
        let inv = 1.0 / (h * w) as f32;
        pooled.iter_mut().for_each(|v| *v *= inv);
        let (ew, eb, ec) = &self.expand;
        let mut e = vec![0.0f32; n * ec];
        matmul(&mut e, &pooled, ew, n, cl, *ec);
        bias_relu(&mut e, eb, true);
        let (rw, rb, rc) = &self.reduce;
        let mut logits = vec![0.0f32; n * rc];
        matmul(&mut logits, &e, rw, n, *ec, *rc);
        bias_relu(&mut logits, rb, false);
        logits
            .chunks(2)
            .map(|l| 1.0 / (1.0 + (l[0] - l[1]).exp()))
            .collect()
    }
}
