//! Grasp rectangles: the paper's 5-D representation (§4.1, eq. 13) and the rectangle metric.
//!
//! A [`Grasp`] lives in image pixels: centre (x, y) with pixel centres at integers, θ in degrees
//! anticlockwise as seen in the image from the image's +u axis, wrapped to [−90, 90); `w` is the
//! opening (the distance between the jaws, measured along θ) and `h` the jaw size (across θ).
//!
//! Cornell's files give four corners per rectangle. We read the first edge p0→p1 as the opening
//! direction (length `w`) and p1→p2 as the jaw (length `h`), as ggcnn and GR-ConvNet do.

pub mod convention;
pub mod metric;

use serde::{Deserialize, Serialize};

pub use metric::{iou, rectangle_score, RectScore, ANGLE_TOLERANCE_DEG, IOU_THRESHOLD};

/// A grasp rectangle in image pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Grasp {
    pub x: f32,
    pub y: f32,
    pub theta_deg: f32,
    /// Jaw (finger pad) size, across the opening, px.
    pub h: f32,
    /// Opening width, along θ, px.
    pub w: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f32>,
}

/// Wraps an angle in degrees to [−90, 90): a rectangle turned by 180° is the same rectangle.
pub fn wrap_angle_deg(a: f32) -> f32 {
    let r = (a + 90.0).rem_euclid(180.0) - 90.0;
    // rem_euclid can return exactly 180 for tiny negative inputs after rounding.
    if r >= 90.0 {
        r - 180.0
    } else {
        r
    }
}

/// The angle between two grasp axes, in [0, 90]: differences are taken modulo 180°.
pub fn angle_diff_deg(a: f32, b: f32) -> f32 {
    wrap_angle_deg(a - b).abs()
}

/// What makes a rectangle unusable, if anything: a field that is not a finite number, or an
/// opening or jaw size not above 0 (`angle` is the angle field as the caller's format names it).
pub fn rectangle_problem(x: f32, y: f32, angle: (&str, f32), h: f32, w: f32) -> Option<String> {
    let fields = [("x", x), ("y", y), angle, ("h", h), ("w", w)];
    if let Some((name, v)) = fields.iter().find(|(_, v)| !v.is_finite()) {
        return Some(format!("{name} = {v}: every field must be a finite number"));
    }
    [("w", w, "the opening"), ("h", h, "the jaw size")]
        .into_iter()
        .find(|(_, v, _)| *v <= 0.0)
        .map(|(name, v, what)| format!("{name} = {v}: {name} ({what}, pixels) must be above 0"))
}

impl Grasp {
    /// A grasp without a score; θ is wrapped.
    pub fn new(x: f32, y: f32, theta_deg: f32, h: f32, w: f32) -> Grasp {
        Grasp {
            x,
            y,
            theta_deg: wrap_angle_deg(theta_deg),
            h,
            w,
            score: None,
        }
    }

    pub fn with_score(mut self, score: f32) -> Grasp {
        self.score = Some(score);
        self
    }

    /// Unit vector along the opening, in image (u, v) coordinates (v points down).
    pub fn opening_axis(&self) -> [f32; 2] {
        let t = self.theta_deg.to_radians();
        [t.cos(), -t.sin()]
    }

    /// The four corners in Cornell's order: p0→p1 along the opening, p1→p2 along the jaw.
    pub fn corners(&self) -> [[f32; 2]; 4] {
        self.corners_f64((0.0, 0.0))
            .map(|c| [c[0] as f32, c[1] as f32])
    }

