//! Where the object is, from what a real camera gives (docs/architecture.md's fairness rule): height above
//! the table from depth when there is depth, else colour distance from the table, whose colour is
//! estimated from the image border (the paper's grey-level histogram serves the same end).

use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::grasp::wrap_angle_deg;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Foreground {
    pub width: u32,
    pub height: u32,
    /// 1 on the object, 0 elsewhere, row-major.
    pub mask: Vec<u32>,
    pub pixels: usize,
    pub centroid: [f32; 2],
    /// Larger side of the foreground's bounding box, px.
    pub extent_px: f32,
}

/// Heights above this count as object when depth is given (m).
const MIN_HEIGHT_M: f32 = 0.004;

impl Foreground {
    /// The centres of the foreground's pixels.
    pub fn pixel_centres(&self) -> Vec<[f32; 2]> {
        self.mask
            .iter()
            .enumerate()
            .filter(|(_, &m)| m != 0)
            .map(|(i, _)| {
                [
                    (i as u32 % self.width) as f32,
                    (i as u32 / self.width) as f32,
                ]
            })
            .collect()
    }

    /// From heights above the table (from depth: [`DetectInput::heights`](super::DetectInput::heights)),
    /// if given; else from colour.
    pub fn estimate(rgb: &RgbImage, heights: Option<&[f32]>) -> Foreground {
        let (w, h) = (rgb.width(), rgb.height());
        let mask: Vec<u32> = match heights {
            Some(hs) if hs.len() == (w * h) as usize => {
                hs.iter().map(|&z| (z > MIN_HEIGHT_M) as u32).collect()
            }
            _ => colour_mask(rgb),
        };
        Foreground::from_mask(w, h, mask)
    }

    pub fn from_mask(width: u32, height: u32, mask: Vec<u32>) -> Foreground {
        let (mut n, mut su, mut sv) = (0usize, 0.0f64, 0.0f64);
        let (mut u0, mut v0, mut u1, mut v1) = (u32::MAX, u32::MAX, 0u32, 0u32);
        for (i, &m) in mask.iter().enumerate() {
            if m != 0 {
                let (u, v) = (i as u32 % width, i as u32 / width);
                n += 1;
                su += u as f64;
                sv += v as f64;
                u0 = u0.min(u);
                v0 = v0.min(v);
                u1 = u1.max(u);
                v1 = v1.max(v);
            }
        }
        let (centroid, extent_px) = if n == 0 {
            // Nothing found: search the whole image from its centre.
            (
                [(width as f32 - 1.0) / 2.0, (height as f32 - 1.0) / 2.0],
                width.min(height) as f32 / 2.0,
            )
        } else {
            (
                [(su / n as f64) as f32, (sv / n as f64) as f32],
                ((u1 - u0).max(v1 - v0) + 1) as f32,
            )
        };
        Foreground {
            width,
            height,
            mask,
            pixels: n,
            centroid,
            extent_px,
        }
    }
}

/// A height step between neighbouring pixels that separates two objects: one lying on or against
/// another (m).
pub const PART_EDGE_M: f32 = 0.015;
/// Regions smaller than this are specks (sensor noise, a sliver between two objects), not parts.
pub const MIN_PART_PX: usize = 30;

