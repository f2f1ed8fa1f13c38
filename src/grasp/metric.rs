//! The rectangle metric of the field (Jiang et al.; the paper's §5.5): a predicted rectangle is
//! correct when, for some ground-truth positive, the angle difference modulo 180° is at most 30°
//! and the Jaccard index (IoU) exceeds 0.25. IoU is computed exactly on the rotated polygons.

use geo::{Area, BooleanOps, LineString, Polygon};
use serde::{Deserialize, Serialize};

use super::{angle_diff_deg, Grasp};

pub const ANGLE_TOLERANCE_DEG: f32 = 30.0;
pub const IOU_THRESHOLD: f32 = 0.25;

/// The rectangle as a polygon, relative to `origin`, in f64 (see [`Grasp::corners_f64`]).
fn polygon(g: &Grasp, origin: (f32, f32)) -> Polygon<f64> {
    let ring: Vec<(f64, f64)> = g.corners_f64(origin).iter().map(|c| (c[0], c[1])).collect();
    Polygon::new(LineString::from(ring), vec![])
}

/// Intersection over union of two rectangles' areas, exact.
pub fn iou(a: &Grasp, b: &Grasp) -> f32 {
    let area_a = a.w * a.h;
    let area_b = b.w * b.h;
    if !(area_a > 0.0 && area_b > 0.0 && a.is_finite() && b.is_finite()) {
        return 0.0;
    }
    // parry2d's convex clipping returns 0 for identical rectangles and 1 for rectangles that
    // share an edge line (coincident edges), so the robust boolean ops of `geo` do the clipping.
    // Coordinates relative to a's centre keep rounding small.
    let origin = (a.x, a.y);
    let inter = polygon(a, origin)
        .intersection(&polygon(b, origin))
        .unsigned_area() as f32;
    let union = area_a + area_b - inter;
    (inter / union).clamp(0.0, 1.0)
}

/// How one prediction fares against the ground-truth positives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RectScore {
    /// The largest IoU with any ground-truth rectangle, whatever its angle.
    pub max_iou: f32,
    /// Angle error against the best match: the passing rectangle of highest IoU if one passes,
    /// else the rectangle of highest IoU; 90° (the largest possible) when there is no ground
    /// truth, so that records stay comparable and JSON-safe.
    pub angle_err_deg: f32,
    pub pass: bool,
    /// Index of that best match in the ground truth.
    pub best_match: Option<usize>,
}

