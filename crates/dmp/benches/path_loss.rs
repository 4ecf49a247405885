//! Path loss + gradient for a batch of 128 AL-DMPs on a 200-point grid: `Φ·p` matmul
//! against per-sample integration of the sensitivity ODEs (the paper's method).
//!
//! Results are gathered into docs/results/ by `cargo xtask bench`.

use criterion::{Criterion, criterion_group, criterion_main};
use dmp::{AlDmp, Config, Kind, Solver, loss, path};
use nalgebra::DMatrix;

const BATCH: usize = 128;
const GRID: usize = 200;

fn batch() -> (Solver, Vec<AlDmp>, Vec<DMatrix<f64>>) {
    let solver = Solver::new(Config::default()).unwrap();
    let shapes = dmp::shapes::Shape::ALL;
    let grid = path::uniform_grid(GRID);
    let params: Vec<AlDmp> = (0..BATCH)
        .map(|i| {
            let mut p = AlDmp::fit(&solver, &shapes[i % 3].sample(0.2)).unwrap();
            p.goal[0] += 0.01 * i as f64;
            p
        })
        .collect();
    let targets = (0..BATCH).map(|i| AlDmp::fit_path_optimal(&solver, &shapes[i % 3].sample(0.2)).unwrap().integrate(&solver, &grid).unwrap().y).collect();
    (solver, params, targets)
}

fn path_loss(c: &mut Criterion) {
    let (solver, params, targets) = batch();
    let grid = path::uniform_grid(GRID);
    let mut group = c.benchmark_group("path_loss_batch128_grid200");
    group.sample_size(10);
    group.bench_function("phi_matmul", |b| {
        let phi = solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap();
        b.iter(|| {
            let mut total = 0.0;
            for (p, t) in params.iter().zip(&targets) {
                let (l, g) = loss::path_loss_and_gradient(&phi, &p.to_vec(), t).unwrap();
                total += l + g[0];
            }
            std::hint::black_box(total)
        })
    });
    group.bench_function("per_sample_sensitivity_odes", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for (p, t) in params.iter().zip(&targets) {
                // Integrate the DMP and its N + 3 sensitivity systems (the same for both
                // dimensions) for this sample.
                let y = p.integrate(&solver, &grid).unwrap().y;
                let phi = solver.sensitivities_by_integration(Kind::ArcLength, &grid, 2).unwrap();
                let r = &y - t;
                let g = phi.transpose_apply(&r).unwrap();
                total += loss::path_loss(&y, t).unwrap() + g[0] / GRID as f64;
            }
            std::hint::black_box(total)
        })
    });
    group.finish();
}

criterion_group!(benches, path_loss);
criterion_main!(benches);
