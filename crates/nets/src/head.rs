//! What a network's output vector means: one primitive, or (beyond the paper, for digits
//! with sharp corners) up to K AL-DMP segments and how many of them the path has.
//!
//! One AL-DMP cannot turn a sharp corner (its path is smooth), so `synth` splits the digits
//! 1, 2, 3, 4, 5 and 7 at their corners into smooth segments (1 to 3 of them). A segmented
//! head outputs K slots of P parameters, then K logits whose arg-max is the segment count
//! minus one: `[p_1 | … | p_K | logit_1 … logit_K]`. Training puts the path loss (eq 25) on
//! each slot the sample has, none on the others, and a cross-entropy on the count
//! (`train.rs`); the path is the used slots' paths joined at the corners. A count head keeps
//! the output digit-agnostic (any stroke drawing with up to K smooth pieces), where per-digit
//! heads behind a classifier would tie it to the ten digits.

use dmp::{Kind, Layout, Solver};
use nalgebra::DMatrix;

use crate::Error;

/// The meaning of a network's output vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Head {
    /// The primitive of one slot.
    pub layout: Layout,
    /// Slots K: 1 is the paper's single primitive (no logits), more is a segmented head.
    pub segments: usize,
}

impl Head {
    /// Most slots a head may have (5, the digit with most corners, has 3 segments).
    pub const MAX_SEGMENTS: usize = 8;

    /// Output values per sample: P, or K·P + K.
    pub fn outputs(&self) -> usize {
        if self.segments <= 1 { self.layout.len() } else { self.segments * (self.layout.len() + 1) }
    }

    /// Checks the slot count and that segments are AL-DMPs (a time DMP's segments would each
    /// need their own timing).
    pub fn validate(&self) -> Result<(), Error> {
        if self.segments == 0 || self.segments > Head::MAX_SEGMENTS {
            return Err(Error::Config(format!("segments must be 1 to {}, got {}", Head::MAX_SEGMENTS, self.segments)));
        }
        if self.segments > 1 && self.layout.kind != Kind::ArcLength {
            return Err(Error::Config("a segmented head needs AL-DMP segments, not time DMPs".into()));
        }
        Ok(())
    }

    /// How many segments the output `params` (raw, one sample) says the path has.
    pub fn count(&self, params: &[f64]) -> usize {
        if self.segments <= 1 {
            return 1;
        }
        let logits = &params[self.segments * self.layout.len()..self.outputs()];
        1 + (0..logits.len()).fold(0, |best, k| if logits[k] > logits[best] { k } else { best })
    }

    /// The parameters of the segments the output has, in order.
    pub fn segment_params<'a>(&self, params: &'a [f64]) -> Vec<&'a [f64]> {
        let p = self.layout.len();
        (0..self.count(params)).map(|k| &params[k * p..(k + 1) * p]).collect()
    }

    /// The path of one sample's raw output, about `points` samples in all: uniform normalized
    /// arc length for AL-DMPs (each segment gets points in proportion to its length, its
    /// first point dropped where it joins the previous segment), uniform time on [0, τ] for
    /// a time DMP.
    pub fn path(&self, solver: &Solver, params: &[f64], points: usize) -> Result<DMatrix<f64>, Error> {
        if params.len() != self.outputs() {
            return Err(Error::Input(format!("{} output values, the head has {}", params.len(), self.outputs())));
        }
        let segments = self.segment_params(params);
        if segments.len() == 1 {
            return one_path(self.layout, solver, segments[0], points);
        }
        let lengths: Vec<f64> =
            segments.iter().map(|p| dmp::AlDmp::from_vec(p, self.layout.dim, self.layout.n_basis).map(|a| a.length().max(1e-9))).collect::<Result<_, _>>()?;
        let total: f64 = lengths.iter().sum();
        let mut rows: Vec<DMatrix<f64>> = Vec::with_capacity(segments.len());
        for (k, (p, len)) in segments.iter().zip(&lengths).enumerate() {
            let n = ((points as f64 * len / total).round() as usize).max(2);
            let y = one_path(self.layout, solver, p, n)?;
            rows.push(if k == 0 { y } else { y.rows(1, n - 1).into_owned() });
        }
        let n: usize = rows.iter().map(|r| r.nrows()).sum();
        let mut out = DMatrix::zeros(n, self.layout.dim);
        let mut at = 0;
        for r in rows {
            out.rows_mut(at, r.nrows()).copy_from(&r);
            at += r.nrows();
        }
        Ok(out)
    }
}

