//! Images to numpy and rectangles from Python: [`Frame`] (one rendered view: RGB, depth, the
//! camera) and [`Rectangle`] (the paper's 5-D grasp rectangle, in pixels).

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use graspsim::grasp::{Grasp, GraspPose};
use graspsim::pipeline::Prepared;
use graspsim::render::{self, Camera};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyTuple};

use crate::{error, refuse};

/// A grasp rectangle in image pixels: centre (x, y), angle (degrees, anticlockwise in the image,
/// which is anticlockwise about world +z), jaw size h and opening w, and the detector's score.
#[pyclass(module = "graspsim", get_all, set_all)]
#[derive(Clone, Copy, Debug)]
pub struct Rectangle {
    pub x: f32,
    pub y: f32,
    pub angle_deg: f32,
    pub h: f32,
    pub w: f32,
    pub score: Option<f32>,
}

#[pymethods]
impl Rectangle {
    #[new]
    #[pyo3(signature = (x, y, angle_deg, h, w, score=None))]
    fn new(x: f32, y: f32, angle_deg: f32, h: f32, w: f32, score: Option<f32>) -> PyResult<Self> {
        let r = Rectangle {
            x,
            y,
            angle_deg,
            h,
            w,
            score,
        };
        r.checked("Rectangle").map(|_| r)
    }

    fn __repr__(&self) -> String {
        let score = self.score.map_or(String::new(), |s| format!(", score={s}"));
        format!(
            "Rectangle(x={}, y={}, angle_deg={}, h={}, w={}{score})",
            self.x, self.y, self.angle_deg, self.h, self.w
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.extract::<Rectangle>().is_ok_and(|o| {
            (o.x, o.y, o.angle_deg, o.h, o.w, o.score)
                == (self.x, self.y, self.angle_deg, self.h, self.w, self.score)
        })
    }

    /// `(x, y, angle_deg, h, w, score)`.
    #[allow(clippy::wrong_self_convention)] // pyo3 methods take &self
    fn to_tuple(&self) -> (f32, f32, f32, f32, f32, Option<f32>) {
        (self.x, self.y, self.angle_deg, self.h, self.w, self.score)
    }
}

impl Rectangle {
    pub fn from_grasp(g: &Grasp) -> Rectangle {
        Rectangle {
            x: g.x,
            y: g.y,
            angle_deg: g.theta_deg,
            h: g.h,
            w: g.w,
            score: g.score,
        }
    }

    /// The library's rectangle, checked as the external protocol checks an answer: every field
    /// finite, the opening and the jaw above 0.
    pub fn checked(&self, what: &str) -> PyResult<Grasp> {
        let angle = ("angle_deg", self.angle_deg);
        if let Some(p) = graspsim::grasp::rectangle_problem(self.x, self.y, angle, self.h, self.w) {
            return Err(refuse(format!("{what}: {p}")));
        }
        if self.score.is_some_and(|s| !s.is_finite()) {
            return Err(refuse(format!("{what}: the score must be a finite number")));
        }
        let mut g = Grasp::new(self.x, self.y, self.angle_deg, self.h, self.w);
        g.score = self.score;
        Ok(g)
    }

    /// A `Rectangle`, or a tuple or list `(x, y, angle_deg, h, w[, score])`, as a checked
    /// rectangle; `what` names it in the error.
    pub fn from_python(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Grasp> {
        if let Ok(r) = value.extract::<Rectangle>() {
            return r.checked(what);
        }
        let fields: Vec<f32> = value.extract().map_err(|_| {
            refuse(format!(
                "{what}: expected a graspsim.Rectangle or (x, y, angle_deg, h, w[, score]) \
                 numbers, got {}",
                short_repr(value)
            ))
        })?;
        match fields.as_slice() {
            &[x, y, angle_deg, h, w] | &[x, y, angle_deg, h, w, _] => Rectangle {
                x,
                y,
                angle_deg,
                h,
                w,
                score: fields.get(5).copied(),
            }
            .checked(what),
            _ => Err(refuse(format!(
                "{what}: expected 5 or 6 numbers (x, y, angle_deg, h, w[, score]), got {}",
                fields.len()
            ))),
        }
    }
}

/// Keys a 6-DoF grasp pose is written with: refused by name rather than as unknown fields.
const SIX_DOF_KEYS: [&str; 8] = [
    "pitch_deg",
    "roll_deg",
    "approach",
    "orientation",
    "orientation_xyzw",
    "quaternion",
    "rotation",
    "pose",
];

/// What an object looks like to a person reading an error: its repr, cut short.
pub fn short_repr(value: &Bound<'_, PyAny>) -> String {
    let r = value
        .repr()
        .map_or_else(|_| "an object".to_string(), |r| r.to_string());
    if r.chars().count() > 80 {
        format!("{}…", r.chars().take(80).collect::<String>())
    } else {
        r
    }
}

/// Where a frame's pixels live: in a settled scene (no copy), or copied out of a detector's
/// input.
enum Pixels {
    Scene(Arc<Prepared>),
    Own(render::Frame),
}

/// One view of a settled scene: `rgb` (H × W × 3 uint8), `depth` (H × W float32, metres from
/// the camera plane, 0 where nothing was hit), `camera` (its mapping: projection, size, K for a
/// pinhole, pose). Each array is copied once, on first use, and is then the same array.
#[pyclass(module = "graspsim", frozen)]
pub struct Frame {
    pixels: Pixels,
    /// The gripper's stroke in this frame's pixels (what the built-in detectors bound openings
    /// by).
    pub max_opening_px: f32,
    rgb: OnceLock<Py<PyAny>>,
    depth: OnceLock<Py<PyAny>>,
}

impl Frame {
    pub fn of_scene(prepared: Arc<Prepared>, max_opening_px: f32) -> Frame {
        Frame::with(Pixels::Scene(prepared), max_opening_px)
    }

