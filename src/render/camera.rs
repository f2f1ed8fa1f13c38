//! The cameras — orthographic (the paper's suites) and pinhole (a real RGB-D sensor's, straight
//! down or tilted) — and their pixel ↔ world mappings.

use serde::{Deserialize, Serialize};

use crate::grasp::{Grasp, GraspPose};
use crate::scene::CameraSpec;

/// Pinhole intrinsics in pixels (no distortion: the renders are ideal).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

/// A camera looking straight down (−Z) at the table, or (pinhole only) tilted towards +y.
///
/// Image coordinates are continuous with pixel centres at integers: pixel (u, v) — column u,
/// row v, origin top-left — covers [u − ½, u + ½) × [v − ½, v + ½). The image's right is world +x
/// and its up is world +y, so an angle measured anticlockwise in the image is the same yaw
/// measured anticlockwise about world +Z. Orthographic: parallel rays, `m_per_px` everywhere.
/// Pinhole (`intrinsics`): rays through the optical centre at (`center_m`, `height_m`); depth is the
/// distance from the image plane along the optical axis (Cornell's and ROS's convention), and
/// `m_per_px` is the table plane's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub width_px: u32,
    pub height_px: u32,
    pub m_per_px: f32,
    /// World (x, y) seen at the image centre (pinhole: under the optical centre).
    pub center_m: [f32; 2],
    /// Height of the image plane above the table top (z = 0).
    pub height_m: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<Intrinsics>,
    /// A pinhole camera's tilt from straight down, degrees, its view turned towards world +y
    /// (the image's up) about world +x; it then looks at `center_m` from `height_m`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tilt_deg: f32,
}

fn is_zero(v: &f32) -> bool {
    *v == 0.0
}

impl From<&CameraSpec> for Camera {
    /// The camera a validated spec describes (presets and `fov_deg` resolved).
    fn from(s: &CameraSpec) -> Self {
        let [width_px, height_px] = s.size_px();
        Camera {
            width_px,
            height_px,
            m_per_px: s.table_m_per_px(),
            center_m: s.center_m,
            height_m: s.height_m,
            intrinsics: s
                .intrinsics()
                .map(|[fx, fy, cx, cy]| Intrinsics { fx, fy, cx, cy }),
            tilt_deg: s.tilt_deg.unwrap_or(0.0),
        }
    }
}

impl Camera {
    /// A pinhole camera's optical centre and its axes in the world: x (image right), y (image
    /// down), z (the view), as ROS's optical frame has them.
    fn optics(&self) -> ([f32; 3], [[f32; 3]; 3]) {
        let t = self.tilt_deg.to_radians();
        let (s, c) = (t.sin(), t.cos());
        (
            [
                self.center_m[0],
                self.center_m[1] - self.height_m * s / c,
                self.height_m,
            ],
            [[1.0, 0.0, 0.0], [0.0, -c, -s], [0.0, s, -c]],
        )
    }

    /// The ray through image point (u, v): its origin and its direction, scaled so that the
    /// direction's component along the optical axis is 1 (a time of impact along it is then the
    /// depth); straight down, its z is −1.
    pub fn ray(&self, u: f32, v: f32) -> ([f32; 3], [f32; 3]) {
        match self.intrinsics {
            None => {
                let [x, y] = self.pixel_to_world(u, v);
                ([x, y, self.height_m], [0.0, 0.0, -1.0])
            }
            Some(k) => {
                let (o, [ax, ay, az]) = self.optics();
                let (a, b) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
                (o, std::array::from_fn(|i| a * ax[i] + b * ay[i] + az[i]))
            }
        }
    }

    /// The world point seen at image point (u, v) and depth `depth_m`.
    pub fn point_at_depth(&self, u: f32, v: f32, depth_m: f32) -> [f32; 3] {
        match self.intrinsics {
            None => {
                let [x, y] = self.pixel_to_world(u, v);
                [x, y, self.height_m - depth_m]
            }
            Some(_) => {
                let (o, d) = self.ray(u, v);
                std::array::from_fn(|i| o[i] + depth_m * d[i])
            }
        }
    }

