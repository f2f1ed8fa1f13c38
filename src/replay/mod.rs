//! Looking into a recording from the command line: the trials it holds, one trial as pictures
//! (drawn from what was recorded, never re-simulated), and re-running every trial from what the
//! file says to check that it still comes out the same, bit for bit.

pub mod paint;

use std::path::{Path, PathBuf};

use foxglove::messages::{CompressedImage, ImageAnnotations, SceneUpdate};
use foxglove::Decode;
use image::{Rgb, RgbImage};
use rayon::prelude::*;
use serde::Serialize;

use crate::draw;
use crate::gripper::Gripper;
use crate::physics::world::ObjectPose;
use crate::record::read::Recording;
use crate::record::{PsoMessage, Topic, TrialRecord};
use crate::scene::{MeshCache, Suite};
use crate::trial::Outcome;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    #[error("{path}: {message}")]
    Bad { path: PathBuf, message: String },
    #[error("cannot write {path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// One line of `--list`.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRow {
    /// 1-based, as `--trial` takes it.
    pub trial: usize,
    pub scene: String,
    pub detector: String,
    /// The executed grasp's rank, numbered as `report.json` and the run's summary number it: 0 is
    /// the detector's best rectangle.
    pub rank: usize,
    /// The attempt's place in a clearing round (1 first), for rounds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attempt: Option<usize>,
    /// The trial's rectangle was not judged: the recording had no ground truth for it.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub no_ground_truth: bool,
    pub success: bool,
    pub reason: crate::trial::Reason,
    /// The rectangle metric; none for a grasp given in world coordinates.
    pub iou: Option<f32>,
    pub angle_err_deg: Option<f32>,
    pub rectangle_pass: Option<bool>,
    pub sim_time_s: f32,
    pub wall_ms: f32,
    /// Where the trial ends on the recording's log-time axis.
    pub log_time_s: f64,
    /// Under uncertainty: the grasp's p over its samples, and how many there were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p_success: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
}

/// The trials of a recording with where they end in log time.
fn trials_with_times(rec: &Recording) -> Result<Vec<(u64, TrialRecord)>, ReplayError> {
    let times: Vec<u64> = rec.on(Topic::Trial.name()).map(|m| m.log_time_ns).collect();
    Ok(times.into_iter().zip(rec.trials()?).collect())
}

pub fn list(rec: &Recording) -> Result<Vec<TrialRow>, ReplayError> {
    Ok(trials_with_times(rec)?
        .into_iter()
        .enumerate()
        .map(|(i, (t, r))| TrialRow {
            trial: i + 1,
            scene: r.scene,
            detector: r.detector,
            rank: r.rank,
            attempt: r.attempt.map(|a| a + 1),
            no_ground_truth: r.grasp.is_some() && r.rectangle.is_none(),
            success: r.outcome.success,
            reason: r.outcome.reason,
            iou: r.rectangle.map(|x| x.max_iou),
            angle_err_deg: r.rectangle.map(|x| x.angle_err_deg),
            rectangle_pass: r.rectangle.map(|x| x.pass),
            sim_time_s: r.outcome.sim_time_s,
            wall_ms: r.outcome.wall_ms,
            log_time_s: t as f64 * 1e-9,
            p_success: r.robustness.as_ref().map(|x| x.p_success),
            samples: r.robustness.as_ref().map(|x| x.samples),
        })
        .collect())
}

/// `s` in at most `width` characters: a longer one keeps its end (an external detector's
/// script name, a scene's number) after an ellipsis, so the columns stay in line.
fn fit(s: &str, width: usize) -> String {
    let n = s.chars().count();
    if n <= width {
        return s.to_string();
    }
    let tail: String = s.chars().skip(n + 1 - width).collect();
    format!("…{tail}")
}

