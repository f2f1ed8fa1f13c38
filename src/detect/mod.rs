//! Stage 3: grasp detection on an image. A detector sees what a real robot's camera gives it (RGB,
//! depth where it asks for it, the camera mapping) and returns ranked rectangles.

pub mod batch;
pub mod external;
pub mod foreground;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::grasp::Grasp;
use crate::model::{Model, PatchSource};
use crate::pso::{self, PsoConfig, SearchSpace, TraceStep};
use crate::render::Camera;
pub use foreground::Foreground;

#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error(
        "unknown detector {0:?}: use pso-cnn, grid-cnn, antipodal, random or external:<command>"
    )]
    Unknown(String),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error("external detector `{command}`: {message}")]
    External { command: String, message: String },
    /// A [`CustomDetector`] failed (a Python callable raised, or returned something unusable).
    #[error("detector `{name}`: {message}")]
    Custom { name: String, message: String },
}

/// One image to detect on.
pub struct DetectInput<'a> {
    /// A name for the image (records, external detectors).
    pub id: String,
    pub rgb: &'a RgbImage,
    /// Depth in metres, row-major, with the camera's height above the table.
    pub depth: Option<(&'a [f32], f32)>,
    pub camera: Option<Camera>,
    /// Files holding the image (external detectors read them); written on demand if absent.
    pub rgb_path: Option<PathBuf>,
    pub depth_path: Option<PathBuf>,
}

impl<'a> DetectInput<'a> {
    /// What a detector may see of a rendered frame: its RGB, its depth with the camera's height,
    /// and the camera. This is the one place a frame becomes a detector's input, so the fairness
    /// rule holds by construction: the frame's instance mask and the world never reach a
    /// detector.
    pub fn from_frame(frame: &'a crate::render::Frame, id: String) -> DetectInput<'a> {
        DetectInput {
            id,
            rgb: &frame.rgb,
            depth: Some((&frame.depth_m, frame.camera.height_m)),
            camera: Some(frame.camera),
            rgb_path: None,
            depth_path: None,
        }
    }
}

impl DetectInput<'_> {
    /// Height above the table at each pixel (0 where there is no depth), when there is depth:
    /// the camera plane's height less the depth for a camera looking straight down, through the
    /// camera's own mapping for a tilted one.
    pub fn heights(&self) -> Option<Vec<f32>> {
        let (depth, camera_height_m) = self.depth?;
        let w = self.rgb.width().max(1) as usize;
        let tilted = self.camera.filter(|c| !c.is_top_down());
        Some(
            depth
                .iter()
                .enumerate()
                .map(|(i, &z)| {
                    if !(z.is_finite() && z > 0.0) {
                        return 0.0;
                    }
                    match tilted {
                        None => camera_height_m - z,
                        Some(c) => c.height_at((i % w) as f32, (i / w) as f32, z),
                    }
                })
                .collect(),
        )
    }
}

/// What a detector found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Best first, distinct (multigrasp), with scores where the detector has them.
    pub grasps: Vec<Grasp>,
    /// Rectangles the CNN scored.
    pub evaluations: usize,
    pub millis: f32,
    /// The swarm, iteration by iteration (pso-cnn only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TraceStep>,
}

pub trait Detector: Send {
    fn name(&self) -> String;
    /// Up to `k` ranked rectangles; `seed` drives any randomness.
    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        seed: u64,
    ) -> Result<Detection, DetectError>;
}

/// Makes a detector (one per worker).
pub type MakeDetector<'a> = &'a (dyn Fn() -> Result<Box<dyn Detector>, DetectError> + Sync);

/// A detector that is not one of the built-ins nor a process: one a library user implements
/// (the Python package's callables). `make` is called once per worker, as [`by_name`] is.
#[derive(Clone)]
pub struct CustomDetector {
    /// What reports and recordings call it.
    pub name: String,
    #[allow(clippy::type_complexity)]
    pub make: Arc<dyn Fn() -> Result<Box<dyn Detector>, DetectError> + Send + Sync>,
}

impl std::fmt::Debug for CustomDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CustomDetector")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

/// One detector per worker thread of the current rayon pool, each made when its worker first
/// needs one, so an external detector is one process per worker however the work is split
/// (rayon's `map_init` makes one per split: 16 processes for `--jobs 2` on 64 scenes).
pub struct PerWorker<'a> {
    make: MakeDetector<'a>,
    slots: Vec<Mutex<Option<Box<dyn Detector>>>>,
}

impl<'a> PerWorker<'a> {
    /// Slots for the pool this is called from.
    pub fn new(make: MakeDetector<'a>) -> Self {
        PerWorker {
            make,
            slots: (0..rayon::current_num_threads().max(1))
                .map(|_| Mutex::new(None))
                .collect(),
        }
    }

