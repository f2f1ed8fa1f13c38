//! The candidate estimator of the paper's §4: particle swarm optimisation of a score over the 5-D
//! rectangle space (x, y, θ, h, w), with §4.4's improvements (particles start on the object,
//! sized from its estimated extent; sizes held in range by correction factors).
//!
//! The velocity update is the standard one, v ← w·v + c1·r1·(pbest − x) + c2·r2·(gbest − x). The
//! paper's equation (14) prints it without the "− x" terms; taken literally, every particle is
//! pulled by the absolute position of the bests each step and the swarm diverges.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::grasp::{angle_diff_deg, wrap_angle_deg, Grasp};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PsoConfig {
    pub particles: usize,
    /// Initialisation repeats until the best score reaches this (the paper's `init`, 0.7) …
    pub init: f32,
    /// … or this many rounds have run (`max_init`).
    pub max_init: usize,
    /// The search stops when the best score reaches this (`prob`) …
    pub prob: f32,
    /// … or after this many iterations (`max_iter`).
    pub max_iter: usize,
    /// Inertia `w` and acceleration factors `c1`, `c2`.
    pub inertia: f32,
    pub c1: f32,
    pub c2: f32,
    /// Opening (w) range in pixels; the upper end is further capped by the gripper's stroke.
    pub opening_px: [f32; 2],
    /// Jaw size (h) range in pixels.
    pub jaw_px: [f32; 2],
    /// Aspect ratio w / h range.
    pub aspect: [f32; 2],
    /// Area w·h range in square pixels.
    pub area_px2: [f32; 2],
    /// Velocity limit per step as a fraction of the object extent (x, y, w, h) and in degrees (θ).
    pub max_step_fraction: f32,
    pub max_step_deg: f32,
    /// Slide every moved particle along its opening axis to the middle of the object's extent
    /// under its jaws, as new particles (and the labels' candidates) are placed.
    pub recentre: bool,
}

impl Default for PsoConfig {
    fn default() -> Self {
        PsoConfig {
            particles: 24,
            init: 0.7,
            max_init: 4,
            prob: 0.98,
            max_iter: 7,
            inertia: 0.6,
            c1: 1.4,
            c2: 1.4,
            opening_px: [10.0, 100.0],
            // The labels' jaws are 15, 20 and 25 px; a swarm free to try 8–40 px found patches
            // the model never saw (six detector seeds: `unseen` top-1 82.8 → 84.4 % with 12–30).
            jaw_px: [12.0, 30.0],
            aspect: [0.6, 8.0],
            area_px2: [100.0, 4000.0],
            max_step_fraction: 0.25,
            max_step_deg: 30.0,
            recentre: true,
        }
    }
}

/// Where the search happens: the image, and the estimated object (from the image alone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    pub width: f32,
    pub height: f32,
    /// Centre of the foreground estimate.
    pub centre: [f32; 2],
    /// Its size: particles spread over it and are sized from it.
    pub extent_px: f32,
    /// The gripper's stroke in pixels: no opening exceeds it.
    pub max_opening_px: f32,
    /// The foreground's pixel centres: a new particle's opening is the object's extent across
    /// its axis under its jaws (plus a margin), centred on it, as the labels' antipodal
    /// candidates are. Empty: openings from `extent_px` alone.
    #[serde(skip)]
    pub foreground: Vec<[f32; 2]>,
    /// Separate things in view (a cluttered table): with two or more, each new particle is
    /// seeded on one of them, drawn evenly, and sized from it alone.
    #[serde(skip)]
    pub parts: Vec<Part>,
}

/// One separate thing in view, from the image alone.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub centre: [f32; 2],
    pub extent_px: f32,
    pub pixels: Vec<[f32; 2]>,
}

/// One iteration of the swarm, for records and plots (the paper's Fig. 9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TraceStep {
    /// `init` for initialisation rounds, `search` for iterations.
    pub phase: String,
    pub gbest_score: f32,
    pub gbest: Grasp,
    pub particles: Vec<Grasp>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsoResult {
    /// The best rectangle found, with its score.
    pub best: Grasp,
    /// Every particle's personal best, with scores.
    pub personal_bests: Vec<Grasp>,
    pub trace: Vec<TraceStep>,
    /// Rectangles scored in all.
    pub evaluations: usize,
}