pub fn list_table(rows: &[TrialRow]) -> String {
    let sampled = rows.iter().any(|r| r.p_success.is_some());
    let mut s = format!(
        "{:>5}  {:<24} {:<16} {:>4}  {:<8} {:<18} {:<18} {:>7} {:>8} {:>9}{}\n",
        "trial",
        "scene",
        "detector",
        "rank",
        "outcome",
        "reason",
        format!("{:>5} {:>6} {:<5}", "IoU", "angle", "rect"),
        "sim s",
        "wall ms",
        "log s",
        if sampled { "  p (samples)" } else { "" }
    );
    for r in rows {
        let judged = match (r.iou, r.angle_err_deg, r.rectangle_pass) {
            (Some(iou), Some(angle), Some(pass)) => format!(
                "{iou:>5.2} {angle:>6.1} {:<5}",
                if pass { "pass" } else { "fail" }
            ),
            _ if r.no_ground_truth => "no ground truth".into(),
            _ => format!("{:>5} {:>6} {:<5}", "-", "-", "-"),
        };
        let p = match (r.p_success, r.samples) {
            (Some(p), Some(n)) => format!("  {p:.2} ({n})"),
            _ if sampled => "  -".into(),
            _ => String::new(),
        };
        s += &format!(
            "{:>5}  {:<24} {:<16} {:>4}  {:<8} {:<18} {:<18} {:>7.2} {:>8.1} {:>9.2}{p}\n",
            r.trial,
            fit(
                &match r.attempt {
                    Some(a) => format!("{} try {a}", r.scene),
                    None => r.scene.clone(),
                },
                24
            ),
            fit(&r.detector, 16),
            r.rank,
            if r.success { "held" } else { "failed" },
            serde_json::to_value(r.reason)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            judged,
            r.sim_time_s,
            r.wall_ms,
            r.log_time_s
        );
    }
    s
}

/// The messages that belong to one trial: its scene's image and annotations, the swarm, and the
/// world from the trial's start to its end.
struct TrialSpan<'a> {
    record: TrialRecord,
    image: Option<&'a crate::record::read::Message>,
    annotations: Option<&'a crate::record::read::Message>,
    pso: Vec<PsoMessage>,
    world: Vec<SceneUpdate>,
    world_times_ns: Vec<u64>,
}

fn span(rec: &Recording, n: usize) -> Result<TrialSpan<'_>, ReplayError> {
    span_among(rec, &trials_with_times(rec)?, n)
}

/// [`span`] with the recording's trials already read (reading them is the costly part).
fn span_among<'a>(
    rec: &'a Recording,
    trials: &[(u64, TrialRecord)],
    n: usize,
) -> Result<TrialSpan<'a>, ReplayError> {
    let bad = |message: String| ReplayError::Bad {
        path: rec.path.clone(),
        message,
    };
    if n == 0 || n > trials.len() {
        return Err(bad(format!(
            "there is no trial {n}: the recording holds {} (see --list)",
            trials.len()
        )));
    }
    let (end, record) = trials[n - 1].clone();
    let image = rec
        .on(Topic::CameraRgb.name())
        .filter(|m| m.log_time_ns <= end)
        .last();
    let scene_start = image.map_or(0, |m| m.log_time_ns);
    let previous_end = if n >= 2 { trials[n - 2].0 } else { 0 };
    let start = scene_start.max(previous_end);
    // The annotations at the trial's end show the executed rectangle's outcome.
    let annotations = rec
        .on(Topic::Annotations.name())
        .filter(|m| m.log_time_ns <= end && m.log_time_ns >= scene_start)
        .last();
    let pso = rec
        .on(Topic::Pso.name())
        .filter(|m| m.log_time_ns >= scene_start && m.log_time_ns <= end)
        .filter_map(|m| serde_json::from_slice::<PsoMessage>(&m.data).ok())
        .filter(|p| p.scene == record.scene)
        .collect();
    let mut world = Vec::new();
    let mut world_times_ns = Vec::new();
    for m in rec.on(Topic::World.name()) {
        if m.log_time_ns > start && m.log_time_ns <= end {
            let u = SceneUpdate::decode(m.data.as_slice())
                .map_err(|e| bad(format!("a /world message does not decode: {e}")))?;
            world.push(u);
            world_times_ns.push(m.log_time_ns);
        }
    }
    Ok(TrialSpan {
        record,
        image,
        annotations,
        pso,
        world,
        world_times_ns,
    })
}

/// What `--export` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct Exported {
    pub annotated: Option<PathBuf>,
    pub pso_plot: Option<PathBuf>,
    pub frames: Vec<PathBuf>,
    pub gif: Option<PathBuf>,
}

