//! The run's report: a table per object family and overall (physical success, rectangle metric,
//! where the two disagree, time), `report.json`, a contact sheet, and the regression check.

use std::collections::BTreeMap;

use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::SceneResult;
use crate::trial::uncertainty::{Sampling, ROBUST_THRESHOLD};

/// One row of the table.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub family: String,
    pub scenes: usize,
    pub physical_success_pct: f32,
    /// Over the scenes with ground truth; `None` when none has (physical success only).
    pub rectangle_accuracy_pct: Option<f32>,
    /// Scenes of a suite without ground truth: no rectangle metric, and none of the
    /// ground-truth counts below include them.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub unjudged: usize,
    pub both_pass: usize,
    pub both_fail: usize,
    /// The rectangle metric says correct, physics says it failed.
    pub rectangle_only: usize,
    /// Physics says it held, the rectangle metric says wrong.
    pub physics_only: usize,
    /// Scenes whose labelling found no grasp that holds.
    pub without_ground_truth: usize,
    /// Scenes with at least one ground-truth positive: those a detector can succeed on.
    #[serde(default)]
    pub graspable: usize,
    /// Physical success over the graspable scenes only (none when there are none).
    #[serde(default)]
    pub graspable_success_pct: Option<f32>,
    /// The best physical success possible: graspable over the judged scenes (0 when none is).
    #[serde(default)]
    pub ceiling_pct: f32,
    /// Executed grasps that ended in a simulation fault (each counted as that grasp failing).
    #[serde(default)]
    pub faulted_grasps: usize,
    /// Scenes whose simulation faulted (did not settle, blew up, tunnelled, …): never successes.
    #[serde(default)]
    pub faults: usize,
    pub mean_detect_ms: f32,
    pub mean_trial_ms: f32,
    /// Under uncertainty (`--samples N`): the mean over the scenes of their best executed
    /// grasp's p (a scene without one counts 0), in percent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_success_mean_pct: Option<f32>,
    /// Its 95 % interval: the mean ± 1.96 standard errors of the samples' binomial noise (each
    /// scene's read off its Wilson interval).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_success_mean_ci95_pct: Option<(f32, f32)>,
    /// Scenes whose best executed grasp reaches the robust threshold's p, in percent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_success_pct: Option<f32>,
    /// Cleared scenes (rounds) among `scenes`; the fields below are over their attempts.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rounds: usize,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub attempts: usize,
    /// Held attempts over all attempts (VGN's grasp success rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_success_pct: Option<f32>,
    /// Objects taken away held over objects placed (VGN's percent cleared; objects knocked off
    /// the table do not count).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cleared_pct: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attempts_per_round: Option<f32>,
    /// Failed attempts by reason.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub failures: BTreeMap<String, usize>,
    /// Objects knocked off the table.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub knocked_off: usize,
    /// How rounds ended.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub round_ends: BTreeMap<String, usize>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

pub(crate) fn snake<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_string))
        .unwrap_or_default()
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub graspsim_version: String,
    pub git_commit: Option<String>,
    pub command_line: String,
    pub suite: String,
    pub suite_hash: String,
    pub detector: String,
    pub model: Option<String>,
    pub model_sha256: Option<String>,
    pub top_k: usize,
    pub seed: u64,
    pub rows: Vec<Row>,
    /// The one-object scenes by their object's mass and by its friction (rows named by the bin:
    /// `mass 50–150 g`, `friction 0.5–0.7`); empty when no scene has one object.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub by_property: Vec<Row>,
    pub scenes: Vec<SceneResult>,
    /// Stopped by Ctrl-C: `scenes` are those finished before.
    #[serde(default)]
    pub interrupted: bool,
    /// The run's MCAP recording.
    #[serde(default)]
    pub recording: Option<String>,
    /// The part of the suite this run covered, if it was one shard.
    #[serde(default)]
    pub shard: Option<crate::scene::suite::Shard>,
    /// For a merged report: the shards' recordings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recordings: Vec<String>,
    /// Failed attempts in a row that end a clearing round, when scenes were cleared.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_failures: Option<usize>,
    /// How each executed grasp was sampled under uncertainty (`--samples N`), if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<Sampling>,
}