    /// Height above the table of what image point (u, v) sees at depth `depth_m`.
    pub fn height_at(&self, u: f32, v: f32, depth_m: f32) -> f32 {
        if self.tilt_deg == 0.0 {
            self.height_m - depth_m
        } else {
            self.point_at_depth(u, v, depth_m)[2]
        }
    }

    /// Whether heights above the table are `height_m` − depth (the camera looks straight down).
    pub fn is_top_down(&self) -> bool {
        self.tilt_deg == 0.0
    }

    /// The depth at which image point (u, v) meets the table plane (none if it looks above it).
    pub fn table_depth(&self, u: f32, v: f32) -> Option<f32> {
        if self.is_top_down() {
            return Some(self.height_m);
        }
        let (o, d) = self.ray(u, v);
        (d[2] < 0.0).then(|| -o[2] / d[2])
    }

    /// World (x, y) on the table under image point (u, v).
    pub fn pixel_to_world(&self, u: f32, v: f32) -> [f32; 2] {
        match self.intrinsics {
            None => {
                let cu = (self.width_px as f32 - 1.0) / 2.0;
                let cv = (self.height_px as f32 - 1.0) / 2.0;
                [
                    self.center_m[0] + (u - cu) * self.m_per_px,
                    self.center_m[1] - (v - cv) * self.m_per_px,
                ]
            }
            Some(_) => {
                let d = self.table_depth(u, v).unwrap_or(self.height_m);
                self.pixel_to_world_at_depth(u, v, d)
            }
        }
    }

    /// World (x, y) of what image point (u, v) sees at depth `depth_m` (straight down, the table
    /// is at `height_m`).
    pub fn pixel_to_world_at_depth(&self, u: f32, v: f32, depth_m: f32) -> [f32; 2] {
        let [x, y, _] = self.point_at_depth(u, v, depth_m);
        [x, y]
    }

    /// Image point (u, v) of world point (x, y, z); [`Self::point_at_depth`]'s inverse.
    pub fn project(&self, x: f32, y: f32, z: f32) -> [f32; 2] {
        match self.intrinsics {
            None => {
                let cu = (self.width_px as f32 - 1.0) / 2.0;
                let cv = (self.height_px as f32 - 1.0) / 2.0;
                [
                    cu + (x - self.center_m[0]) / self.m_per_px,
                    cv - (y - self.center_m[1]) / self.m_per_px,
                ]
            }
            Some(k) => {
                let (o, axes) = self.optics();
                let p = [x - o[0], y - o[1], z - o[2]];
                let [px, py, pz] = axes.map(|a| a[0] * p[0] + a[1] * p[1] + a[2] * p[2]);
                [k.cx + k.fx * px / pz, k.cy + k.fy * py / pz]
            }
        }
    }

    /// Image point (u, v) over world (x, y) on the table; the inverse of [`Self::pixel_to_world`].
    pub fn world_to_pixel(&self, x: f32, y: f32) -> [f32; 2] {
        self.project(x, y, 0.0)
    }

    /// A length in the table plane, metres to pixels.
    pub fn m_to_px(&self, m: f32) -> f32 {
        m / self.m_per_px
    }

    pub fn px_to_m(&self, px: f32) -> f32 {
        px * self.m_per_px
    }

    /// The world grasp of an image rectangle seen on the table plane (see
    /// [`Self::grasp_pose_at_depth`]).
    pub fn grasp_pose(&self, g: &Grasp) -> GraspPose {
        let d = self.table_depth(g.x, g.y).unwrap_or(self.height_m);
        self.grasp_pose_at_depth(g, d)
    }

