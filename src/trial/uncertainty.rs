//! What a real robot adds to a grasp: its pose lands millimetres and degrees away, and the
//! object's friction and mass are guesses. A trial tried under an [`Uncertainty`] draws each of
//! those per sample; the share of samples that held is the grasp's probability of success.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Outcome;
use crate::grasp::GraspPose;
use crate::gripper::Gripper;
use crate::physics::world::World;
use crate::physics::ObjectPose;
use crate::scene::spec::{PhysicsSpec, SuiteSpec, TrialSpec, UncertaintySpec};
use rapier3d::math::{Pose, Rotation, Vector};

/// Standard deviations of what a trial does not know exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Uncertainty {
    /// The grasp's position error, each of x and y (mm).
    pub grasp_xy_mm: f32,
    /// The grasp's height error (mm): the fingertips land this much higher or lower.
    pub grasp_z_mm: f32,
    /// The grasp's yaw error (degrees).
    pub grasp_yaw_deg: f32,
    /// Each object's displacement since the image, each of x and y (mm), then re-settled.
    pub object_xy_mm: f32,
    /// Each object's turn about the vertical since the image (degrees).
    pub object_yaw_deg: f32,
    /// The object's friction coefficient, relative (0.2: a σ of 20 %).
    pub friction_rel: f32,
    /// The object's mass (and its inertia with it), relative.
    pub mass_rel: f32,
    /// The gripper's force limit, relative.
    pub force_rel: f32,
    /// The gripper's closing speed, relative.
    pub speed_rel: f32,
}

impl Default for Uncertainty {
    fn default() -> Self {
        Uncertainty::NONE
    }
}

impl Uncertainty {
    pub const NONE: Uncertainty = Uncertainty {
        grasp_xy_mm: 0.0,
        grasp_z_mm: 0.0,
        grasp_yaw_deg: 0.0,
        object_xy_mm: 0.0,
        object_yaw_deg: 0.0,
        friction_rel: 0.0,
        mass_rel: 0.0,
        force_rel: 0.0,
        speed_rel: 0.0,
    };

    /// Whether any draw moves an object (the scene is then re-settled per sample).
    pub fn moves_objects(&self) -> bool {
        self.object_xy_mm > 0.0 || self.object_yaw_deg > 0.0
    }
}

/// The named presets, with where their figures come from (docs/physics.md, "Success as a
/// probability", says more).
pub const PRESETS: &[(&str, Uncertainty, &str)] = &[
    ("none", Uncertainty::NONE, "the nominal trial every time"),
    (
        "calibrated",
        Uncertainty {
            grasp_xy_mm: 1.0,
            grasp_z_mm: 1.0,
            grasp_yaw_deg: 1.0,
            object_xy_mm: 0.0,
            object_yaw_deg: 0.0,
            friction_rel: 0.05,
            mass_rel: 0.05,
            force_rel: 0.02,
            speed_rel: 0.02,
        },
        "a hand-eye calibration good to about a millimetre and a degree, weighed objects, \
         measured friction",
    ),
    (
        "typical",
        Uncertainty {
            grasp_xy_mm: 3.0,
            grasp_z_mm: 2.0,
            grasp_yaw_deg: 3.0,
            object_xy_mm: 0.0,
            object_yaw_deg: 0.0,
            friction_rel: 0.2,
            mass_rel: 0.2,
            force_rel: 0.05,
            speed_rel: 0.05,
        },
        "a tabletop arm with an RGB-D camera: a few millimetres and degrees, friction and mass \
         known to about 20 %",
    ),
    (
        "harsh",
        Uncertainty {
            grasp_xy_mm: 6.0,
            grasp_z_mm: 4.0,
            grasp_yaw_deg: 6.0,
            object_xy_mm: 2.0,
            object_yaw_deg: 2.0,
            friction_rel: 0.35,
            mass_rel: 0.35,
            force_rel: 0.1,
            speed_rel: 0.1,
        },
        "a loosely calibrated setup, objects nudged since the image, materials guessed",
    ),
];

/// A preset by name.
pub fn preset(name: &str) -> Result<Uncertainty, String> {
    PRESETS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, u, _)| *u)
        .ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _, _)| *n).collect();
            format!(
                "no uncertainty preset {name:?} (there are {})",
                names.join(", ")
            )
        })
}

