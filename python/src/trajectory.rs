//! `im2path.robot.sample` and `im2path.robot.shortest_duration`: the `robot` crate's quintic
//! schedule sampled at a controller step (eqs 39–41).

use dmp::Solver;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robot::{Limits, Quintic};

use crate::convert::{self, OrRaise};
use crate::primitives::AlDmp;

/// The shortest duration (s) of a quintic schedule at which `aldmp` stays within
/// `max_speed` (path units/s) and `max_acceleration` (units/s²).
#[pyfunction]
#[pyo3(signature = (aldmp, *, max_speed, max_acceleration))]
pub fn shortest_duration(py: Python<'_>, aldmp: PyRef<'_, AlDmp>, max_speed: f64, max_acceleration: f64) -> PyResult<f64> {
    let limits = Limits { max_speed, max_acceleration };
    let (p, config) = (&aldmp.inner, aldmp.config.clone());
    py.detach(|| Solver::new(config).map_err(robot::Error::from).and_then(|solver| robot::shortest_duration(&solver, p, limits))).or_raise()
}

/// Samples `aldmp` at controller step `dt` along a quintic schedule (at rest at both ends)
/// of `duration` seconds, or of the shortest duration within `limits`
/// `(max_speed, max_acceleration)` rounded up to whole steps. Returns a dict of arrays: `t`
/// (n,), `s` (n,, normalized arc length), `position`, `velocity`, `acceleration` (n, d), in
/// the primitive's units (pixels for a prediction).
#[pyfunction]
#[pyo3(signature = (aldmp, *, duration = None, limits = None, dt = 0.01))]
pub fn sample<'py>(py: Python<'py>, aldmp: PyRef<'_, AlDmp>, duration: Option<f64>, limits: Option<(f64, f64)>, dt: f64) -> PyResult<Bound<'py, PyDict>> {
    let (p, config) = (&aldmp.inner, aldmp.config.clone());
    let trajectory = py
        .detach(|| {
            let solver = Solver::new(config)?;
            let duration = match (duration, limits) {
                (Some(t), None) => t,
                (None, Some((max_speed, max_acceleration))) => {
                    robot::whole_steps(robot::shortest_duration(&solver, p, Limits { max_speed, max_acceleration })?, dt)
                }
                _ => return Err(robot::Error::Schedule("give exactly one of duration (s) and limits (max_speed, max_acceleration)".into())),
            };
            robot::sample(&solver, p, &Quintic::new(duration)?, dt)
        })
        .or_raise()?;
    let out = kinematics(py, trajectory.t, [trajectory.position, trajectory.velocity, trajectory.acceleration])?;
    out.set_item("s", convert::vector(py, trajectory.s))?;
    Ok(out)
}

/// The dict both samplers return: `t` and the `[position, velocity, acceleration]` matrices.
fn kinematics(py: Python<'_>, t: Vec<f64>, [position, velocity, acceleration]: [nalgebra::DMatrix<f64>; 3]) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("t", convert::vector(py, t))?;
    out.set_item("position", convert::matrix(py, position))?;
    out.set_item("velocity", convert::matrix(py, velocity))?;
    out.set_item("acceleration", convert::matrix(py, acceleration))?;
    Ok(out)
}

/// A robot trajectory on a writing plane for a path's AL-DMP `segments` (a prediction's
/// `segments`), as `cargo xtask predict --trajectory` writes it: each segment on its own
/// quintic (the robot rests at every corner), the shortest durations within `limits`
/// `(max_speed, max_acceleration)` in the segments' units, or `duration` seconds of writing
/// shared in that proportion; the pen stays down where a segment ends within `touch` units of
/// the next one's start, and lifts by `approach_height` metres elsewhere. The moves between
/// segments each take the shortest quintic within `travel` `(max_speed, max_acceleration)`,
/// in the segments' units like `limits` (default: three times `limits`' speed, its
/// acceleration, as `predict`'s defaults). Positions are in metres on a table plane (x right,
/// y up, pen lift +z) at `scale` metres per unit. Returns a dict: `t`, `position`, `velocity`,
/// `acceleration` (n, 3), `pen_down` (n,).
#[pyfunction]
#[pyo3(signature = (segments, *, limits, duration = None, dt = 0.01, scale = 0.002, approach_height = 0.02, touch = 1.0, travel = None))]
#[allow(clippy::too_many_arguments)]
pub fn write<'py>(
    py: Python<'py>,
    segments: Vec<PyRef<'_, AlDmp>>,
    limits: (f64, f64),
    duration: Option<f64>,
    dt: f64,
    scale: f64,
    approach_height: f64,
    touch: f64,
    travel: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let Some(first) = segments.first() else { return Err(crate::convert::invalid("segments is empty")) };
    let config = first.config.clone();
    if let Some(k) = segments.iter().position(|s| s.config != config) {
        return Err(crate::convert::invalid(format!("segments[{k}] has other DMP constants than segments[0]; the segments of one path share them")));
    }
    let parts: Vec<dmp::AlDmp> = segments.iter().map(|s| s.inner.clone()).collect();
    let (max_speed, max_acceleration) = limits;
    // By default the travel limits stand to `limits` as `predict`'s defaults do.
    let d = im2path::TrajectoryOptions::default();
    let (travel_speed, travel_acceleration) = travel.unwrap_or((d.travel_speed / d.max_speed * max_speed, d.travel_accel / d.max_accel * max_acceleration));
    let travel = Limits { max_speed: travel_speed * scale, max_acceleration: travel_acceleration * scale };
    let draw = Limits { max_speed: max_speed * scale, max_acceleration: max_acceleration * scale };
    let trajectory = py
        .detach(|| {
            let solver = Solver::new(config)?;
            let (pieces, _) = robot::sample_segments(&solver, &parts, Limits { max_speed, max_acceleration }, duration, dt)?;
            let plane = robot::WritingPlane { scale, approach_height, ..robot::WritingPlane::default() };
            plane.compose(&pieces, &robot::Compose { travel, draw, dt, touch: touch * scale })
        })
        .or_raise()?;
    let out = kinematics(py, trajectory.t, [trajectory.position, trajectory.velocity, trajectory.acceleration])?;
    out.set_item("pen_down", numpy::IntoPyArray::into_pyarray(trajectory.pen_down, py))?;
    Ok(out)
}
