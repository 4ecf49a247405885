//! The one integrator behind every rollout and every sensitivity: classical RK4 on a
//! fixed lattice of the unit phase interval, and cubic Hermite interpolation of the state
//! between lattice points.
//!
//! Both the normalized AL-DMP (eqs 12–14, over normalized arc length `s`) and the time
//! DMP (over `u = t/τ`, where `τż = …, τẏ = z` becomes `dz/du = …, dy/du = z`) are, per
//! dimension, the scalar linear system
//!
//! ```text
//! y' = z,   z' = αz(βz(g − y) − z) + Σk wk φk(x),   x' = −αx x,   x(0) = 1
//! ```
//!
//! Why this scheme:
//! - RK4 with fixed steps is a linear map of the parameters, so the sampled path is exactly
//!   `Φ p` (docs/dmp.md, "The key fact") — up to rounding, not up to truncation error.
//! - The lattice (`Config::integration_steps`, default 8192 steps, h ≈ 1.2e-4) is fine
//!   against both time scales of the system: the transformation system's double pole at
//!   `−αz/2 = −24` (h·24 ≈ 3e-3) and the narrowest basis function (σ ≈ 0.009 in s, ~75
//!   steps). The `dmp` tests bound the truncation error by halving h.
//! - Between lattice points `y` is interpolated from `(y, y')` and `y'` from `(y', y'')` at
//!   both ends (cubic Hermite, error ≤ h⁴/384·max|y⁗| ≈ 1e-10 px here): still linear in the
//!   parameters, so `Φ p` stays exact; the value at `s` does not depend on which other
//!   points the grid holds; and a query costs no basis evaluation, so Φ on any grid is
//!   cheap once the lattice work (phase, the unit responses that make up Φ, from the basis
//!   at every RK4 stage) is done — once per [`Config`], cached. A rollout is the unit
//!   responses combined with its parameters (the same linearity). `y''` at a query point
//!   comes from the ODE itself, with the forcing term evaluated there.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::{Config, Error};

/// Forcing inputs and initial values of one scalar system.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scalar<'a> {
    /// The forcing term.
    pub forcing: Forcing<'a>,
    /// Goal g.
    pub goal: f64,
    /// y(0).
    pub start: f64,
    /// z(0) = y'(0).
    pub start_velocity: f64,
}

/// What drives a scalar system.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Forcing<'a> {
    /// No forcing term.
    None,
    /// `Σk wk φk(x)` with these weights (length N).
    Weights(&'a [f64]),
    /// `φk(x)` alone: the input of the weight-sensitivity system, eq 27.
    Basis(usize),
}

impl Forcing<'_> {
    /// The forcing term given the regressors `φk(x)` at one phase.
    fn at(&self, basis: &[f64]) -> f64 {
        match *self {
            Forcing::Weights(w) => w.iter().zip(basis).map(|(a, b)| a * b).sum::<f64>(),
            Forcing::Basis(k) => basis[k],
            Forcing::None => 0.0,
        }
    }
}

/// The value of a rollout at one query point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Sample {
    pub y: f64,
    pub dy: f64,
    pub ddy: f64,
}

/// Work done once per set of constants.
#[derive(Debug)]
pub(crate) struct Lattice {
    steps: usize,
    h: f64,
    n: usize,
    /// Phase at lattice points 0..=steps.
    x: Vec<f64>,
    /// Unit responses `(y, y', y'')` at lattice points for each [`Unit`] system,
    /// point-major (`[j·(n+3) + u]`) so that one query reads one contiguous block.
    unit: Vec<[f64; 3]>,
    /// The factored weight fit on the time grid (`TimeDmp::fit`), built on first use.
    time_fit: OnceLock<Result<crate::lstsq::Prepared, Error>>,
}

