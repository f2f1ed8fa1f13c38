//! One scene through the pipeline, stage by stage (docs/architecture.md): [`prepare`] builds,
//! settles and renders it; a detector sees [`crate::detect::DetectInput::from_frame`] of the
//! frame and nothing else; [`execute`] carries a grasp out on a copy of the settled world;
//! [`judge`] decides what the scene's executed grasps add up to; [`record`] builds what a
//! recording holds of it. `run`, `label`, `try`, `bench` and `replay --verify` all go through
//! these functions, so a grasp labelled in one meets exactly the world it meets in the others.

pub mod clear;
pub mod execute;
pub mod judge;
pub mod prepare;
pub mod record;

pub use execute::{execute, execute_taped, execute_taped_in, Executed, Tape};
pub use judge::{judge, FaultedGrasp, Verdict};
pub use prepare::{prepare, PrepareError, Prepared};