    /// A detector's view: what [`graspsim::detect::DetectInput`] carries, without the instance
    /// mask (detectors never see it: it is all 0 here).
    pub fn of_input(input: &graspsim::detect::DetectInput, max_opening_px: f32) -> Frame {
        let (w, h) = input.rgb.dimensions();
        let camera = input.camera.unwrap_or(Camera {
            width_px: w,
            height_px: h,
            m_per_px: 1.0,
            center_m: [0.0, 0.0],
            height_m: 1.0,
            intrinsics: None,
            tilt_deg: 0.0,
        });
        let n = (w * h) as usize;
        let frame = render::Frame {
            camera,
            rgb: input.rgb.clone(),
            depth_m: input
                .depth
                .map_or_else(|| vec![0.0; n], |(d, _)| d.to_vec()),
            mask: vec![0; n],
        };
        Frame::with(Pixels::Own(frame), max_opening_px)
    }

    fn with(pixels: Pixels, max_opening_px: f32) -> Frame {
        Frame {
            pixels,
            max_opening_px,
            rgb: OnceLock::new(),
            depth: OnceLock::new(),
        }
    }

    pub fn frame(&self) -> &render::Frame {
        match &self.pixels {
            Pixels::Scene(p) => &p.frame,
            Pixels::Own(f) => f,
        }
    }
}

/// A numpy array over one copy of `bytes`, of `dtype` and `shape`.
pub fn numpy_array<'py>(
    py: Python<'py>,
    bytes: &[u8],
    dtype: &str,
    shape: &Bound<'py, PyTuple>,
) -> PyResult<Bound<'py, PyAny>> {
    let buffer = PyByteArray::new(py, bytes);
    py.import("numpy")?
        .call_method1("frombuffer", (buffer, dtype))?
        .call_method1("reshape", (shape,))
}

#[pymethods]
impl Frame {
    /// The colour image, H × W × 3 uint8.
    #[getter]
    fn rgb(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        if let Some(a) = self.rgb.get() {
            return Ok(a.clone_ref(py));
        }
        let f = self.frame();
        let shape = PyTuple::new(py, [f.rgb.height() as usize, f.rgb.width() as usize, 3])?;
        let a = numpy_array(py, f.rgb.as_raw(), "uint8", &shape)?.unbind();
        Ok(self.rgb.get_or_init(|| a).clone_ref(py))
    }

    /// Depth in metres, H × W float32: distance from the camera plane along its axis (the table
    /// top reads the camera's `height_m` looking straight down); 0 where a ray hit nothing.
    #[getter]
    fn depth(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        if let Some(a) = self.depth.get() {
            return Ok(a.clone_ref(py));
        }
        let f = self.frame();
        let shape = PyTuple::new(
            py,
            [f.camera.height_px as usize, f.camera.width_px as usize],
        )?;
        let bytes: &[u8] = bytemuck::cast_slice(&f.depth_m);
        let a = numpy_array(py, bytes, "float32", &shape)?.unbind();
        Ok(self.depth.get_or_init(|| a).clone_ref(py))
    }

