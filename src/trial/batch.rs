//! Batch trials: many world-frame grasps on single objects, one JSON line in per object and one
//! out per grasp. This is how a grasp data set with per-grasp outcomes (ACRONYM-style) is checked,
//! and how the same grasps are run side by side in another simulator (`tools/crosscheck/`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use rapier3d::math::{Pose, Vector};
use serde::{Deserialize, Serialize};

use super::uncertainty::{grasp_seed, preset, Robustness, Sampling, ROBUST_THRESHOLD};
use super::{GraspPose, Outcome};
use crate::gripper::Gripper;
use crate::physics::World;
use crate::physics::{ObjectPose, SettleReport};
use crate::scene::family;
use crate::scene::object::ObjectDef;
use crate::scene::spec::{ObjectSpec, SuiteSpec};
use crate::scene::suite::{Scene, Suite};
use crate::scene::{MeshCache, SceneError};

#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("{}:{line}: {message}", path.display())]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(transparent)]
    Scene(#[from] SceneError),
}

/// How the object reaches the pose it is grasped in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleMode {
    /// Placed at `pose` (a resting pose another simulator computed) and settled from there.
    #[default]
    InPlace,
    /// Released just above the table at `pose`'s position and orientation, settled.
    Drop,
}

/// One world grasp of a batch line: top-down (`x_m`, `y_m`, `yaw_deg`), or from any direction
/// (`pose_4x4`, or `position_m` with `quaternion`, in a `convention`'s terms).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BatchGrasp {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f32>,
    pub opening_m: f32,
    /// The fingertips' lowest point at the grasp, with the hand opened for it (default: the
    /// trial's height rule). Top-down grasps only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingertip_z_m: Option<f32>,
    /// The hand's frame in the world as a 4 × 4 homogeneous transform, row by row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_4x4: Option<[[f32; 4]; 4]>,
    /// Or its position and unit quaternion (x, y, z, w).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f32; 4]>,
    /// Whose frame the pose is (`graspsim gripper` and docs/grasp-frames.md list them; default
    /// graspsim's own: at the TCP, x closing, −z approaching).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub convention: Option<String>,
    /// A free label carried to the output (e.g. `centred`, `rotated-45`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
}

impl BatchGrasp {
    /// No grasp yet: every field empty, the opening 0 (for `..BatchGrasp::empty()`).
    fn empty() -> BatchGrasp {
        BatchGrasp {
            x_m: None,
            y_m: None,
            yaw_deg: None,
            opening_m: 0.0,
            fingertip_z_m: None,
            pose_4x4: None,
            position_m: None,
            quaternion: None,
            convention: None,
            kind: None,
        }
    }

    /// The world grasp it states, or what is wrong with it.
    pub fn pose(&self) -> Result<GraspPose, String> {
        use crate::grasp::convention::{pose_from_matrix, pose_from_quaternion, Convention};
        let frame = match (&self.pose_4x4, &self.position_m, &self.quaternion) {
            (None, None, None) => None,
            (Some(m), None, None) => Some(pose_from_matrix(m)?),
            (None, Some(p), Some(q)) => Some(pose_from_quaternion(*p, *q)?),
            _ => {
                return Err("give the grasp's frame as pose_4x4, or as position_m with \
                            quaternion, not both"
                    .into())
            }
        };
        let pose = match frame {
            Some(frame) => {
                if self.x_m.is_some() || self.y_m.is_some() || self.yaw_deg.is_some() {
                    return Err(
                        "a grasp with a frame takes no x_m, y_m or yaw_deg (they are \
                                the frame's)"
                            .into(),
                    );
                }
                let convention =
                    Convention::parse(self.convention.as_deref().unwrap_or("graspsim"))?;
                GraspPose {
                    fingertip_z_m: self.fingertip_z_m,
                    ..convention.grasp(&frame, self.opening_m)
                }
            }
            None => {
                if self.convention.is_some() {
                    return Err("convention names whose frame a pose is: give pose_4x4 or \
                                position_m with quaternion"
                        .into());
                }
                let (Some(x_m), Some(y_m), Some(yaw_deg)) = (self.x_m, self.y_m, self.yaw_deg)
                else {
                    return Err(
                        "give x_m, y_m and yaw_deg (a top-down grasp), or the hand's \
                                frame (pose_4x4, or position_m with quaternion)"
                            .into(),
                    );
                };
                GraspPose {
                    x_m,
                    y_m,
                    yaw_deg,
                    opening_m: self.opening_m,
                    fingertip_z_m: self.fingertip_z_m,
                    frame: None,
                }
            }
        };
        match pose.problem() {
            Some(why) => Err(why),
            None if pose.fingertip_z_m.is_some_and(|z| !z.is_finite()) => {
                Err("fingertip_z_m must be a finite number".into())
            }
            None => Ok(pose),
        }
    }
}

