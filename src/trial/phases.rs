//! A trial's phases in order, each with its own check: pre-grasp, descent with the
//! approach-collision check, closing under the force limit, lift, hold.

use rapier3d::math::{Pose, Rotation, Vector};

use super::touch::{
    finger_force, finger_squeeze_force, gripped_object, palm_touches_table, robot_table_force,
    robot_touch_forces, touching_both_pads,
};
use super::{fault, GraspPose, Outcome, Reason};
use crate::gripper::{Gripper, GripperHandles};
use crate::physics::world::World;
use crate::scene::spec::TrialSpec;

/// Where the TCP goes: down the approach from the pre-grasp to the grasp, then straight up.
///
/// Every grasp lifts along +Z, a side grasp too (VGN retreats along the approach first, then
/// lifts): one lift for every approach, so a top-down grasp and the same grasp given as a 4 × 4
/// frame are one trial. For a top-down grasp the positions come out bit for bit as the height
/// rule's own (the approach is exactly −Z, and x + 0 is x).
#[derive(Debug, Clone, Copy)]
pub(super) struct ApproachPath {
    /// The TCP at the grasp.
    grasp: Vector,
    rotation: Rotation,
    /// The way the fingers point, a unit vector.
    approach: Vector,
    /// How far back along the approach the pre-grasp is.
    stand_off_m: f32,
}

impl ApproachPath {
    pub(super) fn new(
        grasp: &GraspPose,
        grasp_z: f32,
        rotation: Rotation,
        stand_off_m: f32,
    ) -> ApproachPath {
        ApproachPath {
            grasp: Vector::new(grasp.x_m, grasp.y_m, grasp_z),
            rotation,
            approach: match &grasp.frame {
                // Exactly down: so the positions are the height rule's own, bit for bit.
                None => Vector::new(0.0, 0.0, -1.0),
                Some(_) => vertical_or((rotation * -Vector::Z).normalize()),
            },
            stand_off_m,
        }
    }

    fn at(&self, position: Vector) -> Pose {
        Pose::from_parts(position, self.rotation)
    }

    /// The TCP at the pre-grasp: the stand-off back along the approach.
    pub(super) fn pre_grasp(&self) -> Pose {
        self.at(self.grasp - self.approach * self.stand_off_m)
    }

    /// `travelled_m` down the approach from the pre-grasp.
    fn approaching(&self, travelled_m: f32) -> Pose {
        let pre = self.grasp - self.approach * self.stand_off_m;
        self.at(pre + self.approach * travelled_m)
    }

    fn grasp(&self) -> Pose {
        self.at(self.grasp)
    }

    /// `raised_m` straight up from the grasp.
    fn lifted(&self, raised_m: f32) -> Pose {
        self.at(self.grasp + Vector::Z * raised_m)
    }
}

/// An approach within a millionth of straight down, as exactly straight down: a top-down grasp
/// given as a frame is then the same trial as the rectangle's, bit for bit.
fn vertical_or(approach: Vector) -> Vector {
    if approach.z < 0.0 && approach.x.abs() < 1e-6 && approach.y.abs() < 1e-6 {
        Vector::new(0.0, 0.0, -1.0)
    } else {
        approach
    }
}

/// A trial in progress: the world with the hand in it, and what has been measured so far.
/// Each phase returns `Err(reason)` when the trial ends in it.
pub(super) struct Trial<'a, 'o> {
    pub(super) world: &'a mut World,
    pub(super) gripper: &'a Gripper,
    pub(super) spec: &'a TrialSpec,
    pub(super) h: GripperHandles,
    pub(super) observe: &'o mut dyn FnMut(&World, &GripperHandles),
    pub(super) grasp: GraspPose,
    pub(super) path: ApproachPath,
    pub(super) outcome: Outcome,
    /// Whether both pads touched the gripped object once the hand had closed.
    pub(super) between_pads: bool,
}

pub(super) type Phase<T = ()> = Result<T, Reason>;

