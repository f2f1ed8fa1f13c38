//! The CNN's input (§5.2 of the paper): a grasp rectangle's region, turned so that its opening axis
//! is horizontal, zero-filled above and below to a square, scaled to 24×24.
//!
//! Rotation, crop and scaling are one bilinear resampling: output pixel (i, j) reads the image at
//! the rectangle centre + s·(opening axis) + t·(jaw axis), with (s, t) the pixel's place in the
//! square. The same code serves training and the detectors.

use image::RgbImage;
use rayon::prelude::*;

use crate::grasp::Grasp;

/// Patch side in pixels.
pub const PATCH: usize = 24;

/// Channels a patch carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channels {
    /// The paper's input.
    Rgb,
    /// RGB plus height above the table (from depth) as a fourth channel.
    Rgbd,
    /// The paper's RGB, plus the same square at twice the side without the mask: what lies
    /// beyond the jaws and the rectangle's ends (the rest of the object, its neighbours).
    RgbContext,
}

/// How much wider than the rectangle's square the context channels look.
const CONTEXT_SCALE: f32 = 2.0;

impl Channels {
    /// Channels of a patch.
    pub fn count(self) -> usize {
        match self {
            Channels::Rgb => 3,
            Channels::Rgbd => 4,
            Channels::RgbContext => 6,
        }
    }

    /// Channels of the image patches are read from.
    fn planes(self) -> usize {
        match self {
            Channels::Rgbd => 4,
            Channels::Rgb | Channels::RgbContext => 3,
        }
    }
}

/// An image ready for patch extraction: planar channels in [-0.5, 0.5] (zero-filled areas read
/// as 0, i.e. black is -0.5 and the fill is mid-grey, so that the net sees where the
/// rectangle ends).
#[derive(Debug, Clone)]
pub struct PatchSource {
    pub width: usize,
    pub height: usize,
    pub channels: Channels,
    planes: Vec<f32>,
}

/// Heights above the table are scaled by this before they join the colour channels.
const HEIGHT_SCALE_PER_M: f32 = 5.0;

impl PatchSource {
    /// From an RGB image and, for [`Channels::Rgbd`], heights above the table per pixel (0 where
    /// there is no depth).
    pub fn from_heights(
        rgb: &RgbImage,
        heights: Option<&[f32]>,
        channels: Channels,
    ) -> PatchSource {
        PatchSource::build(rgb, channels, |i| {
            heights.and_then(|hs| hs.get(i)).map(|&h| h.max(0.0))
        })
    }

    /// From an RGB image and, for [`Channels::Rgbd`], its depth in metres with the camera height
    /// (height above the table = camera height − depth).
    pub fn new(rgb: &RgbImage, depth: Option<(&[f32], f32)>, channels: Channels) -> PatchSource {
        PatchSource::build(rgb, channels, |i| {
            depth.and_then(|(d, camera_height)| {
                d.get(i).map(|&z| {
                    if z > 0.0 {
                        (camera_height - z).max(0.0)
                    } else {
                        0.0
                    }
                })
            })
        })
    }

    /// `height_of(i)`: pixel i's height above the table, where known.
    fn build(
        rgb: &RgbImage,
        channels: Channels,
        height_of: impl Fn(usize) -> Option<f32>,
    ) -> PatchSource {
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let n = w * h;
        let mut planes = vec![0.0f32; n * channels.planes()];
        for (i, p) in rgb.pixels().enumerate() {
            for c in 0..3 {
                planes[c * n + i] = p.0[c] as f32 / 255.0 - 0.5;
            }
        }
        if channels == Channels::Rgbd {
            for i in 0..n {
                if let Some(above) = height_of(i) {
                    planes[3 * n + i] = (above * HEIGHT_SCALE_PER_M).min(1.0) - 0.5;
                }
            }
        }
        PatchSource {
            width: w,
            height: h,
            channels,
            planes,
        }
    }

