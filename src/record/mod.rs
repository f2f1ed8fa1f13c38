//! Stage 5's record: one MCAP file per run, scenes one after another on the log-time axis, every
//! channel in a Foxglove well-known schema (or JSON with a JSON schema) so the file plays back in
//! Foxglove without configuration.
//!
//! The file is written as `NAME.part` and renamed when finished; each scene is flushed as its own
//! chunk, so a killed run leaves a `.part` file whose finished scenes can still be read.

pub mod metadata;
pub mod read;
pub mod world;

pub use metadata::RunMetadata;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::messages::{
    CompressedImage, ImageAnnotations, Log, Point2, PointsAnnotation, RawImage, TextAnnotation,
    Timestamp,
};
use foxglove::Encode;
use serde::{Deserialize, Serialize};

use crate::grasp::{Grasp, RectScore};
use crate::physics::world::ObjectPose;
use crate::pso::TraceStep;
use crate::trial::{GraspPose, Outcome};
pub use world::{BodyGeometry, Snapshot};

/// The channels of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    CameraRgb,
    CameraDepth,
    Annotations,
    World,
    Tf,
    Pso,
    Trial,
    Log,
    /// Only in recordings of a pinhole camera (an orthographic one has no calibration).
    CameraCalibration,
}

impl Topic {
    pub const ALL: [Topic; 8] = [
        Topic::CameraRgb,
        Topic::CameraDepth,
        Topic::Annotations,
        Topic::World,
        Topic::Tf,
        Topic::Pso,
        Topic::Trial,
        Topic::Log,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::CameraRgb => "/camera/rgb",
            Topic::CameraDepth => "/camera/depth",
            Topic::Annotations => "/grasp/annotations",
            Topic::World => "/world",
            Topic::Tf => "/tf",
            Topic::Pso => "/pso",
            Topic::Trial => "/trial",
            Topic::Log => "/log",
            Topic::CameraCalibration => "/camera/calibration",
        }
    }

    /// (schema name, schema encoding, schema data, message encoding).
    fn schema(self) -> (String, String, Vec<u8>, String) {
        fn proto<T: Encode>() -> (String, String, Vec<u8>, String) {
            let s = T::get_schema().expect("well-known schemas have one");
            (
                s.name,
                s.encoding,
                s.data.into_owned(),
                T::get_message_encoding(),
            )
        }
        fn json<T: schemars::JsonSchema>(name: &str) -> (String, String, Vec<u8>, String) {
            let schema = serde_json::to_vec(&schemars::schema_for!(T)).expect("schema serialises");
            (name.into(), "jsonschema".into(), schema, "json".into())
        }
        match self {
            Topic::CameraRgb => proto::<CompressedImage>(),
            Topic::CameraDepth => proto::<RawImage>(),
            Topic::Annotations => proto::<ImageAnnotations>(),
            Topic::World => proto::<foxglove::messages::SceneUpdate>(),
            Topic::Tf => proto::<foxglove::messages::FrameTransforms>(),
            Topic::Pso => json::<PsoMessage>("graspsim.PsoIteration"),
            Topic::Trial => json::<TrialRecord>("graspsim.Trial"),
            Topic::Log => proto::<Log>(),
            Topic::CameraCalibration => proto::<foxglove::messages::CameraCalibration>(),
        }
    }
}