/// The uncertainty figures of a row: none when no scene was sampled.
fn sampled_figures(scenes: &[&SceneResult], robust_threshold: f32) -> Row {
    if scenes.iter().all(|s| s.p_success.is_none()) {
        return Row::default();
    }
    let n = scenes.len().max(1) as f32;
    let p = |s: &SceneResult| s.p_success.unwrap_or(0.0);
    let mean = scenes.iter().map(|s| p(s)).sum::<f32>() / n;
    // The estimate's own noise: each scene's p is a binomial share of its samples, its standard
    // error read off its Wilson interval (which, unlike p(1 − p)/n, is not zero at 0 or 1 of n).
    let var = scenes
        .iter()
        .filter_map(|s| s.p_success_ci95)
        .map(|(lo, hi)| ((hi - lo) / (2.0 * 1.959964)).powi(2))
        .sum::<f32>()
        / (n * n);
    let half = 1.959964 * var.sqrt();
    let robust = scenes
        .iter()
        .filter(|s| s.p_success.is_some_and(|p| p >= robust_threshold))
        .count();
    Row {
        p_success_mean_pct: Some(100.0 * mean),
        p_success_mean_ci95_pct: Some((
            100.0 * (mean - half).max(0.0),
            100.0 * (mean + half).min(1.0),
        )),
        robust_success_pct: Some(100.0 * robust as f32 / n),
        ..Row::default()
    }
}

fn row(family: &str, scenes: &[&SceneResult], robust_threshold: f32) -> Row {
    let sampled = sampled_figures(scenes, robust_threshold);
    let n = scenes.len();
    let count = |f: &dyn Fn(&SceneResult) -> bool| scenes.iter().filter(|s| f(s)).count();
    let pct = |k: usize| {
        if n == 0 {
            f32::NAN
        } else {
            100.0 * k as f32 / n as f32
        }
    };
    let mean = |f: &dyn Fn(&SceneResult) -> f32| {
        scenes.iter().map(|s| f(s)).sum::<f32>() / n.max(1) as f32
    };
    // The rectangle and ground-truth figures are over the judged scenes (all of them, unless
    // the suite has no ground truth).
    let judged = count(&|s| s.rectangle.is_some());
    let pass = |s: &SceneResult| s.rectangle.is_some_and(|r| r.pass);
    let fail = |s: &SceneResult| s.rectangle.is_some_and(|r| !r.pass);
    let graspable = |s: &SceneResult| s.rectangle.is_some() && s.ground_truth_positives > 0;
    Row {
        family: family.into(),
        scenes: n,
        physical_success_pct: pct(count(&|s| s.success)),
        rectangle_accuracy_pct: (judged > 0).then(|| 100.0 * count(&pass) as f32 / judged as f32),
        unjudged: n - judged,
        both_pass: count(&|s| s.success && pass(s)),
        both_fail: count(&|s| !s.success && fail(s)),
        rectangle_only: count(&|s| !s.success && pass(s)),
        physics_only: count(&|s| s.success && fail(s)),
        without_ground_truth: count(&|s| s.rectangle.is_some() && s.ground_truth_positives == 0),
        graspable: count(&graspable),
        graspable_success_pct: {
            let g = count(&graspable);
            let k = count(&|s| s.success && graspable(s));
            (g > 0).then(|| 100.0 * k as f32 / g as f32)
        },
        ceiling_pct: if judged == 0 {
            0.0
        } else {
            100.0 * count(&graspable) as f32 / judged as f32
        },
        faults: count(&|s| s.fault.is_some()),
        faulted_grasps: scenes.iter().map(|s| s.faulted_grasps.len()).sum(),
        mean_detect_ms: mean(&|s| s.detect_ms),
        mean_trial_ms: mean(&|s| s.trial_ms),
        p_success_mean_pct: sampled.p_success_mean_pct,
        p_success_mean_ci95_pct: sampled.p_success_mean_ci95_pct,
        robust_success_pct: sampled.robust_success_pct,
        ..clearing_figures(scenes)
    }
}

