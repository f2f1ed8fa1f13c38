//! What a real robot adds to a grasp: its pose lands millimetres and degrees away, and the
//! object's friction and mass are guesses. A trial tried under an [`Uncertainty`] draws each of
//! those per sample; the share of samples that held is the grasp's probability of success.

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::grasp::GraspPose;
use crate::scene::world::World;

/// Standard deviations of what a trial does not know exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Uncertainty {
    /// The grasp's position error, each of x and y (mm).
    pub grasp_xy_mm: f32,
    /// The grasp's yaw error (degrees).
    pub grasp_yaw_deg: f32,
    /// The object's friction coefficient, relative (0.2: a σ of 20 %).
    pub friction_rel: f32,
    /// The object's mass (and its inertia with it), relative.
    pub mass_rel: f32,
}

impl Default for Uncertainty {
    fn default() -> Self {
        Uncertainty::NONE
    }
}

impl Uncertainty {
    pub const NONE: Uncertainty = Uncertainty {
        grasp_xy_mm: 0.0,
        grasp_yaw_deg: 0.0,
        friction_rel: 0.0,
        mass_rel: 0.0,
    };
}

/// The named presets, with where their figures come from.
pub const PRESETS: &[(&str, Uncertainty, &str)] = &[
    ("none", Uncertainty::NONE, "the nominal trial every time"),
    (
        "calibrated",
        Uncertainty {
            grasp_xy_mm: 1.0,
            grasp_yaw_deg: 1.0,
            friction_rel: 0.05,
            mass_rel: 0.05,
        },
        "a hand-eye calibration good to about a millimetre and a degree",
    ),
    (
        "typical",
        Uncertainty {
            grasp_xy_mm: 3.0,
            grasp_yaw_deg: 3.0,
            friction_rel: 0.2,
            mass_rel: 0.2,
        },
        "a tabletop arm with an RGB-D camera: a few millimetres and degrees, friction and mass \
         known to about 20 %",
    ),
    (
        "harsh",
        Uncertainty {
            grasp_xy_mm: 6.0,
            grasp_yaw_deg: 6.0,
            friction_rel: 0.35,
            mass_rel: 0.35,
        },
        "a loosely calibrated setup and objects whose material is a guess",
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

/// One sample's draw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Draw {
    pub dx_m: f32,
    pub dy_m: f32,
    pub dyaw_deg: f32,
    pub friction_scale: f32,
    pub mass_scale: f32,
}

impl Draw {
    /// Sample 0's draw: the nominal trial.
    pub const NOMINAL: Draw = Draw {
        dx_m: 0.0,
        dy_m: 0.0,
        dyaw_deg: 0.0,
        friction_scale: 1.0,
        mass_scale: 1.0,
    };

    /// The grasp the robot actually carries out.
    pub fn grasp(&self, g: &GraspPose) -> GraspPose {
        GraspPose {
            x_m: g.x_m + self.dx_m,
            y_m: g.y_m + self.dy_m,
            yaw_deg: g.yaw_deg + self.dyaw_deg,
            ..*g
        }
    }

    /// Scales every object's friction and mass (its inertia with it, the centre of mass kept).
    pub fn apply(&self, world: &mut World) {
        if *self == Draw::NOMINAL {
            return;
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
    }
}

impl Uncertainty {
    /// Sample `sample`'s draw from the seed of its grasp: sample 0 is always the nominal trial,
    /// so the first of N samples is the trial without uncertainty, bit for bit.
    pub fn draw(&self, grasp_seed: u64, sample: u64) -> Draw {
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
        Draw {
            dx_m: n(self.grasp_xy_mm) * 1e-3,
            dy_m: n(self.grasp_xy_mm) * 1e-3,
            dyaw_deg: n(self.grasp_yaw_deg),
            friction_scale: scale(n(self.friction_rel)),
            mass_scale: scale(n(self.mass_rel)),
        }
    }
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
        assert_eq!(u.draw(7, 0), Draw::NOMINAL);
        assert_eq!(u.draw(7, 3), u.draw(7, 3));
        assert_ne!(u.draw(7, 3), u.draw(7, 4));
        assert_ne!(u.draw(7, 3), u.draw(8, 3));
        assert_eq!(Uncertainty::NONE.draw(7, 3), Draw::NOMINAL);
        // Over many draws the spread is the preset's.
        let xs: Vec<f32> = (1..2001).map(|k| u.draw(1, k).dx_m * 1e3).collect();
        let sd = (xs.iter().map(|x| x * x).sum::<f32>() / xs.len() as f32).sqrt();
        assert!((sd - 3.0).abs() < 0.2, "σ of x {sd} mm");
        let h = preset("harsh").unwrap();
        assert!(
            h.grasp_xy_mm > u.grasp_xy_mm
                && u.grasp_xy_mm > preset("calibrated").unwrap().grasp_xy_mm
        );
        assert!(preset("wild").unwrap_err().contains("calibrated"));
    }
}
