//! Driving a hand: how far it has closed and what the motors are told (the mimic coupling done in
//! their targets), the force its pads press with, and the opening measured between its pads.

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;

use super::{linkage, FingerMotion, Gripper, GripperHandles};
use crate::physics::world::World;

impl Gripper {
    /// Both joints' values when the hand has closed `closure` (0 open, 1 closed) of finger 0's
    /// travel: a parallel jaw's partner by the same fraction of its own, a revolute one's by its
    /// `<mimic>` exactly (multiplier and offset).
    pub fn closure_q(&self, closure: f32) -> [f32; 2] {
        let c = closure.clamp(0.0, 1.0);
        let by_fraction = |i: usize| self.open_q(i) + (self.closed_q(i) - self.open_q(i)) * c;
        let q0 = by_fraction(0);
        let f1 = &self.fingers[1];
        let q1 = match (f1.motion, f1.mimic) {
            (FingerMotion::Revolute, Some((k, off))) => {
                (k * q0 + off).clamp(f1.limits[0], f1.limits[1])
            }
            _ => by_fraction(1),
        };
        [q0, q1]
    }

    /// The closure (0 open, 1 closed) a grasp opened `opening_m` starts from: a slider's in
    /// proportion to the stroke, a hinge's where its pads are that far apart.
    pub fn closure_for(&self, opening_m: f32) -> f32 {
        let full = self.max_opening_m;
        let closed = self.opening_at([self.closed_q(0), self.closed_q(1)]);
        let opening = opening_m.clamp(closed, full);
        match self.fingers[0].motion {
            FingerMotion::Revolute => self.closure_at(opening),
            FingerMotion::Prismatic if full > closed => (full - opening) / (full - closed),
            FingerMotion::Prismatic => 0.0,
        }
    }

    /// The closure (0 open, 1 closed) at which the pads are `opening_m` apart.
    pub fn closure_at(&self, opening_m: f32) -> f32 {
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        for _ in 0..40 {
            let mid = (lo + hi) / 2.0;
            if self.opening_at(self.closure_q(mid)) > opening_m {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo + hi) / 2.0
    }

    /// Sets both fingers' motor targets so that each finger has closed `closure` (0 = open,
    /// 1 = fully closed) of its travel: the mimic coupling, done in the targets.
    pub fn set_closure(&self, world: &mut World, h: &GripperHandles, closure: f32) {
        let q = self.closure_q(closure);
        if h.links.iter().any(Option::is_some) {
            self.set_link_targets(world, h, q);
        }
        for i in 0..2 {
            let q = q[i];
            let axis = match self.fingers[i].motion {
                FingerMotion::Prismatic => JointAxis::LinX,
                FingerMotion::Revolute => JointAxis::AngX,
            };
            if let Some(j) = world.physics.impulse_joints.get_mut(h.joints[i], true) {
                j.data.set_motor_position(
                    axis,
                    q,
                    self.config.motor_stiffness,
                    self.config.motor_damping,
                );
            }
        }
    }

    /// Where a linkage joint without a loop is driven, its motor follows its mimic.
    fn set_link_targets(&self, world: &mut World, h: &GripperHandles, q: [f32; 2]) {
        let mut k = 0;
        for (i, f) in self.fingers.iter().enumerate() {
            for l in &f.links {
                if let (true, Some(Some((_, j)))) = (f.loops.is_empty(), h.links.get(k)) {
                    let axis = match l.motion {
                        FingerMotion::Prismatic => JointAxis::LinX,
                        FingerMotion::Revolute => JointAxis::AngX,
                    };
                    if let Some(joint) = world.physics.impulse_joints.get_mut(*j, true) {
                        joint.data.set_motor_position(
                            axis,
                            l.multiplier * q[i] + l.offset,
                            self.config.motor_stiffness,
                            self.config.motor_damping,
                        );
                    }
                }
                k += 1;
            }
        }
    }

    /// Current joint values, measured from the bodies.
    pub fn joint_values(&self, world: &World, h: &GripperHandles) -> [f32; 2] {
        let palm = world.physics.bodies[h.palm].position();
        std::array::from_fn(|i| {
            let rel = palm.inv_mul(world.physics.bodies[h.fingers[i]].position());
            let f = &self.fingers[i];
            match f.motion {
                FingerMotion::Prismatic => {
                    (rel.translation - f.frame.translation).dot(f.frame.rotation * Vector::X)
                }
                FingerMotion::Revolute => {
                    // The body's y axis in the joint frame, turned about its x.
                    let y = (f.frame.rotation.inverse() * rel.rotation) * Vector::Y;
                    y.z.atan2(y.y)
                }
            }
        })
    }

    /// What each pad presses with when the motor gives its limit with the hand at `closure`
    /// (0 open, 1 closed), by virtual work: the limit over how far a pad moves per unit of its
    /// joint (a slider's limit is its pad force; a hinge's N·m become N at its arm's length).
    pub fn pad_force_n(&self, closure: f32) -> f32 {
        if self.fingers[0].motion == FingerMotion::Prismatic {
            return self.max_force_n;
        }
        let h = 1e-3;
        let c = closure.clamp(h, 1.0 - h);
        let (a, b) = (self.closure_q(c - h), self.closure_q(c + h));
        let dw = self.opening_at(b) - self.opening_at(a);
        let dq = (b[0] - a[0]).abs().max(1e-9);
        self.max_force_n / (0.5 * dw.abs() / dq).max(1e-6)
    }

    /// What a hinge's motor limit gives at finger 0's pads by the lever alone (the limit over the
    /// pads' distance from the hinge): the scale a virtual-work figure is checked against. A
    /// slider's limit is its pad force.
    pub fn pad_force_rating_n(&self) -> f32 {
        let f = &self.fingers[0];
        if f.motion == FingerMotion::Prismatic {
            return self.max_force_n;
        }
        // The pads (a linkage's fingertip body's) at open, in the palm frame.
        let (body, shapes) = linkage::pad_at(f, self.open_q(0));
        let centre = shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(&(body * *p)).center())
            .sum::<Vector>()
            / shapes.len().max(1) as f32;
        // The driven joint's frame has the hinge's axis as its x.
        let local = f.frame.inverse() * centre;
        let arm = Vector::new(0.0, local.y, local.z).length();
        self.max_force_n / arm.max(1e-3)
    }

