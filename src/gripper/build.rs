//! Building a hand in a world: the palm as a kinematic body, each finger a dynamic body on a
//! motor-driven joint, a linkage's further bodies on their own joints with its loops pinned.

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;

use super::{linkage, FingerMotion, Gripper, GripperHandles, ARMATURE_KGM2, MAX_LINKS};
use crate::physics::world::{user_data, ColliderRole, World};

fn armature() -> MassProperties {
    MassProperties::new(Vector::ZERO, 0.0, Vector::splat(ARMATURE_KGM2))
}

/// Where one finger's bodies went: its driven body, its pad body, and a linkage's bodies with
/// their joints.
struct SpawnedFinger {
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    pad: RigidBodyHandle,
    links: Vec<(RigidBodyHandle, ImpulseJointHandle)>,
}

/// A joint's locked axes and its driven axis: a slider's along its x, a hinge's about it.
/// `lock_slider_turns` locks a slider's angular axes in the joint (a linkage's sliders); the
/// driven finger's are held by its body's locked rotations instead (module doc).
fn joint_axes(motion: FingerMotion, lock_slider_turns: bool) -> (JointAxesMask, JointAxis) {
    match motion {
        FingerMotion::Prismatic if lock_slider_turns => (
            JointAxesMask::LIN_Y | JointAxesMask::LIN_Z | JointAxesMask::ANG_AXES,
            JointAxis::LinX,
        ),
        FingerMotion::Prismatic => (JointAxesMask::LIN_Y | JointAxesMask::LIN_Z, JointAxis::LinX),
        FingerMotion::Revolute => (
            JointAxesMask::LIN_AXES | JointAxesMask::ANG_Y | JointAxesMask::ANG_Z,
            JointAxis::AngX,
        ),
    }
}

impl Gripper {
    /// Puts the gripper into `world`, its TCP at `tcp_pose`, fingers open. Bodies, colliders and
    /// joints go in in one fixed order (the palm, then each finger's body, its joint, its
    /// linkage's bodies and loops), which the solver's order and so every trial's result follow.
    pub fn spawn(&self, world: &mut World, tcp_pose: Pose) -> GripperHandles {
        let palm_pose = tcp_pose * Pose::from_translation(-self.tcp);
        let palm = world
            .physics
            .insert_body(RigidBodyBuilder::kinematic_position_based().pose(palm_pose));
        // A linkage's bodies overlap at their pins: its hand's bodies do not collide with each
        // other; a hand of one-body fingers keeps rapier's default groups.
        let groups = if self.fingers.iter().any(|f| !f.links.is_empty()) {
            InteractionGroups::new(
                Group::GROUP_2,
                Group::ALL ^ Group::GROUP_2,
                InteractionTestMode::And,
            )
        } else {
            InteractionGroups::default()
        };
        for (p, s) in &self.palm_shapes {
            world.physics.insert_collider(
                ColliderBuilder::new(s.clone())
                    .position(*p)
                    .friction(self.friction)
                    .friction_combine_rule(world.friction_combine)
                    .collision_groups(groups)
                    .user_data(user_data(0, ColliderRole::Robot)),
                Some(palm),
            );
        }
        let spawned: [SpawnedFinger; 2] =
            std::array::from_fn(|i| self.spawn_finger(world, i, palm, palm_pose, groups));
        let mut links = [None; MAX_LINKS];
        for (slot, link) in links
            .iter_mut()
            .zip(spawned.iter().flat_map(|f| f.links.iter()))
        {
            *slot = Some(*link);
        }
        GripperHandles {
            palm,
            fingers: [spawned[0].body, spawned[1].body],
            joints: [spawned[0].joint, spawned[1].joint],
            pads: [spawned[0].pad, spawned[1].pad],
            links,
        }
    }