impl Foreground {
    /// The separate things in view, for detectors in clutter: the 8-connected regions of the
    /// foreground of at least [`MIN_PART_PX`] pixels, in raster order; a region wider than
    /// `max_opening_px` in every direction (touching objects, or one too big to hold) is cut
    /// further where the height steps by more than [`PART_EDGE_M`] (with heights). A single
    /// graspable object stays one part: a mug's rim and the floor inside it are one thing.
    pub fn parts(&self, heights: Option<&[f32]>, max_opening_px: f32) -> Vec<Blob> {
        let (w, h) = (self.width as usize, self.height as usize);
        let label = |keep: &dyn Fn(usize) -> bool, conn| {
            let img = image::GrayImage::from_fn(self.width, self.height, |u, v| {
                image::Luma([keep(v as usize * w + u as usize) as u8])
            });
            let labels =
                imageproc::region_labelling::connected_components(&img, conn, image::Luma([0u8]));
            blobs(labels.as_raw(), self.width)
                .into_iter()
                .filter(|b| b.pixels.len() >= MIN_PART_PX)
                .collect::<Vec<Blob>>()
        };
        use imageproc::region_labelling::Connectivity;
        let regions = label(&|i| self.mask[i] != 0, Connectivity::Eight);
        let Some(hs) = heights.filter(|hs| hs.len() == w * h) else {
            return regions;
        };
        let mut parts = Vec::new();
        for region in regions {
            if narrowest_width_px(&region.pixels) <= max_opening_px {
                parts.push(region);
                continue;
            }
            let inside: std::collections::HashSet<usize> = region
                .pixels
                .iter()
                .map(|p| p[1] as usize * w + p[0] as usize)
                .collect();
            let keep = |i: usize| -> bool {
                if !inside.contains(&i) {
                    return false;
                }
                let (u, v) = (i % w, i / w);
                let steps = |j: usize| self.mask[j] != 0 && (hs[j] - hs[i]).abs() > PART_EDGE_M;
                !((u > 0 && steps(i - 1))
                    || (u + 1 < w && steps(i + 1))
                    || (v > 0 && steps(i - w))
                    || (v + 1 < h && steps(i + w)))
            };
            let cut = label(&keep, Connectivity::Four);
            if cut.len() >= 2 {
                parts.extend(cut);
            } else {
                parts.push(region);
            }
        }
        parts
    }
}

/// The smallest extent of `pixels` over 36 directions, px (a rotating-calipers estimate).
fn narrowest_width_px(pixels: &[[f32; 2]]) -> f32 {
    (0..36)
        .map(|k| {
            let (s, c) = (k as f32 * 5.0).to_radians().sin_cos();
            let (lo, hi) = pixels.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
                let d = p[0] * c + p[1] * s;
                (lo.min(d), hi.max(d))
            });
            hi - lo + 1.0
        })
        .fold(f32::MAX, f32::min)
}

/// The pixels of one object in an image, with its principal axes.
#[derive(Debug, Clone)]
pub struct Blob {
    pub id: u32,
    /// Pixel centres (u, v).
    pub pixels: Vec<[f32; 2]>,
    pub centroid: [f32; 2],
    /// Image angle (degrees, anticlockwise) of the silhouette's long axis.
    pub major_axis_deg: f32,
}

/// Splits a label image (0 = background) into blobs, ordered by id.
pub fn blobs(labels: &[u32], width: u32) -> Vec<Blob> {
    let mut by_id: std::collections::BTreeMap<u32, Vec<[f32; 2]>> = Default::default();
    for (i, &id) in labels.iter().enumerate() {
        if id != 0 {
            let (u, v) = (i as u32 % width, i as u32 / width);
            by_id.entry(id).or_default().push([u as f32, v as f32]);
        }
    }
    by_id
        .into_iter()
        .map(|(id, pixels)| {
            let n = pixels.len() as f32;
            let cu = pixels.iter().map(|p| p[0]).sum::<f32>() / n;
            let cv = pixels.iter().map(|p| p[1]).sum::<f32>() / n;
            let (mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0);
            for p in &pixels {
                let (du, dv) = (p[0] - cu, p[1] - cv);
                suu += du * du;
                svv += dv * dv;
                suv += du * dv;
            }
            // Long axis of the covariance ellipse, in image (v down) coordinates; image angles
            // count anticlockwise, so v flips sign.
            let phi = 0.5 * (2.0 * suv).atan2(suu - svv);
            Blob {
                id,
                pixels,
                centroid: [cu, cv],
                major_axis_deg: wrap_angle_deg(-phi.to_degrees()),
            }
        })
        .collect()
}

