//! The robot crate against analytic schedules, direct integration and finite differences.

mod util;

use dmp::{Solver, shapes::Shape};
use robot::{Custom, Limits, Quintic, Schedule, Warped, WritingPlane, export, reencode, sample, sample_segments, shortest_duration, ticks, whole_steps};
use util::*;

#[test]
fn quintic_meets_all_six_boundary_conditions() {
    let q = Quintic::new(2.5).unwrap();
    assert_eq!(q.eval(0.0), (0.0, 0.0, 0.0));
    let (s, ds, dds) = q.eval(2.5);
    assert!((s - 1.0).abs() < 1e-15 && ds.abs() < 1e-12 && dds.abs() < 1e-12, "{s} {ds} {dds}");
    for i in 1..1000 {
        let t = 2.5 * i as f64 / 1000.0;
        let (_, ds, dds) = q.eval(t);
        assert!(ds > 0.0, "ṡ({t}) = {ds}");
        let (fd1, fd2) = fd(|t| q.eval(t).0, t, 1e-5);
        assert!((fd1 - ds).abs() < 1e-6 && (fd2 - dds).abs() < 1e-3);
    }
    assert!(Quintic::new(0.0).is_err() && Quintic::new(f64::NAN).is_err());
}

#[test]
fn warped_schedules_are_increasing_with_exact_derivatives() {
    for a in [-1.0, -0.4, 0.0, 0.6, 1.0] {
        let w = Warped::new(Quintic::new(3.0).unwrap(), a).unwrap();
        robot::validate(&w, 5000).unwrap();
        for i in 1..100 {
            let t = 3.0 * i as f64 / 100.0;
            let (_, ds, dds) = w.eval(t);
            let (fd1, fd2) = fd(|t| w.eval(t).0, t, 1e-5);
            assert!((fd1 - ds).abs() < 1e-6 && (fd2 - dds).abs() < 1e-3, "a = {a}, t = {t}");
        }
    }
    assert!(Warped::new(Quintic::new(1.0).unwrap(), 1.5).is_err());
}

#[test]
fn non_increasing_schedules_are_rejected() {
    // Goes back between t = 0.5 and t = 0.75.
    let bad = Custom::new(1.0, |t: f64| t + 0.3 * (4.0 * std::f64::consts::PI * t).sin()).unwrap();
    let err = robot::validate(&bad, 1000).unwrap_err().to_string();
    assert!(err.contains("not strictly increasing at t = "), "{err}");
    let (solver, p) = setup(Shape::Zero);
    assert!(sample(&solver, &p, &bad, 0.01).is_err());
    let not_normalized = Custom::new(1.0, |t: f64| 2.0 * t).unwrap();
    assert!(robot::validate(&not_normalized, 10).is_err());
}

/// The visited path parameter against the schedule written out here from its definition
/// (the quintic `10r³ − 15r⁴ + 6r⁵`, r = t/T, warped by `g(s) = a s² + (1 − a) s`), at the
/// ticks `i·Δt` written out here too; positions are the AL-DMP there (the AL-DMP's own
/// integration is checked against a naive RK4 in the dmp crate).
#[test]
fn sampling_visits_the_closed_form_schedule_at_the_controller_ticks() {
    let (solver, p) = setup(Shape::Six);
    let (duration, a, dt) = (1.7, 0.5, 0.01);
    let tr = sample(&solver, &p, &Warped::new(Quintic::new(duration).unwrap(), a).unwrap(), dt).unwrap();
    // 1.7 s is 170 steps of 0.01 s only up to rounding; the last tick is put on T.
    assert_eq!(tr.len(), 171);
    assert_eq!(tr.duration(), duration);
    let s_of = |t: f64| {
        let r = t / duration;
        let q = 10.0 * r.powi(3) - 15.0 * r.powi(4) + 6.0 * r.powi(5);
        a * q * q + (1.0 - a) * q
    };
    for (i, &t) in tr.t.iter().enumerate() {
        let want_t = if i == 170 { duration } else { i as f64 * dt };
        assert!((t - want_t).abs() < 1e-12, "tick {i} at {t}");
        assert!((tr.s[i] - s_of(want_t).clamp(0.0, 1.0)).abs() < 1e-12, "s at tick {i}: {} vs {}", tr.s[i], s_of(want_t));
    }
    let s_closed: Vec<f64> = tr.t.iter().map(|&t| s_of(t).clamp(0.0, 1.0)).collect();
    let at = p.integrate(&solver, &s_closed).unwrap();
    assert!((at.y - &tr.position).abs().max() < 1e-9);
    // Pen down throughout, at rest at both ends (ṡ = 0 there).
    assert!(tr.pen_down.iter().all(|&d| d));
    assert!(tr.velocity.row(0).norm() < 1e-12 && tr.velocity.row(170).norm() < 1e-9);
}

