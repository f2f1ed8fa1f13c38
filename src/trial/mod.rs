//! Stage 4, the physical grasp trial: pre-grasp, descent with an approach-collision check, closing
//! under the force limit, lift, hold. The object is moved only by contact; success is measured.
//!
//! Here: what a trial is given and answers ([`Outcome`], [`Reason`]), the checks on a grasp
//! before it ([`check_grasp`]) and the trial's driver ([`run_observed`]); `phases.rs` holds the
//! phases in order, `height.rs` the top-down height rule, `touch.rs` the contact queries every
//! phase's check reads; `batch.rs` the `trials` command and `uncertainty.rs` trials under drawn
//! errors.

pub mod batch;
mod height;
mod phases;
mod touch;
pub mod uncertainty;

use std::time::Instant;

use rapier3d::math::{Pose, Rotation};
use serde::{Deserialize, Serialize};

use crate::gripper::{Gripper, GripperHandles};
use crate::physics::world::{ObjectPose, World};
use crate::scene::spec::TrialSpec;

pub use crate::grasp::GraspPose;
pub use height::surface_height;
pub use touch::robot_touch_forces;

use height::grasp_height;
use phases::{ApproachPath, Trial};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// Held: lifted and touching both fingers.
    Held,
    /// Touched or pushed an object on the way down.
    ApproachCollision,
    /// Closed on nothing.
    Empty,
    /// Gripped between both pads, but the object was not carried up.
    Slipped,
    /// Closed with the object against one pad only: the fingers pushed it (or turned it) out
    /// from between them as they closed, and it was not carried up. BURG's toolkit calls it a
    /// collision with the target; `slipped` is kept for objects both pads held.
    PushedAway,
    /// Non-finite state or a body moving impossibly fast: the simulation blew up.
    Unstable,
    /// An object sank through the table.
    Tunnelled,
    /// An object left the workspace (flung off the table's region).
    LeftWorkspace,
    /// Bodies overlapped deeper than the solver can be trusted with.
    Penetration,
}

impl Reason {
    /// A fault of the simulation, not an outcome of the grasp.
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            Reason::Unstable | Reason::Tunnelled | Reason::LeftWorkspace | Reason::Penetration
        )
    }
}

/// Limits beyond which a trial is a simulation fault rather than a result.
pub const MAX_SPEED_MPS: f32 = 10.0;
pub const MAX_ANGULAR_SPEED_RADPS: f32 = 200.0;
/// Below the table top, centre of mass.
pub const TUNNEL_DEPTH_M: f32 = 0.01;
/// Beyond the table's edges, or above it.
pub const WORKSPACE_MARGIN_M: f32 = 0.5;
pub const MAX_PENETRATION_M: f32 = 0.01;
/// Physics steps between the (dearer) penetration checks.
const PENETRATION_EVERY: u64 = 8;

/// The first fault in the world's state, if any.
pub fn fault(world: &World, h: &GripperHandles) -> Option<Reason> {
    let half = [
        world.table_spec.size_m[0] / 2.0 + WORKSPACE_MARGIN_M,
        world.table_spec.size_m[1] / 2.0 + WORKSPACE_MARGIN_M,
    ];
    let bodies = &world.physics.bodies;
    for b in world
        .objects
        .iter()
        .map(|o| o.body)
        .chain(h.fingers)
        .chain([h.palm])
        .chain(h.links.iter().flatten().map(|(b, _)| *b))
    {
        let rb = &bodies[b];
        if !(rb.position().is_finite() && rb.linvel().is_finite() && rb.angvel().is_finite()) {
            return Some(Reason::Unstable);
        }
        if rb.linvel().length() > MAX_SPEED_MPS || rb.angvel().length() > MAX_ANGULAR_SPEED_RADPS {
            return Some(Reason::Unstable);
        }
    }
    for o in &world.objects {
        let c = bodies[o.body].center_of_mass();
        if c.z < -TUNNEL_DEPTH_M {
            return Some(Reason::Tunnelled);
        }
        if c.x.abs() > half[0] || c.y.abs() > half[1] || c.z > 2.0 * WORKSPACE_MARGIN_M + 1.0 {
            return Some(Reason::LeftWorkspace);
        }
    }
    if world.steps % PENETRATION_EVERY == 0 {
        let deepest = world
            .physics
            .contact_pairs()
            .flat_map(|p| p.manifolds().iter())
            .flat_map(|m| m.points.iter())
            .map(|p| -p.dist)
            .fold(0.0f32, f32::max);
        if deepest > MAX_PENETRATION_M {
            return Some(Reason::Penetration);
        }
    }
    None
}

