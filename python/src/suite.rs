//! Suites, their settled scenes and single trials: [`Suite`], [`Scene`] and what a trial found,
//! [`Outcome`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use graspsim::gripper::Gripper;
use graspsim::pipeline::Prepared;
use graspsim::run::sampled::{self, Sampled};
use graspsim::run::{GivenGrasp, Tried};
use graspsim::trial::uncertainty::Sampling;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::frame::{self, Frame, Rectangle};
use crate::{cache, error, refuse};

/// A suite of scenes read from its TOML file (checked as `graspsim scenes` checks it).
#[pyclass(module = "graspsim", frozen)]
pub struct Suite {
    pub inner: Arc<graspsim::scene::Suite>,
}

/// A gripper config read from `path`, else the suite's (else the bundled parallel jaw).
pub fn load_gripper(suite: &graspsim::scene::Suite, path: Option<&Path>) -> PyResult<Arc<Gripper>> {
    let path = path.map_or_else(|| suite.gripper_path(), Path::to_path_buf);
    Gripper::load(&path, &[], cache())
        .map(Arc::new)
        .map_err(error)
}

/// A `samples` argument, taken as a Python int and checked here: a negative one would be pyo3's
/// bare OverflowError, and 0 is no number of trials.
pub fn sample_count(samples: Option<i64>) -> PyResult<Option<usize>> {
    samples
        .map(|n| {
            usize::try_from(n)
                .ok()
                .filter(|k| *k >= 1)
                .ok_or_else(|| refuse(format!("samples must be at least 1, got {n}")))
        })
        .transpose()
}

/// The `--samples`/`--uncertainty` choice over the suite's `[uncertainty]`; none for one trial.
pub fn sampling(
    suite: &graspsim::scene::Suite,
    samples: Option<usize>,
    uncertainty: Option<&str>,
    robust_threshold: Option<f32>,
) -> PyResult<Option<Sampling>> {
    if samples == Some(0) {
        return Err(refuse("samples must be at least 1"));
    }
    Sampling::choose(
        suite.spec.uncertainty.as_ref(),
        samples,
        uncertainty,
        robust_threshold,
    )
    .map_err(refuse)
}

impl Suite {
    /// The suite a Python argument names: a `Suite`, or the path of its TOML file.
    pub fn from_python(value: &Bound<'_, PyAny>) -> PyResult<Arc<graspsim::scene::Suite>> {
        if let Ok(s) = value.cast::<Suite>() {
            return Ok(s.get().inner.clone());
        }
        let path: PathBuf = value.extract().map_err(|_| {
            refuse(format!(
                "expected a graspsim.Suite or the path of a suite file, got {}",
                frame::short_repr(value)
            ))
        })?;
        value
            .py()
            .detach(|| graspsim::scene::Suite::load(&path))
            .map(Arc::new)
            .map_err(error)
    }

    fn scene_of(&self, which: &Bound<'_, PyAny>) -> PyResult<&graspsim::scene::Scene> {
        let s = &self.inner;
        if let Ok(i) = which.extract::<i64>() {
            let n = s.scenes.len() as i64;
            let at = if i < 0 { i + n } else { i };
            return usize::try_from(at)
                .ok()
                .and_then(|a| s.scenes.get(a))
                .ok_or_else(|| {
                    pyo3::exceptions::PyIndexError::new_err(format!(
                        "{}: no scene {i} (it has {n})",
                        s.path.display()
                    ))
                });
        }
        let name: String = which.extract().map_err(|_| {
            refuse(format!(
                "a scene is its name or its index, got {}",
                frame::short_repr(which)
            ))
        })?;
        s.scene(&name).map_err(error)
    }
}

