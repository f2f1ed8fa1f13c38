//! Candidate rectangles for labelling: mostly antipodal-style ones fitted to an object's
//! silhouette, plus uniform ones that supply the negatives a detector must learn to reject.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::detect::foreground::Blob;
use crate::grasp::band_extent;
use crate::grasp::Grasp;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CandidateKind {
    /// Centred on an object, across it, opened just wider than its extent under the jaws.
    Antipodal,
    /// Anywhere, any angle, any opening.
    Uniform,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub grasp: Grasp,
    pub kind: CandidateKind,
}

/// Sampling knobs, in pixels.
#[derive(Debug, Clone)]
pub struct SampleParams {
    pub count: usize,
    pub uniform_fraction: f32,
    pub jaw_px: Vec<f32>,
    pub max_opening_px: f32,
    /// Extra opening beyond the object's extent, per candidate drawn from this range.
    pub margin_px: (f32, f32),
    pub width: u32,
    pub height: u32,
}

/// `count` candidates on the blobs of one image, in a fixed order for a given `rng` state.
pub fn sample(blobs: &[Blob], p: &SampleParams, rng: &mut ChaCha8Rng) -> Vec<Candidate> {
    let n_uniform = if blobs.is_empty() {
        p.count
    } else {
        (p.count as f32 * p.uniform_fraction).round() as usize
    };
    let mut out = Vec::with_capacity(p.count);
    let jaw = |rng: &mut ChaCha8Rng| p.jaw_px[rng.random_range(0..p.jaw_px.len())];
    let mut attempts = 0;
    while out.len() < p.count - n_uniform && attempts < 20 * p.count {
        attempts += 1;
        let b = &blobs[rng.random_range(0..blobs.len())];
        let at = b.pixels[rng.random_range(0..b.pixels.len())];
        // Across the short axis mostly, along it sometimes, any angle otherwise.
        let r: f32 = rng.random();
        let noise = rng.random_range(-12.0..12.0);
        let theta = if r < 0.45 {
            b.major_axis_deg + 90.0 + noise
        } else if r < 0.6 {
            b.major_axis_deg + noise
        } else {
            rng.random_range(-90.0..90.0)
        };
        let h = jaw(rng);
        let Some((lo, hi)) = band_extent(&b.pixels, at, theta, h / 2.0) else {
            continue;
        };
        let t = theta.to_radians();
        let mid = (lo + hi) / 2.0;
        let centre = [at[0] + mid * t.cos(), at[1] - mid * t.sin()];
        let margin = rng.random_range(p.margin_px.0..p.margin_px.1);
        let w = (hi - lo + margin).min(p.max_opening_px);
        out.push(Candidate {
            grasp: Grasp::new(centre[0], centre[1], theta, h, w),
            kind: CandidateKind::Antipodal,
        });
    }
    while out.len() < p.count {
        let near_object = !blobs.is_empty() && rng.random_bool(0.5);
        let [x, y] = if near_object {
            let b = &blobs[rng.random_range(0..blobs.len())];
            let at = b.pixels[rng.random_range(0..b.pixels.len())];
            [
                at[0] + rng.random_range(-15.0..15.0),
                at[1] + rng.random_range(-15.0..15.0),
            ]
        } else {
            [
                rng.random_range(0.0..p.width as f32),
                rng.random_range(0.0..p.height as f32),
            ]
        };
        let theta = rng.random_range(-90.0..90.0);
        let h = jaw(rng);
        let w = rng.random_range(0.15..1.0) * p.max_opening_px;
        out.push(Candidate {
            grasp: Grasp::new(x, y, theta, h, w),
            kind: CandidateKind::Uniform,
        });
    }
    out
}

/// Keeps the first of each group of near-identical rectangles (centre within `centre_px`, angle
/// within `angle_deg`, opening within `opening_px`).
pub fn thin(grasps: &[Grasp], centre_px: f32, angle_deg: f32, opening_px: f32) -> Vec<Grasp> {
    let mut kept: Vec<Grasp> = Vec::new();
    for g in grasps {
        let duplicate = kept.iter().any(|k| {
            (k.x - g.x).hypot(k.y - g.y) < centre_px
                && crate::grasp::angle_diff_deg(k.theta_deg, g.theta_deg) < angle_deg
                && (k.w - g.w).abs() < opening_px
        });
        if !duplicate {
            kept.push(*g);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::foreground::blobs;
    use rand::SeedableRng;

    /// A 40×20 px axis-aligned bar (long along u) in a 100×100 label image.
    fn bar() -> Vec<u32> {
        let mut l = vec![0u32; 100 * 100];
        for v in 40..60 {
            for u in 30..70 {
                l[v * 100 + u] = 3;
            }
        }
        l
    }

    #[test]
    fn blob_axes_and_extents_match_the_silhouette() {
        let b = &blobs(&bar(), 100)[0];
        assert_eq!((b.id, b.pixels.len()), (3, 800));
        assert!(angle_diff(b.major_axis_deg, 0.0) < 1e-3);
        // Across the bar (θ = 90°, up the image): 20 px; along it: 40 px.
        let (lo, hi) = band_extent(&b.pixels, b.centroid, 90.0, 5.0).unwrap();
        assert!((hi - lo - 20.0).abs() < 1e-3, "{lo} {hi}");
        let (lo, hi) = band_extent(&b.pixels, b.centroid, 0.0, 5.0).unwrap();
        assert!((hi - lo - 40.0).abs() < 1e-3);
        assert!(band_extent(&b.pixels, [5.0, 5.0], 0.0, 2.0).is_none());
    }

    fn angle_diff(a: f32, b: f32) -> f32 {
        crate::grasp::angle_diff_deg(a, b)
    }

    #[test]
    fn antipodal_candidates_straddle_the_object() {
        let blobs = blobs(&bar(), 100);
        let p = SampleParams {
            count: 50,
            uniform_fraction: 0.2,
            jaw_px: vec![10.0],
            max_opening_px: 80.0,
            margin_px: (6.0, 12.0),
            width: 100,
            height: 100,
        };
        let c = sample(&blobs, &p, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(c.len(), 50);
        let anti: Vec<_> = c
            .iter()
            .filter(|c| c.kind == CandidateKind::Antipodal)
            .collect();
        assert_eq!(anti.len(), 40);
        for a in anti {
            let g = a.grasp;
            // The opening covers the bar's extent under the jaws, with the margin to spare.
            let (lo, hi) = band_extent(&blobs[0].pixels, [g.x, g.y], g.theta_deg, 5.0).unwrap();
            assert!(lo > -g.w / 2.0 && hi < g.w / 2.0, "{g:?}: {lo} {hi}");
            assert!(g.w - (hi - lo) >= 6.0 - 1e-3 || g.w == 80.0, "{g:?}");
        }
        let again = sample(&blobs, &p, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(c, again);
    }

    #[test]
    fn thinning_drops_near_duplicates_only() {
        let a = Grasp::new(10.0, 10.0, 0.0, 10.0, 30.0);
        let near = Grasp::new(11.0, 10.0, 5.0, 10.0, 32.0);
        let turned = Grasp::new(10.0, 10.0, 60.0, 10.0, 30.0);
        let far = Grasp::new(30.0, 10.0, 0.0, 10.0, 30.0);
        let kept = thin(&[a, near, turned, far], 4.0, 10.0, 6.0);
        assert_eq!(kept, vec![a, turned, far]);
    }
}
