//! Stage 4, the physical grasp trial: pre-grasp, descent with an approach-collision check, closing
//! under the force limit, lift, hold. The object is moved only by contact; success is measured.

pub mod batch;
pub mod uncertainty;

use std::time::Instant;

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::gripper::{Gripper, GripperHandles};
use crate::physics::world::{ObjectPose, World};
use crate::scene::spec::TrialSpec;

pub use crate::grasp::GraspPose;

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
    let palm_rot = gripper.palm_rotation(grasp.yaw_deg);
    let initial: Vec<Pose> = (0..world.objects.len())
        .map(|i| world.object_pose(i))
        .collect();
    let grasp_z = grasp_height(world, gripper, grasp, spec, palm_rot);
    let mut outcome = Outcome::ended(Reason::Empty);
    outcome.grasp_height_m = grasp_z;
    let tcp_at = |z: f32| Pose::from_parts(Vector::new(grasp.x_m, grasp.y_m, z), palm_rot);
    let pre_z = grasp_z + spec.pregrasp_height_m;
    let h = gripper.spawn(world, tcp_at(pre_z));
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
        palm_rot,
        outcome,
        between_pads: false,
    };
    let ended = trial.phases(pre_z, grasp_z, &initial);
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

/// The TCP's height at the grasp: from the highest surface the jaws will sweep, as a depth
/// image of the grasp rectangle would give it (the centre alone sees the floor of a mug, and the
/// fingers would come down on its rim); over bare table the fingertips go down to the table
/// clearance; never so deep that the palm (or a linkage's knuckles) meets what lies under it.
fn grasp_height(
    world: &World,
    gripper: &Gripper,
    grasp: &GraspPose,
    spec: &TrialSpec,
    palm_rot: Rotation,
) -> f32 {
    let top =
        jaw_region_height(world, grasp, gripper.max_opening_m.min(grasp.opening_m)).unwrap_or(0.0);
    // Where the fingertips are with the hand opened for this grasp (a hinge's hang lower part
    // closed: measured, a 2F-85 opened to 4 cm started 9 mm lower than open and jammed on the table).
    let closure = gripper.closure_for(grasp.opening_m);
    let tip_below_tcp = gripper.fingertip_below_tcp_at(closure);
    // The top under the jaws, or anything higher under the rest of the palm's footprint
    // (measured: a 12 cm palm came down on a part of the object 36 mm from the jaws when only the
    // jaws' band was probed).
    let under_palm = palm_region_height(world, grasp, gripper, palm_rot)
        .unwrap_or(0.0)
        .max(top);
    let tip_z = grasp.fingertip_z_m.unwrap_or_else(|| {
        (top - spec.fingertip_depth_m)
            .min(top * spec.fingertip_height_fraction)
            .max(under_palm - 0.8 * gripper.reach_m())
            // Pads that move down as they close start high enough to clear the table.
            .max(spec.table_clearance_m + gripper.pad_drop_after(closure))
    }) + spec.height_error_m;
    tip_z + tip_below_tcp
}

/// A trial in progress: the world with the hand in it, and what has been measured so far.
/// Each phase returns `Err(reason)` when the trial ends in it.
struct Trial<'a, 'o> {
    world: &'a mut World,
    gripper: &'a Gripper,
    spec: &'a TrialSpec,
    h: GripperHandles,
    observe: &'o mut dyn FnMut(&World, &GripperHandles),
    grasp: GraspPose,
    palm_rot: Rotation,
    outcome: Outcome,
    /// Whether both pads touched the gripped object once the hand had closed.
    between_pads: bool,
}

type Phase<T = ()> = Result<T, Reason>;

impl Trial<'_, '_> {
    fn phases(&mut self, pre_z: f32, grasp_z: f32, initial: &[Pose]) -> Phase {
        let closure_open = self.pre_grasp(pre_z)?;
        self.descend(pre_z, initial)?;
        let obj = self.close(grasp_z, closure_open)?;
        let z_before = self.world.object_pose(obj).translation.z;
        self.lift(grasp_z, obj)?;
        self.hold(grasp_z + self.spec.lift_height_m, obj, z_before)
    }

    fn dt(&self) -> f32 {
        self.world.physics.integration_parameters.dt
    }

    fn tcp_at(&self, z: f32) -> Pose {
        Pose::from_parts(
            Vector::new(self.grasp.x_m, self.grasp.y_m, z),
            self.palm_rot,
        )
    }

    fn move_palm(&mut self, tcp: Pose) {
        let palm = tcp * Pose::from_translation(-self.gripper.tcp);
        self.world.physics.bodies[self.h.palm].set_next_kinematic_position(palm);
    }