    /// The camera: `projection` ("orthographic" or "pinhole"), `width_px`, `height_px`,
    /// `m_per_px` (on the table plane), `center_m`, `height_m`, `tilt_deg`, `K` (3 × 3, pinhole
    /// only, else None), and the optical frame's `position` and `orientation_xyzw` in the world
    /// (ROS's optical convention). The keys the external protocol's `camera` has are the same.
    #[getter]
    fn camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        camera_dict(py, &self.frame().camera)
    }

    #[getter]
    fn width(&self) -> u32 {
        self.frame().camera.width_px
    }

    #[getter]
    fn height(&self) -> u32 {
        self.frame().camera.height_px
    }

    /// The gripper's stroke in pixels: no built-in detector opens wider.
    #[getter]
    fn max_opening_px(&self) -> f32 {
        self.max_opening_px
    }

    /// Where the gripper goes for `rect` (a Rectangle or `(x, y, angle_deg, h, w)`): through the
    /// depth under its centre, as `try` and `run` convert it. A dict `x_m`, `y_m`, `yaw_deg`,
    /// `opening_m`, which `Scene.try_grasp` takes.
    fn rectangle_to_world<'py>(
        &self,
        py: Python<'py>,
        rect: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let g = Rectangle::from_python(rect, "rectangle_to_world")?;
        crate::to_python(py, &self.frame().grasp_pose(&g))
    }

    /// Writes `rgb.png`, `depth.png` (16-bit, 0.1 mm), `mask.png` and `camera.json` into `dir`,
    /// as `graspsim render` does.
    fn write(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        py.detach(|| self.frame().write_dir(&dir)).map_err(error)
    }

    fn __repr__(&self) -> String {
        let c = &self.frame().camera;
        format!(
            "Frame({} × {} px, {}, {:.2} mm/px)",
            c.width_px,
            c.height_px,
            projection(c),
            c.m_per_px * 1000.0
        )
    }
}

fn projection(c: &Camera) -> &'static str {
    if c.intrinsics.is_some() {
        "pinhole"
    } else {
        "orthographic"
    }
}

/// The camera as [`Frame::camera`] describes it.
pub fn camera_dict<'py>(py: Python<'py>, c: &Camera) -> PyResult<Bound<'py, PyAny>> {
    let d = crate::to_python(py, c)?;
    let dict = d.cast::<PyDict>()?;
    dict.set_item("projection", projection(c))?;
    dict.set_item("tilt_deg", c.tilt_deg)?;
    let k = c.intrinsics.map(|k| {
        [
            [k.fx as f64, 0.0, k.cx as f64],
            [0.0, k.fy as f64, k.cy as f64],
            [0.0, 0.0, 1.0],
        ]
    });
    match k {
        Some(k) => dict.set_item("K", py.import("numpy")?.call_method1("array", (k,))?)?,
        None => dict.set_item("K", py.None())?,
    }
    let (position, orientation) = c.optical_frame();
    dict.set_item("position", position.to_vec())?;
    dict.set_item("orientation_xyzw", orientation.to_vec())?;
    Ok(d)
}

/// A world grasp from Python: a dict with `x_m`, `y_m`, `yaw_deg`, `opening_m` (and optionally
/// `fingertip_z_m`), or a tuple `(x_m, y_m, yaw_deg, opening_m)`.
pub fn world_grasp(value: &Bound<'_, PyAny>) -> PyResult<GraspPose> {
    if let Ok(d) = value.cast::<PyDict>() {
        // A slanted grasp tried as a top-down one would be silently wrong.
        for key in SIX_DOF_KEYS {
            if d.contains(key)? {
                return Err(refuse(format!(
                    "a world grasp: {key:?} describes a 6-DoF pose, and from Python graspsim \
                     takes top-down grasps (x_m, y_m, yaw_deg, opening_m[, fingertip_z_m]), the \
                     hand coming straight down, or a grasp frame as `frame` = {{z_m, rotation \
                     (x, y, z, w)}} with x_m, y_m (docs/grasp-frames.md); `graspsim try --pose` \
                     and `trials` lines take 4 × 4 poses in the datasets' conventions"
                )));
            }
        }
        return crate::from_python(value, "a world grasp");
    }
    let v: Vec<f32> = value.extract().map_err(|_| {
        refuse(format!(
            "expected a Rectangle, a dict x_m/y_m/yaw_deg/opening_m or 4 numbers, got {}",
            short_repr(value)
        ))
    })?;
    match v.as_slice() {
        &[x_m, y_m, yaw_deg, opening_m] => Ok(GraspPose {
            x_m,
            y_m,
            yaw_deg,
            opening_m,
            fingertip_z_m: None,
            frame: None,
        }),
        _ => Err(refuse(format!(
            "a world grasp is 4 numbers (x_m, y_m, yaw_deg, opening_m), got {}",
            v.len()
        ))),
    }
}
