//! The cached ground truth of an evaluation suite: each scene's positive rectangles and settled
//! poses, small enough to commit, so that `run` never labels at start-up.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{LabelSettings, SceneRecord};
use crate::grasp::Grasp;
use crate::gripper::Gripper;
use crate::physics::world::ObjectPose;
use crate::scene::Suite;

#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("{}: the suite names no ground_truth file", path.display())]
    NotConfigured { path: PathBuf },
    #[error("cannot read the ground truth {}: {source}; regenerate it with `{command}`", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
        command: String,
    },
    #[error("{}: {message}; regenerate it with `{command}`", path.display())]
    Stale {
        path: PathBuf,
        message: String,
        command: String,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    pub scene: String,
    /// Empty for a scene left out of the ground truth (see `excluded`).
    pub positives: Vec<Grasp>,
    pub negatives: usize,
    pub settled_poses: Vec<ObjectPose>,
    /// Why the scene holds no positives whatever its trials found: it never came to rest, so its
    /// trials met a moving scene.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excluded: Option<String>,
}

fn relative(p: &Path, dir: &Path) -> String {
    p.strip_prefix(dir).unwrap_or(p).display().to_string()
}

/// What a ground truth depends on: if any of it changes, the labels describe another experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// The simulator's own revision ([`PHYSICS_REVISION`]); absent (0) in files written before
    /// it was recorded.
    #[serde(default)]
    pub physics_revision: u32,
    pub suite_sha256: String,
    pub gripper: String,
    pub gripper_sha256: String,
    /// The resolved table, physics, trial, camera and render settings (defaults filled in).
    pub settings_sha256: String,
    /// Every file the scenes and the gripper load (meshes, URDFs), with its SHA-256.
    pub files: BTreeMap<String, String>,
}

/// Bumped whenever a change to graspsim's code changes what a trial does with the same settings
/// (contact generation, mass properties, the solver's use): labels and cached ground truth from
/// an older revision then describe another simulator, and are refused like edited inputs.
/// 1: mass properties at a well-scaled density (`physics::mass`).
/// 2: fingers' rotations locked on the bodies instead of by joint rows (`gripper`).
/// 3: an object URDF's `<inertial>` origin and tensor used as written (`scene::urdf_object`), and
///    generated objects drawing their density and friction from their family's ranges
///    (`scene::family`: the same suite file now makes other objects, which its hash cannot see).
/// 4: a polyhedron–box manifold that appears claiming a touch is checked against the separating
///    axes (`physics::contact`: parry's warm-started first manifolds claimed touches millimetres
///    apart, and fingers passing a bulge met approach collisions nothing else felt).
/// 5: two polyhedra's manifolds checked against the separating axes like a polyhedron and a box
///    (`physics::sat::polyhedron_polyhedron`: EPA claimed hull pads 13–21 mm inside VHACD parts, and
///    objects in a pile pressed into each other).
/// 6: settling tips an object that stands still on a point or an edge and settles on
///    (`physics::World::settle`: a blob dropped square stood on one vertex, a lying faceted
///    cylinder on the edge between two faces, and toppled at the trial's first touch).
/// 7: a scene still moving at the settle limit settles again without rapier's contact clustering,
///    and keeps it off for its trials (`physics::World::settle`: a bent object of convex parts
///    rocked for ever on four of its table contacts; every scene that came to rest is unchanged).
pub const PHYSICS_REVISION: u32 = 7;

impl Inputs {
    pub fn of(suite: &Suite, gripper: &Gripper) -> Inputs {
        let hash_file = |p: &Path| {
            std::fs::read(p)
                .map(|b| crate::util::sha256_hex(&b))
                .unwrap_or_else(|e| format!("unreadable: {e}"))
        };
        let spec = &suite.spec;
        let settings = serde_json::to_string(&(
            &spec.table,
            &spec.physics,
            &spec.trial,
            &spec.camera,
            &spec.render,
        ))
        .expect("plain settings serialise");
        Inputs {
            physics_revision: PHYSICS_REVISION,
            suite_sha256: suite.hash.clone(),
            gripper: gripper.config_path.display().to_string(),
            gripper_sha256: hash_file(&gripper.config_path),
            settings_sha256: crate::util::sha256_hex(settings.as_bytes()),
            // Keyed relative to the suite's and the gripper's folders, so that the same files
            // reached by another spelling of the path are the same inputs.
            files: suite
                .input_files()
                .iter()
                .map(|p| (relative(p, &suite.dir), hash_file(p)))
                .chain(gripper.files.iter().map(|p| {
                    let dir = gripper.config_path.parent().unwrap_or(Path::new(""));
                    (format!("gripper: {}", relative(p, dir)), hash_file(p))
                }))
                .collect(),
        }
    }

