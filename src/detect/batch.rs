//! Detection on image files: one image (with §5.2's crop and resize when asked), or every image of
//! a Cornell-format folder, writing the predictions format that `eval` reads.

use std::path::{Path, PathBuf};

use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use std::sync::atomic::{AtomicBool, Ordering};

use super::{DetectError, DetectInput, Detection, Detector, MakeDetector, PerWorker};
use crate::grasp::Grasp;
use crate::image_io::ImageIoError;
use crate::render::Camera;

#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error(transparent)]
    Image(#[from] ImageIoError),
    #[error("{}: {message}", path.display())]
    Input { path: PathBuf, message: String },
    #[error("{image}: {source}")]
    Detect { image: String, source: DetectError },
    #[error(transparent)]
    Detector(#[from] DetectError),
}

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

    /// The detector's input for this file: the image (cropped as asked), its depth, the camera;
    /// external detectors read the files themselves when nothing was cropped.
    pub fn input<'a>(
        &'a self,
        id: String,
        camera: Option<Camera>,
        rgb_path: &Path,
        depth_path: Option<&Path>,
    ) -> DetectInput<'a> {
        let whole = self.origin == (0.0, 0.0) && self.scale == 1.0;
        DetectInput {
            id,
            rgb: &self.rgb,
            depth: self.depth.as_deref().map(|d| (d, self.camera_height_m)),
            camera,
            rgb_path: whole.then(|| rgb_path.to_path_buf()),
            depth_path: depth_path.filter(|_| whole).map(Path::to_path_buf),
        }
    }
}

