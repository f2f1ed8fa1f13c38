//! The simulated world as Foxglove sees it: each body's shapes once per trial, then its pose at a
//! fixed rate, turned into `SceneUpdate` (the 3-D panel's geometry) and `FrameTransforms` (/tf).

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, Point3,
    Pose as FgPose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
    TriangleListPrimitive, Vector3,
};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use crate::gripper::GripperHandles;
use crate::physics::world::{decode_user_data, ColliderRole, ObjectPose, World};

/// The parent frame of every body.
pub const WORLD_FRAME: &str = "world";

/// One shape of a body, in the body's frame.
#[derive(Debug, Clone)]
pub enum Part {
    /// Half extents.
    Cube([f32; 3]),
    Sphere(f32),
    /// Along the part's local Z (rapier's cylinders are turned to it).
    Cylinder {
        radius: f32,
        height: f32,
    },
    Triangles {
        points: Vec<[f32; 3]>,
        indices: Vec<u32>,
    },
}

/// A body as drawn: its entity id (also its /tf frame), colour and shapes.
#[derive(Debug, Clone)]
pub struct BodyGeometry {
    pub id: String,
    pub body: RigidBodyHandle,
    pub color: [f32; 4],
    pub parts: Vec<(Pose, Part)>,
}

/// Every body's pose at one instant, in the order of the geometry list.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Seconds since the trial began.
    pub t_s: f32,
    pub poses: Vec<ObjectPose>,
}

const GRIPPER_COLOR: [f32; 4] = [0.55, 0.57, 0.62, 1.0];

/// The table, the objects and, when given, the gripper's links.
pub fn geometry(world: &World, gripper: Option<&GripperHandles>) -> Vec<BodyGeometry> {
    let t = world.table_spec.color;
    let mut bodies = vec![body(
        world,
        "table".into(),
        world.table,
        [t[0], t[1], t[2], 1.0],
    )];
    for o in &world.objects {
        let c = o.color;
        bodies.push(body(
            world,
            format!("object/{}", o.name),
            o.body,
            [c[0], c[1], c[2], 1.0],
        ));
    }
    if let Some(h) = gripper {
        bodies.push(body(world, "gripper/palm".into(), h.palm, GRIPPER_COLOR));
        for (i, f) in h.fingers.iter().enumerate() {
            bodies.push(body(
                world,
                format!("gripper/finger_{i}"),
                *f,
                GRIPPER_COLOR,
            ));
        }
        for (k, (b, _)) in h.links.iter().flatten().enumerate() {
            bodies.push(body(world, format!("gripper/link_{k}"), *b, GRIPPER_COLOR));
        }
    }
    bodies
}

fn body(world: &World, id: String, handle: RigidBodyHandle, color: [f32; 4]) -> BodyGeometry {
    let mut parts = Vec::new();
    if let Some(b) = world.physics.bodies.get(handle) {
        for ch in b.colliders() {
            let c = &world.physics.colliders[*ch];
            // What the camera sees: a finer visual shape replaces collision-only hulls.
            if decode_user_data(c.user_data).1 == ColliderRole::CollisionOnly {
                continue;
            }
            let local = c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
            shape_parts(c.shape(), local, &mut parts);
        }
    }
    BodyGeometry {
        id,
        body: handle,
        color,
        parts,
    }
}

fn shape_parts(shape: &dyn Shape, at: Pose, out: &mut Vec<(Pose, Part)>) {
    if let Some(c) = shape.as_cuboid() {
        out.push((at, Part::Cube(c.half_extents.to_array())));
    } else if let Some(b) = shape.as_ball() {
        out.push((at, Part::Sphere(b.radius)));
    } else if let Some(c) = shape.as_cylinder() {
        let to_z = Pose::from_rotation(Rotation::from_rotation_x(-std::f32::consts::FRAC_PI_2));
        out.push((
            at * to_z,
            Part::Cylinder {
                radius: c.radius,
                height: 2.0 * c.half_height,
            },
        ));
    } else if let Some(c) = shape.as_capsule() {
        let (a, b) = (c.segment.a, c.segment.b);
        out.push((at * Pose::from_translation(a), Part::Sphere(c.radius)));
        out.push((at * Pose::from_translation(b), Part::Sphere(c.radius)));
        let axis = b - a;
        if axis.length() > 1e-6 {
            let rot = Rotation::from_rotation_arc(Vector::Z, axis.normalize());
            out.push((
                at * Pose::from_parts((a + b) * 0.5, rot),
                Part::Cylinder {
                    radius: c.radius,
                    height: axis.length(),
                },
            ));
        }
    } else if let Some(c) = shape.as_compound() {
        for (p, s) in c.shapes() {
            shape_parts(s.as_ref(), at * *p, out);
        }
    } else if let Some(m) = shape.as_trimesh() {
        out.push((
            at,
            Part::Triangles {
                points: m.vertices().iter().map(|v| v.to_array()).collect(),
                indices: m.indices().iter().flatten().copied().collect(),
            },
        ));
    } else if let Some(c) = shape.as_convex_polyhedron() {
        let (v, i) = c.to_trimesh();
        out.push((
            at,
            Part::Triangles {
                points: v.iter().map(|p| p.to_array()).collect(),
                indices: i.iter().flatten().copied().collect(),
            },
        ));
    } else {
        // Any other shape as its bounding box: seen, if not exactly.
        let aabb = shape.compute_local_aabb();
        let centre = (aabb.mins + aabb.maxs) * 0.5;
        out.push((
            at * Pose::from_translation(centre),
            Part::Cube(((aabb.maxs - aabb.mins) * 0.5).to_array()),
        ));
    }
}

