//! The parallel-jaw gripper: a config (TOML) naming a URDF, its palm link and finger joints;
//! URDF loading below the palm; and the rigid bodies, joints and motors it becomes in a world.
//!
//! The palm is a kinematic body moved pose by pose (a kinematic root inside a rapier multibody
//! never moves, so impulse joints are used). Each finger is a dynamic body on a prismatic impulse
//! joint with a force-based position motor; URDF loaders ignore `effort` and `mimic`, so motors
//! come from the config. Links above the palm are ignored, so an arm's URDF works unedited.
//!
//! The palm only translates during a trial, so a prismatic finger's orientation is fixed in the
//! world: the fingers' rotations are locked on the bodies and the joints hold only the two
//! sideways axes. Solved as joint rows, the three angular locks let a gripped finger turn between
//! substeps (a slider in reduced coordinates, as PyBullet's and MuJoCo's are, cannot), and they
//! were the costliest rows of a trial. Measured on the cross-check (docs/physics.md): agreement with
//! PyBullet 95.4 → 96.6 %, trials over the force bound 25 → 7, trial rate 1.9×.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs;
use serde::{Deserialize, Serialize};

use crate::physics::world::{user_data, ColliderRole, World};
use crate::scene::mesh::{MeshCache, MeshCollision};
use crate::scene::object::rpy_rotation;
use crate::scene::urdf_object::{geometry_shapes, read_robot};
use crate::scene::SceneError;

pub mod linkage;
mod picture;

#[derive(Debug, thiserror::Error)]
pub enum GripperError {
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Config { path: PathBuf, message: String },
    #[error(transparent)]
    Urdf(#[from] SceneError),
}

/// `robots/NAME.toml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// The URDF, relative to this file.
    pub urdf: String,
    /// The link that becomes the gripper's root; links above it are ignored.
    pub palm_link: String,
    /// Two prismatic finger joints, or one whose partner `<mimic>`s it in the URDF.
    pub finger_joints: Vec<String>,
    /// Grip force limit per finger (default: the finger joint's URDF `effort`, else 40 N).
    #[serde(default)]
    pub max_force_n: Option<f32>,
    /// Speed at which the motors' target closes (default: the joint's URDF `velocity`, else
    /// 0.1 m/s).
    #[serde(default)]
    pub closing_speed_mps: Option<f32>,
    #[serde(default = "default_stiffness")]
    pub motor_stiffness: f32,
    #[serde(default = "default_damping")]
    pub motor_damping: f32,
    /// Tool-centre point in the palm frame: the point between the finger pads that a grasp aims at.
    pub tcp_m: [f32; 3],
    /// Folders to search for `package://` URIs besides the URDF's own folder and its parents.
    #[serde(default)]
    pub package_paths: Vec<String>,
    /// The direction, in the palm link's frame, from the palm towards the fingertips (default:
    /// from where the finger geometry lies relative to the palm link).
    #[serde(default)]
    pub approach_axis: Option<[f32; 3]>,
    /// The line, in the palm link's frame, the fingers close along (default: the first finger
    /// joint's axis).
    #[serde(default)]
    pub closing_axis: Option<[f32; 3]>,
    /// Each finger joint's value when the hand is open (default: the limit at which that finger
    /// is farther from the TCP).
    #[serde(default)]
    pub open_q: Option<[f32; 2]>,
    /// How mesh collision geometry collides: "hull" (one convex hull per mesh file, as PyBullet
    /// treats a URDF's meshes; the default), "parts" (one per object of the file) or "vhacd".
    #[serde(default)]
    pub mesh_collision: Option<String>,
    /// The friction coefficient of the hand's surfaces, pads included (default 1.0: a rubber
    /// pad); it meets an object's by the suite's `[physics] friction_combine`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pad_friction: Option<f32>,
    /// Solver iterations while this hand is in a world, where more than the suite's
    /// `[physics] solver_iterations`: a linkage's closed loops pass the motor's torque to the pads
    /// through several joints, which an iterative solver resolves slowly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver_iterations: Option<usize>,
}

const DEFAULT_FORCE_N: f32 = 40.0;
const DEFAULT_SPEED_MPS: f32 = 0.1;
fn default_stiffness() -> f32 {
    5000.0
}
fn default_damping() -> f32 {
    50.0
}

/// How a finger's joint moves it: along its axis (a parallel jaw) or about it (a pivoting jaw).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FingerMotion {
    Prismatic,
    Revolute,
}

/// One finger: a body on a prismatic or revolute joint.
#[derive(Debug, Clone)]
pub struct FingerSpec {
    pub joint: String,
    pub motion: FingerMotion,
    /// Joint frame in the palm frame; the joint's axis is its local +x.
    pub frame: Pose,
    /// The joint's travel: [lower, upper] from the URDF limits.
    pub limits: [f32; 2],
    /// The joint values at which the finger is open and closed (one limit each).
    pub open_q: f32,
    pub closed_q: f32,
    pub shapes: Vec<(Pose, SharedShape)>,
    /// The shapes of `shapes` that grip (what the opening is measured between): all of them
    /// for a finger of one shape; a fingertip link's where one is fixed to the jaw; a hinged
    /// jaw's outermost where it has an arm and a pad.
    pub pad_shapes: Vec<(Pose, SharedShape)>,
    /// The link `pad_shapes` belong to.
    pub pad_link: String,
    pub mass_kg: f32,
    /// `q = multiplier × q₀ + offset` of finger 0's joint, where this finger's joint `<mimic>`s
    /// it (revolute hands follow it exactly; parallel jaws by fraction of travel, as before).
    pub mimic: Option<(f32, f32)>,
    /// A linkage's further bodies (knuckles, fingertips), each on a joint of its own that
    /// `<mimic>`s the finger's (2F-85-style hands); empty for a one-body finger.
    pub links: Vec<linkage::LinkSpec>,
    /// The joints that close the linkage's loops, which a URDF tree cannot state.
    pub loops: Vec<linkage::LoopClosure>,
    /// The finger body's frame from its URDF child link's (its joint axis turned onto +x).
    pub body_from_link: Pose,
}

impl FingerSpec {
    /// The finger body's pose in the palm frame at joint value `q` (metres or radians).
    pub fn body_pose(&self, q: f32) -> Pose {
        match self.motion {
            FingerMotion::Prismatic => self.frame * Pose::from_translation(Vector::X * q),
            FingerMotion::Revolute => {
                self.frame * Pose::from_rotation(Rotation::from_rotation_x(q))
            }
        }
    }
}