/// Scores `pred` against ground-truth positives `truth`.
pub fn rectangle_score(pred: &Grasp, truth: &[Grasp]) -> RectScore {
    let mut max_iou = 0.0f32;
    let mut best_any: Option<(usize, f32)> = None;
    let mut best_pass: Option<(usize, f32)> = None;
    for (i, t) in truth.iter().enumerate() {
        let v = iou(pred, t);
        max_iou = max_iou.max(v);
        if best_any.is_none_or(|(_, b)| v > b) {
            best_any = Some((i, v));
        }
        let pass =
            angle_diff_deg(pred.theta_deg, t.theta_deg) <= ANGLE_TOLERANCE_DEG && v > IOU_THRESHOLD;
        if pass && best_pass.is_none_or(|(_, b)| v > b) {
            best_pass = Some((i, v));
        }
    }
    let best = best_pass.or(best_any);
    RectScore {
        max_iou,
        angle_err_deg: best.map_or(90.0, |(i, _)| {
            angle_diff_deg(pred.theta_deg, truth[i].theta_deg)
        }),
        pass: best_pass.is_some(),
        best_match: best.map(|(i, _)| i),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn identical_rectangles_have_iou_one() {
        let g = Grasp::new(50.0, 40.0, 17.0, 20.0, 45.0);
        assert!(close(iou(&g, &g), 1.0, 1e-4), "{}", iou(&g, &g));
        let axis = Grasp::new(50.0, 40.0, 0.0, 20.0, 45.0);
        assert!(close(iou(&axis, &axis), 1.0, 1e-4));
    }

    #[test]
    fn disjoint_rectangles_have_iou_zero() {
        let a = Grasp::new(0.0, 0.0, 0.0, 10.0, 10.0);
        let b = Grasp::new(30.0, 0.0, 25.0, 10.0, 10.0);
        assert_eq!(iou(&a, &b), 0.0);
    }

    #[test]
    fn shift_by_a_third_of_the_length_gives_one_half() {
        // Overlap 2/3 of each: inter = 2/3 A, union = 4/3 A.
        let a = Grasp::new(0.0, 0.0, 0.0, 10.0, 30.0);
        let b = Grasp::new(10.0, 0.0, 0.0, 10.0, 30.0);
        assert!(close(iou(&a, &b), 0.5, 1e-4), "{}", iou(&a, &b));
        let (ar, br) = (Grasp::new(0.0, 0.0, 60.0, 10.0, 30.0), {
            let t = 60f32.to_radians();
            Grasp::new(10.0 * t.cos(), -10.0 * t.sin(), 60.0, 10.0, 30.0)
        });
        assert!(close(iou(&ar, &br), 0.5, 1e-4), "{}", iou(&ar, &br));
    }

    #[test]
    fn square_against_itself_rotated_45_degrees() {
        // The intersection is a regular octagon: area 2(√2 − 1)s² of s² ⇒ IoU = √2 − 1... over the
        // union 2s² − octagon: (2√2 − 2) / (4 − 2√2) = 1/√2 ≈ 0.7071.
        let a = Grasp::new(0.0, 0.0, 0.0, 20.0, 20.0);
        let b = Grasp::new(0.0, 0.0, 45.0, 20.0, 20.0);
        assert!(
            close(iou(&a, &b), std::f32::consts::FRAC_1_SQRT_2, 1e-4),
            "{}",
            iou(&a, &b)
        );
    }

    #[test]
    fn metric_needs_both_angle_and_overlap() {
        let truth = [Grasp::new(0.0, 0.0, 89.0, 10.0, 30.0)];
        // −89° is 2° from 89°: passes.
        let s = rectangle_score(&Grasp::new(0.0, 0.0, -89.0, 10.0, 30.0), &truth);
        assert!(s.pass && close(s.angle_err_deg, 2.0, 1e-3));
        // Same place, 45° off: fails on angle though IoU is high.
        let s = rectangle_score(&Grasp::new(0.0, 0.0, 44.0, 10.0, 30.0), &truth);
        assert!(!s.pass && s.max_iou > 0.25 && close(s.angle_err_deg, 45.0, 1e-3));
        // Right angle, far away: fails on IoU.
        let s = rectangle_score(&Grasp::new(100.0, 0.0, 89.0, 10.0, 30.0), &truth);
        assert!(!s.pass && s.max_iou == 0.0);
        // No ground truth: nothing to match.
        let s = rectangle_score(&Grasp::new(0.0, 0.0, 0.0, 1.0, 1.0), &[]);
        assert!(!s.pass && s.best_match.is_none());
    }

    fn grasp() -> impl Strategy<Value = Grasp> {
        (
            -100f32..100.0,
            -100f32..100.0,
            -90f32..90.0,
            1f32..60.0,
            1f32..80.0,
        )
            .prop_map(|(x, y, t, h, w)| Grasp::new(x, y, t, h, w))
    }

    fn rigid(g: &Grasp, dx: f32, dy: f32, rot_deg: f32) -> Grasp {
        // Rotating the image anticlockwise by r (v down) maps (u, v) → (u cos r + v sin r, −u sin r + v cos r).
        let r = rot_deg.to_radians();
        let (x, y) = (
            g.x * r.cos() + g.y * r.sin(),
            -g.x * r.sin() + g.y * r.cos(),
        );
        Grasp::new(x + dx, y + dy, g.theta_deg + rot_deg, g.h, g.w)
    }

    proptest! {
        // A fixed seed: the same cases every run, so CI never meets a case nobody has seen.
        #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(0x0067_7261_7370), ..ProptestConfig::default() })]

        #[test]
        fn iou_is_symmetric_and_bounded(a in grasp(), b in grasp()) {
            let (ab, ba) = (iou(&a, &b), iou(&b, &a));
            prop_assert!((0.0..=1.0).contains(&ab));
            prop_assert!((ab - ba).abs() < 2e-3, "{} vs {}", ab, ba);
        }

        #[test]
        fn iou_is_unchanged_by_a_shared_rigid_motion(a in grasp(), b in grasp(),
                dx in -50f32..50.0, dy in -50f32..50.0, r in -180f32..180.0) {
            let before = iou(&a, &b);
            let after = iou(&rigid(&a, dx, dy, r), &rigid(&b, dx, dy, r));
            prop_assert!((before - after).abs() < 2e-3, "{} vs {}", before, after);
        }

        #[test]
        fn cornell_corners_round_trip(g in grasp()) {
            let c = g.corners();
            let back = Grasp::from_corners(&c).unwrap();
            for (p, q) in c.iter().zip(back.corners().iter()) {
                prop_assert!((p[0] - q[0]).abs() < 1e-3 && (p[1] - q[1]).abs() < 1e-3, "{:?} vs {:?}", c, back.corners());
            }
        }
    }
}
