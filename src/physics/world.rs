//! The world of a scene: rapier's bodies and colliders, the table, the objects with what the
//! camera needs to know of them, and the operations every later stage uses (stepping, poses,
//! scene queries).

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::body::CheckedObject;
use super::integration::integration_parameters;
use crate::scene::spec::{PhysicsSpec, TableSpec};
use crate::scene::{MeshCache, Scene, SceneError, Suite};

/// What a collider is for, kept in the high bits of its `user_data` (the low 32 bits hold the
/// object's mask id, 0 for the table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColliderRole {
    /// Collides and is seen by the camera.
    Solid = 0,
    /// Collides; the camera sees a finer visual shape instead.
    CollisionOnly = 1,
    /// Seen by the camera only (a sensor in no collision group).
    VisualOnly = 2,
    /// Part of the robot: never in the camera's image of the scene.
    Robot = 3,
}

pub fn user_data(mask_id: u32, role: ColliderRole) -> u128 {
    mask_id as u128 | ((role as u128) << 32)
}

pub fn decode_user_data(data: u128) -> (u32, ColliderRole) {
    let role = match (data >> 32) as u32 {
        1 => ColliderRole::CollisionOnly,
        2 => ColliderRole::VisualOnly,
        3 => ColliderRole::Robot,
        _ => ColliderRole::Solid,
    };
    (data as u32, role)
}

/// Colours for objects that name none, distinct on a light table.
const PALETTE: [[f32; 3]; 8] = [
    [0.85, 0.33, 0.24],
    [0.22, 0.49, 0.72],
    [0.30, 0.69, 0.29],
    [0.60, 0.31, 0.64],
    [1.00, 0.50, 0.00],
    [0.65, 0.34, 0.16],
    [0.97, 0.51, 0.75],
    [0.40, 0.40, 0.40],
];

#[derive(Debug, Clone)]
pub struct SceneObject {
    pub name: String,
    pub family: Option<String>,
    pub body: RigidBodyHandle,
    pub color: [f32; 3],
    /// The object's value in the instance mask (1-based; 0 is the table or background).
    pub mask_id: u32,
    pub mass_kg: f32,
    /// How its visual mesh looks where its file says (materials, textures); `color` elsewhere.
    pub surface: Option<std::sync::Arc<crate::scene::mesh::Surface>>,
}

/// A settled pose, as stored in records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ObjectPose {
    pub position_m: [f32; 3],
    /// Quaternion (x, y, z, w).
    pub orientation: [f32; 4],
}

impl ObjectPose {
    pub fn from_pose(p: &Pose) -> ObjectPose {
        ObjectPose {
            position_m: p.translation.to_array(),
            orientation: p.rotation.to_array(),
        }
    }
    pub fn to_pose(self) -> Pose {
        Pose::from_parts(
            Vector::from(self.position_m),
            rapier3d::math::Rotation::from_array(self.orientation).normalize(),
        )
    }
}

/// A triangle-mesh copy of convex polyhedra for the camera. parry casts rays on a convex
/// polyhedron with GJK, whose hits are ragged at grazing angles (holes at silhouettes, noisy
/// normals); rays on triangles are exact.
fn polyhedron_visual(parts: &[(Pose, SharedShape)]) -> Option<SharedShape> {
    if !parts
        .iter()
        .any(|(_, s)| s.as_convex_polyhedron().is_some())
    {
        return None;
    }
    let (mut vertices, mut indices) = (Vec::new(), Vec::new());
    for (pose, s) in parts {
        let (v, i) = if let Some(c) = s.as_convex_polyhedron() {
            c.to_trimesh()
        } else if let Some(c) = s.as_cuboid() {
            c.to_trimesh()
        } else {
            return None;
        };
        let base = vertices.len() as u32;
        vertices.extend(v.iter().map(|p| pose.transform_point(*p)));
        indices.extend(i.iter().map(|t| t.map(|k| k + base)));
    }
    SharedShape::trimesh(vertices, indices).ok()
}

pub struct World {
    pub physics: PhysicsWorld,
    pub table: RigidBodyHandle,
    pub table_spec: TableSpec,
    pub objects: Vec<SceneObject>,
    pub time_s: f32,
    /// Physics steps taken; 0 for a world just built.
    pub steps: u64,
    /// Objects the scene's clutter arrangement left out (no room when packing, rolled out of a
    /// pile's region).
    pub left_out: Vec<String>,
    /// How friction coefficients meet; every collider put in the world (a gripper's too) uses it.
    pub friction_combine: CoefficientCombineRule,
}