/// A gripper ready to be put in worlds.
///
/// Whatever the URDF's conventions, the gripper is held in one canonical palm frame: the fingers
/// close along its x axis and point down its −z axis (the approach), so that a trial lowers the
/// palm along −Z and turns it about Z. [`Gripper::to_canonical`] is the rotation from the palm
/// link's own frame to that one.
#[derive(Debug, Clone)]
pub struct Gripper {
    pub config: GripperConfig,
    pub config_path: PathBuf,
    /// The palm link's frame to the canonical palm frame.
    pub to_canonical: Rotation,
    /// The approach and closing axes as read (or given), in the palm link's frame.
    pub approach_axis_link: Vector,
    pub closing_axis_link: Vector,
    pub max_force_n: f32,
    pub closing_speed_mps: f32,
    pub palm_shapes: Vec<(Pose, SharedShape)>,
    pub fingers: [FingerSpec; 2],
    pub tcp: Vector,
    /// Widest gap between the finger pads, along the closing axis.
    pub max_opening_m: f32,
    pub friction: f32,
    /// The files it was loaded from besides its config: the URDF and the meshes it names.
    pub files: Vec<PathBuf>,
    /// What its files state that could not be used (a mesh's missing material library), each
    /// naming the file and what was used instead.
    pub warnings: Vec<String>,
}

/// A gripper's bodies and joints inside one world.
#[derive(Debug, Clone, Copy)]
pub struct GripperHandles {
    pub palm: RigidBodyHandle,
    /// Each finger's driven body (its joint value is read there).
    pub fingers: [RigidBodyHandle; 2],
    pub joints: [ImpulseJointHandle; 2],
    /// The bodies that carry each finger's pads (what grips): the driven body, or a linkage's
    /// fingertip.
    pub pads: [RigidBodyHandle; 2],
    /// A linkage's other bodies, finger 0's then finger 1's, with their joints to their parents.
    pub links: [Option<(RigidBodyHandle, ImpulseJointHandle)>; MAX_LINKS],
}

/// What a linkage body carries besides its links' own inertia, about every axis: a real hand's
/// motor and gears (reflected inertia; MuJoCo's `armature`). A 2F-85 knuckle's own inertia is
/// ~4e-6 kg·m², so small beside the joint motor's softness that rapier's solver passed on a
/// fraction of its torque (measured on a 5 cm cube at 50 N·m: 9 N at the pads with none, 44 N
/// at 1e-5, 70 N at 1e-4, 32 N at 1e-3, none at 1e-2, the fingers too slow to arrive).
pub const ARMATURE_KGM2: f32 = 1e-4;

fn armature() -> MassProperties {
    MassProperties::new(Vector::ZERO, 0.0, Vector::splat(ARMATURE_KGM2))
}

/// The most linkage bodies a hand may have, both fingers together.
pub const MAX_LINKS: usize = 12;

impl GripperHandles {
    /// Every body of the hand: the palm, the driven bodies and the linkages'.
    pub fn bodies(&self) -> impl Iterator<Item = RigidBodyHandle> + '_ {
        [self.palm]
            .into_iter()
            .chain(self.fingers)
            .chain(self.links.iter().flatten().map(|(b, _)| *b))
    }
}

fn config_err(path: &Path, message: impl Into<String>) -> GripperError {
    GripperError::Config {
        path: path.into(),
        message: message.into(),
    }
}

fn urdf_pose(o: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = o.xyz.0.map(|v| v as f32);
    let [r, p, yaw] = o.rpy.0.map(|v| v as f32);
    Pose::from_parts(Vector::new(x, y, z), rpy_rotation(r, p, yaw))
}

impl Gripper {
    /// Loads `robots/NAME.toml` and the URDF it names.
    pub fn load(
        config_path: &Path,
        extra_package_paths: &[PathBuf],
        cache: &MeshCache,
    ) -> Result<Gripper, GripperError> {
        let text = std::fs::read_to_string(config_path).map_err(|e| GripperError::Io {
            path: config_path.into(),
            source: e,
        })?;
        let config: GripperConfig =
            toml::from_str(&text).map_err(|e| config_err(config_path, e.to_string()))?;
        let dir = config_path.parent().unwrap_or(Path::new("."));
        let urdf_path = dir.join(&config.urdf);
        let mut packages: Vec<PathBuf> = config.package_paths.iter().map(|p| dir.join(p)).collect();
        packages.extend(extra_package_paths.iter().cloned());
        for (v, what) in [
            (config.max_force_n.unwrap_or(1.0), "max_force_n"),
            (config.closing_speed_mps.unwrap_or(1.0), "closing_speed_mps"),
            (config.motor_stiffness, "motor_stiffness"),
            (config.motor_damping, "motor_damping"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(config_err(
                    config_path,
                    format!("`{what}` must be positive, got {v}"),
                ));
            }
        }
        let robot = read_robot(&urdf_path)?;
        let mut g = Gripper::from_robot(config, config_path, &robot, &urdf_path, &packages, cache)?;
        g.files = std::iter::once(urdf_path.clone())
            .chain(crate::scene::urdf_object::referenced_files(
                &robot, &urdf_path, &packages,
            ))
            .collect();
        for w in &g.warnings {
            crate::util::warn_once(w);
        }
        Ok(g)
    }

