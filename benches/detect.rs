//! Detection on one rendered scene of the default suite: pso-cnn (the paper's two-stage method)
//! and the grid search it replaces, single-threaded, with the bundled model.
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use graspsim::detect::{self, DetectInput, DetectorSettings};
use graspsim::model::Model;
use graspsim::scene::{MeshCache, Suite};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench(c: &mut Criterion) {
    let suite = Suite::load(std::path::Path::new("scenes/default.toml")).unwrap();
    let prepared =
        graspsim::pipeline::prepare(&suite, &suite.scenes[0], &MeshCache::default(), None).unwrap();
    let model =
        Arc::new(Model::load(std::path::Path::new("models/graspingnet.safetensors")).unwrap());
    let camera = prepared.camera;
    let settings = DetectorSettings::new(camera.m_to_px(0.08));
    let input = DetectInput::from_frame(&prepared.frame, "bench".into());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut g = c.benchmark_group("detect");
    g.sample_size(20);
    for name in ["pso-cnn", "grid-cnn"] {
        let mut det = detect::by_name(name, Some(model.clone()), &settings).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| pool.install(|| det.detect(&input, 1, 0).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
