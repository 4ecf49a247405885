//! Time schedules `s(t)`: normalized arc length as a function of time on `[0, T]`.

use crate::Error;

/// A time schedule: `s(0) = 0`, `s(T) = 1`, strictly increasing inside `(0, T)`.
pub trait Schedule {
    /// The duration T in seconds.
    fn duration(&self) -> f64;
    /// `(s, ṡ, s̈)` at time `t ∈ [0, T]`.
    fn eval(&self, t: f64) -> (f64, f64, f64);
}

/// The fifth-order polynomial of section V: `s(0) = ṡ(0) = s̈(0) = ṡ(T) = s̈(T) = 0`,
/// `s(T) = 1`, i.e. `s = 10r³ − 15r⁴ + 6r⁵` with `r = t/T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quintic {
    duration: f64,
}

impl Quintic {
    /// A quintic schedule of duration `duration` seconds (finite, positive).
    pub fn new(duration: f64) -> Result<Quintic, Error> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::Schedule(format!("duration must be finite and positive, got {duration}")));
        }
        Ok(Quintic { duration })
    }

    /// The unit-duration profile `(σ, σ', σ'')` at `r ∈ [0, 1]`.
    pub fn unit(r: f64) -> (f64, f64, f64) {
        let (r2, r3) = (r * r, r * r * r);
        (10.0 * r3 - 15.0 * r3 * r + 6.0 * r3 * r2, 30.0 * r2 - 60.0 * r3 + 30.0 * r2 * r2, 60.0 * r - 180.0 * r2 + 120.0 * r3)
    }
}

impl Schedule for Quintic {
    fn duration(&self) -> f64 {
        self.duration
    }

    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let t_max = self.duration;
        let (s, ds, dds) = Quintic::unit((t / t_max).clamp(0.0, 1.0));
        (s, ds / t_max, dds / (t_max * t_max))
    }
}

/// The temporal scaling of s-MNIST-TS: `g(s) = a s² + (1 − a) s` applied to an inner
/// schedule, `a ∈ [−1, 1]` (so `g` is increasing on [0, 1]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Warped<S> {
    inner: S,
    a: f64,
}

impl<S: Schedule> Warped<S> {
    /// Warps `inner` by `g(s) = a s² + (1 − a) s`; errors unless `−1 ≤ a ≤ 1`.
    pub fn new(inner: S, a: f64) -> Result<Warped<S>, Error> {
        if !(-1.0..=1.0).contains(&a) {
            return Err(Error::Schedule(format!("warp parameter a must lie in [-1, 1], got {a}")));
        }
        Ok(Warped { inner, a })
    }
}

impl<S: Schedule> Schedule for Warped<S> {
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (s, ds, dds) = self.inner.eval(t);
        let a = self.a;
        let (g, dg, ddg) = (a * s * s + (1.0 - a) * s, 2.0 * a * s + 1.0 - a, 2.0 * a);
        (g, dg * ds, ddg * ds * ds + dg * dds)
    }
}

/// A user schedule given as a function `s(t)`; `ṡ` and `s̈` are taken by central
/// differences with step `T·1e-4` (one-sided at the ends).
pub struct Custom<F> {
    duration: f64,
    f: F,
}

impl<F: Fn(f64) -> f64> Custom<F> {
    /// Wraps `f` as a schedule of duration `duration`; the result still has to pass
    /// [`validate`] (which [`crate::sample`] runs).
    pub fn new(duration: f64, f: F) -> Result<Custom<F>, Error> {
        Quintic::new(duration)?;
        Ok(Custom { duration, f })
    }
}

impl<F> std::fmt::Debug for Custom<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Custom").field("duration", &self.duration).finish_non_exhaustive()
    }
}

impl<F: Fn(f64) -> f64> Schedule for Custom<F> {
    fn duration(&self) -> f64 {
        self.duration
    }

    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let t_max = self.duration;
        let h = t_max * 1e-4;
        let t = t.clamp(0.0, t_max);
        let (a, b) = ((t - h).max(0.0), (t + h).min(t_max));
        let c = 0.5 * (a + b);
        let (fa, fc, fb) = ((self.f)(a), (self.f)(c), (self.f)(b));
        let half = 0.5 * (b - a);
        ((self.f)(t), (fb - fa) / (b - a), (fb - 2.0 * fc + fa) / (half * half))
    }
}

/// Checks `s(0) = 0`, `s(T) = 1` and that `s` strictly increases between `samples`
/// evenly spaced times; names the first time where it does not.
pub fn validate(schedule: &dyn Schedule, samples: usize) -> Result<(), Error> {
    let t_max = schedule.duration();
    let (s0, _, _) = schedule.eval(0.0);
    let (s1, _, _) = schedule.eval(t_max);
    if !(s0.abs() < 1e-9 && (s1 - 1.0).abs() < 1e-9) {
        return Err(Error::Schedule(format!("s(0) must be 0 and s(T) must be 1, got {s0} and {s1}")));
    }
    let mut prev = s0;
    for i in 1..=samples {
        let t = t_max * i as f64 / samples as f64;
        let (s, ds, dds) = schedule.eval(t);
        if ![s, ds, dds].iter().all(|v| v.is_finite()) {
            return Err(Error::Schedule(format!("s(t) is not finite at t = {t} s")));
        }
        // Equal neighbours are only a plateau away from the ends: next to s = 1 (or 0) a
        // schedule with ṡ(T) = 0 is flatter than f64 can resolve, e.g. the TS warp at a = −1.
        let near_end = s > 1.0 - 1e-12 || prev < 1e-12;
        if s < prev || (s == prev && !near_end) {
            return Err(Error::Schedule(format!("s(t) is not strictly increasing at t = {t:.6} s ({prev} → {s})")));
        }
        prev = s;
    }
    Ok(())
}
