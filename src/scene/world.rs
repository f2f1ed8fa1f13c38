//! The physical world of a scene: a table, the objects, and settling under gravity.

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::mesh::MeshCache;
use super::object::{
    DeclaredInertial, InertiaSource, MassSpec, StatedTensor, DEFAULT_DENSITY_KGPM3,
};
use super::spec::{PhysicsSpec, TableSpec};
use super::suite::{Scene, Suite};
use super::SceneError;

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
    pub surface: Option<std::sync::Arc<super::mesh::Surface>>,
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SettleReport {
    /// True when every object came to rest before the time limit.
    pub at_rest: bool,
    pub time_s: f32,
    /// Names of objects that left the table top.
    pub fell_off: Vec<String>,
    /// Names of objects whose state became non-finite.
    pub unstable: Vec<String>,
    /// Names of objects still moving when the time limit ran out.
    pub moving: Vec<String>,
    /// True when objects had to be damped to come to rest.
    #[serde(default)]
    pub assisted: bool,
    /// Names of objects that came to a standstill on a point or an edge (a balance no real object
    /// keeps) and, tipped off it, settled somewhere else.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tipped: Vec<String>,
    /// True when the scene was still moving at the limit with rapier's contact clustering and
    /// settled again (and runs its trials) without it ([`World::settle`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unclustered: bool,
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

/// An object's shapes and mass properties, checked as a world takes them: what `build` inserts
/// and what `graspsim scenes` checks without building a world.
pub struct CheckedObject {
    pub geom: super::object::ObjectGeometry,
    /// The collision shape (the compound of `geom.collision`'s parts where there are several).
    pub shape: SharedShape,
    pub mass_properties: MassProperties,
    /// The collision shape's extent along the object's own axes.
    pub size_m: Vector,
    /// What its files state that could not be used and what was used instead, each naming the
    /// file; errors where the suite is `strict`.
    pub warnings: Vec<String>,
}

/// How far a stated tensor's principal moments may lie from its geometry's at the same mass
/// before it is called a likely placeholder: a real object's hand-measured or CAD tensor is
/// within a factor of two or so of its hull's; 1e-3 kg·m² on a 66 g banana is twenty times.
pub const PLACEHOLDER_TENSOR_RATIO: f32 = 10.0;

/// A warning where a stated tensor lies more than [`PLACEHOLDER_TENSOR_RATIO`] from `geometric`
/// on some principal axis (both sorted: the axes of a placeholder mean nothing).
fn placeholder_warning(
    d: &DeclaredInertial,
    stated: &MassProperties,
    geometric: &MassProperties,
) -> Option<String> {
    let sorted = |mp: &MassProperties| {
        let mut m = mp.principal_inertia().to_array();
        m.sort_by(f32::total_cmp);
        m
    };
    let (a, b) = (sorted(stated), sorted(geometric));
    let off = a
        .iter()
        .zip(&b)
        .map(|(s, g)| (s / g).max(g / s))
        .fold(1.0, f32::max);
    (off > PLACEHOLDER_TENSOR_RATIO).then(|| {
        format!(
            "URDF {}: its <inertia> (principal moments {:.2e}, {:.2e}, {:.2e} kg·m²) is {off:.0}× \
             away from its geometry's at {:.3} kg ({:.2e}, {:.2e}, {:.2e}): likely a placeholder; \
             set inertia = \"from_geometry\" to use the geometry's, or \"as_written\" to keep it \
             without this warning",
            d.path.display(),
            a[0],
            a[1],
            a[2],
            d.mass_kg,
            b[0],
            b[1],
            b[2]
        )
    })
}

impl CheckedObject {
    pub fn new(
        suite: &Suite,
        scene: &Scene,
        def: &super::object::ObjectDef,
        cache: &MeshCache,
    ) -> Result<CheckedObject, SceneError> {
        let geom = def.geometry(cache)?;
        let invalid = |message: String| SceneError::Invalid {
            path: suite.path.clone(),
            context: format!("scene {:?}, object {:?}", scene.name, def.name),
            message,
        };
        if geom.collision.is_empty() {
            return Err(invalid("it has no collision shape".into()));
        }
        let shape = if geom.collision.len() == 1 && geom.collision[0].0 == Pose::IDENTITY {
            geom.collision[0].1.clone()
        } else {
            SharedShape::compound(geom.collision.clone())
        };
        // Contact tolerances are millimetres and the table a metre or so: objects outside
        // these sizes would be simulated wrongly rather than fail.
        let aabb = shape.compute_local_aabb();
        let extent = aabb.maxs - aabb.mins;
        let (small, large) = (extent.min_element(), extent.max_element());
        if !(small.is_finite() && large.is_finite()) || small < MIN_OBJECT_EXTENT_M {
            return Err(invalid(format!(
                "it is {:.4} × {:.4} × {:.4} m: every side must be at least {} mm (flat or \
                 degenerate shapes cannot be simulated)",
                extent.x,
                extent.y,
                extent.z,
                MIN_OBJECT_EXTENT_M * 1000.0
            )));
        }
        if large > MAX_OBJECT_EXTENT_M {
            return Err(invalid(format!(
                "it is {large:.3} m across: objects may be at most {MAX_OBJECT_EXTENT_M} m"
            )));
        }
        let mut warnings = geom.warnings.clone();
        // Not rapier's `mass`/`density`: they put a small hull's principal axes wrong.
        let mut declared = |d: &DeclaredInertial| -> Result<MassProperties, SceneError> {
            let from_geometry = || {
                let mut mp = super::mass::with_mass(&*shape, d.mass_kg);
                mp.local_com = d.com_m;
                mp
            };
            Ok(match (&d.tensor, def.inertia) {
                (StatedTensor::None, _) | (_, InertiaSource::FromGeometry) => from_geometry(),
                (StatedTensor::Valid(mp), source) => {
                    if source == InertiaSource::Auto {
                        warnings.extend(placeholder_warning(d, mp, &from_geometry()));
                    }
                    *mp
                }
                (StatedTensor::Impossible(why), InertiaSource::AsWritten) => {
                    return Err(SceneError::Urdf {
                        path: d.path.clone(),
                        message: why.clone(),
                    })
                }
                (StatedTensor::Impossible(why), InertiaSource::Auto) => {
                    warnings.push(format!(
                        "URDF {}: {why}; it takes the geometry's moments at the stated mass \
                         about the stated centre of mass instead, as PyBullet does (set \
                         inertia = \"as_written\" to refuse it, \"from_geometry\" to say so)",
                        d.path.display()
                    ));
                    from_geometry()
                }
            })
        };
        let mut mass_properties = match (def.mass, &geom.inertial) {
            // The suite's mass with the file's distribution: moments scale with the mass.
            (MassSpec::Mass(m), Some(d)) => {
                let mut mp = declared(d)?;
                mp.set_mass(m, true);
                mp
            }
            (MassSpec::Mass(m), None) => super::mass::with_mass(&*shape, m),
            (MassSpec::Density(d), _) => super::mass::with_density(&*shape, d),
            (MassSpec::Unstated, Some(d)) => declared(d)?,
            (MassSpec::Unstated, None) => super::mass::with_density(&*shape, DEFAULT_DENSITY_KGPM3),
        };
        // The same principal moments about a centre of mass moved inside the shape (a weight
        // placed in it).
        mass_properties.local_com += Vector::from(def.com_offset_m);
        let com = mass_properties.local_com;
        if !aabb.contains_local_point(com) {
            return Err(invalid(format!(
                "its centre of mass ({:.3}, {:.3}, {:.3}) m lies outside its shape's bounds",
                com.x, com.y, com.z
            )));
        }
        let mass = mass_properties.mass();
        if !(mass.is_finite() && (MIN_OBJECT_MASS_KG..=MAX_OBJECT_MASS_KG).contains(&mass)) {
            return Err(invalid(format!(
                "its mass is {mass} kg: it must lie in {MIN_OBJECT_MASS_KG}–{MAX_OBJECT_MASS_KG} kg \
                 (a shape with no volume has none; set mass_kg)"
            )));
        }
        if suite.spec.strict {
            if let Some(w) = warnings.first() {
                return Err(invalid(format!(
                    "{w} (the suite sets strict = true, which makes this an error; without it \
                     the object loads with this warning)"
                )));
            }
        }
        Ok(CheckedObject {
            geom,
            shape,
            mass_properties,
            size_m: extent,
            warnings,
        })
    }
}

/// Object sizes and masses graspsim simulates faithfully.
pub const MIN_OBJECT_EXTENT_M: f32 = 0.0005;
pub const MAX_OBJECT_EXTENT_M: f32 = 1.0;
pub const MIN_OBJECT_MASS_KG: f32 = 1e-5;
pub const MAX_OBJECT_MASS_KG: f32 = 500.0;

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

/// rapier's settings from the suite's physics section, Z up.
pub fn integration_parameters(p: &PhysicsSpec) -> IntegrationParameters {
    IntegrationParameters {
        dt: p.dt_s,
        num_solver_iterations: p.solver_iterations,
        num_internal_pgs_iterations: p.pgs_iterations,
        num_internal_stabilization_iterations: p.stabilization_iterations,
        contact_softness: SpringCoefficients::new(
            p.contact_natural_frequency,
            p.contact_damping_ratio,
        ),
        static_contact_softness: SpringCoefficients::new(
            p.static_contact_natural_frequency,
            p.static_contact_damping_ratio,
        ),
        normalized_prediction_distance: p.prediction_distance_m,
        normalized_max_corrective_velocity: p.max_corrective_velocity_mps,
        contact_clustering: p.contact_clustering,
        warmstart_joints: p.warmstart_joints,
        friction_model: match p.friction_model {
            super::spec::FrictionModelSpec::Simplified => FrictionModel::Simplified,
            super::spec::FrictionModelSpec::Coulomb => FrictionModel::Coulomb,
        },
        contact_recycling: p.contact_recycling,
        friction_in_bias_pass: p.friction_in_bias_pass,
        ..IntegrationParameters::default()
    }
}

/// Contact points this close count as touching for the balance check (as a trial's touch).
const SUPPORT_GAP_M: Real = 0.0005;
/// Touching contacts within this of one line count as a point or an edge to balance on.
pub const BALANCE_LINE_M: Real = 0.0005;
/// How far [`World::settle`] tips an object off a point or an edge it balances on.
pub const BALANCE_TILT_DEG: Real = 3.0;
/// An object tipped off a point that settles back within this of its old orientation (and 2 mm)
/// was at rest there.
const RETURNED_DEG: Real = 1.5;
/// Tips per settle; an object still after the last stays where the tips left it.
const MAX_BALANCE_TILTS: usize = 4;

/// Whether a shape is or holds a ball, capsule, cylinder or cone (a round surface).
fn has_round_part(shape: &dyn rapier3d::parry::shape::Shape) -> bool {
    use rapier3d::parry::shape::ShapeType as T;
    match shape.shape_type() {
        T::Ball | T::Capsule | T::Cylinder | T::Cone | T::RoundCylinder | T::RoundCone => true,
        T::Compound => shape
            .as_compound()
            .is_some_and(|c| c.shapes().iter().any(|(_, s)| has_round_part(s.as_ref()))),
        _ => false,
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

    /// Steps until every object has been slower than the thresholds for `settle_quiet_s`, or
    /// `settle_max_s` has passed; an object still on a point or an edge then is tipped off it
    /// and the settle starts again (up to [`MAX_BALANCE_TILTS`] times). A scene still moving at
    /// the limit settles once more without contact clustering, and its world keeps it off.
    pub fn settle(&mut self, p: &PhysicsSpec) -> SettleReport {
        let first = self.settle_round(p);
        if first.at_rest || !self.physics.integration_parameters.contact_clustering {
            return first;
        }
        // rapier merges a pair's manifolds whose normals agree within 5° into one and solves four
        // of its points: the deepest, the farthest from it and the two farthest off their line,
        // counting points up to the prediction distance above the table. An object of several
        // convex parts along a bent axis (a banana's VHACD pieces) touches the table at six or
        // more points along 18 cm; the four chosen include some that do not touch, the touching
        // ones left out sink until they are the deepest, and the choice flips for ever (measured
        // on tests/fixtures/bent_parts.obj: 0.5–2 rad/s at the 5 s limit, damping or not). Solved
        // part by part the same object rests within a second. Only such a scene is changed:
        // every other keeps rapier's clustering, and its physics, as it was.
        self.physics.integration_parameters.contact_clustering = false;
        let mut second = self.settle_round(p);
        second.time_s += first.time_s;
        second.assisted |= first.assisted;
        for name in first.tipped {
            if !second.tipped.contains(&name) {
                second.tipped.push(name);
            }
        }
        second.unclustered = true;
        second
    }

    /// One settle with the world's contact settings as they are.
    pub(super) fn settle_round(&mut self, p: &PhysicsSpec) -> SettleReport {
        let dt = self.physics.integration_parameters.dt;
        let max_steps = (p.settle_max_s / dt).ceil() as usize;
        let quiet_steps = (p.settle_quiet_s / dt).ceil().max(1.0) as usize;
        let mut quiet = 0;
        let mut at_rest = false;
        let mut moving_names = Vec::new();
        let start = self.time_s;
        let assist_step = (p.settle_assist_after_s / dt).ceil() as usize;
        let mut assisted = false;
        let mut tilts = 0;
        // Each tipped object's pose before its first tip, and before the latest one.
        let mut first_tipped: Vec<(usize, Pose)> = Vec::new();
        let mut tipped_from: Vec<(usize, Pose)> = Vec::new();
        let mut stable: Vec<usize> = Vec::new();
        // A tip starts the clock again: the tipped object gets a whole settle of its own.
        let mut round_start = 0;
        let mut k = 0;
        while k < round_start + max_steps {
            k += 1;
            if k == round_start + assist_step && quiet == 0 {
                assisted = true;
                self.set_object_damping(p.settle_assist_damping);
            }
            let before: Vec<Pose> = (0..self.objects.len())
                .map(|i| self.object_pose(i))
                .collect();
            self.step();
            // Speeds from how far bodies actually moved: the solver's velocities can stay non-zero
            // on a body that is held still by its contacts (measured on a resting compound).
            moving_names = self
                .objects
                .iter()
                .zip(&before)
                .filter(|(o, was)| {
                    let now = self.physics.bodies[o.body].position();
                    let lin = (now.translation - was.translation).length() / dt;
                    let turn = now.rotation * was.rotation.inverse();
                    // From the vector part: acos of w is all rounding noise for small turns.
                    let ang = 2.0 * turn.xyz().length().min(1.0).asin() / dt;
                    !(lin < p.settle_linear_mps && ang < p.settle_angular_radps)
                        && now.translation.is_finite()
                })
                .map(|(o, _)| o.name.clone())
                .collect();
            quiet = if moving_names.is_empty() {
                quiet + 1
            } else {
                0
            };
            if quiet >= quiet_steps {
                // Still is not at rest when an object stands on a point or an edge: dropped
                // square, a blob lands on one vertex with its centre of mass above it, and a
                // topple that has not yet started looks like rest. Tipped off it, it settles on.
                // One that came back to where it stood before the tip rests there (a round blob
                // on a small facet rolls back), and one still after the last tip stays where the
                // tips left it (propped by a neighbour: a balance would not hold two poses).
                for (i, before) in std::mem::take(&mut tipped_from) {
                    if Self::same_pose(&self.object_pose(i), &before) {
                        stable.push(i);
                    }
                }
                let balanced: Vec<_> = self
                    .balanced_objects()
                    .into_iter()
                    .filter(|(i, ..)| !stable.contains(i))
                    .collect();
                if balanced.is_empty() || tilts >= MAX_BALANCE_TILTS {
                    at_rest = true;
                    break;
                }
                for &(i, axis, pivot) in &balanced {
                    tipped_from.push((i, self.object_pose(i)));
                    if !first_tipped.iter().any(|&(j, _)| j == i) {
                        first_tipped.push((i, self.object_pose(i)));
                    }
                    self.tilt_object(i, axis, pivot, tilts);
                }
                tilts += 1;
                quiet = 0;
                round_start = k;
            }
        }
        if assisted {
            self.set_object_damping(0.0);
        }
        let tipped = first_tipped
            .iter()
            .filter(|(i, was)| !Self::same_pose(&self.object_pose(*i), was))
            .map(|&(i, _)| self.objects[i].name.clone())
            .collect();
        // Let a settled world start every later stage from zero velocity.
        for o in &self.objects {
            if let Some(b) = self.physics.bodies.get_mut(o.body) {
                b.set_linvel(Vector::ZERO, false);
                b.set_angvel(Vector::ZERO, false);
            }
        }
        SettleReport {
            at_rest,
            time_s: self.time_s - start,
            fell_off: self
                .objects_off_table()
                .into_iter()
                .map(|i| self.objects[i].name.clone())
                .collect(),
            unstable: self
                .objects
                .iter()
                .filter(|o| !self.physics.bodies[o.body].position().is_finite())
                .map(|o| o.name.clone())
                .collect(),
            moving: if at_rest { Vec::new() } else { moving_names },
            assisted,
            tipped,
            unclustered: false,
        }
    }

    /// Whether an object stands within [`RETURNED_DEG`] and 2 mm of where it stood.
    fn same_pose(now: &Pose, was: &Pose) -> bool {
        now.rotation.angle_between(was.rotation) < RETURNED_DEG.to_radians()
            && (now.translation - was.translation).length() < 0.002
    }

    /// Objects whose touching contacts (within [`SUPPORT_GAP_M`]) all lie on one line (a point or
    /// an edge, within [`BALANCE_LINE_M`]), with the axis to tip each about and the point to tip
    /// it at. Touching, not load-bearing: the solver may load two diagonal corners of a face. Balls and
    /// capsules rest on a point or a line by their nature and are left alone.
    pub fn balanced_objects(&self) -> Vec<(usize, Vector, Vector)> {
        let pw = &self.physics;
        let mut out = Vec::new();
        for (i, o) in self.objects.iter().enumerate() {
            let body = &pw.bodies[o.body];
            if body
                .colliders()
                .iter()
                .any(|&c| has_round_part(pw.colliders[c].shape()))
            {
                continue;
            }
            let mut points = Vec::new();
            for &c in body.colliders() {
                for pair in pw.narrow_phase.contact_pairs_with(c) {
                    let c1 = &pw.colliders[pair.collider1];
                    for m in pair.manifolds() {
                        for sc in m.data.solver_contacts.iter() {
                            let Some(p) = m.points.get(sc.contact_indices()[0] as usize) else {
                                continue;
                            };
                            if p.dist <= SUPPORT_GAP_M {
                                points.push(c1.position().transform_point(p.local_p1));
                            }
                        }
                    }
                }
            }
            if points.is_empty() {
                continue;
            }
            // The two points farthest apart span the support; the rest must lie on their line.
            let (mut from, mut to) = (points[0], points[0]);
            for (k, p) in points.iter().enumerate() {
                for q in &points[k + 1..] {
                    if (*q - *p).length() > (to - from).length() {
                        (from, to) = (*p, *q);
                    }
                }
            }
            let span = to - from;
            let axis = if span.length() < BALANCE_LINE_M {
                // On a point it falls about any level axis.
                Vector::X
            } else {
                let u = span.normalize();
                let off_line = points
                    .iter()
                    .map(|p| (*p - from).cross(u).length())
                    .fold(0.0, Real::max);
                let level = Vector::new(u.x, u.y, 0.0);
                if off_line >= BALANCE_LINE_M || level.length() < 0.1 {
                    continue;
                }
                // Along an edge it falls about the edge.
                level.normalize()
            };
            let lowest = points
                .iter()
                .fold(points[0], |a, p| if p.z < a.z { *p } else { a });
            out.push((i, axis, lowest));
        }
        out
    }

    /// Tips an object by [`BALANCE_TILT_DEG`] about a level `axis` through `pivot`, the
    /// direction alternating with `round` so that a second try goes the other way.
    fn tilt_object(&mut self, i: usize, axis: Vector, pivot: Vector, round: usize) {
        let sign = if round % 2 == 0 { 1.0 } else { -1.0 };
        let turn =
            rapier3d::math::Rotation::from_axis_angle(axis, sign * BALANCE_TILT_DEG.to_radians());
        let body = &mut self.physics.bodies[self.objects[i].body];
        let pose = *body.position();
        let moved = Pose::from_parts(
            pivot + turn * (pose.translation - pivot),
            turn * pose.rotation,
        );
        body.set_position(moved, true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(Vector::ZERO, true);
    }

    fn set_object_damping(&mut self, d: f32) {
        for o in &self.objects {
            if let Some(b) = self.physics.bodies.get_mut(o.body) {
                b.set_linear_damping(d);
                b.set_angular_damping(d);
            }
        }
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
