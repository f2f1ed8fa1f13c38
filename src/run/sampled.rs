//! `try --samples N`: one given grasp tried N times, each in a fresh copy of the settled scene
//! with its own draw of the robot's and the object's uncertainty; sample 0 is the nominal trial.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{given_pose, GivenGrasp, RunError};
use crate::grasp::GraspPose;
use crate::gripper::Gripper;
use crate::pipeline;
use crate::scene::{MeshCache, Scene, Suite};
use crate::trial::uncertainty::{grasp_seed, Draw, Sampling};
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
    pub sampling: Sampling,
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
    /// Sample 0's figures (closing width, forces, lift).
    pub nominal: crate::trial::Outcome,
    pub trials: Vec<Sample>,
    /// What was tried differs from what was given, and why (an opening past the stroke).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Tries `given` `sampling.samples` times (in parallel on the current rayon pool; the result
/// does not depend on it), its draws seeded as `run` seeds a scene's best grasp (rank 0).
pub fn try_samples(
    suite: &Suite,
    scene: &Scene,
    gripper: &Gripper,
    cache: &MeshCache,
    given: GivenGrasp,
    sampling: &Sampling,
) -> Result<Sampled, RunError> {
    let prepared = super::prepare_for_try(suite, scene, cache)?;
    try_samples_prepared(suite, scene, &prepared, gripper, given, sampling)
}

/// As [`try_samples`] on a scene already prepared.
pub fn try_samples_prepared(
    suite: &Suite,
    scene: &Scene,
    prepared: &pipeline::Prepared,
    gripper: &Gripper,
    given: GivenGrasp,
    sampling: &Sampling,
) -> Result<Sampled, RunError> {
    let (_, pose, note) = given_pose(prepared, given, suite, gripper)?;
    let fault = prepared.not_at_rest();
    let nominal = pipeline::execute(prepared, gripper, &pose, &suite.spec.trial);
    let nominal_success = fault.is_none() && nominal.success && !nominal.reason.is_fault();
    let seed = grasp_seed(suite.spec.seed, scene.index, 0);
    let r = pipeline::execute::execute_samples(
        prepared,
        gripper,
        &pose,
        &suite.spec,
        sampling,
        seed,
        &nominal,
    );
    let first = Sample {
        sample: 0,
        draw: Draw::NOMINAL,
        success: nominal_success,
        reason: nominal.reason,
    };
    let trials = std::iter::once(first)
        .chain(r.trials.iter().map(|t| Sample {
            sample: t.sample,
            draw: t.draw.clone(),
            success: t.success,
            reason: t.outcome.reason,
        }))
        .collect();
    Ok(Sampled {
        scene: scene.name.clone(),
        grasp: pose,
        sampling: sampling.clone(),
        samples: r.samples,
        held: r.held,
        p_success: r.p_success,
        p_success_ci95: r.p_success_ci95,
        failures: r.failures,
        fault,
        nominal,
        trials,
        note,
    })
}
