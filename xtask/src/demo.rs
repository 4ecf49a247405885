//! `cargo xtask demo`: the pipeline on small built-in inputs, end to end as far as it
//! exists — curves → AL-DMP (eqs 16–20 and the path-optimal fit) → DTW error → quintic
//! robot trajectory on a writing plane → CSV/JSON and figures.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use dmp::{AlDmp, Config, Solver, path, shapes::Shape};
use robot::plot::{Curve, Panel};
use robot::{Limits, Quintic, WritingPlane};

use crate::fsutil::write_atomic;

pub fn run(out: &Path) -> anyhow::Result<()> {
    let start = Instant::now();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let solver = Solver::new(Config::default())?;
    println!("built-in curves sampled at 0.2 px, fitted and integrated at their own s-values:");
    println!("{:<6} {:>6} {:>8} {:>18} {:>18}", "shape", "points", "L [px]", "dtw_px eqs 16-20", "dtw_px optimal");
    let mut panels = Vec::new();
    let mut fitted = Vec::new();
    for shape in Shape::ALL {
        let points = shape.sample(0.2);
        let (length, s) = path::arc_length_parameters(&points);
        let eq20 = AlDmp::fit(&solver, &points)?;
        let optimal = AlDmp::fit_path_optimal(&solver, &points)?;
        let y20 = eq20.integrate(&solver, &s)?.y;
        let yopt = optimal.integrate(&solver, &s)?.y;
        let (e20, eopt) = (dtw_px(&y20, &points)?, dtw_px(&yopt, &points)?);
        println!("{:<6} {:>6} {:>8.2} {:>18.5} {:>18.5}", shape.name(), points.nrows(), length, e20, eopt);
        panels.push(Panel {
            title: format!("{}: eqs 16-20 {e20:.3} px, optimal {eopt:.4} px", shape.name()),
            curves: vec![
                curve("ground truth", &points, (160, 160, 160), true),
                curve("eqs 16-20", &y20, (214, 39, 40), false),
                curve("path-optimal", &yopt, (31, 119, 180), false),
            ],
            y_down: true,
        });
        fitted.push((shape, optimal));
    }
    let figure = out.join("paths.png");
    robot::plot::paths_png(&figure, &panels, 380)?;

    // Execute the zero on a robot: shortest quintic within 5 cm/s and 50 cm/s² on a plane
    // of 2 mm per pixel, sampled at a 100 Hz controller.
    let plane = WritingPlane::default();
    let limits = Limits::from_metres(0.05, 0.5, plane.scale);
    let (shape, zero) = &fitted[0];
    let duration = robot::shortest_duration(&solver, zero, limits)?;
    let trajectory = robot::sample(&solver, zero, &Quintic::new(duration)?, 0.01)?;
    let on_plane = plane.map(&trajectory)?;
    let mut csv = Vec::new();
    robot::export::write_csv(&on_plane, &mut csv)?;
    let csv_path = out.join(format!("trajectory_{}.csv", shape.name()));
    write_atomic(&csv_path, &csv)?;
    let json_path = out.join(format!("trajectory_{}.json", shape.name()));
    write_atomic(&json_path, serde_json::to_string_pretty(&robot::export::to_json(&on_plane))?.as_bytes())?;
    let profile = out.join("trajectory.png");
    robot::plot::trajectory_png(&profile, &on_plane)?;
    println!(
        "robot: {} in T = {duration:.3} s ({} samples at 100 Hz, max 5 cm/s, 50 cm/s², 2 mm/px)",
        shape.name(),
        on_plane.len()
    );
    for p in [&figure, &csv_path, &json_path, &profile] {
        println!("wrote {}", p.display());
    }
    println!("done in {:.2} s", start.elapsed().as_secs_f64());
    Ok(())
}

fn curve(label: &str, m: &nalgebra::DMatrix<f64>, color: (u8, u8, u8), mark_start: bool) -> Curve {
    Curve { label: label.into(), points: (0..m.nrows()).map(|i| [m[(i, 0)], m[(i, 1)]]).collect(), color, mark_start }
}

fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> anyhow::Result<f64> {
    let (fa, fb) = (a.transpose(), b.transpose());
    let r = metrics::dtw(
        metrics::Points::new(fa.as_slice(), a.ncols())?,
        metrics::Points::new(fb.as_slice(), b.ncols())?,
        &Default::default(),
    )?;
    Ok(r.px())
}