/// The clearing fields of a row (all empty without rounds).
fn clearing_figures(scenes: &[&SceneResult]) -> Row {
    let rounds: Vec<&crate::pipeline::clear::Round> =
        scenes.iter().filter_map(|s| s.round.as_ref()).collect();
    let attempts: usize = rounds.iter().map(|r| r.attempts.len()).sum();
    let held: usize = rounds.iter().map(|r| r.held()).sum();
    let placed: usize = rounds.iter().map(|r| r.placed).sum();
    let cleared: usize = rounds.iter().map(|r| r.cleared).sum();
    let mut failures = BTreeMap::new();
    let mut round_ends = BTreeMap::new();
    for r in &rounds {
        *round_ends.entry(snake(&r.end)).or_insert(0) += 1;
        for a in r
            .attempts
            .iter()
            .filter(|a| crate::pipeline::clear::failed(&a.outcome))
        {
            *failures.entry(snake(&a.outcome.reason)).or_insert(0) += 1;
        }
    }
    let some = !rounds.is_empty();
    Row {
        rounds: rounds.len(),
        attempts,
        grasp_success_pct: (attempts > 0).then(|| 100.0 * held as f32 / attempts as f32),
        cleared_pct: (some && placed > 0).then(|| 100.0 * cleared as f32 / placed as f32),
        attempts_per_round: some.then(|| attempts as f32 / rounds.len() as f32),
        failures,
        knocked_off: rounds
            .iter()
            .flat_map(|r| &r.attempts)
            .map(|a| a.knocked_off.len())
            .sum(),
        round_ends,
        ..Row::default()
    }
}

/// Rows per family (alphabetical) and `all` last; sampled scenes count as robust at the default
/// threshold ([`rows_at`] takes another).
pub fn rows(scenes: &[SceneResult]) -> Vec<Row> {
    rows_at(scenes, ROBUST_THRESHOLD)
}

/// [`rows`] with sampled scenes robust when their p reaches `robust_threshold`.
pub fn rows_at(scenes: &[SceneResult], robust_threshold: f32) -> Vec<Row> {
    let mut by: BTreeMap<&str, Vec<&SceneResult>> = BTreeMap::new();
    for s in scenes {
        by.entry(s.family.as_str()).or_default().push(s);
    }
    let mut out: Vec<Row> = by
        .iter()
        .map(|(f, v)| row(f, v, robust_threshold))
        .collect();
    out.push(row(
        "all",
        &scenes.iter().collect::<Vec<_>>(),
        robust_threshold,
    ));
    out
}

/// Mass bins (upper bounds, kg) and their names: a can of drink is about 0.35 kg, a tool 0.5.
const MASS_BINS: &[(f32, &str)] = &[
    (0.05, "mass < 50 g"),
    (0.15, "mass 50–150 g"),
    (0.4, "mass 150–400 g"),
    (f32::INFINITY, "mass ≥ 400 g"),
];
/// Friction bins (upper bounds): smooth plastic and card, wood, rubber.
const FRICTION_BINS: &[(f32, &str)] = &[
    (0.5, "friction < 0.5"),
    (0.7, "friction 0.5–0.7"),
    (f32::INFINITY, "friction ≥ 0.7"),
];

/// Rows of the one-object scenes by mass bin, then by friction bin (bins with no scene left out).
pub fn property_rows(scenes: &[SceneResult]) -> Vec<Row> {
    property_rows_at(scenes, ROBUST_THRESHOLD)
}

/// [`property_rows`] at another robust threshold.
pub fn property_rows_at(scenes: &[SceneResult], robust_threshold: f32) -> Vec<Row> {
    let binned = |value: fn(&SceneResult) -> Option<f32>, bins: &[(f32, &str)]| {
        bins.iter()
            .enumerate()
            .filter_map(|(i, (hi, name))| {
                let lo = if i == 0 {
                    f32::NEG_INFINITY
                } else {
                    bins[i - 1].0
                };
                let inside: Vec<&SceneResult> = scenes
                    .iter()
                    .filter(|s| value(s).is_some_and(|v| v >= lo && v < *hi))
                    .collect();
                (!inside.is_empty()).then(|| row(name, &inside, robust_threshold))
            })
            .collect::<Vec<_>>()
    };
    let mut out = binned(|s| s.mass_kg, MASS_BINS);
    out.extend(binned(|s| s.friction, FRICTION_BINS));
    out
}