    fn from_robot(
        config: GripperConfig,
        config_path: &Path,
        robot: &urdf_rs::Robot,
        urdf_path: &Path,
        packages: &[PathBuf],
        cache: &MeshCache,
    ) -> Result<Gripper, GripperError> {
        let links: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        if !links.contains_key(config.palm_link.as_str()) {
            let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
            return Err(config_err(
                config_path,
                format!(
                    "palm_link {:?} is not a link of {} (links: {})",
                    config.palm_link,
                    urdf_path.display(),
                    names.join(", ")
                ),
            ));
        }
        // Finger joints: named, or one named and its mimic partner found.
        let joint_by_name: HashMap<&str, &urdf_rs::Joint> =
            robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
        // Every `<mimic>` names a joint of the file, and no chain of them comes back to itself.
        for j in &robot.joints {
            let mut seen = vec![j.name.as_str()];
            let mut cur = j;
            while let Some(m) = &cur.mimic {
                let Some(next) = joint_by_name.get(m.joint.as_str()) else {
                    return Err(config_err(
                        config_path,
                        format!(
                            "{}: joint {:?} mimics {:?}, which is not a joint of it",
                            urdf_path.display(),
                            cur.name,
                            m.joint
                        ),
                    ));
                };
                if seen.contains(&next.name.as_str()) {
                    seen.push(next.name.as_str());
                    return Err(config_err(
                        config_path,
                        format!(
                            "{}: the mimics go round in a circle ({}): one joint must drive them",
                            urdf_path.display(),
                            seen.join(" → ")
                        ),
                    ));
                }
                seen.push(next.name.as_str());
                cur = next;
            }
        }
        let mut finger_names: Vec<String> = config.finger_joints.clone();
        for n in &finger_names {
            if !joint_by_name.contains_key(n.as_str()) {
                return Err(config_err(
                    config_path,
                    format!(
                        "finger joint {n:?} is not a joint of {}",
                        urdf_path.display()
                    ),
                ));
            }
        }
        match finger_names.len() {
            2 => {}
            1 => {
                // Of the joints that mimic it, the partner carries the most links below it (a
                // linkage's other knuckle, not an inner knuckle or a fingertip), and is not
                // below the named finger; the first such in the file.
                let under_first =
                    links_below(robot, &joint_by_name[finger_names[0].as_str()].child.link);
                let mimic = robot
                    .joints
                    .iter()
                    .filter(|j| j.mimic.as_ref().is_some_and(|m| m.joint == finger_names[0]))
                    .filter(|j| !under_first.contains(j.parent.link.as_str()))
                    .rev()
                    .max_by_key(|j| links_below(robot, &j.child.link).len())
                    .ok_or_else(|| {
                        config_err(
                            config_path,
                            format!(
                                "one finger joint given ({:?}) but no joint mimics it; name both",
                                finger_names[0]
                            ),
                        )
                    })?;
                finger_names.push(mimic.name.clone());
            }
            n => {
                return Err(config_err(
                    config_path,
                    format!("finger_joints needs 1 or 2 joints, got {n}"),
                ))
            }
        }
        // Bodies: the palm takes every link reachable from it through non-finger joints; each
        // finger the links reachable from its joint's child.
        let children: HashMap<&str, Vec<&urdf_rs::Joint>> =
            robot.joints.iter().fold(HashMap::new(), |mut m, j| {
                m.entry(j.parent.link.as_str()).or_default().push(j);
                m
            });
        let finger_set: HashSet<&str> = finger_names.iter().map(String::as_str).collect();
        // A linkage's joints: moving, not a finger's, and driven through their mimics by one:
        // each the finger it follows and q = k × q_finger + c.
        let follows = |name: &str| -> Option<(usize, f32, f32)> {
            let (mut k, mut c) = (1.0f32, 0.0f32);
            let mut cur = *joint_by_name.get(name)?;
            loop {
                if let Some(i) = finger_names.iter().position(|f| *f == cur.name) {
                    return Some((i, k, c));
                }
                let m = cur.mimic.as_ref()?;
                let (mk, mc) = (
                    m.multiplier.unwrap_or(1.0) as f32,
                    m.offset.unwrap_or(0.0) as f32,
                );
                c += k * mc;
                k *= mk;
                cur = *joint_by_name.get(m.joint.as_str())?;
            }
        };
        let linkage: HashMap<&str, (usize, f32, f32)> = robot
            .joints
            .iter()
            .filter(|j| {
                j.joint_type != urdf_rs::JointType::Fixed && !finger_set.contains(j.name.as_str())
            })
            .filter_map(|j| follows(&j.name).map(|f| (j.name.as_str(), f)))
            .collect();
        let mesh_collision = match config.mesh_collision.as_deref() {
            None => MeshCollision::Hull,
            Some(m) => MeshCollision::parse(m).map_err(|e| config_err(config_path, e.0))?,
        };
        // One rigid body's shapes from `root` through fixed joints, and the linkage joints met
        // on the way (with their origins in `root`'s frame), where further bodies hang.
        type Boundary<'a> = Vec<(&'a urdf_rs::Joint, Pose)>;
        type Group<'a> = (Vec<(Pose, SharedShape)>, Boundary<'a>, LinkShapes);
        let load_warnings = std::cell::RefCell::new(Vec::<String>::new());
        let collect_group = |root: &str| -> Result<Group, GripperError> {
            let mut shapes = Vec::new();
            let mut boundary = Vec::new();
            let mut by_link = LinkShapes::new();
            let mut stack = vec![(root.to_string(), Pose::IDENTITY)];
            // A malformed URDF may loop; every link is taken once.
            let mut seen: HashSet<String> = HashSet::new();
            while let Some((name, pose)) = stack.pop() {
                if !seen.insert(name.clone()) {
                    continue;
                }
                let link = links.get(name.as_str()).ok_or_else(|| {
                    config_err(
                        config_path,
                        format!(
                            "{}: a joint names link {name:?}, which it does not define",
                            urdf_path.display()
                        ),
                    )
                })?;
                let first = shapes.len();
                for c in &link.collision {
                    let (parts, mesh) =
                        geometry_shapes(&c.geometry, urdf_path, packages, mesh_collision, cache)?;
                    if let Some(m) = mesh {
                        load_warnings.borrow_mut().extend(m.warnings);
                    }
                    let p = pose * urdf_pose(&c.origin);
                    shapes.extend(parts.into_iter().map(|s| (p, s)));
                }
                if shapes.len() > first {
                    by_link.push((name.clone(), first..shapes.len()));
                }
                for j in children.get(name.as_str()).into_iter().flatten() {
                    if linkage.contains_key(j.name.as_str()) {
                        boundary.push((*j, pose * urdf_pose(&j.origin)));
                        continue;
                    }
                    if !finger_set.contains(j.name.as_str())
                        && links.contains_key(j.child.link.as_str())
                    {
                        if j.joint_type != urdf_rs::JointType::Fixed {
                            tracing::warn!(
                                "joint {:?} below the palm is not a finger joint: held fixed at 0",
                                j.name
                            );
                        }
                        stack.push((j.child.link.clone(), pose * urdf_pose(&j.origin)));
                    }
                }
            }
            Ok((shapes, boundary, by_link))
        };
        let (palm_shapes, palm_boundary, _) = collect_group(&config.palm_link)?;
        // Where each finger joint sits relative to the palm: walk up from its parent link.
        let parent_of: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let pose_in_palm = |link: &str| -> Option<Pose> {
            let mut pose = Pose::IDENTITY;
            let mut cur = link;
            while cur != config.palm_link {
                let j = parent_of.get(cur)?;
                if finger_set.contains(j.name.as_str()) {
                    return None;
                }
                pose = urdf_pose(&j.origin) * pose;
                cur = j.parent.link.as_str();
            }
            Some(pose)
        };
        let tcp = Vector::from(config.tcp_m);
        let mut fingers = Vec::new();
        let mut finger_boundaries = Vec::new();
        for name in &finger_names {
            let j = joint_by_name[name.as_str()];
            let motion = match &j.joint_type {
                urdf_rs::JointType::Prismatic => FingerMotion::Prismatic,
                urdf_rs::JointType::Revolute => FingerMotion::Revolute,
                other => {
                    return Err(config_err(
                        config_path,
                        format!(
                            "finger joint {name:?} must be prismatic or revolute, it is {other:?}"
                        ),
                    ))
                }
            };
            let parent_pose = pose_in_palm(&j.parent.link).ok_or_else(|| {
                config_err(
                    config_path,
                    format!(
                        "finger joint {name:?} is not below palm link {:?}",
                        config.palm_link
                    ),
                )
            })?;
            let axis = Vector::new(
                j.axis.xyz.0[0] as f32,
                j.axis.xyz.0[1] as f32,
                j.axis.xyz.0[2] as f32,
            );
            if axis.length() <= 1e-6 || !axis.is_finite() {
                return Err(config_err(
                    config_path,
                    format!("finger joint {name:?} has a zero axis"),
                ));
            }
            let origin = parent_pose * urdf_pose(&j.origin);
            // The joint frame: at the joint origin, local +x along the axis.
            let frame = Pose::from_parts(
                origin.translation,
                origin.rotation * Rotation::from_rotation_arc(Vector::X, axis.normalize()),
            );
            let (lo, hi) = (j.limit.lower as f32, j.limit.upper as f32);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(config_err(
                    config_path,
                    format!("finger joint {name:?} has no travel (limits {lo}..{hi}): zero stroke"),
                ));
            }
            let (mut shapes, boundary, by_link) = collect_group(&j.child.link)?;
            finger_boundaries.push(boundary);
            let (pad_link, pads) = pad_shape_indices(&shapes, &by_link, motion, axis.normalize());
            // Shapes are in the child link's frame; the finger body sits at the joint origin.
            if shapes.is_empty() {
                return Err(config_err(
                    config_path,
                    format!("finger link {:?} has no collision geometry", j.child.link),
                ));
            }
            let rot_back = frame.rotation.inverse() * origin.rotation;
            for (p, _) in shapes.iter_mut() {
                *p = Pose::from_rotation(rot_back) * *p;
            }
            let pad_shapes = pads.iter().map(|&k| shapes[k].clone()).collect();
            let mass = links[j.child.link.as_str()].inertial.mass.value as f32;
            let mimic = match &j.mimic {
                Some(m) if m.joint == finger_names[0] => {
                    let (k, c) = (
                        m.multiplier.unwrap_or(1.0) as f32,
                        m.offset.unwrap_or(0.0) as f32,
                    );
                    if !(k.is_finite() && c.is_finite() && k != 0.0) {
                        return Err(config_err(
                            config_path,
                            format!(
                                "{}: joint {name:?} mimics {:?} with multiplier {k} and offset                                  {c}: a finite, non-zero multiplier is needed",
                                urdf_path.display(),
                                m.joint
                            ),
                        ));
                    }
                    Some((k, c))
                }
                _ => None,
            };
            fingers.push(FingerSpec {
                joint: name.clone(),
                motion,
                mimic,
                frame,
                limits: [lo, hi],
                open_q: lo,
                closed_q: hi,
                shapes,
                pad_shapes,
                pad_link,
                mass_kg: if mass.is_finite() && mass > 0.0 {
                    mass
                } else {
                    0.05
                },
                links: Vec::new(),
                loops: Vec::new(),
                body_from_link: Pose::from_rotation(rot_back),
            });
        }
        // The linkages' bodies, parents before children: those hanging from a finger's body, and
        // those hanging from the palm (an inner knuckle), each given to the nearer finger.
        let mut work: std::collections::VecDeque<(usize, linkage::Parent, &urdf_rs::Joint, Pose)> =
            std::collections::VecDeque::new();
        for (i, b) in finger_boundaries.iter().enumerate() {
            for (j, pose) in b {
                work.push_back((
                    i,
                    linkage::Parent::Finger,
                    *j,
                    fingers[i].body_from_link * *pose,
                ));
            }
        }
        for (j, pose) in &palm_boundary {
            let d = |i: usize| (fingers[i].frame.translation - pose.translation).length();
            let i = if d(1) < d(0) { 1 } else { 0 };
            work.push_back((i, linkage::Parent::Palm, *j, *pose));
        }
        while let Some((i, parent, j, origin)) = work.pop_front() {
            let err = |m: String| {
                config_err(
                    config_path,
                    format!("{}: joint {:?}: {m}", urdf_path.display(), j.name),
                )
            };
            let axis = Vector::new(
                j.axis.xyz.0[0] as f32,
                j.axis.xyz.0[1] as f32,
                j.axis.xyz.0[2] as f32,
            );
            if axis.length() <= 1e-6 || !axis.is_finite() {
                return Err(err("a zero axis".into()));
            }
            let motion = match &j.joint_type {
                urdf_rs::JointType::Prismatic => FingerMotion::Prismatic,
                _ => FingerMotion::Revolute,
            };
            let frame = Pose::from_parts(
                origin.translation,
                origin.rotation * Rotation::from_rotation_arc(Vector::X, axis.normalize()),
            );
            let (mut shapes, boundary, _) = collect_group(&j.child.link)?;
            let rot_back = Pose::from_rotation(frame.rotation.inverse() * origin.rotation);
            for (p, _) in shapes.iter_mut() {
                *p = rot_back * *p;
            }
            let (r, k, c) = linkage[j.name.as_str()];
            let (multiplier, offset) = match (r, i, fingers[1].mimic) {
                (r, i, _) if r == i => (k, c),
                (0, 1, Some((k1, c1))) => (k / k1, c - k * c1 / k1),
                (1, 0, Some((k1, c1))) => (k * k1, k * c1 + c),
                _ => {
                    return Err(err(format!(
                        "it follows finger joint {:?} but hangs on the other finger, whose joint \
                         does not mimic it",
                        finger_names[r]
                    )))
                }
            };
            let mass = links[j.child.link.as_str()].inertial.mass.value as f32;
            let index = fingers[i].links.len();
            fingers[i].links.push(linkage::LinkSpec {
                joint: j.name.clone(),
                parent,
                frame,
                motion,
                multiplier,
                offset,
                limits: [j.limit.lower as f32, j.limit.upper as f32],
                shapes,
                mass_kg: if mass.is_finite() && mass > 0.0 {
                    mass
                } else {
                    0.02
                },
            });
            for (cj, pose) in boundary {
                work.push_back((i, linkage::Parent::Link(index), cj, rot_back * pose));
            }
        }
        for f in fingers.iter_mut() {
            if !f.links.is_empty() {
                let across = f.frame.rotation * Vector::X;
                f.loops = linkage::find_loops(f, across);
            }
        }
        if palm_shapes.is_empty() {
            return Err(config_err(
                config_path,
                format!("palm link {:?} has no collision geometry", config.palm_link),
            ));
        }
        let joint0 = joint_by_name[finger_names[0].as_str()];
        let (effort, velocity) = (joint0.limit.effort as f32, joint0.limit.velocity as f32);
        let from_urdf = |v: f32, default: f32| if v.is_finite() && v > 0.0 { v } else { default };
        let max_force_n = config
            .max_force_n
            .unwrap_or_else(|| from_urdf(effort, DEFAULT_FORCE_N));
        let closing_speed_mps = config
            .closing_speed_mps
            .unwrap_or_else(|| from_urdf(velocity, DEFAULT_SPEED_MPS));
        let [mut f0, mut f1]: [FingerSpec; 2] = fingers.try_into().expect("two fingers");
        if f0.motion != f1.motion {
            return Err(config_err(
                config_path,
                format!(
                    "finger joints {:?} and {:?} move differently ({:?} and {:?}): both must \
                     slide or both turn",
                    f0.joint, f1.joint, f0.motion, f1.motion
                ),
            ));
        }
        if f0.motion == FingerMotion::Revolute
            && !(effort.is_finite() && effort > 0.0)
            && config.max_force_n.is_none()
        {
            return Err(config_err(
                config_path,
                format!(
                    "finger joint {:?} has effort {effort} in {}: a revolute finger's motor \
                     limit is its effort (N·m); give one above 0, or max_force_n",
                    f0.joint,
                    urdf_path.display()
                ),
            ));
        }
        let axes = conventions(&config, config_path, [&mut f0, &mut f1], tcp)?;
        let mut g = Gripper {
            to_canonical: axes.to_canonical,
            approach_axis_link: axes.approach,
            closing_axis_link: axes.closing,
            max_force_n,
            closing_speed_mps,
            config,
            config_path: config_path.into(),
            palm_shapes,
            fingers: [f0, f1],
            tcp,
            max_opening_m: 0.0,
            friction: 1.0,
            files: Vec::new(),
            warnings: load_warnings.into_inner(),
        };
        if let Some(mu) = g.config.pad_friction {
            if !(mu.is_finite() && mu >= 0.0) {
                return Err(config_err(
                    config_path,
                    format!("pad_friction must be a number ≥ 0, got {mu}"),
                ));
            }
            g.friction = mu;
        }
        if g.config.solver_iterations == Some(0) {
            return Err(config_err(config_path, "solver_iterations must be ≥ 1"));
        }
        g.canonicalise();
        g.warnings.extend(g.tcp_behind_palm());
        // Once a file: both fingers load the same mesh.
        let mut seen = HashSet::new();
        g.warnings.retain(|m| seen.insert(m.clone()));
        g.max_opening_m = g.opening_at([g.open_q(0), g.open_q(1)]);
        if g.max_opening_m <= 0.0 || !g.max_opening_m.is_finite() {
            return Err(config_err(
                config_path,
                "the fingers do not open: zero stroke".to_string(),
            ));
        }
        let closed = g.opening_at([g.closed_q(0), g.closed_q(1)]);
        if closed >= g.max_opening_m || !closed.is_finite() {
            return Err(config_err(
                config_path,
                format!(
                    "the gap between the fingers does not shrink from open ({:.1} mm) to closed \
                     ({:.1} mm): check open_q and the joint axes",
                    g.max_opening_m * 1000.0,
                    closed * 1000.0
                ),
            ));
        }
        Ok(g)
    }

    /// A warning where the TCP lies behind the palm's face: the canonical palm frame approaches
    /// along −z, so a TCP above the palm's lowest face is inside or behind the palm, and a grasp
    /// aimed there drives the palm into the object.
    fn tcp_behind_palm(&self) -> Option<String> {
        let palm_face = self
            .palm_shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(p).mins.z)
            .fold(f32::MAX, f32::min);
        (self.tcp.z > palm_face + 1e-4).then(|| {
            format!(
                "{}: tcp_m {:?} lies {:.1} mm behind the palm's face along the approach: the TCP \
                 is the point between the pads a grasp aims at, in front of the palm (tcp_m is in \
                 the palm link's frame, metres)",
                self.config_path.display(),
                self.config.tcp_m,
                (self.tcp.z - palm_face) * 1000.0
            )
        })
    }

    /// Re-expresses the palm's shapes, the finger frames and the TCP in the canonical palm frame.
    fn canonicalise(&mut self) {
        let r = Pose::from_rotation(self.to_canonical);
        for (p, _) in self.palm_shapes.iter_mut() {
            *p = r * *p;
        }
        for f in self.fingers.iter_mut() {
            f.frame = r * f.frame;
            for l in f.links.iter_mut() {
                if l.parent == linkage::Parent::Palm {
                    l.frame = r * l.frame;
                }
            }
        }
        self.tcp = self.to_canonical * self.tcp;
    }

    /// The joint value at which finger `i` is fully open.
    pub fn open_q(&self, i: usize) -> f32 {
        self.fingers[i].open_q
    }

    /// The joint value at which finger `i` is fully closed.
    pub fn closed_q(&self, i: usize) -> f32 {
        self.fingers[i].closed_q
    }

    /// The palm's turn about +Z that points its closing axis along `yaw_deg` (turned about +Z
    /// only: a shortest-arc rotation between opposite vectors may flip the hand upside down).
    pub fn palm_rotation(&self, yaw_deg: f32) -> Rotation {
        let axis = self.closing_axis();
        Rotation::from_rotation_z(yaw_deg.to_radians() - axis.y.atan2(axis.x))
    }

    /// The pose of the palm's URDF link (its own frame, not the canonical one) when the TCP is at
    /// `tcp_pose`: where another simulator loading the same description puts its base.
    pub fn palm_link_pose(&self, tcp_pose: Pose) -> Pose {
        tcp_pose * Pose::from_translation(-self.tcp) * Pose::from_rotation(self.to_canonical)
    }

    /// The joint whose child link carries finger `i`'s pad (the finger joint itself for a
    /// one-body finger).
    pub fn pad_joint(&self, i: usize) -> &str {
        let f = &self.fingers[i];
        match linkage::pad_body(f) {
            0 => &f.joint,
            b => &f.links[b - 1].joint,
        }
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

    /// Unit vector in the palm frame from finger 0 towards finger 1's side.
    pub fn closing_axis(&self) -> Vector {
        let d = self.fingers[1].frame.translation - self.fingers[0].frame.translation;
        let a = match self.fingers[0].motion {
            FingerMotion::Prismatic => self.fingers[0].frame.rotation * Vector::X,
            // The canonical frame closes along x (conventions).
            FingerMotion::Revolute => Vector::X,
        };
        let a = if a.dot(d) < 0.0 { -a } else { a };
        a.normalize()
    }

    /// Puts the gripper into `world`, its TCP at `tcp_pose`, fingers open.
    pub fn spawn(&self, world: &mut World, tcp_pose: Pose) -> GripperHandles {
        let palm_pose = tcp_pose * Pose::from_translation(-self.tcp);
        let robot_data = user_data(0, ColliderRole::Robot);
        let palm = world
            .physics
            .insert_body(RigidBodyBuilder::kinematic_position_based().pose(palm_pose));
        // A linkage's bodies overlap at their pins: its hand's bodies do not collide with each
        // other; a hand of one-body fingers keeps rapier's default groups.
        let robot_groups = if self.fingers.iter().any(|f| !f.links.is_empty()) {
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
                    .collision_groups(robot_groups)
                    .user_data(robot_data),
                Some(palm),
            );
        }
        let mut fingers = [palm; 2];
        let mut pads = [palm; 2];
        let mut links = [None; MAX_LINKS];
        let mut n_links = 0;
        let mut joints = Vec::new();

        for (i, f) in self.fingers.iter().enumerate() {
            let q0 = self.open_q(i);
            let pose = palm_pose * f.body_pose(q0);
            let body = match f.motion {
                FingerMotion::Prismatic => RigidBodyBuilder::dynamic().pose(pose).lock_rotations(),
                FingerMotion::Revolute if f.links.is_empty() => {
                    RigidBodyBuilder::dynamic().pose(pose)
                }
                FingerMotion::Revolute => RigidBodyBuilder::dynamic()
                    .pose(pose)
                    .additional_mass_properties(armature()),
            };
            let body = world.physics.insert_body(body);
            self.add_colliders(world, body, &f.shapes, f.mass_kg, robot_groups);
            // A slider's angular axes are held by the body's locked rotations (module doc); a
            // hinge holds all three linear axes and two angular ones.
            let (locked, axis) = match f.motion {
                FingerMotion::Prismatic => {
                    (JointAxesMask::LIN_Y | JointAxesMask::LIN_Z, JointAxis::LinX)
                }
                FingerMotion::Revolute => (
                    JointAxesMask::LIN_AXES | JointAxesMask::ANG_Y | JointAxesMask::ANG_Z,
                    JointAxis::AngX,
                ),
            };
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
            joints.push(world.physics.insert_impulse_joint(palm, body, joint));
            fingers[i] = body;
            pads[i] = body;
            // A linkage: its bodies on their own joints, then the joints closing its loops.
            let poses = linkage::body_poses(f, q0);
            let mut handles = vec![body];
            for (k, l) in f.links.iter().enumerate() {
                let b = world.physics.insert_body(
                    RigidBodyBuilder::dynamic()
                        .pose(palm_pose * poses[k + 1])
                        .additional_mass_properties(armature()),
                );
                self.add_colliders(world, b, &l.shapes, l.mass_kg, robot_groups);
                let parent = match l.parent {
                    linkage::Parent::Palm => palm,
                    linkage::Parent::Finger => body,
                    linkage::Parent::Link(j) => handles[j + 1],
                };
                let (locked, axis) = match l.motion {
                    FingerMotion::Prismatic => (
                        JointAxesMask::LIN_Y | JointAxesMask::LIN_Z | JointAxesMask::ANG_AXES,
                        JointAxis::LinX,
                    ),
                    FingerMotion::Revolute => (
                        JointAxesMask::LIN_AXES | JointAxesMask::ANG_Y | JointAxesMask::ANG_Z,
                        JointAxis::AngX,
                    ),
                };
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
                if n_links < MAX_LINKS {
                    links[n_links] = Some((b, j));
                    n_links += 1;
                }
            }
            pads[i] = handles[linkage::pad_body(f)];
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
        }
        GripperHandles {
            palm,
            fingers,
            joints: [joints[0], joints[1]],
            pads,
            links,
        }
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

    /// Where finger `i`'s pad meets what it closes on, in the palm frame, at `steps` + 1 points of
    /// the stroke from open to closed: the middle of its innermost face along the closing axis.
    pub fn pad_path(&self, i: usize, steps: usize) -> Vec<Vector> {
        let axis = self.closing_axis();
        let f = &self.fingers[i];
        (0..=steps.max(1))
            .map(|k| {
                let q = self.closure_q(k as f32 / steps.max(1) as f32)[i];
                let (body, shapes) = linkage::pad_at(f, q);
                let corners: Vec<Vector> = shapes
                    .iter()
                    .map(|(p, s)| (body * *p, s))
                    .flat_map(|(pose, s)| {
                        let b = s.compute_local_aabb();
                        (0..8).map(move |c| {
                            pose * Vector::new(
                                if c & 1 == 0 { b.mins.x } else { b.maxs.x },
                                if c & 2 == 0 { b.mins.y } else { b.maxs.y },
                                if c & 4 == 0 { b.mins.z } else { b.maxs.z },
                            )
                        })
                    })
                    .collect();
                // Finger 0 lies on the −axis side of the TCP: its inner face is its largest d.
                let side = if i == 0 { 1.0 } else { -1.0 };
                let inner = corners
                    .iter()
                    .map(|c| side * (*c - self.tcp).dot(axis))
                    .fold(f32::MIN, f32::max);
                let face: Vec<&Vector> = corners
                    .iter()
                    .filter(|c| side * (**c - self.tcp).dot(axis) >= inner - 1e-3)
                    .collect();
                face.iter().copied().copied().sum::<Vector>() / face.len().max(1) as f32
            })
            .collect()
    }

    /// How far finger 0's pad moves towards the palm (palm frame +z; negative: away from it)
    /// from open to closed, and the most its pad turns on the way (radians): 0 and 0 for a
    /// parallel jaw, the arc's for a pivoting one, nearly none for a parallel linkage.
    pub fn pad_rise_and_turn(&self) -> (f32, f32) {
        let path = self.pad_path(0, 1);
        let f = &self.fingers[0];
        let open = linkage::pad_at(f, self.open_q(0)).0.rotation;
        let turn = (0..=32)
            .map(|k| {
                let q = self.closure_q(k as f32 / 32.0)[0];
                let r = linkage::pad_at(f, q).0.rotation * open.inverse();
                r.to_axis_angle().1.abs()
            })
            .fold(0.0, f32::max);
        (path[1].z - path[0].z, turn)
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

    /// The full closing travel of one finger.
    pub fn travel_m(&self, i: usize) -> f32 {
        (self.closed_q(i) - self.open_q(i)).abs()
    }

    /// How far the fingertips reach below the palm's underside: the deepest an object can go
    /// between the fingers.
    pub fn reach_m(&self) -> f32 {
        let mut palm_bottom = self
            .palm_shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(p).mins.z)
            .fold(f32::MAX, f32::min);
        // A linkage's knuckles hang below the palm and swing in as it closes: what lies between
        // the pads must stay below the lowest they come anywhere on the stroke.
        for (i, f) in self.fingers.iter().enumerate() {
            if f.links.is_empty() {
                continue;
            }
            let pad = linkage::pad_body(f);
            for k in 0..=16 {
                let q = self.closure_q(k as f32 / 16.0)[i];
                let poses = linkage::body_poses(f, q);
                for (b, (pose, shapes)) in poses.iter().zip(linkage::body_shapes(f)).enumerate() {
                    if b == pad {
                        continue;
                    }
                    for (p, s) in shapes {
                        palm_bottom = palm_bottom.min(s.compute_aabb(&(*pose * *p)).mins.z);
                    }
                }
            }
        }
        let tip = self.tcp.z - self.fingertip_below_tcp_m();
        if palm_bottom.is_finite() {
            (palm_bottom - tip).max(0.0)
        } else {
            f32::MAX
        }
    }

    /// How far the fingertips reach below the TCP (palm frame −z) with the hand open.
    pub fn fingertip_below_tcp_m(&self) -> f32 {
        self.fingertip_below_tcp_at(0.0)
    }

    /// How far the fingertips reach below the TCP with the hand at `closure` (0 open, 1 closed):
    /// a hinge's and a linkage's change as they close, a slider's do not.
    pub fn fingertip_below_tcp_at(&self, closure: f32) -> f32 {
        let q = self.closure_q(closure);
        let mut min_z = f32::MAX;
        for (i, f) in self.fingers.iter().enumerate() {
            let poses = linkage::body_poses(f, q[i]);
            for (body, shapes) in poses.into_iter().zip(linkage::body_shapes(f)) {
                for (p, s) in shapes {
                    min_z = min_z.min(s.compute_aabb(&(body * *p)).mins.z);
                }
            }
        }
        self.tcp.z - min_z
    }
}