/// What happened, with the measured figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Outcome {
    pub success: bool,
    pub reason: Reason,
    /// The object gripped (touching a finger after closing), if any.
    pub object: Option<String>,
    /// Gap between the fingers once closed on the object.
    pub closing_width_m: f32,
    /// Largest contact force on a finger while gripping: the sum of its contact points' normal
    /// forces from the object.
    pub peak_grip_force_n: f32,
    /// Largest force the object pressed a finger with along the closing axis while gripping:
    /// what the finger's motor pushes against. Below `peak_grip_force_n` wherever a finger is
    /// wedged between faces whose pushes cancel sideways (absent, 0, in older records).
    #[serde(default)]
    pub peak_squeeze_force_n: f32,
    /// How far the object moved relative to the palm during the hold.
    pub slip_mm: f32,
    /// How far the object rose.
    pub lift_m: f32,
    /// Height of the TCP at the grasp, above the table.
    pub grasp_height_m: f32,
    /// What the hand touched on its approach where that ended the trial (an object's name, or
    /// `table`); absent otherwise (and in older records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub touched: Option<String>,
    pub sim_time_s: f32,
    pub wall_ms: f32,
    /// Every object's pose at the end, for reproduction checks (left out of records).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub final_poses: Vec<ObjectPose>,
}

impl Outcome {
    /// A trial that ended for `reason` before any figure was measured (a success only when the
    /// reason is `held`).
    pub fn ended(reason: Reason) -> Outcome {
        Outcome {
            success: reason == Reason::Held,
            reason,
            object: None,
            closing_width_m: 0.0,
            peak_grip_force_n: 0.0,
            peak_squeeze_force_n: 0.0,
            slip_mm: 0.0,
            lift_m: 0.0,
            grasp_height_m: 0.0,
            touched: None,
            sim_time_s: 0.0,
            wall_ms: 0.0,
            final_poses: Vec::new(),
        }
    }
}

/// Runs a trial in `world` (settled, without a gripper); the gripper is added to it.
pub fn run(world: &mut World, gripper: &Gripper, grasp: &GraspPose, spec: &TrialSpec) -> Outcome {
    run_observed(world, gripper, grasp, spec, &mut |_, _| {})
}

/// [`run`], calling `observe` once when the gripper has been added and after every physics step
/// (recorders sample the world from it; it cannot change the trial).
///
/// The trial is its phases in order — [`Trial::pre_grasp`], [`Trial::descend`],
/// [`Trial::close`], [`Trial::lift`], [`Trial::hold`] — each with its own check, each ending the
/// trial with a reason where its check fails; a hand with another closing law changes one phase.
pub fn run_observed(
    world: &mut World,
    gripper: &Gripper,
    grasp: &GraspPose,
    spec: &TrialSpec,
    observe: &mut dyn FnMut(&World, &GripperHandles),
) -> Outcome {
    let started = Instant::now();
    let t0 = world.time_s;
    world.update_queries();
    let initial: Vec<Pose> = (0..world.objects.len())
        .map(|i| world.object_pose(i))
        .collect();
    // A top-down grasp turns the hand about +Z and takes its height from the height rule; a
    // grasp from any direction is carried out where it is given (its height error added).
    let palm_rot = hand_rotation(gripper, grasp);
    let grasp_z = match &grasp.frame {
        None => grasp_height(world, gripper, grasp, spec, palm_rot),
        Some(f) => f.z_m + spec.height_error_m,
    };
    let mut outcome = Outcome::ended(Reason::Empty);
    outcome.grasp_height_m = grasp_z;
    let path = ApproachPath::new(grasp, grasp_z, palm_rot, spec.pregrasp_height_m);
    let h = gripper.spawn(world, path.pre_grasp());
    // The hand's own solver iterations hold for its trial (clearing removes the hand after it).
    let suite_iterations = world.physics.integration_parameters.num_solver_iterations;
    if let Some(n) = gripper.config.solver_iterations {
        world.physics.integration_parameters.num_solver_iterations = n.max(suite_iterations);
    }
    observe(world, &h);
    let mut trial = Trial {
        world,
        gripper,
        spec,
        h,
        observe,
        grasp: *grasp,
        path,
        outcome,
        between_pads: false,
    };
    let ended = trial.phases(&initial);
    let Trial {
        world, mut outcome, ..
    } = trial;
    world.physics.integration_parameters.num_solver_iterations = suite_iterations;
    if let Err(reason) = ended {
        outcome.reason = reason;
    }
    outcome.sim_time_s = world.time_s - t0;
    outcome.wall_ms = started.elapsed().as_secs_f32() * 1000.0;
    outcome.final_poses = world.object_poses();
    outcome
}