    /// What differs from `now`, in words; `None` when nothing does.
    pub fn difference(&self, now: &Inputs) -> Option<String> {
        if self.physics_revision != now.physics_revision {
            return Some(format!(
                "it was labelled by physics revision {}, and this build simulates revision {}",
                self.physics_revision, now.physics_revision
            ));
        }
        if self.suite_sha256 != now.suite_sha256 {
            return Some("it was labelled from another version of the suite file".into());
        }
        if self.gripper_sha256 != now.gripper_sha256 {
            return Some(format!(
                "it was labelled with another gripper ({} then, {} now, or that file changed)",
                self.gripper, now.gripper
            ));
        }
        if self.settings_sha256 != now.settings_sha256 {
            return Some("the table, physics, trial, camera or render settings changed".into());
        }
        for (f, h) in &now.files {
            match self.files.get(f) {
                None => return Some(format!("{f} was not among the files it was labelled from")),
                Some(old) if old != h => return Some(format!("{f} changed since it was labelled")),
                _ => {}
            }
        }
        if let Some(f) = self.files.keys().find(|f| !now.files.contains_key(*f)) {
            return Some(format!(
                "it was labelled with {f}, which is no longer loaded"
            ));
        }
        None
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub suite: String,
    pub suite_hash: String,
    pub inputs: Inputs,
    pub settings: LabelSettings,
    pub scenes: Vec<SceneTruth>,
}

/// The command that regenerates a suite's ground truth for `gripper`, with every flag that made
/// `labelled` (the settings of the ground truth there is, where it could be read) differ from
/// `label`'s defaults: run as given, it makes the ground truth the run asked for.
pub fn regenerate_command(
    suite: &Suite,
    gripper: &Gripper,
    labelled: Option<&LabelSettings>,
) -> String {
    let mut c = format!(
        "graspsim label {} --out logs/label/{}",
        suite.path.display(),
        suite.spec.name
    );
    let same_file = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if !same_file(&gripper.config_path, &suite.gripper_path()) {
        c += &format!(" --gripper {}", gripper.config_path.display());
    }
    if let Some(s) = labelled {
        if s.candidates != super::DEFAULT_CANDIDATES {
            c += &format!(" --candidates {}", s.candidates);
        }
        if s.seed != suite.spec.seed {
            c += &format!(" --seed {}", s.seed);
        }
        if let Some(sa) = &s.sampling {
            c += &format!(" --samples {}", sa.samples);
            if let Some(p) = &sa.preset {
                c += &format!(" --uncertainty {p}");
            }
            if sa.robust_threshold != crate::trial::uncertainty::ROBUST_THRESHOLD {
                c += &format!(" --robust-threshold {}", sa.robust_threshold);
            }
        }
    }
    c + " --update-ground-truth"
}

/// Where the suite keeps its ground truth.
pub fn path(suite: &Suite) -> Result<PathBuf, TruthError> {
    suite
        .spec
        .ground_truth
        .as_deref()
        .map(|p| suite.resolve(p))
        .ok_or_else(|| TruthError::NotConfigured {
            path: suite.path.clone(),
        })
}

impl GroundTruth {
    /// The ground truth of labelled scenes. A scene that never came to rest is kept (so that
    /// every scene is accounted for) but holds no positives: its trials met a moving scene.
    pub fn from_records(
        suite: &Suite,
        gripper: &Gripper,
        settings: &LabelSettings,
        records: &[SceneRecord],
    ) -> Self {
        GroundTruth {
            suite: suite.spec.name.clone(),
            suite_hash: suite.hash.clone(),
            inputs: Inputs::of(suite, gripper),
            settings: settings.clone(),
            scenes: records
                .iter()
                .map(|r| {
                    let excluded = (!r.settle.at_rest).then(|| {
                        format!(
                            "did not come to rest in {:.1} s (still moving: {})",
                            r.settle.time_s,
                            r.settle.moving.join(", ")
                        )
                    });
                    SceneTruth {
                        scene: r.scene.clone(),
                        positives: if excluded.is_some() {
                            Vec::new()
                        } else {
                            r.positives.clone()
                        },
                        negatives: r
                            .candidates
                            .iter()
                            .filter(|c| !c.positive(&r.settings))
                            .count(),
                        settled_poses: r.settled_poses.clone(),
                        excluded,
                    }
                })
                .collect(),
        }
    }

    /// Scenes with at least one positive: those a perfect detector could succeed on.
    pub fn graspable(&self) -> usize {
        self.scenes
            .iter()
            .filter(|s| !s.positives.is_empty())
            .count()
    }

    /// Reads the suite's ground truth and checks it was labelled from exactly these inputs (the
    /// suite file, the gripper, every mesh and URDF, the physics settings), with every scene
    /// present.
    pub fn load(suite: &Suite, gripper: &Gripper) -> Result<GroundTruth, TruthError> {
        let path = path(suite)?;
        let text = std::fs::read_to_string(&path).map_err(|source| TruthError::Read {
            path: path.clone(),
            source,
            command: regenerate_command(suite, gripper, None),
        })?;
        let parsed = serde_json::from_str::<GroundTruth>(&text);
        // The settings it was labelled with, for the command's flags; from a file that does not
        // parse whole, where they still can be read.
        let labelled = match &parsed {
            Ok(gt) => Some(gt.settings.clone()),
            Err(_) => serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .and_then(|v| serde_json::from_value(v.get("settings")?.clone()).ok()),
        };
        let command = regenerate_command(suite, gripper, labelled.as_ref());
        let stale = |message: String| TruthError::Stale {
            path: path.clone(),
            message,
            command: command.clone(),
        };
        let gt = parsed.map_err(|e| stale(format!("malformed ({e})")))?;
        if let Some(why) = gt.inputs.difference(&Inputs::of(suite, gripper)) {
            return Err(stale(why));
        }
        if let Some(s) = suite.scenes.iter().find(|s| gt.scene(&s.name).is_none()) {
            return Err(stale(format!("scene {:?} has no ground truth", s.name)));
        }
        Ok(gt)
    }

    pub fn scene(&self, name: &str) -> Option<&SceneTruth> {
        self.scenes.iter().find(|s| s.scene == name)
    }

    pub fn save(&self, path: &Path) -> Result<(), TruthError> {
        let json = serde_json::to_string(self).expect("ground truth serialises");
        crate::util::write_atomic(path, json.as_bytes()).map_err(|source| TruthError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}