/// Every link at or below `link` in the URDF's tree (each once, however malformed the tree).
/// The shapes of one rigid body, link by link: each link's name and range in the body's shapes.
type LinkShapes = Vec<(String, std::ops::Range<usize>)>;

/// How far apart in reach (from a hinge's axis) a jaw's shapes may be and both count as pads.
const PAD_BAND_M: f32 = 0.01;

/// Which of a one-body finger's `shapes` (in its child link's frame, the joint at the origin
/// moving along or about `axis`) grip, and their link. A fingertip link fixed to the jaw
/// (PR2-style hands) holds the pads: of the body's links, the one whose shapes reach farthest
/// from the joint. On a hinged jaw of an arm and a pad, the pads are the shapes reaching within
/// [`PAD_BAND_M`] of the farthest: the arm's hinge end would otherwise be taken for the inner
/// face once the jaws splay.
fn pad_shape_indices(
    shapes: &[(Pose, SharedShape)],
    by_link: &LinkShapes,
    motion: FingerMotion,
    axis: Vector,
) -> (String, Vec<usize>) {
    let reach = |k: usize| {
        let (p, s) = &shapes[k];
        let c = s.compute_aabb(p).center();
        match motion {
            FingerMotion::Revolute => (c - axis * c.dot(axis)).length(),
            FingerMotion::Prismatic => c.length(),
        }
    };
    let mean_reach =
        |r: &std::ops::Range<usize>| r.clone().map(reach).sum::<f32>() / r.len().max(1) as f32;
    let (link, tip) = by_link
        .iter()
        .max_by(|a, b| mean_reach(&a.1).total_cmp(&mean_reach(&b.1)))
        .cloned()
        .unwrap_or_default();
    let ks: Vec<usize> = tip.collect();
    let ks = if motion == FingerMotion::Revolute && by_link.len() == 1 && ks.len() > 1 {
        let far = ks.iter().map(|&k| reach(k)).fold(0.0, f32::max);
        ks.into_iter()
            .filter(|&k| reach(k) >= far - PAD_BAND_M)
            .collect()
    } else {
        ks
    };
    (link, ks)
}