/// The systems whose responses are the columns of Φ, in the per-dimension parameter order
/// of the flat layout: `y0, y0', g, w1..wN` (see `layout.rs`).
///
/// Each is the sensitivity system of the paper for one parameter: differentiating eqs 12–13
/// with respect to the parameter gives the DMP system itself with unit input —
///
/// - `Start` (eqs 32–33, initial values eq 37): no input, `∂y/∂y0(0) = 1, ∂z/∂y0(0) = 0`;
/// - `StartVelocity` (eqs 34–35, eq 38): no input, `∂y(0) = 0, ∂z(0) = 1`;
/// - `Goal` (eqs 30–31, eq 36): the `αz βz · 1` drive of a unit goal, zero initial values;
/// - `Weight(k)` (eqs 27–28, eq 29): the input `ψk(x)/ΣΨ · x`, zero initial values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Unit {
    Start,
    StartVelocity,
    Goal,
    Weight(usize),
}

impl Unit {
    pub(crate) fn all(n: usize) -> impl Iterator<Item = Unit> {
        [Unit::Start, Unit::StartVelocity, Unit::Goal].into_iter().chain((0..n).map(Unit::Weight))
    }

    fn index(self) -> usize {
        match self {
            Unit::Start => 0,
            Unit::StartVelocity => 1,
            Unit::Goal => 2,
            Unit::Weight(k) => 3 + k,
        }
    }

    /// The scalar system whose solution is this sensitivity.
    pub(crate) fn scalar(self) -> Scalar<'static> {
        let (goal, start, start_velocity, driver) = self.system();
        let forcing = driver.map_or(Forcing::None, Forcing::Basis);
        Scalar { forcing, goal, start, start_velocity }
    }

    /// (goal, y(0), z(0), the basis function driving it).
    fn system(self) -> (f64, f64, f64, Option<usize>) {
        match self {
            Unit::Start => (0.0, 1.0, 0.0, None),
            Unit::StartVelocity => (0.0, 0.0, 1.0, None),
            Unit::Goal => (1.0, 0.0, 0.0, None),
            Unit::Weight(k) => (0.0, 0.0, 0.0, Some(k)),
        }
    }
}

/// Where each query point sits on the lattice.
#[derive(Debug)]
pub(crate) struct Plan {
    /// Lattice interval `[j, j + 1]` holding the point and the fraction θ ∈ [0, 1] into it.
    points: Vec<(usize, f64)>,
    /// Phase at each point (RK4 of eq 14 from the lattice point below, a partial step).
    phase: Vec<f64>,
}

impl Plan {
    pub fn len(&self) -> usize {
        self.points.len()
    }
}

/// Integrator for one set of DMP constants: validates them once and shares the cached lattice.
///
/// Cheap to clone; constructing two solvers for equal constants computes the lattice once.
#[derive(Clone, Debug)]
pub struct Solver {
    config: Config,
    lattice: Arc<Lattice>,
}

impl Solver {
    /// Validates `config` and prepares (or fetches from the process-wide cache) its lattice.
    ///
    /// A lattice is built once per `Config` and process: a caller that asks while another
    /// builds it waits for that one rather than building it again (so a lattice can be
    /// prepared on another thread ahead of its first use, as `im2path::Predictor::from_model` does).
    pub fn new(config: Config) -> Result<Solver, Error> {
        config.validate()?;
        type Slot = Arc<OnceLock<Arc<Lattice>>>;
        static CACHE: OnceLock<Mutex<HashMap<Vec<u64>, Slot>>> = OnceLock::new();
        let cache = CACHE.get_or_init(Default::default);
        let slot = cache.lock().unwrap_or_else(|e| e.into_inner()).entry(config.cache_key()).or_default().clone();
        let lattice = slot.get_or_init(|| Arc::new(Lattice::new(&config))).clone();
        Ok(Solver { config, lattice })
    }

    /// The constants this solver integrates with.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The phase `x(s)` as the integrator computes it (RK4 of eq 14), for `s ∈ [0, 1]`.
    ///
    /// Equals `exp(−αx s)` to within the integration error; the tests check that.
    pub fn phase(&self, s: f64) -> Result<f64, Error> {
        check_grid(&[s])?;
        let (j, hq) = self.lattice.locate(s);
        Ok(rk4_phase_stages(self.lattice.x[j], hq, self.config.alpha_x).1)
    }

