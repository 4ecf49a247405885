//! How an ensemble's networks ([`crate::Model::members`]) are joined into one output per
//! image: every network's raw outputs averaged (checked against the image's ink where it is at
//! hand: the default), or only those of the largest group of networks that read the digit alike.
//!
//! Why a second way: real writers start an 8 at the top right or at the top centre, a 4 in
//! one stroke or two, and the image often does not say which. Two networks may then each draw
//! one of the ways, and the mean of their outputs is a path neither drew (a knot through
//! both). The majority averages networks that agree and outvotes one that reads the digit
//! another way. Measured on the tuning writers (`cargo xtask eval --pen --part tuning
//! --combine majority --agree-px R`, three networks, docs/nets.md "Ensembles") it traced no
//! closer than the mean. What did: the mean, checked against the ink where the image is at
//! hand ([`Combine::BestOnInk`], the default): a knot agrees poorly with the strokes, and the
//! one network whose own path follows them better stands instead.

use dmp::Solver;

use crate::{Error, Head};

/// How an ensemble's raw outputs are joined ([`crate::Model::combine`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Combine {
    /// The mean of every network's raw outputs.
    Mean,
    /// The largest group of networks that agree with one of them (the same number of
    /// segments, and its path within `agree_px` of that one's by DTW, in the network's frame:
    /// the crop's 40 px grid for a crop-frame model), averaged. Ties go to the group whose
    /// centre is nearest all the networks (the medoid), then to the earlier network.
    Majority {
        /// Largest DTW (cost / (n + m), network pixels) between two paths read alike.
        agree_px: f64,
    },
    /// The mean, as [`Combine::Mean`]; but where the image is at hand (`nets::trace` and the
    /// search for every digit score each candidate crop), one network's own output instead
    /// where its path agrees with the crop's ink (`Traced::agreement`) better than the mean's
    /// by more than `margin` (and best of the networks).
    BestOnInk {
        /// The least gain in agreement (0–1) for one network's own path to replace the mean's.
        margin: f64,
    },
}

impl Default for Combine {
    /// [`Combine::BestOnInk`] with [`INK_MARGIN`].
    fn default() -> Combine {
        Combine::BestOnInk { margin: INK_MARGIN }
    }
}

/// [`Combine::default`]'s margin: of 0, 0.02, 0.05, 0.1 and 0.2 the one that traced the tuning
/// writers closest (`cargo xtask eval --pen --part tuning --combine best-on-ink --ink-margin M`,
/// docs/nets.md "Ensembles").
pub const INK_MARGIN: f64 = 0.02;

/// The agreement radius `eval --combine majority` uses unless told (network pixels): of 0.5,
/// 1, 1.5, 2 and 3 px the one that traced the tuning writers closest with three networks.
pub const AGREE_PX: f64 = 2.0;

/// Points each network's path is sampled at to be compared.
const POINTS: usize = 64;

impl Combine {
    /// Checks the option, naming it.
    pub fn check(&self) -> Result<(), Error> {
        match *self {
            Combine::Majority { agree_px } if !(agree_px.is_finite() && agree_px >= 0.0) => {
                Err(Error::Config(format!("the ensemble's agreement radius must be a finite number of pixels ≥ 0; got {agree_px}")))
            }
            Combine::BestOnInk { margin } if !(margin.is_finite() && margin >= 0.0) => {
                Err(Error::Config(format!("the ensemble's ink margin must be a finite number ≥ 0; got {margin}")))
            }
            _ => Ok(()),
        }
    }

    /// One image's output from each network's raw output (`outputs`, one slice per network,
    /// each of `head`'s length), without the image ([`Combine::BestOnInk`] is the mean here).
    pub fn join(&self, head: Head, solver: &Solver, outputs: &[&[f64]]) -> Result<Vec<f64>, Error> {
        let group: Vec<usize> = match *self {
            _ if outputs.len() < 2 => (0..outputs.len()).collect(),
            Combine::Mean | Combine::BestOnInk { .. } => (0..outputs.len()).collect(),
            Combine::Majority { agree_px } => majority(head, solver, outputs, agree_px)?,
        };
        let Some(&first) = group.first() else { return Err(Error::Input("an ensemble of no networks".into())) };
        let mut mean = vec![0.0; outputs[first].len()];
        for &k in &group {
            mean.iter_mut().zip(outputs[k]).for_each(|(m, v)| *m += v);
        }
        let n = group.len() as f64;
        Ok(mean.into_iter().map(|m| m / n).collect())
    }
}

/// The networks of [`Combine::Majority`]'s group, in order.
fn majority(head: Head, solver: &Solver, outputs: &[&[f64]], agree_px: f64) -> Result<Vec<usize>, Error> {
    let paths: Vec<Vec<f64>> = outputs.iter().map(|o| head.path(solver, o, POINTS).map(|p| dmp::path::flat_rows(&p))).collect::<Result<_, _>>()?;
    let counts: Vec<usize> = outputs.iter().map(|o| head.count(o)).collect();
    let n = outputs.len();
    let mut d = vec![0.0; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let a = metrics::Points::new(&paths[i], head.layout.dim)?;
            let b = metrics::Points::new(&paths[j], head.layout.dim)?;
            let px = metrics::dtw(a, b, &Default::default())?.px();
            d[i * n + j] = px;
            d[j * n + i] = px;
        }
    }
    let mut groups: Vec<Vec<usize>> = (0..n).map(|i| (0..n).filter(|&j| counts[j] == counts[i] && d[i * n + j] <= agree_px).collect()).collect();
    let spread: Vec<f64> = (0..n).map(|i| (0..n).map(|j| d[i * n + j]).sum()).collect();
    // The centre with the most networks around it; of equals, the medoid; then the earlier.
    let centre = (0..n).min_by(|&a, &b| groups[b].len().cmp(&groups[a].len()).then(spread[a].total_cmp(&spread[b])).then(a.cmp(&b))).unwrap_or(0);
    Ok(groups.swap_remove(centre))
}