/// One executed grasp as `/trial` holds it: enough to tell what happened and to run it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrialRecord {
    pub suite: String,
    pub suite_sha256: String,
    pub scene: String,
    pub scene_index: usize,
    pub family: String,
    pub detector: String,
    /// 0 for the detector's best rectangle.
    pub rank: usize,
    /// The image rectangle, pixels (none for a grasp given in world coordinates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<Grasp>,
    /// Where the gripper went.
    pub grasp_world: GraspPose,
    pub outcome: Outcome,
    /// This rectangle against the ground-truth positives (none without a rectangle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rectangle: Option<RectScore>,
    /// Whether any executed grasp of the scene held.
    pub scene_success: bool,
    /// The settled scene the trial started from.
    pub settled_poses: Vec<ObjectPose>,
    /// Seed of the detector for this scene.
    pub detect_seed: u64,
    /// The attempt's place in a clearing round (0 first): each starts from the world the one
    /// before left, and `replay --verify` re-runs them in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attempt: Option<usize>,
    /// Under uncertainty: the grasp's samples after this nominal trial, each with its draw and
    /// outcome (what `replay --verify` re-runs), and the p they add up to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<crate::trial::uncertainty::Robustness>,
}

/// One iteration of the swarm on `/pso`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PsoMessage {
    pub scene: String,
    pub iteration: usize,
    #[serde(flatten)]
    pub step: TraceStep,
}

/// One trial's physics as sampled for `/world` and `/tf`.
#[derive(Debug, Clone)]
pub struct TrialTape {
    pub record: TrialRecord,
    pub bodies: Vec<BodyGeometry>,
    pub snapshots: Vec<Snapshot>,
}

/// Everything recorded of one scene, gathered by whoever ran it, written in suite order.
#[derive(Debug, Clone)]
pub struct SceneRecording {
    pub scene: String,
    pub rgb_png: Vec<u8>,
    pub width: u32,
    pub height: u32,
    /// Depth in metres from the camera, row-major; 0 where nothing was hit.
    pub depth_m: Vec<f32>,
    /// Ranked detections.
    pub detections: Vec<Grasp>,
    pub truth: Vec<Grasp>,
    pub pso: Vec<TraceStep>,
    pub detect_ms: f32,
    /// Lines for `/log`.
    pub log: Vec<String>,
    pub trials: Vec<TrialTape>,
    /// The camera, for `/camera/calibration` and its frame on `/tf` (pinhole cameras).
    pub camera: Option<crate::render::Camera>,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing MCAP {path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("reading {path}: {message}")]
    Read { path: PathBuf, message: String },
}

/// A file a recording carries: name, media type, bytes.
pub type Attachment = (String, String, Vec<u8>);

/// Sampling rate of `/world` and `/tf` through a trial, Hz.
pub const WORLD_HZ: f32 = 30.0;
/// Log time between swarm iterations on `/pso`.
const PSO_STEP_NS: u64 = 50_000_000;
/// Gap on the log-time axis between trials and between scenes.
const GAP_NS: u64 = 500_000_000;

/// Writes one recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<Topic, u16>,
    sequence: u32,
    cursor_ns: u64,
    part: PathBuf,
    path: PathBuf,
}

/// The file a recording is written to until it is finished.
pub fn part_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".part");
    PathBuf::from(p)
}

fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

