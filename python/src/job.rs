//! Whole jobs from Python: [`run`] (a suite through the pipeline, as `graspsim run`), [`merge`]
//! (shards' reports into one), [`trials`] (a batch of objects and world grasps, as
//! `graspsim trials`) and [`Recording`] (the trials of an MCAP, with their images).

use std::path::{Path, PathBuf};

use graspsim::record::TrialRecord;
use graspsim::run::{report, Clearing, Report, RunJob};
use graspsim::scene::suite::Shard;
use graspsim::trial::batch::{self, Batch};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::detector::{callable_name, model_for, Callable};
use crate::suite::{load_gripper, sampling, Suite};
use crate::{cache, error, from_python, pool, refuse, to_python};

/// A report given as a path to `report.json` or as the dict `run` returned.
fn report_of(value: &Bound<'_, PyAny>) -> PyResult<Report> {
    if value.is_instance_of::<PyDict>() {
        return from_python(value, "a report");
    }
    let path: PathBuf = value.extract().map_err(|_| {
        refuse(format!(
            "a report is a dict from graspsim.run or the path of a report.json, got {}",
            crate::frame::short_repr(value)
        ))
    })?;
    report::read(&path).map_err(error)
}

/// What the report's `command_line` says of a call from Python.
fn call_line(suite: &graspsim::scene::Suite, detector: &str, top_k: usize, seed: u64) -> String {
    format!(
        "graspsim.run({:?}, detector={detector:?}, top_k={top_k}, seed={seed}) (Python)",
        suite.path.display().to_string()
    )
}

/// Runs a suite as `graspsim run` does and returns its report (the keys of `report.json`, which
/// it also writes, with the contact sheet, the review page and, if `record`, `run.mcap`, into
/// `out`, default logs/run; a shard's into `out/shard-00I-of-00N`). `detector` is a built-in's name
/// (pso-cnn, grid-cnn, antipodal, random, external:<command>) or a callable taking a `Frame` and
/// returning Rectangles or `(x, y, angle_deg, h, w[, score])` tuples, best first. The physics
/// runs on `jobs` threads (default: one per core) with the GIL released; a callable is called
/// with it held. Results do not depend on `jobs`. `progress` draws the CLI's bar on stderr when
/// it is a terminal. A detector that fails (a callable that raises
/// or returns garbage) stops the run with a `graspsim.Error` naming the scene, as the CLI does.
#[pyfunction]
#[pyo3(signature = (
    suite, detector=None, top_k=1, jobs=None, out=None, record=true, seed=0, baseline=None,
    model=None, gripper=None, samples=None, uncertainty=None, robust_threshold=None, shard=None,
    clear=false, max_failures=2, detector_timeout_s=30.0, progress=true
))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    suite: &Bound<'py, PyAny>,
    detector: Option<&Bound<'py, PyAny>>,
    top_k: usize,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    record: bool,
    seed: u64,
    baseline: Option<&Bound<'py, PyAny>>,
    model: Option<PathBuf>,
    gripper: Option<PathBuf>,
    samples: Option<i64>,
    uncertainty: Option<String>,
    robust_threshold: Option<f32>,
    shard: Option<String>,
    clear: bool,
    max_failures: usize,
    detector_timeout_s: f32,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if top_k == 0 || max_failures == 0 {
        return Err(refuse("top_k and max_failures must be at least 1"));
    }
    if !(detector_timeout_s > 0.0 && detector_timeout_s <= 86_400.0) {
        return Err(refuse("detector_timeout_s must be above 0 (at most 86400)"));
    }
    let full = Suite::from_python(suite)?;
    let out = out.unwrap_or_else(|| PathBuf::from("logs/run"));
    let shard = shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(error)?;
    let (suite, out_dir) = match shard {
        Some(s) => (full.shard(s), out.join(s.tag())),
        None => ((*full).clone(), out),
    };
    let gripper = load_gripper(&suite, gripper.as_deref())?;
    let (name, custom, loaded) = match detector {
        None => (
            "pso-cnn".to_string(),
            None,
            model_for("pso-cnn", model.as_deref())?,
        ),
        Some(d) if d.is_callable() => {
            let camera = graspsim::render::Camera::from(&suite.spec.camera);
            let name = callable_name(d);
            let custom = Callable::detector(
                d.clone().unbind(),
                name.clone(),
                camera.m_to_px(gripper.max_opening_m),
            );
            (name, Some(custom), None)
        }
        Some(d) => {
            let name: String = d.extract().map_err(|_| {
                refuse(format!(
                    "detector is a built-in's name or a callable, got {}",
                    crate::frame::short_repr(d)
                ))
            })?;
            let loaded = model_for(&name, model.as_deref())?;
            (name, None, loaded)
        }
    };
    let baseline = baseline.map(report_of).transpose()?;
    let job = RunJob {
        command_line: call_line(&suite, &name, top_k, seed),
        detector: name,
        model: loaded,
        detector_timeout_s: Some(detector_timeout_s),
        top_k,
        seed,
        out_dir,
        record,
        clearing: Clearing {
            every_scene: clear,
            settings: graspsim::pipeline::clear::ClearSettings { max_failures },
        },
        sampling: sampling(
            &suite,
            crate::suite::sample_count(samples)?,
            uncertainty.as_deref(),
            robust_threshold,
        )?,
        gripper: (*gripper).clone(),
        suite,
        baseline,
        custom_detector: custom,
    };
    let pool = pool(jobs)?;
    let bar = progress.then(|| graspsim::util::TerminalBar::new("scenes"));
    let shown: &dyn graspsim::util::Progress = match &bar {
        Some(b) => b,
        None => &graspsim::util::Silent,
    };
    let (finished, stopped_by) =
        until_done_or_ctrl_c(py, || pool.install(|| job.run(cache(), shown)));
    drop(bar);
    let finished = finished.map_err(error)?;
    if let Some(interrupt) = stopped_by {
        eprintln!(
            "interrupted: {} of {} scene(s) finished; {} holds them",
            finished.report.scenes.len(),
            job.suite.scenes.len(),
            finished.report_path.display()
        );
        return Err(interrupt);
    }
    to_python(py, &finished.report)
}

