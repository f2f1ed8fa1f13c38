//! Steps one scene's world from its drop and prints, every 0.1 s, each object's speed and its
//! table contacts (point, depth) — to see why a scene does not come to rest.
//!
//! `cargo run --release --example settle_watch -- SUITE SCENE [SECONDS]`
use anyhow::bail;
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (suite_path, scene_name, secs) = match &args[..] {
        [s, n] => (s, n, 3.0),
        [s, n, t] => (s, n, t.parse()?),
        _ => bail!("usage: settle_watch SUITE SCENE [SECONDS]"),
    };
    let suite = Suite::load(Path::new(suite_path))?;
    let scene = suite.scene(scene_name)?;
    let mut world = World::build(&suite, scene, &MeshCache::from_env())?;
    let dt = world.physics.integration_parameters.dt;
    let every = (0.1 / dt).round() as usize;
    for k in 0..(secs / dt) as usize {
        world.step();
        if k % every != 0 {
            continue;
        }
        for (i, o) in world.objects.iter().enumerate() {
            let b = &world.physics.bodies[o.body];
            let p = world.object_pose(i);
            println!(
                "t {:.2} obj {i} z {:.4} v {:.4} w {:.3} up {:?}",
                world.time_s,
                p.translation.z,
                b.linvel().length(),
                b.angvel().length(),
                (p.rotation * rapier3d::math::Vector::Z)
            );
            for &c in b.colliders() {
                for pair in world.physics.narrow_phase.contact_pairs_with(c) {
                    let c1 = &world.physics.colliders[pair.collider1];
                    for m in pair.manifolds() {
                        for pt in &m.points {
                            if pt.dist < 0.001 {
                                let w = c1.position().transform_point(pt.local_p1);
                                println!(
                                    "    sub {} p ({:.4},{:.4},{:.4}) d {:.5} imp {:.4}",
                                    m.subshape2, w.x, w.y, w.z, pt.dist, pt.data.impulse
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