    /// The world grasp of an image rectangle whose centre sees depth `depth_m`: the centre
    /// through the camera, θ as yaw (the camera keeps anticlockwise angles anticlockwise), the
    /// opening `w` in metres. An orthographic camera ignores the depth; a pinhole camera takes
    /// the opening's two ends where their rays meet the horizontal plane of the centre's point.
    pub fn grasp_pose_at_depth(&self, g: &Grasp, depth_m: f32) -> GraspPose {
        let (x, y, yaw_deg, opening_m) = match self.intrinsics {
            None => {
                let [x, y] = self.pixel_to_world(g.x, g.y);
                (x, y, g.theta_deg, self.px_to_m(g.w))
            }
            Some(_) => {
                let [x, y, z] = self.point_at_depth(g.x, g.y, depth_m);
                let t = g.theta_deg.to_radians();
                // Image angles are anticlockwise with v pointing down.
                let (du, dv) = (0.5 * g.w * t.cos(), -0.5 * g.w * t.sin());
                let end = |sign: f32| {
                    let (o, d) = self.ray(g.x + sign * du, g.y + sign * dv);
                    let k = (z - o[2]) / d[2];
                    [o[0] + k * d[0], o[1] + k * d[1]]
                };
                let (a, b) = (end(-1.0), end(1.0));
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                (
                    x,
                    y,
                    crate::grasp::wrap_angle_deg(dy.atan2(dx).to_degrees()),
                    dx.hypot(dy),
                )
            }
        };
        GraspPose {
            x_m: x,
            y_m: y,
            yaw_deg,
            opening_m,
            fingertip_z_m: None,
            frame: None,
        }
    }

    /// The image rectangle of a world grasp on the table plane whose jaws are `jaw_m` wide: the
    /// inverse of [`Self::grasp_pose`] (a world grasp carries no jaw size, so the caller names
    /// it).
    pub fn rectangle(&self, pose: &GraspPose, jaw_m: f32) -> Grasp {
        let [u, v] = self.world_to_pixel(pose.x_m, pose.y_m);
        Grasp::new(
            u,
            v,
            pose.yaw_deg,
            self.m_to_px(jaw_m),
            self.m_to_px(pose.opening_m),
        )
    }

    pub fn pixel_count(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }

    /// ROS `sensor_msgs/CameraInfo` for a pinhole camera (none for an orthographic one, which
    /// it cannot express).
    pub fn camera_info(&self) -> Option<CameraInfo> {
        let k = self.intrinsics?;
        Some(CameraInfo {
            frame_id: CAMERA_FRAME.into(),
            width: self.width_px,
            height: self.height_px,
            distortion_model: "plumb_bob".into(),
            d: [0.0; 5],
            k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        })
    }

    /// The camera's optical frame in the world (x right, y down, z along the view, as ROS
    /// defines it): its position and orientation quaternion (x, y, z, w). Looking straight down,
    /// it is the world turned half a turn about +x; a tilt turns it further about +x.
    pub fn optical_frame(&self) -> ([f32; 3], [f32; 4]) {
        // Half a turn about +x, and the tilt on top of it.
        let h = self.tilt_deg.to_radians() / 2.0;
        (self.optics().0, [h.cos(), 0.0, 0.0, -h.sin()])
    }
}

/// The frame id of the camera's images, calibration and transform.
pub const CAMERA_FRAME: &str = "camera";

/// A pinhole camera in ROS `CameraInfo` terms (row-major `K`, `R`, `P`; plumb-bob `D`, all zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub frame_id: String,
    pub width: u32,
    pub height: u32,
    pub distortion_model: String,
    #[serde(rename = "D")]
    pub d: [f32; 5],
    #[serde(rename = "K")]
    pub k: [f32; 9],
    #[serde(rename = "R")]
    pub r: [f32; 9],
    #[serde(rename = "P")]
    pub p: [f32; 12],
}

/// `camera.json`: the mapping plus a sentence saying how to use it, and for a pinhole camera the
/// same in ROS `CameraInfo` terms with the camera's pose.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraFile {
    #[serde(flatten)]
    pub camera: Camera,
    pub convention: String,
    pub depth_png: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_info: Option<CameraInfo>,
    /// The optical frame in the world: position (m) and quaternion (x, y, z, w).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_in_world: Option<([f32; 3], [f32; 4])>,
}

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct CameraFileError {
    pub path: std::path::PathBuf,
    pub message: String,
}

