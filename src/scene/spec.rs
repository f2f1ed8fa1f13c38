//! The suite file: what a user writes in TOML, before validation.
//!
//! Every struct here denies unknown fields so that a typo (`sise_m`) is an error naming the field
//! rather than a silently ignored setting. Validation into the typed [`super::ObjectDef`] happens
//! in [`super::suite`], where the scene and object are known and can be named in the message.

use serde::{Deserialize, Serialize};

/// A whole suite file as parsed.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteSpec {
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub description: Option<String>,
    /// Gripper config (TOML), relative to the suite file.
    #[serde(default)]
    pub gripper: Option<String>,
    /// Cached ground truth (a Cornell-format folder), relative to the suite file.
    #[serde(default)]
    pub ground_truth: Option<String>,
    #[serde(default)]
    pub camera: CameraSpec,
    #[serde(default)]
    pub table: TableSpec,
    #[serde(default)]
    pub physics: PhysicsSpec,
    #[serde(default)]
    pub render: RenderSpec,
    #[serde(default)]
    pub trial: TrialSpec,
    /// How each executed grasp is sampled under a real robot's uncertainty (`run --samples`
    /// overrides it); none when absent.
    #[serde(default)]
    pub uncertainty: Option<UncertaintySpec>,
    /// Every object's `inertia` where it states none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<super::object::InertiaSource>,
    /// What a file states that graspsim cannot use (a missing material library or texture, a
    /// tensor no rigid body has, a likely placeholder tensor) is an error, not a warning.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub strict: bool,
    #[serde(default)]
    pub scenes: Vec<SceneSpec>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    #[serde(default, skip_serializing_if = "CameraModelSpec::is_orthographic")]
    pub model: CameraModelSpec,
    /// Image size (a preset's when left out).
    #[serde(default)]
    pub width_px: u32,
    #[serde(default)]
    pub height_px: u32,
    /// Ground sampling distance of the orthographic camera (a pinhole camera's follows from its
    /// focal length and height).
    #[serde(default = "default_m_per_px")]
    pub m_per_px: f32,
    /// World (x, y) under the image centre (a pinhole camera's optical centre is above it).
    pub center_m: [f32; 2],
    /// Height of the image plane (the pinhole) above the table; rays start there, so it bounds
    /// object height.
    pub height_m: f32,
    /// Pinhole intrinsics in pixels; `fov_deg` (horizontal) instead of `fx`/`fy`, the image centre
    /// for `cx`/`cy` when left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f32>,
    /// A pinhole camera's tilt from straight down (degrees, towards world +y); it then looks at
    /// `center_m` on the table from `height_m` above it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_deg: Option<f32>,
    /// Sensor noise; none when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseSpec>,
}

impl CameraSpec {
    /// The image size: as given, else the preset's.
    pub fn size_px(&self) -> [u32; 2] {
        match (self.width_px, self.height_px, self.model.preset()) {
            (0, 0, Some((_, size))) => size,
            (w, h, _) => [w, h],
        }
    }

    /// Pinhole intrinsics (fx, fy, cx, cy) in pixels: as given, else from `fov_deg` or the
    /// preset, the principal point at the image centre when not given; none for orthographic.
    pub fn intrinsics(&self) -> Option<[f32; 4]> {
        if self.model.is_orthographic() {
            return None;
        }
        let [w, h] = self.size_px();
        let preset = self.model.preset().map(|(k, _)| k);
        let from_fov = self
            .fov_deg
            .map(|f| w as f32 / 2.0 / (f.to_radians() / 2.0).tan());
        let fx = self.fx.or(from_fov).or(preset.map(|k| k[0])).unwrap_or(0.0);
        let fy = self
            .fy
            .or(self.fx)
            .or(from_fov)
            .or(preset.map(|k| k[1]))
            .unwrap_or(fx);
        let cx = self
            .cx
            .or(preset.map(|k| k[2]))
            .unwrap_or((w as f32 - 1.0) / 2.0);
        let cy = self
            .cy
            .or(preset.map(|k| k[3]))
            .unwrap_or((h as f32 - 1.0) / 2.0);
        Some([fx, fy, cx, cy])
    }