fn links_below<'a>(robot: &'a urdf_rs::Robot, link: &'a str) -> HashSet<&'a str> {
    let mut all = HashSet::new();
    let mut stack = vec![link];
    while let Some(l) = stack.pop() {
        if all.insert(l) {
            stack.extend(
                robot
                    .joints
                    .iter()
                    .filter(|j| j.parent.link == l)
                    .map(|j| j.child.link.as_str()),
            );
        }
    }
    all
}

/// The axes a hand's URDF implies, and the rotation to the canonical palm frame.
struct Axes {
    approach: Vector,
    closing: Vector,
    to_canonical: Rotation,
}

/// The centre of a finger's collision geometry (palm link frame) at joint value `q`.
fn finger_centre(f: &FingerSpec, q: f32) -> Vector {
    let mut sum = Vector::ZERO;
    let mut n = 0;
    for (body, shapes) in linkage::body_poses(f, q)
        .into_iter()
        .zip(linkage::body_shapes(f))
    {
        for (p, s) in shapes {
            let aabb = s.compute_aabb(&(body * *p));
            sum += (aabb.mins + aabb.maxs) / 2.0;
            n += 1;
        }
    }
    sum / n.max(1) as f32
}

fn unit(v: [f32; 3], what: &str, path: &Path) -> Result<Vector, GripperError> {
    let v = Vector::from(v);
    if v.is_finite() && v.length() > 1e-6 {
        Ok(v.normalize())
    } else {
        Err(config_err(
            path,
            format!("`{what}` must be a non-zero vector"),
        ))
    }
}