#[pymethods]
impl Suite {
    #[new]
    fn new(path: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Suite {
            inner: Suite::from_python(path)?,
        })
    }

    fn __len__(&self) -> usize {
        self.inner.scenes.len()
    }

    /// The suite's name (its `name`, which names its ground truth and reports).
    #[getter]
    fn name(&self) -> String {
        self.inner.spec.name.clone()
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path.clone()
    }

    /// The scenes' names, in suite order.
    #[getter]
    fn scene_names(&self) -> Vec<String> {
        self.inner.scenes.iter().map(|s| s.name.clone()).collect()
    }

    /// The suite's seed (every scene's layout, render noise and samples follow from it).
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.spec.seed
    }

    /// Builds scene `scene` (its name or index) and lets it settle under gravity, as `run` does
    /// before the camera; the physics runs with the GIL released.
    #[pyo3(signature = (scene, gripper=None))]
    fn settle(
        &self,
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        gripper: Option<PathBuf>,
    ) -> PyResult<Scene> {
        let index = self.scene_of(scene)?.index;
        let suite = self.inner.clone();
        let gripper = load_gripper(&suite, gripper.as_deref())?;
        let position = suite
            .scenes
            .iter()
            .position(|s| s.index == index)
            .expect("the scene is the suite's");
        let prepared = py
            .detach(|| graspsim::run::prepare_for_try(&suite, &suite.scenes[position], cache()))
            .map_err(error)?;
        Ok(Scene {
            suite,
            position,
            prepared: Arc::new(prepared),
            gripper,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Suite({:?}: {} scene(s), {})",
            self.inner.spec.name,
            self.inner.scenes.len(),
            self.inner.path.display()
        )
    }
}

/// A scene of a suite, settled: render it, try grasps on it (each on a fresh copy).
#[pyclass(module = "graspsim", frozen)]
pub struct Scene {
    suite: Arc<graspsim::scene::Suite>,
    position: usize,
    prepared: Arc<Prepared>,
    gripper: Arc<Gripper>,
}

impl Scene {
    fn scene(&self) -> &graspsim::scene::Scene {
        &self.suite.scenes[self.position]
    }

    fn max_opening_px(&self) -> f32 {
        self.prepared.camera.m_to_px(self.gripper.max_opening_m)
    }
}

#[pymethods]
impl Scene {
    #[getter]
    fn name(&self) -> String {
        self.scene().name.clone()
    }

    /// The scene's index in its suite (what seeds it).
    #[getter]
    fn index(&self) -> usize {
        self.scene().index
    }

    /// The objects in the settled world, by name.
    #[getter]
    fn objects(&self) -> Vec<String> {
        self.prepared
            .world
            .objects
            .iter()
            .map(|o| o.name.clone())
            .collect()
    }

    /// How settling went: `at_rest`, `time_s`, `moving`, `assisted` (damped to rest), `tipped`
    /// (objects found still on a point or an edge and tipped off it; absent when none), and the
    /// objects that fell off or blew up (a scene with either is an error instead).
    #[getter]
    fn settle_report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::to_python(py, &self.prepared.settle)
    }

    /// The camera's view of the settled scene, as the detector sees it (rendered once, when the
    /// scene settled, with the suite's camera noise and seed).
    fn render(&self) -> Frame {
        Frame::of_scene(self.prepared.clone(), self.max_opening_px())
    }

    /// Carries out one grasp on a fresh copy of the settled scene. `grasp` is a Rectangle (or
    /// `(x, y, angle_deg, h, w)`, pixels of `render()`'s frame), or a world grasp: a dict
    /// `x_m`, `y_m`, `yaw_deg`, `opening_m`, or `(x_m, y_m, yaw_deg, opening_m)`. `gripper`: a
    /// gripper config path (default: the scene's). With `samples` N > 1 the grasp is also tried
    /// N − 1 times under `uncertainty` (a preset: none, calibrated, typical, harsh; default the
    /// suite's, else typical), and the outcome carries `p_success`. Sample 0 is the nominal trial.
    /// A grasp from any direction is `pose=` instead of `grasp`: a 4 × 4 (numpy array or nested
    /// lists) or 7 numbers (x, y, z, qx, qy, qz, qw), in `convention`'s terms (default
    /// "graspsim"; docs/grasp-frames.md lists them), with `opening` in metres.
    #[pyo3(signature = (grasp=None, gripper=None, samples=1, uncertainty=None,
        robust_threshold=None, *, pose=None, opening=None, convention=None))]
    #[allow(clippy::too_many_arguments)]
    fn try_grasp(
        &self,
        py: Python<'_>,
        grasp: Option<&Bound<'_, PyAny>>,
        gripper: Option<PathBuf>,
        samples: i64,
        uncertainty: Option<String>,
        robust_threshold: Option<f32>,
        pose: Option<&Bound<'_, PyAny>>,
        opening: Option<f32>,
        convention: Option<String>,
    ) -> PyResult<Outcome> {
        let samples = sample_count(Some(samples))?.unwrap_or(1);
        let given = match (grasp, pose) {
            (Some(g), None) => given_grasp(g)?,
            (None, Some(p)) => GivenGrasp::World(posed_grasp(p, opening, convention.as_deref())?),
            _ => {
                return Err(refuse(
                    "try_grasp takes a grasp, or pose= with opening=: one of them",
                ))
            }
        };
        let gripper = match gripper {
            Some(p) => load_gripper(&self.suite, Some(&p))?,
            None => self.gripper.clone(),
        };
        let (suite, scene, prepared) = (&self.suite, self.scene(), &*self.prepared);
        if samples > 1 || uncertainty.is_some() {
            let sampling = sampling(
                suite,
                Some(samples),
                uncertainty.as_deref(),
                robust_threshold,
            )?
            .expect("a sampling is chosen whenever samples are");
            let pool = crate::pool(None)?;
            let s = py
                .detach(|| {
                    pool.install(|| {
                        sampled::try_samples_prepared(
                            suite, scene, prepared, &gripper, given, &sampling,
                        )
                    })
                })
                .map_err(error)?;
            return Ok(Outcome::sampled(s));
        }
        let t = py
            .detach(|| graspsim::run::try_prepared(suite, scene, prepared, &gripper, given, None))
            .map_err(error)?;
        Ok(Outcome::tried(t))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, {} object(s), {})",
            self.scene().name,
            self.prepared.world.objects.len(),
            self.prepared.settle_line()
        )
    }
}

