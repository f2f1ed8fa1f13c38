//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};

use graspsim::gripper::Gripper;
use graspsim::scene::MeshCache;

/// A path inside the repository.
#[allow(dead_code)] // not every test file needs it
pub fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The bundled parallel-jaw gripper.
#[allow(dead_code)]
pub fn gripper() -> Gripper {
    Gripper::load(
        &repo("robots/parallel_jaw.toml"),
        &[],
        &MeshCache::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}