    /// Metres per pixel on the table top (a tilted camera's at the image centre, across the tilt).
    pub fn table_m_per_px(&self) -> f32 {
        match self.intrinsics() {
            Some([fx, ..]) => self.height_m / self.tilt_deg.unwrap_or(0.0).to_radians().cos() / fx,
            None => self.m_per_px,
        }
    }

    /// Why this camera cannot be built, if it cannot.
    pub fn check(&self) -> Result<(), (String, String)> {
        let [w, h] = self.size_px();
        if w == 0 || h == 0 || w > 8192 || h > 8192 {
            return Err((
                "camera".into(),
                format!("image size must be 1..8192 px, got {w}×{h}"),
            ));
        }
        if self.model == CameraModelSpec::Pinhole && self.fx.is_none() && self.fov_deg.is_none() {
            return Err((
                "camera".into(),
                "a pinhole camera needs `fx` (and optionally `fy`, `cx`, `cy`) or `fov_deg`".into(),
            ));
        }
        if let Some(t) = self.tilt_deg {
            if self.model.is_orthographic() {
                return Err((
                    "camera.tilt_deg".into(),
                    "a tilt needs `model = \"pinhole\"` or a preset".into(),
                ));
            }
            if !(t.is_finite() && t.abs() <= 60.0) {
                return Err((
                    "camera.tilt_deg".into(),
                    format!("must be within ±60°, got {t}"),
                ));
            }
        }
        if let Some(f) = self.fov_deg {
            if !(f > 1.0 && f < 170.0) {
                return Err((
                    "camera.fov_deg".into(),
                    format!("must be in (1, 170), got {f}"),
                ));
            }
        }
        if let Some([fx, fy, cx, cy]) = self.intrinsics() {
            for (v, name) in [(fx, "fx"), (fy, "fy")] {
                if !(v.is_finite() && v > 0.0) {
                    return Err((format!("camera.{name}"), format!("must be > 0, got {v}")));
                }
            }
            for (v, name) in [(cx, "cx"), (cy, "cy")] {
                if !v.is_finite() {
                    return Err((format!("camera.{name}"), "must be finite".into()));
                }
            }
        } else if [self.fx, self.fy, self.cx, self.cy, self.fov_deg]
            .iter()
            .any(|v| v.is_some())
        {
            return Err((
                "camera".into(),
                "intrinsics (fx, fy, cx, cy, fov_deg) need `model = \"pinhole\"` or a preset"
                    .into(),
            ));
        }
        if let Some(n) = &self.noise {
            for (v, name) in [
                (n.depth_sigma_at_1m_m, "depth_sigma_at_1m_m"),
                (n.depth_step_m, "depth_step_m"),
                (n.rgb_sigma, "rgb_sigma"),
                (n.exposure_jitter, "exposure_jitter"),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err((
                        format!("camera.noise.{name}"),
                        format!("must be ≥ 0, got {v}"),
                    ));
                }
            }
            if !(n.edge_jump_m > 0.0 && n.edge_jump_m.is_finite()) {
                return Err((
                    "camera.noise.edge_jump_m".into(),
                    format!("must be > 0, got {}", n.edge_jump_m),
                ));
            }
            if !(n.steep_deg > 0.0 && n.steep_deg <= 90.0) {
                return Err((
                    "camera.noise.steep_deg".into(),
                    format!("must be in (0, 90], got {}", n.steep_deg),
                ));
            }
            if n.exposure_jitter >= 1.0 {
                return Err((
                    "camera.noise.exposure_jitter".into(),
                    format!("must be below 1, got {}", n.exposure_jitter),
                ));
            }
        }
        Ok(())
    }
}

fn default_m_per_px() -> f32 {
    0.001
}

/// The camera's projection.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraModelSpec {
    /// Parallel rays straight down, `m_per_px` on the table: the paper's suites.
    #[default]
    Orthographic,
    /// Rays through a pinhole at `height_m` with the given intrinsics.
    Pinhole,
    /// Intel RealSense D435's colour stream at 640 × 480 (fx = fy = 615, cx = 320, cy = 240).
    RealsenseD435,
    /// Microsoft Kinect v1 at 640 × 480 (fx = fy = 525, cx = 319.5, cy = 239.5).
    KinectV1,
}

impl CameraModelSpec {
    pub fn is_orthographic(&self) -> bool {
        *self == CameraModelSpec::Orthographic
    }