    /// The weight fit of `TimeDmp::fit`, whose regressors depend only on the time grid.
    pub(crate) fn time_fit(&self, build: impl FnOnce() -> Result<crate::lstsq::Prepared, Error>) -> Result<&crate::lstsq::Prepared, Error> {
        self.lattice.time_fit.get_or_init(build).as_ref().map_err(Clone::clone)
    }

    pub(crate) fn plan(&self, grid: &[f64]) -> Result<Plan, Error> {
        check_grid(grid)?;
        let lat = &*self.lattice;
        let mut points = Vec::with_capacity(grid.len());
        let mut phase = Vec::with_capacity(grid.len());
        for &s in grid {
            let (j, hq) = lat.locate(s);
            phase.push(rk4_phase_stages(lat.x[j], hq, self.config.alpha_x).1);
            // The last lattice point is reached as the end of the last interval.
            points.push(if j == lat.steps { (j - 1, 1.0) } else { (j, hq / lat.h) });
        }
        Ok(Plan { points, phase })
    }

    /// One scalar system sampled at the plan's points, from the lattice's unit responses:
    /// RK4 on the fixed lattice is linear in `(y0, y0', g, w)`, so the system's state at every
    /// lattice point is that combination of the unit systems' states (the same to rounding
    /// as integrating it, [`Solver::integrate`]; the tests check), interpolated as Φ is. No
    /// basis function is evaluated but the one at each query point (for `y''`), where
    /// integrating evaluated all of them at four stages of every lattice step up to the last
    /// point.
    pub(crate) fn rollout(&self, plan: &Plan, sys: Scalar<'_>) -> Vec<Sample> {
        let lat = &*self.lattice;
        let cols = lat.n + 3;
        let mut p = vec![0.0; cols];
        p[..3].copy_from_slice(&[sys.start, sys.start_velocity, sys.goal]);
        match sys.forcing {
            Forcing::Weights(w) => p[3..].copy_from_slice(w),
            Forcing::Basis(k) => p[3 + k] = 1.0,
            Forcing::None => {}
        }
        let state = |j: usize| {
            let units = &lat.unit[j * cols..(j + 1) * cols];
            units.iter().zip(&p).fold([0.0; 3], |s, (u, &pc)| [s[0] + pc * u[0], s[1] + pc * u[1], s[2] + pc * u[2]])
        };
        self.sample(plan, sys, |j, theta| hermite(&state(j), &state(j + 1), theta, lat.h))
    }

    /// [`Solver::rollout`] by integrating the system itself with RK4 on the lattice, every
    /// basis function evaluated afresh at every stage: the independent reference the
    /// lattice's responses are checked against (hundreds of times slower).
    pub(crate) fn integrate(&self, plan: &Plan, sys: Scalar<'_>) -> Vec<Sample> {
        let lat = &*self.lattice;
        let cfg = &self.config;
        let mut basis = vec![0.0; lat.n];
        let mut forcing = |x: f64| {
            cfg.forcing_basis(x, &mut basis);
            sys.forcing.at(&basis)
        };
        let last = plan.points.last().map_or(0, |&(j, _)| j + 1);
        let mut states = Vec::with_capacity(last + 1);
        let (mut y, mut z) = (sys.start, sys.start_velocity);
        states.push([y, z, acceleration(cfg, sys.goal, y, z, forcing(lat.x[0]))]);
        for j in 0..last {
            let f = rk4_phase_stages(lat.x[j], lat.h, cfg.alpha_x).0.map(&mut forcing);
            (y, z) = rk4_step(cfg, sys.goal, y, z, lat.h, f);
            states.push([y, z, acceleration(cfg, sys.goal, y, z, forcing(lat.x[j + 1]))]);
        }
        self.sample(plan, sys, |j, theta| hermite(&states[j], &states[j + 1], theta, lat.h))
    }

    /// Samples at the plan's points from `at(j, θ)`, `(y, y')` a fraction θ into lattice
    /// interval j; `y''` from the ODE with the forcing term evaluated at the point.
    fn sample(&self, plan: &Plan, sys: Scalar<'_>, at: impl Fn(usize, f64) -> (f64, f64)) -> Vec<Sample> {
        let cfg = &self.config;
        let mut basis = vec![0.0; self.lattice.n];
        plan.points
            .iter()
            .zip(&plan.phase)
            .map(|(&(j, theta), &x)| {
                let (y, dy) = at(j, theta);
                cfg.forcing_basis(x, &mut basis);
                Sample { y, dy, ddy: acceleration(cfg, sys.goal, y, dy, sys.forcing.at(&basis)) }
            })
            .collect()
    }

