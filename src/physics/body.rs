//! An object as a rigid body: its collision shape, its mass properties (where they come from and
//! the checks on them), and the limits of size and mass graspsim simulates faithfully. What
//! `World::build` inserts, and what `graspsim scenes` checks without building a world.

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;

use super::mass;
use crate::scene::object::{
    DeclaredInertial, InertiaSource, MassSpec, ObjectDef, ObjectGeometry, StatedTensor,
    DEFAULT_DENSITY_KGPM3,
};
use crate::scene::{MeshCache, Scene, SceneError, Suite};

/// An object's shapes and mass properties, checked as a world takes them: what `build` inserts
/// and what `graspsim scenes` checks without building a world.
pub struct CheckedObject {
    pub geom: ObjectGeometry,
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
        def: &ObjectDef,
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
                let mut mp = mass::with_mass(&*shape, d.mass_kg);
                mp.local_com = d.com_m;
                mp
            };
            let stated = match &d.tensor {
                StatedTensor::None => None,
                StatedTensor::Stated { tensor, entries } => Some(
                    mass::with_inertia_tensor(d.com_m, d.mass_kg, *tensor)
                        .map_err(|e| format!("<inertia> {entries}: {e}")),
                ),
            };
            Ok(match (stated, def.inertia) {
                (None, _) | (_, InertiaSource::FromGeometry) => from_geometry(),
                (Some(Ok(mp)), source) => {
                    if source == InertiaSource::Auto {
                        warnings.extend(placeholder_warning(d, &mp, &from_geometry()));
                    }
                    mp
                }
                (Some(Err(why)), InertiaSource::AsWritten) => {
                    return Err(SceneError::Urdf {
                        path: d.path.clone(),
                        message: why,
                    })
                }
                (Some(Err(why)), InertiaSource::Auto) => {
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
            (MassSpec::Mass(m), None) => mass::with_mass(&*shape, m),
            (MassSpec::Density(d), _) => mass::with_density(&*shape, d),
            (MassSpec::Unstated, Some(d)) => declared(d)?,
            (MassSpec::Unstated, None) => mass::with_density(&*shape, DEFAULT_DENSITY_KGPM3),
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

/// A human-readable listing of a suite's scenes and objects.
/// Every scene and object of `suite`, each object checked as a world would take it (shapes
/// loaded, sizes and mass in range), with its size and mass: a mesh with no volume is found here,
/// not after `label` has spent its time on the scenes before it.
/// With `strict`, every warning is an error, as the suite key `strict = true` makes it.
pub fn describe(suite: &Suite, cache: &MeshCache, strict: bool) -> Result<String, SceneError> {
    let suite = if strict {
        let mut s = suite.clone();
        s.spec.strict = true;
        std::borrow::Cow::Owned(s)
    } else {
        std::borrow::Cow::Borrowed(suite)
    };
    let suite = suite.as_ref();
    use crate::scene::object::Shape;
    let mut s = format!(
        "suite {:?} ({}), seed {}, {} scenes\n",
        suite.spec.name,
        suite.path.display(),
        suite.spec.seed,
        suite.scenes.len()
    );
    for scene in &suite.scenes {
        s.push_str(&format!("{:>4}  {}\n", scene.index, scene.name));
        for o in &scene.objects {
            let checked = CheckedObject::new(suite, scene, o, cache)?;
            let shape = match &o.shape {
                Shape::Box { .. } => "box".to_string(),
                Shape::Cylinder { .. } => "cylinder".to_string(),
                Shape::Capsule { .. } => "capsule".to_string(),
                Shape::Sphere { .. } => "sphere".to_string(),
                Shape::Hull { points_m } => format!("hull of {} points", points_m.len()),
                Shape::Compound { parts } => format!("compound of {} boxes", parts.len()),
                Shape::Mesh { path, .. } => format!("mesh {}", path.display()),
                Shape::Urdf { path, .. } => format!("urdf {}", path.display()),
            };
            // Thin parts in tenths of a millimetre.
            let mm = |m: f32| {
                let v = m * 1000.0;
                if v < 10.0 {
                    format!("{v:.1}")
                } else {
                    format!("{v:.0}")
                }
            };
            let size = checked.size_m;
            s.push_str(&format!(
                "        {:<22} {:<12} {}, {} × {} × {} mm, {:.1} g, μ {:.2}  at ({:+.3}, {:+.3}) yaw {:.0}°\n",
                o.name,
                o.family.as_deref().unwrap_or("-"),
                shape,
                mm(size.x),
                mm(size.y),
                mm(size.z),
                checked.mass_properties.mass() * 1000.0,
                o.friction,
                o.position_m[0],
                o.position_m[1],
                o.rpy_deg[2]
            ));
            for w in &checked.warnings {
                s.push_str(&format!("          warning: {w}\n"));
            }
        }
    }
    Ok(s)
}
