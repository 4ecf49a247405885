//! DTW on two 500-point 2-D paths; gathered into docs/results/ by `cargo xtask bench`.

use criterion::{Criterion, criterion_group, criterion_main};
use metrics::{DtwOptions, Points, dtw};

fn path(n: usize, phase: f64) -> Vec<f64> {
    (0..n)
        .flat_map(|i| {
            let t = i as f64 / (n - 1) as f64 * std::f64::consts::TAU;
            [20.0 + 8.0 * (t + phase).sin(), 20.0 + 14.0 * (t + phase).cos()]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (a, b) = (path(500, 0.0), path(500, 0.05));
    let (pa, pb) = (Points::new(&a, 2).unwrap(), Points::new(&b, 2).unwrap());
    let mut group = c.benchmark_group("dtw_500x500_2d");
    group.bench_function("cost_only", |bench| bench.iter(|| dtw(pa, pb, &DtwOptions::default()).unwrap().cost));
    group.bench_function("with_path", |bench| bench.iter(|| dtw(pa, pb, &DtwOptions { with_path: true, band: None }).unwrap().cost));
    group.bench_function("band_50", |bench| bench.iter(|| dtw(pa, pb, &DtwOptions { with_path: false, band: Some(50) }).unwrap().cost));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
