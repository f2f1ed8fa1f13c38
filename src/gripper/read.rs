//! Reading a hand: a config and its URDF become a description of the gripper (the palm's shapes,
//! each finger's joint, travel, shapes and pads, the mimics that couple them, a linkage's further
//! bodies and the loops a URDF tree cannot state), checked step by step so that a file that
//! cannot make a hand is refused naming what to change. Nothing here touches a world.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs;

use super::conventions::conventions;
use super::{
    config_err, linkage, urdf_pose, FingerMotion, FingerSpec, Gripper, GripperConfig, GripperError,
    DEFAULT_FORCE_N, DEFAULT_SPEED_MPS,
};
use crate::scene::mesh::{MeshCache, MeshCollision};
use crate::scene::urdf_object::geometry_shapes;

/// The shapes of one rigid body, link by link: each link's name and range in the body's shapes.
type LinkShapes = Vec<(String, std::ops::Range<usize>)>;
/// The linkage joints met on the way through a body's links, with their origins in the body's
/// root link's frame: where further bodies hang.
type Boundary<'a> = Vec<(&'a urdf_rs::Joint, Pose)>;
/// One rigid body's shapes, where further bodies hang from it, and its shapes link by link.
type Group<'a> = (Vec<(Pose, SharedShape)>, Boundary<'a>, LinkShapes);

/// A URDF read as a hand: its links and joints by name, the two finger joints, the linkage joints
/// that follow them, and where every message points.
struct HandReader<'a> {
    config: &'a GripperConfig,
    config_path: &'a Path,
    robot: &'a urdf_rs::Robot,
    urdf_path: &'a Path,
    packages: &'a [PathBuf],
    cache: &'a MeshCache,
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    joint_by_name: HashMap<&'a str, &'a urdf_rs::Joint>,
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    /// The two finger joints: as given, or one given and its mimic partner found.
    finger_names: Vec<String>,
    /// A linkage's joints: moving, not a finger's, and driven through their mimics by one: each
    /// the finger it follows and q = k × q_finger + c.
    linkage: HashMap<&'a str, (usize, f32, f32)>,
    mesh_collision: MeshCollision,
    /// What the meshes' files state that could not be used.
    warnings: RefCell<Vec<String>>,
}

impl Gripper {
    /// The hand `robot` describes, as `config` reads it. The steps run in the order their checks
    /// are reported: the palm and the joints the config names, the mimics, the bodies and their
    /// shapes, the motors, the conventions, and last the stroke.
    pub(super) fn from_robot(
        config: GripperConfig,
        config_path: &Path,
        robot: &urdf_rs::Robot,
        urdf_path: &Path,
        packages: &[PathBuf],
        cache: &MeshCache,
    ) -> Result<Gripper, GripperError> {
        let r = HandReader::new(&config, config_path, robot, urdf_path, packages, cache)?;
        let (palm_shapes, palm_boundary, _) = r.collect_group(&config.palm_link)?;
        let (mut fingers, finger_boundaries) = r.fingers()?;
        r.linkage_bodies(&mut fingers, &finger_boundaries, &palm_boundary)?;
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
        let (max_force_n, closing_speed_mps) = r.motor_limits(&fingers)?;
        let [mut f0, mut f1] = fingers;
        let tcp = Vector::from(config.tcp_m);
        let axes = conventions(&config, config_path, [&mut f0, &mut f1], tcp)?;
        let warnings = r.warnings.into_inner();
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
            warnings,
        };
        g.finish()?;
        Ok(g)
    }

    /// The checks and settings that need the whole hand: the pads' friction, the canonical frame,
    /// the TCP's place, the stroke.
    fn finish(&mut self) -> Result<(), GripperError> {
        let config_path = self.config_path.clone();
        if let Some(mu) = self.config.pad_friction {
            if !(mu.is_finite() && mu >= 0.0) {
                return Err(config_err(
                    &config_path,
                    format!("pad_friction must be a number ≥ 0, got {mu}"),
                ));
            }
            self.friction = mu;
        }
        if self.config.solver_iterations == Some(0) {
            return Err(config_err(&config_path, "solver_iterations must be ≥ 1"));
        }
        self.canonicalise();
        let behind = self.tcp_behind_palm();
        self.warnings.extend(behind);
        // Once a file: both fingers load the same mesh.
        let mut seen = HashSet::new();
        self.warnings.retain(|m| seen.insert(m.clone()));
        self.max_opening_m = self.opening_at([self.open_q(0), self.open_q(1)]);
        if self.max_opening_m <= 0.0 || !self.max_opening_m.is_finite() {
            return Err(config_err(
                &config_path,
                "the fingers do not open: zero stroke".to_string(),
            ));
        }
        let closed = self.opening_at([self.closed_q(0), self.closed_q(1)]);
        if closed >= self.max_opening_m || !closed.is_finite() {
            return Err(config_err(
                &config_path,
                format!(
                    "the gap between the fingers does not shrink from open ({:.1} mm) to closed \
                     ({:.1} mm): check open_q and the joint axes",
                    self.max_opening_m * 1000.0,
                    closed * 1000.0
                ),
            ));
        }
        Ok(())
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
}