impl Uncertainty {
    /// The uncertainty a suite's `[uncertainty]` describes, checked.
    pub fn from_spec(spec: &UncertaintySpec) -> Result<Uncertainty, String> {
        let s = spec;
        let mut u = match &s.preset {
            Some(p) => preset(p)?,
            None => Uncertainty::NONE,
        };
        for (field, over, name) in [
            (&mut u.grasp_xy_mm, s.grasp_xy_mm, "grasp_xy_mm"),
            (&mut u.grasp_z_mm, s.grasp_z_mm, "grasp_z_mm"),
            (&mut u.grasp_yaw_deg, s.grasp_yaw_deg, "grasp_yaw_deg"),
            (&mut u.object_xy_mm, s.object_xy_mm, "object_xy_mm"),
            (&mut u.object_yaw_deg, s.object_yaw_deg, "object_yaw_deg"),
            (&mut u.friction_rel, s.friction_rel, "friction_rel"),
            (&mut u.mass_rel, s.mass_rel, "mass_rel"),
            (&mut u.force_rel, s.force_rel, "force_rel"),
            (&mut u.speed_rel, s.speed_rel, "speed_rel"),
        ] {
            if let Some(v) = over {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "uncertainty.{name} must be a standard deviation (finite, not negative), got {v}"
                    ));
                }
                *field = v;
            }
        }
        if let Some(t) = s.robust_threshold {
            if !(0.0..=1.0).contains(&t) {
                return Err(format!(
                    "uncertainty.robust_threshold must lie in 0..=1, got {t}"
                ));
            }
        }
        if s.samples == Some(0) {
            return Err("uncertainty.samples must be at least 1".into());
        }
        Ok(u)
    }
}

/// How a run, a label or a `try` samples each executed grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Sampling {
    /// What the draws are drawn from; `preset` names it when it is one unchanged.
    pub uncertainty: Uncertainty,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// Trials per grasp, the nominal one (sample 0) included.
    pub samples: usize,
    /// A grasp whose p reaches this is robust.
    pub robust_threshold: f32,
}

/// The p a robust grasp reaches unless told otherwise (Dex-Net's robust grasps are those its
/// sampled metric puts high; 0.9 keeps one failure in ten).
pub const ROBUST_THRESHOLD: f32 = 0.9;

impl Sampling {
    pub fn new(uncertainty: Uncertainty, samples: usize, robust_threshold: f32) -> Sampling {
        Sampling {
            preset: PRESETS
                .iter()
                .find(|(_, u, _)| *u == uncertainty)
                .map(|(n, _, _)| n.to_string()),
            uncertainty,
            samples: samples.max(1),
            robust_threshold,
        }
    }

    /// What a command samples: `samples` and `preset` from its command line override the
    /// suite's `[uncertainty]`; the uncertainty defaults to `typical`, the threshold to
    /// [`ROBUST_THRESHOLD`]. One sample (the default) is no sampling: the nominal trial alone.
    pub fn choose(
        suite: Option<&UncertaintySpec>,
        samples: Option<usize>,
        preset_name: Option<&str>,
        robust_threshold: Option<f32>,
    ) -> Result<Option<Sampling>, String> {
        let samples = samples.or(suite.and_then(|s| s.samples)).unwrap_or(1);
        let uncertainty = match (preset_name, suite) {
            (Some(name), _) => preset(name)?,
            (None, Some(spec)) => Uncertainty::from_spec(spec)?,
            (None, None) => preset("typical")?,
        };
        let threshold = robust_threshold
            .or(suite.and_then(|s| s.robust_threshold))
            .unwrap_or(ROBUST_THRESHOLD);
        if !(0.0..=1.0).contains(&threshold) {
            return Err(format!(
                "the robust threshold is a probability (0 to 1), got {threshold}"
            ));
        }
        Ok((samples > 1).then(|| Sampling::new(uncertainty, samples, threshold)))
    }

    /// The uncertainty's name for tables: its preset, or "custom".
    pub fn name(&self) -> &str {
        self.preset.as_deref().unwrap_or("custom")
    }
}

