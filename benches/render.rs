//! Rendering a settled scene: one ray per pixel.
use criterion::{criterion_group, criterion_main, Criterion};
use graspsim::physics::World;
use graspsim::render::{render, Camera};
use graspsim::scene::{MeshCache, Suite};

fn bench(c: &mut Criterion) {
    let suite =
        Suite::load(std::path::Path::new("scenes/examples.toml")).expect("scenes/examples.toml");
    for (name, threads) in [("render_224_1thread", 1), ("render_224_2threads", 2)] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let scene = suite.scene("families").unwrap();
        let mut world = World::build(&suite, scene, &MeshCache::default()).unwrap();
        world.settle(&suite.spec.physics);
        world.update_queries();
        let cam = Camera::from(&suite.spec.camera);
        c.bench_function(name, |b| {
            b.iter(|| pool.install(|| render(&world, &cam, &suite.spec.render, None, 1)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