/// Pixels whose colour is far from the table's. The table colour is the per-channel median of a
/// 4-pixel border; "far" is 6 median absolute deviations of the border's own distances, at least
/// 30 (of 255 per channel, summed).
fn colour_mask(rgb: &RgbImage) -> Vec<u32> {
    let (w, h) = (rgb.width(), rgb.height());
    let mut border = Vec::new();
    for v in 0..h {
        for u in 0..w {
            if u < 4 || v < 4 || u + 4 >= w || v + 4 >= h {
                border.push(rgb.get_pixel(u, v).0);
            }
        }
    }
    let median = |mut xs: Vec<f32>| {
        xs.sort_by(f32::total_cmp);
        xs.get(xs.len() / 2).copied().unwrap_or(0.0)
    };
    let table: Vec<f32> = (0..3)
        .map(|c| median(border.iter().map(|p| p[c] as f32).collect()))
        .collect();
    let dist = |p: [u8; 3]| -> f32 { (0..3).map(|c| (p[c] as f32 - table[c]).abs()).sum() };
    let mad = median(border.iter().map(|p| dist(*p)).collect());
    let threshold = (6.0 * mad).max(30.0);
    rgb.pixels()
        .map(|p| (dist(p.0) > threshold) as u32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_coloured_square_on_a_grey_table_is_found_from_colour_and_from_depth() {
        let rgb = RgbImage::from_fn(64, 64, |u, v| {
            if (20..40).contains(&u) && (10..30).contains(&v) {
                image::Rgb([200, 40, 40])
            } else {
                let n = ((u * 7 + v * 13) % 9) as u8;
                image::Rgb([200 + n, 200 + n, 195 + n])
            }
        });
        let f = Foreground::estimate(&rgb, None);
        assert_eq!(f.pixels, 400);
        assert_eq!(f.centroid, [29.5, 19.5]);
        assert_eq!(f.extent_px, 20.0);
        let heights: Vec<f32> = (0..64 * 64)
            .map(|i| {
                let (u, v) = (i % 64, i / 64);
                if (20..40).contains(&u) && (10..30).contains(&v) {
                    0.05
                } else {
                    0.0
                }
            })
            .collect();
        let g = Foreground::estimate(&rgb, Some(&heights));
        assert_eq!(g.mask, f.mask);
    }

    /// A 120 × 120 image with boxes of the given (u0..u1, v0..v1, height) drawn in order.
    fn heights_of(boxes: &[(u32, u32, u32, u32, f32)]) -> (Foreground, Vec<f32>) {
        let n = 120u32;
        let mut hs = vec![0.0f32; (n * n) as usize];
        for &(u0, u1, v0, v1, z) in boxes {
            for v in v0..v1 {
                for u in u0..u1 {
                    hs[(v * n + u) as usize] = z;
                }
            }
        }
        let mask = hs.iter().map(|&z| (z > MIN_HEIGHT_M) as u32).collect();
        (Foreground::from_mask(n, n, mask), hs)
    }

    #[test]
    fn parts_are_separate_things_and_one_graspable_object_stays_whole() {
        // Two boxes apart: two parts, whatever their heights.
        let (f, hs) = heights_of(&[(10, 30, 10, 30, 0.03), (60, 80, 60, 80, 0.03)]);
        assert_eq!(f.parts(Some(&hs), 80.0).len(), 2);
        // A mug seen from above: a rim 6 cm high around a floor 5 mm high, 40 px across, narrower
        // than the stroke: one thing.
        let (f, hs) = heights_of(&[(20, 60, 20, 60, 0.06), (26, 54, 26, 54, 0.005)]);
        assert_eq!(f.parts(Some(&hs), 80.0).len(), 1);
        // Two touching blocks, 50 and 20 mm high, 100 px together every way: cut at the step.
        let (f, hs) = heights_of(&[(10, 60, 10, 110, 0.05), (60, 110, 10, 110, 0.02)]);
        let parts = f.parts(Some(&hs), 80.0);
        assert_eq!(parts.len(), 2);
        assert!(parts[0].centroid[0] < 60.0 && parts[1].centroid[0] > 60.0);
        // The same at one height: nothing tells them apart, one part.
        let (f, hs) = heights_of(&[(10, 60, 10, 110, 0.05), (60, 110, 10, 110, 0.05)]);
        assert_eq!(f.parts(Some(&hs), 80.0).len(), 1);
        // Without depth only the gaps separate.
        let (f, _) = heights_of(&[(10, 60, 10, 110, 0.05), (60, 110, 10, 110, 0.02)]);
        assert_eq!(f.parts(None, 80.0).len(), 1);
    }
}