    /// `f` with this worker's detector. The detector leaves its slot while `f` runs: a worker that
    /// steals another task while it waits inside `f` (the CNN's batches run on the same pool)
    /// makes a second detector for that task instead of deadlocking on its own slot.
    pub fn with<R>(&self, f: impl FnOnce(&mut dyn Detector) -> R) -> Result<R, DetectError> {
        let i = rayon::current_thread_index().unwrap_or(0) % self.slots.len();
        let slot = &self.slots[i];
        let taken = slot.lock().unwrap_or_else(|p| p.into_inner()).take();
        let mut det = match taken {
            Some(d) => d,
            None => (self.make)()?,
        };
        let r = f(det.as_mut());
        let mut back = slot.lock().unwrap_or_else(|p| p.into_inner());
        if back.is_none() {
            *back = Some(det);
        }
        Ok(r)
    }
}

/// Settings shared by the detectors.
#[derive(Debug, Clone)]
pub struct DetectorSettings {
    /// The gripper's stroke in pixels: no opening exceeds it.
    pub max_opening_px: f32,
    pub pso: PsoConfig,
    /// Multigrasp thinning: rectangles closer than this and within `distinct_angle_deg` are one.
    pub distinct_px: f32,
    pub distinct_angle_deg: f32,
    /// Seconds an external detector may take per image.
    pub external_timeout_s: f32,
    /// New swarm particles open across the object under their jaws (else from its overall
    /// extent, as before).
    pub pso_openings_across: bool,
}

impl DetectorSettings {
    pub fn new(max_opening_px: f32) -> Self {
        DetectorSettings {
            max_opening_px,
            pso: PsoConfig::default(),
            distinct_px: 10.0,
            distinct_angle_deg: 25.0,
            external_timeout_s: 30.0,
            pso_openings_across: true,
        }
    }

    /// Multigrasp: the `k` best rectangles that differ from each other.
    pub fn distinct(&self, pool: &[Grasp], k: usize) -> Vec<Grasp> {
        pso::distinct_best(pool, k.max(1), self.distinct_px, self.distinct_angle_deg)
    }
}

impl Detection {
    /// A detection timed from `started`.
    pub fn since(
        started: Instant,
        grasps: Vec<Grasp>,
        evaluations: usize,
        trace: Vec<TraceStep>,
    ) -> Self {
        Detection {
            grasps,
            evaluations,
            millis: started.elapsed().as_secs_f32() * 1000.0,
            trace,
        }
    }
}

/// The built-in detectors and whether each needs a model; `external:<command>` runs any other.
pub const BUILT_IN: [(&str, bool); 4] = [
    ("pso-cnn", true),
    ("grid-cnn", true),
    ("antipodal", false),
    ("random", false),
];

/// Whether the detector of this name scores with the CNN (and so needs `--model`).
pub fn needs_model(name: &str) -> bool {
    BUILT_IN.iter().any(|&(n, m)| n == name && m)
}

/// Builds a detector from its name. The CNN detectors need `model`.
pub fn by_name(
    name: &str,
    model: Option<Arc<Model>>,
    settings: &DetectorSettings,
) -> Result<Box<dyn Detector>, DetectError> {
    let need_model = || {
        model.clone().ok_or_else(|| {
            DetectError::Model(crate::model::ModelError::File {
                path: PathBuf::from("models/graspingnet.safetensors"),
                message: format!("the {name} detector needs a model (--model)"),
            })
        })
    };
    Ok(match name {
        "pso-cnn" => Box::new(PsoCnn {
            model: need_model()?,
            settings: settings.clone(),
        }),
        "grid-cnn" => Box::new(GridCnn {
            model: need_model()?,
            settings: settings.clone(),
        }),
        "antipodal" => Box::new(Antipodal {
            settings: settings.clone(),
        }),
        "random" => Box::new(RandomOnObject {
            settings: settings.clone(),
        }),
        _ => match name.strip_prefix("external:") {
            Some(cmd) if !cmd.trim().is_empty() => Box::new(external::External::new(
                cmd,
                std::time::Duration::from_secs_f32(settings.external_timeout_s),
            )),
            _ => return Err(DetectError::Unknown(name.into())),
        },
    })
}