/// One input line: an object, its pose, the grasps to try on it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchLine {
    pub id: String,
    /// Any suite object (`box`, …, `mesh`, `urdf`); paths relative to the input file.
    #[serde(default)]
    pub object: Option<ObjectSpec>,
    /// Or a procedural family's object from its seed.
    #[serde(default)]
    pub family: Option<String>,
    #[serde(default)]
    pub seed: Option<u64>,
    /// The object's frame in the world; without it, resting on the table at the origin.
    #[serde(default)]
    pub pose: Option<ObjectPose>,
    #[serde(default)]
    pub settle: SettleMode,
    /// Overrides of the object's mass and friction (a data set's per-object values).
    #[serde(default)]
    pub mass_kg: Option<f32>,
    #[serde(default)]
    pub friction: Option<f32>,
    /// The centre of mass moved from where the shape puts it (the object's frame, metres).
    #[serde(default)]
    pub com_offset_m: Option<[f32; 3]>,
    #[serde(default)]
    pub grasps: Vec<BatchGrasp>,
    /// Each grasp also tried this many times under uncertainty (sample 0 the nominal trial;
    /// default: the command line's `--samples`, else 1).
    #[serde(default)]
    pub samples: Option<usize>,
    /// The uncertainty preset the samples draw from (default: the command line's, else
    /// `typical`).
    #[serde(default)]
    pub uncertainty: Option<String>,
    /// Further grasps from a NumPy file, tried after `grasps`.
    #[serde(default)]
    pub grasp_file: Option<GraspFile>,
}

/// A grasp set as a NumPy file: an (N, 4, 4) array of hand poses (GraspGen's and
/// Contact-GraspNet's output, ACRONYM's grasps) in a `convention`'s terms, tried at `opening_m`;
/// or graspnetAPI's (N, 17) grasp array (score, width, height, depth, rotation row by row,
/// translation, object id), each tried at its width in graspnet's convention.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GraspFile {
    /// The `.npy` file, relative to the input file (float32 or float64, C order).
    pub path: PathBuf,
    /// Whose frame an (N, 4, 4) array's poses are (required for one).
    #[serde(default)]
    pub convention: Option<String>,
    /// The opening an (N, 4, 4) array's grasps are tried at (required for one).
    #[serde(default)]
    pub opening_m: Option<f32>,
    /// `object`: the poses are in the object's frame (grasps on its mesh, as the datasets give
    /// them), moved by the line's `pose`; `world` (the default): in the world.
    #[serde(default)]
    pub frame: GraspFileFrame,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspFileFrame {
    #[default]
    World,
    Object,
}