impl Report {
    /// The terminal table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} on {} (top-{}): physical success, rectangle metric (angle ≤ 30°, IoU > 0.25), and where they disagree\n",
            self.detector, self.suite, self.top_k
        );
        s += &format!(
            "{:<14} {:>6} {:>9} {:>9} {:>6} {:>6} {:>9} {:>9} {:>6} {:>6} {:>9} {:>9}\n",
            "family",
            "scenes",
            "success%",
            "rect-acc%",
            "both",
            "none",
            "rect-only",
            "phys-only",
            "no-gt",
            "faults",
            "detect ms",
            "trial ms"
        );
        let all = self.overall();
        let judged = |n: usize| self.judged(n).map_or("-".to_string(), |n| n.to_string());
        for r in &self.rows {
            s += &format!(
                "{:<14} {:>6} {:>9.1} {:>9} {:>6} {:>6} {:>9} {:>9} {:>6} {:>6} {:>9.1} {:>9.1}\n",
                r.family,
                r.scenes,
                r.physical_success_pct,
                r.rectangle_accuracy_pct
                    .map_or("-".into(), |p| format!("{p:.1}")),
                judged(r.both_pass),
                judged(r.both_fail),
                judged(r.rectangle_only),
                judged(r.physics_only),
                judged(r.without_ground_truth),
                r.faults,
                r.mean_detect_ms,
                r.mean_trial_ms
            );
        }
        if self.judged(0).is_none() {
            s += "no ground truth: physical success only (the rectangle columns and no-gt are empty)\n";
        } else {
            s += &format!(
                "graspable scenes (a ground-truth grasp holds): {} of {}, so {:.1} % is the ceiling; \
                 success over graspable scenes {}\n",
                all.graspable,
                all.scenes - all.unjudged,
                all.ceiling_pct,
                all.graspable_success_pct
                    .map_or("-".into(), |p| format!("{p:.1} %"))
            );
        }
        if all.rounds > 0 {
            s += &format!(
                "clearing ({} round(s), each grasped until clear or {} failure(s) in a row):\n",
                all.rounds,
                self.max_failures.unwrap_or(2)
            );
            s += &format!(
                "{:<14} {:>6} {:>8} {:>9} {:>9} {:>9} {:>9}\n",
                "family", "rounds", "attempts", "success%", "cleared%", "att/round", "ms/round"
            );
            for r in self.rows.iter().filter(|r| r.rounds > 0) {
                s += &format!(
                    "{:<14} {:>6} {:>8} {:>9.1} {:>9.1} {:>9.2} {:>9.0}\n",
                    r.family,
                    r.rounds,
                    r.attempts,
                    r.grasp_success_pct.unwrap_or(f32::NAN),
                    r.cleared_pct.unwrap_or(f32::NAN),
                    r.attempts_per_round.unwrap_or(f32::NAN),
                    r.mean_trial_ms
                );
            }
            let list = |m: &BTreeMap<String, usize>| {
                m.iter()
                    .map(|(k, v)| format!("{k} {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            s +=
                &format!(
                "grasp success {:.1} %, cleared {:.1} %; failed attempts: {}; rounds ended: {}{}\n",
                all.grasp_success_pct.unwrap_or(f32::NAN),
                all.cleared_pct.unwrap_or(f32::NAN),
                if all.failures.is_empty() { "none".into() } else { list(&all.failures) },
                list(&all.round_ends),
                if all.knocked_off > 0 {
                    format!("; {} object(s) knocked off the table", all.knocked_off)
                } else {
                    String::new()
                }
            );
            s += "(success% and rect-acc% in the table above are of each round's first attempt)\n";
        }
        if let Some(sampling) = &self.sampling {
            s += &self.sampled_table(sampling);
        }
        if self.top_k > 1 {
            s += "rect-acc% counts a scene when any of its executed rectangles passes, as success% counts any that held\n";
        }
        if !self.by_property.is_empty() {
            s += &format!(
                "one-object scenes by their object's properties:\n{:<18} {:>6} {:>9} {:>10} {:>9}\n",
                "", "scenes", "success%", "graspable", "of those%"
            );
            for r in &self.by_property {
                s += &format!(
                    "{:<18} {:>6} {:>9.1} {:>10} {:>9}\n",
                    r.family,
                    r.scenes,
                    r.physical_success_pct,
                    judged(r.graspable),
                    r.graspable_success_pct
                        .map_or("-".into(), |p| format!("{p:.1}"))
                );
            }
        }
        for x in &self.scenes {
            for f in &x.faulted_grasps {
                s += &format!(
                    "simulation fault in {}, the grasp of rank {} (0: the detector's best): {:?} \
                     (counted as that grasp failing)\n",
                    x.scene, f.rank, f.reason
                );
            }
        }
        for x in self.scenes.iter().filter(|x| x.fault.is_some()) {
            s += &format!(
                "simulation fault in {}: {}\n",
                x.scene,
                x.fault.as_deref().unwrap_or_default()
            );
        }
        let drifted: Vec<&str> = self
            .scenes
            .iter()
            .filter(|x| x.drifted)
            .map(|x| x.scene.as_str())
            .collect();
        if !drifted.is_empty() {
            s += &format!(
                "warning: these scenes settled differently from when their ground truth was labelled: {}\n",
                drifted.join(", ")
            );
        }
        s
    }

    /// Nominal success beside mean p and robust success, per family and overall.
    fn sampled_table(&self, sampling: &Sampling) -> String {
        let mut s = format!(
            "under uncertainty `{}` ({} samples per executed grasp, the first nominal; robust: p ≥ {:.2}):\n\
             {:<14} {:>6} {:>9} {:>8} {:>15} {:>8}\n",
            sampling.name(),
            sampling.samples,
            sampling.robust_threshold,
            "family",
            "scenes",
            "nominal%",
            "mean p%",
            "95 % interval",
            "robust%"
        );
        for r in &self.rows {
            let ci = r
                .p_success_mean_ci95_pct
                .map_or("-".into(), |(lo, hi)| format!("{lo:.1}–{hi:.1}"));
            s += &format!(
                "{:<14} {:>6} {:>9.1} {:>8.1} {:>15} {:>8.1}\n",
                r.family,
                r.scenes,
                r.physical_success_pct,
                r.p_success_mean_pct.unwrap_or(f32::NAN),
                ci,
                r.robust_success_pct.unwrap_or(f32::NAN)
            );
        }
        if self.top_k > 1 {
            s += "(a scene's p is its best executed grasp's)\n";
        }
        s
    }

    pub fn overall(&self) -> &Row {
        self.rows.last().expect("the all row")
    }

    /// Where some scenes had no ground truth to judge their rectangles by, what to do about it
    /// for the suite at `suite_path` named `name`.
    pub fn unjudged_note(&self, suite_path: &std::path::Path, name: &str) -> Option<String> {
        let suite = suite_path.display();
        (self.overall().unjudged > 0).then(|| {
            format!(
                "{suite} names no ground truth, so only physics judged; for the rectangle metric \
                 too, add `ground_truth = \"gt/{name}.json\"` to it and run `graspsim label \
                 {suite} --out logs/label/{name} --update-ground-truth`"
            )
        })
    }

    /// A count of the rectangle's (or the ground truth's) where the run had ground truth to judge
    /// by; `None`, shown empty, where no scene had any.
    pub fn judged(&self, n: usize) -> Option<usize> {
        let all = self.overall();
        (all.unjudged < all.scenes).then_some(n)
    }

    /// The p a robust grasp reaches in this report.
    pub fn robust_threshold(&self) -> f32 {
        self.sampling
            .as_ref()
            .map_or(ROBUST_THRESHOLD, |s| s.robust_threshold)
    }
}

/// Each scene's image with its executed (top-ranked) grasp: green where it held, red where not.
pub fn contact_sheet(scenes: &[SceneResult], images: &[RgbImage]) -> RgbImage {
    use crate::draw;
    // At most 8 across, and no wider than the scenes need (4 scenes: one row of 4).
    let cols = (scenes.len() as u32).clamp(1, 8);
    let tile = 224u32;
    let label_h = 14u32;
    let rows = (scenes.len() as u32).div_ceil(cols).max(1);
    let mut sheet = RgbImage::from_pixel(cols * tile, rows * (tile + label_h), draw::WHITE);
    for (i, (s, img)) in scenes.iter().zip(images).enumerate() {
        let (cx, cy) = (
            (i as u32 % cols) * tile,
            (i as u32 / cols) * (tile + label_h),
        );
        // One scale for both axes, so a 640 × 480 image keeps its shape (and its rectangles
        // their place), centred in the tile.
        let f = tile as f32 / img.width().max(img.height()).max(1) as f32;
        let (tw, th) = (
            ((img.width() as f32 * f).round() as u32).clamp(1, tile),
            ((img.height() as f32 * f).round() as u32).clamp(1, tile),
        );
        let mut t = image::imageops::resize(img, tw, th, image::imageops::FilterType::Triangle);
        if let Some(e) = s.executed.first() {
            // Under uncertainty the colour is the grasp's p (red 0, yellow ½, green 1).
            let c = match &e.robustness {
                Some(r) => draw::by_probability(r.p_success),
                None if e.outcome.success => draw::GREEN,
                None => draw::RED,
            };
            draw::grasp(&mut t, &e.grasp, f, c, c, 2);
        }
        image::imageops::overlay(
            &mut sheet,
            &t,
            (cx + (tile - tw) / 2) as i64,
            (cy + label_h + (tile - th) / 2) as i64,
        );
        let mark = if s.success { "ok" } else { "FAIL" };
        let p = s.p_success.map_or(String::new(), |p| format!(" p {p:.2}"));
        draw::text(
            &mut sheet,
            cx as i32 + 2,
            cy as i32 + 3,
            &format!("{} {mark}{p}", s.scene),
            draw::BLACK,
            1,
        );
    }
    sheet
}

/// One clearing round's attempts in order, each image with its grasp (green held, red not) and
/// what came of it.
pub fn round_sheet(
    scene: &str,
    round: &crate::pipeline::clear::Round,
    images: &[RgbImage],
) -> RgbImage {
    use crate::draw;
    let tile = 224u32;
    let label_h = 14u32;
    let cols = (images.len() as u32).clamp(1, 6);
    let rows = (images.len() as u32).div_ceil(cols).max(1);
    let mut sheet =
        RgbImage::from_pixel(cols * tile, label_h + rows * (tile + label_h), draw::WHITE);
    draw::text(
        &mut sheet,
        2,
        3,
        &format!(
            "{scene}: cleared {} of {}, {} attempt(s), ended: {}",
            round.cleared,
            round.placed,
            round.attempts.len(),
            snake(&round.end)
        ),
        draw::BLACK,
        1,
    );
    for (i, img) in images.iter().enumerate() {
        let (cx, cy) = (
            (i as u32 % cols) * tile,
            label_h + (i as u32 / cols) * (tile + label_h),
        );
        let f = tile as f32 / img.width().max(img.height()).max(1) as f32;
        let (tw, th) = (
            ((img.width() as f32 * f).round() as u32).clamp(1, tile),
            ((img.height() as f32 * f).round() as u32).clamp(1, tile),
        );
        let mut t = image::imageops::resize(img, tw, th, image::imageops::FilterType::Triangle);
        let label = match round.attempts.get(i) {
            Some(a) => {
                let c = if a.outcome.success {
                    draw::GREEN
                } else {
                    draw::RED
                };
                draw::grasp(&mut t, &a.grasp, f, c, c, 2);
                format!(
                    "{}: {}",
                    i + 1,
                    if a.outcome.success {
                        format!("held {}", a.removed.as_deref().unwrap_or("?"))
                    } else {
                        snake(&a.outcome.reason)
                    }
                )
            }
            None => format!("{}: no detection", i + 1),
        };
        image::imageops::overlay(
            &mut sheet,
            &t,
            (cx + (tile - tw) / 2) as i64,
            (cy + label_h + (tile - th) / 2) as i64,
        );
        draw::text(
            &mut sheet,
            cx as i32 + 2,
            cy as i32 + 3,
            &label,
            draw::BLACK,
            1,
        );
    }
    sheet
}

/// Why shard reports cannot be merged.
#[derive(Debug, thiserror::Error)]
#[error("cannot merge: {0}")]
pub struct MergeError(pub String);

/// The regression check's verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Regression {
    pub drop_points: f32,
    /// Scenes that held in the baseline and fail now.
    pub newly_failing: Vec<String>,
    /// When both runs sampled under uncertainty: the drop in mean p (points) and the half-width
    /// of its 95 % interval; the verdict is then on mean p, and a drop inside the interval is
    /// the samples' noise, not a regression.
    pub p_mean_drop: Option<(f32, f32)>,
    pub regressed: bool,
}

