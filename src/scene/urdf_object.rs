//! Objects described by a URDF file: one `<link>` with collision geometry, optional visual
//! material colour, and its `<inertial>` (mass, centre of mass, tensor) as written.

use std::path::{Path, PathBuf};

use rapier3d::math::{Matrix, Pose, Vector};
use rapier3d::prelude::SharedShape;
use rapier3d_urdf::urdf_rs;

use super::mesh::{self, MeshCache, MeshCollision};
use super::object::{cylinder_hull, rpy_rotation, DeclaredInertial, ObjectGeometry, StatedTensor};
use super::SceneError;

fn urdf_err(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError::Urdf {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Finds a file a URDF names: `package://pkg/rest` is looked up as `pkg/rest` and as `rest` in the
/// URDF's folder and each of its parents, then in each of `package_paths`; `file://` and plain
/// paths resolve against the URDF's folder.
pub fn resolve_resource(uri: &str, urdf_dir: &Path, package_paths: &[PathBuf]) -> Option<PathBuf> {
    if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
        let mut roots: Vec<PathBuf> = urdf_dir.ancestors().map(Path::to_path_buf).collect();
        roots.extend(package_paths.iter().cloned());
        for root in roots {
            for candidate in [root.join(pkg).join(tail), root.join(tail)] {
                if candidate.is_file() {
                    return Some(candidate);
                }
            }
        }
        return None;
    }
    let plain = uri.strip_prefix("file://").unwrap_or(uri);
    let p = Path::new(plain);
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        urdf_dir.join(p)
    };
    p.is_file().then_some(p)
}

fn pose_of(o: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = o.xyz.0.map(|v| v as f32);
    let [r, p, yaw] = o.rpy.0.map(|v| v as f32);
    Pose::from_parts(Vector::new(x, y, z), rpy_rotation(r, p, yaw))
}

/// Every mesh file a URDF's links name (visual and collision) that resolves, in link order.
pub fn referenced_files(
    robot: &urdf_rs::Robot,
    urdf_path: &Path,
    package_paths: &[PathBuf],
) -> Vec<PathBuf> {
    let dir = urdf_path.parent().unwrap_or(Path::new("."));
    robot
        .links
        .iter()
        .flat_map(|l| {
            l.collision
                .iter()
                .map(|c| &c.geometry)
                .chain(l.visual.iter().map(|v| &v.geometry))
        })
        .filter_map(|g| match g {
            urdf_rs::Geometry::Mesh { filename, .. } => {
                resolve_resource(filename, dir, package_paths)
            }
            _ => None,
        })
        .collect()
}

/// Reads and parses a URDF, with the parser's message on failure.
pub fn read_robot(path: &Path) -> Result<urdf_rs::Robot, SceneError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| urdf_err(path, format!("cannot read: {e}")))?;
    urdf_rs::read_from_string(&text).map_err(|e| urdf_err(path, format!("malformed URDF: {e}")))
}

/// Collision shapes for one URDF geometry element. Meshes also give a visual trimesh.
pub fn geometry_shapes(
    g: &urdf_rs::Geometry,
    urdf_path: &Path,
    package_paths: &[PathBuf],
    collision: MeshCollision,
    cache: &MeshCache,
) -> Result<(Vec<SharedShape>, Option<mesh::TriMeshData>), SceneError> {
    let pos = |v: f64, what: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(v as f32)
        } else {
            Err(urdf_err(
                urdf_path,
                format!("{what} must be positive, got {v}"),
            ))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = [
                pos(size[0], "box size")?,
                pos(size[1], "box size")?,
                pos(size[2], "box size")?,
            ];
            (vec![SharedShape::cuboid(x / 2.0, y / 2.0, z / 2.0)], None)
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let shape = cylinder_hull(
                pos(*radius, "cylinder radius")?,
                pos(*length, "cylinder length")?,
            )
            .ok_or_else(|| urdf_err(urdf_path, "degenerate cylinder"))?;
            (vec![shape], None)
        }
        urdf_rs::Geometry::Capsule { radius, length } => (
            vec![SharedShape::capsule_z(
                pos(*length, "capsule length")? / 2.0,
                pos(*radius, "capsule radius")?,
            )],
            None,
        ),
        urdf_rs::Geometry::Sphere { radius } => (
            vec![SharedShape::ball(pos(*radius, "sphere radius")?)],
            None,
        ),
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let dir = urdf_path.parent().unwrap_or(Path::new("."));
            let file = resolve_resource(filename, dir, package_paths).ok_or_else(|| {
                urdf_err(urdf_path, format!("mesh file {filename:?} not found (searched beside the URDF and its parent folders)"))
            })?;
            let s = scale.map(|s| s.0).unwrap_or([1.0; 3]);
            let scale = Vector::new(
                pos(s[0], "mesh scale")?,
                pos(s[1], "mesh scale")?,
                pos(s[2], "mesh scale")?,
            );
            let m = mesh::load_mesh(&file, scale)?;
            let hulls = cache.collision_hulls(&file, scale, collision, &m)?;
            (hulls, Some(m))
        }
    })
}