impl GraspFile {
    /// Its grasps as batch grasps (each a 4 × 4 in the world), `dir` the input file's folder.
    pub fn grasps(
        &self,
        dir: &Path,
        object: Option<&ObjectPose>,
    ) -> Result<Vec<BatchGrasp>, String> {
        let path = dir.join(&self.path);
        let (shape, values) = read_npy(&path)?;
        let name = path.display();
        let to_world = match (self.frame, object) {
            (GraspFileFrame::World, _) => Pose::IDENTITY,
            (GraspFileFrame::Object, Some(p)) => p.to_pose(),
            (GraspFileFrame::Object, None) => {
                return Err(format!(
                    "{name}: grasps in the object's frame need the line's `pose` (the object's \
                     frame in the world)"
                ))
            }
        };
        let matrix = |m: [[f32; 4]; 4]| -> Result<[[f32; 4]; 4], String> {
            let pose = crate::grasp::convention::pose_from_matrix(&m)?;
            let w = to_world * pose;
            let r = rapier3d::glamx::Mat3::from_quat(w.rotation);
            Ok(std::array::from_fn(|i| {
                if i == 3 {
                    [0.0, 0.0, 0.0, 1.0]
                } else {
                    let row = r.row(i);
                    [row.x, row.y, row.z, w.translation[i]]
                }
            }))
        };
        let mut out = Vec::new();
        match shape.as_slice() {
            [_, 4, 4] => {
                let (Some(convention), Some(opening_m)) = (&self.convention, self.opening_m) else {
                    return Err(format!(
                        "{name}: an (N, 4, 4) array of poses needs `convention` (whose frame they \
                         are) and `opening_m`"
                    ));
                };
                for (k, m) in values.chunks_exact(16).enumerate() {
                    let m: [[f32; 4]; 4] =
                        std::array::from_fn(|r| std::array::from_fn(|c| m[4 * r + c]));
                    out.push(BatchGrasp {
                        pose_4x4: Some(matrix(m).map_err(|e| format!("{name}: pose {k}: {e}"))?),
                        convention: Some(convention.clone()),
                        opening_m,
                        kind: Some(format!("file:{k}")),
                        ..BatchGrasp::empty()
                    });
                }
            }
            [_, 17] => {
                if self.convention.as_deref().is_some_and(|c| c != "graspnet") {
                    return Err(format!(
                        "{name}: an (N, 17) array is graspnetAPI's, in its own convention"
                    ));
                }
                for (k, g) in values.chunks_exact(17).enumerate() {
                    // score, width, height, depth, R (row by row), t, object id.
                    let m: [[f32; 4]; 4] = std::array::from_fn(|r| {
                        if r == 3 {
                            [0.0, 0.0, 0.0, 1.0]
                        } else {
                            [g[4 + 3 * r], g[5 + 3 * r], g[6 + 3 * r], g[13 + r]]
                        }
                    });
                    out.push(BatchGrasp {
                        pose_4x4: Some(matrix(m).map_err(|e| format!("{name}: grasp {k}: {e}"))?),
                        convention: Some("graspnet".into()),
                        opening_m: self.opening_m.unwrap_or(g[1]),
                        kind: Some(format!("file:{k}")),
                        ..BatchGrasp::empty()
                    });
                }
            }
            other => {
                return Err(format!(
                    "{name}: an array of shape {other:?}: a grasp file is (N, 4, 4) poses or \
                     graspnetAPI's (N, 17) grasps"
                ))
            }
        }
        Ok(out)
    }
}

/// A `.npy` file's shape and values as f32 (float32 or float64, C order).
fn read_npy(path: &Path) -> Result<(Vec<u64>, Vec<f32>), String> {
    let name = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let npy =
        npyz::NpyFile::new(&bytes[..]).map_err(|e| format!("{name}: not a .npy file ({e})"))?;
    if npy.order() != npyz::Order::C {
        return Err(format!(
            "{name}: a Fortran-order array; save it in C order (numpy's default)"
        ));
    }
    let shape = npy.shape().to_vec();
    let size = match npy.dtype() {
        npyz::DType::Plain(t) if t.type_char() == npyz::TypeChar::Float => t.size_field(),
        other => {
            return Err(format!(
                "{name}: dtype {} is not float32 or float64",
                other.descr()
            ))
        }
    };
    let values: Vec<f32> = match size {
        4 => npy.into_vec::<f32>(),
        8 => npy
            .into_vec::<f64>()
            .map(|v| v.into_iter().map(|x| x as f32).collect()),
        _ => {
            return Err(format!(
                "{name}: a float of {size} bytes: give float32 or float64"
            ))
        }
    }
    .map_err(|e| format!("{name}: {e}"))?;
    Ok((shape, values))
}

/// How settling went for a line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SettleResult {
    pub report: SettleReport,
    /// How far settling moved the object from the given pose (in place only).
    pub moved_mm: f32,
    pub turned_deg: f32,
    pub pose: ObjectPose,
}

/// One output line: a grasp and what happened.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BatchResult {
    pub id: String,
    pub grasp_index: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// The grasp as run, with the fingertip height the trial used.
    pub grasp: BatchGrasp,
    pub success: bool,
    pub outcome: Outcome,
    pub settle: SettleResult,
    /// Under uncertainty: its samples counted (p_success, its interval, failures by reason).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<Robustness>,
    /// Where the hand was put and how it was driven, in its URDF's terms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand: Option<HandPlacement>,
    /// What was run differs from what was given, and why (an opening past the stroke).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A trial's hand in the terms of its URDF, so that another simulator loading the same