/// The seed of one executed grasp's draws: from the run's seed, the scene's place in its suite
/// and the grasp's rank, so its samples never depend on the order or the threads they run on.
pub fn grasp_seed(seed: u64, scene_index: usize, rank: usize) -> u64 {
    (seed ^ 0x0005_EED0_F5A3_F1E5_u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (scene_index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
        ^ (rank as u64).wrapping_mul(0x8CB9_2BA7_2F3D_8DD7)
}

/// One sample's draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Draw {
    pub dx_m: f32,
    pub dy_m: f32,
    #[serde(default)]
    pub dz_m: f32,
    pub dyaw_deg: f32,
    pub friction_scale: f32,
    pub mass_scale: f32,
    #[serde(default = "one")]
    pub force_scale: f32,
    #[serde(default = "one")]
    pub speed_scale: f32,
    /// Each object's move since the image: dx, dy (m), turn (degrees); empty when none moves.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub object_moves: Vec<[f32; 3]>,
}

fn one() -> f32 {
    1.0
}

impl Draw {
    /// Sample 0's draw: the nominal trial.
    pub const NOMINAL: Draw = Draw {
        dx_m: 0.0,
        dy_m: 0.0,
        dz_m: 0.0,
        dyaw_deg: 0.0,
        friction_scale: 1.0,
        mass_scale: 1.0,
        force_scale: 1.0,
        speed_scale: 1.0,
        object_moves: Vec::new(),
    };

    /// The grasp the robot actually carries out (its height error goes to the trial through
    /// [`Self::protocol`]). A grasp with a frame is moved the same in x and y and turned by the
    /// yaw error about the world's +Z (the tilt of a 6-DoF hand is not drawn yet).
    pub fn grasp(&self, g: &GraspPose) -> GraspPose {
        let frame = g.frame.map(|f| crate::grasp::GraspFrame {
            rotation: (rapier3d::math::Rotation::from_rotation_z(self.dyaw_deg.to_radians())
                * rapier3d::math::Rotation::from_array(f.rotation))
            .to_array(),
            ..f
        });
        GraspPose {
            x_m: g.x_m + self.dx_m,
            y_m: g.y_m + self.dy_m,
            yaw_deg: g.yaw_deg + self.dyaw_deg,
            frame,
            ..*g
        }
    }

    /// The trial protocol with this draw's height error.
    pub fn protocol(&self, p: &TrialSpec) -> TrialSpec {
        TrialSpec {
            height_error_m: p.height_error_m + self.dz_m,
            ..p.clone()
        }
    }

    /// The gripper with this draw's force limit and closing speed.
    pub fn gripper(&self, g: &Gripper) -> Gripper {
        let mut g = g.clone();
        g.max_force_n *= self.force_scale;
        g.closing_speed_mps *= self.speed_scale;
        g
    }

    /// Moves the objects as drawn and lets them settle again, then scales every object's
    /// friction and mass (its inertia with it, the centre of mass kept). Returns whether the
    /// moved scene came to rest (always, when nothing moved).
    pub fn apply(&self, world: &mut World, physics: &PhysicsSpec) -> bool {
        let mut at_rest = true;
        if !self.object_moves.is_empty() {
            let moved: Vec<ObjectPose> = world
                .object_poses()
                .iter()
                .zip(&self.object_moves)
                .map(|(p, m)| {
                    let pose = p.to_pose();
                    let turn = Rotation::from_rotation_z(m[2].to_radians());
                    let t = pose.translation + Vector::new(m[0], m[1], 0.0);
                    ObjectPose::from_pose(&Pose::from_parts(t, turn * pose.rotation))
                })
                .collect();
            world.set_object_poses(&moved);
            at_rest = world.settle(physics).at_rest;
        }
        if self.friction_scale == 1.0 && self.mass_scale == 1.0 {
            return at_rest;
        }
        let pw = &mut world.physics;
        for o in &world.objects {
            for &c in pw.bodies[o.body].colliders() {
                let co = &mut pw.colliders[c];
                co.set_friction(co.friction() * self.friction_scale);
                let mp = co.mass_properties();
                co.set_mass_properties(
                    rapier3d::prelude::MassProperties::with_principal_inertia_frame(
                        mp.local_com,
                        mp.mass() * self.mass_scale,
                        mp.principal_inertia() * self.mass_scale,
                        mp.principal_inertia_local_frame,
                    ),
                );
            }
        }
        at_rest
    }
}

impl Uncertainty {
    /// Sample `sample`'s draw for a world of `objects` objects, from the seed of its grasp:
    /// sample 0 is always the nominal trial, so the first of N samples is the trial without
    /// uncertainty, bit for bit.
    pub fn draw(&self, grasp_seed: u64, sample: u64, objects: usize) -> Draw {
        if sample == 0 {
            return Draw::NOMINAL;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(grasp_seed);
        rng.set_stream(sample);
        let mut n = |sigma: f32| {
            Normal::new(0.0f32, sigma.max(0.0))
                .map(|d| d.sample(&mut rng))
                .unwrap_or(0.0)
        };
        // Scales are clamped away from zero and negatives (a 3σ draw of 35 % stays physical).
        let scale = |v: f32| (1.0 + v).max(0.05);
        let mut d = Draw {
            dx_m: n(self.grasp_xy_mm) * 1e-3,
            dy_m: n(self.grasp_xy_mm) * 1e-3,
            dz_m: n(self.grasp_z_mm) * 1e-3,
            dyaw_deg: n(self.grasp_yaw_deg),
            friction_scale: scale(n(self.friction_rel)),
            mass_scale: scale(n(self.mass_rel)),
            force_scale: scale(n(self.force_rel)),
            speed_scale: scale(n(self.speed_rel)),
            object_moves: Vec::new(),
        };
        if self.moves_objects() {
            d.object_moves = (0..objects)
                .map(|_| {
                    [
                        n(self.object_xy_mm) * 1e-3,
                        n(self.object_xy_mm) * 1e-3,
                        n(self.object_yaw_deg),
                    ]
                })
                .collect();
        }
        d
    }
}

/// What the samples of one executed grasp found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Robustness {
    pub samples: usize,
    pub held: usize,
    pub p_success: f32,
    /// The Wilson 95 % interval of `p_success`.
    pub p_success_ci95: (f32, f32),
    /// Failed samples by reason.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub failures: BTreeMap<String, usize>,
    /// What the draws came from, and their seed ([`grasp_seed`]).
    pub uncertainty: Uncertainty,
    pub seed: u64,
    /// Samples 1 onwards, each with its draw and outcome (what a recording holds and `replay
    /// --verify` re-runs; a report leaves them out).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trials: Vec<SampleTrial>,
}

/// One sample after the nominal one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SampleTrial {
    pub sample: usize,
    pub draw: Draw,
    /// Held, in a scene that was at rest before the trial (and again after its objects moved).
    pub success: bool,
    pub outcome: Outcome,
}