    /// One physics step with the palm at `tcp`; a fault ends the trial.
    fn step_at(&mut self, tcp: Pose) -> Phase {
        self.move_palm(tcp);
        self.world.step();
        (self.observe)(self.world, &self.h);
        match fault(self.world, &self.h) {
            Some(r) => Err(r),
            None => Ok(()),
        }
    }

    /// The fingers open to the grasp's opening above the scene; the closure that opening is.
    fn pre_grasp(&mut self, pre_z: f32) -> Phase<f32> {
        let g = self.gripper;
        let closure_open = g.closure_for(self.grasp.opening_m);
        g.set_closure(self.world, &self.h, closure_open);
        for _ in 0..steps(0.3, self.dt()) {
            self.step_at(self.tcp_at(pre_z))?;
        }
        Ok(closure_open)
    }

    /// Down to the grasp height; touching an object harder than the approach force, or moving
    /// one farther than the approach move, ends it.
    fn descend(&mut self, pre_z: f32, initial: &[Pose]) -> Phase {
        let spec = self.spec;
        let n = steps(spec.pregrasp_height_m / spec.descend_speed_mps, self.dt());
        for k in 1..=n {
            self.step_at(self.tcp_at(pre_z - spec.pregrasp_height_m * k as f32 / n as f32))?;
            let world = &*self.world;
            let force = robot_touch_forces(world, &self.h)
                .iter()
                .map(|(_, f)| *f)
                .fold(0.0, f32::max);
            let moved = (0..world.objects.len())
                .map(|i| (world.object_pose(i).translation - initial[i].translation).length())
                .fold(0.0, f32::max);
            if force > spec.approach_force_n || moved > spec.approach_move_m {
                return Err(Reason::ApproachCollision);
            }
        }
        Ok(())
    }

    /// Ramps the motors' target closed at the closing speed, lets the grip settle, and measures
    /// the gap; the object touching the most pads is the one gripped (none: empty).
    fn close(&mut self, grasp_z: f32, closure_open: f32) -> Phase<usize> {
        let g = self.gripper;
        let travel = g.travel_m(0).max(1e-6);
        let n = steps(
            (1.0 - closure_open) * travel / g.closing_speed_mps,
            self.dt(),
        );
        for k in 1..=n {
            g.set_closure(
                self.world,
                &self.h,
                closure_open + (1.0 - closure_open) * k as f32 / n as f32,
            );
            self.step_at(self.tcp_at(grasp_z))?;
        }
        g.set_closure(self.world, &self.h, 1.0);
        for _ in 0..steps(self.spec.grip_settle_s, self.dt()) {
            self.step_at(self.tcp_at(grasp_z))?;
        }
        self.outcome.closing_width_m = g.measured_opening(self.world, &self.h);
        // Non-finite states never get here: every step's fault check ends the trial.
        let obj = gripped_object(self.world, &self.h).ok_or(Reason::Empty)?;
        self.outcome.object = Some(self.world.objects[obj].name.clone());
        self.between_pads = touching_both_pads(self.world, &self.h, obj);
        Ok(obj)
    }

    /// The grip's forces on `obj`, kept at their peaks.
    fn measure_grip(&mut self, obj: usize) {
        let o = &mut self.outcome;
        o.peak_grip_force_n = o
            .peak_grip_force_n
            .max(finger_force(self.world, &self.h, obj));
        o.peak_squeeze_force_n = o
            .peak_squeeze_force_n
            .max(finger_squeeze_force(self.world, &self.h, obj));
    }

    fn lift(&mut self, grasp_z: f32, obj: usize) -> Phase {
        let spec = self.spec;
        let n = steps(spec.lift_time_s, self.dt());
        for k in 1..=n {
            self.step_at(self.tcp_at(grasp_z + spec.lift_height_m * k as f32 / n as f32))?;
            self.measure_grip(obj);
        }
        Ok(())
    }

    /// Held at the top and shaken; then the slip and the lift are measured, and it held if the
    /// object rose far enough still touching both pads.
    fn hold(&mut self, top_z: f32, obj: usize, z_before: f32) -> Phase {
        let spec = self.spec;
        let rel_start = self.world.physics.bodies[self.h.palm]
            .position()
            .inv_mul(&self.world.object_pose(obj));
        let dt = self.dt();
        for k in 0..steps(spec.hold_time_s, dt) {
            let t = k as f32 * dt;
            let dx = spec.shake_amplitude_m * (std::f32::consts::TAU * spec.shake_hz * t).sin();
            self.step_at(Pose::from_translation(Vector::new(dx, 0.0, 0.0)) * self.tcp_at(top_z))?;
            self.measure_grip(obj);
        }
        // Back to the unshaken hold pose before measuring slip.
        self.step_at(self.tcp_at(top_z))?;
        let world = &*self.world;
        let rel_end = world.physics.bodies[self.h.palm]
            .position()
            .inv_mul(&world.object_pose(obj));
        let o = &mut self.outcome;
        o.slip_mm = (rel_end.translation - rel_start.translation).length() * 1000.0;
        o.lift_m = world.object_pose(obj).translation.z - z_before;
        o.success = o.lift_m >= spec.success_lift_m && touching_both_pads(world, &self.h, obj);
        o.reason = if o.success {
            Reason::Held
        } else if self.between_pads {
            Reason::Slipped
        } else {
            Reason::PushedAway
        };
        Ok(())
    }
}

