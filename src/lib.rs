//! graspsim: validate robotic grasps in simulation.
//!
//! The modules follow the pipeline: [`scene`] describes what is on the table, [`physics`] builds
//! it into a rapier world and settles it, [`render`] images it,
//! [`grasp`] holds the rectangles detectors propose and the metric that scores them, and
//! [`cornell`] reads and writes labelled datasets in the Cornell format, [`gripper`] and [`trial`]
//! carry a grasp out in physics, and [`label`] makes ground truth from such trials.

pub mod bench;
pub mod cornell;
pub mod detect;
pub mod draw;
pub mod eval;
pub mod grasp;
pub mod gripper;
pub mod image_io;
pub mod label;
pub mod model;
pub mod physics;
pub mod pipeline;
pub mod pso;
pub mod record;
pub mod render;
pub mod replay;
pub mod run;
pub mod scene;
pub mod train;
pub mod trial;
pub mod util;

/// The graspsim version, recorded in every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