impl Recorder {
    /// Starts `path` (as `path.part`): header, every channel, the metadata record and the
    /// attachments (name, media type, bytes).
    pub fn create(
        path: &Path,
        metadata: &RunMetadata,
        attachments: &[Attachment],
    ) -> Result<Recorder, RecordError> {
        let part = part_path(path);
        let io = |source| RecordError::Io {
            path: part.clone(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(&part).map_err(io)?;
        let mc = |source| RecordError::Mcap {
            path: part.clone(),
            source,
        };
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(format!("graspsim {}", crate::VERSION))
            .chunk_size(Some(4 << 20));
        let mut writer = options.create(BufWriter::new(file)).map_err(mc)?;
        let mut channels = BTreeMap::new();
        for t in Topic::ALL {
            let (name, enc, data, msg_enc) = t.schema();
            let schema = writer.add_schema(&name, &enc, &data).map_err(mc)?;
            let id = writer
                .add_channel(schema, t.name(), &msg_enc, &BTreeMap::new())
                .map_err(mc)?;
            channels.insert(t, id);
        }
        writer
            .write_metadata(&mcap::records::Metadata {
                name: metadata::NAME.into(),
                metadata: metadata.to_map(),
            })
            .map_err(mc)?;
        for (name, media_type, data) in attachments {
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: name.clone(),
                    media_type: media_type.clone(),
                    data: std::borrow::Cow::Borrowed(data),
                })
                .map_err(mc)?;
        }
        writer.flush().map_err(mc)?;
        Ok(Recorder {
            writer,
            channels,
            sequence: 0,
            cursor_ns: 0,
            part,
            path: path.to_path_buf(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.part.clone(),
            source,
        }
    }

    /// The channel of `topic`, added on first use for those not in [`Topic::ALL`].
    fn channel(&mut self, topic: Topic) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(&topic) {
            return Ok(id);
        }
        let (name, enc, data, msg_enc) = topic.schema();
        let schema = self
            .writer
            .add_schema(&name, &enc, &data)
            .map_err(|e| self.mcap_err(e))?;
        let id = self
            .writer
            .add_channel(schema, topic.name(), &msg_enc, &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(topic, id);
        Ok(id)
    }

    fn put(&mut self, topic: Topic, log_time: u64, data: &[u8]) -> Result<(), RecordError> {
        let channel_id = self.channel(topic)?;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.mcap_err(e))
    }

    fn put_msg<T: Encode>(&mut self, topic: Topic, t: u64, msg: &T) -> Result<(), RecordError> {
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut buf).expect("a Vec grows as needed");
        self.put(topic, t, &buf)
    }

    fn put_json<T: Serialize>(&mut self, topic: Topic, t: u64, v: &T) -> Result<(), RecordError> {
        let buf = serde_json::to_vec(v).expect("records serialise");
        self.put(topic, t, &buf)
    }

    /// A line on `/log` at the current end of the recording.
    pub fn log(&mut self, level: LogLevel, message: &str) -> Result<(), RecordError> {
        let t = self.cursor_ns;
        self.log_at(t, level, message)
    }

    fn log_at(&mut self, t: u64, level: LogLevel, message: &str) -> Result<(), RecordError> {
        let msg = Log {
            timestamp: Some(stamp(t)),
            level: level as i32,
            message: message.into(),
            name: "graspsim".into(),
            file: String::new(),
            line: 0,
        };
        self.put_msg(Topic::Log, t, &msg)
    }

