//! `try --samples N`: one given grasp tried N times, each in a fresh copy of the settled scene
//! with its own draw of the robot's and the object's uncertainty; sample 0 is the nominal trial.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use super::{given_pose, GivenGrasp, RunError};
use crate::grasp::GraspPose;
use crate::gripper::Gripper;
use crate::pipeline;
use crate::scene::{MeshCache, Scene, Suite};
use crate::trial::uncertainty::{wilson_95, Draw, Uncertainty};
use crate::trial::Reason;

/// One sample of a grasp.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    pub sample: usize,
    pub draw: Draw,
    pub success: bool,
    pub reason: Reason,
}

/// What the samples of one grasp found.
#[derive(Debug, Clone, Serialize)]
pub struct Sampled {
    pub scene: String,
    pub grasp: GraspPose,
    pub uncertainty: Uncertainty,
    pub samples: usize,
    pub held: usize,
    pub p_success: f32,
    /// The Wilson 95 % interval of `p_success`.
    pub p_success_ci95: (f32, f32),
    /// Failed samples by reason.
    pub failures: BTreeMap<String, usize>,
    /// Why no sample can be trusted (the scene never came to rest), as `run` would judge it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
    pub trials: Vec<Sample>,
}

/// The seed of a scene's grasp draws: from the suite's seed and the scene's place in it, so a
/// grasp's samples never depend on the order or the threads they run on.
fn grasp_seed(suite: &Suite, scene: &Scene) -> u64 {
    (suite.spec.seed ^ 0x0005_EED0_F5A3_F1E5_u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (scene.index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
}

/// Tries `given` `samples` times under `uncertainty` (in parallel on the current rayon pool;
/// the result does not depend on it).
pub fn try_samples(
    suite: &Suite,
    scene: &Scene,
    gripper: &Gripper,
    cache: &MeshCache,
    given: GivenGrasp,
    uncertainty: &Uncertainty,
    samples: usize,
) -> Result<Sampled, RunError> {
    let prepared =
        pipeline::prepare(suite, scene, cache, None).map_err(|source| RunError::Prepare {
            scene: scene.name.clone(),
            source,
        })?;
    let (_, pose) = given_pose(&prepared, given)?;
    let fault = prepared.not_at_rest();
    let seed = grasp_seed(suite, scene);
    let protocol = &suite.spec.trial;
    let trials: Vec<Sample> = (0..samples)
        .into_par_iter()
        .map(|k| {
            let draw = uncertainty.draw(seed, k as u64);
            let mut world = prepared.world.clone();
            draw.apply(&mut world);
            let o = crate::trial::run(&mut world, gripper, &draw.grasp(&pose), protocol);
            Sample {
                sample: k,
                draw,
                success: fault.is_none() && o.success,
                reason: o.reason,
            }
        })
        .collect();
    let held = trials.iter().filter(|t| t.success).count();
    let mut failures = BTreeMap::new();
    for t in trials.iter().filter(|t| !t.success) {
        *failures.entry(super::report::snake(&t.reason)).or_insert(0) += 1;
    }
    Ok(Sampled {
        scene: scene.name.clone(),
        grasp: pose,
        uncertainty: *uncertainty,
        samples,
        held,
        p_success: held as f32 / samples.max(1) as f32,
        p_success_ci95: wilson_95(held, samples),
        failures,
        fault,
        trials,
    })
}
