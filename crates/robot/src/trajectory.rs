//! Sampling an AL-DMP at a fixed controller step (eqs 39–41) and choosing durations.

use dmp::{AlDmp, Solver};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::schedule::{Quintic, Schedule, validate};

/// Samples per unit duration at which schedules are validated and limits are searched.
const PROFILE_SAMPLES: usize = 2000;

/// The length unit of a trajectory's positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Unit {
    /// Pixels: of the digit patch or the input image (y grows downwards).
    #[serde(rename = "px")]
    Px,
    /// Metres, on a writing plane.
    #[serde(rename = "m")]
    M,
}

impl Unit {
    /// How files spell it: `px`, `m`.
    pub fn name(self) -> &'static str {
        match self {
            Unit::Px => "px",
            Unit::M => "m",
        }
    }
}

impl std::fmt::Display for Unit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A time-parameterized trajectory: one row per controller tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Length unit of positions (pixels, or metres on a writing plane).
    pub unit: Unit,
    /// Sample times, `t_i = i·Δt`, the last exactly T.
    pub t: Vec<f64>,
    /// Normalized arc length `s(t_i)` (NaN-free; for pen-up transit moves the value of
    /// the segment being approached or left).
    pub s: Vec<f64>,
    /// Positions, one row per sample.
    pub position: DMatrix<f64>,
    /// Velocities (unit/s).
    pub velocity: DMatrix<f64>,
    /// Accelerations (unit/s²).
    pub acceleration: DMatrix<f64>,
    /// Whether the pen touches the plane (always true for a single segment).
    pub pen_down: Vec<bool>,
}

impl Trajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Duration T (the last sample time).
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Dimension of positions.
    pub fn dim(&self) -> usize {
        self.position.ncols()
    }
}

/// Most samples one trajectory may have.
pub const MAX_TICKS: usize = 1_000_000;

/// The controller ticks `0, Δt, 2Δt, …` on `[0, T]`, with `T` appended when it is not a
/// whole number of steps (a tick within `1e-9·Δt` of T is moved onto T).
pub fn ticks(duration: f64, dt: f64) -> Result<Vec<f64>, Error> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Schedule(format!("controller step must be finite and positive, got {dt}")));
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Error::Schedule(format!("duration must be finite and positive, got {duration} s")));
    }
    // Checked before anything is allocated: each sample holds about ten f64 values plus the
    // integrator's work, so a typo like dt = 1e-9 would otherwise ask for tens of gigabytes.
    let count = duration / dt;
    if count > MAX_TICKS as f64 {
        return Err(Error::Schedule(format!("{duration} s at a step of {dt} s is {count:.3e} samples, over the limit of {MAX_TICKS} (e.g. 1000 s at 1 kHz)")));
    }
    let whole = (duration / dt + 1e-9).floor() as usize;
    let mut t: Vec<f64> = (0..=whole).map(|i| i as f64 * dt).collect();
    let last = t.len() - 1;
    if (duration - t[last]).abs() <= 1e-9 * dt {
        t[last] = duration;
    } else {
        t.push(duration);
    }
    Ok(t)
}

/// Samples `aldmp` under `schedule` at controller step `dt` (section V).
///
/// With `s_i = s(t_i)` — the running sum of the steps `Δs_i = s(t_i + Δt) − s(t_i)` of
/// eq 39 — positions and the arc-length derivatives `y'`, `y''` come from integrating
/// eqs 12–14 up to each `s_i` (the `dmp` integrator, whose accuracy does not depend on
/// Δt), then `ẏ = y' ṡ` (eq 40) and `ÿ = y'' ṡ² + y' s̈` (eq 41).
pub fn sample(solver: &Solver, aldmp: &AlDmp, schedule: &dyn Schedule, dt: f64) -> Result<Trajectory, Error> {
    validate(schedule, PROFILE_SAMPLES)?;
    let t = ticks(schedule.duration(), dt)?;
    let profile: Vec<(f64, f64, f64)> = t.iter().map(|&ti| schedule.eval(ti)).collect();
    // Clamp rounding of s(T) ≈ 1 into the integrator's domain.
    let s: Vec<f64> = profile.iter().map(|p| p.0.clamp(0.0, 1.0)).collect();
    let rollout = aldmp.integrate(solver, &s)?;
    let (n, d) = (t.len(), aldmp.dim());
    let mut velocity = DMatrix::zeros(n, d);
    let mut acceleration = DMatrix::zeros(n, d);
    for (i, &(_, ds, dds)) in profile.iter().enumerate() {
        for l in 0..d {
            velocity[(i, l)] = rollout.dy[(i, l)] * ds;
            acceleration[(i, l)] = rollout.ddy[(i, l)] * ds * ds + rollout.dy[(i, l)] * dds;
        }
    }
    Ok(Trajectory { unit: Unit::Px, t, s, position: rollout.y, velocity, acceleration, pen_down: vec![true; n] })
}