type V5 = [f32; 5];

fn sc(g: &Grasp) -> f32 {
    g.score.unwrap_or(f32::NEG_INFINITY)
}

fn to_v(g: &Grasp) -> V5 {
    [g.x, g.y, g.theta_deg, g.h, g.w]
}

fn from_v(v: &V5) -> Grasp {
    Grasp::new(v[0], v[1], v[2], v[3], v[4])
}

/// Holds a rectangle's size in the configured ranges by multiplying it with correction factors:
/// aspect first, then area, then the opening (the gripper's limit, last so that it always holds),
/// then the jaw.
pub fn constrain(g: &mut Grasp, cfg: &PsoConfig, max_opening_px: f32) {
    let w_max = cfg.opening_px[1].min(max_opening_px).max(cfg.opening_px[0]);
    if !(g.w.is_finite() && g.h.is_finite()) || g.w <= 0.0 || g.h <= 0.0 {
        g.w = cfg.opening_px[0].max(1.0);
        g.h = cfg.jaw_px[0].max(1.0);
    }
    let ratio = g.w / g.h;
    let r = ratio.clamp(cfg.aspect[0], cfg.aspect[1]);
    if r != ratio {
        // Same area, corrected aspect.
        let area = g.w * g.h;
        g.w = (area * r).sqrt();
        g.h = g.w / r;
    }
    let area = g.w * g.h;
    let a = area.clamp(cfg.area_px2[0], cfg.area_px2[1]);
    if a != area {
        let f = (a / area).sqrt();
        g.w *= f;
        g.h *= f;
    }
    g.w = g.w.clamp(cfg.opening_px[0], w_max);
    g.h = g.h.clamp(cfg.jaw_px[0], cfg.jaw_px[1]);
}

fn in_image(g: &Grasp, s: &SearchSpace) -> bool {
    g.x >= 0.0 && g.y >= 0.0 && g.x <= s.width - 1.0 && g.y <= s.height - 1.0
}

/// A new particle on and around the object. With the foreground known it opens just wider than
/// the object under its jaws, across its own axis, and sits at the middle of that extent; else
/// it is sized from the object's overall extent.
fn spawn(s: &SearchSpace, cfg: &PsoConfig, rng: &mut ChaCha8Rng) -> Grasp {
    let (centre, extent, foreground) = if s.parts.len() >= 2 {
        let p = &s.parts[rng.random_range(0..s.parts.len())];
        (p.centre, p.extent_px, &p.pixels)
    } else {
        (s.centre, s.extent_px, &s.foreground)
    };
    let e = extent.max(4.0);
    let x = (centre[0] + rng.random_range(-0.5..0.5) * e).clamp(0.0, s.width - 1.0);
    let y = (centre[1] + rng.random_range(-0.5..0.5) * e).clamp(0.0, s.height - 1.0);
    let h = rng.random_range(cfg.jaw_px[0]..cfg.jaw_px[1].max(cfg.jaw_px[0] + 1e-3));
    let theta = rng.random_range(-90.0..90.0);
    let margin = rng.random_range(0.1..0.35) * e.min(60.0);
    let across = (!foreground.is_empty())
        .then(|| crate::grasp::band_extent(foreground, [x, y], theta, h / 2.0))
        .flatten();
    let mut g = match across {
        Some((lo, hi)) => {
            let t = f32::to_radians(theta);
            let mid = (lo + hi) / 2.0;
            let (cx, cy) = (x + mid * t.cos(), y - mid * t.sin());
            Grasp::new(cx, cy, theta, h, hi - lo + margin)
        }
        None => Grasp::new(x, y, theta, h, rng.random_range(0.6..1.4) * e),
    };
    constrain(&mut g, cfg, s.max_opening_px);
    g
}