    /// How far below where they reach at `closure` the fingers come on the rest of the stroke: a
    /// linkage's whose pads move away from the palm as they close would meet the table under a
    /// small object (0 for a slider, whose fingers move level).
    pub fn pad_drop_after(&self, closure: f32) -> f32 {
        if self.fingers[0].motion == FingerMotion::Prismatic {
            return 0.0;
        }
        let c = closure.clamp(0.0, 1.0);
        let start = self.fingertip_below_tcp_at(c);
        (1..=32)
            .map(|k| self.fingertip_below_tcp_at(c + (1.0 - c) * k as f32 / 32.0) - start)
            .fold(0.0, f32::max)
    }

    /// The gap between the two fingers' inner faces along the closing axis, at joint values `q`.
    pub fn opening_at(&self, q: [f32; 2]) -> f32 {
        let pads: [(Pose, &[(Pose, SharedShape)]); 2] =
            std::array::from_fn(|i| linkage::pad_at(&self.fingers[i], q[i]));
        self.gap_between(pads)
    }

    /// The gap between the pads as they are in `world`: a linkage's, measured on its pad bodies
    /// (its loops give a little, so the driven joints' values overstate how far it closed);
    /// a one-body finger's, from its joint values.
    pub fn measured_opening(&self, world: &World, h: &GripperHandles) -> f32 {
        if self.fingers.iter().all(|f| f.links.is_empty()) {
            return self.opening_at(self.joint_values(world, h));
        }
        let palm = *world.physics.bodies[h.palm].position();
        let pads: [(Pose, &[(Pose, SharedShape)]); 2] = std::array::from_fn(|i| {
            let f = &self.fingers[i];
            let shapes = linkage::body_shapes(f)[linkage::pad_body(f)];
            (
                palm.inv_mul(world.physics.bodies[h.pads[i]].position()),
                shapes,
            )
        });
        self.gap_between(pads)
    }

    fn gap_between(&self, pads: [(Pose, &[(Pose, SharedShape)]); 2]) -> f32 {
        let axis = self.closing_axis();
        let mut inner = [0.0f32; 2];
        for (i, (body, shapes)) in pads.iter().enumerate() {
            // The pads' extent along the closing axis; the inner face is the one nearer the TCP
            // (a linkage's knuckles lie nearer the middle than its pads: the pads alone).
            let (mut lo, mut hi) = (f32::MAX, f32::MIN);
            for (p, s) in *shapes {
                let aabb = s.compute_aabb(&(*body * *p));
                for c in [aabb.mins, aabb.maxs] {
                    let d = (c - self.tcp).dot(axis);
                    lo = lo.min(d);
                    hi = hi.max(d);
                }
            }
            inner[i] = if (lo + hi) / 2.0 < 0.0 { hi } else { lo };
        }
        (inner[0] - inner[1]).abs()
    }
}
