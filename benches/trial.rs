//! Physical grasp trials per second on one core: the default protocol (≈4 s simulated) on a cube.
use criterion::{criterion_group, criterion_main, Criterion};
use graspsim::gripper::Gripper;
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::{run, GraspPose};

fn bench(c: &mut Criterion) {
    let text = "name = \"b\"\n[[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\nmass_kg = 0.1\n";
    let suite = Suite::from_toml(text, std::path::Path::new("bench.toml")).unwrap();
    let gripper = Gripper::load(
        std::path::Path::new("robots/parallel_jaw.toml"),
        &[],
        &MeshCache::default(),
    )
    .unwrap();
    let mut settled = World::build(&suite, &suite.scenes[0], &MeshCache::default()).unwrap();
    settled.settle(&suite.spec.physics);
    let poses = settled.object_poses();
    let grasp = GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: None,
        frame: None,
    };
    let mut g = c.benchmark_group("trial");
    g.sample_size(30);
    g.bench_function("cube_default_protocol", |b| {
        b.iter(|| {
            let mut w = World::build(&suite, &suite.scenes[0], &MeshCache::default()).unwrap();
            w.set_object_poses(&poses);
            run(&mut w, &gripper, &grasp, &suite.spec.trial)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