    /// [`Self::corners`] in f64, relative to `origin`: the metric clips these, so rounding does
    /// not depend on where a pair of rectangles sits in the image.
    pub fn corners_f64(&self, origin: (f32, f32)) -> [[f64; 2]; 4] {
        let t = (self.theta_deg as f64).to_radians();
        let (ax, ay) = (t.cos(), -t.sin());
        // The jaw axis: the opening axis turned a quarter anticlockwise as seen in the image.
        let (bx, by) = (ay, -ax);
        let (cx, cy) = (
            self.x as f64 - origin.0 as f64,
            self.y as f64 - origin.1 as f64,
        );
        let (hw, hh) = (self.w as f64 / 2.0, self.h as f64 / 2.0);
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sa, sb)| {
            [
                cx + sa * hw * ax + sb * hh * bx,
                cy + sa * hw * ay + sb * hh * by,
            ]
        })
    }

    /// From Cornell's four corners. `None` when a corner is not finite or the rectangle has no area.
    pub fn from_corners(c: &[[f32; 2]; 4]) -> Option<Grasp> {
        if c.iter().flatten().any(|v| !v.is_finite()) {
            return None;
        }
        let x = c.iter().map(|p| p[0]).sum::<f32>() / 4.0;
        let y = c.iter().map(|p| p[1]).sum::<f32>() / 4.0;
        let (dx, dy) = (c[1][0] - c[0][0], c[1][1] - c[0][1]);
        let w = dx.hypot(dy);
        let h = (c[2][0] - c[1][0]).hypot(c[2][1] - c[1][1]);
        if !(w > 0.0 && h > 0.0) {
            return None;
        }
        Some(Grasp::new(x, y, (-dy).atan2(dx).to_degrees(), h, w))
    }

    /// The same rectangle after the image is cropped at (`x0`, `y0`) and then scaled by `scale`
    /// (e.g. Cornell's 300 px centre crop resized to 224: §5.2).
    pub fn crop_scale(&self, x0: f32, y0: f32, scale: f32) -> Grasp {
        Grasp {
            x: (self.x - x0) * scale,
            y: (self.y - y0) * scale,
            h: self.h * scale,
            w: self.w * scale,
            ..*self
        }
    }

    /// Undoes [`Self::crop_scale`].
    pub fn uncrop_scale(&self, x0: f32, y0: f32, scale: f32) -> Grasp {
        Grasp {
            x: self.x / scale + x0,
            y: self.y / scale + y0,
            h: self.h / scale,
            w: self.w / scale,
            ..*self
        }
    }

    pub fn is_finite(&self) -> bool {
        [self.x, self.y, self.theta_deg, self.h, self.w]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// Where `pixels` lie along the direction `theta_deg` through `centre`, counting only those within
/// `half_band` of that line (the strip the jaws sweep): the lowest and highest coordinate, or
/// `None` when the strip holds none.
pub fn band_extent(
    pixels: &[[f32; 2]],
    centre: [f32; 2],
    theta_deg: f32,
    half_band: f32,
) -> Option<(f32, f32)> {
    let t = theta_deg.to_radians();
    let (d, n) = ([t.cos(), -t.sin()], [t.sin(), t.cos()]);
    let mut range: Option<(f32, f32)> = None;
    for p in pixels {
        let (du, dv) = (p[0] - centre[0], p[1] - centre[1]);
        if (du * n[0] + dv * n[1]).abs() <= half_band {
            let s = du * d[0] + dv * d[1];
            range = Some(match range {
                None => (s, s),
                Some((lo, hi)) => (lo.min(s), hi.max(s)),
            });
        }
    }
    // Pixels are squares: the silhouette reaches half a pixel past the outermost centres.
    range.map(|(lo, hi)| (lo - 0.5, hi + 0.5))
}

/// A grasp in the world: where the TCP goes (x, y), the closing axis' yaw about +Z, and how far
/// the jaws open before closing. A top-down grasp (no `frame`) comes straight down, its height by
/// the height rule; a grasp from any direction gives the hand's whole grasp frame, and is carried
/// out where it is given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspPose {
    pub x_m: f32,
    pub y_m: f32,
    /// The closing axis' direction about +Z (for a grasp with a `frame`, its projection on the
    /// table, for pictures and reports).
    pub yaw_deg: f32,
    pub opening_m: f32,
    /// Fingertip height above the table at the grasp; `None`: from the height rule (the trial's
    /// jaw and palm probe). Given when another simulator must run exactly the same grasp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingertip_z_m: Option<f32>,
    /// The hand's grasp frame for a grasp from any direction; `None`: top-down.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<GraspFrame>,
}

/// Where the hand's canonical grasp frame is for a grasp from any direction: at the TCP, its x
/// along the closing axis and its −z along the approach (the way the fingers point), as
/// `graspsim gripper` draws it. A top-down grasp is the frame turned `yaw_deg` about +Z with its
/// −z straight down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspFrame {
    /// The TCP's height (world z; the table top is 0).
    pub z_m: f32,
    /// The frame's orientation in the world, a unit quaternion (x, y, z, w).
    pub rotation: [f32; 4],
}