impl Trial<'_, '_> {
    pub(super) fn phases(&mut self, initial: &[Pose]) -> Phase {
        let closure_open = self.pre_grasp()?;
        self.descend(initial)?;
        let obj = self.close(closure_open)?;
        let z_before = self.world.object_pose(obj).translation.z;
        self.lift(obj)?;
        self.hold(obj, z_before)
    }

    fn dt(&self) -> f32 {
        self.world.physics.integration_parameters.dt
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
    fn pre_grasp(&mut self) -> Phase<f32> {
        let g = self.gripper;
        let closure_open = g.closure_for(self.grasp.opening_m);
        g.set_closure(self.world, &self.h, closure_open);
        for _ in 0..steps(0.3, self.dt()) {
            self.step_at(self.path.pre_grasp())?;
        }
        Ok(closure_open)
    }

    /// Down the approach to the grasp; touching an object harder than the approach force, or
    /// moving one farther than the approach move, ends it.
    fn descend(&mut self, initial: &[Pose]) -> Phase {
        let spec = self.spec;
        let n = steps(spec.pregrasp_height_m / spec.descend_speed_mps, self.dt());
        for k in 1..=n {
            let travelled = spec.pregrasp_height_m * k as f32 / n as f32;
            self.step_at(self.path.approaching(travelled))?;
            let world = &*self.world;
            // The object pressed hardest, and the table (a slanted or side approach meets it).
            let (object, force) = robot_touch_forces(world, &self.h).iter().fold(
                (None, 0.0f32),
                |(o, fo), &(i, f)| if f > fo { (Some(i), f) } else { (o, fo) },
            );
            // The fingers press on it; the kinematic palm is found in it.
            let table = if palm_touches_table(world, &self.h) {
                f32::INFINITY
            } else {
                robot_table_force(world, &self.h)
            };
            let moved = (0..world.objects.len())
                .map(|i| (world.object_pose(i).translation - initial[i].translation).length())
                .fold(0.0, f32::max);
            if force > spec.approach_force_n
                || table > spec.approach_force_n
                || moved > spec.approach_move_m
            {
                self.outcome.touched = if table > spec.approach_force_n && table >= force {
                    Some("table".into())
                } else {
                    object.map(|i| world.objects[i].name.clone())
                };
                return Err(Reason::ApproachCollision);
            }
        }
        Ok(())
    }

    /// Ramps the motors' target closed at the closing speed, lets the grip settle, and measures
    /// the gap; the object touching the most pads is the one gripped (none: empty).
    fn close(&mut self, closure_open: f32) -> Phase<usize> {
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
            self.step_at(self.path.grasp())?;
        }
        g.set_closure(self.world, &self.h, 1.0);
        for _ in 0..steps(self.spec.grip_settle_s, self.dt()) {
            self.step_at(self.path.grasp())?;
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

    fn lift(&mut self, obj: usize) -> Phase {
        let spec = self.spec;
        let n = steps(spec.lift_time_s, self.dt());
        for k in 1..=n {
            self.step_at(self.path.lifted(spec.lift_height_m * k as f32 / n as f32))?;
            self.measure_grip(obj);
        }
        Ok(())
    }

    /// Held at the top and shaken; then the slip and the lift are measured, and it held if the
    /// object rose far enough still touching both pads.
    fn hold(&mut self, obj: usize, z_before: f32) -> Phase {
        let spec = self.spec;
        let top = self.path.lifted(spec.lift_height_m);
        let rel_start = self.world.physics.bodies[self.h.palm]
            .position()
            .inv_mul(&self.world.object_pose(obj));
        let dt = self.dt();
        for k in 0..steps(spec.hold_time_s, dt) {
            let t = k as f32 * dt;
            let dx = spec.shake_amplitude_m * (std::f32::consts::TAU * spec.shake_hz * t).sin();
            self.step_at(Pose::from_translation(Vector::new(dx, 0.0, 0.0)) * top)?;
            self.measure_grip(obj);
        }
        // Back to the unshaken hold pose before measuring slip.
        self.step_at(top)?;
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

pub(super) fn steps(seconds: f32, dt: f32) -> usize {
    (seconds / dt).round().max(1.0) as usize
}
