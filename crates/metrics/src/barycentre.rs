//! DTW barycentre averaging (DBA): one sequence that lies, point by point, amid the points of
//! several others that DTW aligns with it.

use crate::{DtwOptions, Error, Points, dtw};

/// DTW barycentre averaging: `rounds` times, each point of the guess moves to the mean of the
/// points of `sequences` that DTW aligns with it (every point is aligned with at least one).
/// Returns the refined guess, flat like the input (point after point). A better average for
/// DTW than the pointwise mean, which averages same-numbered points however the sequences are
/// shifted along their length.
///
/// Errors: no sequences (`Empty { which: "b" }`), or what [`dtw`] refuses (empty or
/// non-finite sequences, mismatched dimensions).
pub fn barycentre(guess: Points<'_>, sequences: &[Points<'_>], rounds: usize) -> Result<Vec<f64>, Error> {
    if sequences.is_empty() {
        return Err(Error::Empty { which: "b" });
    }
    let (n, dim) = (guess.len(), guess.dim());
    let mut g: Vec<f64> = (0..n).flat_map(|i| guess.point(i).iter().copied()).collect();
    let with_path = DtwOptions { with_path: true, ..Default::default() };
    for _ in 0..rounds {
        let mut sum = vec![0.0; n * dim];
        let mut count = vec![0usize; n];
        for s in sequences {
            let d = dtw(Points::new(&g, dim)?, *s, &with_path)?;
            for (i, j) in d.path.expect("DTW returns its path when asked") {
                for (c, v) in s.point(j).iter().enumerate() {
                    sum[i * dim + c] += v;
                }
                count[i] += 1;
            }
        }
        for (i, &k) in count.iter().enumerate() {
            for c in 0..dim {
                g[i * dim + c] = sum[i * dim + c] / k as f64;
            }
        }
    }
    Ok(g)
}
