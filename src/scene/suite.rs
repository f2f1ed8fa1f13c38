//! Loading and validating a suite file.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::clutter::Clutter;
use super::family;
use super::object::ObjectDef;
use super::spec::{ArrangementSpec, ObjectSpec, SuiteSpec};
use super::SceneError;

/// The most scenes one suite may expand to (a shard of a cluster run holds a part of them).
pub const MAX_SCENES: usize = 1_000_000;

/// One scene, expanded: explicit objects followed by generated ones.
#[derive(Debug, Clone)]
pub struct Scene {
    pub index: usize,
    pub name: String,
    /// The objects as specs (generated ones written out), for records and reproduction.
    pub specs: Vec<ObjectSpec>,
    pub objects: Vec<ObjectDef>,
    /// A pile or packed arrangement of some of the objects, made when the world is built.
    pub clutter: Option<Clutter>,
}

#[derive(Debug, Clone)]
pub struct Suite {
    pub path: PathBuf,
    /// Folder that relative paths in the suite resolve against.
    pub dir: PathBuf,
    pub spec: SuiteSpec,
    pub scenes: Vec<Scene>,
    /// SHA-256 of the suite file's bytes.
    pub hash: String,
    /// Set when `scenes` is one shard of the suite's scenes.
    pub shard: Option<Shard>,
    /// A shard's: the whole suite's input files (its cached ground truth depends on all of
    /// them, not only on the files its own scenes load).
    pub unsharded_files: Option<Vec<PathBuf>>,
}

/// One of `count` parts of a suite: the scenes at positions `index`, `index + count`, … (dealt
/// round-robin, so every part gets its share of each family).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    pub count: usize,
}

/// A shard that does not exist, or an environment that names none properly.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ShardError(pub String);

impl From<String> for ShardError {
    fn from(s: String) -> Self {
        ShardError(s)
    }
}

impl From<&str> for ShardError {
    fn from(s: &str) -> Self {
        ShardError(s.into())
    }
}

impl Shard {
    pub fn new(index: usize, count: usize) -> Result<Shard, ShardError> {
        if count == 0 {
            return Err("a suite splits into at least 1 shard".into());
        }
        if index >= count {
            return Err(ShardError(format!(
                "shard {index} of {count} does not exist: shards are numbered 0 to {}",
                count - 1
            )));
        }
        Ok(Shard { index, count })
    }

    /// `I/N`, 0-based: `0/4` … `3/4`.
    pub fn parse(s: &str) -> Result<Shard, ShardError> {
        let bad = || format!("--shard takes I/N with 0 <= I < N (like 0/4), got {s:?}");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse().map_err(|_| bad())?;
        let n = n.trim().parse().map_err(|_| bad())?;
        Shard::new(i, n)
    }