#[test]
fn ticks_end_exactly_at_t() {
    let t = ticks(1.005, 0.01).unwrap();
    assert_eq!((t.len(), t[100], *t.last().unwrap()), (102, 1.0, 1.005));
    let t = ticks(2.0, 0.01).unwrap();
    assert_eq!((t.len(), *t.last().unwrap()), (201, 2.0));
    // Sample counts are bounded before anything is allocated; the bound itself is allowed.
    assert_eq!(ticks(robot::MAX_TICKS as f64 * 1e-3, 1e-3).unwrap().len(), robot::MAX_TICKS + 1);
    for (duration, dt, needle) in [(1e9, 0.01, "over the limit"), (1.0, 1e-9, "over the limit"), (f64::NAN, 0.01, "duration"), (-1.0, 0.01, "duration")] {
        let err = ticks(duration, dt).unwrap_err().to_string();
        assert!(err.contains(needle), "{duration} s / {dt} s: {err}");
    }
}

#[test]
fn finite_differences_of_positions_reproduce_eqs_40_and_41() {
    let (solver, p) = setup(Shape::Eight);
    let schedule = Warped::new(Quintic::new(2.0).unwrap(), -0.6).unwrap();
    // Max error of central differences against eqs 40-41 at a given controller step.
    let error = |dt: f64| {
        let tr = sample(&solver, &p, &schedule, dt).unwrap();
        let (mut ev, mut ea) = (0.0f64, 0.0f64);
        for i in 1..tr.len() - 1 {
            for l in 0..2 {
                let y = |k: usize| tr.position[(k, l)];
                let v = (y(i + 1) - y(i - 1)) / (2.0 * dt);
                let a = (y(i + 1) - 2.0 * y(i) + y(i - 1)) / (dt * dt);
                ev = ev.max((v - tr.velocity[(i, l)]).abs());
                ea = ea.max((a - tr.acceleration[(i, l)]).abs());
            }
        }
        (ev, ea)
    };
    let (v1, a1) = error(0.004);
    let (v2, a2) = error(0.002);
    println!("central-difference error: dt 0.004: v {v1:.3e} a {a1:.3e}; dt 0.002: v {v2:.3e} a {a2:.3e}");
    // Second order: halving the step divides the error by about four.
    assert!(v1 / v2 > 3.5 && v1 / v2 < 4.5, "velocity ratio {}", v1 / v2);
    assert!(a1 / a2 > 3.5 && a1 / a2 < 4.5, "acceleration ratio {}", a1 / a2);
}

#[test]
fn timing_does_not_change_the_spatial_path() {
    let (solver, p) = setup(Shape::Zero);
    let dense = p.integrate(&solver, &dmp::path::uniform_grid(20_001)).unwrap().y;
    let schedules: Vec<Box<dyn Schedule>> = vec![
        Box::new(Quintic::new(1.0).unwrap()),
        Box::new(Quintic::new(7.0).unwrap()),
        Box::new(Warped::new(Quintic::new(3.0).unwrap(), 0.9).unwrap()),
        Box::new(Custom::new(2.0, |t: f64| (t / 2.0).powf(1.5)).unwrap()),
    ];
    for schedule in &schedules {
        let tr = sample(&solver, &p, schedule.as_ref(), 0.01).unwrap();
        // Every sample lies on the one dense path (within the polyline's chord error).
        for i in 0..tr.len() {
            let q = tr.position.row(i);
            let d = (0..dense.nrows() - 1)
                .map(|k| segment_distance(q[0], q[1], [dense[(k, 0)], dense[(k, 1)]], [dense[(k + 1, 0)], dense[(k + 1, 1)]]))
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-4, "sample {i} is {d} px off the path");
        }
    }
}

