//! What touches what, and how hard: contact forces between bodies from the points that touch,
//! the object the fingers grip, the squeeze on each finger.

use rapier3d::math::Vector;
use rapier3d::prelude::*;

use crate::gripper::GripperHandles;
use crate::physics::world::World;

/// The contact pairs between two bodies' colliders.
pub(super) fn body_pairs<'a>(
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
pub(super) fn active_impulses(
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
pub(super) fn solver_points(
    m: &ContactManifold,
) -> impl Iterator<Item = &TrackedContact<ContactData>> + '_ {
    m.data
        .solver_contacts
        .iter()
        .filter_map(|c| m.points.get(c.contact_indices()[0] as usize))
}

/// Contact force between two bodies' colliders (N).
pub(super) fn body_contact_force(world: &World, a: RigidBodyHandle, b: RigidBodyHandle) -> f32 {
    let dt = world.physics.integration_parameters.dt;
    active_impulses(world, a, b).map(|(i, _)| i).sum::<Real>() / dt
}

/// Gaps up to which a contact point counts as touching: rapier's speculative contacts reach
/// centimetres ahead of a moving body and may carry impulse before anything meets (measured: the
/// 1 N approach check fired with 2.5 mm of clearance).
pub const TOUCH_GAP_M: f32 = 0.0005;

/// Contact force between two bodies from the contact points that actually touch (N).
pub(super) fn body_touch_force(world: &World, a: RigidBodyHandle, b: RigidBodyHandle) -> f32 {
    let dt = world.physics.integration_parameters.dt;
    active_impulses(world, a, b)
        .filter(|&(_, gap)| gap <= TOUCH_GAP_M)
        .map(|(i, _)| i)
        .sum::<Real>()
        / dt
}

/// Touching contact force of the gripper (palm and fingers) on the table (N).
pub fn robot_table_force(world: &World, h: &GripperHandles) -> f32 {
    h.bodies()
        .map(|b| body_touch_force(world, b, world.table))
        .sum()
}

/// Whether a shape of the palm touches the table (within [`TOUCH_GAP_M`]): rapier makes no
/// contacts between a kinematic body and a fixed one, so this is a query, not a force.
pub(super) fn palm_touches_table(world: &World, h: &GripperHandles) -> bool {
    let pw = &world.physics;
    let table = &pw.bodies[world.table];
    pw.bodies[h.palm].colliders().iter().any(|&c| {
        let palm = &pw.colliders[c];
        // Far above the table top (every top-down trial's palm): no query needed.
        if palm.compute_aabb().mins.z > TOUCH_GAP_M {
            return false;
        }
        table.colliders().iter().any(|&t| {
            let top = &pw.colliders[t];
            rapier3d::parry::query::contact(
                palm.position(),
                palm.shape(),
                top.position(),
                top.shape(),
                TOUCH_GAP_M,
            )
            .ok()
            .flatten()
            .is_some()
        })
    })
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
pub(super) fn touching_both_pads(world: &World, h: &GripperHandles, obj: usize) -> bool {
    h.pads
        .iter()
        .all(|&f| body_contact_force(world, f, world.objects[obj].body) > 0.0)
}

pub(super) fn gripped_object(world: &World, h: &GripperHandles) -> Option<usize> {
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
pub(super) fn finger_squeeze_force(world: &World, h: &GripperHandles, obj: usize) -> f32 {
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

pub(super) fn finger_force(world: &World, h: &GripperHandles, obj: usize) -> f32 {
    h.pads
        .iter()
        .map(|&f| body_contact_force(world, f, world.objects[obj].body))
        .fold(0.0, f32::max)
}
