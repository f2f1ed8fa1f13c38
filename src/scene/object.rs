//! Validated object definitions and their physical geometry.

use std::path::{Path, PathBuf};

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::SharedShape;
use serde::{Deserialize, Serialize};

use super::mesh::{self, MeshCache, MeshCollision};
use super::spec::ObjectSpec;
use super::urdf_object;
use super::SceneError;

/// Sides of the convex hull standing in for a cylinder: parry's exact cylinder rolls on a flat
/// table by itself, a 32-sided prism does not.
pub const CYLINDER_SIDES: usize = 32;

/// A box that is one part of a compound object, in the object frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxPart {
    pub size_m: [f32; 3],
    pub offset_m: [f32; 3],
    #[serde(default)]
    pub yaw_deg: f32,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box {
        size_m: Vector,
    },
    Cylinder {
        radius_m: f32,
        height_m: f32,
    },
    Capsule {
        radius_m: f32,
        height_m: f32,
    },
    Sphere {
        radius_m: f32,
    },
    Hull {
        points_m: Vec<Vector>,
    },
    Compound {
        parts: Vec<BoxPart>,
    },
    Mesh {
        path: PathBuf,
        scale: f32,
        collision: MeshCollision,
    },
    Urdf {
        path: PathBuf,
        /// How the URDF's mesh collision elements collide.
        collision: MeshCollision,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MassSpec {
    Mass(f32),
    Density(f32),
    /// Neither given: what an object URDF's `<inertial>` states, else the default density.
    Unstated,
}

/// Default density: a light plastic or wooden household object.
pub const DEFAULT_DENSITY_KGPM3: f32 = 500.0;
pub const DEFAULT_FRICTION: f32 = 0.8;

/// An object after validation: every field present, positive and finite.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectDef {
    pub name: String,
    /// The procedural family that made it, if any; groups objects for splits and reports.
    pub family: Option<String>,
    pub shape: Shape,
    pub position_m: [f32; 2],
    /// `None`: resting on the table.
    pub z_m: Option<f32>,
    /// Roll, pitch, yaw in degrees (extrinsic X, Y, Z).
    pub rpy_deg: [f32; 3],
    pub color: Option<[f32; 3]>,
    pub mass: MassSpec,
    pub friction: f32,
    /// The centre of mass's offset from where the shape puts it, in the object's frame.
    pub com_offset_m: [f32; 3],
    /// Where an object URDF's moments come from.
    pub inertia: InertiaSource,
}

/// The physical make-up of an object in its own frame.
pub struct ObjectGeometry {
    pub collision: Vec<(Pose, SharedShape)>,
    /// A finer shape for the camera when the collision shape is an approximation (meshes).
    pub visual: Option<SharedShape>,
    /// How `visual` looks, triangle by triangle (an OBJ's materials and textures).
    pub surface: Option<std::sync::Arc<mesh::Surface>>,
    pub color: Option<[f32; 3]>,
    /// What the file states of its mass (an object URDF's `<inertial>`).
    pub inertial: Option<DeclaredInertial>,
    /// What its files state that could not be used, and what was used instead.
    pub warnings: Vec<String>,
}

/// An object file's own statement of its mass properties, in the object's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct DeclaredInertial {
    pub mass_kg: f32,
    /// The centre of mass (the inertial `<origin>`'s xyz).
    pub com_m: Vector,
    pub tensor: StatedTensor,
    /// The file it was read from, for messages.
    pub path: PathBuf,
}

/// The inertia tensor an `<inertial>` states.
#[derive(Debug, Clone, PartialEq)]
pub enum StatedTensor {
    /// All six entries zero: none stated (the geometry's moments about the centre of mass).
    None,
    /// The tensor about the centre of mass, turned by the origin's rpy into the object's axes.
    /// Whether a rigid body could have it (PyBullet's random objects state `ixx 1, iyy 1,
    /// izz 0`) is checked where it becomes mass properties (`physics::mass::with_inertia_tensor`).
    Stated {
        tensor: rapier3d::math::Matrix,
        /// Its entries as written, for messages: `(ixx 1, iyy 1, izz 0, ixy 0, ixz 0, iyz 0)`.
        entries: String,
    },
}

/// Where an object URDF's moments of inertia come from (suite or object key `inertia`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InertiaSource {
    /// The stated tensor where a rigid body could have it, else the geometry's moments about the
    /// stated centre of mass, with a warning: what PyBullet does unless asked otherwise.
    #[default]
    Auto,
    /// The stated tensor; one no rigid body has is an error.
    AsWritten,
    /// The geometry's moments at the stated mass about the stated centre of mass, whatever the
    /// file states.
    FromGeometry,
}

fn positive(v: f32, field: &str) -> Result<f32, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("`{field}` must be a positive number, got {v}"))
    }
}