/// The grasp `try_grasp` was given: an image rectangle or a world grasp.
/// A grasp from any direction: `pose` (a 4 × 4, or x, y, z, qx, qy, qz, qw) in `convention`'s
/// terms, opened `opening` m.
fn posed_grasp(
    pose: &Bound<'_, PyAny>,
    opening: Option<f32>,
    convention: Option<&str>,
) -> PyResult<graspsim::grasp::GraspPose> {
    use graspsim::grasp::convention::{pose_from_matrix, pose_from_quaternion, Convention};
    let opening = opening.ok_or_else(|| refuse("try_grasp(pose=…) needs opening= (metres)"))?;
    let convention = Convention::parse(convention.unwrap_or("graspsim")).map_err(refuse)?;
    // A numpy array reads as nested lists.
    let listed = match pose.hasattr("tolist")? {
        true => pose.call_method0("tolist")?,
        false => pose.clone(),
    };
    let frame = if let Ok(rows) = listed.extract::<Vec<Vec<f32>>>() {
        if rows.len() != 4 || rows.iter().any(|r| r.len() != 4) {
            return Err(refuse(
                "a pose is a 4 × 4 (or 7 numbers x, y, z, qx, qy, qz, qw)",
            ));
        }
        pose_from_matrix(&std::array::from_fn(|r| {
            std::array::from_fn(|c| rows[r][c])
        }))
    } else {
        match listed.extract::<Vec<f32>>().ok().as_deref() {
            Some(&[x, y, z, qx, qy, qz, qw]) => pose_from_quaternion([x, y, z], [qx, qy, qz, qw]),
            _ => {
                return Err(refuse(format!(
                    "a pose is a 4 × 4 or 7 numbers x, y, z, qx, qy, qz, qw, got {}",
                    frame::short_repr(pose)
                )))
            }
        }
    }
    .map_err(refuse)?;
    Ok(convention.grasp(&frame, opening))
}

fn given_grasp(value: &Bound<'_, PyAny>) -> PyResult<GivenGrasp> {
    let rectangle = value.extract::<Rectangle>().is_ok()
        || (value.len().is_ok_and(|n| n == 5 || n == 6) && !value.is_instance_of::<PyDict>());
    if rectangle {
        return Rectangle::from_python(value, "try_grasp").map(GivenGrasp::Rectangle);
    }
    frame::world_grasp(value).map(GivenGrasp::World)
}

