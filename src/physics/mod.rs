//! How a scene's bodies move and touch: the rapier world a scene is built into, settling under
//! gravity, contact generation with its exact checks, mass properties, and the integration
//! parameters every world steps with. `scene` describes what is on the table; this module makes
//! it move. The border and why it runs here: docs/architecture.md.
//!
//! Errors here are about what a scene's files say (an object too small, a tensor no body has), so
//! they are the scene's: [`SceneError`](crate::scene::SceneError), naming the file and the object.

pub mod arrange;
pub mod body;
pub mod contact;
mod hull_faces;
pub mod integration;
pub mod mass;
mod sat;
pub mod settle;
pub mod world;

pub use body::{describe, CheckedObject};
pub use settle::SettleReport;
pub use world::{ObjectPose, World};