const VIEW_PX: u32 = 320;

/// Trial `n` (1-based) as pictures in `dir`: `annotated.png`, `pso.png` (when the detector was
/// the swarm), `frames/frame_NNNN.png` (side and top views) and `trial.gif`.
pub fn export(rec: &Recording, n: usize, dir: &Path) -> Result<Exported, ReplayError> {
    let sp = span(rec, n)?;
    let write_err = |path: &Path, message: String| ReplayError::Write {
        path: path.into(),
        message,
    };
    std::fs::create_dir_all(dir.join("frames")).map_err(|e| write_err(dir, e.to_string()))?;
    let mut out = Exported {
        annotated: None,
        pso_plot: None,
        frames: Vec::new(),
        gif: None,
    };
    let bad = |message: String| ReplayError::Bad {
        path: rec.path.clone(),
        message,
    };
    if let Some(m) = sp.image {
        let rgb = decode_rgb(rec, m)?;
        // Drawn after scaling, so that lines keep their recorded thickness.
        let scale = 3;
        let mut big = image::imageops::resize(
            &rgb,
            rgb.width() * scale,
            rgb.height() * scale,
            image::imageops::FilterType::Nearest,
        );
        if let Some(a) = sp.annotations {
            let a = ImageAnnotations::decode(a.data.as_slice())
                .map_err(|e| bad(format!("/grasp/annotations does not decode: {e}")))?;
            draw_annotations(&mut big, &a, scale as f32);
        }
        let path = dir.join("annotated.png");
        crate::image_io::write_png(&path, &big).map_err(|e| write_err(&path, e.to_string()))?;
        out.annotated = Some(path);
    }
    if !sp.pso.is_empty() {
        let mean = |p: &PsoMessage| {
            let scores: Vec<f32> = p.step.particles.iter().filter_map(|g| g.score).collect();
            (!scores.is_empty()).then(|| scores.iter().sum::<f32>() / scores.len() as f32)
        };
        let mut series = vec![draw::Series {
            name: "swarm best score".into(),
            color: draw::BLUE,
            points: sp
                .pso
                .iter()
                .map(|p| (p.iteration as f32, p.step.gbest_score))
                .collect(),
        }];
        let means: Vec<(f32, f32)> = sp
            .pso
            .iter()
            .filter_map(|p| mean(p).map(|m| (p.iteration as f32, m)))
            .collect();
        if !means.is_empty() {
            series.push(draw::Series {
                name: "mean particle score".into(),
                color: draw::RED,
                points: means,
            });
        }
        let chart = draw::line_chart(
            &format!("PSO on {}", sp.record.scene),
            "iteration (initialisation rounds first)",
            "best CNN score",
            &series,
        );
        let path = dir.join("pso.png");
        crate::image_io::write_png(&path, &chart).map_err(|e| write_err(&path, e.to_string()))?;
        out.pso_plot = Some(path);
    }
    let refs: Vec<&SceneUpdate> = sp.world.iter().collect();
    let top = paint::window(&refs, paint::View::Top, "table");
    let side = paint::window(&refs, paint::View::Side, "table");
    let t0 = sp.world_times_ns.first().copied().unwrap_or(0);
    let mut gif_frames = Vec::new();
    for (k, (u, t)) in sp.world.iter().zip(&sp.world_times_ns).enumerate() {
        let mut frame = RgbImage::from_pixel(2 * VIEW_PX + 10, VIEW_PX + 24, draw::WHITE);
        image::imageops::replace(
            &mut frame,
            &paint::paint(u, paint::View::Side, side, VIEW_PX),
            0,
            24,
        );
        image::imageops::replace(
            &mut frame,
            &paint::paint(u, paint::View::Top, top, VIEW_PX),
            VIEW_PX as i64 + 10,
            24,
        );
        let label = format!(
            "{}  rank {}  t = {:.2} s   side | top",
            sp.record.scene,
            sp.record.rank,
            (*t - t0) as f64 * 1e-9
        );
        draw::text(&mut frame, 4, 6, &label, draw::BLACK, 1);
        let path = dir.join("frames").join(format!("frame_{k:04}.png"));
        crate::image_io::write_png(&path, &frame).map_err(|e| write_err(&path, e.to_string()))?;
        out.frames.push(path);
        gif_frames.push(frame);
    }
    if !gif_frames.is_empty() {
        let path = dir.join("trial.gif");
        write_gif(&path, &gif_frames).map_err(|e| write_err(&path, e))?;
        out.gif = Some(path);
    }
    Ok(out)
}