pub fn load(
    rgb_path: &Path,
    depth_path: Option<&Path>,
    camera: Option<&Camera>,
    pre: Preprocess,
) -> Result<Loaded, BatchError> {
    let rgb = crate::image_io::read_rgb(rgb_path)?;
    let depth = match depth_path {
        Some(p) => {
            let (w, h, d) = crate::image_io::read_depth(p)?;
            if (w, h) != rgb.dimensions() {
                return Err(BatchError::Input {
                    path: p.to_path_buf(),
                    message: format!(
                        "depth is {w}×{h} but the image is {}×{}",
                        rgb.width(),
                        rgb.height()
                    ),
                });
            }
            Some(d)
        }
        None => None,
    };
    let (w, h) = rgb.dimensions();
    let camera_height_m = match (camera, &depth) {
        (Some(c), _) => c.height_m,
        (None, Some(d)) => crate::image_io::border_depth(w, h, d),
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
        return Err(BatchError::Input {
            path: rgb_path.to_path_buf(),
            message: format!(
                "--crop {crop} does not fit the {w}×{h} image (and --resize must be positive)"
            ),
        });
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
pub fn folder_images(dir: &Path) -> Result<Vec<(PathBuf, Option<PathBuf>)>, BatchError> {
    let bad = |message: String| BatchError::Input {
        path: dir.to_path_buf(),
        message,
    };
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| bad(e.to_string()))?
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
        return Err(bad("no PNG images".into()));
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

/// How to detect on files: the camera (if known), §5.2's preprocessing, how many rectangles, and
/// the seed.
#[derive(Debug, Clone, Copy)]
pub struct Request<'a> {
    pub camera: Option<&'a Camera>,
    pub pre: Preprocess,
    pub k: usize,
    pub seed: u64,
}

/// Runs one detector per worker over `images`; results in input order, whatever the thread
/// count (each image's seed is the request's seed mixed with its index). The first failure
/// stops the images not yet started, so a broken detector is reported once.
pub fn detect_all(
    images: &[(PathBuf, Option<PathBuf>)],
    use_depth: bool,
    req: Request,
    make: MakeDetector,
    progress: &dyn crate::util::Progress,
) -> Result<Vec<ImageDetection>, BatchError> {
    progress.set_length(images.len() as u64);
    let workers = PerWorker::new(make);
    let failed = AtomicBool::new(false);
    let results: Vec<Option<Result<ImageDetection, BatchError>>> = images
        .par_iter()
        .enumerate()
        .map(|(i, (rgb_path, depth_path))| {
            if failed.load(Ordering::Relaxed) {
                return None;
            }
            let depth_path = depth_path.as_deref().filter(|_| use_depth);
            let one = Request {
                seed: crate::util::mix_seed(req.seed, i as u64),
                ..req
            };
            let found = workers
                .with(|det| detect_file(rgb_path, depth_path, one, det))
                .map_err(BatchError::from)
                .and_then(|r| r.map(|(found, _)| found));
            if found.is_err() {
                failed.store(true, Ordering::Relaxed);
            }
            progress.inc(1);
            Some(found)
        })
        .collect();
    results.into_iter().flatten().collect()
}

/// Detects on one image file: the prediction line in the file's pixels, and the detection itself
/// (in the detector's pixels, with the swarm's trace).
pub fn detect_file(
    rgb_path: &Path,
    depth_path: Option<&Path>,
    req: Request,
    det: &mut dyn Detector,
) -> Result<(ImageDetection, Detection), BatchError> {
    let loaded = load(rgb_path, depth_path, req.camera, req.pre)?;
    let name = rgb_path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let input = loaded.input(
        name.trim_end_matches(".png").to_string(),
        req.camera.copied(),
        rgb_path,
        depth_path,
    );
    let d: Detection =
        det.detect(&input, req.k, req.seed)
            .map_err(|source| BatchError::Detect {
                image: name.clone(),
                source,
            })?;
    let found = ImageDetection {
        image: name,
        grasps: d.grasps.iter().map(|g| loaded.to_file_pixels(g)).collect(),
        evaluations: d.evaluations,
        millis: d.millis,
    };
    Ok((found, d))
}

impl ImageDetection {
    /// The line of the predictions file `eval` reads.
    pub fn json_line(&self) -> String {
        serde_json::json!({"image": self.image, "grasps": self.grasps}).to_string() + "\n"
    }
}

/// The image at twice its size with the rectangles drawn: the best in red and blue, the rest in
/// yellow and grey.
pub fn overlay(rgb_path: &Path, grasps: &[Grasp]) -> Result<RgbImage, BatchError> {
    use crate::draw;
    let src = crate::image_io::read_rgb(rgb_path)?;
    let scale = 2u32;
    let mut img = image::imageops::resize(
        &src,
        src.width() * scale,
        src.height() * scale,
        image::imageops::FilterType::Nearest,
    );
    for (i, g) in grasps.iter().enumerate().rev() {
        let (jaw, open, width) = if i == 0 {
            (draw::RED, draw::BLUE, 2)
        } else {
            (draw::YELLOW, draw::GREY, 1)
        };
        draw::grasp(&mut img, g, scale as f32, jaw, open, width);
    }
    Ok(img)
}

/// The swarm's best score per iteration as a chart.
pub fn trace_chart(trace: &[crate::pso::TraceStep]) -> RgbImage {
    let points = trace
        .iter()
        .enumerate()
        .map(|(i, t)| (i as f32, t.gbest_score))
        .collect();
    crate::draw::line_chart(
        "PSO: best score per iteration",
        "iteration (initialisation rounds first)",
        "gbest score",
        &[crate::draw::Series {
            name: "gbest".into(),
            color: crate::draw::BLUE,
            points,
        }],
    )
}

/// What `detect` was asked to look at.
pub enum Target<'a> {
    /// One image, with its depth file if given.
    Image {
        rgb: &'a Path,
        depth: Option<&'a Path>,
    },
    /// Every image of a folder, each with its Cornell depth file when `use_depth`.
    Folder { dir: &'a Path, use_depth: bool },
}

/// `detect` on an image or a folder: the prediction lines, and for a single image the detection
/// itself (its swarm trace). Folders run on the current rayon pool, one detector per worker.
pub fn detect_target(
    target: Target,
    req: Request,
    make: MakeDetector,
    progress: &dyn crate::util::Progress,
) -> Result<(Vec<ImageDetection>, Option<Detection>), BatchError> {
    match target {
        Target::Folder { dir, use_depth } => {
            let images = folder_images(dir)?;
            let found = detect_all(&images, use_depth, req, make, progress)?;
            Ok((found, None))
        }
        Target::Image { rgb, depth } => {
            let mut det = make()?;
            let (one, d) = detect_file(rgb, depth, req, det.as_mut())?;
            Ok((vec![one], Some(d)))
        }
    }
}
