//! Detectors from Python: the built-ins by name ([`detect`]), and a Python callable as a
//! detector of a run ([`Callable`]), called with the GIL held while the physics runs without it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use graspsim::detect::{CustomDetector, DetectError, DetectInput, Detection, Detector};
use graspsim::grasp::Grasp;
use graspsim::model::LoadedModel;
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::frame::{short_repr, Frame, Rectangle};
use crate::{error, refuse};

/// The model the CNN detectors use when none is named (relative to the working folder, as the
/// CLI's `--model` default).
pub const DEFAULT_MODEL: &str = "models/graspingnet.safetensors";

/// A model read once per path (and re-read when its file changes), so a loop of `detect` calls
/// does not re-read and re-hash the weights.
pub fn model(path: Option<&Path>) -> PyResult<LoadedModel> {
    static MODELS: Mutex<Option<HashMap<PathBuf, (std::time::SystemTime, LoadedModel)>>> =
        Mutex::new(None);
    let path = path.unwrap_or(Path::new(DEFAULT_MODEL));
    let stamp = std::fs::metadata(path)
        .and_then(|m| m.modified())
        .unwrap_or(std::time::UNIX_EPOCH);
    let mut models = MODELS.lock().unwrap_or_else(|p| p.into_inner());
    let models = models.get_or_insert_with(HashMap::new);
    if let Some((s, m)) = models.get(path) {
        if *s == stamp {
            return Ok(m.clone());
        }
    }
    let m = LoadedModel::read(path).map_err(error)?;
    models.insert(path.to_path_buf(), (stamp, m.clone()));
    Ok(m)
}

/// The model a built-in detector needs (none for those that need none).
pub fn model_for(name: &str, path: Option<&Path>) -> PyResult<Option<LoadedModel>> {
    if graspsim::detect::needs_model(name) {
        model(path).map(Some)
    } else {
        Ok(None)
    }
}

/// Grasp rectangles on `frame` by a built-in detector: pso-cnn (the paper's), grid-cnn,
/// antipodal, random, or external:<command>. `model`: CNN weights (default
/// models/graspingnet.safetensors). Up to `top_k` distinct rectangles, best first; `seed`
/// drives the swarm. The detector sees RGB, depth and the camera, never the instance mask.
#[pyfunction]
#[pyo3(signature = (frame, detector="pso-cnn", model=None, top_k=1, seed=0))]
pub fn detect(
    py: Python<'_>,
    frame: &Frame,
    detector: &str,
    model: Option<PathBuf>,
    top_k: usize,
    seed: u64,
) -> PyResult<Vec<Rectangle>> {
    if top_k == 0 {
        return Err(refuse("top_k must be at least 1"));
    }
    let loaded = model_for(detector, model.as_deref())?;
    let settings = graspsim::detect::DetectorSettings::new(frame.max_opening_px);
    let mut d =
        graspsim::detect::by_name(detector, loaded.map(|m| m.model), &settings).map_err(error)?;
    let input = DetectInput::from_frame(frame.frame(), "frame".into());
    let found = py.detach(|| d.detect(&input, top_k, seed)).map_err(error)?;
    Ok(found.grasps.iter().map(Rectangle::from_grasp).collect())
}

/// A Python callable as a run's detector: called with a [`Frame`], it returns a list of
/// Rectangles or of `(x, y, angle_deg, h, w[, score])` tuples, best first.
pub struct Callable {
    function: Arc<Py<PyAny>>,
    name: String,
    max_opening_px: f32,
}

impl Callable {
    /// The run's detector made of `function` (one per worker: they share the function).
    pub fn detector(function: Py<PyAny>, name: String, max_opening_px: f32) -> CustomDetector {
        let function = Arc::new(function);
        let made_name = name.clone();
        CustomDetector {
            name,
            make: Arc::new(move || {
                Ok(Box::new(Callable {
                    function: function.clone(),
                    name: made_name.clone(),
                    max_opening_px,
                }) as Box<dyn Detector>)
            }),
        }
    }

    fn failed(&self, message: String) -> DetectError {
        DetectError::Custom {
            name: self.name.clone(),
            message,
        }
    }
}

/// The name of a callable as reports give it: `python:module.qualname`.
pub fn callable_name(f: &Bound<'_, PyAny>) -> String {
    let attr = |name: &str| {
        f.getattr(name)
            .ok()
            .and_then(|v| v.extract::<String>().ok())
    };
    let qualname = attr("__qualname__")
        .or_else(|| {
            f.getattr("__class__")
                .ok()
                .and_then(|c| c.getattr("__qualname__").ok())
                .and_then(|v| v.extract().ok())
        })
        .unwrap_or_else(|| "detector".into());
    match attr("__module__") {
        Some(m) if m != "__main__" => format!("python:{m}.{qualname}"),
        _ => format!("python:{qualname}"),
    }
}

/// A Python exception as one line: its type and message.
fn exception_line(py: Python<'_>, e: &PyErr) -> String {
    let kind = e
        .get_type(py)
        .qualname()
        .map_or_else(|_| "Exception".to_string(), |q| q.to_string());
    format!("{kind}: {}", e.value(py))
}

/// What a callable returned, as rectangles (at most `k`).
fn answered(value: &Bound<'_, PyAny>, k: usize) -> Result<Vec<Grasp>, String> {
    // An N × 5 (or 6) numpy array, the natural numpy answer: its rows as lists.
    let as_list;
    let value =
        if value.hasattr("tolist").unwrap_or(false) && value.hasattr("shape").unwrap_or(false) {
            as_list = value.call_method0("tolist").map_err(|e| e.to_string())?;
            &as_list
        } else {
            value
        };
    let list = value.cast::<PyList>().ok();
    let items: Vec<Bound<'_, PyAny>> = match list {
        Some(l) => l.iter().collect(),
        None if value.is_instance_of::<pyo3::types::PyTuple>() => value
            .try_iter()
            .map_err(|e| e.to_string())?
            .collect::<PyResult<_>>()
            .map_err(|e| e.to_string())?,
        None => {
            return Err(format!(
                "returned {}, not a list of graspsim.Rectangle or (x, y, angle_deg, h, w[, score])",
                short_repr(value)
            ))
        }
    };
    let mut grasps = Vec::with_capacity(items.len().min(k));
    for (i, item) in items.iter().enumerate() {
        let g = Rectangle::from_python(item, &format!("rectangle {}", i + 1))
            .map_err(|e| format!("returned an unusable rectangle: {}", e.value(item.py())))?;
        grasps.push(g);
    }
    grasps.truncate(k.max(1));
    Ok(grasps)
}

impl Detector for Callable {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        _seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        Python::attach(|py| {
            let frame = Py::new(py, Frame::of_input(input, self.max_opening_px))
                .map_err(|e| self.failed(exception_line(py, &e)))?;
            let returned = self
                .function
                .bind(py)
                .call1((frame,))
                .map_err(|e| self.failed(format!("raised {}", exception_line(py, &e))))?;
            let grasps = answered(&returned, k).map_err(|m| self.failed(m))?;
            Ok(Detection::since(started, grasps, 0, Vec::new()))
        })
    }
}
