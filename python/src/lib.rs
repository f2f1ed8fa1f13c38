//! graspsim from Python: the extension module behind the `graspsim` package. Each submodule wraps
//! one stage of the library (the pipeline's folders): [`suite`] settles scenes and tries grasps,
//! [`frame`] hands images to numpy, [`detector`] runs the built-in detectors and Python callables,
//! [`job`] runs, merges and replays whole suites. The physics runs with the GIL released.

mod detector;
mod frame;
mod job;
mod suite;

use std::sync::OnceLock;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyModule;

pyo3::create_exception!(
    graspsim,
    Error,
    PyValueError,
    "What graspsim refused or could not do, with its message (the file, the scene, the field)."
);

/// An error of the library as a `graspsim.Error`, its causes appended as the CLI prints them.
pub(crate) fn error(e: impl std::fmt::Display + AsErrorSource) -> PyErr {
    let mut message = e.to_string();
    let mut source = e.as_source();
    while let Some(s) = source {
        let line = s.to_string();
        if !message.contains(&line) {
            message = format!("{message}: {line}");
        }
        source = s.source();
    }
    Error::new_err(message)
}

/// The error chain of anything graspsim returns (a plain message has none).
pub(crate) trait AsErrorSource {
    fn as_source(&self) -> Option<&(dyn std::error::Error + 'static)>;
}

impl<E: std::error::Error + 'static> AsErrorSource for E {
    fn as_source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source()
    }
}

/// A message of our own as a `graspsim.Error`.
pub(crate) fn refuse(message: impl Into<String>) -> PyErr {
    Error::new_err(message.into())
}

/// The decomposition cache the CLI uses (`$GRASPSIM_CACHE`, else the user's cache folder), so
/// a mesh decomposed by either is decomposed once.
pub(crate) fn cache() -> &'static graspsim::scene::MeshCache {
    static CACHE: OnceLock<graspsim::scene::MeshCache> = OnceLock::new();
    CACHE.get_or_init(graspsim::scene::MeshCache::from_env)
}

/// A serialisable value as the Python object `json.loads` makes of it (dicts, lists, numbers).
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(error)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object (dict, list) as a value of ours, through JSON.
pub(crate) fn from_python<T: serde::de::DeserializeOwned>(
    value: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<T> {
    let py = value.py();
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("allow_nan", false)?;
    let text: String = match py
        .import("json")?
        .call_method("dumps", (value,), Some(&kwargs))
    {
        Ok(t) => t.extract()?,
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) => {
            return Err(refuse(format!(
                "{what}: {} holds NaN or infinity, which is no number graspsim can use",
                frame::short_repr(value)
            )))
        }
        Err(e) => return Err(e),
    };
    // serde's message without its position in the JSON text, which the caller never wrote.
    serde_json::from_str(&text).map_err(|e| {
        let message = e.to_string();
        let message = match message.rfind(" at line ") {
            Some(i) => message[..i].to_string(),
            None => message,
        };
        refuse(format!("{what}: {message}"))
    })
}

/// A rayon pool of `jobs` workers (None: one per core), as the CLI's `--jobs`.
pub(crate) fn pool(jobs: Option<usize>) -> PyResult<rayon::ThreadPool> {
    if jobs == Some(0) {
        return Err(refuse("jobs must be at least 1 (or None: one per core)"));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| refuse(format!("cannot start worker threads: {e}")))
}

#[pymodule]
fn _graspsim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("__version__", graspsim::VERSION)?;
    m.add_class::<frame::Rectangle>()?;
    m.add_class::<frame::Frame>()?;
    m.add_class::<suite::Suite>()?;
    m.add_class::<suite::Scene>()?;
    m.add_class::<suite::Outcome>()?;
    m.add_class::<job::Recording>()?;
    m.add_function(wrap_pyfunction!(detector::detect, m)?)?;
    m.add_function(wrap_pyfunction!(job::run, m)?)?;
    m.add_function(wrap_pyfunction!(job::merge, m)?)?;
    m.add_function(wrap_pyfunction!(job::trials, m)?)?;
    Ok(())
}