impl Clone for World {
    /// A copy of the whole simulation state (bodies, contacts with their warm-start impulses,
    /// islands, broad phase); rapier's pipelines hold only per-step workspace and start fresh.
    /// Trials run on copies of one settled world, so each starts from exactly the same state.
    fn clone(&self) -> World {
        let pw = &self.physics;
        World {
            physics: PhysicsWorld {
                gravity: pw.gravity,
                integration_parameters: pw.integration_parameters,
                physics_pipeline: PhysicsPipeline::new(),
                collision_pipeline: CollisionPipeline::new(),
                islands: pw.islands.clone(),
                broad_phase: pw.broad_phase.clone(),
                narrow_phase: pw.narrow_phase.clone(),
                bodies: pw.bodies.clone(),
                colliders: pw.colliders.clone(),
                impulse_joints: pw.impulse_joints.clone(),
                multibody_joints: pw.multibody_joints.clone(),
                soft_bodies: pw.soft_bodies.clone(),
                ccd_solver: pw.ccd_solver.clone(),
            },
            table: self.table,
            table_spec: self.table_spec.clone(),
            objects: self.objects.clone(),
            time_s: self.time_s,
            steps: self.steps,
            left_out: self.left_out.clone(),
            friction_combine: self.friction_combine,
        }
    }
}