    /// Appends one scene after the previous ones and flushes it to disk as its own chunk.
    pub fn write_scene(&mut self, s: &SceneRecording) -> Result<(), RecordError> {
        let t0 = self.cursor_ns;
        let image_stamp = stamp(t0);
        self.put_msg(
            Topic::CameraRgb,
            t0,
            &CompressedImage {
                timestamp: Some(image_stamp),
                frame_id: crate::render::CAMERA_FRAME.into(),
                data: s.rgb_png.clone().into(),
                format: "png".into(),
            },
        )?;
        let depth: Vec<u8> = s.depth_m.iter().flat_map(|d| d.to_le_bytes()).collect();
        self.put_msg(
            Topic::CameraDepth,
            t0,
            &RawImage {
                timestamp: Some(image_stamp),
                frame_id: crate::render::CAMERA_FRAME.into(),
                width: s.width,
                height: s.height,
                encoding: "32FC1".into(),
                step: 4 * s.width,
                data: depth.into(),
            },
        )?;
        if let Some(camera) = s.camera {
            if let Some(info) = camera.camera_info() {
                let f64s = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
                self.put_msg(
                    Topic::CameraCalibration,
                    t0,
                    &foxglove::messages::CameraCalibration {
                        timestamp: Some(image_stamp),
                        frame_id: info.frame_id.clone(),
                        width: info.width,
                        height: info.height,
                        distortion_model: info.distortion_model.clone(),
                        d: f64s(&info.d),
                        k: f64s(&info.k),
                        r: f64s(&info.r),
                        p: f64s(&info.p),
                    },
                )?;
                let (t, q) = camera.optical_frame();
                self.put_msg(
                    Topic::Tf,
                    t0,
                    &foxglove::messages::FrameTransforms {
                        transforms: vec![foxglove::messages::FrameTransform {
                            timestamp: Some(image_stamp),
                            parent_frame_id: world::WORLD_FRAME.into(),
                            child_frame_id: crate::render::CAMERA_FRAME.into(),
                            translation: Some(foxglove::messages::Vector3 {
                                x: t[0] as f64,
                                y: t[1] as f64,
                                z: t[2] as f64,
                            }),
                            rotation: Some(foxglove::messages::Quaternion {
                                x: q[0] as f64,
                                y: q[1] as f64,
                                z: q[2] as f64,
                                w: q[3] as f64,
                            }),
                        }],
                    },
                )?;
            }
        }
        self.put_msg(Topic::Annotations, t0, &annotations(s, image_stamp, None))?;
        for line in &s.log {
            self.log_at(t0, LogLevel::Info, &format!("{}: {line}", s.scene))?;
        }
        let mut t = t0;
        for (i, step) in s.pso.iter().enumerate() {
            t = t0 + (i as u64 + 1) * PSO_STEP_NS;
            let m = PsoMessage {
                scene: s.scene.clone(),
                iteration: i,
                step: step.clone(),
            };
            self.put_json(Topic::Pso, t, &m)?;
        }
        for tape in &s.trials {
            let start = t + GAP_NS;
            self.put_msg(
                Topic::Annotations,
                start,
                &annotations(s, image_stamp, Some((tape.record.rank, None))),
            )?;
            let mut end = start;
            for snap in &tape.snapshots {
                let at = start + (snap.t_s.max(0.0) as f64 * 1e9) as u64;
                let st = stamp(at);
                self.put_msg(
                    Topic::World,
                    at,
                    &world::scene_update(&tape.bodies, snap, st),
                )?;
                self.put_msg(
                    Topic::Tf,
                    at,
                    &world::frame_transforms(&tape.bodies, snap, st),
                )?;
                end = end.max(at);
            }
            let r = &tape.record;
            self.put_json(Topic::Trial, end, r)?;
            self.put_msg(
                Topic::Annotations,
                end,
                &annotations(s, image_stamp, Some((r.rank, Some(r.outcome.success)))),
            )?;
            let line = format!(
                "{}: grasp {} {} ({:?}), rectangle {}",
                s.scene,
                r.rank,
                if r.outcome.success { "held" } else { "failed" },
                r.outcome.reason,
                match r.rectangle {
                    Some(s) if s.pass => "pass",
                    Some(_) => "fail",
                    None => "none",
                },
            );
            let level = if r.outcome.success {
                LogLevel::Info
            } else {
                LogLevel::Warning
            };
            self.log_at(end, level, &line)?;
            t = end;
        }
        self.cursor_ns = t + GAP_NS;
        self.writer.flush().map_err(|e| self.mcap_err(e))
    }

    /// Writes the summary and moves the file to its name.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        drop(self.writer);
        std::fs::rename(&self.part, &self.path).map_err(|source| RecordError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.path)
    }
}

/// Scenes arrive from workers in any order; the recording takes them in suite order.
pub struct InOrder {
    next: usize,
    pending: BTreeMap<usize, Vec<SceneRecording>>,
    recorder: Recorder,
    error: Option<RecordError>,
}

impl InOrder {
    pub fn new(recorder: Recorder) -> InOrder {
        InOrder {
            next: 0,
            pending: BTreeMap::new(),
            recorder,
            error: None,
        }
    }

    /// Takes the scene at `position` (a clearing round's attempts, in order, are several
    /// recordings) and writes every scene now due.
    pub fn push(&mut self, position: usize, scene: Vec<SceneRecording>) {
        self.pending.insert(position, scene);
        while let Some(s) = self.pending.remove(&self.next) {
            for r in &s {
                self.write(r);
            }
            self.next += 1;
        }
    }