impl<'a> HandReader<'a> {
    /// The URDF's links and joints by name, checked against what the config names: the palm
    /// link, the finger joints (the partner found by its `<mimic>` where one is named), every
    /// mimic chain, and the linkage joints that follow the fingers.
    fn new(
        config: &'a GripperConfig,
        config_path: &'a Path,
        robot: &'a urdf_rs::Robot,
        urdf_path: &'a Path,
        packages: &'a [PathBuf],
        cache: &'a MeshCache,
    ) -> Result<HandReader<'a>, GripperError> {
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
        let mut r = HandReader {
            config,
            config_path,
            robot,
            urdf_path,
            packages,
            cache,
            links,
            joint_by_name: robot.joints.iter().map(|j| (j.name.as_str(), j)).collect(),
            children: robot.joints.iter().fold(HashMap::new(), |mut m, j| {
                m.entry(j.parent.link.as_str()).or_default().push(j);
                m
            }),
            finger_names: Vec::new(),
            linkage: HashMap::new(),
            mesh_collision: MeshCollision::Hull,
            warnings: RefCell::new(Vec::new()),
        };
        r.check_mimics()?;
        r.finger_names = r.finger_joints()?;
        r.linkage = r.linkage_joints();
        r.mesh_collision = match config.mesh_collision.as_deref() {
            None => MeshCollision::Hull,
            Some(m) => MeshCollision::parse(m).map_err(|e| config_err(config_path, e.0))?,
        };
        Ok(r)
    }

    fn err(&self, message: String) -> GripperError {
        config_err(self.config_path, message)
    }

    fn is_finger(&self, joint: &str) -> bool {
        self.finger_names.iter().any(|f| f == joint)
    }

    /// Every `<mimic>` names a joint of the file, and no chain of them comes back to itself.
    fn check_mimics(&self) -> Result<(), GripperError> {
        for j in &self.robot.joints {
            let mut seen = vec![j.name.as_str()];
            let mut cur = j;
            while let Some(m) = &cur.mimic {
                let Some(next) = self.joint_by_name.get(m.joint.as_str()) else {
                    return Err(self.err(format!(
                        "{}: joint {:?} mimics {:?}, which is not a joint of it",
                        self.urdf_path.display(),
                        cur.name,
                        m.joint
                    )));
                };
                if seen.contains(&next.name.as_str()) {
                    seen.push(next.name.as_str());
                    return Err(self.err(format!(
                        "{}: the mimics go round in a circle ({}): one joint must drive them",
                        self.urdf_path.display(),
                        seen.join(" → ")
                    )));
                }
                seen.push(next.name.as_str());
                cur = next;
            }
        }
        Ok(())
    }

    /// The two finger joints: both named, or one named and its mimic partner found.
    fn finger_joints(&self) -> Result<Vec<String>, GripperError> {
        let mut names: Vec<String> = self.config.finger_joints.clone();
        for n in &names {
            if !self.joint_by_name.contains_key(n.as_str()) {
                return Err(self.err(format!(
                    "finger joint {n:?} is not a joint of {}",
                    self.urdf_path.display()
                )));
            }
        }
        match names.len() {
            2 => {}
            1 => {
                // Of the joints that mimic it, the partner carries the most links below it (a
                // linkage's other knuckle, not an inner knuckle or a fingertip), and is not
                // below the named finger; the first such in the file.
                let robot = self.robot;
                let under_first =
                    links_below(robot, &self.joint_by_name[names[0].as_str()].child.link);
                let mimic = robot
                    .joints
                    .iter()
                    .filter(|j| j.mimic.as_ref().is_some_and(|m| m.joint == names[0]))
                    .filter(|j| !under_first.contains(j.parent.link.as_str()))
                    .rev()
                    .max_by_key(|j| links_below(robot, &j.child.link).len())
                    .ok_or_else(|| {
                        self.err(format!(
                            "one finger joint given ({:?}) but no joint mimics it; name both",
                            names[0]
                        ))
                    })?;
                names.push(mimic.name.clone());
            }
            n => return Err(self.err(format!("finger_joints needs 1 or 2 joints, got {n}"))),
        }
        Ok(names)
    }

    /// The finger a joint follows through its mimics, with q = k × q_finger + c.
    fn follows(&self, name: &str) -> Option<(usize, f32, f32)> {
        let (mut k, mut c) = (1.0f32, 0.0f32);
        let mut cur = *self.joint_by_name.get(name)?;
        loop {
            if let Some(i) = self.finger_names.iter().position(|f| *f == cur.name) {
                return Some((i, k, c));
            }
            let m = cur.mimic.as_ref()?;
            let (mk, mc) = (
                m.multiplier.unwrap_or(1.0) as f32,
                m.offset.unwrap_or(0.0) as f32,
            );
            c += k * mc;
            k *= mk;
            cur = *self.joint_by_name.get(m.joint.as_str())?;
        }
    }

    /// A linkage's joints: moving, not a finger's, and driven through their mimics by one.
    fn linkage_joints(&self) -> HashMap<&'a str, (usize, f32, f32)> {
        self.robot
            .joints
            .iter()
            .filter(|j| j.joint_type != urdf_rs::JointType::Fixed && !self.is_finger(&j.name))
            .filter_map(|j| self.follows(&j.name).map(|f| (j.name.as_str(), f)))
            .collect()
    }

    /// One rigid body's shapes from `root` through fixed joints, and the linkage joints met on
    /// the way (with their origins in `root`'s frame), where further bodies hang.
    fn collect_group(&self, root: &str) -> Result<Group<'a>, GripperError> {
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
            let link = self.links.get(name.as_str()).ok_or_else(|| {
                self.err(format!(
                    "{}: a joint names link {name:?}, which it does not define",
                    self.urdf_path.display()
                ))
            })?;
            let first = shapes.len();
            for c in &link.collision {
                let (parts, mesh) = geometry_shapes(
                    &c.geometry,
                    self.urdf_path,
                    self.packages,
                    self.mesh_collision,
                    self.cache,
                )?;
                if let Some(m) = mesh {
                    self.warnings.borrow_mut().extend(m.warnings);
                }
                let p = pose * urdf_pose(&c.origin);
                shapes.extend(parts.into_iter().map(|s| (p, s)));
            }
            if shapes.len() > first {
                by_link.push((name.clone(), first..shapes.len()));
            }
            for j in self.children.get(name.as_str()).into_iter().flatten() {
                if self.linkage.contains_key(j.name.as_str()) {
                    boundary.push((*j, pose * urdf_pose(&j.origin)));
                    continue;
                }
                if !self.is_finger(&j.name) && self.links.contains_key(j.child.link.as_str()) {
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
    }

    /// Where `link` sits relative to the palm, walking up from it; `None` where the way up
    /// passes a finger joint or does not reach the palm.
    fn pose_in_palm(&self, link: &str) -> Option<Pose> {
        let mut pose = Pose::IDENTITY;
        let mut cur = link;
        while cur != self.config.palm_link {
            let j = self
                .robot
                .joints
                .iter()
                .rev()
                .find(|j| j.child.link == cur)?;
            if self.is_finger(&j.name) {
                return None;
            }
            pose = urdf_pose(&j.origin) * pose;
            cur = j.parent.link.as_str();
        }
        Some(pose)
    }

    /// Both fingers' descriptions, and where each finger's linkage bodies hang from it.
    #[allow(clippy::type_complexity)]
    fn fingers(&self) -> Result<([FingerSpec; 2], Vec<Boundary<'a>>), GripperError> {
        let mut fingers = Vec::new();
        let mut boundaries = Vec::new();
        for name in &self.finger_names {
            let (finger, boundary) = self.finger(name)?;
            fingers.push(finger);
            boundaries.push(boundary);
        }
        let fingers: [FingerSpec; 2] = fingers.try_into().expect("two fingers");
        Ok((fingers, boundaries))
    }

    /// One finger: its joint's motion, frame and travel, its body's shapes and pads, its mass and
    /// its mimic of finger 0.
    fn finger(&self, name: &str) -> Result<(FingerSpec, Boundary<'a>), GripperError> {
        let j = self.joint_by_name[name];
        let motion = match &j.joint_type {
            urdf_rs::JointType::Prismatic => FingerMotion::Prismatic,
            urdf_rs::JointType::Revolute => FingerMotion::Revolute,
            other => {
                return Err(self.err(format!(
                    "finger joint {name:?} must be prismatic or revolute, it is {other:?}"
                )))
            }
        };
        let parent_pose = self.pose_in_palm(&j.parent.link).ok_or_else(|| {
            self.err(format!(
                "finger joint {name:?} is not below palm link {:?}",
                self.config.palm_link
            ))
        })?;
        let axis = joint_axis(j);
        if axis.length() <= 1e-6 || !axis.is_finite() {
            return Err(self.err(format!("finger joint {name:?} has a zero axis")));
        }
        let origin = parent_pose * urdf_pose(&j.origin);
        // The joint frame: at the joint origin, local +x along the axis.
        let frame = Pose::from_parts(
            origin.translation,
            origin.rotation * Rotation::from_rotation_arc(Vector::X, axis.normalize()),
        );
        let (lo, hi) = (j.limit.lower as f32, j.limit.upper as f32);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(self.err(format!(
                "finger joint {name:?} has no travel (limits {lo}..{hi}): zero stroke"
            )));
        }
        let (mut shapes, boundary, by_link) = self.collect_group(&j.child.link)?;
        let (pad_link, pads) = pad_shape_indices(&shapes, &by_link, motion, axis.normalize());
        // Shapes are in the child link's frame; the finger body sits at the joint origin.
        if shapes.is_empty() {
            return Err(self.err(format!(
                "finger link {:?} has no collision geometry",
                j.child.link
            )));
        }
        let rot_back = frame.rotation.inverse() * origin.rotation;
        for (p, _) in shapes.iter_mut() {
            *p = Pose::from_rotation(rot_back) * *p;
        }
        let pad_shapes = pads.iter().map(|&k| shapes[k].clone()).collect();
        let mass = self.links[j.child.link.as_str()].inertial.mass.value as f32;
        let mimic = match &j.mimic {
            Some(m) if m.joint == self.finger_names[0] => {
                let (k, c) = (
                    m.multiplier.unwrap_or(1.0) as f32,
                    m.offset.unwrap_or(0.0) as f32,
                );
                if !(k.is_finite() && c.is_finite() && k != 0.0) {
                    return Err(self.err(format!(
                        "{}: joint {name:?} mimics {:?} with multiplier {k} and offset {c}: a finite, non-zero multiplier is needed",
                        self.urdf_path.display(),
                        m.joint
                    )));
                }
                Some((k, c))
            }
            _ => None,
        };
        let finger = FingerSpec {
            joint: name.to_string(),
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
        };
        Ok((finger, boundary))
    }

    /// The linkages' bodies, parents before children: those hanging from a finger's body, and
    /// those hanging from the palm (an inner knuckle), each given to the nearer finger.
    fn linkage_bodies(
        &self,
        fingers: &mut [FingerSpec; 2],
        finger_boundaries: &[Boundary<'a>],
        palm_boundary: &Boundary<'a>,
    ) -> Result<(), GripperError> {
        let mut work: VecDeque<(usize, linkage::Parent, &urdf_rs::Joint, Pose)> = VecDeque::new();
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
        for (j, pose) in palm_boundary {
            let d = |i: usize| (fingers[i].frame.translation - pose.translation).length();
            let i = if d(1) < d(0) { 1 } else { 0 };
            work.push_back((i, linkage::Parent::Palm, *j, *pose));
        }
        while let Some((i, parent, j, origin)) = work.pop_front() {
            let (link, boundary) = self.linkage_body(fingers, i, parent, j, origin)?;
            let index = fingers[i].links.len();
            let rot_back = link.1;
            fingers[i].links.push(link.0);
            for (cj, pose) in boundary {
                work.push_back((i, linkage::Parent::Link(index), cj, rot_back * pose));
            }
        }
        Ok(())
    }

    /// One linkage body of finger `i` on joint `j` (its origin in its parent's frame): its
    /// description, the turn from its link's frame to its body's, and what hangs from it.
    #[allow(clippy::type_complexity)]
    fn linkage_body(
        &self,
        fingers: &[FingerSpec; 2],
        i: usize,
        parent: linkage::Parent,
        j: &'a urdf_rs::Joint,
        origin: Pose,
    ) -> Result<((linkage::LinkSpec, Pose), Boundary<'a>), GripperError> {
        let err = |m: String| {
            self.err(format!(
                "{}: joint {:?}: {m}",
                self.urdf_path.display(),
                j.name
            ))
        };
        let axis = joint_axis(j);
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
        let (mut shapes, boundary, _) = self.collect_group(&j.child.link)?;
        let rot_back = Pose::from_rotation(frame.rotation.inverse() * origin.rotation);
        for (p, _) in shapes.iter_mut() {
            *p = rot_back * *p;
        }
        let (r, k, c) = self.linkage[j.name.as_str()];
        let (multiplier, offset) = match (r, i, fingers[1].mimic) {
            (r, i, _) if r == i => (k, c),
            (0, 1, Some((k1, c1))) => (k / k1, c - k * c1 / k1),
            (1, 0, Some((k1, c1))) => (k * k1, k * c1 + c),
            _ => {
                return Err(err(format!(
                    "it follows finger joint {:?} but hangs on the other finger, whose joint \
                     does not mimic it",
                    self.finger_names[r]
                )))
            }
        };
        let mass = self.links[j.child.link.as_str()].inertial.mass.value as f32;
        let link = linkage::LinkSpec {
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
        };
        Ok(((link, rot_back), boundary))
    }

    /// The motors' force limit and closing speed (the config's, else the driven joint's URDF
    /// `effort` and `velocity`, else defaults), after checking that both fingers move alike and
    /// that a revolute hand states its torque.
    fn motor_limits(&self, fingers: &[FingerSpec; 2]) -> Result<(f32, f32), GripperError> {
        let joint0 = self.joint_by_name[self.finger_names[0].as_str()];
        let (effort, velocity) = (joint0.limit.effort as f32, joint0.limit.velocity as f32);
        let from_urdf = |v: f32, default: f32| if v.is_finite() && v > 0.0 { v } else { default };
        let max_force_n = self
            .config
            .max_force_n
            .unwrap_or_else(|| from_urdf(effort, DEFAULT_FORCE_N));
        let closing_speed_mps = self
            .config
            .closing_speed_mps
            .unwrap_or_else(|| from_urdf(velocity, DEFAULT_SPEED_MPS));
        let [f0, f1] = fingers;
        if f0.motion != f1.motion {
            return Err(self.err(format!(
                "finger joints {:?} and {:?} move differently ({:?} and {:?}): both must \
                 slide or both turn",
                f0.joint, f1.joint, f0.motion, f1.motion
            )));
        }
        if f0.motion == FingerMotion::Revolute
            && !(effort.is_finite() && effort > 0.0)
            && self.config.max_force_n.is_none()
        {
            return Err(self.err(format!(
                "finger joint {:?} has effort {effort} in {}: a revolute finger's motor \
                 limit is its effort (N·m); give one above 0, or max_force_n",
                f0.joint,
                self.urdf_path.display()
            )));
        }
        Ok((max_force_n, closing_speed_mps))
    }
}

fn joint_axis(j: &urdf_rs::Joint) -> Vector {
    Vector::new(
        j.axis.xyz.0[0] as f32,
        j.axis.xyz.0[1] as f32,
        j.axis.xyz.0[2] as f32,
    )
}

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

/// Every link at or below `link` in the URDF's tree (each once, however malformed the tree).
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
