//! Clearing a cluttered table, VGN's protocol (Breyer et al., CoRL 2020): look, grasp the top
//! detection, take away what was held, let the rest settle, look again; until the table is clear,
//! K grasps in a row have failed, or the detector finds nothing. Every attempt starts from the
//! world as the previous one left it: what a failed grasp pushed stays pushed.
//!
//! The round's bookkeeping lives here so that `run` (with a detector) and `replay --verify` (with
//! the recorded grasps) step the world identically.

use serde::{Deserialize, Serialize};

use crate::grasp::{Grasp, GraspPose};
use crate::physics::world::{decode_user_data, ColliderRole};
use crate::physics::SettleReport;
use crate::physics::World;
use crate::render::{self, Frame};
use crate::scene::Suite;
use crate::trial::{Outcome, Reason};

/// When a round stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClearSettings {
    /// Consecutive failed attempts that end a round (VGN: 2).
    pub max_failures: usize,
}

impl Default for ClearSettings {
    fn default() -> Self {
        ClearSettings { max_failures: 2 }
    }
}

impl ClearSettings {
    /// No round runs longer than this many attempts, whatever the detector does: each success
    /// takes an object away, and at most `max_failures − 1` failures come between two.
    pub fn attempt_limit(&self, objects: usize) -> usize {
        objects + self.max_failures.max(1) * (objects + 1)
    }
}

/// Why a round ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoundEnd {
    /// No object is left on the table.
    Cleared,
    /// `max_failures` attempts in a row failed.
    Failures,
    /// The detector returned no grasp.
    NoDetection,
    /// A trial's simulation faulted: the world cannot be trusted any further.
    Fault,
    /// The safety limit on attempts (see [`ClearSettings::attempt_limit`]).
    AttemptLimit,
}

/// One attempt of a round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// 0 for the first, on the round's first image.
    pub index: usize,
    pub grasp: Grasp,
    pub grasp_world: GraspPose,
    pub outcome: Outcome,
    /// Objects on the table when the image was taken.
    pub objects_before: usize,
    /// The object taken away because it was held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub removed: Option<String>,
    /// Objects that ended off the table and were taken away (not counted as cleared).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub knocked_off: Vec<String>,
    pub detect_ms: f32,
    /// The world after the attempt did not come to rest again.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unsettled: bool,
}

/// What happened in one round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Round {
    /// Objects on the table at the first image.
    pub placed: usize,
    /// Objects taken away held.
    pub cleared: usize,
    pub attempts: Vec<Attempt>,
    pub end: RoundEnd,
}

impl Round {
    /// Held attempts.
    pub fn held(&self) -> usize {
        self.attempts
            .iter()
            .filter(|a| a.outcome.success && !a.outcome.reason.is_fault())
            .count()
    }
}

/// What [`after_attempt`] did to the world.
#[derive(Debug, Clone, PartialEq)]
pub struct AfterAttempt {
    pub removed: Option<String>,
    pub knocked_off: Vec<String>,
    pub settle: SettleReport,
}

impl World {
    /// Takes the gripper (every body with a robot collider) out of the world.
    pub fn remove_robot(&mut self) {
        let mut robot: Vec<_> = self
            .physics
            .colliders
            .iter()
            .filter(|(_, c)| decode_user_data(c.user_data).1 == ColliderRole::Robot)
            .filter_map(|(_, c)| c.parent())
            .collect();
        robot.sort_by_key(|h| h.into_raw_parts());
        robot.dedup();
        for b in robot {
            self.physics.remove_body(b);
        }
    }

    /// Takes object `i` out of the world (lifted away); the others keep their mask ids.
    pub fn remove_object(&mut self, i: usize) -> String {
        let o = self.objects.remove(i);
        self.physics.remove_body(o.body);
        o.name
    }
}

/// After a trial on the round's world: the gripper leaves, taking a held object with it; objects
/// knocked off the table are taken away; the rest settle as the physics leaves them.
pub fn after_attempt(world: &mut World, outcome: &Outcome, suite: &Suite) -> AfterAttempt {
    world.remove_robot();
    let removed = outcome
        .object
        .as_deref()
        .filter(|_| outcome.success)
        .and_then(|name| world.objects.iter().position(|o| o.name == name))
        .map(|i| world.remove_object(i));
    // Off the table before settling too: a falling object never comes to rest.
    let mut knocked_off = take_off_table(world);
    let settle = world.settle(&suite.spec.physics);
    knocked_off.extend(take_off_table(world));
    world.update_queries();
    AfterAttempt {
        removed,
        knocked_off,
        settle,
    }
}

fn take_off_table(world: &mut World) -> Vec<String> {
    let mut off = world.objects_off_table();
    off.sort_unstable_by(|a, b| b.cmp(a));
    let mut names: Vec<String> = off.into_iter().map(|i| world.remove_object(i)).collect();
    names.reverse();
    names
}

/// The detector's seed for attempt `index` of a round whose first attempt had `first_seed`.
pub fn attempt_seed(first_seed: u64, index: usize) -> u64 {
    if index == 0 {
        first_seed
    } else {
        crate::util::mix_seed(first_seed, index as u64)
    }
}

/// The camera's image of the round's world now. Every image of a round has the round's render
/// seed: the light and the objects' colours stay as they were while objects go.
pub fn look(world: &World, suite: &Suite, seed: u64) -> Frame {
    let camera = render::Camera::from(&suite.spec.camera);
    render::render(
        world,
        &camera,
        &suite.spec.render,
        suite.spec.camera.noise.as_ref(),
        seed,
    )
}

/// Whether an attempt failed for the round's count (a fault is a failure too).
pub fn failed(outcome: &Outcome) -> bool {
    !(outcome.success && outcome.reason == Reason::Held)
}