/// The foreground a rectangle centred at `c` grips: the nearest part's in clutter, else all of it.
fn pixels_under(s: &SearchSpace, c: [f32; 2]) -> &[[f32; 2]] {
    let d2 = |p: &Part| (p.centre[0] - c[0]).powi(2) + (p.centre[1] - c[1]).powi(2);
    match s.parts.len() {
        0 | 1 => &s.foreground,
        _ => {
            let nearest = s
                .parts
                .iter()
                .fold(&s.parts[0], |a, b| if d2(b) < d2(a) { b } else { a });
            &nearest.pixels
        }
    }
}

/// Slides `g` along its opening axis to the middle of the foreground under its jaws.
fn recentre(g: &mut Grasp, s: &SearchSpace) {
    let pixels = pixels_under(s, [g.x, g.y]);
    if let Some((lo, hi)) = crate::grasp::band_extent(pixels, [g.x, g.y], g.theta_deg, g.h / 2.0) {
        let t = g.theta_deg.to_radians();
        let mid = (lo + hi) / 2.0;
        g.x += mid * t.cos();
        g.y -= mid * t.sin();
    }
}

fn random_velocity(s: &SearchSpace, cfg: &PsoConfig, rng: &mut ChaCha8Rng) -> V5 {
    let m = cfg.max_step_fraction * s.extent_px.max(4.0) * 0.5;
    [
        rng.random_range(-m..m),
        rng.random_range(-m..m),
        rng.random_range(-cfg.max_step_deg..cfg.max_step_deg) * 0.5,
        rng.random_range(-m..m) * 0.2,
        rng.random_range(-m..m) * 0.5,
    ]
}

/// Runs Algorithm 1. `score` rates a batch of rectangles in [0, 1] (one batched call per
/// iteration: the CNN's forward pass); the result depends only on `rng`'s state and the scores.
pub fn optimise(
    space: &SearchSpace,
    cfg: &PsoConfig,
    rng: &mut ChaCha8Rng,
    score: &mut dyn FnMut(&[Grasp]) -> Vec<f32>,
) -> PsoResult {
    let n = cfg.particles.max(1);
    let mut evaluations = 0;
    let mut eval = |gs: &[Grasp], evaluations: &mut usize| -> Vec<f32> {
        *evaluations += gs.len();
        let s = score(gs);
        s.into_iter()
            .map(|v| if v.is_finite() { v } else { 0.0 })
            .collect()
    };
    let mut trace = Vec::new();
    let mut pos: Vec<Grasp> = Vec::new();
    let mut vel: Vec<V5> = Vec::new();
    let mut pbest: Vec<Grasp> = Vec::new();
    let mut gbest = Grasp::new(space.centre[0], space.centre[1], 0.0, 1.0, 1.0).with_score(-1.0);
    // Initialisation: fresh swarms until one holds a particle scoring at least `init`.
    for _ in 0..cfg.max_init.max(1) {
        let swarm: Vec<Grasp> = (0..n).map(|_| spawn(space, cfg, rng)).collect();
        let scores = eval(&swarm, &mut evaluations);
        let swarm: Vec<Grasp> = swarm
            .iter()
            .zip(&scores)
            .map(|(g, s)| g.with_score(*s))
            .collect();
        let round_best = swarm
            .iter()
            .copied()
            .fold(swarm[0], |a, b| if sc(&b) > sc(&a) { b } else { a });
        if sc(&round_best) > sc(&gbest) {
            gbest = round_best;
            pos = swarm.clone();
            pbest = swarm.clone();
            vel = (0..n).map(|_| random_velocity(space, cfg, rng)).collect();
        }
        trace.push(TraceStep {
            phase: "init".into(),
            gbest_score: sc(&gbest),
            gbest,
            particles: swarm,
        });
        if sc(&gbest) >= cfg.init {
            break;
        }
    }
    let step_limit = |k: usize| -> f32 {
        match k {
            2 => cfg.max_step_deg,
            _ => cfg.max_step_fraction * space.extent_px.max(4.0),
        }
    };
    let mut iteration = 0;
    while sc(&gbest) < cfg.prob && iteration < cfg.max_iter {
        for i in 0..n {
            let (x, p, g) = (to_v(&pos[i]), to_v(&pbest[i]), to_v(&gbest));
            let mut next = [0.0f32; 5];
            for k in 0..5 {
                let (r1, r2): (f32, f32) = (rng.random(), rng.random());
                // θ lives on a circle of 180°: pull along the shorter way round.
                let (dp, dg) = if k == 2 {
                    (signed_angle(p[k], x[k]), signed_angle(g[k], x[k]))
                } else {
                    (p[k] - x[k], g[k] - x[k])
                };
                let lim = step_limit(k);
                vel[i][k] = (cfg.inertia * vel[i][k] + cfg.c1 * r1 * dp + cfg.c2 * r2 * dg)
                    .clamp(-lim, lim);
                next[k] = x[k] + vel[i][k];
            }
            next[2] = wrap_angle_deg(next[2]);
            let mut cand = from_v(&next);
            if !in_image(&cand, space) {
                // Particles that leave the image are replaced by new random ones.
                cand = spawn(space, cfg, rng);
                vel[i] = random_velocity(space, cfg, rng);
            }
            constrain(&mut cand, cfg, space.max_opening_px);
            if cfg.recentre {
                recentre(&mut cand, space);
            }
            pos[i] = cand;
        }
        let scores = eval(&pos, &mut evaluations);
        for i in 0..n {
            pos[i] = pos[i].with_score(scores[i]);
            if scores[i] > sc(&pbest[i]) {
                pbest[i] = pos[i];
            }
            if scores[i] > sc(&gbest) {
                gbest = pos[i];
            }
        }
        iteration += 1;
        trace.push(TraceStep {
            phase: "search".into(),
            gbest_score: sc(&gbest),
            gbest,
            particles: pos.clone(),
        });
    }
    PsoResult {
        best: gbest,
        personal_bests: pbest,
        trace,
        evaluations,
    }
}

