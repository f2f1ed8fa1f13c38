//! Detection on image files: one image (with §5.2's crop and resize when asked), or every image of
//! a Cornell-format folder, writing the predictions format that `eval` reads.

use std::path::{Path, PathBuf};

use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{DetectError, DetectInput, Detection, Detector};
use crate::grasp::Grasp;
use crate::render::Camera;

/// §5.2's preprocessing: a `crop`-pixel square at the image centre, resized to `resize`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preprocess {
    pub crop: Option<u32>,
    pub resize: u32,
}

/// An image ready for a detector, and how to map its rectangles back to the file's pixels.
pub struct Loaded {
    pub rgb: RgbImage,
    pub depth: Option<Vec<f32>>,
    /// Camera height above the table for the depth (from `camera.json`, else estimated from the
    /// depth at the image border, which is mostly table).
    pub camera_height_m: f32,
    pub origin: (f32, f32),
    pub scale: f32,
}

impl Loaded {
    pub fn to_file_pixels(&self, g: &Grasp) -> Grasp {
        g.uncrop_scale(self.origin.0, self.origin.1, self.scale)
    }
}

fn median(mut xs: Vec<f32>) -> f32 {
    xs.retain(|v| v.is_finite());
    xs.sort_by(f32::total_cmp);
    xs.get(xs.len() / 2).copied().unwrap_or(1.0)
}

pub fn load(
    rgb_path: &Path,
    depth_path: Option<&Path>,
    camera: Option<&Camera>,
    pre: Preprocess,
) -> Result<Loaded, String> {
    let rgb = image::open(rgb_path)
        .map_err(|e| format!("{}: cannot read the image: {e}", rgb_path.display()))?
        .to_rgb8();
    let depth = match depth_path {
        Some(p) => {
            let (w, h, d) = crate::cornell::read_depth(p).map_err(|e| e.to_string())?;
            if (w, h) != rgb.dimensions() {
                return Err(format!(
                    "{}: depth is {w}×{h} but the image is {}×{}",
                    p.display(),
                    rgb.width(),
                    rgb.height()
                ));
            }
            Some(d)
        }
        None => None,
    };
    let (w, h) = rgb.dimensions();
    let camera_height_m = match (camera, &depth) {
        (Some(c), _) => c.height_m,
        (None, Some(d)) => {
            let border: Vec<f32> = (0..(w * h) as usize)
                .filter(|i| {
                    let (u, v) = (*i as u32 % w, *i as u32 / w);
                    u < 4 || v < 4 || u + 4 >= w || v + 4 >= h
                })
                .map(|i| d[i])
                .collect();
            median(border)
        }
        (None, None) => 1.0,
    };
    // Without a crop the image is used as it is; `resize` applies to crops only.
    let Some(crop) = pre.crop else {
        return Ok(Loaded {
            rgb,
            depth,
            camera_height_m,
            origin: (0.0, 0.0),
            scale: 1.0,
        });
    };
    if crop == 0 || crop > w || crop > h || pre.resize == 0 {
        return Err(format!(
            "--crop {crop} does not fit the {w}×{h} image (and --resize must be positive)"
        ));
    }
    let (x0, y0) = ((w - crop) / 2, (h - crop) / 2);
    let cropped = image::imageops::crop_imm(&rgb, x0, y0, crop, crop).to_image();
    let scale = pre.resize as f32 / crop as f32;
    let resized = image::imageops::resize(
        &cropped,
        pre.resize,
        pre.resize,
        image::imageops::FilterType::Triangle,
    );
    let depth = depth.map(|d| {
        // Nearest sample: averaging depth across an object's edge invents heights.
        let n = pre.resize as usize;
        let mut out = vec![0.0f32; n * n];
        for v in 0..n {
            for u in 0..n {
                let su = (x0 as f32 + (u as f32 + 0.5) / scale) as u32;
                let sv = (y0 as f32 + (v as f32 + 0.5) / scale) as u32;
                out[v * n + u] = d[(sv.min(h - 1) * w + su.min(w - 1)) as usize];
            }
        }
        out
    });
    Ok(Loaded {
        rgb: resized,
        depth,
        camera_height_m,
        origin: (x0 as f32, y0 as f32),
        scale,
    })
}

