//! A trial's phases in order, each with its own check: pre-grasp, descent with the
//! approach-collision check, closing under the force limit, lift, hold.

use rapier3d::math::{Pose, Rotation, Vector};

use super::touch::{
    finger_force, finger_squeeze_force, gripped_object, robot_touch_forces, touching_both_pads,
};
use super::{fault, GraspPose, Outcome, Reason};
use crate::gripper::{Gripper, GripperHandles};
use crate::physics::world::World;
use crate::scene::spec::TrialSpec;

/// A trial in progress: the world with the hand in it, and what has been measured so far.
/// Each phase returns `Err(reason)` when the trial ends in it.
pub(super) struct Trial<'a, 'o> {
    pub(super) world: &'a mut World,
    pub(super) gripper: &'a Gripper,
    pub(super) spec: &'a TrialSpec,
    pub(super) h: GripperHandles,
    pub(super) observe: &'o mut dyn FnMut(&World, &GripperHandles),
    pub(super) grasp: GraspPose,
    pub(super) palm_rot: Rotation,
    pub(super) outcome: Outcome,
    /// Whether both pads touched the gripped object once the hand had closed.
    pub(super) between_pads: bool,
}

pub(super) type Phase<T = ()> = Result<T, Reason>;

impl Trial<'_, '_> {
    pub(super) fn phases(&mut self, pre_z: f32, grasp_z: f32, initial: &[Pose]) -> Phase {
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

pub(super) fn steps(seconds: f32, dt: f32) -> usize {
    (seconds / dt).round().max(1.0) as usize
}