fn search_space(
    input: &DetectInput,
    fg: &Foreground,
    heights: Option<&[f32]>,
    settings: &DetectorSettings,
) -> SearchSpace {
    let parts: Vec<pso::Part> = fg
        .parts(heights, settings.max_opening_px)
        .into_iter()
        .map(|b| {
            let extent = |k: usize| {
                let (lo, hi) = b.pixels.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
                    (lo.min(p[k]), hi.max(p[k]))
                });
                hi - lo + 1.0
            };
            pso::Part {
                centre: b.centroid,
                extent_px: extent(0).max(extent(1)),
                pixels: if settings.pso_openings_across {
                    b.pixels
                } else {
                    Vec::new()
                },
            }
        })
        .collect();
    // In clutter the swarm moves at the scale of one thing, not of the whole pile.
    let extent_px = if parts.len() >= 2 {
        let mut e: Vec<f32> = parts.iter().map(|p| p.extent_px).collect();
        e.sort_by(f32::total_cmp);
        e[e.len() / 2]
    } else {
        fg.extent_px
    };
    SearchSpace {
        width: input.rgb.width() as f32,
        height: input.rgb.height() as f32,
        centre: fg.centroid,
        extent_px,
        max_opening_px: settings.max_opening_px,
        foreground: if settings.pso_openings_across {
            fg.pixel_centres()
        } else {
            Vec::new()
        },
        parts,
    }
}

fn patch_source(model: &Model, input: &DetectInput, heights: Option<&[f32]>) -> PatchSource {
    PatchSource::from_heights(input.rgb, heights, model.channels)
}

/// The CNN's probability for each rectangle; a model that fails is an error, never a score of 0.
fn cnn_scores(model: &Model, src: &PatchSource, gs: &[Grasp]) -> Result<Vec<f32>, DetectError> {
    let patches = src.patches_serial(gs);
    Ok(model.probabilities(&patches, gs.len())?)
}

/// The paper's detector: PSO proposes rectangles, the CNN scores them.
pub struct PsoCnn {
    pub model: Arc<Model>,
    pub settings: DetectorSettings,
}

impl Detector for PsoCnn {
    fn name(&self) -> String {
        "pso-cnn".into()
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        let heights = input.heights();
        let fg = Foreground::estimate(input.rgb, heights.as_deref());
        let src = patch_source(&self.model, input, heights.as_deref());
        let space = search_space(input, &fg, heights.as_deref(), &self.settings);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let model = &self.model;
        // The swarm takes plain scores; the first model failure is kept and ends the detection
        // with an error after the swarm returns.
        let mut failure: Option<DetectError> = None;
        let result = pso::optimise(&space, &self.settings.pso, &mut rng, &mut |gs| {
            if failure.is_some() {
                return vec![0.0; gs.len()];
            }
            cnn_scores(model, &src, gs).unwrap_or_else(|e| {
                failure = Some(e);
                vec![0.0; gs.len()]
            })
        });
        if let Some(e) = failure {
            return Err(e);
        }
        // Multigrasp: the best distinct rectangles among everything the swarm scored.
        let mut pool: Vec<Grasp> = result.personal_bests.clone();
        pool.extend(
            result
                .trace
                .iter()
                .flat_map(|t| t.particles.iter().copied()),
        );
        pool.push(result.best);
        let grasps = self.settings.distinct(&pool, k);
        Ok(Detection::since(
            started,
            grasps,
            result.evaluations,
            result.trace,
        ))
    }
}

/// The sliding-window baseline: the CNN over a coarse grid of positions, angles and openings on
/// and around the object.
pub struct GridCnn {
    pub model: Arc<Model>,
    pub settings: DetectorSettings,
}

impl Detector for GridCnn {
    fn name(&self) -> String {
        "grid-cnn".into()
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        _seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        let heights = input.heights();
        let fg = Foreground::estimate(input.rgb, heights.as_deref());
        let src = patch_source(&self.model, input, heights.as_deref());
        let e = fg.extent_px.max(8.0);
        let step = (e / 6.0).max(4.0);
        let mut grid = Vec::new();
        for iy in -3..=3 {
            for ix in -3..=3 {
                let (x, y) = (
                    fg.centroid[0] + ix as f32 * step,
                    fg.centroid[1] + iy as f32 * step,
                );
                if x < 0.0 || y < 0.0 || x > src.width as f32 - 1.0 || y > src.height as f32 - 1.0 {
                    continue;
                }
                for a in 0..12 {
                    for wf in [0.6f32, 0.9, 1.2] {
                        let w = (wf * e).clamp(10.0, self.settings.max_opening_px);
                        grid.push(Grasp::new(x, y, -90.0 + 15.0 * a as f32, 20.0, w));
                    }
                }
            }
        }
        let mut scored = Vec::with_capacity(grid.len());
        for chunk in grid.chunks(256) {
            let s = cnn_scores(&self.model, &src, chunk)?;
            scored.extend(chunk.iter().zip(s).map(|(g, s)| g.with_score(s)));
        }
        let grasps = self.settings.distinct(&scored, k);
        Ok(Detection::since(started, grasps, grid.len(), Vec::new()))
    }
}