    /// The per-dimension sensitivity matrix at the plan's points: row i, column
    /// `Unit::index`, holding `∂y(s_i)/∂p` for that parameter.
    pub(crate) fn unit_responses(&self, plan: &Plan) -> nalgebra::DMatrix<f64> {
        let lat = &*self.lattice;
        let cols = lat.n + 3;
        let mut phi = nalgebra::DMatrix::zeros(plan.len(), cols);
        for (i, &(j, theta)) in plan.points.iter().enumerate() {
            let (a, b) = (&lat.unit[j * cols..(j + 1) * cols], &lat.unit[(j + 1) * cols..(j + 2) * cols]);
            for unit in Unit::all(lat.n) {
                let c = unit.index();
                phi[(i, c)] = hermite(&a[c], &b[c], theta, lat.h).0;
            }
        }
        phi
    }
}

/// Cubic Hermite interpolation of `y` from `(y, y')` and of `y'` from `(y', y'')` at both
/// ends of a lattice interval of length `h`, at fraction `theta`.
fn hermite(a: &[f64; 3], b: &[f64; 3], theta: f64, h: f64) -> (f64, f64) {
    let (t2, t3) = (theta * theta, theta * theta * theta);
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = t3 - 2.0 * t2 + theta;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = t3 - t2;
    (h00 * a[0] + h10 * h * a[1] + h01 * b[0] + h11 * h * b[1], h00 * a[1] + h10 * h * a[2] + h01 * b[1] + h11 * h * b[2])
}

/// Most threads that compute a lattice's stage basis (a thread costs tens of microseconds; the
/// shipped model's basis is about 20 ms on one core).
const BASIS_THREADS: usize = 4;

/// Lattice steps whose stage basis is computed at a time (800 kB for the shipped model's 25
/// basis functions).
const BASIS_BLOCK: usize = 1024;

/// φk at the four RK4 stages of each step from `xs` (lattice points, step `h`) into `out`,
/// `[(j·4 + stage)·n + k]`, on scoped threads of its own (each step's values do not depend
/// on the others'; a cold start waits on them). Not on rayon: `Solver::new` builds a lattice
/// inside a `OnceLock` that rayon workers wait on, and a rayon loop here could make a worker
/// that waits (or this very thread, stealing work) deadlock. A scoped thread waits on nothing.
fn stage_basis(cfg: &Config, xs: &[f64], h: f64, out: &mut [f64]) {
    let n = cfg.n_basis;
    let fill = |out: &mut [f64], xs: &[f64]| {
        for (out, &xj) in out.chunks_exact_mut(4 * n).zip(xs) {
            let stages = rk4_phase_stages(xj, h, cfg.alpha_x).0;
            for (xs, o) in stages.into_iter().zip(out.chunks_exact_mut(n)) {
                cfg.forcing_basis(xs, o);
            }
        }
    };
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get()).clamp(1, BASIS_THREADS);
    let per = xs.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        let mut parts = out.chunks_mut(per * 4 * n).zip(xs.chunks(per));
        let first = parts.next();
        for (out, xs) in parts {
            scope.spawn(move || fill(out, xs));
        }
        if let Some((out, xs)) = first {
            fill(out, xs);
        }
    });
}

