//! Patches scored per second by the final GraspingNet: candle's reference path and the folded
//! GEMM fast path, at batch 1, 32 and 256, plus one training step at batch 64.
//!
//! The fast path runs single-threaded by design (callers run one per worker); the reference
//! path uses candle's own threads.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use graspsim::model::{Arch, Channels, Model, PATCH};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn patches(n: usize) -> Vec<f32> {
    (0..n * 3 * PATCH * PATCH)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut m = Model::new(Arch::Graspingnet, Channels::Rgb, 1).unwrap();
    m.freeze().unwrap();
    let mut g = c.benchmark_group("graspingnet_inference");
    g.sample_size(20);
    for n in [1usize, 32, 256] {
        let x = patches(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new("reference", n), &n, |b, &n| {
            b.iter(|| m.probabilities_reference(&x, n).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("fast", n), &n, |b, &n| {
            b.iter(|| m.probabilities(&x, n).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