/// What the review page shows of one scene from its recording.
pub struct ScenePictures {
    /// The camera image the detector saw.
    pub image: Option<RgbImage>,
    /// The key moments of the scene's first executed grasp ([`key_frames`]).
    pub strip: Option<RgbImage>,
}

/// The indices of a trial's key moments among its frames, named: the start, the gripper at its
/// lowest (closed on what it grips: it closes without moving down), its highest after that
/// (lifted), and the end (after the hold). A trial that stopped early keeps the moments it had.
fn key_moments(heights: &[Option<f64>]) -> Vec<(usize, &'static str)> {
    let n = heights.len();
    if n == 0 {
        return Vec::new();
    }
    let h: Vec<f64> = heights.iter().map(|h| h.unwrap_or(0.0)).collect();
    let lowest = h.iter().copied().fold(f64::INFINITY, f64::min);
    // Still within half a millimetre of the lowest: closing and letting the grip settle.
    let first_low = h.iter().position(|&v| v <= lowest + 5e-4).unwrap_or(0);
    let closed = (first_low..n)
        .take_while(|&k| h[k] <= lowest + 5e-4)
        .last()
        .unwrap_or(first_low);
    let highest = h[closed..]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let lifted = (closed..n)
        .find(|&k| h[k] >= highest - 5e-4)
        .unwrap_or(n - 1);
    let mut out: Vec<(usize, &'static str)> = Vec::new();
    for (k, name) in [
        (0, "start"),
        (closed, "closed"),
        (lifted, "lifted"),
        (n - 1, "end"),
    ] {
        if out.last().is_none_or(|&(j, _)| k > j) {
            out.push((k, name));
        }
    }
    out
}

/// Trial `n` (1-based) at its key moments, side views of `size` pixels two to a row, each
/// labelled with its moment and time.
pub fn key_frames(rec: &Recording, n: usize, size: u32) -> Result<RgbImage, ReplayError> {
    Ok(key_moment_strip(&span(rec, n)?, size))
}

fn key_moment_strip(sp: &TrialSpan, size: u32) -> RgbImage {
    let refs: Vec<&SceneUpdate> = sp.world.iter().collect();
    let heights: Vec<Option<f64>> = refs.iter().map(|u| paint::robot_top_m(u)).collect();
    let moments = key_moments(&heights);
    let side = paint::window(&refs, paint::View::Side, "table");
    let label_h = 14;
    let cols = (moments.len() as u32).clamp(1, 2);
    let rows = (moments.len() as u32).div_ceil(2).max(1);
    let mut strip = RgbImage::from_pixel(cols * size, rows * (size + label_h), draw::WHITE);
    let t0 = sp.world_times_ns.first().copied().unwrap_or(0);
    for (i, &(k, name)) in moments.iter().enumerate() {
        let (x, y) = ((i as u32 % 2) * size, (i as u32 / 2) * (size + label_h));
        image::imageops::replace(
            &mut strip,
            &paint::paint(refs[k], paint::View::Side, side, size),
            x as i64,
            (y + label_h) as i64,
        );
        let t = (sp.world_times_ns[k] - t0) as f64 * 1e-9;
        let label = format!("{name} {t:.2} s");
        draw::text(
            &mut strip,
            x as i32 + 3,
            y as i32 + 3,
            &label,
            draw::BLACK,
            1,
        );
    }
    strip
}

fn decode_rgb(rec: &Recording, m: &crate::record::read::Message) -> Result<RgbImage, ReplayError> {
    let bad = |message: String| ReplayError::Bad {
        path: rec.path.clone(),
        message,
    };
    let img = CompressedImage::decode(m.data.as_slice())
        .map_err(|e| bad(format!("/camera/rgb does not decode: {e}")))?;
    Ok(image::load_from_memory(&img.data)
        .map_err(|e| bad(format!("/camera/rgb is not an image: {e}")))?
        .to_rgb8())
}

/// Every scene's pictures by name, from the first trial of its best grasp (a round's first
/// attempt); scenes without a trial are not in the map.
pub fn scene_pictures(
    rec: &Recording,
    size: u32,
) -> Result<std::collections::BTreeMap<String, ScenePictures>, ReplayError> {
    pictures(rec, Some(size))
}

/// Every scene's camera image by name (the image its detector saw), without the key moments.
pub fn scene_images(
    rec: &Recording,
) -> Result<std::collections::BTreeMap<String, RgbImage>, ReplayError> {
    Ok(pictures(rec, None)?
        .into_iter()
        .filter_map(|(name, p)| p.image.map(|i| (name, i)))
        .collect())
}

/// [`scene_pictures`], the strips drawn `strip` pixels high where asked for.
fn pictures(
    rec: &Recording,
    strip: Option<u32>,
) -> Result<std::collections::BTreeMap<String, ScenePictures>, ReplayError> {
    let mut out = std::collections::BTreeMap::new();
    let trials = trials_with_times(rec)?;
    for (i, (_, t)) in trials.iter().enumerate() {
        if t.rank != 0 || t.attempt.unwrap_or(0) != 0 || out.contains_key(&t.scene) {
            continue;
        }
        let sp = span_among(rec, &trials, i + 1)?;
        let image = match sp.image {
            Some(m) => Some(decode_rgb(rec, m)?),
            None => None,
        };
        let strip = strip.map(|size| key_moment_strip(&sp, size));
        out.insert(t.scene.clone(), ScenePictures { image, strip });
    }
    Ok(out)
}

fn draw_annotations(img: &mut RgbImage, a: &ImageAnnotations, scale: f32) {
    for p in &a.points {
        let c = p.outline_color.as_ref().map_or(draw::YELLOW, |c| {
            Rgb([c.r, c.g, c.b].map(|v| (v * 255.0).clamp(0.0, 255.0) as u8))
        });
        let pts: Vec<[f32; 2]> = p
            .points
            .iter()
            .map(|q| [q.x as f32 * scale, q.y as f32 * scale])
            .collect();
        let width = p.thickness.clamp(1.0, 8.0) as u32;
        for i in 0..pts.len() {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            if [a[0], a[1], b[0], b[1]]
                .iter()
                .all(|v| v.is_finite() && v.abs() < 1e5)
            {
                draw::thick_line(img, a, b, c, width);
            }
        }
    }
}

/// An animated GIF at the recording's rate (written to a temporary file, then renamed).
fn write_gif(path: &Path, frames: &[RgbImage]) -> Result<(), String> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut buf = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut buf, 10);
        enc.set_repeat(Repeat::Infinite)
            .map_err(|e| e.to_string())?;
        let delay = image::Delay::from_numer_denom_ms(1000, crate::record::WORLD_HZ as u32);
        for f in frames {
            let rgba = image::DynamicImage::ImageRgb8(f.clone()).to_rgba8();
            enc.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))
                .map_err(|e| e.to_string())?;
        }
    }
    crate::util::write_atomic(path, &buf).map_err(|e| e.to_string())
}

