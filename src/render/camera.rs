//! The top-down orthographic camera and its pixel ↔ world mapping.

use serde::{Deserialize, Serialize};

use crate::grasp::{Grasp, GraspPose};
use crate::scene::CameraSpec;

/// An orthographic camera looking straight down (−Z) at the table.
///
/// Image coordinates are continuous with pixel centres at integers: pixel (u, v) — column u,
/// row v, origin top-left — covers [u − ½, u + ½) × [v − ½, v + ½). The image's right is world +x
/// and its up is world +y, so an angle measured anticlockwise in the image is the same yaw
/// measured anticlockwise about world +Z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub width_px: u32,
    pub height_px: u32,
    pub m_per_px: f32,
    /// World (x, y) seen at the image centre.
    pub center_m: [f32; 2],
    /// Height of the image plane above the table top (z = 0).
    pub height_m: f32,
}

impl From<&CameraSpec> for Camera {
    fn from(s: &CameraSpec) -> Self {
        Camera {
            width_px: s.width_px,
            height_px: s.height_px,
            m_per_px: s.m_per_px,
            center_m: s.center_m,
            height_m: s.height_m,
        }
    }
}

impl Camera {
    /// World (x, y) on the table under image point (u, v).
    pub fn pixel_to_world(&self, u: f32, v: f32) -> [f32; 2] {
        let cu = (self.width_px as f32 - 1.0) / 2.0;
        let cv = (self.height_px as f32 - 1.0) / 2.0;
        [
            self.center_m[0] + (u - cu) * self.m_per_px,
            self.center_m[1] - (v - cv) * self.m_per_px,
        ]
    }

    /// Image point (u, v) over world (x, y); the inverse of [`Self::pixel_to_world`].
    pub fn world_to_pixel(&self, x: f32, y: f32) -> [f32; 2] {
        let cu = (self.width_px as f32 - 1.0) / 2.0;
        let cv = (self.height_px as f32 - 1.0) / 2.0;
        [
            cu + (x - self.center_m[0]) / self.m_per_px,
            cv - (y - self.center_m[1]) / self.m_per_px,
        ]
    }

    /// A length in the table plane, metres to pixels.
    pub fn m_to_px(&self, m: f32) -> f32 {
        m / self.m_per_px
    }

    pub fn px_to_m(&self, px: f32) -> f32 {
        px * self.m_per_px
    }

    /// The world grasp of an image rectangle: centre through the camera mapping, θ as yaw (the
    /// camera keeps anticlockwise angles anticlockwise), opening `w` in metres.
    pub fn grasp_pose(&self, g: &Grasp) -> GraspPose {
        let [x, y] = self.pixel_to_world(g.x, g.y);
        GraspPose {
            x_m: x,
            y_m: y,
            yaw_deg: g.theta_deg,
            opening_m: self.px_to_m(g.w),
            fingertip_z_m: None,
        }
    }

    /// The image rectangle of a world grasp whose jaws are `jaw_m` wide: the inverse of
    /// [`Self::grasp_pose`] (a world grasp carries no jaw size, so the caller names it).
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
}

/// `camera.json`: the mapping plus a sentence saying how to use it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraFile {
    #[serde(flatten)]
    pub camera: Camera,
    pub convention: String,
    pub depth_png: String,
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
        CameraFile {
            camera,
            convention: "pixel (u, v) = (column, row), origin top-left, pixel centres at integers; \
                         x = center_m[0] + (u - (width_px - 1) / 2) * m_per_px; \
                         y = center_m[1] - (v - (height_px - 1) / 2) * m_per_px; table top at z = 0, Z up; \
                         image angles anticlockwise equal world yaw about +Z"
                .into(),
            depth_png: "16-bit grey, depth (distance from the camera plane) in units of 0.1 mm; 0 = no return; height above the table = height_m - depth".into(),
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
}