    /// A preset's published intrinsics (fx, fy, cx, cy) and image size.
    pub fn preset(&self) -> Option<([f32; 4], [u32; 2])> {
        match self {
            CameraModelSpec::RealsenseD435 => Some(([615.0, 615.0, 320.0, 240.0], [640, 480])),
            CameraModelSpec::KinectV1 => Some(([525.0, 525.0, 319.5, 239.5], [640, 480])),
            _ => None,
        }
    }
}

/// Depth and colour noise of a real RGB-D sensor, drawn from the render seed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// σ of the depth error at 1 m; it grows with the square of the depth, as measured for
    /// structured-light and stereo sensors (Kinect v1: 1.4 mm at 1 m, Khoshelham & Elberink 2012).
    pub depth_sigma_at_1m_m: f32,
    /// Depth readings are rounded to this step.
    pub depth_step_m: f32,
    /// No depth where a neighbouring pixel's depth differs by more than this (silhouette edges,
    /// where structured light and stereo both lose the pattern).
    pub edge_jump_m: f32,
    /// No depth on faces turned further than this from the camera.
    pub steep_deg: f32,
    /// σ of per-pixel colour noise, as a fraction of full scale.
    pub rgb_sigma: f32,
    /// Exposure: each frame's brightness is scaled by a factor in 1 ± this.
    pub exposure_jitter: f32,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        NoiseSpec {
            depth_sigma_at_1m_m: 0.0014,
            depth_step_m: 0.001,
            edge_jump_m: 0.01,
            steep_deg: 75.0,
            rgb_sigma: 0.02,
            exposure_jitter: 0.1,
        }
    }
}