impl Lattice {
    fn new(cfg: &Config) -> Lattice {
        let steps = cfg.integration_steps;
        let n = cfg.n_basis;
        let h = 1.0 / steps as f64;
        let mut x = Vec::with_capacity(steps + 1);
        x.push(1.0);
        for j in 0..steps {
            let next = rk4_phase_stages(x[j], h, cfg.alpha_x).1;
            x.push(next);
        }
        // Every unit system advanced together, one lattice step at a time: the same linear
        // system with other inputs, so one loop over the systems (which the compiler
        // vectorizes) does each RK4 step for all of them, where one system at a time waited on
        // each step's latency. The arithmetic per system is `rk4_step`'s, in its order, so the
        // values are the same to the last bit as `Solver::integrate`'s.
        let systems: Vec<(f64, f64, f64, Option<usize>)> = Unit::all(n).map(Unit::system).collect();
        let goal: Vec<f64> = systems.iter().map(|s| s.0).collect();
        let (mut y, mut z): (Vec<f64>, Vec<f64>) = systems.iter().map(|s| (s.1, s.2)).unzip();
        // The forcing of every system at a basis row: the first three have no driver (0), the
        // weights' are driven by φk in order (`Unit::all`).
        debug_assert!(systems.iter().enumerate().all(|(c, s)| s.3 == c.checked_sub(3)));
        let m = systems.len();
        let mut f = vec![vec![0.0; m]; 5];
        let mut unit = Vec::with_capacity(m * (steps + 1));
        let mut record = |y: &[f64], z: &[f64], f: &[f64]| {
            unit.extend(y.iter().zip(z).zip(f).zip(&goal).map(|(((&y, &z), &f), &g)| [y, z, acceleration(cfg, g, y, z, f)]));
        };
        cfg.forcing_basis(x[0], &mut f[4][3..]);
        record(&y, &z, &f[4]);
        // The basis at every RK4 stage, a block of steps at a time into one buffer: a million
        // exponentials for the shipped model, most of the lattice's cost. Kept whole, the
        // stage basis was 6.5 MB that a cold start spent a third of its page faults on; a
        // block stays in cache. A step's first stage is its lattice point, so the basis at
        // point j + 1 is the next step's first stage (at a block's end, computed alone).
        let mut block = vec![0.0; BASIS_BLOCK.min(steps) * 4 * n];
        for first in (0..steps).step_by(BASIS_BLOCK) {
            let len = BASIS_BLOCK.min(steps - first);
            stage_basis(cfg, &x[first..first + len], h, &mut block[..len * 4 * n]);
            for j in first..first + len {
                let at = (j - first) * 4 * n;
                for (st, fs) in f.iter_mut().enumerate() {
                    match block.get(at + st * n..at + (st + 1) * n).filter(|_| st < 4 || j + 1 < first + len) {
                        Some(basis) => fs[3..].copy_from_slice(basis),
                        None => cfg.forcing_basis(x[j + 1], &mut fs[3..]),
                    }
                }
                let systems = y.iter_mut().zip(z.iter_mut()).zip(&goal).zip(f[0].iter().zip(&f[1]).zip(f[2].iter().zip(&f[3])));
                for (((y, z), &g), ((&f0, &f1), (&f2, &f3))) in systems {
                    (*y, *z) = rk4_step(cfg, g, *y, *z, h, [f0, f1, f2, f3]);
                }
                record(&y, &z, &f[4]);
            }
        }
        Lattice { steps, h, n, x, unit, time_fit: OnceLock::new() }
    }

    /// Lattice index at or below `s` and the remaining step.
    fn locate(&self, s: f64) -> (usize, f64) {
        let mut j = ((s * self.steps as f64).floor() as usize).min(self.steps);
        let mut hq = s - j as f64 * self.h;
        if hq < 0.0 {
            // `s·steps` rounded up across a lattice point.
            j -= 1;
            hq = s - j as f64 * self.h;
        }
        (j, hq.max(0.0))
    }
}

/// Rejects grids that leave [0, 1], are not finite, or decrease.
pub(crate) fn check_grid(grid: &[f64]) -> Result<(), Error> {
    let mut prev = 0.0;
    for (index, &value) in grid.iter().enumerate() {
        let reason = if !value.is_finite() {
            "not finite"
        } else if !(0.0..=1.0).contains(&value) {
            "outside [0, 1]"
        } else if value < prev {
            "grid decreases"
        } else {
            prev = value;
            continue;
        };
        return Err(Error::InvalidGrid { index, value, reason });
    }
    Ok(())
}