/// One difference between a recorded trial and its re-run.
#[derive(Debug, Clone, Serialize)]
pub struct Mismatch {
    pub trial: usize,
    pub scene: String,
    pub what: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    pub trials: usize,
    /// Samples under uncertainty re-run besides the trials (their nominal ones).
    pub samples: usize,
    pub mismatches: Vec<Mismatch>,
    /// Why results may differ for reasons other than a changed simulator: another graspsim
    /// version, model or gripper than the recording's.
    pub notes: Vec<String>,
}

impl Verification {
    /// The lines `replay --verify` prints: notes, each mismatch, the verdict.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        for m in &self.mismatches {
            s += &format!("trial {} ({}): {}\n", m.trial, m.scene, m.what);
        }
        s += &format!(
            "{} trial(s){} re-run: {}\n",
            self.trials,
            if self.samples > 0 {
                format!(" and {} sample(s) under uncertainty", self.samples)
            } else {
                String::new()
            },
            if self.mismatches.is_empty() {
                "all reproduce bit for bit".to_string()
            } else {
                format!("{} mismatch(es)", self.mismatches.len())
            }
        );
        s
    }
}

impl Exported {
    /// What was written, in a line.
    pub fn summary(&self, n: usize, dir: &Path) -> String {
        format!(
            "exported trial {n} to {}: {}{}{} frames{}",
            dir.display(),
            if self.annotated.is_some() {
                "annotated.png, "
            } else {
                ""
            },
            if self.pso_plot.is_some() {
                "pso.png, "
            } else {
                ""
            },
            self.frames.len(),
            if self.gif.is_some() {
                ", trial.gif"
            } else {
                ""
            }
        )
    }
}