/// `duration` rounded up to a whole number of controller steps `dt` (at least one), so that
/// the last sample lies on the `dt` grid; a duration already on the grid, within rounding,
/// stays as it is.
pub fn whole_steps(duration: f64, dt: f64) -> f64 {
    (duration / dt - 1e-9).ceil().max(1.0) * dt
}

/// Speed and acceleration limits, in path units (px) per second and per second².
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Largest allowed speed ‖ẏ‖.
    pub max_speed: f64,
    /// Largest allowed acceleration ‖ÿ‖.
    pub max_acceleration: f64,
}

impl Limits {
    /// Limits given in metres converted to path units for a plane of `scale` m/px.
    pub fn from_metres(max_speed: f64, max_acceleration: f64, scale: f64) -> Limits {
        Limits { max_speed: max_speed / scale, max_acceleration: max_acceleration / scale }
    }
}

/// The shortest quintic-schedule duration T at which `aldmp` respects `limits`.
///
/// For the quintic `ṡ = σ'(r)/T` and `s̈ = σ''(r)/T²`, so
/// `‖ẏ‖ = ‖y'‖ σ' / T` and `‖ÿ‖ = ‖y'' σ'² + y' σ''‖ / T²`: both peaks are found once on a
/// dense `r`-grid and T follows in closed form, `T = max(peak_v / v_max, √(peak_a / a_max))`.
pub fn shortest_duration(solver: &Solver, aldmp: &AlDmp, limits: Limits) -> Result<f64, Error> {
    for (name, v) in [("max_speed", limits.max_speed), ("max_acceleration", limits.max_acceleration)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Schedule(format!("{name} must be finite and positive, got {v}")));
        }
    }
    let r = dmp::path::uniform_grid(PROFILE_SAMPLES + 1);
    let s: Vec<f64> = r.iter().map(|&ri| Quintic::unit(ri).0.clamp(0.0, 1.0)).collect();
    let rollout = aldmp.integrate(solver, &s)?;
    let (mut peak_v, mut peak_a) = (0.0f64, 0.0f64);
    for (i, &ri) in r.iter().enumerate() {
        let (_, d1, d2) = Quintic::unit(ri);
        let dy = rollout.dy.row(i);
        let ddy = rollout.ddy.row(i);
        peak_v = peak_v.max(dy.norm() * d1);
        peak_a = peak_a.max((ddy * (d1 * d1) + dy * d2).norm());
    }
    Ok((peak_v / limits.max_speed).max((peak_a / limits.max_acceleration).sqrt()))
}

/// One path's smooth segments (in order) each sampled on its own quintic schedule at `dt`, so
/// a robot following them rests where each starts and ends (at the corners between them):
/// each takes the shortest duration within `limits`, or, given `total`, that writing time
/// shared in the same proportion; every duration is rounded up to whole steps. Returns the
/// trajectories, ready for [`crate::WritingPlane::compose`], and the shortest total writing
/// time within the limits (against which a caller can check `total`).
pub fn sample_segments(solver: &Solver, segments: &[AlDmp], limits: Limits, total: Option<f64>, dt: f64) -> Result<(Vec<Trajectory>, f64), Error> {
    if segments.is_empty() {
        return Err(Error::Schedule("no segments to sample".into()));
    }
    let shortest: Vec<f64> = segments.iter().map(|a| shortest_duration(solver, a, limits)).collect::<Result<_, _>>()?;
    let sum: f64 = shortest.iter().sum();
    let stretch = match total {
        Some(t) if !(t.is_finite() && t > 0.0) => return Err(Error::Schedule(format!("duration must be finite and positive, got {t}"))),
        Some(t) => t / sum,
        None => 1.0,
    };
    let pieces =
        segments.iter().zip(&shortest).map(|(aldmp, t)| sample(solver, aldmp, &Quintic::new(whole_steps(t * stretch, dt))?, dt)).collect::<Result<_, _>>()?;
    Ok((pieces, sum))
}