fn steps(seconds: f32, dt: f32) -> usize {
    (seconds / dt).round().max(1.0) as usize
}

/// Height of the highest object surface in the region the open jaws sweep: `opening` along the
/// closing axis by 2 cm across, sampled every 2.5 mm or so.
fn jaw_region_height(world: &World, grasp: &GraspPose, opening: f32) -> Option<f32> {
    let (s, c) = grasp.yaw_deg.to_radians().sin_cos();
    let along = (opening / 0.0025).ceil().max(1.0) as i32;
    // One query pipeline for all ~300 rays of the probe.
    let keep = solid_object;
    let qp = world.query_pipeline(&keep);
    let mut top: Option<f32> = None;
    for i in 0..=along {
        let a = opening * (i as f32 / along as f32 - 0.5);
        for j in -4..=4 {
            let b = 0.0025 * j as f32;
            let (x, y) = (grasp.x_m + a * c - b * s, grasp.y_m + a * s + b * c);
            if let Some(z) = height_under(&qp, x, y) {
                top = Some(top.map_or(z, |t: f32| t.max(z)));
            }
        }
    }
    top
}

/// Height of the highest object surface under the palm's footprint (its collision shapes seen
/// from above, turned to the grasp's yaw), sampled on a grid of at most 32 × 32 points.
fn palm_region_height(
    world: &World,
    grasp: &GraspPose,
    gripper: &Gripper,
    palm_rot: Rotation,
) -> Option<f32> {
    let keep = solid_object;
    let qp = world.query_pipeline(&keep);
    let tcp = Vector::new(grasp.x_m, grasp.y_m, 0.0);
    let mut top: Option<f32> = None;
    for (p, shape) in &gripper.palm_shapes {
        let aabb = shape.compute_aabb(&(Pose::from_translation(-gripper.tcp) * *p));
        let (lo, hi) = (aabb.mins, aabb.maxs);
        let n = |len: f32| ((len / 0.0025).ceil() as usize).clamp(1, 32);
        let (nx, ny) = (n(hi.x - lo.x), n(hi.y - lo.y));
        for i in 0..=nx {
            for j in 0..=ny {
                let local = Vector::new(
                    lo.x + (hi.x - lo.x) * i as f32 / nx as f32,
                    lo.y + (hi.y - lo.y) * j as f32 / ny as f32,
                    0.0,
                );
                let w = tcp + palm_rot * local;
                if let Some(z) = height_under(&qp, w.x, w.y) {
                    top = Some(top.map_or(z, |t: f32| t.max(z)));
                }
            }
        }
    }
    top
}

/// Object colliders that a depth camera would see (not the table, the robot or sensors).
fn solid_object(_: ColliderHandle, c: &Collider) -> bool {
    let (id, role) = crate::physics::world::decode_user_data(c.user_data);
    id != 0 && role != crate::physics::world::ColliderRole::Robot && !c.is_sensor()
}

/// Height of the highest object surface under (x, y), or `None` over bare table.
pub fn surface_height(world: &World, x: f32, y: f32) -> Option<f32> {
    let keep = solid_object;
    height_under(&world.query_pipeline(&keep), x, y)
}

fn height_under(qp: &QueryPipeline, x: f32, y: f32) -> Option<f32> {
    let from = 2.0;
    qp.cast_ray(
        &Ray::new(Vector::new(x, y, from), Vector::new(0.0, 0.0, -1.0)),
        from + 0.1,
        true,
    )
    .map(|(_, toi)| from - toi)
}

/// The contact pairs between two bodies' colliders.
fn body_pairs<'a>(
    world: &'a World,
    a: RigidBodyHandle,
    b: RigidBodyHandle,
) -> impl Iterator<Item = &'a ContactPair> + 'a {
    let pw = &world.physics;
    pw.bodies[a].colliders().iter().flat_map(move |&ca| {
        pw.bodies[b]
            .colliders()
            .iter()
            .filter_map(move |&cb| pw.narrow_phase.contact_pair(ca, cb))
    })
}