fn same_f32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn same_poses(a: &[ObjectPose], b: &[ObjectPose]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(p, q)| {
            p.position_m
                .iter()
                .zip(&q.position_m)
                .all(|(x, y)| same_f32(*x, *y))
                && p.orientation
                    .iter()
                    .zip(&q.orientation)
                    .all(|(x, y)| same_f32(*x, *y))
        })
}

/// The fields that differ, bit for bit (wall time aside).
fn outcome_differences(recorded: &Outcome, now: &Outcome) -> Vec<String> {
    let mut d = Vec::new();
    if recorded.success != now.success || recorded.reason != now.reason {
        d.push(format!(
            "outcome: recorded {} ({:?}), now {} ({:?})",
            if recorded.success { "held" } else { "failed" },
            recorded.reason,
            if now.success { "held" } else { "failed" },
            now.reason
        ));
    }
    if recorded.object != now.object {
        d.push(format!(
            "object gripped: recorded {:?}, now {:?}",
            recorded.object, now.object
        ));
    }
    let figures = [
        (
            "closing_width_m",
            recorded.closing_width_m,
            now.closing_width_m,
        ),
        (
            "peak_grip_force_n",
            recorded.peak_grip_force_n,
            now.peak_grip_force_n,
        ),
        (
            "peak_squeeze_force_n",
            recorded.peak_squeeze_force_n,
            now.peak_squeeze_force_n,
        ),
        ("slip_mm", recorded.slip_mm, now.slip_mm),
        ("lift_m", recorded.lift_m, now.lift_m),
        (
            "grasp_height_m",
            recorded.grasp_height_m,
            now.grasp_height_m,
        ),
        ("sim_time_s", recorded.sim_time_s, now.sim_time_s),
    ];
    for (name, a, b) in figures {
        if !same_f32(a, b) {
            d.push(format!("{name}: recorded {a}, now {b}"));
        }
    }
    if !same_poses(&recorded.final_poses, &now.final_poses) {
        d.push("final object poses differ".into());
    }
    d
}

/// Where verification finds the run's inputs.
pub struct VerifyInputs {
    /// Extra folders for the gripper URDF's package:// URIs.
    pub package_path: Vec<PathBuf>,
}