/// The hand's canonical frame's rotation in the world for `grasp`: its frame's, or for a
/// top-down grasp the turn about +Z that points the closing axis along its yaw.
pub fn hand_rotation(gripper: &Gripper, grasp: &GraspPose) -> Rotation {
    match &grasp.frame {
        None => gripper.palm_rotation(grasp.yaw_deg),
        Some(f) => unit_rotation(f.rotation),
    }
}

/// A quaternion as a rotation: normalised, unless it is already of unit length (so that a
/// rotation written out and read back is the same rotation, bit for bit).
fn unit_rotation(q: [f32; 4]) -> Rotation {
    let r = Rotation::from_array(q);
    if (r.length_squared() - 1.0).abs() <= 2.0 * f32::EPSILON {
        r
    } else {
        r.normalize()
    }
}

/// The highest a grasp's fingertips may be put above the table top: objects are at most 1 m.
pub const MAX_FINGERTIP_Z_M: f32 = 1.0;

/// Whether `hand` can make grasp `g` on `table` (centred at the origin, its top at z = 0): an
/// error naming the limit for a grasp off the table top or fingertips below it (or more than
/// [`MAX_FINGERTIP_Z_M`] above); for an opening wider than the hand opens, the note that it is
/// tried at the hand's widest (as the fingers would be).
pub fn check_grasp(
    g: &GraspPose,
    table: &crate::scene::TableSpec,
    hand: &Gripper,
) -> Result<Option<String>, String> {
    let [hx, hy] = table.size_m.map(|s| s / 2.0);
    if !(g.x_m.abs() <= hx && g.y_m.abs() <= hy) {
        let short = |v: f32| {
            if v.abs() < 1e4 {
                format!("{v}")
            } else {
                format!("{v:e}")
            }
        };
        return Err(format!(
            "the grasp at ({}, {}) m is off the table: its top spans x and y within ±{hx} × ±{hy} m \
             ([table] size_m)",
            short(g.x_m),
            short(g.y_m)
        ));
    }
    if let Some(why) = g.problem() {
        return Err(why);
    }
    if let Some(f) = &g.frame {
        if g.fingertip_z_m.is_some() {
            return Err(
                "fingertip_z_m is a top-down grasp's height; a grasp with a frame gives \
                        its TCP's (frame.z_m)"
                    .into(),
            );
        }
        if !(0.0..=MAX_FINGERTIP_Z_M).contains(&f.z_m) {
            return Err(format!(
                "the grasp frame puts the TCP at z = {} m: it must lie in 0–{MAX_FINGERTIP_Z_M} m \
                 above the table top (z = 0)",
                f.z_m
            ));
        }
    }
    if let Some(z) = g.fingertip_z_m {
        if !(0.0..=MAX_FINGERTIP_Z_M).contains(&z) {
            return Err(format!(
                "fingertip_z_m {z} m puts the fingertips {}: it must lie in 0–{MAX_FINGERTIP_Z_M} \
                 m above the table top (z = 0)",
                if z < 0.0 {
                    "below the table top"
                } else {
                    "far above the table"
                }
            ));
        }
    }
    Ok((g.opening_m > hand.max_opening_m + 1e-5).then(|| {
        format!(
            "opening_m {} m is wider than the hand opens ({:.1} mm): tried at its widest",
            g.opening_m,
            hand.max_opening_m * 1000.0
        )
    }))
}