fn finite(v: f32, field: &str) -> Result<f32, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{field}` must be a finite number, got {v}"))
    }
}

fn need<T: Clone>(v: &Option<T>, field: &str, shape: &str) -> Result<T, String> {
    v.clone()
        .ok_or_else(|| format!("shape `{shape}` needs `{field}`"))
}

/// What is wrong with an object's spec, in words; the caller adds which suite, scene and object
/// it concerns.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

impl ObjectDef {
    /// Validates `spec`; relative paths resolve against `base_dir`; `inertia` is the suite's key,
    /// which the object's own overrides.
    pub fn from_spec(
        spec: &ObjectSpec,
        base_dir: &Path,
        default_name: &str,
        family: Option<&str>,
        inertia: Option<InertiaSource>,
    ) -> Result<ObjectDef, SpecError> {
        let mut def = ObjectDef::check(spec, base_dir, default_name, family).map_err(SpecError)?;
        def.inertia = spec.inertia.or(inertia).unwrap_or_default();
        Ok(def)
    }

    fn check(
        spec: &ObjectSpec,
        base_dir: &Path,
        default_name: &str,
        family: Option<&str>,
    ) -> Result<ObjectDef, String> {
        let s = spec.shape.as_str();
        let shape = match s {
            "box" => {
                let size = need(&spec.size_m, "size_m", s)?;
                for (i, v) in size.iter().enumerate() {
                    positive(*v, &format!("size_m[{i}]"))?;
                }
                Shape::Box { size_m: Vector::from(size) }
            }
            "cylinder" | "capsule" => {
                let radius_m = positive(need(&spec.radius_m, "radius_m", s)?, "radius_m")?;
                let height_m = positive(need(&spec.height_m, "height_m", s)?, "height_m")?;
                if s == "cylinder" {
                    Shape::Cylinder { radius_m, height_m }
                } else {
                    Shape::Capsule { radius_m, height_m }
                }
            }
            "sphere" => Shape::Sphere {
                radius_m: positive(need(&spec.radius_m, "radius_m", s)?, "radius_m")?,
            },
            "hull" => {
                let pts = need(&spec.points_m, "points_m", s)?;
                if pts.len() < 4 {
                    return Err(format!(
                        "shape `hull` needs at least 4 points in `points_m`, got {}",
                        pts.len()
                    ));
                }
                for (i, p) in pts.iter().enumerate() {
                    for v in p {
                        finite(*v, &format!("points_m[{i}]"))?;
                    }
                }
                Shape::Hull { points_m: pts.iter().map(|p| Vector::from(*p)).collect() }
            }
            "compound" => {
                let parts = need(&spec.parts, "parts", s)?;
                if parts.is_empty() {
                    return Err("shape `compound` needs at least one entry in `parts`".into());
                }
                for (i, p) in parts.iter().enumerate() {
                    for v in p.size_m {
                        positive(v, &format!("parts[{i}].size_m"))?;
                    }
                    for v in p.offset_m.iter().chain([&p.yaw_deg]) {
                        finite(*v, &format!("parts[{i}]"))?;
                    }
                }
                Shape::Compound { parts }
            }
            "mesh" | "urdf" => {
                let rel = need(&spec.path, "path", s)?;
                let path = base_dir.join(&rel);
                if !path.is_file() {
                    return Err(format!("{s} file not found: {}", path.display()));
                }
                let collision = MeshCollision::parse(spec.collision.as_deref().unwrap_or("vhacd"))
                    .map_err(|e| e.0)?;
                if s == "urdf" {
                    Shape::Urdf { path, collision }
                } else {
                    let scale = positive(spec.scale.unwrap_or(1.0), "scale")?;
                    Shape::Mesh {
                        path,
                        scale,
                        collision,
                    }
                }
            }
            other => {
                return Err(format!(
                    "unknown shape {other:?}: use box, cylinder, capsule, sphere, hull, compound, mesh or urdf"
                ))
            }
        };
        let mass = match (spec.mass_kg, spec.density_kgpm3) {
            (Some(_), Some(_)) => return Err("give `mass_kg` or `density_kgpm3`, not both".into()),
            (Some(m), None) => MassSpec::Mass(positive(m, "mass_kg")?),
            (None, Some(d)) => MassSpec::Density(positive(d, "density_kgpm3")?),
            (None, None) => MassSpec::Unstated,
        };
        let friction = spec.friction.unwrap_or(DEFAULT_FRICTION);
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(format!("`friction` must be ≥ 0, got {friction}"));
        }
        if let Some(c) = spec.color {
            if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
                return Err(format!("`color` components must be in [0, 1], got {c:?}"));
            }
        }
        let z_m = match spec.z_m {
            Some(z) => Some(finite(z, "z_m")?),
            None => None,
        };
        let com_offset_m = match spec.com_offset_m {
            Some([x, y, z]) => [
                finite(x, "com_offset_m[0]")?,
                finite(y, "com_offset_m[1]")?,
                finite(z, "com_offset_m[2]")?,
            ],
            None => [0.0; 3],
        };
        Ok(ObjectDef {
            name: spec
                .name
                .clone()
                .unwrap_or_else(|| default_name.to_string()),
            family: family.map(str::to_string),
            shape,
            position_m: [finite(spec.x_m, "x_m")?, finite(spec.y_m, "y_m")?],
            z_m,
            rpy_deg: [
                finite(spec.roll_deg, "roll_deg")?,
                finite(spec.pitch_deg, "pitch_deg")?,
                finite(spec.yaw_deg, "yaw_deg")?,
            ],
            color: spec.color,
            mass,
            friction,
            com_offset_m,
            inertia: InertiaSource::default(),
        })
    }

    /// The orientation from roll, pitch and yaw (applied in that order, about fixed axes).
    pub fn rotation(&self) -> Rotation {
        let [r, p, y] = self.rpy_deg.map(f32::to_radians);
        rpy_rotation(r, p, y)
    }

    /// Builds the collision (and visual) shapes; meshes are loaded and decomposed here.
    pub fn geometry(&self, cache: &MeshCache) -> Result<ObjectGeometry, SceneError> {
        let plain = |shape: SharedShape| ObjectGeometry {
            collision: vec![(Pose::IDENTITY, shape)],
            visual: None,
            surface: None,
            color: None,
            inertial: None,
            warnings: Vec::new(),
        };
        Ok(match &self.shape {
            Shape::Box { size_m } => plain(SharedShape::cuboid(
                size_m.x / 2.0,
                size_m.y / 2.0,
                size_m.z / 2.0,
            )),
            Shape::Cylinder { radius_m, height_m } => {
                plain(cylinder_hull(*radius_m, *height_m).ok_or_else(|| {
                    SceneError::Geometry(format!("object `{}`: degenerate cylinder", self.name))
                })?)
            }
            Shape::Capsule { radius_m, height_m } => {
                plain(SharedShape::capsule_z(height_m / 2.0, *radius_m))
            }
            Shape::Sphere { radius_m } => plain(SharedShape::ball(*radius_m)),
            Shape::Hull { points_m } => plain(mesh::solid_hull(points_m).ok_or_else(|| {
                SceneError::Geometry(format!(
                    "object `{}`: the hull points have no volume (coplanar or repeated)",
                    self.name
                ))
            })?),
            Shape::Compound { parts } => ObjectGeometry {
                collision: parts
                    .iter()
                    .map(|p| {
                        let pose = Pose::from_parts(
                            Vector::from(p.offset_m),
                            Rotation::from_rotation_z(p.yaw_deg.to_radians()),
                        );
                        let [x, y, z] = p.size_m;
                        (pose, SharedShape::cuboid(x / 2.0, y / 2.0, z / 2.0))
                    })
                    .collect(),
                visual: None,
                surface: None,
                color: None,
                inertial: None,
                warnings: Vec::new(),
            },
            Shape::Mesh {
                path,
                scale,
                collision,
            } => {
                let scale = Vector::splat(*scale);
                let m = mesh::load_mesh(path, scale)?;
                let hulls = cache.collision_hulls(path, scale, *collision, &m)?;
                ObjectGeometry {
                    collision: hulls.into_iter().map(|h| (Pose::IDENTITY, h)).collect(),
                    visual: Some(m.visual_shape(path)?),
                    surface: m.surface.clone().map(std::sync::Arc::new),
                    color: None,
                    inertial: None,
                    warnings: m.warnings.clone(),
                }
            }
            Shape::Urdf { path, collision } => urdf_object::load(path, *collision, cache)?,
        })
    }
}

/// Rotation from roll (X), pitch (Y), yaw (Z) in radians, the URDF convention.
pub fn rpy_rotation(roll: f32, pitch: f32, yaw: f32) -> Rotation {
    Rotation::from_rotation_z(yaw)
        * Rotation::from_rotation_y(pitch)
        * Rotation::from_rotation_x(roll)
}

/// A cylinder along z as a convex prism of [`CYLINDER_SIDES`] sides.
pub fn cylinder_hull(radius_m: f32, height_m: f32) -> Option<SharedShape> {
    let mut pts = Vec::with_capacity(CYLINDER_SIDES * 2);
    for i in 0..CYLINDER_SIDES {
        let a = i as f32 / CYLINDER_SIDES as f32 * std::f32::consts::TAU;
        for z in [-height_m / 2.0, height_m / 2.0] {
            pts.push(Vector::new(radius_m * a.cos(), radius_m * a.sin(), z));
        }
    }
    SharedShape::convex_hull(&pts)
}