/// Runs `work` without the GIL while this thread watches for Ctrl-C: the first one asks the
/// run to stop after the scenes in hand (it then reports and records those, as the CLI's
/// first Ctrl-C does), and comes back as the `KeyboardInterrupt` to raise.
fn until_done_or_ctrl_c<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send,
) -> (T, Option<PyErr>) {
    py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = std::sync::mpsc::channel();
            let worker = s.spawn(move || {
                let r = work();
                let _ = tx.send(());
                r
            });
            let mut stopped_by = None;
            while rx
                .recv_timeout(std::time::Duration::from_millis(100))
                .is_err()
            {
                if worker.is_finished() {
                    break;
                }
                if stopped_by.is_none() {
                    stopped_by = Python::attach(|py| py.check_signals().err());
                    if stopped_by.is_some() {
                        graspsim::util::interrupt();
                    }
                }
            }
            let r = worker
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p));
            graspsim::util::clear_interrupt();
            (r, stopped_by)
        })
    })
}

/// One report from the reports of every shard of a run (dicts from `run` or paths of their
/// report.json), by `graspsim merge`'s rules: the same suite, detector, model, top_k, seed and
/// sampling, each shard once; equal to the unsharded run's report but for timings and command
/// lines. With `out`, writes report.json and the review page there, as `graspsim merge`.
#[pyfunction]
#[pyo3(signature = (reports, out=None))]
pub fn merge<'py>(
    py: Python<'py>,
    reports: &Bound<'py, PyAny>,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let shards = reports
        .try_iter()?
        .map(|r| report_of(&r?))
        .collect::<PyResult<Vec<_>>>()?;
    let merged = report::merge(shards).map_err(error)?;
    if let Some(dir) = out {
        std::fs::create_dir_all(&dir)
            .map_err(|e| refuse(format!("cannot create {}: {e}", dir.display())))?;
        let path = dir.join("report.json");
        let json = serde_json::to_string_pretty(&merged).expect("the report serialises");
        graspsim::util::write_atomic(&path, json.as_bytes())
            .map_err(|e| refuse(format!("cannot write {}: {e}", path.display())))?;
        py.detach(|| graspsim::run::review_merged(&dir, &merged, None))
            .map_err(error)?;
    }
    to_python(py, &merged)
}

