//! The DMP constants: one serializable struct, defaults of the original implementation.

use serde::{Deserialize, Serialize};

use crate::Error;

/// Constants shared by the normalized AL-DMP and the time DMP.
///
/// Defaults are those of the original implementation of the paper's ref. \[3\]
/// (docs/dmp.md, "Systems"): `N = 25`, `αz = 48`, `βz = αz/4`, `αx = 2`, centres
/// `c = exp(−αx·linspace(0, 1, N))`, widths `σk² = (diff(c)/2)²` (last one
/// repeated) so that `Ψk(x) = exp(−hk (x − ck)²)` with `hk = 1/(2σk²)`; time
/// DMPs use `τ = 3 s` and `dt = 0.01 s`.
///
/// Every dataset and checkpoint stores the `Config` it was made with, and
/// [`Config::ensure_same`] turns a mismatch into an error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Number of basis functions N.
    pub n_basis: usize,
    /// Damping gain αz of the transformation system.
    pub alpha_z: f64,
    /// Stiffness ratio βz (stiffness is αz·βz).
    pub beta_z: f64,
    /// Decay rate αx of the phase system `x' = −αx x`.
    pub alpha_x: f64,
    /// Basis centres ck in phase x (length N).
    pub centers: Vec<f64>,
    /// Basis widths hk of `Ψk(x) = exp(−hk (x − ck)²)` (length N).
    pub widths: Vec<f64>,
    /// Duration τ of a time DMP, in seconds.
    pub tau: f64,
    /// Sample period of a time DMP, in seconds.
    pub dt: f64,
    /// RK4 steps over the unit phase interval [0, 1] (see `integrate.rs`).
    pub integration_steps: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config::with_basis(25)
    }
}

impl Config {
    /// The default constants with `n_basis` basis functions placed as in the original.
    pub fn with_basis(n_basis: usize) -> Config {
        Config::with_phase(n_basis, 2.0)
    }

    /// The default constants with `n_basis` basis functions and phase decay `alpha_x`, the
    /// centres and widths placed for that decay as in the original (see [`Config`]).
    pub fn with_phase(n_basis: usize, alpha_x: f64) -> Config {
        let alpha_z = 48.0;
        let centers: Vec<f64> = (0..n_basis)
            .map(|k| {
                let u = if n_basis > 1 { k as f64 / (n_basis - 1) as f64 } else { 0.0 };
                (-alpha_x * u).exp()
            })
            .collect();
        let mut sigma2: Vec<f64> = centers.windows(2).map(|c| ((c[1] - c[0]) / 2.0).powi(2)).collect();
        let last = sigma2.last().copied().unwrap_or(0.25);
        sigma2.push(last);
        let widths = sigma2.iter().map(|s2| 1.0 / (2.0 * s2)).collect();
        Config { n_basis, alpha_z, beta_z: alpha_z / 4.0, alpha_x, centers, widths, tau: 3.0, dt: 0.01, integration_steps: 8192 }
    }

    /// Number of samples of a time-DMP trajectory on `[0, τ]` with step `dt` (301 by default).
    pub fn time_samples(&self) -> usize {
        (self.tau / self.dt).round() as usize + 1
    }

    /// The sample times `i·dt`, `i = 0..time_samples()`, the last one exactly τ.
    pub fn time_grid(&self) -> Vec<f64> {
        let n = self.time_samples();
        (0..n).map(|i| if i + 1 == n { self.tau } else { i as f64 * self.dt }).collect()
    }

    /// Checks the constants; [`crate::Solver::new`] calls this.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |why: String| Err(Error::InvalidConfig(why));
        if self.n_basis == 0 {
            return bad("n_basis must be at least 1".into());
        }
        if self.centers.len() != self.n_basis || self.widths.len() != self.n_basis {
            return bad(format!("n_basis is {} but there are {} centres and {} widths", self.n_basis, self.centers.len(), self.widths.len()));
        }
        for (name, v) in [("alpha_z", self.alpha_z), ("beta_z", self.beta_z), ("alpha_x", self.alpha_x), ("tau", self.tau), ("dt", self.dt)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and positive, got {v}"));
            }
        }
        if self.centers.iter().chain(&self.widths).any(|v| !v.is_finite()) || self.widths.iter().any(|&h| h <= 0.0) {
            return bad("centres must be finite and widths finite and positive".into());
        }
        if self.integration_steps < 16 {
            return bad(format!("integration_steps must be at least 16, got {}", self.integration_steps));
        }
        let n = self.tau / self.dt;
        if (n - n.round()).abs() > 1e-9 * n.max(1.0) {
            return bad(format!("tau ({}) must be a whole multiple of dt ({})", self.tau, self.dt));
        }
        Ok(())
    }

    /// Errors unless `other` holds the same constants; `what` names the other side
    /// (a dataset, a checkpoint) in the message.
    pub fn ensure_same(&self, other: &Config, what: &str) -> Result<(), Error> {
        if self == other { Ok(()) } else { Err(Error::ConfigMismatch { what: what.to_string() }) }
    }

    /// Phase `x(s) = exp(−αx s)`, the analytic solution of eq 14 with `x(0) = 1`.
    pub fn phase(&self, s: f64) -> f64 {
        (-self.alpha_x * s).exp()
    }

    /// The forcing-term regressors `φk(x) = Ψk(x) / Σn Ψn(x) · x` of eq 8, written into `out`.
    pub fn forcing_basis(&self, x: f64, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.n_basis);
        let mut sum = 0.0;
        for ((o, &c), &h) in out.iter_mut().zip(&self.centers).zip(&self.widths) {
            // Below −746 `exp` gives exactly 0 (the smallest subnormal is e^−744.4), but
            // through libm's underflow path, slow; far from its centre a narrow basis
            // function is there for most of a lattice's million values.
            let a = -h * (x - c) * (x - c);
            let psi = if a < -746.0 { 0.0 } else { a.exp() };
            *o = psi;
            sum += psi;
        }
        // Far outside all centres every Ψ underflows; the forcing term is then zero
        // rather than 0/0.
        let scale = if sum > 0.0 { x / sum } else { 0.0 };
        for o in out.iter_mut() {
            *o *= scale;
        }
    }

    /// Stable bit-level key of the constants, for caches.
    pub(crate) fn cache_key(&self) -> Vec<u64> {
        let mut key = vec![
            self.n_basis as u64,
            self.alpha_z.to_bits(),
            self.beta_z.to_bits(),
            self.alpha_x.to_bits(),
            self.tau.to_bits(),
            self.dt.to_bits(),
            self.integration_steps as u64,
        ];
        key.extend(self.centers.iter().chain(&self.widths).map(|v| v.to_bits()));
        key
    }
}