impl Robustness {
    /// From the nominal trial (whether it held, and its outcome) and the samples after it.
    pub fn new(
        nominal: (bool, &Outcome),
        uncertainty: Uncertainty,
        seed: u64,
        trials: Vec<SampleTrial>,
    ) -> Robustness {
        let samples = trials.len() + 1;
        let held = nominal.0 as usize + trials.iter().filter(|t| t.success).count();
        let mut failures = BTreeMap::new();
        let failed = trials.iter().filter(|t| !t.success).map(|t| &t.outcome);
        for o in (!nominal.0).then_some(nominal.1).into_iter().chain(failed) {
            *failures.entry(reason_name(o)).or_insert(0) += 1;
        }
        Robustness {
            samples,
            held,
            p_success: held as f32 / samples as f32,
            p_success_ci95: wilson_95(held, samples),
            failures,
            uncertainty,
            seed,
            trials,
        }
    }

    /// The same without the per-sample trials (for a report).
    pub fn summary(&self) -> Robustness {
        Robustness {
            trials: Vec::new(),
            ..self.clone()
        }
    }
}

/// A failed sample's reason as the report names it: a trial that held in a scene that was not
/// at rest (before it, or again after its objects moved) failed for that.
fn reason_name(o: &Outcome) -> String {
    if o.success && !o.reason.is_fault() {
        return "not_at_rest".into();
    }
    serde_json::to_value(o.reason)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// One sample of a grasp under uncertainty: `world` (a copy of the settled scene) gets the
/// draw's moves, friction and mass, then the robot carries out the drawn grasp with the drawn
/// force and speed. Returns whether the moved scene came to rest again, and the outcome.
pub fn run_drawn(
    world: &mut World,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &SuiteSpec,
    draw: &Draw,
) -> (bool, Outcome) {
    let at_rest = draw.apply(world, &suite.physics);
    let outcome = super::run(
        world,
        &draw.gripper(gripper),
        &draw.grasp(pose),
        &draw.protocol(&suite.trial),
    );
    (at_rest, outcome)
}

/// Samples 1 to N−1 of one executed grasp (sample 0 is its nominal trial, already run: whether it
/// held, and its outcome), each on a fresh copy of `world` (the settled scene, which was at rest
/// or not as `scene_at_rest` says), in parallel on the current rayon pool; the result does not
/// depend on the pool.
#[allow(clippy::too_many_arguments)]
pub fn run_samples(
    world: &World,
    scene_at_rest: bool,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &SuiteSpec,
    sampling: &Sampling,
    seed: u64,
    nominal: (bool, &Outcome),
) -> Robustness {
    let objects = world.objects.len();
    let trials: Vec<SampleTrial> = (1..sampling.samples)
        .into_par_iter()
        .map(|k| {
            let draw = sampling.uncertainty.draw(seed, k as u64, objects);
            let mut world = world.clone();
            let (at_rest, outcome) = run_drawn(&mut world, gripper, pose, suite, &draw);
            SampleTrial {
                sample: k,
                success: scene_at_rest && at_rest && outcome.success && !outcome.reason.is_fault(),
                draw,
                outcome,
            }
        })
        .collect();
    Robustness::new(nominal, sampling.uncertainty, seed, trials)
}

/// The Wilson score interval for `k` successes in `n` trials at 95 %: (low, high).
pub fn wilson_95(k: usize, n: usize) -> (f32, f32) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, 1.959964f64);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    (((c - h).max(0.0)) as f32, ((c + h).min(1.0)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_its_formula_at_known_points() {
        let close =
            |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).abs() < 1e-3 && (a.1 - b.1).abs() < 1e-3;
        assert!(
            close(wilson_95(0, 10), (0.0, 0.2775)),
            "{:?}",
            wilson_95(0, 10)
        );
        assert!(
            close(wilson_95(10, 10), (0.7225, 1.0)),
            "{:?}",
            wilson_95(10, 10)
        );
        assert!(
            close(wilson_95(5, 10), (0.2366, 0.7634)),
            "{:?}",
            wilson_95(5, 10)
        );
        assert_eq!(wilson_95(0, 0), (0.0, 1.0));
    }

    #[test]
    fn sample_zero_is_nominal_and_draws_follow_the_seed_and_the_sigmas() {
        let u = preset("typical").unwrap();
        assert_eq!(u.draw(7, 0, 1), Draw::NOMINAL);
        assert_eq!(u.draw(7, 3, 1), u.draw(7, 3, 1));
        assert_ne!(u.draw(7, 3, 1), u.draw(7, 4, 1));
        assert_ne!(u.draw(7, 3, 1), u.draw(8, 3, 1));
        assert_eq!(Uncertainty::NONE.draw(7, 3, 1), Draw::NOMINAL);
        // Over many draws the spread is the preset's.
        let xs: Vec<f32> = (1..2001).map(|k| u.draw(1, k, 1).dx_m * 1e3).collect();
        let sd = (xs.iter().map(|x| x * x).sum::<f32>() / xs.len() as f32).sqrt();
        assert!((sd - 3.0).abs() < 0.2, "σ of x {sd} mm");
        let h = preset("harsh").unwrap();
        assert!(
            h.grasp_xy_mm > u.grasp_xy_mm
                && u.grasp_xy_mm > preset("calibrated").unwrap().grasp_xy_mm
        );
        assert!(preset("wild").unwrap_err().contains("calibrated"));
    }

    #[test]
    fn samples_add_up_and_a_held_trial_in_a_moving_scene_fails_as_not_at_rest() {
        use crate::trial::Reason;
        let sample = |k: usize, reason: Reason, success: bool| SampleTrial {
            sample: k,
            draw: Draw::NOMINAL,
            success,
            outcome: Outcome::ended(reason),
        };
        let r = Robustness::new(
            (false, &Outcome::ended(Reason::Held)),
            Uncertainty::NONE,
            1,
            vec![
                sample(1, Reason::Held, true),
                sample(2, Reason::Slipped, false),
                sample(3, Reason::Held, true),
            ],
        );
        assert_eq!((r.samples, r.held), (4, 2));
        assert_eq!(r.p_success, 0.5);
        assert_eq!(r.p_success_ci95, wilson_95(2, 4));
        let failures: Vec<(&str, usize)> =
            r.failures.iter().map(|(k, v)| (k.as_str(), *v)).collect();
        assert_eq!(failures, vec![("not_at_rest", 1), ("slipped", 1)]);
        assert!(r.summary().trials.is_empty() && r.trials.len() == 3);
    }
}