/// Normal impulses of the contact points the solver used this step, with their gaps.
///
/// Not `ContactPair::total_impulse_magnitude`: it sums every manifold point, and a point the
/// solver left out (a manifold may hold more points than the solver takes) keeps the impulse of
/// the last step it took part in (measured: a 40 N finger on a 32-sided hull read 73 N, a fifth
/// point carrying a stale 32 N).
fn active_impulses(
    world: &World,
    a: RigidBodyHandle,
    b: RigidBodyHandle,
) -> impl Iterator<Item = (Real, Real)> + '_ {
    body_pairs(world, a, b).flat_map(|pair| {
        pair.solver_manifolds()
            .iter()
            .flat_map(|m| solver_points(m).map(|p| (p.data.impulse, p.dist)))
    })
}

/// The manifold points the solver used this step.
fn solver_points(m: &ContactManifold) -> impl Iterator<Item = &TrackedContact<ContactData>> + '_ {
    m.data
        .solver_contacts
        .iter()
        .filter_map(|c| m.points.get(c.contact_indices()[0] as usize))
}

/// Contact force between two bodies' colliders (N).
fn body_contact_force(world: &World, a: RigidBodyHandle, b: RigidBodyHandle) -> f32 {
    let dt = world.physics.integration_parameters.dt;
    active_impulses(world, a, b).map(|(i, _)| i).sum::<Real>() / dt
}

/// Gaps up to which a contact point counts as touching: rapier's speculative contacts reach
/// centimetres ahead of a moving body and may carry impulse before anything meets (measured: the
/// 1 N approach check fired with 2.5 mm of clearance).
pub const TOUCH_GAP_M: f32 = 0.0005;

/// Contact force between two bodies from the contact points that actually touch (N).
fn body_touch_force(world: &World, a: RigidBodyHandle, b: RigidBodyHandle) -> f32 {
    let dt = world.physics.integration_parameters.dt;
    active_impulses(world, a, b)
        .filter(|&(_, gap)| gap <= TOUCH_GAP_M)
        .map(|(i, _)| i)
        .sum::<Real>()
        / dt
}

/// Touching contact force of the gripper (palm and fingers) on each object touched: `(object
/// index, N)`, as the approach check reads it.
pub fn robot_touch_forces(world: &World, h: &GripperHandles) -> Vec<(usize, f32)> {
    let mut out = Vec::new();
    for (i, o) in world.objects.iter().enumerate() {
        let f: f32 = h.bodies().map(|b| body_touch_force(world, b, o.body)).sum();
        if f > 0.0 {
            out.push((i, f));
        }
    }
    out
}

/// The object touching the most fingers (ties: the larger force), if any finger touches one.
/// Whether every pad touches object `obj`.
fn touching_both_pads(world: &World, h: &GripperHandles, obj: usize) -> bool {
    h.pads
        .iter()
        .all(|&f| body_contact_force(world, f, world.objects[obj].body) > 0.0)
}

fn gripped_object(world: &World, h: &GripperHandles) -> Option<usize> {
    let mut best: Option<(usize, usize, f32)> = None;
    for (i, o) in world.objects.iter().enumerate() {
        let forces: Vec<f32> = h
            .pads
            .iter()
            .map(|&f| body_contact_force(world, f, o.body))
            .collect();
        let touching = forces.iter().filter(|&&f| f > 0.0).count();
        let total: f32 = forces.iter().sum();
        if touching > 0 && best.is_none_or(|(_, t, f)| (touching, total) > (t, f)) {
            best = Some((i, touching, total));
        }
    }
    best.map(|(i, _, _)| i)
}

/// The object's push on each finger along the palm's closing axis (N), the larger of the two.
fn finger_squeeze_force(world: &World, h: &GripperHandles, obj: usize) -> f32 {
    let pw = &world.physics;
    let dt = pw.integration_parameters.dt;
    let axis = pw.bodies[h.palm].position().rotation * Vector::X;
    let object = world.objects[obj].body;
    h.pads
        .iter()
        .map(|&f| {
            let mut net = Vector::ZERO;
            for &cf in pw.bodies[f].colliders() {
                for &co in pw.bodies[object].colliders() {
                    let Some(pair) = pw.narrow_phase.contact_pair(cf, co) else {
                        continue;
                    };
                    // The manifold's normal points from the pair's first collider to its second,
                    // and pushes the second along it.
                    let onto_finger = if pair.collider1 == cf { -1.0 } else { 1.0 };
                    for m in pair.solver_manifolds() {
                        let impulse: Real = solver_points(m).map(|p| p.data.impulse).sum();
                        net += m.data.normal * (onto_finger * impulse);
                    }
                }
            }
            net.dot(axis).abs() / dt
        })
        .fold(0.0, f32::max)
}

fn finger_force(world: &World, h: &GripperHandles, obj: usize) -> f32 {
    h.pads
        .iter()
        .map(|&f| body_contact_force(world, f, world.objects[obj].body))
        .fold(0.0, f32::max)
}
