//! Settles every scene of the given suites and lists those where an object was tipped off a
//! point or an edge, or that did not come to rest (the counts in docs/physics.md's settling
//! notes): `cargo run --release --example scan_settle -- scenes/*.toml`.
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};

fn main() -> anyhow::Result<()> {
    let cache = MeshCache::from_env();
    for path in std::env::args().skip(1) {
        let suite = Suite::load(std::path::Path::new(&path))?;
        let (mut tipped, mut moving) = (0, 0);
        for scene in &suite.scenes {
            let r = World::build(&suite, scene, &cache)?.settle(&suite.spec.physics);
            tipped += usize::from(!r.tipped.is_empty());
            moving += usize::from(!r.at_rest);
            if !r.tipped.is_empty() || !r.at_rest {
                println!(
                    "{path} {}: tipped {:?}, at rest {}, moving {:?}",
                    scene.name, r.tipped, r.at_rest, r.moving
                );
            }
        }
        println!(
            "{path}: {} scenes, {tipped} with an object tipped, {moving} not at rest",
            suite.scenes.len()
        );
    }
    Ok(())
}