/// Re-runs every recorded trial from the suite recorded in the file (its attachment, read as if
/// from the recorded path), the recorded settled scene and grasp, and compares.
pub fn verify(
    rec: &Recording,
    inputs: &VerifyInputs,
    progress: &dyn crate::util::Progress,
) -> Result<Verification, ReplayError> {
    let bad = |message: String| ReplayError::Bad {
        path: rec.path.clone(),
        message,
    };
    let meta = rec.run_metadata().map_err(|e| bad(e.to_string()))?;
    let mut notes = Vec::new();
    if meta.graspsim_version != crate::VERSION {
        notes.push(format!(
            "recorded by graspsim {}, re-run by {}",
            meta.graspsim_version,
            crate::VERSION
        ));
    }
    let suite_text = rec
        .attachments
        .iter()
        .find(|a| a.name == "suite.toml")
        .map(|a| String::from_utf8_lossy(&a.data).into_owned())
        .ok_or_else(|| bad("the recording carries no suite.toml attachment".into()))?;
    let suite_path = PathBuf::from(&meta.suite_path);
    let suite = Suite::from_toml(&suite_text, &suite_path).map_err(|e| bad(e.to_string()))?;
    if suite.hash != meta.suite_sha256 {
        return Err(bad(
            "the attached suite does not match the recorded suite hash".into(),
        ));
    }
    if std::fs::read(&suite_path)
        .map(|b| crate::util::sha256_hex(&b))
        .ok()
        .as_deref()
        != Some(suite.hash.as_str())
    {
        notes.push(format!(
            "{} has changed since the recording; re-running the recorded copy",
            suite_path.display()
        ));
    }
    let gripper_path = PathBuf::from(&meta.gripper);
    let gripper_bytes = std::fs::read(&gripper_path).map_err(|e| {
        bad(format!(
            "cannot read the recorded gripper {}: {e}",
            gripper_path.display()
        ))
    })?;
    let gripper_now = crate::util::sha256_hex(&gripper_bytes);
    if gripper_now != meta.gripper_sha256 {
        return Err(bad(format!(
            "recorded with another gripper: {} has changed since (SHA-256 {} then, {} now); \
             the trials cannot be compared",
            gripper_path.display(),
            meta.gripper_sha256,
            gripper_now
        )));
    }
    if !meta.model.is_empty() {
        let now = std::fs::read(&meta.model)
            .map(|b| crate::util::sha256_hex(&b))
            .unwrap_or_default();
        if now != meta.model_sha256 {
            notes.push(format!(
                "recorded with another model ({} was SHA-256 {}, now {}): only the physics is re-checked, from the recorded grasps",
                meta.model,
                meta.model_sha256,
                if now.is_empty() { "missing".to_string() } else { now }
            ));
        }
    }
    let cache = MeshCache::from_env();
    let gripper = Gripper::load(&gripper_path, &inputs.package_path, &cache)
        .map_err(|e| bad(e.to_string()))?;
    let trials = rec.trials()?;
    progress.set_length(trials.len() as u64);
    // Scenes are settled once each; trials of one scene run on copies of it.
    let mut scenes: Vec<&str> = trials.iter().map(|t| t.scene.as_str()).collect();
    scenes.dedup();
    let mismatches: Vec<Vec<Mismatch>> = scenes
        .par_iter()
        .map(|name| {
            let mut out = Vec::new();
            let these: Vec<(usize, &TrialRecord)> = trials
                .iter()
                .enumerate()
                .filter(|(_, t)| t.scene == *name)
                .map(|(i, t)| (i + 1, t))
                .collect();
            let mism = |trial: usize, what: String| Mismatch {
                trial,
                scene: name.to_string(),
                what,
            };
            let scene = match suite.scene(name) {
                Ok(s) => s,
                Err(e) => {
                    out.push(mism(these[0].0, e.to_string()));
                    return out;
                }
            };
            let prepared = match crate::pipeline::prepare(&suite, scene, &cache, None) {
                Ok(p) => p,
                Err(e) => {
                    out.push(mism(these[0].0, e.to_string()));
                    return out;
                }
            };
            if these.iter().any(|(_, t)| t.attempt.is_some()) {
                // A clearing round: each attempt from the world the one before left.
                let mut world = prepared.world.clone();
                let mut attempts = these;
                attempts.sort_by_key(|(_, t)| t.attempt);
                for (i, t) in attempts {
                    if !same_poses(&world.object_poses(), &t.settled_poses) {
                        out.push(mism(
                            i,
                            format!(
                                "attempt {} starts from another world than recorded",
                                t.attempt.unwrap_or(0)
                            ),
                        ));
                    }
                    if t.attempt == Some(0) {
                        out.extend(
                            sample_differences(&prepared, &gripper, &suite, t)
                                .into_iter()
                                .map(|d| mism(i, d)),
                        );
                    }
                    let now =
                        crate::trial::run(&mut world, &gripper, &t.grasp_world, &suite.spec.trial);
                    for d in outcome_differences(&t.outcome, &now) {
                        out.push(mism(i, d));
                    }
                    crate::pipeline::clear::after_attempt(&mut world, &now, &suite);
                    progress.inc(1);
                }
                return out;
            }
            let settled = prepared.world.object_poses();
            for (i, t) in these {
                if !same_poses(&settled, &t.settled_poses) {
                    out.push(mism(
                        i,
                        "the scene settles differently than recorded".into(),
                    ));
                }
                let now = crate::pipeline::execute(
                    &prepared,
                    &gripper,
                    &t.grasp_world,
                    &suite.spec.trial,
                );
                for d in outcome_differences(&t.outcome, &now) {
                    out.push(mism(i, d));
                }
                for d in sample_differences(&prepared, &gripper, &suite, t) {
                    out.push(mism(i, d));
                }
                progress.inc(1);
            }
            out
        })
        .collect();
    Ok(Verification {
        trials: trials.len(),
        samples: trials
            .iter()
            .filter_map(|t| t.robustness.as_ref())
            .map(|r| r.trials.len())
            .sum(),
        mismatches: mismatches.into_iter().flatten().collect(),
        notes,
    })
}