/// A gap between one segment's goal and the next one's start above which the pen was lifted
/// between them, in the network's frame (the crop's 40-px grid). Segments split at a corner of
/// one stroke are trained to meet exactly (their targets share the corner point); the pen
/// lifts of real writers' digits leave gaps of several pixels (`synth::pen`).
pub const PEN_LIFT_GAP: f64 = 1.5;

impl Head {
    /// For each segment the output has, whether the pen is lifted before it (always true for
    /// the first): its start `y0` lies more than `gap` from where the previous segment's path
    /// ends (integrated to s = 1: a path-optimal AL-DMP's goal `g` is a free parameter, often
    /// far from its last point). `gap` is in the frame of `params` ([`PEN_LIFT_GAP`] in the
    /// network's).
    pub fn pen_lifts(&self, solver: &Solver, params: &[f64], gap: f64) -> Result<Vec<bool>, Error> {
        let d = self.layout.dim;
        let segments = self.segment_params(params);
        let mut out = Vec::with_capacity(segments.len());
        let mut end: Option<Vec<f64>> = None;
        for p in &segments {
            let start = &p[..d];
            out.push(end.as_ref().is_none_or(|e| e.iter().zip(start).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt() > gap));
            let y = one_path(self.layout, solver, p, 2)?;
            end = Some((0..d).map(|c| y[(1, c)]).collect());
        }
        Ok(out)
    }

    /// The output's strokes in writing order, each its segments' paths joined (about `points`
    /// samples in all, shared as [`Head::path`] shares them), split where [`Head::pen_lifts`]
    /// says the pen was lifted; with the index of each stroke's first segment.
    pub fn strokes(&self, solver: &Solver, params: &[f64], points: usize, gap: f64) -> Result<Vec<(usize, DMatrix<f64>)>, Error> {
        if params.len() != self.outputs() {
            return Err(Error::Input(format!("{} output values, the head has {}", params.len(), self.outputs())));
        }
        if self.segments <= 1 {
            return Ok(vec![(0, self.path(solver, params, points)?)]);
        }
        let lifts = self.pen_lifts(solver, params, gap)?;
        let p = self.layout.len();
        let mut out = Vec::new();
        let mut k = 0;
        while k < lifts.len() {
            let end = (k + 1..lifts.len()).find(|&j| lifts[j]).unwrap_or(lifts.len());
            // The stroke's segments as a head of their own (count logits set to pick them all).
            let sub = Head { layout: self.layout, segments: end - k };
            let mut v: Vec<f64> = params[k * p..end * p].to_vec();
            if sub.segments > 1 {
                v.extend((0..sub.segments).map(|j| if j + 1 == sub.segments { 1.0 } else { 0.0 }));
            }
            let share = (points * (end - k)).div_ceil(lifts.len()).max(2);
            out.push((k, sub.path(solver, &v, share)?));
            k = end;
        }
        Ok(out)
    }
}

/// The path of one primitive's parameters at `points` samples.
pub(crate) fn one_path(layout: Layout, solver: &Solver, params: &[f64], points: usize) -> Result<DMatrix<f64>, Error> {
    let grid = dmp::path::uniform_grid(points);
    Ok(match layout.kind {
        // The path is linear in the parameters on a fixed grid (`Y = Φ p`, docs/dmp.md): Φ of
        // each grid is computed once per process, and a path is then a product instead of an
        // integration (the same values to rounding: `dmp`'s tests hold Φ to the integrator).
        Kind::ArcLength => {
            dmp::AlDmp::from_vec(params, layout.dim, layout.n_basis)?;
            static PHI: std::sync::OnceLock<dmp::PhiCache> = std::sync::OnceLock::new();
            PHI.get_or_init(dmp::PhiCache::new).get(solver, Kind::ArcLength, &grid, layout.dim)?.apply(params)?
        }
        Kind::Time => {
            let t: Vec<f64> = grid.iter().map(|u| u * solver.config().tau).collect();
            dmp::TimeDmp::from_vec(params, layout.dim, layout.n_basis)?.integrate(solver, &t)?.y
        }
    })
}
