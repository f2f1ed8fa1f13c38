//! The parallel-jaw gripper: a config (TOML) naming a URDF, its palm link and finger joints;
//! URDF loading below the palm; and the rigid bodies, joints and motors it becomes in a world.
//!
//! Here: the description's types and `load`; `read.rs` reads a hand (URDF + config → fingers,
//! mimics, pads, linkage bodies) and `conventions.rs` its axes and open limits; `build.rs` puts
//! it in a world; `drive.rs` closes it (closure, motor targets, pad forces, measured opening);
//! `reach.rs` says where its parts go over the stroke; `linkage.rs` a linkage finger's bodies
//! and loops; `picture.rs` what `graspsim gripper` prints and draws.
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

use std::path::{Path, PathBuf};

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs;
use serde::{Deserialize, Serialize};

use crate::scene::mesh::MeshCache;
use crate::scene::object::rpy_rotation;
use crate::scene::urdf_object::read_robot;
use crate::scene::SceneError;

mod build;
mod conventions;
mod drive;
pub mod linkage;
mod picture;
mod reach;
mod read;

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

pub(super) const DEFAULT_FORCE_N: f32 = 40.0;
pub(super) const DEFAULT_SPEED_MPS: f32 = 0.1;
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

pub(super) fn config_err(path: &Path, message: impl Into<String>) -> GripperError {
    GripperError::Config {
        path: path.into(),
        message: message.into(),
    }
}

pub(super) fn urdf_pose(o: &urdf_rs::Pose) -> Pose {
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
}