fn segment_distance(x: f64, y: f64, a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((x - a[0]) * dx + (y - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((x - a[0] - t * dx).powi(2) + (y - a[1] - t * dy).powi(2)).sqrt()
}

#[test]
fn shortest_duration_respects_the_limits_and_one_is_tight() {
    let (solver, p) = setup(Shape::Six);
    for limits in [Limits { max_speed: 40.0, max_acceleration: 400.0 }, Limits { max_speed: 400.0, max_acceleration: 50.0 }] {
        let t = shortest_duration(&solver, &p, limits).unwrap();
        let tr = sample(&solver, &p, &Quintic::new(t).unwrap(), t / 4000.0).unwrap();
        let peak = |m: &nalgebra::DMatrix<f64>| (0..m.nrows()).map(|i| m.row(i).norm()).fold(0.0, f64::max);
        let (v, a) = (peak(&tr.velocity), peak(&tr.acceleration));
        println!("limits {limits:?}: T = {t:.4} s, peak speed {v:.3}, peak acceleration {a:.3}");
        assert!(v <= limits.max_speed * 1.001 && a <= limits.max_acceleration * 1.001);
        assert!(v >= limits.max_speed * 0.99 || a >= limits.max_acceleration * 0.99);
    }
    let metres = Limits::from_metres(0.1, 1.0, 0.002);
    assert_eq!((metres.max_speed, metres.max_acceleration), (50.0, 500.0));
}

#[test]
fn reencoded_time_dmp_reproduces_the_trajectory() {
    let (solver, p) = setup(Shape::Zero);
    let schedule = Quintic::new(2.0).unwrap();
    let (config, time_dmp) = reencode(&solver, &p, &schedule, 0.01).unwrap();
    assert_eq!((config.tau, config.time_samples()), (2.0, 201));
    let tr = sample(&solver, &p, &schedule, config.dt).unwrap();
    let time_solver = Solver::new(config.clone()).unwrap();
    let back = time_dmp.integrate(&time_solver, &tr.t).unwrap();
    let err = (back.y - &tr.position).abs().max();
    println!("re-encoded time DMP: max position error {err:.4} px over {} samples", tr.len());
    // This printed 0.070 px when written: N = 25 time-basis functions spread evenly in
    // phase cannot follow the zero as closely as the AL-DMP does (the paper's Table I
    // shows the same gap). The bound leaves room, not slack for regressions of 10×.
    assert!(err < 0.15, "max error {err}");
}

#[test]
fn writing_plane_maps_and_composes_segments() {
    let (solver, p) = setup(Shape::Six);
    let tr = sample(&solver, &p, &Quintic::new(1.0).unwrap(), 0.01).unwrap();
    let plane = WritingPlane { origin: [0.5, 0.1, 0.3], ..WritingPlane::default() };
    let m = plane.map(&tr).unwrap();
    assert_eq!(m.unit, robot::Unit::M);
    let (u, v) = (tr.position[(10, 0)], tr.position[(10, 1)]);
    assert!((m.position[(10, 0)] - (0.5 + 0.002 * u)).abs() < 1e-15);
    assert!((m.position[(10, 1)] - (0.1 - 0.002 * v)).abs() < 1e-15);
    assert_eq!(m.position[(10, 2)], 0.3);
    // Two segments: the second shifted 10 px right.
    let mut second = tr.clone();
    second.position.column_mut(0).add_scalar_mut(10.0);
    // Travel at 0.1 m/s and 1 m/s²: each 2 cm leg (lift, 10 px across at 2 mm/px, lower) is
    // speed-bound, 15/8 · 0.02 / 0.1 = 0.375 s (the acceleration would allow √(10/√3 · 0.02)
    // = 0.340 s), 0.38 s in whole 10 ms steps.
    let travel = Limits { max_speed: 0.1, max_acceleration: 1.0 };
    let both = plane.compose(&[tr.clone(), second], &robot::Compose { travel, draw: travel, dt: 0.01, touch: 0.0 }).unwrap();
    assert!(both.pen_down[0] && *both.pen_down.last().unwrap());
    assert!(both.pen_down.iter().any(|d| !d));
    let top = (0..both.len()).map(|i| both.position[(i, 2)]).fold(f64::NEG_INFINITY, f64::max);
    assert!((top - (0.3 + plane.approach_height)).abs() < 1e-12, "pen lifts along +z by the approach height");
    for i in 1..both.len() {
        assert!(both.t[i] > both.t[i - 1]);
        assert!((both.position.row(i) - both.position.row(i - 1)).norm() < 0.01, "no jumps at {i}");
    }
    // The lift: 2 cm straight up in 0.38 s, so its vertical speed peaks at 15/8 · 0.02 / 0.38
    // m/s mid-move; no pen-up sample is faster or harsher than the travel limits.
    let up: Vec<usize> = (0..both.len()).filter(|&i| !both.pen_down[i]).collect();
    let vz = up.iter().map(|&i| both.velocity[(i, 2)]).fold(0.0, f64::max);
    assert!((vz - 1.875 * 0.02 / 0.38).abs() < 1e-3 * vz, "lift speed {vz}");
    for &i in &up {
        assert!(both.velocity.row(i).norm() <= 0.1 * (1.0 + 1e-9) && both.acceleration.row(i).norm() <= 1.0 * (1.0 + 1e-9), "sample {i}");
    }
    let parallel = WritingPlane { y_axis: [2.0, 0.0, 0.0], ..WritingPlane::default() };
    assert!(parallel.map(&tr).is_err());
}

#[test]
fn export_round_trips() {
    let (solver, p) = setup(Shape::Zero);
    let tr = sample(&solver, &p, &Quintic::new(0.5).unwrap(), 0.01).unwrap();
    let mut csv = Vec::new();
    export::write_csv(&tr, &mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    // The first line is the header (units in the names, no comment line), so a plain
    // CSV reader takes it as is.
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t_s,x_px,y_px,vx_px_s,vy_px_s,ax_px_s2,ay_px_s2,pen_down");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), tr.len());
    assert_eq!(rows[7][1], tr.position[(7, 0)]);
    assert_eq!(rows[7][6], tr.acceleration[(7, 1)]);
    assert_eq!(rows[tr.len() - 1][0], 0.5, "the last sample is at T");
    let json = export::to_json(&tr, "writing_plane");
    assert_eq!(json["header"]["frame_id"], "writing_plane");
    assert_eq!(json["units"]["velocity"], "px/s");
    let pose = &json["poses"][7];
    assert_eq!(pose["pose"]["position"]["x"].as_f64().unwrap(), tr.position[(7, 0)]);
    assert_eq!(pose["pose"]["position"]["z"].as_f64().unwrap(), 0.0, "2-D paths lie in z = 0");
    assert_eq!(pose["time_from_start"].as_f64().unwrap(), tr.t[7]);
    assert_eq!(pose["acceleration"]["y"].as_f64().unwrap(), tr.acceleration[(7, 1)]);
    assert_eq!(pose["pen_down"], true);
    // Serialized and parsed back: the same document.
    let back: serde_json::Value = serde_json::from_str(&serde_json::to_string(&json).unwrap()).unwrap();
    assert_eq!(back, json);
}

#[test]
fn trajectory_plot_is_written_atomically() {
    let (solver, p) = setup(Shape::Eight);
    let tr = sample(&solver, &p, &Quintic::new(1.0).unwrap(), 0.01).unwrap();
    let dir = std::env::temp_dir().join(format!("im2path-robot-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("profiles.png");
    robot::plot::trajectory_png(&out, &tr).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn arrowheads_point_along_the_direction_of_travel() {
    // A straight path from (0, 0) to (100, 0): both arrowheads have their tip on the path and
    // their barbs behind it (smaller x), symmetric about the line, 8 px long (8 % of 100).
    let points: Vec<[f64; 2]> = (0..=100).map(|i| [i as f64, 0.0]).collect();
    let heads = robot::plot::arrowheads(&points);
    assert_eq!(heads.len(), 2);
    for head in heads {
        let (b1, tip, b2) = (head[0], head[1], head[2]);
        assert!(tip.1.abs() < 1e-12 && b1.0 < tip.0 && b2.0 < tip.0);
        assert!((b1.1 + b2.1).abs() < 1e-9 && (b1.0 - b2.0).abs() < 1e-9);
        assert!(((b1.0 - tip.0).hypot(b1.1 - tip.1) - 8.0).abs() < 1e-9);
        assert!(((tip.0 - b1.0) - 8.0 * 25f64.to_radians().cos()).abs() < 1e-9);
    }
    // Reversed, the barbs are ahead in x.
    let back: Vec<[f64; 2]> = points.iter().rev().copied().collect();
    assert!(robot::plot::arrowheads(&back).iter().all(|h| h[0].0 > h[1].0));
}

#[test]
fn durations_round_up_to_whole_controller_steps() {
    // Known values: on the grid stays (within rounding), off the grid goes up, never zero.
    assert!((whole_steps(2.0, 0.01) - 2.0).abs() < 1e-12);
    assert!((whole_steps(0.3, 0.1) - 0.3).abs() < 1e-12, "0.3 / 0.1 is 2.9999… in floating point");
    assert!((whole_steps(1.001, 0.01) - 1.01).abs() < 1e-12);
    assert!((whole_steps(1e-6, 0.01) - 0.01).abs() < 1e-15);
    for (t, dt) in [(1.2345, 0.004), (7.0, 0.02), (0.05, 0.001)] {
        let n = ticks(whole_steps(t, dt), dt).unwrap().len();
        assert_eq!(ticks(whole_steps(t, dt), dt).unwrap()[n - 1], whole_steps(t, dt));
        assert!(whole_steps(t, dt) >= t - 1e-9 * dt && whole_steps(t, dt) < t + dt);
    }
}

/// A straight segment from `a` to `b` (px), fitted path-optimally and sampled on a 0.5 s
/// quintic at 10 ms.
fn straight(solver: &Solver, a: [f64; 2], b: [f64; 2]) -> robot::Trajectory {
    let pts = nalgebra::DMatrix::from_fn(50, 2, |i, c| a[c] + (b[c] - a[c]) * i as f64 / 49.0);
    let p = dmp::AlDmp::fit_path_optimal(solver, &pts).unwrap();
    sample(solver, &p, &Quintic::new(0.5).unwrap(), 0.01).unwrap()
}

#[test]
fn segments_of_one_stroke_keep_the_pen_down_and_rest_at_every_corner() {
    // An L: a vertical segment, then a horizontal one from its end (a corner), each its own
    // AL-DMP on its own quintic; then a separate stroke further right.
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let line = |a: [f64; 2], b: [f64; 2]| straight(&solver, a, b);
    let (down, across) = (line([5.0, 5.0], [5.0, 30.0]), line([5.0, 30.0], [25.0, 30.0]));
    let apart = line([35.0, 5.0], [35.0, 30.0]);
    let plane = WritingPlane::default();
    let options = robot::Compose {
        travel: Limits { max_speed: 0.15, max_acceleration: 0.5 },
        draw: Limits { max_speed: 0.05, max_acceleration: 0.5 },
        dt: 0.01,
        touch: 0.002 * 0.5,
    };
    let stroke = plane.compose(&[down.clone(), across.clone()], &options).unwrap();
    assert!(stroke.pen_down.iter().all(|&d| d), "one stroke: the pen never lifts");
    // At rest where each segment starts and ends, the corner included.
    let corner = down.len() - 1;
    let gap = (stroke.position.row(corner) - stroke.position.row(corner + 1)).norm();
    for i in [0, corner, stroke.len() - 1] {
        assert!(stroke.velocity.row(i).norm() < 1e-9 * 0.002, "velocity at sample {i}: {}", stroke.velocity.row(i).norm());
    }
    // No jump across the corner: the fitted ends meet to well under the touch distance, and a
    // pen-down move closes what is left.
    assert!(gap < 0.002 * 0.5);
    let lifts = |t: &robot::Trajectory| t.pen_down.windows(2).filter(|w| w[0] && !w[1]).count();
    let two = plane.compose(&[down, across, apart], &options).unwrap();
    assert_eq!(lifts(&two), 1, "two strokes: the pen lifts once");
    assert!(two.pen_down[0] && *two.pen_down.last().unwrap());
    assert!(plane.compose(&[line([0.0, 0.0], [1.0, 1.0])], &robot::Compose { touch: -1.0, ..options }).is_err());
    let stopped = robot::Compose { travel: Limits { max_speed: 0.0, ..options.travel }, ..options };
    let err = plane.compose(&[line([0.0, 0.0], [1.0, 1.0])], &stopped).unwrap_err().to_string();
    assert!(err.contains("travel speed limit"), "{err}");
}

/// Strokes far apart on the page (two digits 0.39 m apart): every move between them stays
/// within the travel limits, sample by sample, and is not slower than they require. The
/// truth is the quintic's own peaks, `ṡ = 15/8 · d/T` at mid-move and `s̈ = 10/√3 · d/T²`,
/// checked on the sampled velocities and accelerations, which come from the schedule's
/// derivatives (finite differences of the positions agree with them, below).
#[test]
fn pen_up_moves_between_far_strokes_stay_within_the_travel_limits() {
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let line = |a: [f64; 2], b: [f64; 2]| straight(&solver, a, b);
    let plane = WritingPlane::default();
    let travel = Limits { max_speed: 0.15, max_acceleration: 0.5 };
    let options = robot::Compose { travel, draw: Limits { max_speed: 0.05, max_acceleration: 0.5 }, dt: 0.01, touch: 0.001 };
    // 195 px apart at 2 mm/px: 0.39 m of travel, speed-bound (15/8 · 0.39 / 0.15 = 4.875 s;
    // the acceleration alone would allow √(10/√3 · 0.39 / 0.5) = 2.12 s).
    let (a, b) = (line([10.0, 10.0], [10.0, 40.0]), line([205.0, 40.0], [205.0, 10.0]));
    let t = plane.compose(&[a.clone(), b.clone()], &options).unwrap();
    let up: Vec<usize> = (0..t.len()).filter(|&i| !t.pen_down[i]).collect();
    let speed = |i: usize| t.velocity.row(i).norm();
    let accel = |i: usize| t.acceleration.row(i).norm();
    let (v, acc) = (up.iter().map(|&i| speed(i)).fold(0.0, f64::max), up.iter().map(|&i| accel(i)).fold(0.0, f64::max));
    assert!(v <= 0.15 * (1.0 + 1e-9) && acc <= 0.5 * (1.0 + 1e-9), "pen up: {v} m/s, {acc} m/s²");
    assert!(v > 0.15 * 0.99, "the long move is speed-bound, so it reaches the limit: {v} m/s");
    // Lift 2 cm, acceleration-bound (√(10/√3 · 0.02 / 0.5) = 0.4805 s, 0.25 s by speed):
    // 0.49 s in whole steps; across 0.39 m, 4.88 s; lower 2 cm, 0.49 s.
    let expected = a.duration() + 0.49 + 4.88 + 0.49 + b.duration();
    assert!((t.duration() - expected).abs() < 1e-9, "{} s against {expected} s", t.duration());
    // The sampled velocity is the positions' rate of change (no jump hides between samples).
    for w in up.windows(2) {
        let fd = (t.position.row(w[1]) - t.position.row(w[0])).norm() / (t.t[w[1]] - t.t[w[0]]);
        assert!(fd <= 0.15 * (1.0 + 1e-6), "finite difference {fd} m/s at {}", w[0]);
    }
}

#[test]
fn segments_take_their_shortest_durations_or_share_a_given_one() {
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let fit = |shape: Shape| dmp::AlDmp::fit_path_optimal(&solver, &shape.sample(0.2)).unwrap();
    let (a, b) = (fit(Shape::Zero), fit(Shape::Six));
    let limits = Limits { max_speed: 40.0, max_acceleration: 400.0 };
    let (ta, tb) = (shortest_duration(&solver, &a, limits).unwrap(), shortest_duration(&solver, &b, limits).unwrap());
    let (pieces, shortest) = sample_segments(&solver, &[a.clone(), b.clone()], limits, None, 0.01).unwrap();
    assert!((shortest - (ta + tb)).abs() < 1e-12);
    assert_eq!([pieces[0].duration(), pieces[1].duration()], [whole_steps(ta, 0.01), whole_steps(tb, 0.01)]);
    // A given total is shared in the same proportion (each rounded up to whole steps).
    let (pieces, _) = sample_segments(&solver, &[a.clone(), b.clone()], limits, Some(10.0), 0.01).unwrap();
    assert!((pieces[0].duration() - whole_steps(10.0 * ta / (ta + tb), 0.01)).abs() < 1e-12);
    assert!((pieces[0].duration() + pieces[1].duration() - 10.0).abs() <= 0.02 + 1e-9);
    assert!(sample_segments(&solver, &[], limits, None, 0.01).is_err());
    assert!(sample_segments(&solver, &[a], limits, Some(-1.0), 0.01).is_err());
}