impl CameraFile {
    /// Reads a `camera.json` (from `render`) back to its camera.
    pub fn read(path: &std::path::Path) -> Result<Camera, CameraFileError> {
        let bad = |message: String| CameraFileError {
            path: path.into(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let file: CameraFile =
            serde_json::from_str(&text).map_err(|e| bad(format!("not a camera.json ({e})")))?;
        Ok(file.camera)
    }

    pub fn new(camera: Camera) -> CameraFile {
        let mapping = match camera.intrinsics {
            None => "x = center_m[0] + (u - (width_px - 1) / 2) * m_per_px; \
                     y = center_m[1] - (v - (height_px - 1) / 2) * m_per_px"
                .to_string(),
            Some(_) => {
                "pinhole looking down from (center_m, height_m): a point seen at pixel (u, v) \
                        with depth d is x = center_m[0] + (u - cx) / fx * d, \
                        y = center_m[1] - (v - cy) / fy * d, z = height_m - d"
                    .to_string()
            }
        };
        CameraFile {
            camera,
            convention: format!(
                "pixel (u, v) = (column, row), origin top-left, pixel centres at integers; {mapping}; \
                 table top at z = 0, Z up; image angles anticlockwise equal world yaw about +Z"
            ),
            depth_png: "16-bit grey, depth (distance from the camera plane) in units of 0.1 mm; 0 = no return; height above the table = height_m - depth".into(),
            camera_info: camera.camera_info(),
            pose_in_world: camera.intrinsics.map(|_| camera.optical_frame()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rectangle_becomes_a_world_grasp_and_back() {
        let camera = Camera {
            width_px: 224,
            height_px: 224,
            m_per_px: 0.001,
            center_m: [0.01, -0.02],
            height_m: 1.0,
            intrinsics: None,
            tilt_deg: 0.0,
        };
        let g = Grasp::new(40.0, 150.0, 35.0, 20.0, 60.0);
        let pose = camera.grasp_pose(&g);
        assert!((pose.opening_m - 0.06).abs() < 1e-6);
        assert_eq!(pose.yaw_deg, 35.0);
        // Image v grows downwards, world y upwards.
        assert!(pose.y_m < camera.center_m[1]);
        let back = camera.rectangle(&pose, 0.02);
        for (a, b) in [(back.x, g.x), (back.y, g.y), (back.w, g.w), (back.h, g.h)] {
            assert!((a - b).abs() < 1e-3, "{back:?} vs {g:?}");
        }
        assert_eq!(back.theta_deg, g.theta_deg);
    }

    #[test]
    fn a_pinhole_maps_pixels_to_the_world_and_back() {
        let camera = Camera {
            width_px: 640,
            height_px: 480,
            m_per_px: 0.6 / 500.0,
            center_m: [0.01, -0.02],
            height_m: 0.6,
            intrinsics: Some(Intrinsics {
                fx: 500.0,
                fy: 520.0,
                cx: 321.0,
                cy: 238.0,
            }),
            tilt_deg: 0.0,
        };
        for &(u, v, d) in &[
            (10.0, 20.0, 0.6),
            (400.5, 300.25, 0.45),
            (321.0, 238.0, 0.5),
        ] {
            let [x, y] = camera.pixel_to_world_at_depth(u, v, d);
            let [u2, v2] = camera.project(x, y, camera.height_m - d);
            assert!(
                (u - u2).abs() < 1e-3 && (v - v2).abs() < 1e-3,
                "{u},{v} → {u2},{v2}"
            );
        }
        // The ray's direction has z = −1: a time of impact along it is the depth.
        let (o, dir) = camera.ray(100.0, 50.0);
        let at = [
            o[0] + 0.4 * dir[0],
            o[1] + 0.4 * dir[1],
            o[2] + 0.4 * dir[2],
        ];
        let [u, v] = camera.project(at[0], at[1], at[2]);
        assert!((u - 100.0).abs() < 1e-3 && (v - 50.0).abs() < 1e-3);
        assert!((at[2] - 0.2).abs() < 1e-6);
        // With fx ≠ fy, a rectangle's angle and width are the world's, not the image's.
        let g = Grasp::new(321.0, 238.0, 45.0, 10.0, 100.0);
        let pose = camera.grasp_pose_at_depth(&g, 0.5);
        let (dx, dy) = (
            100.0 * 0.5f32.sqrt() / 500.0 * 0.5,
            100.0 * 0.5f32.sqrt() / 520.0 * 0.5,
        );
        assert!((pose.opening_m - dx.hypot(dy)).abs() < 1e-6);
        assert!((pose.yaw_deg - dy.atan2(dx).to_degrees()).abs() < 1e-3);
        let info = camera.camera_info().unwrap();
        assert_eq!(
            info.k,
            [500.0, 0.0, 321.0, 0.0, 520.0, 238.0, 0.0, 0.0, 1.0]
        );
    }

    #[test]
    fn a_tilted_pinhole_looks_at_its_centre_and_maps_both_ways() {
        let camera = Camera {
            width_px: 640,
            height_px: 480,
            m_per_px: 0.001,
            center_m: [0.05, 0.02],
            height_m: 0.5,
            intrinsics: Some(Intrinsics {
                fx: 600.0,
                fy: 600.0,
                cx: 319.5,
                cy: 239.5,
            }),
            tilt_deg: 30.0,
        };
        // The principal point sees the look-at point on the table, 0.5 / cos 30° away.
        let d = camera.table_depth(319.5, 239.5).unwrap();
        assert!((d - 0.5 / 30f32.to_radians().cos()).abs() < 1e-5, "{d}");
        let [x, y] = camera.pixel_to_world(319.5, 239.5);
        assert!(
            (x - 0.05).abs() < 1e-5 && (y - 0.02).abs() < 1e-5,
            "{x} {y}"
        );
        // The image's up is the way the camera looks: further along +y.
        let [_, y_up] = camera.pixel_to_world(319.5, 100.0);
        assert!(y_up > y + 0.05);
        for &(u, v, z) in &[
            (10.0, 20.0, 0.0),
            (500.0, 400.0, 0.07),
            (319.5, 239.5, 0.03),
        ] {
            let (o, dir) = camera.ray(u, v);
            let k = (z - o[2]) / dir[2];
            let p: [f32; 3] = std::array::from_fn(|i| o[i] + k * dir[i]);
            let [u2, v2] = camera.project(p[0], p[1], p[2]);
            assert!(
                (u - u2).abs() < 1e-2 && (v - v2).abs() < 1e-2,
                "{u},{v} → {u2},{v2}"
            );
            assert!((camera.height_at(u, v, k) - z).abs() < 1e-5);
        }
        // A rectangle on the table becomes a grasp whose centre projects back onto its centre
        // and whose ends onto its ends (within a pixel: a world grasp is symmetric about its
        // centre, the perspective image of one is not).
        let g = Grasp::new(300.0, 200.0, 20.0, 15.0, 80.0);
        let pose = camera.grasp_pose(&g);
        let t = pose.yaw_deg.to_radians();
        let half = pose.opening_m / 2.0;
        let a = camera.world_to_pixel(pose.x_m - half * t.cos(), pose.y_m - half * t.sin());
        let b = camera.world_to_pixel(pose.x_m + half * t.cos(), pose.y_m + half * t.sin());
        let gt = g.theta_deg.to_radians();
        let want_a = [g.x - 40.0 * gt.cos(), g.y + 40.0 * gt.sin()];
        let want_b = [g.x + 40.0 * gt.cos(), g.y - 40.0 * gt.sin()];
        let c = camera.world_to_pixel(pose.x_m, pose.y_m);
        assert!(
            (c[0] - g.x).abs() < 1e-2 && (c[1] - g.y).abs() < 1e-2,
            "{c:?}"
        );
        for (got, want) in [(a, want_a), (b, want_b)] {
            assert!(
                (got[0] - want[0]).abs() < 1.0 && (got[1] - want[1]).abs() < 1.0,
                "{got:?} {want:?}"
            );
        }
        // The optical frame's quaternion turns +z (the view) to the optical axis.
        let (_, q) = camera.optical_frame();
        let [qx, qy, qz, qw] = q;
        // Rotate (0, 0, 1) by q.
        let v = [
            2.0 * (qx * qz + qw * qy),
            2.0 * (qy * qz - qw * qx),
            1.0 - 2.0 * (qx * qx + qy * qy),
        ];
        let s = 30f32.to_radians().sin();
        let c = 30f32.to_radians().cos();
        assert!(
            (v[0]).abs() < 1e-5 && (v[1] - s).abs() < 1e-5 && (v[2] + c).abs() < 1e-5,
            "{v:?}"
        );
    }
}