/// Loads an object URDF: its first link with collision geometry. Every `<collision>` element is a
/// part at its `<origin>`; mesh elements collide as `collision` says.
pub fn load(
    path: &Path,
    collision_mode: MeshCollision,
    cache: &MeshCache,
) -> Result<ObjectGeometry, SceneError> {
    let robot = read_robot(path)?;
    let link = robot
        .links
        .iter()
        .find(|l| !l.collision.is_empty())
        .ok_or_else(|| urdf_err(path, "no <link> has a <collision> element"))?;
    let mut collision = Vec::new();
    // The camera sees mesh elements as one triangle mesh in the object frame (parry allows no
    // triangle mesh inside a compound).
    let mut visual = mesh::TriMeshData {
        vertices: Vec::new(),
        indices: Vec::new(),
        part_starts: Vec::new(),
        surface: None,
        warnings: Vec::new(),
    };
    let all_meshes = link
        .collision
        .iter()
        .all(|c| matches!(c.geometry, urdf_rs::Geometry::Mesh { .. }));
    for c in &link.collision {
        let pose = pose_of(&c.origin);
        let (shapes, mesh_data) = geometry_shapes(&c.geometry, path, &[], collision_mode, cache)?;
        collision.extend(shapes.into_iter().map(|s| (pose, s)));
        if let Some(m) = mesh_data {
            visual.warnings.extend(m.warnings.iter().cloned());
            let base = visual.vertices.len() as u32;
            visual.part_starts.push(visual.indices.len());
            visual
                .vertices
                .extend(m.vertices.iter().map(|v| pose.transform_point(*v)));
            let triangles_before = visual.indices.len();
            visual
                .indices
                .extend(m.indices.iter().map(|t| t.map(|k| k + base)));
            if let Some(sf) = &m.surface {
                // Earlier parts without materials keep the object's own colour.
                let surface = visual.surface.get_or_insert_with(mesh::Surface::default);
                surface
                    .triangle_material
                    .resize(triangles_before, mesh::OWN_COLOR);
                surface.extend(sf, base as usize, visual.vertices.len());
            }
        }
    }
    let color = link.visual.iter().find_map(|v| {
        let m = v.material.as_ref()?;
        let c = m.color.as_ref().or_else(|| {
            robot
                .materials
                .iter()
                .find(|rm| rm.name == m.name)
                .and_then(|rm| rm.color.as_ref())
        })?;
        Some(
            [c.rgba.0[0] as f32, c.rgba.0[1] as f32, c.rgba.0[2] as f32].map(|v| v.clamp(0.0, 1.0)),
        )
    });
    let inertial = declared_inertial(&link.inertial, path)?;
    if let Some(surface) = &mut visual.surface {
        surface
            .triangle_material
            .resize(visual.indices.len(), mesh::OWN_COLOR);
        if !surface.uv.is_empty() {
            surface.uv.resize(visual.vertices.len(), [0.0; 2]);
        }
    }
    let surface = visual.surface.clone().map(std::sync::Arc::new);
    let mut visual_warnings = std::mem::take(&mut visual.warnings);
    // An articulated description (a box with a lid on a hinge) loads as its first part alone.
    let left_out: Vec<String> = robot
        .links
        .iter()
        .filter(|l| l.name != link.name && !l.collision.is_empty())
        .map(
            |l| match robot.joints.iter().find(|j| j.child.link == l.name) {
                Some(j) => format!("{:?} (joint {:?}, {:?})", l.name, j.name, j.joint_type),
                None => format!("{:?}", l.name),
            },
        )
        .collect();
    if !left_out.is_empty() {
        visual_warnings.push(format!(
            "URDF {}: graspsim takes an object as one rigid body, its first link with collision \
             geometry ({:?}); left out: {}",
            path.display(),
            link.name,
            left_out.join(", ")
        ));
    }
    let visual = if visual.indices.is_empty() {
        None
    } else if !all_meshes {
        // Primitives beside meshes: the camera sees the collision shapes (the meshes' hulls), all
        // of the object rather than its mesh half.
        None
    } else {
        Some(visual.visual_shape(path)?)
    };
    Ok(ObjectGeometry {
        surface: if visual.is_some() { surface } else { None },
        collision,
        visual,
        color,
        inertial,
        warnings: visual_warnings,
    })
}

/// The link's `<inertial>` as written: mass, the centre of mass at its `<origin>`, the tensor
/// turned by the origin's rpy. `None` where it states no mass (urdf-rs reads a missing element as
/// mass 0): the geometry's, at the suite's density.
fn declared_inertial(
    i: &urdf_rs::Inertial,
    path: &Path,
) -> Result<Option<DeclaredInertial>, SceneError> {
    let mass = i.mass.value;
    if mass == 0.0 {
        return Ok(None);
    }
    if !(mass.is_finite() && mass > 0.0) {
        return Err(urdf_err(
            path,
            format!("<inertial> mass must be positive, got {mass}"),
        ));
    }
    let origin = pose_of(&i.origin);
    if !origin.translation.is_finite() {
        return Err(urdf_err(path, "<inertial> origin is not finite"));
    }
    let t = &i.inertia;
    let entries = [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if entries.iter().any(|v| !v.is_finite()) {
        return Err(urdf_err(
            path,
            "<inertia> has an entry that is not a number",
        ));
    }
    let tensor = if entries.iter().all(|v| *v == 0.0) {
        StatedTensor::None
    } else {
        let [ixx, ixy, ixz, iyy, iyz, izz] = entries.map(|v| v as f32);
        let stated = Matrix::from_cols(
            Vector::new(ixx, ixy, ixz),
            Vector::new(ixy, iyy, iyz),
            Vector::new(ixz, iyz, izz),
        );
        let r = Matrix::from_quat(origin.rotation);
        StatedTensor::Stated {
            tensor: r * stated * r.transpose(),
            entries: format!("(ixx {ixx}, iyy {iyy}, izz {izz}, ixy {ixy}, ixz {ixz}, iyz {iyz})"),
        }
    };
    Ok(Some(DeclaredInertial {
        mass_kg: mass as f32,
        com_m: origin.translation,
        tensor,
        path: path.to_path_buf(),
    }))
}