impl GraspPose {
    /// The grasp whose TCP frame is at `position_m` turned by the unit quaternion `rotation`
    /// (x, y, z, w), opened `opening_m`.
    pub fn from_frame(position_m: [f32; 3], rotation: [f32; 4], opening_m: f32) -> GraspPose {
        let [qx, qy, qz, qw] = rotation;
        // The frame's x axis (the closing axis) in the world, from the quaternion.
        let closing = [
            1.0 - 2.0 * (qy * qy + qz * qz),
            2.0 * (qx * qy + qw * qz),
            2.0 * (qx * qz - qw * qy),
        ];
        GraspPose {
            x_m: position_m[0],
            y_m: position_m[1],
            yaw_deg: wrap_angle_deg(closing[1].atan2(closing[0]).to_degrees()),
            opening_m,
            fingertip_z_m: None,
            frame: Some(GraspFrame {
                z_m: position_m[2],
                rotation,
            }),
        }
    }

    /// How far the approach is from straight down, in degrees (0 for a top-down grasp).
    pub fn approach_from_vertical_deg(&self) -> f32 {
        match &self.frame {
            None => 0.0,
            Some(f) => {
                let [qx, qy, _, _] = f.rotation;
                // The frame's z axis' world z is 1 − 2(qx² + qy²); the approach is its −z.
                let down = (1.0 - 2.0 * (qx * qx + qy * qy)).clamp(-1.0, 1.0);
                down.acos().to_degrees()
            }
        }
    }

    /// What is wrong with the numbers, if anything: not finite, an opening not above zero, a
    /// frame whose rotation is not a unit quaternion.
    pub fn problem(&self) -> Option<String> {
        let [x, y, yaw, opening] = [self.x_m, self.y_m, self.yaw_deg, self.opening_m];
        if [x, y, yaw, opening].iter().any(|v| !v.is_finite()) || opening <= 0.0 {
            return Some(format!(
                "the grasp needs finite numbers and a positive opening, got x = {x} m, y = {y} m, \
                 yaw = {yaw}°, opening = {opening} m"
            ));
        }
        let f = self.frame.as_ref()?;
        if !f.z_m.is_finite() || f.rotation.iter().any(|v| !v.is_finite()) {
            return Some(format!(
                "the grasp frame needs finite numbers, got z = {} m, rotation {:?}",
                f.z_m, f.rotation
            ));
        }
        let norm = f.rotation.iter().map(|v| v * v).sum::<f32>().sqrt();
        ((norm - 1.0).abs() > ROTATION_TOLERANCE).then(|| {
            format!(
                "the grasp frame's rotation {:?} is not a rotation: a unit quaternion (x, y, z, w) \
                 has length 1, this one {norm}",
                f.rotation
            )
        })
    }
}

/// How far from 1 a rotation's quaternion length (or a 4 × 4's rotation part, from orthonormal)
/// may be and still be taken as a rotation: what single-precision files written from double
/// precision carry, far below any real error.
pub const ROTATION_TOLERANCE: f32 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_into_minus_90_to_90() {
        assert_eq!(wrap_angle_deg(90.0), -90.0);
        assert_eq!(wrap_angle_deg(-90.0), -90.0);
        assert!((wrap_angle_deg(100.0) - -80.0).abs() < 1e-5);
        assert!((wrap_angle_deg(-181.0) - -1.0).abs() < 1e-4);
        assert!((angle_diff_deg(89.0, -89.0) - 2.0).abs() < 1e-4);
        assert!((angle_diff_deg(10.0, 190.0)).abs() < 1e-4);
    }

    #[test]
    fn corners_follow_cornell_order_with_opening_first() {
        let g = Grasp::new(10.0, 20.0, 0.0, 4.0, 8.0);
        let c = g.corners();
        // p0→p1 runs along +u for θ = 0 and has the opening's length.
        assert_eq!(c[0], [6.0, 22.0]);
        assert_eq!(c[1], [14.0, 22.0]);
        assert_eq!(c[2], [14.0, 18.0]);
        // θ near 90° turns the opening towards the top of the image (−v).
        let c = Grasp::new(0.0, 0.0, 89.0, 2.0, 10.0).corners();
        assert!(c[1][1] - c[0][1] < -9.9, "{c:?}");
    }

    #[test]
    fn nan_or_flat_corners_are_rejected() {
        assert!(
            Grasp::from_corners(&[[f32::NAN, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_none()
        );
        assert!(Grasp::from_corners(&[[0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 1.0]]).is_none());
    }

    #[test]
    fn crop_scale_round_trips() {
        let g = Grasp::new(160.0, 140.0, 30.0, 20.0, 45.0);
        let back =
            g.crop_scale(100.0, 90.0, 224.0 / 300.0)
                .uncrop_scale(100.0, 90.0, 224.0 / 300.0);
        assert!(
            (back.x - g.x).abs() < 1e-3
                && (back.w - g.w).abs() < 1e-3
                && back.theta_deg == g.theta_deg
        );
    }
}