fn acceleration(cfg: &Config, goal: f64, y: f64, z: f64, f: f64) -> f64 {
    cfg.alpha_z * (cfg.beta_z * (goal - y) - z) + f
}

/// One classical RK4 step of the transformation system, given the forcing at its stages.
fn rk4_step(cfg: &Config, goal: f64, y: f64, z: f64, h: f64, f: [f64; 4]) -> (f64, f64) {
    let k1 = (z, acceleration(cfg, goal, y, z, f[0]));
    let (y2, z2) = (y + 0.5 * h * k1.0, z + 0.5 * h * k1.1);
    let k2 = (z2, acceleration(cfg, goal, y2, z2, f[1]));
    let (y3, z3) = (y + 0.5 * h * k2.0, z + 0.5 * h * k2.1);
    let k3 = (z3, acceleration(cfg, goal, y3, z3, f[2]));
    let (y4, z4) = (y + h * k3.0, z + h * k3.1);
    let k4 = (z4, acceleration(cfg, goal, y4, z4, f[3]));
    (y + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0), z + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1))
}

/// The phase at the four RK4 stages of a step of length `h` from `x`, and at its end.
fn rk4_phase_stages(x: f64, h: f64, alpha_x: f64) -> ([f64; 4], f64) {
    let k1 = -alpha_x * x;
    let x2 = x + 0.5 * h * k1;
    let k2 = -alpha_x * x2;
    let x3 = x + 0.5 * h * k2;
    let k3 = -alpha_x * x3;
    let x4 = x + h * k3;
    let k4 = -alpha_x * x4;
    ([x, x2, x3, x4], x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// A rollout from the lattice's unit responses against integrating the same system afresh
    /// (every basis value evaluated at every stage): the same RK4, so only rounding parts
    /// them. A parameter put in another's place (start for goal, one weight for the next)
    /// is off by pixels.
    #[test]
    fn a_rollout_from_unit_responses_equals_integrating_the_system() {
        let solver = Solver::new(Config::default()).unwrap();
        let n = solver.config().n_basis;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let grid: Vec<f64> = (0..=300).map(|i| (i as f64 / 300.0).powf(1.7)).collect();
        let plan = solver.plan(&grid).unwrap();
        for _ in 0..6 {
            let w: Vec<f64> = (0..n).map(|_| rng.random_range(-3000.0..3000.0)).collect();
            let start_velocity = rng.random_range(-100.0..100.0);
            let sys = Scalar { forcing: Forcing::Weights(&w), goal: rng.random_range(0.0..40.0), start: rng.random_range(0.0..40.0), start_velocity };
            let (ours, fresh) = (solver.rollout(&plan, sys), solver.integrate(&plan, sys));
            for (a, b) in ours.iter().zip(&fresh) {
                // y is tens of px, y' hundreds of px per unit s, y'' ten thousands.
                assert!((a.y - b.y).abs() < 1e-10 && (a.dy - b.dy).abs() < 1e-8 && (a.ddy - b.ddy).abs() < 1e-6, "{a:?} vs {b:?}");
            }
        }
    }

    /// The regressors with the underflow shortcut against every exponential taken: the same
    /// bits, on a grid dense enough to cross each narrow basis function's cut-off.
    #[test]
    fn the_basis_without_underflowing_exponentials_is_the_same_to_the_bit() {
        let cfg = Config::default();
        let (mut ours, mut all) = (vec![0.0; cfg.n_basis], vec![0.0; cfg.n_basis]);
        for i in 0..=20_000 {
            let x = (-cfg.alpha_x * i as f64 / 20_000.0).exp();
            cfg.forcing_basis(x, &mut ours);
            let psi: Vec<f64> = cfg.centers.iter().zip(&cfg.widths).map(|(c, h)| (-h * (x - c) * (x - c)).exp()).collect();
            let sum: f64 = psi.iter().sum();
            for (a, p) in all.iter_mut().zip(&psi) {
                *a = p * if sum > 0.0 { x / sum } else { 0.0 };
            }
            assert!(ours.iter().zip(&all).all(|(a, b)| a.to_bits() == b.to_bits()), "x = {x}: {ours:?} vs {all:?}");
        }
    }
}
