//! The height rule of a top-down grasp: where the TCP goes from the highest surface the jaws
//! and the palm will sweep (probed by rays, as a depth image would see it), the fingertips'
//! depth and the table's clearance.

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use super::GraspPose;
use crate::gripper::Gripper;
use crate::physics::world::World;
use crate::scene::spec::TrialSpec;

/// The TCP's height at the grasp: from the highest surface the jaws will sweep, as a depth
/// image of the grasp rectangle would give it (the centre alone sees the floor of a mug, and the
/// fingers would come down on its rim); over bare table the fingertips go down to the table
/// clearance; never so deep that the palm (or a linkage's knuckles) meets what lies under it.
pub(super) fn grasp_height(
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

/// Height of the highest object surface in the region the open jaws sweep: `opening` along the
/// closing axis by 2 cm across, sampled every 2.5 mm or so.
pub(super) fn jaw_region_height(world: &World, grasp: &GraspPose, opening: f32) -> Option<f32> {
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
pub(super) fn palm_region_height(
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
pub(super) fn solid_object(_: ColliderHandle, c: &Collider) -> bool {
    let (id, role) = crate::physics::world::decode_user_data(c.user_data);
    id != 0 && role != crate::physics::world::ColliderRole::Robot && !c.is_sensor()
}

/// Height of the highest object surface under (x, y), or `None` over bare table.
pub fn surface_height(world: &World, x: f32, y: f32) -> Option<f32> {
    let keep = solid_object;
    height_under(&world.query_pipeline(&keep), x, y)
}

pub(super) fn height_under(qp: &QueryPipeline, x: f32, y: f32) -> Option<f32> {
    let from = 2.0;
    qp.cast_ray(
        &Ray::new(Vector::new(x, y, from), Vector::new(0.0, 0.0, -1.0)),
        from + 0.1,
        true,
    )
    .map(|(_, toi)| from - toi)
}