/// Reads a hand's conventions from its geometry (or the config, where given): which limit of
/// each finger joint is open, the closing axis, the approach axis; sets each finger's open and
/// closed values.
fn conventions(
    config: &GripperConfig,
    path: &Path,
    fingers: [&mut FingerSpec; 2],
    tcp: Vector,
) -> Result<Axes, GripperError> {
    let axis = |f: &FingerSpec| (f.frame.rotation * Vector::X).normalize();
    let (a0, a1) = (axis(fingers[0]), axis(fingers[1]));
    if a0.dot(a1).abs() < 0.99 {
        return Err(config_err(
            path,
            format!(
                "the finger joints {:?} and {:?} move along different lines ({a0:?} and {a1:?}): \
                 the fingers do not face each other",
                fingers[0].joint, fingers[1].joint
            ),
        ));
    }
    let closing = match (config.closing_axis, fingers[0].motion) {
        (Some(v), _) => unit(v, "closing_axis", path)?,
        (None, FingerMotion::Prismatic) => a0,
        // Pivoting jaws close across their hinges' axis, from one jaw towards the other.
        (None, FingerMotion::Revolute) => {
            // Both jaws half way, the partner where its mimic puts it.
            let q0 = (fingers[0].limits[0] + fingers[0].limits[1]) / 2.0;
            let q1 = match fingers[1].mimic {
                Some((k, c)) => k * q0 + c,
                None => (fingers[1].limits[0] + fingers[1].limits[1]) / 2.0,
            };
            let d = finger_centre(fingers[1], q1) - finger_centre(fingers[0], q0);
            unit(
                (d - a0 * d.dot(a0)).into(),
                "the line between the jaws",
                path,
            )?
        }
    };
    // Open is the limit at which the finger is farther from the TCP along the closing line.
    let along = |f: &FingerSpec, q: f32| (finger_centre(f, q) - tcp).dot(closing);
    let mut fingers = fingers;
    for (i, f) in fingers.iter_mut().enumerate() {
        let [lo, hi] = f.limits;
        let (open, closed) = match config.open_q {
            Some(q) if q[i] == lo => (lo, hi),
            Some(q) if q[i] == hi => (hi, lo),
            Some(q) => {
                return Err(config_err(
                    path,
                    format!(
                        "open_q[{i}] = {} is neither limit of {:?} ({lo} or {hi})",
                        q[i], f.joint
                    ),
                ))
            }
            None => {
                let (d_lo, d_hi) = (along(f, lo).abs(), along(f, hi).abs());
                if (d_lo - d_hi).abs() < 1e-5 {
                    return Err(config_err(
                        path,
                        format!(
                            "finger joint {:?}: the finger is as far from the TCP at both limits \
                             ({lo} and {hi}), so which is open cannot be told: its joint does not \
                             move it across the closing line; give open_q",
                            f.joint
                        ),
                    ));
                }
                if d_lo > d_hi {
                    (lo, hi)
                } else {
                    (hi, lo)
                }
            }
        };
        f.open_q = open;
        f.closed_q = closed;
    }
    // A revolute partner opens and closes where its mimic puts it, whatever its own limits.
    if let (FingerMotion::Revolute, Some((k, c))) = (fingers[1].motion, fingers[1].mimic) {
        let [lo, hi] = fingers[1].limits;
        let (open0, closed0) = (fingers[0].open_q, fingers[0].closed_q);
        fingers[1].open_q = (k * open0 + c).clamp(lo, hi);
        fingers[1].closed_q = (k * closed0 + c).clamp(lo, hi);
    }
    // Open fingers on both sides of the TCP: they face each other.
    let s0 = along(fingers[0], fingers[0].open_q);
    let s1 = along(fingers[1], fingers[1].open_q);
    if s0 * s1 >= 0.0 {
        return Err(config_err(
            path,
            format!(
                "the open fingers {:?} and {:?} lie on the same side of the TCP along the closing \
                 axis: they do not face each other (check tcp_m and the joint origins)",
                fingers[0].joint, fingers[1].joint
            ),
        ));
    }
    let approach = match config.approach_axis {
        Some(v) => unit(v, "approach_axis", path)?,
        None => {
            // From the palm link's origin towards the fingers, across the closing line.
            let mid = (finger_centre(fingers[0], fingers[0].open_q)
                + finger_centre(fingers[1], fingers[1].open_q))
                / 2.0;
            let d = mid - closing * mid.dot(closing);
            if d.length() <= 1e-4 || !d.is_finite() {
                return Err(config_err(
                    path,
                    "the fingers lie level with the palm link's origin, so which way they point \
                     cannot be told: give approach_axis",
                ));
            }
            d.normalize()
        }
    };
    if approach.dot(closing).abs() > 0.99 {
        return Err(config_err(
            path,
            "approach_axis and closing_axis are parallel: the approach must cross the closing line",
        ));
    }
    // The canonical frame: closing along +x (the sign nearer the link's own x, else y), approach
    // along -z.
    let mut c = closing;
    if c.x < -1e-6 || (c.x.abs() <= 1e-6 && c.y < 0.0) {
        c = -c;
    }
    let a = (approach - c * approach.dot(c)).normalize();
    let to_canonical = if (c - Vector::X).length() < 1e-6 && (a + Vector::Z).length() < 1e-6 {
        Rotation::IDENTITY
    } else {
        let b = c.cross(a);
        let canonical_to_link = rapier3d::glamx::Mat3::from_cols(c, b, -a);
        Rotation::from_mat3(&canonical_to_link.transpose())
    };
    Ok(Axes {
        approach,
        closing,
        to_canonical,
    })
}
