//! Cluttered arrangements, as VGN's simulated benchmark makes them (Breyer et al., CoRL 2020): a
//! **pile** is objects dropped one by one into a box standing on the table, the box lifted away
//! before anyone looks; **packed** is objects standing upright side by side, each placed only where
//! it touches nothing. This is the arrangement's description and its starting poses; both are made
//! in physics when the world is built (`physics::arrange`), so that every stage that builds the
//! scene (run, label, try, replay) meets the same clutter.

use super::spec::{ArrangementSpec, ObjectSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How some of a scene's objects are arranged, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Clutter {
    pub arrangement: ArrangementSpec,
    /// Centre of the square region (world x, y).
    pub center_m: [f32; 2],
    pub region_m: f32,
    /// The objects it arranges (indices into the scene's objects), in the order they go in.
    pub objects: Vec<usize>,
    /// Draws the packed placements.
    pub seed: u64,
}

impl Clutter {
    /// A clutter of `objects` (the generated specs, changed in place to the arrangement's
    /// starting poses: a pile's any orientation over the middle third of the region, as VGN drops
    /// them; packed objects upright). `objects` indices are filled in by the caller.
    pub fn new(
        arrangement: ArrangementSpec,
        center_m: [f32; 2],
        region_m: f32,
        specs: &mut [(ObjectSpec, Option<String>)],
        seed: u64,
    ) -> Clutter {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (o, _) in specs.iter_mut() {
            match arrangement {
                ArrangementSpec::Pile => {
                    // Uniform over rotations: pitch's density goes with its cosine.
                    o.roll_deg = rng.random_range(-180.0..180.0);
                    o.pitch_deg = rng.random_range(-1.0f32..1.0).asin().to_degrees();
                    o.yaw_deg = rng.random_range(-180.0..180.0);
                    let third = region_m / 6.0;
                    o.x_m = center_m[0] + rng.random_range(-third..third);
                    o.y_m = center_m[1] + rng.random_range(-third..third);
                }
                ArrangementSpec::Packed => {
                    o.roll_deg = 0.0;
                    o.pitch_deg = 0.0;
                }
                ArrangementSpec::Scattered => {}
            }
        }
        Clutter {
            arrangement,
            center_m,
            region_m,
            objects: Vec::new(),
            seed: rng.random(),
        }
    }
}