/// `a − b` for angles of period 180°, in (−90, 90].
fn signed_angle(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(180.0);
    if d > 90.0 {
        d - 180.0
    } else {
        d
    }
}

/// The best `k` rectangles that differ from each other (§5.4's multigrasp): best first, each at
/// least `min_centre_px` away from the ones kept, or turned by at least `min_angle_deg`.
pub fn distinct_best(
    candidates: &[Grasp],
    k: usize,
    min_centre_px: f32,
    min_angle_deg: f32,
) -> Vec<Grasp> {
    let mut sorted: Vec<Grasp> = candidates.to_vec();
    sorted.sort_by(|a, b| sc(b).total_cmp(&sc(a)));
    let mut kept: Vec<Grasp> = Vec::new();
    for g in sorted {
        if kept.len() >= k {
            break;
        }
        let close = kept.iter().any(|q| {
            (q.x - g.x).hypot(q.y - g.y) < min_centre_px
                && angle_diff_deg(q.theta_deg, g.theta_deg) < min_angle_deg
        });
        if !close {
            kept.push(g);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn every_particle_the_swarm_moves_sits_midway_across_the_object_under_its_jaws() {
        // A 40 px disc off the image's centre, and a score that likes rectangles far to its
        // right: unconstrained, the swarm would drift off the disc along its axes.
        let c = [90.0f32, 120.0f32];
        let mut foreground = Vec::new();
        for v in 0..224 {
            for u in 0..224 {
                if (u as f32 - c[0]).hypot(v as f32 - c[1]) <= 20.0 {
                    foreground.push([u as f32, v as f32]);
                }
            }
        }
        let s = SearchSpace {
            centre: c,
            extent_px: 40.0,
            foreground,
            ..space()
        };
        for recentre in [true, false] {
            let cfg = PsoConfig {
                prob: 2.0,
                recentre,
                ..PsoConfig::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let r = optimise(&s, &cfg, &mut rng, &mut |gs| {
                gs.iter().map(|g| (g.x / 224.0).clamp(0.0, 1.0)).collect()
            });
            let off: Vec<f32> = r
                .trace
                .iter()
                .filter(|t| t.phase == "search")
                .flat_map(|t| t.particles.iter())
                .filter_map(|g| {
                    let (lo, hi) = crate::grasp::band_extent(
                        &s.foreground,
                        [g.x, g.y],
                        g.theta_deg,
                        g.h / 2.0,
                    )?;
                    Some(((lo + hi) / 2.0).abs())
                })
                .collect();
            assert!(off.len() > 50, "{} particles over the disc", off.len());
            let worst = off.iter().copied().fold(0.0, f32::max);
            if recentre {
                assert!(worst < 1.0, "a particle {worst} px off the middle");
            } else {
                assert!(
                    worst > 5.0,
                    "without recentring the swarm stayed centred ({worst} px)"
                );
            }
        }
    }

    fn space() -> SearchSpace {
        SearchSpace {
            width: 224.0,
            height: 224.0,
            centre: [112.0, 112.0],
            extent_px: 60.0,
            max_opening_px: 80.0,
            foreground: Vec::new(),
            parts: Vec::new(),
        }
    }

    #[test]
    fn in_clutter_new_particles_start_on_every_part_and_not_between_them() {
        let square = |cu: f32, cv: f32| -> Part {
            let pixels: Vec<[f32; 2]> = (0..20)
                .flat_map(|v| (0..20).map(move |u| [cu - 10.0 + u as f32, cv - 10.0 + v as f32]))
                .collect();
            Part {
                centre: [cu, cv],
                extent_px: 20.0,
                pixels,
            }
        };
        let s = SearchSpace {
            parts: vec![square(40.0, 40.0), square(180.0, 180.0)],
            ..space()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut a, mut b) = (0, 0);
        for _ in 0..200 {
            let g = spawn(&s, &PsoConfig::default(), &mut rng);
            let near = |c: [f32; 2]| (g.x - c[0]).abs() <= 15.0 && (g.y - c[1]).abs() <= 15.0;
            if near([40.0, 40.0]) {
                a += 1;
            } else if near([180.0, 180.0]) {
                b += 1;
            } else {
                panic!("a particle started at ({}, {}), on neither part", g.x, g.y);
            }
        }
        assert!(a > 60 && b > 60, "{a} / {b}");
    }

    #[test]
    fn new_particles_open_across_the_object_under_their_jaws_not_by_its_largest_side() {
        // A 120 × 25 px bar at 45°: its bounding box is 103 px, but across it is 25 px.
        let (c, t) = ([112.0f32, 112.0f32], 45f32.to_radians());
        let mut foreground = Vec::new();
        for v in 0..224 {
            for u in 0..224 {
                let (du, dv) = (u as f32 - c[0], v as f32 - c[1]);
                let along = du * t.cos() - dv * t.sin();
                let across = du * t.sin() + dv * t.cos();
                if along.abs() <= 60.0 && across.abs() <= 12.5 {
                    foreground.push([u as f32, v as f32]);
                }
            }
        }
        let s = SearchSpace {
            extent_px: 103.0,
            foreground,
            ..space()
        };
        let cfg = PsoConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let swarm: Vec<Grasp> = (0..300).map(|_| spawn(&s, &cfg, &mut rng)).collect();
        let narrow = swarm.iter().filter(|g| g.w <= 60.0).count();
        // Sized from the 103 px side, none would open under 61 px.
        assert!(narrow > 120, "{narrow} of 300 open at most 60 px");
        // Across the bar (within 20° of its normal) they open what the jaws' band covers of it,
        // plus the margin.
        let tilt = 20f32.to_radians();
        for g in swarm
            .iter()
            .filter(|g| angle_diff_deg(g.theta_deg, -45.0) < 20.0)
        {
            let covered = 25.0 / tilt.cos() + g.h * tilt.tan() + 1.0;
            assert!(g.w < covered + 22.0, "{g:?}");
        }
        let without = SearchSpace {
            foreground: Vec::new(),
            ..s.clone()
        };
        let old: Vec<Grasp> = (0..300).map(|_| spawn(&without, &cfg, &mut rng)).collect();
        assert_eq!(old.iter().filter(|g| g.w <= 60.0).count(), 0);
    }

    /// Smooth bumps in (x, y, θ, w): the global peak (1.0) at (120, 100, 40°, w 50), local
    /// ones lower (0.6, 0.5) elsewhere.
    fn objective(g: &Grasp) -> f32 {
        let bump = |x: f32, y: f32, t: f32, w: f32, height: f32, sx: f32| {
            let d2 = ((g.x - x).powi(2) + (g.y - y).powi(2)) / (sx * sx)
                + (angle_diff_deg(g.theta_deg, t) / 25.0).powi(2)
                + ((g.w - w) / 20.0).powi(2);
            height * (-0.5 * d2).exp()
        };
        bump(120.0, 100.0, 40.0, 50.0, 1.0, 12.0)
            .max(bump(90.0, 135.0, -60.0, 35.0, 0.6, 15.0))
            .max(bump(140.0, 140.0, 0.0, 60.0, 0.5, 15.0))
    }

    fn run(seed: u64, cfg: &PsoConfig) -> PsoResult {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        optimise(&space(), cfg, &mut rng, &mut |gs| {
            gs.iter().map(objective).collect()
        })
    }

    #[test]
    fn finds_the_global_maximum_of_a_multimodal_objective() {
        let cfg = PsoConfig {
            // The paper's init threshold (0.7) is what keeps the swarm off the 0.6 bump.
            prob: 0.99,
            max_iter: 60,
            ..Default::default()
        };
        let mut found = 0;
        for seed in 0..10 {
            let r = run(seed, &cfg);
            let b = r.best;
            if (b.x - 120.0).abs() < 4.0
                && (b.y - 100.0).abs() < 4.0
                && angle_diff_deg(b.theta_deg, 40.0) < 8.0
                && (b.w - 50.0).abs() < 8.0
            {
                found += 1;
            }
            // The trace's gbest never gets worse.
            assert!(r
                .trace
                .windows(2)
                .all(|w| w[1].gbest_score >= w[0].gbest_score));
        }
        assert!(found >= 9, "global maximum found in {found} of 10 runs");
    }

    #[test]
    fn constraints_hold_for_every_particle_at_every_iteration() {
        let cfg = PsoConfig {
            max_iter: 30,
            prob: 2.0,
            ..Default::default()
        };
        let s = space();
        let r = run(3, &cfg);
        assert_eq!(r.trace.iter().filter(|t| t.phase == "search").count(), 30);
        for t in &r.trace {
            for g in &t.particles {
                assert!(
                    g.w <= s.max_opening_px + 1e-3 && g.w >= cfg.opening_px[0] - 1e-3,
                    "{g:?}"
                );
                assert!(
                    g.h >= cfg.jaw_px[0] - 1e-3 && g.h <= cfg.jaw_px[1] + 1e-3,
                    "{g:?}"
                );
                assert!(in_image(g, &s), "{g:?}");
                assert!((-90.0..90.0).contains(&g.theta_deg));
            }
        }
    }

    #[test]
    fn same_seed_same_result() {
        let cfg = PsoConfig::default();
        assert_eq!(run(5, &cfg), run(5, &cfg));
        assert_ne!(run(5, &cfg).best, run(6, &cfg).best);
    }

    #[test]
    fn multigrasp_keeps_distinct_rectangles() {
        let a = Grasp::new(10.0, 10.0, 0.0, 10.0, 30.0).with_score(0.9);
        let a2 = Grasp::new(12.0, 10.0, 5.0, 10.0, 30.0).with_score(0.8);
        let turned = Grasp::new(10.0, 10.0, 60.0, 10.0, 30.0).with_score(0.7);
        let far = Grasp::new(60.0, 10.0, 0.0, 10.0, 30.0).with_score(0.6);
        let kept = distinct_best(&[far, a2, turned, a], 3, 8.0, 20.0);
        assert_eq!(kept, vec![a, turned, far]);
    }
}