/// A recorded grasp's samples re-run, each from the settled scene with its recorded draw (which
/// must also be the draw its seed gives): what differs, in words (samples numbered from 0, the
/// nominal trial).
fn sample_differences(
    prepared: &crate::pipeline::Prepared,
    gripper: &Gripper,
    suite: &Suite,
    t: &TrialRecord,
) -> Vec<String> {
    let Some(r) = &t.robustness else {
        return Vec::new();
    };
    let objects = prepared.world.objects.len();
    r.trials
        .par_iter()
        .flat_map_iter(|s| {
            let mut world = prepared.world.clone();
            let (_, now) = crate::trial::uncertainty::run_drawn(
                &mut world,
                gripper,
                &t.grasp_world,
                &suite.spec,
                &s.draw,
            );
            let mut out: Vec<String> = outcome_differences(&s.outcome, &now)
                .into_iter()
                .map(|d| format!("sample {}: {d}", s.sample))
                .collect();
            if r.uncertainty.draw(r.seed, s.sample as u64, objects) != s.draw {
                out.push(format!(
                    "sample {}: its recorded draw is not the one its seed gives",
                    s.sample
                ));
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_moments_follow_the_palm_down_closed_up_and_held() {
        // Pre-grasp at 0.20 m, down to 0.05, closing there, up to 0.15, held.
        let h = |v: &[f64]| v.iter().map(|&x| Some(x)).collect::<Vec<_>>();
        let full = h(&[0.2, 0.2, 0.12, 0.05, 0.05, 0.0502, 0.1, 0.15, 0.15, 0.1501]);
        assert_eq!(
            key_moments(&full),
            vec![(0, "start"), (5, "closed"), (7, "lifted"), (9, "end")]
        );
        // Stopped on the way down (an approach collision): the start and where it stopped.
        let stopped = h(&[0.2, 0.18, 0.15]);
        assert_eq!(key_moments(&stopped), vec![(0, "start"), (2, "closed")]);
        assert!(key_moments(&[]).is_empty());
    }

    fn row(scene: &str, detector: &str, judged: bool) -> TrialRow {
        TrialRow {
            trial: 1,
            scene: scene.into(),
            detector: detector.into(),
            rank: 0,
            attempt: None,
            no_ground_truth: !judged,
            success: true,
            reason: crate::trial::Reason::Held,
            iou: judged.then_some(0.61),
            angle_err_deg: judged.then_some(4.0),
            rectangle_pass: judged.then_some(true),
            sim_time_s: 3.2,
            wall_ms: 12.0,
            log_time_s: 1.5,
            p_success: None,
            samples: None,
        }
    }

    #[test]
    fn long_names_and_unjudged_rectangles_keep_the_columns_in_line() {
        let long = "external:python3 /home/someone/projects/detectors/ggcnn_wrapper.py --gpu";
        let table = list_table(&[
            row("cube", "pso-cnn", true),
            row("a-scene-with-a-very-long-name-0042", long, false),
        ]);
        let widths: Vec<usize> = table.lines().map(|l| l.chars().count()).collect();
        assert!(widths.windows(2).all(|w| w[0] == w[1]), "{table}");
        // The detector's end (its script and flags) and the scene's number are what is kept.
        assert!(
            table.contains("…rapper.py --gpu") && table.contains("name-0042"),
            "{table}"
        );
        assert!(
            table.contains("no ground truth") && table.contains("0.61"),
            "{table}"
        );
    }
}
