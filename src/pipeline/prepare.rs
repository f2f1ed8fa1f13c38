//! Stage 1 and 2 for one scene: build the world, settle it, render it with the scene's seed.

use crate::physics::SettleReport;
use crate::physics::World;
use crate::render::{self, Camera, Frame};
use crate::scene::suite::Scene;
use crate::scene::{MeshCache, SceneError, Suite};

#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error(transparent)]
    Build(#[from] SceneError),
    #[error("objects fell off the table while settling: {}", .0.join(", "))]
    FellOff(Vec<String>),
    #[error("the simulation blew up while settling: {}", .0.join(", "))]
    BlewUp(Vec<String>),
}

/// A settled, rendered scene ready for trials.
pub struct Prepared {
    pub world: World,
    pub settle: SettleReport,
    pub frame: Frame,
    pub camera: Camera,
    pub render_seed: u64,
}

impl Prepared {
    /// Why the scene cannot be trusted although it was prepared: it did not come to rest before
    /// the trial (its grasps would meet a moving scene).
    pub fn not_at_rest(&self) -> Option<String> {
        (!self.settle.at_rest).then(|| {
            format!(
                "the scene did not come to rest before the trial (still moving: {})",
                self.settle.moving.join(", ")
            )
        })
    }

    /// One line for logs: how settling went.
    pub fn settle_line(&self) -> String {
        let s = &self.settle;
        format!(
            "{} object(s) settled in {:.2} s{}{}{}{}{}",
            self.world.objects.len(),
            s.time_s,
            if s.at_rest { "" } else { " (still moving)" },
            if s.assisted { " (damped)" } else { "" },
            if s.unclustered {
                " (contacts solved part by part)"
            } else {
                ""
            },
            if s.tipped.is_empty() {
                String::new()
            } else {
                format!(" ({} tipped off a point or an edge)", s.tipped.join(", "))
            },
            if self.world.left_out.is_empty() {
                String::new()
            } else {
                format!(
                    " ({} left out of the arrangement)",
                    self.world.left_out.join(", ")
                )
            }
        )
    }
}

/// The render seed of a scene: the suite's seed mixed with the scene's index.
pub fn render_seed(suite: &Suite, scene: &Scene) -> u64 {
    crate::util::mix_seed(suite.spec.seed, scene.index as u64)
}

/// Builds and settles a scene and renders it with `seed` (default: [`render_seed`]). A scene whose
/// objects fell off the table or blew up is an error naming them: what happens on it would describe
/// a different scene.
pub fn prepare(
    suite: &Suite,
    scene: &Scene,
    cache: &MeshCache,
    seed: Option<u64>,
) -> Result<Prepared, PrepareError> {
    let mut world = World::build(suite, scene, cache)?;
    let settle = world.settle(&suite.spec.physics);
    if !settle.fell_off.is_empty() {
        return Err(PrepareError::FellOff(settle.fell_off.clone()));
    }
    if !settle.unstable.is_empty() {
        return Err(PrepareError::BlewUp(settle.unstable.clone()));
    }
    world.update_queries();
    let camera = Camera::from(&suite.spec.camera);
    let render_seed = seed.unwrap_or_else(|| render_seed(suite, scene));
    let frame = render::render(
        &world,
        &camera,
        &suite.spec.render,
        suite.spec.camera.noise.as_ref(),
        render_seed,
    );
    Ok(Prepared {
        world,
        settle,
        frame,
        camera,
        render_seed,
    })
}