/// description runs the same grasp: its base where graspsim put the palm link, its driven joints
/// opened and closed to the same values at the same speed (the cross-check's linkage hands).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HandPlacement {
    /// The palm link's frame in the world with the TCP at the grasp (the pre-grasp is the same
    /// moved back along the approach by the trial's pre-grasp height: straight up for a top-down
    /// grasp).
    pub palm_link_pose: ObjectPose,
    /// Each finger's driven joint, as the URDF names it.
    pub finger_joints: [String; 2],
    /// Their values when opened for this grasp, and when fully closed.
    pub open_q: [f32; 2],
    pub closed_q: [f32; 2],
    /// The joint whose child link carries each finger's pad.
    pub pad_joints: [String; 2],
    /// How fast the fingers' targets close (m/s for a slider, rad/s for a hinge).
    pub closing_speed: f32,
    /// The motor limit (N or N·m).
    pub max_force: f32,
}

impl HandPlacement {
    fn of(gripper: &Gripper, grasp: &GraspPose, tcp_z_m: f32) -> HandPlacement {
        let tcp = Pose::from_parts(
            Vector::new(grasp.x_m, grasp.y_m, tcp_z_m),
            super::hand_rotation(gripper, grasp),
        );
        HandPlacement {
            palm_link_pose: ObjectPose::from_pose(&gripper.palm_link_pose(tcp)),
            finger_joints: std::array::from_fn(|i| gripper.fingers[i].joint.clone()),
            open_q: gripper.closure_q(gripper.closure_for(grasp.opening_m)),
            closed_q: std::array::from_fn(|i| gripper.closed_q(i)),
            pad_joints: std::array::from_fn(|i| gripper.pad_joint(i).to_string()),
            closing_speed: gripper.closing_speed_mps,
            max_force: gripper.max_force_n,
        }
    }
}

/// A parsed batch file: its lines, and the folder their paths resolve against.
pub struct Batch {
    pub path: PathBuf,
    pub lines: Vec<BatchLine>,
    /// What a line that does not say samples under (the command line's `--samples`).
    pub sampling: Option<Sampling>,
}