/// One prediction line, with what `detect` measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ImageDetection {
    pub image: String,
    pub grasps: Vec<Grasp>,
    pub evaluations: usize,
    pub millis: f32,
}

/// Timing and effort over many images.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DetectStats {
    pub images: usize,
    pub median_ms: f32,
    pub p95_ms: f32,
    pub mean_evaluations: f32,
}

pub fn stats(d: &[ImageDetection]) -> DetectStats {
    let mut ms: Vec<f32> = d.iter().map(|x| x.millis).collect();
    ms.sort_by(f32::total_cmp);
    let q = |f: f32| {
        ms.get(((ms.len() as f32 - 1.0) * f).round() as usize)
            .copied()
            .unwrap_or(f32::NAN)
    };
    DetectStats {
        images: d.len(),
        median_ms: q(0.5),
        p95_ms: q(0.95),
        mean_evaluations: d.iter().map(|x| x.evaluations as f32).sum::<f32>()
            / d.len().max(1) as f32,
    }
}

/// The images of a folder, in name order: every `*r.png` (Cornell) or, failing that, every `.png`.
pub fn folder_images(dir: &Path) -> Result<Vec<(PathBuf, Option<PathBuf>)>, String> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    names.sort();
    let cornell: Vec<PathBuf> = names
        .iter()
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().ends_with("r.png"))
        })
        .cloned()
        .collect();
    let chosen = if cornell.is_empty() { names } else { cornell };
    if chosen.is_empty() {
        return Err(format!("{}: no PNG images", dir.display()));
    }
    Ok(chosen
        .into_iter()
        .map(|p| {
            let stem = p.to_string_lossy().trim_end_matches("r.png").to_string();
            let depth = ["d.tiff", "d.tif", "d.png"]
                .iter()
                .map(|s| PathBuf::from(format!("{stem}{s}")))
                .find(|d| d.is_file());
            (p, depth)
        })
        .collect())
}

/// Runs one detector per worker over `images`; results in input order, whatever the thread
/// count (each image's seed is `seed` mixed with its index).
#[allow(clippy::too_many_arguments)] // the folder run's settings, each used once
pub fn detect_all(
    images: &[(PathBuf, Option<PathBuf>)],
    use_depth: bool,
    camera: Option<&Camera>,
    pre: Preprocess,
    k: usize,
    seed: u64,
    make: &(dyn Fn() -> Result<Box<dyn Detector>, DetectError> + Sync),
    progress: &indicatif::ProgressBar,
) -> Result<Vec<ImageDetection>, String> {
    progress.set_length(images.len() as u64);
    let results: Vec<Result<ImageDetection, String>> = images
        .par_iter()
        .enumerate()
        .map_init(
            || make().map_err(|e| e.to_string()),
            |det, (i, (rgb_path, depth_path))| {
                let det = det.as_mut().map_err(|e| e.clone())?;
                let loaded = load(
                    rgb_path,
                    depth_path.as_deref().filter(|_| use_depth),
                    camera,
                    pre,
                )?;
                let name = rgb_path
                    .file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default();
                let input = DetectInput {
                    id: name.trim_end_matches(".png").to_string(),
                    rgb: &loaded.rgb,
                    depth: loaded.depth.as_deref().map(|d| (d, loaded.camera_height_m)),
                    camera: camera.copied(),
                    rgb_path: (pre.crop.is_none()).then(|| rgb_path.clone()),
                    depth_path: if pre.crop.is_none() && use_depth {
                        depth_path.clone()
                    } else {
                        None
                    },
                };
                let d: Detection = det
                    .detect(&input, k, crate::scene::suite::mix_seed(seed, i as u64))
                    .map_err(|e| format!("{name}: {e}"))?;
                progress.inc(1);
                Ok(ImageDetection {
                    image: name,
                    grasps: d.grasps.iter().map(|g| loaded.to_file_pixels(g)).collect(),
                    evaluations: d.evaluations,
                    millis: d.millis,
                })
            },
        )
        .collect();
    results.into_iter().collect()
}