impl World {
    /// An empty world with the suite's table and physics settings.
    pub fn with_table(table: &TableSpec, physics: &PhysicsSpec) -> World {
        let mut pw = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -9.81),
            narrow_phase: NarrowPhase::with_query_dispatcher(super::contact::ContactDispatcher {
                exact_check_m: physics.exact_contact_check_m,
            }),
            ..PhysicsWorld::default()
        };
        pw.integration_parameters = integration_parameters(physics);
        let (table_h, _) = pw.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -table.thickness_m / 2.0)),
            ColliderBuilder::cuboid(
                table.size_m[0] / 2.0,
                table.size_m[1] / 2.0,
                table.thickness_m / 2.0,
            )
            .friction(table.friction)
            .friction_combine_rule(physics.friction_combine.rule())
            .user_data(user_data(0, ColliderRole::Solid)),
        );
        World {
            physics: pw,
            table: table_h,
            table_spec: table.clone(),
            objects: Vec::new(),
            time_s: 0.0,
            steps: 0,
            left_out: Vec::new(),
            friction_combine: physics.friction_combine.rule(),
        }
    }

    /// Builds a scene's world with its objects at their initial (unsettled) poses.
    pub fn build(suite: &Suite, scene: &Scene, cache: &MeshCache) -> Result<World, SceneError> {
        let mut w = World::with_table(&suite.spec.table, &suite.spec.physics);
        for (i, def) in scene.objects.iter().enumerate() {
            let CheckedObject {
                geom,
                shape,
                mass_properties: mprops,
                warnings,
                ..
            } = CheckedObject::new(suite, scene, def, cache)?;
            for w in &warnings {
                crate::util::warn_once(w);
            }
            let rot = def.rotation();
            let z = match def.z_m {
                Some(z) => z,
                None => {
                    let aabb = shape.compute_aabb(&Pose::from_rotation(rot));
                    -aabb.mins.z + suite.spec.physics.drop_height_m
                }
            };
            let pose = Pose::from_parts(Vector::new(def.position_m[0], def.position_m[1], z), rot);
            let mask_id = (i + 1) as u32;
            let visual = geom
                .visual
                .clone()
                .or_else(|| polyhedron_visual(&geom.collision));
            let has_visual = visual.is_some();
            let mut cb = ColliderBuilder::new(shape.clone())
                .friction(def.friction)
                .friction_combine_rule(w.friction_combine)
                .user_data(user_data(
                    mask_id,
                    if has_visual {
                        ColliderRole::CollisionOnly
                    } else {
                        ColliderRole::Solid
                    },
                ));
            cb = cb.mass_properties(mprops);
            let body = w
                .physics
                .insert_body(RigidBodyBuilder::dynamic().pose(pose));
            w.physics.insert_collider(cb, Some(body));
            if let Some(v) = visual {
                w.physics.insert_collider(
                    ColliderBuilder::new(v)
                        .sensor(true)
                        .density(0.0)
                        .collision_groups(InteractionGroups::none())
                        .user_data(user_data(mask_id, ColliderRole::VisualOnly)),
                    Some(body),
                );
            }
            let mass = w.physics.bodies[body].mass();
            w.objects.push(SceneObject {
                name: def.name.clone(),
                family: def.family.clone(),
                body,
                color: def
                    .color
                    .or(geom.color)
                    .unwrap_or(PALETTE[i % PALETTE.len()]),
                mask_id,
                mass_kg: mass,
                // What the suite states wins over what the file carries: a `color` given for a
                // mesh whose material is an exporter's default grey is the colour it renders in.
                surface: if def.color.is_some() {
                    None
                } else {
                    geom.surface.clone()
                },
            });
        }
        if let Some(c) = &scene.clutter {
            w.left_out = w.arrange(c, &suite.spec.physics);
        }
        Ok(w)
    }

    pub fn step(&mut self) {
        self.physics.step();
        self.time_s += self.physics.integration_parameters.dt;
        self.steps += 1;
    }

    /// Indices of objects whose centre of mass is below the table top or outside its extent (the
    /// body origin of a mesh may sit on its base, so it would not do). A file may put the centre
    /// of mass on the object's bottom face (a URDF whose `<inertial>` has no origin), which
    /// contact penetration takes a fraction of a millimetre under the top: 5 mm of slack.
    pub fn objects_off_table(&self) -> Vec<usize> {
        let [hx, hy] = [
            self.table_spec.size_m[0] / 2.0,
            self.table_spec.size_m[1] / 2.0,
        ];
        self.objects
            .iter()
            .enumerate()
            .filter(|(_, o)| {
                let t = self.physics.bodies[o.body].center_of_mass();
                t.is_finite() && (t.z < -0.005 || t.x.abs() > hx || t.y.abs() > hy)
            })
            .map(|(i, _)| i)
            .collect()
    }

    pub fn object_pose(&self, i: usize) -> Pose {
        *self.physics.bodies[self.objects[i].body].position()
    }

    pub fn object_poses(&self) -> Vec<ObjectPose> {
        (0..self.objects.len())
            .map(|i| ObjectPose::from_pose(&self.object_pose(i)))
            .collect()
    }

    /// Puts objects at given poses, at rest (to reproduce a recorded settled scene).
    pub fn set_object_poses(&mut self, poses: &[ObjectPose]) {
        for (o, p) in self.objects.iter().zip(poses) {
            if let Some(b) = self.physics.bodies.get_mut(o.body) {
                b.set_position(p.to_pose(), true);
                b.set_linvel(Vector::ZERO, true);
                b.set_angvel(Vector::ZERO, true);
            }
        }
    }

    /// Scene queries (ray casts) over the colliders `keep` accepts. The broad phase must be
    /// current: see [`Self::update_queries`].
    pub fn query_pipeline<'a>(
        &'a self,
        keep: &'a dyn Fn(ColliderHandle, &Collider) -> bool,
    ) -> QueryPipeline<'a> {
        let pw = &self.physics;
        let filter = QueryFilter {
            predicate: Some(keep),
            ..QueryFilter::default()
        };
        pw.broad_phase.as_query_pipeline(
            pw.narrow_phase.query_dispatcher(),
            &pw.bodies,
            &pw.colliders,
            filter,
        )
    }

    /// Brings the broad phase up to date without advancing time; ray casts need it.
    pub fn update_queries(&mut self) {
        self.physics.detect_collisions(&(), &());
        if self.steps == 0 {
            // rapier's collision pipeline consumes the "bodies changed" list that the physics
            // pipeline uses to put new bodies into its islands. Measured: on a world built and
            // posed but never stepped, a cube gripped after this call never moved (the trial
            // reported `slipped`, lift 0, at 3× the cost). Re-flag the bodies so the first step
            // still registers them.
            let handles: Vec<RigidBodyHandle> = self.objects.iter().map(|o| o.body).collect();
            for h in handles {
                if let Some(b) = self.physics.bodies.get_mut(h) {
                    b.wake_up(true);
                }
            }
        }
    }
}