/// One report from the reports of every shard of a run: the scenes in suite order and the rows
/// recomputed, so that it equals the unsharded run's report (but timings and command lines).
/// The shards must be runs of the same suite, detector, model, K and seed, one of each index.
pub fn merge(mut shards: Vec<Report>) -> Result<Report, MergeError> {
    let first = shards
        .first()
        .ok_or_else(|| MergeError("no reports to merge".into()))?
        .clone();
    let count = first
        .shard
        .ok_or_else(|| {
            MergeError("the first report is not a shard's (it has no \"shard\")".into())
        })?
        .count;
    for r in &shards {
        let what = match r.shard {
            None => Some("is not a shard's report".to_string()),
            Some(s) if s.count != count => Some(format!("is shard {s}, not one of {count}")),
            _ if r.suite_hash != first.suite_hash => {
                Some("ran another suite (or version of it)".into())
            }
            _ if r.detector != first.detector => Some(format!("ran detector {}", r.detector)),
            _ if r.model_sha256 != first.model_sha256 => Some("ran another model".into()),
            _ if r.top_k != first.top_k || r.seed != first.seed => {
                Some("ran with another --top-k or --seed".into())
            }
            _ if r.sampling != first.sampling => {
                Some("sampled under another uncertainty (or --samples)".into())
            }
            _ => None,
        };
        if let Some(w) = what {
            return Err(MergeError(format!(
                "the report of {} {w}",
                r.shard
                    .map_or("a run".to_string(), |s| format!("shard {s}"))
            )));
        }
    }
    shards.sort_by_key(|r| r.shard.map(|s| s.index));
    for (i, r) in shards.iter().enumerate() {
        let s = r.shard.expect("checked");
        if s.index != i {
            let missing = if s.index > i { i } else { s.index };
            return Err(MergeError(if s.index > i {
                format!("shard {missing}/{count} is missing")
            } else {
                format!("shard {s} is given twice")
            }));
        }
    }
    if shards.len() != count {
        return Err(MergeError(format!(
            "shard {}/{count} is missing",
            shards.len()
        )));
    }
    let mut scenes: Vec<SceneResult> = shards.iter().flat_map(|r| r.scenes.clone()).collect();
    scenes.sort_by_key(|s| s.index);
    let threshold = first.robust_threshold();
    Ok(Report {
        command_line: format!("graspsim merge ({count} shards)"),
        rows: rows_at(&scenes, threshold),
        by_property: property_rows_at(&scenes, threshold),
        scenes,
        interrupted: shards.iter().any(|r| r.interrupted),
        recording: None,
        shard: None,
        recordings: shards.iter().filter_map(|r| r.recording.clone()).collect(),
        ..first
    })
}