    /// Finger `i`'s driven body on its motor-driven joint to the palm, open.
    fn spawn_finger(
        &self,
        world: &mut World,
        i: usize,
        palm: RigidBodyHandle,
        palm_pose: Pose,
        groups: InteractionGroups,
    ) -> SpawnedFinger {
        let f = &self.fingers[i];
        let q0 = self.open_q(i);
        let pose = palm_pose * f.body_pose(q0);
        let body = match f.motion {
            FingerMotion::Prismatic => RigidBodyBuilder::dynamic().pose(pose).lock_rotations(),
            FingerMotion::Revolute if f.links.is_empty() => RigidBodyBuilder::dynamic().pose(pose),
            FingerMotion::Revolute => RigidBodyBuilder::dynamic()
                .pose(pose)
                .additional_mass_properties(armature()),
        };
        let body = world.physics.insert_body(body);
        self.add_colliders(world, body, &f.shapes, f.mass_kg, groups);
        // A slider's angular axes are held by the body's locked rotations (module doc); a
        // hinge holds all three linear axes and two angular ones.
        let (locked, axis) = joint_axes(f.motion, false);
        let joint = GenericJointBuilder::new(locked)
            .local_frame1(f.frame)
            .local_frame2(Pose::IDENTITY)
            .limits(axis, f.limits)
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(
                axis,
                q0,
                self.config.motor_stiffness,
                self.config.motor_damping,
            )
            .motor_max_force(axis, self.max_force_n)
            .contacts_enabled(false)
            .build();
        let joint = world.physics.insert_impulse_joint(palm, body, joint);
        let (pad, links) = self.spawn_linkage(world, i, palm, body, palm_pose, groups);
        SpawnedFinger {
            body,
            joint,
            pad,
            links,
        }
    }

    /// A linkage's bodies on their own joints, then the joints closing its loops; its pad body
    /// (`body` itself for a one-body finger) and its bodies with their joints.
    fn spawn_linkage(
        &self,
        world: &mut World,
        i: usize,
        palm: RigidBodyHandle,
        body: RigidBodyHandle,
        palm_pose: Pose,
        groups: InteractionGroups,
    ) -> (RigidBodyHandle, Vec<(RigidBodyHandle, ImpulseJointHandle)>) {
        let f = &self.fingers[i];
        let q0 = self.open_q(i);
        let poses = linkage::body_poses(f, q0);
        let mut handles = vec![body];
        let mut links = Vec::new();
        for (k, l) in f.links.iter().enumerate() {
            let b = world.physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(palm_pose * poses[k + 1])
                    .additional_mass_properties(armature()),
            );
            self.add_colliders(world, b, &l.shapes, l.mass_kg, groups);
            let parent = match l.parent {
                linkage::Parent::Palm => palm,
                linkage::Parent::Finger => body,
                linkage::Parent::Link(j) => handles[j + 1],
            };
            let (locked, axis) = joint_axes(l.motion, true);
            let mut joint = GenericJointBuilder::new(locked)
                .local_frame1(l.frame)
                .local_frame2(Pose::IDENTITY)
                .contacts_enabled(false);
            // A joint in no loop holds its mimic by a motor; one in a loop is held by it.
            if f.loops.is_empty() {
                joint = joint
                    .motor_model(axis, MotorModel::ForceBased)
                    .motor_position(
                        axis,
                        l.multiplier * q0 + l.offset,
                        self.config.motor_stiffness,
                        self.config.motor_damping,
                    )
                    .motor_max_force(axis, self.max_force_n);
            }
            let j = world.physics.insert_impulse_joint(parent, b, joint.build());
            handles.push(b);
            links.push((b, j));
        }
        for c in &f.loops {
            let pin = GenericJointBuilder::new(JointAxesMask::LIN_AXES)
                .local_anchor1(c.anchor_a)
                .local_anchor2(c.anchor_b)
                .contacts_enabled(false)
                .build();
            world
                .physics
                .insert_impulse_joint(handles[c.a], handles[c.b], pin);
        }
        (handles[linkage::pad_body(f)], links)
    }

    /// A finger body's colliders: its shapes at the hand's friction, sharing its mass.
    fn add_colliders(
        &self,
        world: &mut World,
        body: RigidBodyHandle,
        shapes: &[(Pose, SharedShape)],
        mass_kg: f32,
        groups: InteractionGroups,
    ) {
        let n = shapes.len() as f32;
        for (p, s) in shapes {
            world.physics.insert_collider(
                ColliderBuilder::new(s.clone())
                    .position(*p)
                    .friction(self.friction)
                    .friction_combine_rule(world.friction_combine)
                    .mass_properties(crate::physics::mass::with_mass(&**s, mass_kg / n))
                    .collision_groups(groups)
                    .user_data(user_data(0, ColliderRole::Robot)),
                Some(body),
            );
        }
    }
}