    fn write(&mut self, s: &SceneRecording) {
        if self.error.is_none() {
            if let Err(e) = self.recorder.write_scene(s) {
                self.error = Some(e);
            }
        }
    }

    /// Gives the recording up after a failed run: a file that holds no scene yet (a run that
    /// failed before its first) is removed; one with scenes stays as `NAME.part`, readable as a
    /// killed run's.
    pub fn abandon(self) {
        if self.next == 0 {
            let part = self.recorder.part.clone();
            drop(self.recorder);
            let _ = std::fs::remove_file(part);
        }
    }

    /// Writes what is left (scenes after a gap that an interruption left), then finishes the
    /// file; the first write error, if any, is the result.
    pub fn finish(mut self, closing_line: &str) -> Result<PathBuf, RecordError> {
        for r in std::mem::take(&mut self.pending).into_values().flatten() {
            self.write(&r);
        }
        if let Some(e) = self.error {
            return Err(e);
        }
        self.recorder.log(LogLevel::Info, closing_line)?;
        self.recorder.finish()
    }
}

/// Foxglove's log levels.
#[derive(Debug, Clone, Copy)]
pub enum LogLevel {
    Info = 2,
    Warning = 3,
    Error = 4,
}

const TRUTH_COLOR: [f32; 4] = [0.1, 0.55, 1.0, 0.8];
const DETECTED_COLOR: [f32; 4] = [1.0, 0.85, 0.1, 0.9];
const EXECUTING_COLOR: [f32; 4] = [1.0, 0.0, 1.0, 1.0];
const HELD_COLOR: [f32; 4] = [0.1, 0.9, 0.2, 1.0];
const FAILED_COLOR: [f32; 4] = [1.0, 0.15, 0.1, 1.0];

fn rectangle(g: &Grasp, c: [f32; 4], thickness: f64, stamp: Timestamp) -> PointsAnnotation {
    PointsAnnotation {
        timestamp: Some(stamp),
        // LINE_LOOP
        r#type: 2,
        points: g
            .corners()
            .iter()
            .map(|p| Point2 {
                x: p[0] as f64,
                y: p[1] as f64,
            })
            .collect(),
        outline_color: Some(world::fg_color(c)),
        outline_colors: Vec::new(),
        fill_color: None,
        thickness,
        metadata: Vec::new(),
    }
}

/// Ground truth (blue, thin), detections ranked (yellow, numbered), and the executed one
/// (magenta while it runs, then green if it held, red if not).
fn annotations(
    s: &SceneRecording,
    stamp: Timestamp,
    executed: Option<(usize, Option<bool>)>,
) -> ImageAnnotations {
    let mut a = ImageAnnotations {
        timestamp: Some(stamp),
        ..Default::default()
    };
    for g in &s.truth {
        a.points.push(rectangle(g, TRUTH_COLOR, 1.0, stamp));
    }
    for (rank, g) in s.detections.iter().enumerate() {
        let (c, w) = match executed {
            Some((r, None)) if r == rank => (EXECUTING_COLOR, 3.0),
            Some((r, Some(true))) if r == rank => (HELD_COLOR, 3.0),
            Some((r, Some(false))) if r == rank => (FAILED_COLOR, 3.0),
            _ => (DETECTED_COLOR, 2.0),
        };
        a.points.push(rectangle(g, c, w, stamp));
        a.texts.push(TextAnnotation {
            timestamp: Some(stamp),
            position: Some(Point2 {
                x: g.x as f64,
                y: g.y as f64,
            }),
            text: format!("{rank}"),
            font_size: 10.0,
            text_color: Some(world::fg_color(c)),
            background_color: Some(world::fg_color([0.0, 0.0, 0.0, 0.5])),
            metadata: Vec::new(),
        });
    }
    a
}