/// Runs a batch of trials as `graspsim trials` does: `batch` is the path of a JSON-lines file or
/// a list of dicts of that format (`id`, `object` or `family` + `seed`, `pose`, `settle`,
/// `grasps` in world coordinates, ...). `suite` (a Suite or path) gives the table, physics and
/// protocol; `samples`/`uncertainty` sample each grasp as `run` does. Returns one dict per grasp,
/// in input order whatever `jobs`.
#[pyfunction]
#[pyo3(signature = (batch, suite=None, gripper=None, jobs=None, samples=None, uncertainty=None, robust_threshold=None))]
#[allow(clippy::too_many_arguments)]
pub fn trials<'py>(
    py: Python<'py>,
    batch: &Bound<'py, PyAny>,
    suite: Option<&Bound<'py, PyAny>>,
    gripper: Option<PathBuf>,
    jobs: Option<usize>,
    samples: Option<i64>,
    uncertainty: Option<String>,
    robust_threshold: Option<f32>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut b = if let Ok(list) = batch.cast::<PyList>() {
        let json = py.import("json")?;
        let mut text = String::new();
        for line in list.iter() {
            let l: String = json.call_method1("dumps", (line,))?.extract()?;
            text.push_str(&l);
            text.push('\n');
        }
        Batch::parse(&text, Path::new("<the list given>")).map_err(error)?
    } else {
        let path: PathBuf = batch
            .extract()
            .map_err(|_| refuse("batch is the path of a JSON-lines file or a list of dicts"))?;
        Batch::load(&path).map_err(error)?
    };
    let suite = suite.map(Suite::from_python).transpose()?;
    let samples = crate::suite::sample_count(samples)?;
    b.sampling = graspsim::trial::uncertainty::Sampling::choose(
        suite.as_ref().and_then(|s| s.spec.uncertainty.as_ref()),
        samples,
        uncertainty.as_deref(),
        robust_threshold,
    )
    .map_err(refuse)?;
    let settings = suite.as_ref().map(|s| s.spec.clone()).unwrap_or_default();
    let gripper = match &suite {
        Some(s) => load_gripper(s, gripper.as_deref())?,
        None => {
            let path = gripper.unwrap_or_else(|| PathBuf::from("robots/parallel_jaw.toml"));
            std::sync::Arc::new(
                graspsim::gripper::Gripper::load(&path, &[], cache()).map_err(error)?,
            )
        }
    };
    let pool = pool(jobs)?;
    let results = py
        .detach(|| batch::run_batch(&b, &settings, &gripper, cache(), &pool, None, &|| {}))
        .map_err(error)?;
    to_python(py, &results)
}

/// The trials of a graspsim recording (`run.mcap`, `try --record`): `len()`, iteration and
/// indexing give one dict per trial (`scene`, `rank`, `grasp`, `grasp_world`, `outcome`,
/// `rectangle`, `robustness`, ... as `/trial` records them) with `image`, the scene's camera
/// image as H × W × 3 uint8 (None where the recording has none). `metadata` is the run's
/// identity; `complete` says whether the file was finished (an interrupted run's is readable).
#[pyclass(module = "graspsim", frozen)]
pub struct Recording {
    path: PathBuf,
    trials: Vec<TrialRecord>,
    images: std::collections::BTreeMap<String, image::RgbImage>,
    metadata: std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>,
    complete: bool,
}

#[pymethods]
impl Recording {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| -> Result<Recording, String> {
            let rec = graspsim::record::read::Recording::open(&path).map_err(|e| e.to_string())?;
            let trials = rec.trials().map_err(|e| e.to_string())?;
            let images = graspsim::replay::scene_images(&rec).map_err(|e| e.to_string())?;
            Ok(Recording {
                path: path.clone(),
                trials,
                images,
                metadata: rec.metadata.clone(),
                complete: rec.complete,
            })
        })
        .map_err(refuse)
    }

    fn __len__(&self) -> usize {
        self.trials.len()
    }

    fn __getitem__<'py>(&self, py: Python<'py>, index: isize) -> PyResult<Bound<'py, PyAny>> {
        let n = self.trials.len() as isize;
        let i = if index < 0 { index + n } else { index };
        if !(0..n).contains(&i) {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "{}: no trial {index} (it has {n})",
                self.path.display()
            )));
        }
        self.trial(py, i as usize)
    }

    fn __iter__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let me = slf.get();
        let all = (0..me.trials.len())
            .map(|i| me.trial(py, i))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, all)?.try_iter().map(Bound::into_any)
    }

    /// The names of the scenes the recording has trials of, in order.
    #[getter]
    fn scenes(&self) -> Vec<String> {
        let mut seen = Vec::new();
        for t in &self.trials {
            if !seen.contains(&t.scene) {
                seen.push(t.scene.clone());
            }
        }
        seen
    }

    /// Metadata records by name (`graspsim`: the run's identity).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.metadata)
    }

    #[getter]
    fn complete(&self) -> bool {
        self.complete
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording({}: {} trial(s){})",
            self.path.display(),
            self.trials.len(),
            if self.complete { "" } else { ", incomplete" }
        )
    }
}

impl Recording {
    fn trial<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.trials[i];
        let d = to_python(py, t)?;
        let image = match self.images.get(&t.scene) {
            Some(img) => {
                let shape = PyTuple::new(py, [img.height() as usize, img.width() as usize, 3])?;
                crate::frame::numpy_array(py, img.as_raw(), "uint8", &shape)?
            }
            None => py.None().into_bound(py),
        };
        d.set_item("image", image)?;
        Ok(d)
    }
}
