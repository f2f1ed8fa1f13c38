//! Stage 1, the scene: suites of scenes in TOML, the objects in them (primitives, hulls, meshes
//! and their materials, object URDFs), object families and clutter arrangements: what is on the
//! table, described. How it moves, the rapier world it is built into and settles in, is
//! the `physics` module's (`World::build` takes a [`Suite`] and a [`Scene`]).

pub mod clutter;
pub mod family;
pub mod mesh;
pub mod object;
pub mod spec;
pub mod suite;
pub mod urdf_object;

use std::path::PathBuf;

pub use mesh::MeshCache;
pub use object::{ObjectDef, Shape};
pub use spec::{
    CameraModelSpec, CameraSpec, NoiseSpec, ObjectSpec, PhysicsSpec, RenderSpec, SuiteSpec,
    TableSpec,
};
pub use suite::{Scene, Suite};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Toml { path: PathBuf, message: String },
    #[error("{}: {context}: {message}", path.display())]
    Invalid {
        path: PathBuf,
        context: String,
        message: String,
    },
    #[error("mesh {}: {message}", path.display())]
    Mesh { path: PathBuf, message: String },
    #[error("URDF {}: {message}", path.display())]
    Urdf { path: PathBuf, message: String },
    #[error("{0}")]
    Geometry(String),
    #[error("{}: no scene named or numbered {selector:?} (the suite has {count}; `graspsim scenes` lists them)", path.display())]
    NoSuchScene {
        path: PathBuf,
        selector: String,
        count: usize,
    },
}