impl Regression {
    /// The comparison with the baseline, for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "against the baseline: physical success {:+.1} points\n",
            0.0 - self.drop_points + 0.0
        );
        if let Some((d, half)) = self.p_mean_drop {
            s += &format!(
                "against the baseline: mean p {:+.1} ± {half:.1} points (95 %; the verdict is on \
                 mean p{})\n",
                0.0 - d + 0.0,
                if d > 0.0 && d <= half {
                    ", and this drop is within the samples' noise"
                } else {
                    ""
                }
            );
        }
        for n in &self.newly_failing {
            s += &format!("  newly failing: {n}\n");
        }
        s
    }
}

/// Reads a `report.json`.
pub fn read(path: &std::path::Path) -> Result<Report, ReadReportError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadReportError {
        path: path.into(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| ReadReportError {
        path: path.into(),
        message: format!("not a graspsim report.json ({e})"),
    })
}

/// Reads every `report.json` of `paths` (a sharded run's, to merge), in order.
pub fn read_all(paths: &[std::path::PathBuf]) -> Result<Vec<Report>, ReadReportError> {
    paths.iter().map(|p| read(p)).collect()
}

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ReadReportError {
    pub path: std::path::PathBuf,
    pub message: String,
}

pub fn compare(baseline: &Report, now: &Report, max_drop_points: f32) -> Regression {
    let before: BTreeMap<&str, bool> = baseline
        .scenes
        .iter()
        .map(|s| (s.scene.as_str(), s.success))
        .collect();
    let newly_failing = now
        .scenes
        .iter()
        .filter(|s| !s.success && before.get(s.scene.as_str()) == Some(&true))
        .map(|s| s.scene.clone())
        .collect();
    let drop = baseline.overall().physical_success_pct - now.overall().physical_success_pct;
    let sampled = |r: &Report| {
        let all = r.overall();
        all.p_success_mean_pct
            .zip(all.p_success_mean_ci95_pct)
            .map(|(m, (lo, hi))| (m, (hi - lo) / 2.0))
    };
    let p_mean_drop = sampled(baseline)
        .zip(sampled(now))
        .map(|((b, hb), (n, hn))| (b - n, (hb * hb + hn * hn).sqrt()));
    let regressed = match p_mean_drop {
        Some((d, half)) => d > max_drop_points && d > half,
        None => drop > max_drop_points,
    };
    Regression {
        drop_points: drop,
        newly_failing,
        p_mean_drop,
        regressed,
    }
}
