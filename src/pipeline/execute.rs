//! Stage 4 for one grasp: carried out on a fresh copy of the prepared (settled) world, so that
//! every grasp of a scene meets the same scene.

use serde::{Deserialize, Serialize};

use super::Prepared;
use crate::grasp::{Grasp, GraspPose};
use crate::gripper::Gripper;
use crate::physics::World;
use crate::record::{BodyGeometry, Snapshot};
use crate::scene::spec::TrialSpec;
use crate::trial::uncertainty::{Robustness, Sampling};
use crate::trial::{self, Outcome};

/// One executed grasp of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Executed {
    /// 0 for the detector's best.
    pub rank: usize,
    pub grasp: Grasp,
    pub outcome: Outcome,
    /// Its samples under uncertainty, when the run sampled (`run --samples`:
    /// [`crate::trial::uncertainty::run_samples`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<Robustness>,
}

/// The world through one trial, sampled for `/world` at [`crate::record::WORLD_HZ`].
#[derive(Debug, Clone)]
pub struct Tape {
    pub bodies: Vec<BodyGeometry>,
    pub snapshots: Vec<Snapshot>,
}

/// Carries `pose` out on a copy of the prepared world.
pub fn execute(
    prepared: &Prepared,
    gripper: &Gripper,
    pose: &GraspPose,
    protocol: &TrialSpec,
) -> Outcome {
    let mut world = prepared.world.clone();
    trial::run(&mut world, gripper, pose, protocol)
}

/// As [`execute_taped`] on `world` itself, which the trial then leaves as it ended, gripper and
/// all (a clearing round goes on from there: [`super::clear::after_attempt`]).
pub fn execute_taped_in(
    world: &mut World,
    gripper: &Gripper,
    pose: &GraspPose,
    protocol: &TrialSpec,
) -> (Outcome, Tape) {
    let dt = world.physics.integration_parameters.dt;
    let stride = ((1.0 / (crate::record::WORLD_HZ * dt)).floor() as u64).max(1);
    let t0 = world.time_s;
    let mut bodies: Vec<BodyGeometry> = Vec::new();
    let mut snapshots = Vec::new();
    let mut first_step = None;
    let outcome = trial::run_observed(world, gripper, pose, protocol, &mut |w, h| {
        if bodies.is_empty() {
            bodies = crate::record::world::geometry(w, Some(h));
        }
        let s0 = *first_step.get_or_insert(w.steps);
        if w.steps - s0 >= stride * snapshots.len() as u64 {
            snapshots.push(crate::record::world::snapshot(w, &bodies, w.time_s - t0));
        }
    });
    if snapshots.last().is_some_and(|s| s.t_s < world.time_s - t0) {
        snapshots.push(crate::record::world::snapshot(
            world,
            &bodies,
            world.time_s - t0,
        ));
    }
    (outcome, Tape { bodies, snapshots })
}

/// As [`execute`], with the world sampled at [`crate::record::WORLD_HZ`] of simulated time and at
/// the state the outcome was judged on. The outcome is the same as without the tape (the
/// observer only reads).
pub fn execute_taped(
    prepared: &Prepared,
    gripper: &Gripper,
    pose: &GraspPose,
    protocol: &TrialSpec,
) -> (Outcome, Tape) {
    execute_taped_in(&mut prepared.world.clone(), gripper, pose, protocol)
}

/// Samples 1 to N − 1 of a grasp carried out on `prepared`, whose nominal trial (sample 0) ended
/// in `outcome`: what `run`, `try` and `label` take; a sample holds only in a scene that had come
/// to rest.
pub fn execute_samples(
    prepared: &Prepared,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &crate::scene::spec::SuiteSpec,
    sampling: &Sampling,
    seed: u64,
    outcome: &Outcome,
) -> Robustness {
    let at_rest = prepared.settle.at_rest;
    let held = at_rest && outcome.success && !outcome.reason.is_fault();
    let world = &prepared.world;
    trial::uncertainty::run_samples(
        world,
        at_rest,
        gripper,
        pose,
        suite,
        sampling,
        seed,
        (held, outcome),
    )
}