impl Batch {
    pub fn load(path: &Path) -> Result<Batch, BatchError> {
        let text = std::fs::read_to_string(path).map_err(|e| BatchError::Line {
            path: path.into(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Batch::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Batch, BatchError> {
        let mut lines = Vec::new();
        let err = |line: usize, message: String| BatchError::Line {
            path: path.into(),
            line,
            message,
        };
        for (i, l) in text.lines().enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            let mut b: BatchLine =
                serde_json::from_str(l).map_err(|e| err(i + 1, e.to_string()))?;
            if b.object.is_some() == b.family.is_some() {
                return Err(err(
                    i + 1,
                    "give either `object` or `family` (with `seed`)".into(),
                ));
            }
            for (k, g) in b.grasps.iter().enumerate() {
                if let Err(why) = g.pose() {
                    return Err(err(i + 1, format!("grasp {k}: {why}")));
                }
            }
            if let Some(p) = &b.pose {
                if p.position_m
                    .iter()
                    .chain(&p.orientation)
                    .any(|v| !v.is_finite())
                    || p.orientation.iter().map(|v| v * v).sum::<f32>() < 1e-6
                {
                    return Err(err(
                        i + 1,
                        "`pose` needs finite numbers and a unit quaternion".into(),
                    ));
                }
            }
            if let Some(u) = &b.uncertainty {
                preset(u).map_err(|e| err(i + 1, e))?;
            }
            if b.samples == Some(0) {
                return Err(err(i + 1, "`samples` must be at least 1".into()));
            }
            if let Some(f) = b.grasp_file.take() {
                let dir = path.parent().unwrap_or(Path::new("."));
                let from_file = f.grasps(dir, b.pose.as_ref()).map_err(|e| err(i + 1, e))?;
                let first = b.grasps.len();
                for (k, g) in from_file.iter().enumerate() {
                    if let Err(why) = g.pose() {
                        return Err(err(i + 1, format!("grasp {}: {why}", first + k)));
                    }
                }
                b.grasps.extend(from_file);
                b.grasp_file = Some(f);
            }
            lines.push(b);
        }
        Ok(Batch {
            path: path.into(),
            lines,
            sampling: None,
        })
    }

    /// What line `line` samples under: its own `samples` and `uncertainty` over the batch's.
    pub fn sampling_for(&self, line: usize) -> Option<Sampling> {
        let b = &self.lines[line];
        let base = self.sampling.clone();
        let samples = b.samples.or(base.as_ref().map(|s| s.samples)).unwrap_or(1);
        let uncertainty = match (&b.uncertainty, &base) {
            (Some(name), _) => preset(name).ok()?,
            (None, Some(s)) => s.uncertainty,
            (None, None) => preset("typical").ok()?,
        };
        let threshold = base.map_or(ROBUST_THRESHOLD, |s| s.robust_threshold);
        (samples > 1).then(|| Sampling::new(uncertainty, samples, threshold))
    }

    /// A one-object suite for `line` with `settings`' table, physics and protocol.
    pub fn suite_for(&self, line: usize, settings: &SuiteSpec) -> Result<Suite, BatchError> {
        let b = &self.lines[line];
        let err = |message: String| BatchError::Line {
            path: self.path.clone(),
            line: line + 1,
            message,
        };
        let (mut spec, fam) = match (&b.object, &b.family) {
            (Some(o), _) => (o.clone(), None),
            (None, Some(f)) => {
                let mut objs = family::generate(f, 1, b.seed.unwrap_or(0))
                    .ok_or_else(|| err(format!("unknown family {f:?}")))?;
                (objs.remove(0), Some(f.clone()))
            }
            (None, None) => return Err(err("give either `object` or `family`".into())),
        };
        if let Some(m) = b.mass_kg {
            spec.mass_kg = Some(m);
            spec.density_kgpm3 = None;
        }
        if let Some(f) = b.friction {
            spec.friction = Some(f);
        }
        if let Some(c) = b.com_offset_m {
            spec.com_offset_m = Some(c);
        }
        let dir = self
            .path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let def = ObjectDef::from_spec(&spec, &dir, &b.id, fam.as_deref(), settings.inertia)
            .map_err(|e| err(e.0))?;
        let mut suite_spec = settings.clone();
        suite_spec.name = format!("trials:{}", b.id);
        Ok(Suite {
            path: self.path.clone(),
            dir,
            spec: suite_spec,
            scenes: vec![Scene {
                index: line,
                name: b.id.clone(),
                specs: vec![spec],
                objects: vec![def],
                clutter: None,
            }],
            hash: String::new(),
            shard: None,
            unsharded_files: None,
        })
    }
}

/// Builds and settles line `line`'s object as the line asks.
pub fn settle_line(
    batch: &Batch,
    line: usize,
    settings: &SuiteSpec,
    cache: &MeshCache,
) -> Result<(World, SettleResult), BatchError> {
    let suite = batch.suite_for(line, settings)?;
    let b = &batch.lines[line];
    let mut world = World::build(&suite, &suite.scenes[0], cache)?;
    let given = b.pose.map(|p| p.to_pose());
    if let Some(p) = given {
        let placed = match b.settle {
            SettleMode::InPlace => p,
            SettleMode::Drop => {
                // The given orientation, lowered onto the table (plus the drop height).
                let at = world.object_pose(0);
                let mut q = Pose::from_parts(at.translation, p.rotation);
                let lowest = lowest_point(&world, &q);
                q.translation.x = p.translation.x;
                q.translation.y = p.translation.y;
                q.translation.z += suite.spec.physics.drop_height_m - lowest;
                q
            }
        };
        world.set_object_poses(&[ObjectPose::from_pose(&placed)]);
    }
    let start = world.object_pose(0);
    let report = world.settle(&suite.spec.physics);
    let end = world.object_pose(0);
    let (moved_mm, turned_deg) = match (b.settle, given) {
        (SettleMode::InPlace, Some(_)) => (
            (end.translation - start.translation).length() * 1000.0,
            end.rotation.angle_between(start.rotation).to_degrees(),
        ),
        _ => (0.0, 0.0),
    };
    Ok((
        world,
        SettleResult {
            report,
            moved_mm,
            turned_deg,
            pose: ObjectPose::from_pose(&end),
        },
    ))
}

/// The lowest z of the object's colliders with the body at `pose`.
fn lowest_point(world: &World, pose: &Pose) -> f32 {
    let body = &world.physics.bodies[world.objects[0].body];
    body.colliders()
        .iter()
        .filter_map(|&c| world.physics.colliders.get(c))
        .filter(|c| !c.is_sensor())
        .map(|c| {
            let local = c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
            c.shape().compute_aabb(&(*pose * local)).mins.z
        })
        .fold(f32::MAX, f32::min)
}

/// Runs every grasp of line `line`, each on a copy of the settled world.
pub fn run_line(
    batch: &Batch,
    line: usize,
    settings: &SuiteSpec,
    gripper: &Gripper,
    cache: &MeshCache,
) -> Result<Vec<BatchResult>, BatchError> {
    let b = &batch.lines[line];
    // Every grasp checked against the table and the hand before any runs: an opening past the
    // stroke is run at the hand's widest and says so.
    let mut grasps = Vec::with_capacity(b.grasps.len());
    for (k, g) in b.grasps.iter().enumerate() {
        let line_err = |m: String| BatchError::Line {
            path: batch.path.clone(),
            line: line + 1,
            message: format!("grasp {k}: {m}"),
        };
        let mut pose = g.pose().map_err(line_err)?;
        let note = super::check_grasp(&pose, &settings.table, gripper).map_err(line_err)?;
        let mut g = g.clone();
        if note.is_some() {
            g.opening_m = gripper.max_opening_m;
            pose.opening_m = gripper.max_opening_m;
        }
        grasps.push((g, pose, note));
    }
    let (settled, settle) = settle_line(batch, line, settings, cache)?;
    let sampling = batch.sampling_for(line);
    Ok(grasps
        .into_iter()
        .enumerate()
        .map(|(k, (g, pose, note))| {
            // Timed from the copy of the settled world, as the cross-check times PyBullet from
            // restoring its saved state.
            let started = Instant::now();
            let mut w = settled.clone();
            let mut outcome = super::run(&mut w, gripper, &pose, &settings.trial);
            outcome.wall_ms = started.elapsed().as_secs_f32() * 1000.0;
            outcome.final_poses.clear();
            let robustness = sampling.as_ref().map(|sa| {
                let held = settle.report.at_rest && outcome.success && !outcome.reason.is_fault();
                crate::trial::uncertainty::run_samples(
                    &settled,
                    settle.report.at_rest,
                    gripper,
                    &pose,
                    settings,
                    sa,
                    grasp_seed(settings.seed, line, k),
                    (held, &outcome),
                )
                .summary()
            });
            let mut grasp = g.clone();
            if pose.frame.is_none() {
                let tip_below_tcp =
                    gripper.fingertip_below_tcp_at(gripper.closure_for(g.opening_m));
                grasp.fingertip_z_m = Some(outcome.grasp_height_m - tip_below_tcp);
            }
            let hand = HandPlacement::of(gripper, &pose, outcome.grasp_height_m);
            BatchResult {
                id: b.id.clone(),
                grasp_index: k,
                kind: g.kind.clone(),
                grasp,
                success: outcome.success,
                outcome,
                settle: settle.clone(),
                robustness,
                hand: Some(hand),
                note,
            }
        })
        .collect())
}

/// An object's collision geometry in its body frame, for another simulator to build the same
/// object: convex parts as points, balls and capsules as such.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObjectGeometryExport {
    pub id: String,
    pub mass_kg: f32,
    pub friction: f32,
    /// Centre of mass in the body frame.
    pub center_of_mass_m: [f32; 3],
    /// Principal moments of inertia and the rotation (x, y, z, w) of their frame in the body frame.
    pub principal_inertia_kgm2: [f32; 3],
    pub inertia_frame: [f32; 4],
    /// The body frame's pose as built (before settling), for a simulator that settles it itself.
    pub initial_pose: ObjectPose,
    pub parts: Vec<PartExport>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PartExport {
    /// A convex polyhedron: its vertices, in the body frame.
    Hull {
        points_m: Vec<[f32; 3]>,
    },
    Ball {
        center_m: [f32; 3],
        radius_m: f32,
    },
    /// A capsule between two points.
    Capsule {
        a_m: [f32; 3],
        b_m: [f32; 3],
        radius_m: f32,
    },
}

/// The geometry of the (only) object in `world`.
pub fn export_geometry(id: &str, world: &World) -> ObjectGeometryExport {
    use rapier3d::prelude::*;
    let body = &world.physics.bodies[world.objects[0].body];
    let mut parts = Vec::new();
    let mut friction = 0.0;
    let push = |pose: Pose, s: &dyn Shape, parts: &mut Vec<PartExport>| {
        if let Some(b) = s.as_ball() {
            parts.push(PartExport::Ball {
                center_m: pose.translation.to_array(),
                radius_m: b.radius,
            });
        } else if let Some(c) = s.as_capsule() {
            parts.push(PartExport::Capsule {
                a_m: pose.transform_point(c.segment.a).to_array(),
                b_m: pose.transform_point(c.segment.b).to_array(),
                radius_m: c.radius,
            });
        } else if let Some(c) = s.as_cuboid() {
            let (v, _) = c.to_trimesh();
            parts.push(PartExport::Hull {
                points_m: v
                    .iter()
                    .map(|p| pose.transform_point(*p).to_array())
                    .collect(),
            });
        } else if let Some(c) = s.as_convex_polyhedron() {
            parts.push(PartExport::Hull {
                points_m: c
                    .points()
                    .iter()
                    .map(|p| pose.transform_point(*p).to_array())
                    .collect(),
            });
        }
    };
    for &ch in body.colliders() {
        let Some(c) = world.physics.colliders.get(ch) else {
            continue;
        };
        if c.is_sensor() {
            continue;
        }
        friction = c.friction();
        let local = c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
        if let Some(comp) = c.shape().as_compound() {
            for (p, s) in comp.shapes() {
                push(local * *p, s.as_ref(), &mut parts);
            }
        } else {
            push(local, c.shape(), &mut parts);
        }
    }
    let mp = body.mass_properties().local_mprops;
    ObjectGeometryExport {
        id: id.to_string(),
        mass_kg: body.mass(),
        friction,
        center_of_mass_m: mp.local_com.to_array(),
        principal_inertia_kgm2: mp.principal_inertia().to_array(),
        inertia_frame: mp.principal_inertia_local_frame.to_array(),
        initial_pose: ObjectPose::from_pose(&world.object_pose(0)),
        parts,
    }
}

/// Runs every line on `pool` (results in input order, whatever the thread count), calling `tick`
/// after each line; with `geometry`, each object's collision geometry is written there too.
pub fn run_batch(
    batch: &Batch,
    settings: &SuiteSpec,
    gripper: &Gripper,
    cache: &MeshCache,
    pool: &rayon::ThreadPool,
    geometry: Option<&Path>,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<BatchResult>, BatchError> {
    use rayon::prelude::*;
    let per_line: Vec<Result<Vec<BatchResult>, BatchError>> = pool.install(|| {
        (0..batch.lines.len())
            .into_par_iter()
            .map(|i| {
                if let Some(dir) = geometry {
                    let suite = batch.suite_for(i, settings)?;
                    let world = World::build(&suite, &suite.scenes[0], cache)?;
                    let g = export_geometry(&batch.lines[i].id, &world);
                    let file = dir.join(format!("{}.json", batch.lines[i].id));
                    let text = serde_json::to_string(&g).expect("geometry serialises");
                    crate::util::write_atomic(&file, text.as_bytes()).map_err(|e| {
                        BatchError::Line {
                            path: file.clone(),
                            line: i + 1,
                            message: format!("cannot write: {e}"),
                        }
                    })?;
                }
                let r = run_line(batch, i, settings, gripper, cache);
                tick();
                r
            })
            .collect()
    });
    let mut out = Vec::new();
    for r in per_line {
        out.extend(r?);
    }
    Ok(out)
}

/// The results as JSON lines, one per grasp.
pub fn to_json_lines(results: &[BatchResult]) -> String {
    let mut text = String::new();
    for r in results {
        text.push_str(&serde_json::to_string(r).expect("results serialise"));
        text.push('\n');
    }
    text
}