/// A learning-free heuristic: across the foreground's short axis through its centre, opened a
/// little wider than its extent there; then turned 30° and 60° either way, narrowest first.
pub struct Antipodal {
    pub settings: DetectorSettings,
}

impl Detector for Antipodal {
    fn name(&self) -> String {
        "antipodal".into()
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        _seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        let heights = input.heights();
        let fg = Foreground::estimate(input.rgb, heights.as_deref());
        // Each separate thing in clutter; a single one as the whole foreground.
        let parts = fg.parts(heights.as_deref(), self.settings.max_opening_px);
        let blobs = if parts.len() >= 2 {
            parts
        } else {
            foreground::blobs(&fg.mask, fg.width)
                .into_iter()
                .take(1)
                .collect()
        };
        let mut out = Vec::new();
        for b in &blobs {
            for turn in [0.0f32, 30.0, -30.0, 60.0, -60.0, 90.0] {
                let theta = b.major_axis_deg + 90.0 + turn;
                let h = 20.0;
                if let Some((lo, hi)) =
                    crate::grasp::band_extent(&b.pixels, b.centroid, theta, h / 2.0)
                {
                    let t = theta.to_radians();
                    let mid = (lo + hi) / 2.0;
                    let c = [b.centroid[0] + mid * t.cos(), b.centroid[1] - mid * t.sin()];
                    let w = (hi - lo + 12.0).min(self.settings.max_opening_px);
                    let fits = hi - lo + 4.0 <= self.settings.max_opening_px;
                    // Narrow and fitting first.
                    let score = if fits {
                        1.0 - (hi - lo) / self.settings.max_opening_px
                    } else {
                        0.0
                    };
                    out.push(Grasp::new(c[0], c[1], theta, h, w).with_score(score.max(0.0)));
                }
            }
        }
        if out.is_empty() {
            out.push(Grasp::new(fg.centroid[0], fg.centroid[1], 0.0, 20.0, 40.0).with_score(0.0));
        }
        let grasps = pso::distinct_best(&out, k.max(1), 0.0, 1.0);
        Ok(Detection::since(started, grasps, 0, Vec::new()))
    }
}

/// The floor: a random rectangle on the foreground.
pub struct RandomOnObject {
    pub settings: DetectorSettings,
}

impl Detector for RandomOnObject {
    fn name(&self) -> String {
        "random".into()
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        let fg = Foreground::estimate(input.rgb, input.heights().as_deref());
        let on: Vec<usize> = fg
            .mask
            .iter()
            .enumerate()
            .filter(|(_, m)| **m != 0)
            .map(|(i, _)| i)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let grasps = (0..k.max(1))
            .map(|_| {
                let (x, y) = if on.is_empty() {
                    (fg.centroid[0], fg.centroid[1])
                } else {
                    let i = on[rng.random_range(0..on.len())] as u32;
                    ((i % fg.width) as f32, (i / fg.width) as f32)
                };
                let w = rng.random_range(0.3..1.0) * self.settings.max_opening_px;
                Grasp::new(x, y, rng.random_range(-90.0..90.0), 20.0, w)
            })
            .collect();
        Ok(Detection::since(started, grasps, 0, Vec::new()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Arch, Channels};

    /// A network built for RGB that is told its patches have depth: every forward pass fails.
    fn failing_model() -> Arc<Model> {
        let mut m = Model::new(Arch::Graspingnet, Channels::Rgb, 1).unwrap();
        m.channels = Channels::Rgbd;
        m.fast = None;
        Arc::new(m)
    }

    #[test]
    fn a_detector_whose_model_fails_raises_an_error_instead_of_scoring_zero() {
        let rgb = RgbImage::from_pixel(64, 64, image::Rgb([120, 120, 120]));
        let depth = vec![1.0f32; 64 * 64];
        let input = DetectInput {
            id: "t".into(),
            rgb: &rgb,
            depth: Some((&depth, 1.0)),
            camera: None,
            rgb_path: None,
            depth_path: None,
        };
        let settings = DetectorSettings::new(40.0);
        for name in ["pso-cnn", "grid-cnn"] {
            let mut det = by_name(name, Some(failing_model()), &settings).unwrap();
            let r = det.detect(&input, 3, 0);
            assert!(
                matches!(r, Err(DetectError::Model(_))),
                "{name}: {:?}",
                r.map(|d| d.grasps)
            );
        }
    }
}