    /// The shard a cluster's job array assigns through the environment: Slurm's
    /// `SLURM_ARRAY_TASK_ID` (less `SLURM_ARRAY_TASK_MIN`) of `SLURM_ARRAY_TASK_COUNT`, or a
    /// Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` of `GRASPSIM_SHARD_COUNT` (Kubernetes
    /// does not tell a pod the completion count: set it in the pod's environment).
    pub fn from_env_vars(
        var: impl Fn(&str) -> Option<String>,
    ) -> Result<Option<Shard>, ShardError> {
        let num = |k: &str| -> Result<Option<usize>, String> {
            match var(k) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("{k}={v:?} is not a whole number")),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?
                .ok_or("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
            })?;
            return Shard::new(index, count).map(Some).map_err(|e| {
                ShardError(format!(
                    "from Slurm's environment: {e} (use a contiguous --array)"
                ))
            });
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("GRASPSIM_SHARD_COUNT")?.ok_or(
                "JOB_COMPLETION_INDEX is set but GRASPSIM_SHARD_COUNT is not: set it to the Job's completions",
            )?;
            return Shard::new(index, count)
                .map(Some)
                .map_err(|e| ShardError(format!("from the Indexed Job's environment: {e}")));
        }
        Ok(None)
    }

    pub fn from_env() -> Result<Option<Shard>, ShardError> {
        Shard::from_env_vars(|k| std::env::var(k).ok())
    }

    /// `--shard` if given, else the environment's, else none.
    pub fn choose(flag: Option<&str>) -> Result<Option<Shard>, ShardError> {
        match flag {
            Some(s) => Shard::parse(s).map(Some),
            None => Shard::from_env(),
        }
    }

    pub fn holds(&self, position: usize) -> bool {
        position % self.count == self.index
    }

    /// `shard-001-of-004`: names of a shard's outputs.
    pub fn tag(&self) -> String {
        format!("shard-{:03}-of-{:03}", self.index, self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Suite {
    /// Every file the suite's scenes load besides the suite itself: meshes, object URDFs and the
    /// meshes those name. What a cached result of the suite depends on.
    pub fn input_files(&self) -> Vec<PathBuf> {
        use crate::scene::object::Shape;
        if let Some(f) = &self.unsharded_files {
            return f.clone();
        }
        let mut files = std::collections::BTreeSet::new();
        for o in self.scenes.iter().flat_map(|s| &s.objects) {
            match &o.shape {
                Shape::Mesh { path, .. } => {
                    files.insert(path.clone());
                }
                Shape::Urdf { path, .. } => {
                    files.insert(path.clone());
                    if let Ok(robot) = crate::scene::urdf_object::read_robot(path) {
                        files.extend(crate::scene::urdf_object::referenced_files(
                            &robot,
                            path,
                            &[],
                        ));
                    }
                }
                _ => {}
            }
        }
        files.into_iter().collect()
    }

    pub fn load(path: &Path) -> Result<Suite, SceneError> {
        let bytes = std::fs::read(path).map_err(|e| SceneError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        let text = String::from_utf8(bytes).map_err(|_| SceneError::Toml {
            path: path.to_path_buf(),
            message: "not UTF-8 text".into(),
        })?;
        Suite::from_toml(&text, path)
    }

    /// Parses `text` as if read from `path` (used for messages and relative paths).
    pub fn from_toml(text: &str, path: &Path) -> Result<Suite, SceneError> {
        let spec: SuiteSpec = toml::from_str(text).map_err(|e| SceneError::Toml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        let invalid = |context: String, message: String| SceneError::Invalid {
            path: path.to_path_buf(),
            context,
            message,
        };
        validate_settings(&spec).map_err(|(c, m)| invalid(c, m))?;
        if spec.scenes.is_empty() {
            return Err(invalid(
                "suite".into(),
                "it has no scenes: add at least one [[scenes]] table".into(),
            ));
        }
        let [w, h] = spec.camera.size_px();
        let field_radius = 0.3 * w.min(h) as f32 * spec.camera.table_m_per_px();
        let mut names = HashSet::new();
        let mut expanded = Vec::with_capacity(spec.scenes.len());
        for (ti, s) in spec.scenes.iter().enumerate() {
            match s.repeat {
                None => expanded.push((s.name.clone(), s)),
                Some(0) => {
                    return Err(invalid(
                        format!("scene table {ti} ({:?})", s.name),
                        "repeat must be at least 1".into(),
                    ))
                }
                Some(n) if n > MAX_SCENES || expanded.len() + n > MAX_SCENES => {
                    return Err(invalid(
                        format!("scene table {ti} ({:?})", s.name),
                        format!("a suite holds at most {MAX_SCENES} scenes (repeat = {n}): split it into several suites"),
                    ))
                }
                Some(n) => expanded.extend((0..n).map(|k| (format!("{}-{k:03}", s.name), s))),
            }
        }
        let mut scenes = Vec::with_capacity(expanded.len());
        for (si, (name, s)) in expanded.into_iter().enumerate() {
            let ctx = format!("scene {si} ({name:?})");
            if !names.insert(name.clone()) {
                return Err(invalid(ctx, "another scene has the same name".into()));
            }
            let mut generated: Vec<(ObjectSpec, Option<String>)> = Vec::new();
            let mut arranged: Vec<(ObjectSpec, Option<String>)> = Vec::new();
            let mut clutter: Option<Clutter> = None;
            let scene_seed = crate::util::mix_seed(spec.seed, si as u64);
            for (gi, g) in s.generate.iter().enumerate() {
                let gctx = || format!("{ctx}, generator {gi}");
                let seed = g
                    .seed
                    .unwrap_or_else(|| crate::util::mix_seed(scene_seed, gi as u64));
                let unknown = |f: &str| {
                    let known: Vec<&str> = family::FAMILIES.iter().map(|f| f.0).collect();
                    invalid(
                        gctx(),
                        format!("unknown family {f:?}: use one of {}", known.join(", ")),
                    )
                };
                let objs = if g.families.is_empty() && g.meshes.is_empty() {
                    family::generate(&g.family, g.count, seed)
                        .ok_or_else(|| unknown(&g.family))?
                        .into_iter()
                        .map(|o| (o, Some(g.family.clone())))
                        .collect()
                } else {
                    let mut pool: Vec<family::PoolItem> = Vec::new();
                    for f in std::iter::once(&g.family)
                        .filter(|f| !f.is_empty())
                        .chain(&g.families)
                    {
                        if !family::is_family(f) {
                            return Err(unknown(f));
                        }
                        pool.push(family::PoolItem::Family(f.clone()));
                    }
                    pool.extend(g.meshes.iter().cloned().map(family::PoolItem::Mesh));
                    family::generate_from_pool(&pool, g.count, seed)
                };
                let objs: Vec<_> = objs
                    .into_iter()
                    .map(|(mut o, fam)| {
                        if g.density_kgpm3.is_some() {
                            o.density_kgpm3 = g.density_kgpm3;
                        }
                        if g.friction.is_some() {
                            o.friction = g.friction;
                        }
                        (o, fam)
                    })
                    .collect();
                if g.arrangement == ArrangementSpec::Scattered {
                    generated.extend(objs);
                    continue;
                }
                if clutter.is_some() {
                    return Err(invalid(
                        gctx(),
                        "a scene holds at most one pile or packed arrangement".into(),
                    ));
                }
                if !(g.region_m.is_finite() && (0.1..=1.0).contains(&g.region_m)) {
                    return Err(invalid(
                        gctx(),
                        format!("region_m must be 0.1–1 m, got {}", g.region_m),
                    ));
                }
                let mut objs = objs;
                clutter = Some(Clutter::new(
                    g.arrangement,
                    spec.camera.center_m,
                    g.region_m,
                    &mut objs,
                    crate::util::mix_seed(seed, 0xC1u64),
                ));
                arranged.extend(objs);
            }
            let mut to_place: Vec<ObjectSpec> = generated.iter().map(|(o, _)| o.clone()).collect();
            family::place(
                &mut to_place,
                &s.objects,
                spec.camera.center_m,
                field_radius,
                crate::util::mix_seed(scene_seed, u64::MAX),
            );
            let mut specs: Vec<(ObjectSpec, Option<String>)> =
                s.objects.iter().cloned().map(|o| (o, None)).collect();
            specs.extend(
                to_place
                    .into_iter()
                    .zip(generated)
                    .map(|(o, (_, f))| (o, f)),
            );
            if let Some(c) = &mut clutter {
                c.objects = (specs.len()..specs.len() + arranged.len()).collect();
            }
            specs.extend(arranged);
            if specs.is_empty() {
                return Err(invalid(
                    ctx,
                    "it has no objects: add [[scenes.objects]] or [[scenes.generate]]".into(),
                ));
            }
            let mut objects = Vec::with_capacity(specs.len());
            for (oi, (o, fam)) in specs.iter().enumerate() {
                let name = format!("object-{oi}");
                let def = ObjectDef::from_spec(o, &dir, &name, fam.as_deref(), spec.inertia);
                objects.push(def.map_err(|m| invalid(format!("{ctx}, object {oi}"), m.0))?);
            }
            scenes.push(Scene {
                index: si,
                name,
                specs: specs.into_iter().map(|(o, _)| o).collect(),
                objects,
                clutter,
            });
        }
        Ok(Suite {
            path: path.to_path_buf(),
            dir,
            hash: crate::util::sha256_hex(text.as_bytes()),
            spec,
            scenes,
            shard: None,
            unsharded_files: None,
        })
    }

    /// This suite's share of `shard`; scenes keep their index (and so their seeds).
    pub fn shard(&self, shard: Shard) -> Suite {
        let mut s = self.clone();
        s.scenes = self
            .scenes
            .iter()
            .enumerate()
            .filter(|(p, _)| shard.holds(*p))
            .map(|(_, sc)| sc.clone())
            .collect();
        s.shard = Some(shard);
        s.unsharded_files = Some(self.input_files());
        s
    }

    /// A scene by name, or by index when `sel` is a number that names no scene.
    pub fn scene(&self, sel: &str) -> Result<&Scene, SceneError> {
        if let Some(s) = self.scenes.iter().find(|s| s.name == sel) {
            return Ok(s);
        }
        if let Ok(i) = sel.parse::<usize>() {
            if let Some(s) = self.scenes.get(i) {
                return Ok(s);
            }
        }
        Err(SceneError::NoSuchScene {
            path: self.path.clone(),
            selector: sel.to_string(),
            count: self.scenes.len(),
        })
    }

    /// The gripper config: the suite's, else the bundled parallel jaw ([`default_gripper_path`]).
    pub fn gripper_path(&self) -> PathBuf {
        self.spec
            .gripper
            .as_deref()
            .map(|g| self.resolve(g))
            .unwrap_or_else(default_gripper_path)
    }

    /// Resolves a path written in the suite.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        self.dir.join(rel)
    }
}

fn validate_settings(s: &SuiteSpec) -> Result<(), (String, String)> {
    let pos = |v: f32, what: &str| -> Result<(), (String, String)> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err((
                what.to_string(),
                format!("must be a positive number, got {v}"),
            ))
        }
    };
    if let Some(u) = &s.uncertainty {
        u.check()?;
    }
    let c = &s.camera;
    c.check()?;
    pos(c.m_per_px, "camera.m_per_px")?;
    pos(c.height_m, "camera.height_m")?;
    if c.center_m.iter().any(|v| !v.is_finite()) {
        return Err(("camera.center_m".into(), "must be finite".into()));
    }
    let t = &s.table;
    pos(t.size_m[0], "table.size_m")?;
    pos(t.size_m[1], "table.size_m")?;
    pos(t.thickness_m, "table.thickness_m")?;
    if !(t.friction.is_finite() && t.friction >= 0.0) {
        return Err((
            "table.friction".into(),
            format!("must be ≥ 0, got {}", t.friction),
        ));
    }
    let p = &s.physics;
    pos(p.dt_s, "physics.dt_s")?;
    pos(
        p.contact_natural_frequency,
        "physics.contact_natural_frequency",
    )?;
    pos(p.contact_damping_ratio, "physics.contact_damping_ratio")?;
    pos(
        p.static_contact_natural_frequency,
        "physics.static_contact_natural_frequency",
    )?;
    pos(
        p.static_contact_damping_ratio,
        "physics.static_contact_damping_ratio",
    )?;
    pos(p.prediction_distance_m, "physics.prediction_distance_m")?;
    pos(
        p.max_corrective_velocity_mps,
        "physics.max_corrective_velocity_mps",
    )?;
    pos(p.settle_max_s, "physics.settle_max_s")?;
    pos(p.settle_linear_mps, "physics.settle_linear_mps")?;
    pos(p.settle_angular_radps, "physics.settle_angular_radps")?;
    if p.solver_iterations == 0 || p.pgs_iterations == 0 {
        return Err((
            "physics".into(),
            "solver_iterations and pgs_iterations must be ≥ 1".into(),
        ));
    }
    let non_negative = |v: f32| v.is_finite() && v >= 0.0;
    if !(non_negative(p.drop_height_m)
        && non_negative(p.settle_quiet_s)
        && non_negative(p.exact_contact_check_m))
    {
        return Err((
            "physics".into(),
            "drop_height_m, settle_quiet_s and exact_contact_check_m must be ≥ 0".into(),
        ));
    }
    let r = &s.render;
    if r.light_dir.iter().any(|v| !v.is_finite()) || r.light_dir.iter().all(|v| *v == 0.0) {
        return Err((
            "render.light_dir".into(),
            "must be a finite, non-zero vector".into(),
        ));
    }
    if !(0.0..=1.0).contains(&r.ambient) {
        return Err((
            "render.ambient".into(),
            format!("must be in [0, 1], got {}", r.ambient),
        ));
    }
    Ok(())
}

/// The bundled hand, `robots/parallel_jaw.toml` of graspsim's own checkout, wherever graspsim is
/// run from: the first folder above the running binary that holds it (`target/release/graspsim`
/// finds the checkout's), else the checkout it was built from (`cargo install --path .` puts the
/// binary elsewhere); never the current folder's. Where neither has it, the relative path, so
/// that the error names the file.
pub fn default_gripper_path() -> PathBuf {
    const BUNDLED: &str = "robots/parallel_jaw.toml";
    let beside_binary = std::env::current_exe().ok().and_then(|exe| {
        exe.ancestors()
            .skip(1)
            .map(|d| d.join(BUNDLED))
            .find(|p| p.is_file())
    });
    beside_binary
        .or_else(|| {
            let built_from = Path::new(env!("CARGO_MANIFEST_DIR")).join(BUNDLED);
            built_from.is_file().then_some(built_from)
        })
        .unwrap_or_else(|| PathBuf::from(BUNDLED))
}

#[cfg(test)]
mod shard_tests {
    use super::Shard;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn shards_parse_and_deal_scenes_round_robin() {
        let s = Shard::parse("1/3").unwrap();
        assert_eq!((s.index, s.count), (1, 3));
        let held: Vec<usize> = (0..8).filter(|p| s.holds(*p)).collect();
        assert_eq!(held, vec![1, 4, 7]);
        assert_eq!(s.tag(), "shard-001-of-003");
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn cluster_environments_name_the_shard() {
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]);
        assert_eq!(
            Shard::from_env_vars(slurm).unwrap(),
            Some(Shard { index: 1, count: 8 })
        );
        let k8s = env(&[("JOB_COMPLETION_INDEX", "2"), ("GRASPSIM_SHARD_COUNT", "3")]);
        assert_eq!(
            Shard::from_env_vars(k8s).unwrap(),
            Some(Shard { index: 2, count: 3 })
        );
        assert_eq!(Shard::from_env_vars(env(&[])).unwrap(), None);
        let e = Shard::from_env_vars(env(&[("JOB_COMPLETION_INDEX", "2")])).unwrap_err();
        assert!(e.0.contains("GRASPSIM_SHARD_COUNT"), "{e}");
        let e = Shard::from_env_vars(env(&[
            ("SLURM_ARRAY_TASK_ID", "9"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap_err();
        assert!(e.0.contains("does not exist"), "{e}");
    }
}

#[cfg(test)]
mod material_tests {
    use super::Suite;
    use std::path::Path;

    #[test]
    fn a_generator_can_set_every_objects_density_and_friction() {
        let text = |extra: &str| {
            format!("name = \"m\"\n[[scenes]]\nname = \"b\"\n[[scenes.generate]]\nfamily = \"boxes\"\ncount = 4\n{extra}")
        };
        let drawn = Suite::from_toml(&text(""), Path::new("m.toml")).unwrap();
        let fixed = Suite::from_toml(
            &text("density_kgpm3 = 900.0\nfriction = 0.35\n"),
            Path::new("m.toml"),
        )
        .unwrap();
        let frictions = |s: &Suite| {
            s.scenes[0]
                .objects
                .iter()
                .map(|o| o.friction)
                .collect::<Vec<_>>()
        };
        assert!(frictions(&fixed).iter().all(|f| *f == 0.35));
        assert!(frictions(&drawn).iter().all(|f| (0.4..=0.8).contains(f)));
        assert!(fixed.scenes[0]
            .objects
            .iter()
            .all(|o| o.mass == crate::scene::object::MassSpec::Density(900.0)));
        // The same shapes either way.
        assert_eq!(
            drawn.scenes[0].objects[2].shape,
            fixed.scenes[0].objects[2].shape
        );
    }
}