/// Every body's pose now.
pub fn snapshot(world: &World, bodies: &[BodyGeometry], t_s: f32) -> Snapshot {
    Snapshot {
        t_s,
        poses: bodies
            .iter()
            .map(|b| {
                world
                    .physics
                    .bodies
                    .get(b.body)
                    .map_or(ObjectPose::from_pose(&Pose::IDENTITY), |r| {
                        ObjectPose::from_pose(r.position())
                    })
            })
            .collect(),
    }
}

fn fg_pose(p: &Pose) -> FgPose {
    let t = p.translation;
    let q = p.rotation;
    FgPose {
        position: Some(Vector3 {
            x: t.x as f64,
            y: t.y as f64,
            z: t.z as f64,
        }),
        orientation: Some(Quaternion {
            x: q.x as f64,
            y: q.y as f64,
            z: q.z as f64,
            w: q.w as f64,
        }),
    }
}

pub(crate) fn fg_color(c: [f32; 4]) -> Color {
    Color {
        r: c[0] as f64,
        g: c[1] as f64,
        b: c[2] as f64,
        a: c[3] as f64,
    }
}

fn size(x: f32, y: f32, z: f32) -> Option<Vector3> {
    Some(Vector3 {
        x: x as f64,
        y: y as f64,
        z: z as f64,
    })
}

/// The whole world at one instant: every body as an entity in the world frame, replacing what
/// was shown before.
pub fn scene_update(bodies: &[BodyGeometry], snap: &Snapshot, stamp: Timestamp) -> SceneUpdate {
    let entities = bodies
        .iter()
        .zip(&snap.poses)
        .map(|(b, pose)| {
            let at = pose.to_pose();
            let color = Some(fg_color(b.color));
            let mut e = SceneEntity {
                timestamp: Some(stamp),
                frame_id: WORLD_FRAME.into(),
                id: b.id.clone(),
                ..Default::default()
            };
            for (local, part) in &b.parts {
                let pose = Some(fg_pose(&(at * *local)));
                match part {
                    Part::Cube(h) => e.cubes.push(CubePrimitive {
                        pose,
                        size: size(2.0 * h[0], 2.0 * h[1], 2.0 * h[2]),
                        color,
                    }),
                    Part::Sphere(r) => e.spheres.push(SpherePrimitive {
                        pose,
                        size: size(2.0 * r, 2.0 * r, 2.0 * r),
                        color,
                    }),
                    Part::Cylinder { radius, height } => e.cylinders.push(CylinderPrimitive {
                        pose,
                        size: size(2.0 * radius, 2.0 * radius, *height),
                        bottom_scale: 1.0,
                        top_scale: 1.0,
                        color,
                    }),
                    Part::Triangles { points, indices } => {
                        e.triangles.push(TriangleListPrimitive {
                            pose,
                            points: points
                                .iter()
                                .map(|p| Point3 {
                                    x: p[0] as f64,
                                    y: p[1] as f64,
                                    z: p[2] as f64,
                                })
                                .collect(),
                            color,
                            colors: Vec::new(),
                            indices: indices.clone(),
                        })
                    }
                }
            }
            e
        })
        .collect();
    SceneUpdate {
        // Each update is the whole world: whatever an earlier one showed and this one does not
        // (a previous scene's objects, an object a clearing round took away) goes.
        deletions: vec![foxglove::messages::SceneEntityDeletion {
            timestamp: Some(stamp),
            r#type: foxglove::messages::scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities,
    }
}

/// Each body's frame under the world frame.
pub fn frame_transforms(
    bodies: &[BodyGeometry],
    snap: &Snapshot,
    stamp: Timestamp,
) -> FrameTransforms {
    FrameTransforms {
        transforms: bodies
            .iter()
            .zip(&snap.poses)
            .map(|(b, p)| {
                let fp = fg_pose(&p.to_pose());
                FrameTransform {
                    timestamp: Some(stamp),
                    parent_frame_id: WORLD_FRAME.into(),
                    child_frame_id: b.id.clone(),
                    translation: fp.position,
                    rotation: fp.orientation,
                }
            })
            .collect(),
    }
}
