//! Stage 4 for one grasp: carried out on a fresh copy of the prepared (settled) world, so that
//! every grasp of a scene meets the same scene.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Prepared;
use crate::grasp::{Grasp, GraspPose};
use crate::gripper::Gripper;
use crate::record::{BodyGeometry, Snapshot};
use crate::scene::spec::TrialSpec;
use crate::scene::World;
use crate::trial::uncertainty::{Draw, Robustness, SampleTrial, Sampling};
use crate::trial::{self, Outcome};

/// One executed grasp of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Executed {
    /// 0 for the detector's best.
    pub rank: usize,
    pub grasp: Grasp,
    pub outcome: Outcome,
    /// Its samples under uncertainty, when the run sampled (`run --samples`).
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

/// One sample of a grasp under uncertainty: `world` (a copy of the settled scene) gets the
/// draw's moves, friction and mass, then the robot carries out the drawn grasp with the drawn
/// force and speed. Returns whether the moved scene came to rest again, and the outcome.
pub fn execute_drawn(
    world: &mut World,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &crate::scene::spec::SuiteSpec,
    draw: &Draw,
) -> (bool, Outcome) {
    let at_rest = draw.apply(world, &suite.physics);
    let outcome = trial::run(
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
pub fn execute_samples(
    world: &World,
    scene_at_rest: bool,
    gripper: &Gripper,
    pose: &GraspPose,
    suite: &crate::scene::spec::SuiteSpec,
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
            let (at_rest, outcome) = execute_drawn(&mut world, gripper, pose, suite, &draw);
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