/// What a trial found: `success` (held, in a scene that had come to rest), `reason` (held,
/// empty, slipped, approach_collision, or a fault), `closing_width_m`, `peak_grip_force_n`,
/// `peak_squeeze_force_n`, `slip_mm`, `lift_m`, `object` (the one gripped); with samples,
/// `p_success`, its Wilson 95 % interval `p_success_ci95`, `samples`, `held` and `failures` by
/// reason (else `p_success` is None). `grasp` is where the gripper went.
#[pyclass(module = "graspsim", frozen, get_all)]
pub struct Outcome {
    pub success: bool,
    pub reason: String,
    pub closing_width_m: f32,
    pub peak_grip_force_n: f32,
    pub peak_squeeze_force_n: f32,
    pub slip_mm: f32,
    pub lift_m: f32,
    pub object: Option<String>,
    /// Why the trial cannot be trusted (the scene had not come to rest), if so.
    pub fault: Option<String>,
    pub p_success: Option<f32>,
    pub p_success_ci95: Option<(f32, f32)>,
    pub samples: usize,
    pub held: usize,
    pub failures: BTreeMap<String, usize>,
    pub grasp: BTreeMap<String, f32>,
    json: String,
}

fn reason_name(r: graspsim::trial::Reason) -> String {
    serde_json::to_value(r)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{r:?}"))
}

fn pose_map(p: &graspsim::grasp::GraspPose) -> BTreeMap<String, f32> {
    let mut m = BTreeMap::from([
        ("x_m".to_string(), p.x_m),
        ("y_m".to_string(), p.y_m),
        ("yaw_deg".to_string(), p.yaw_deg),
        ("opening_m".to_string(), p.opening_m),
    ]);
    if let Some(z) = p.fingertip_z_m {
        m.insert("fingertip_z_m".into(), z);
    }
    m
}

impl Outcome {
    /// A trial's figures; `p_success` and the samples' counts are the caller's to fill in.
    fn of(
        o: &graspsim::trial::Outcome,
        success: bool,
        fault: Option<String>,
        grasp: &graspsim::grasp::GraspPose,
        json: String,
    ) -> Outcome {
        Outcome {
            success,
            reason: reason_name(o.reason),
            closing_width_m: o.closing_width_m,
            peak_grip_force_n: o.peak_grip_force_n,
            peak_squeeze_force_n: o.peak_squeeze_force_n,
            slip_mm: o.slip_mm,
            lift_m: o.lift_m,
            object: o.object.clone(),
            fault,
            p_success: None,
            p_success_ci95: None,
            samples: 1,
            held: usize::from(success),
            failures: BTreeMap::new(),
            grasp: pose_map(grasp),
            json,
        }
    }

    fn tried(t: Tried) -> Outcome {
        let success = t.fault.is_none() && t.outcome.success;
        let json = serde_json::to_string(&t).expect("a trial serialises");
        Outcome::of(&t.outcome, success, t.fault.clone(), &t.grasp, json)
    }

    fn sampled(s: Sampled) -> Outcome {
        let json = serde_json::to_string(&s).expect("samples serialise");
        let mut o = Outcome::of(
            &s.nominal,
            s.trials[0].success,
            s.fault.clone(),
            &s.grasp,
            json,
        );
        o.p_success = Some(s.p_success);
        o.p_success_ci95 = Some(s.p_success_ci95);
        o.samples = s.samples;
        o.held = s.held;
        o.failures = s.failures.clone();
        o
    }
}

#[pymethods]
impl Outcome {
    /// Everything `graspsim try` prints for this trial (with samples: every sample's draw and
    /// outcome), as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .call_method1("loads", (self.json.as_str(),))
    }

    fn __bool__(&self) -> bool {
        self.success
    }

    fn __repr__(&self) -> String {
        match self.p_success {
            Some(p) => format!(
                "Outcome(p_success={p:.2} over {} samples, nominal {})",
                self.samples, self.reason
            ),
            None => format!(
                "Outcome(success={}, reason={:?}, closing_width_m={:.4}, lift_m={:.3})",
                if self.success { "True" } else { "False" },
                self.reason,
                self.closing_width_m,
                self.lift_m
            ),
        }
    }
}