impl Default for CameraSpec {
    fn default() -> Self {
        // 224 px at 1 mm per pixel: a 22.4 cm field, the input size of the paper's detector
        // (§5.2) with objects of a few centimetres spanning tens of pixels.
        Self {
            model: CameraModelSpec::Orthographic,
            width_px: 224,
            height_px: 224,
            m_per_px: 0.001,
            center_m: [0.0, 0.0],
            height_m: 1.0,
            fx: None,
            fy: None,
            cx: None,
            cy: None,
            fov_deg: None,
            tilt_deg: None,
            noise: None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Extent of the table top in x and y.
    pub size_m: [f32; 2],
    pub thickness_m: f32,
    pub friction: f32,
    pub color: [f32; 3],
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            size_m: [0.6, 0.6],
            thickness_m: 0.04,
            friction: 0.8,
            color: [0.93, 0.93, 0.9],
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    pub dt_s: f32,
    /// Substeps of rapier's soft-constraint solver per step. With the fingers' rotations locked,
    /// 5–12 agree with PyBullet within a point on two cross-check sets; 7 with two stabilisation
    /// passes agreed best on both (96.6 / 97.6 %) at 1.2× the trial rate of 12 with one.
    pub solver_iterations: usize,
    pub pgs_iterations: usize,
    /// Stabilisation (unbiased) passes per solver iteration. A second pass: +1–2 points of
    /// agreement at 6–8 substeps on both cross-check sets; none lets the bias velocities through
    /// (agreement 66–76 %).
    pub stabilization_iterations: usize,
    /// Contact stiffness as a natural frequency. rapier's default (30 Hz) lets 50 g fingers sink
    /// ~25 mm into an object under grip force; 1 kHz keeps penetration sub-millimetre.
    pub contact_natural_frequency: f32,
    pub contact_damping_ratio: f32,
    /// The same for contacts with a fixed body (the table): rapier keeps a separate setting for
    /// them (60 Hz by default), and `contact_*` alone leaves the table soft. Measured on the
    /// PyBullet cross-check: 240 Hz +1.5 points of agreement over 60 Hz; 1 kHz −5 (standing
    /// prisms rock on a stiff table and walk into the fingers).
    pub static_contact_natural_frequency: f32,
    pub static_contact_damping_ratio: f32,
    /// Distance within which rapier makes speculative contacts. rapier's 2 cm kept objects
    /// placed at another simulator's resting pose moving by up to 35 mm; 2 mm: under 3 mm.
    pub prediction_distance_m: f32,
    /// Fastest speed at which penetration is pushed out. rapier's 3 m/s threw fingers and
    /// objects apart when a finger met an interior hull of a decomposed mesh (finger contact
    /// forces up to 1.7 kN under a 40 N motor); 0.2 m/s: +2 points of agreement.
    pub max_corrective_velocity_mps: f32,
    /// A polyhedron–box or hull–hull manifold (a finger pad or the table against an object's
    /// hull, two objects' hulls) that claims a penetration deeper than this is checked against
    /// the exact separating-axis depth and rebuilt along that axis where parry's is wrong
    /// (measured: EPA put a finger 17–38 mm inside thin VHACD parts it was 0.5 mm away from;
    /// +2.4 points of agreement at 8 iterations). 0 checks every penetrating manifold: +1.5
    /// points at four-fifths of the trial rate.
    pub exact_contact_check_m: f32,
    /// Merge manifolds of one pair that share a normal (rapier's default, a speed-up on compounds).
    pub contact_clustering: bool,
    /// Warm-start joint impulses like contacts.
    pub warmstart_joints: bool,
    /// `coulomb`: one friction cone per contact point; `simplified` (rapier's default): one per
    /// manifold plus a twist constraint.
    pub friction_model: FrictionModelSpec,
    /// Stale recycled contacts produced 100–300 N phantom forces in grip prototypes.
    pub contact_recycling: bool,
    /// rapier 0.36 skips friction in the bias (penetration-correction) pass by default; measured
    /// here, a 32-sided standing cylinder then rocks and walks across the table for ever. Solving
    /// friction in both passes lets it settle in under a second.
    pub friction_in_bias_pass: bool,
    /// Settling ends when every object is slower than these for `settle_quiet_s`.
    pub settle_linear_mps: f32,
    pub settle_angular_radps: f32,
    pub settle_quiet_s: f32,
    pub settle_max_s: f32,
    /// Objects still moving after this long get heavy damping until they stop (then none again).
    /// rapier leaves some objects rocking for ever (standing 32-sided cylinders with friction in
    /// the bias pass, some tilted hulls without); a real one would have stopped.
    pub settle_assist_after_s: f32,
    pub settle_assist_damping: f32,
    /// Height above the table at which generated objects are released.
    pub drop_height_m: f32,
    /// How two surfaces' friction coefficients meet (rapier's combine rules). `average`, the
    /// default, is rapier's and what every suite was labelled with; a pad at 1.0 on an object
    /// at 0.4 then grips at 0.7. PyBullet and MuJoCo multiply and take the larger respectively:
    /// set this (or the coefficients) so that the pair's coefficient is the one measured.
    #[serde(skip_serializing_if = "FrictionCombine::is_average")]
    pub friction_combine: FrictionCombine,
}

/// [`PhysicsSpec::friction_combine`].
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCombine {
    #[default]
    Average,
    Min,
    Multiply,
    Max,
}

impl FrictionCombine {
    /// Left out of the settings' hash at its default, so that ground truth labelled before the
    /// setting existed stays current.
    fn is_average(&self) -> bool {
        *self == FrictionCombine::Average
    }

    pub fn rule(self) -> rapier3d::prelude::CoefficientCombineRule {
        use rapier3d::prelude::CoefficientCombineRule as R;
        match self {
            FrictionCombine::Average => R::Average,
            FrictionCombine::Min => R::Min,
            FrictionCombine::Multiply => R::Multiply,
            FrictionCombine::Max => R::Max,
        }
    }
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            dt_s: 1.0 / 240.0,
            solver_iterations: 7,
            pgs_iterations: 1,
            stabilization_iterations: 2,
            contact_natural_frequency: 1000.0,
            contact_damping_ratio: 5.0,
            static_contact_natural_frequency: 240.0,
            static_contact_damping_ratio: 10.0,
            prediction_distance_m: 0.002,
            max_corrective_velocity_mps: 0.2,
            exact_contact_check_m: 0.0005,
            contact_clustering: true,
            warmstart_joints: false,
            friction_model: FrictionModelSpec::Simplified,
            contact_recycling: false,
            friction_in_bias_pass: true,
            settle_linear_mps: 0.005,
            settle_angular_radps: 0.05,
            settle_quiet_s: 0.25,
            settle_max_s: 5.0,
            settle_assist_after_s: 2.0,
            settle_assist_damping: 10.0,
            drop_height_m: 0.005,
            friction_combine: FrictionCombine::Average,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FrictionModelSpec {
    Simplified,
    Coulomb,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSpec {
    /// Direction towards the light (need not be normalised).
    pub light_dir: [f32; 3],
    /// Fraction of light that reaches surfaces facing away from the light.
    pub ambient: f32,
    /// Seeded domain randomisation: light direction, object colour jitter, table texture noise.
    pub randomize: bool,
    pub light_jitter: f32,
    pub color_jitter: f32,
    pub table_noise: f32,
}

impl Default for RenderSpec {
    fn default() -> Self {
        Self {
            light_dir: [0.3, 0.2, 1.0],
            ambient: 0.35,
            randomize: false,
            light_jitter: 0.3,
            color_jitter: 0.08,
            table_noise: 0.04,
        }
    }
}

/// The grasp trial's protocol (docs/scenes.md, `[trial]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrialSpec {
    /// The TCP starts this far above its grasp height.
    pub pregrasp_height_m: f32,
    pub descend_speed_mps: f32,
    /// On the way down, a contact force above this, or an object moved further than
    /// `approach_move_m`, fails the trial: a kinematic palm would otherwise crush or throw it.
    pub approach_force_n: f32,
    pub approach_move_m: f32,
    /// Fingertips go this far below the top of what the jaws sweep ...
    pub fingertip_depth_m: f32,
    /// ... or lower, to this fraction of the top's height: round and sloped objects are held at
    /// their widest (near half height), not squeezed out from above it.
    pub fingertip_height_fraction: f32,
    /// Fingertips stay this far above the table.
    pub table_clearance_m: f32,
    /// Time for the fingers to come to rest on the object after the target has closed.
    pub grip_settle_s: f32,
    pub lift_height_m: f32,
    pub lift_time_s: f32,
    pub hold_time_s: f32,
    /// Success: the object rose at least this much and touches both fingers.
    pub success_lift_m: f32,
    /// Optional shake during the hold: the palm swings sideways (world x) this far at `shake_hz`.
    pub shake_amplitude_m: f32,
    pub shake_hz: f32,
    /// The robot's height error in one sampled trial: the fingertips land this much above (or
    /// below) where the height rule puts them. Never read from a suite (a sample's draw sets it).
    #[serde(skip)]
    pub height_error_m: f32,
}

impl Default for TrialSpec {
    fn default() -> Self {
        Self {
            pregrasp_height_m: 0.10,
            descend_speed_mps: 0.1,
            approach_force_n: 1.0,
            approach_move_m: 0.005,
            fingertip_depth_m: 0.02,
            fingertip_height_fraction: 0.5,
            table_clearance_m: 0.003,
            grip_settle_s: 0.3,
            lift_height_m: 0.2,
            lift_time_s: 1.0,
            hold_time_s: 1.0,
            success_lift_m: 0.10,
            shake_amplitude_m: 0.0,
            shake_hz: 2.0,
            height_error_m: 0.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    pub name: String,
    /// Explicit objects.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// Procedural objects.
    #[serde(default)]
    pub generate: Vec<GenerateSpec>,
    /// Expands this table into that many scenes, `NAME-000`, `NAME-001`, …, each drawing its
    /// generated objects from its own seed (explicit objects repeat as written).
    #[serde(default)]
    pub repeat: Option<usize>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSpec {
    /// A procedural family; with `families` and `meshes`, the pool each object is drawn from.
    #[serde(default)]
    pub family: String,
    /// More families for the pool.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub families: Vec<String>,
    /// Mesh files (relative to the suite file) for the pool; drawn at scale 0.85 or 1.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<String>,
    #[serde(default = "one")]
    pub count: usize,
    /// Defaults to one derived from the suite seed and the scene's index.
    #[serde(default)]
    pub seed: Option<u64>,
    /// How the objects stand: `scattered` (apart, the default), `pile` (dropped one by one into
    /// a box over `region_m`, the box then removed) or `packed` (upright, side by side).
    #[serde(default)]
    pub arrangement: ArrangementSpec,
    /// Side of the square region a pile or packed arrangement fills (m).
    #[serde(default = "default_region_m")]
    pub region_m: f32,
    /// Every object at this density instead of its family's draw (kg/m³).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kgpm3: Option<f32>,
    /// Every object at this friction coefficient instead of its family's draw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f32>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrangementSpec {
    #[default]
    Scattered,
    Pile,
    Packed,
}

fn default_region_m() -> f32 {
    0.3
}

fn one() -> usize {
    1
}

/// One object as written. Which fields are needed depends on `shape`; see
/// [`super::ObjectDef::from_spec`].
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    #[serde(default)]
    pub name: Option<String>,
    /// `box`, `cylinder`, `capsule`, `sphere`, `hull`, `mesh` or `urdf`.
    pub shape: String,
    /// box: full extents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f32; 3]>,
    /// cylinder, capsule, sphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f32>,
    /// cylinder: full height; capsule: length of the straight part.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f32>,
    /// hull: points in the object frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points_m: Option<Vec<[f32; 3]>>,
    /// compound: boxes in the object frame (the non-convex family: L, T, U shapes, handles).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<Vec<super::object::BoxPart>>,
    /// mesh, urdf: file path, relative to the suite file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// mesh: uniform scale applied to the file's coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
    /// mesh: `vhacd` (convex decomposition, default) or `hull` (one convex hull).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision: Option<String>,
    /// Position on the table; z defaults to resting on the table (plus the drop height).
    #[serde(default)]
    pub x_m: f32,
    #[serde(default)]
    pub y_m: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_m: Option<f32>,
    #[serde(default)]
    pub yaw_deg: f32,
    #[serde(default)]
    pub pitch_deg: f32,
    #[serde(default)]
    pub roll_deg: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_kgpm3: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f32>,
    /// The centre of mass in the object's own frame, moved from where its shape puts it (a
    /// bottle's liquid low, a hammer's head), metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub com_offset_m: Option<[f32; 3]>,
    /// urdf: where its moments of inertia come from (`as_written`, `from_geometry`; default the
    /// stated tensor where a rigid body could have it, else the geometry's, with a warning).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<super::object::InertiaSource>,
}

/// A suite's `[uncertainty]`: a preset and any of its figures overridden, how many samples a
/// grasp gets and the p a robust grasp reaches (`trial::uncertainty` resolves it; a preset's
/// name is checked there, when a command samples). The command line's `--uncertainty` and
/// `--samples` override it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// `none`, `calibrated`, `typical` or `harsh` (default `none`: only the figures given).
    #[serde(default)]
    pub preset: Option<String>,
    #[serde(default)]
    pub samples: Option<usize>,
    #[serde(default)]
    pub robust_threshold: Option<f32>,
    pub grasp_xy_mm: Option<f32>,
    pub grasp_z_mm: Option<f32>,
    pub grasp_yaw_deg: Option<f32>,
    pub object_xy_mm: Option<f32>,
    pub object_yaw_deg: Option<f32>,
    pub friction_rel: Option<f32>,
    pub mass_rel: Option<f32>,
    pub force_rel: Option<f32>,
    pub speed_rel: Option<f32>,
}

impl UncertaintySpec {
    /// Its figures checked (the preset's name is checked where presets are known).
    pub fn check(&self) -> Result<(), (String, String)> {
        for (v, name) in [
            (self.grasp_xy_mm, "grasp_xy_mm"),
            (self.grasp_z_mm, "grasp_z_mm"),
            (self.grasp_yaw_deg, "grasp_yaw_deg"),
            (self.object_xy_mm, "object_xy_mm"),
            (self.object_yaw_deg, "object_yaw_deg"),
            (self.friction_rel, "friction_rel"),
            (self.mass_rel, "mass_rel"),
            (self.force_rel, "force_rel"),
            (self.speed_rel, "speed_rel"),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err((
                    format!("uncertainty.{name}"),
                    format!("must be a standard deviation (finite, not negative), got {v}"),
                ));
            }
        }
        if let Some(t) = self.robust_threshold.filter(|t| !(0.0..=1.0).contains(t)) {
            return Err((
                "uncertainty.robust_threshold".into(),
                format!("must lie in 0..=1, got {t}"),
            ));
        }
        if self.samples == Some(0) {
            return Err(("uncertainty.samples".into(), "must be at least 1".into()));
        }
        Ok(())
    }
}