    fn sample(&self, c: usize, x: f32, y: f32) -> f32 {
        // Bilinear, with pixel centres at integers; outside the image reads as the fill value.
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let plane = &self.planes[c * self.width * self.height..(c + 1) * self.width * self.height];
        let at = |xi: i64, yi: i64| -> f32 {
            if xi < 0 || yi < 0 || xi >= self.width as i64 || yi >= self.height as i64 {
                0.0
            } else {
                plane[yi as usize * self.width + xi as usize]
            }
        };
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Writes the patch of `g` into `out` (channels × 24 × 24, planar).
    pub fn patch_into(&self, g: &Grasp, out: &mut [f32]) {
        let side = g.w.max(g.h).max(1.0);
        let [ax, ay] = g.opening_axis();
        // The jaw axis, pointing down the patch: the opening axis turned +90° in image
        // coordinates.
        let (nx, ny) = (-ay, ax);
        let step = side / PATCH as f32;
        let nc = self.channels.planes();
        for i in 0..PATCH {
            let t = (i as f32 + 0.5) * step - side / 2.0;
            for j in 0..PATCH {
                let s = (j as f32 + 0.5) * step - side / 2.0;
                let inside = t.abs() <= g.h / 2.0 && s.abs() <= g.w / 2.0;
                let (x, y) = (g.x + s * ax + t * nx, g.y + s * ay + t * ny);
                for c in 0..nc {
                    out[(c * PATCH + i) * PATCH + j] =
                        if inside { self.sample(c, x, y) } else { 0.0 };
                }
                if self.channels == Channels::RgbContext {
                    let (s, t) = (s * CONTEXT_SCALE, t * CONTEXT_SCALE);
                    let (x, y) = (g.x + s * ax + t * nx, g.y + s * ay + t * ny);
                    for c in 0..3 {
                        out[((3 + c) * PATCH + i) * PATCH + j] = self.sample(c, x, y);
                    }
                }
            }
        }
    }

    /// The patches of many rectangles, one after another (N × C × 24 × 24), on this thread
    /// (detectors run one per worker).
    pub fn patches_serial(&self, grasps: &[Grasp]) -> Vec<f32> {
        let len = self.channels.count() * PATCH * PATCH;
        let mut out = vec![0.0f32; grasps.len() * len];
        for (o, g) in out.chunks_mut(len).zip(grasps) {
            self.patch_into(g, o);
        }
        out
    }

    /// The patches of many rectangles, one after another (N × C × 24 × 24), in parallel.
    pub fn patches(&self, grasps: &[Grasp]) -> Vec<f32> {
        let len = self.channels.count() * PATCH * PATCH;
        let mut out = vec![0.0f32; grasps.len() * len];
        out.par_chunks_mut(len)
            .zip(grasps.par_iter())
            .for_each(|(o, g)| self.patch_into(g, o));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A white 40×10 bar at 30° on black, centred at (50, 50).
    fn bar_image() -> RgbImage {
        let g = Grasp::new(50.0, 50.0, 30.0, 10.0, 40.0);
        let [ax, ay] = g.opening_axis();
        RgbImage::from_fn(100, 100, |u, v| {
            let (dx, dy) = (u as f32 - 50.0, v as f32 - 50.0);
            let (s, t) = (dx * ax + dy * ay, -dx * ay + dy * ax);
            if s.abs() < 20.0 && t.abs() < 5.0 {
                image::Rgb([255, 255, 255])
            } else {
                image::Rgb([0, 0, 0])
            }
        })
    }

    #[test]
    fn a_rectangle_on_a_bar_gives_a_horizontal_band() {
        let src = PatchSource::new(&bar_image(), None, Channels::Rgb);
        // Slightly larger than the bar: opening 48, jaw 20, at the bar's angle.
        let g = Grasp::new(50.0, 50.0, 30.0, 20.0, 48.0);
        let mut p = vec![0.0; 3 * PATCH * PATCH];
        src.patch_into(&g, &mut p);
        // Square side 48 px → 2 px per patch pixel: the jaw band (20 px) is rows 7..17, the bar
        // (10 px tall, 40 wide) rows 9.5..14.5 and columns 2..22.
        let at = |i: usize, j: usize| p[i * PATCH + j];
        assert_eq!(at(2, 12), 0.0, "zero fill above the jaws");
        assert_eq!(at(21, 12), 0.0, "zero fill below the jaws");
        assert!((at(12, 12) - 0.5).abs() < 1e-3, "bar centre is white");
        assert!((at(12, 6) - 0.5).abs() < 1e-3, "bar runs horizontally");
        assert!(
            (at(8, 12) + 0.5).abs() < 1e-3,
            "black beside the bar, inside the jaws"
        );
        assert!((at(12, 23) + 0.5).abs() < 1e-3, "black past the bar's end");
        // Turned 90°, the bar crosses the patch vertically instead.
        let across = Grasp::new(50.0, 50.0, 30.0 - 90.0, 48.0, 48.0);
        src.patch_into(&across, &mut p);
        assert!((p[3 * PATCH + 12] - 0.5).abs() < 1e-3 && (p[12 * PATCH + 3] + 0.5).abs() < 1e-3);
        // The batched call gives the same patches.
        let both = src.patches(&[g, across]);
        assert_eq!(&both[3 * PATCH * PATCH..], &p[..]);
    }

    #[test]
    fn context_channels_see_past_the_rectangle_unmasked() {
        let img = bar_image();
        let ctx = PatchSource::new(&img, None, Channels::RgbContext);
        let plain = PatchSource::new(&img, None, Channels::Rgb);
        // Opening 20, jaws 10, on the bar's middle: the bar (40 long) runs past its ends.
        let g = Grasp::new(50.0, 50.0, 30.0, 10.0, 20.0);
        let mut p = vec![0.0; 6 * PATCH * PATCH];
        let mut q = vec![0.0; 3 * PATCH * PATCH];
        ctx.patch_into(&g, &mut p);
        plain.patch_into(&g, &mut q);
        assert_eq!(
            &p[..3 * PATCH * PATCH],
            &q[..],
            "the first three are the paper's patch"
        );
        let at = |c: usize, i: usize, j: usize| p[(c * PATCH + i) * PATCH + j];
        // Context: a 40 px square, 5/3 px per patch pixel; the bar spans all its columns (40 px
        // long) and rows 9..15 (10 px tall).
        assert!(
            (at(3, 12, 1) - 0.5).abs() < 1e-3,
            "the bar beyond the rectangle's end"
        );
        assert!(
            (at(3, 2, 12) + 0.5).abs() < 1e-3,
            "black above the jaws, not zero fill"
        );
        assert_eq!(at(0, 2, 12), 0.0, "the paper's channels stay masked there");
    }
}
