//! Snapping a traced path onto its ink (beyond the paper): the network's path is the shape it
//! learnt, a pixel or so beside the strokes of a real digit; a few steps of moving each point
//! across the stroke towards the ink's centre, then fitting the primitive again, put it on the
//! strokes while keeping it an AL-DMP.
//!
//! Each step moves every point along its normal only (never along the path, so the ends do not
//! retract and the points do not bunch), by a fraction of the offset of the ink's centroid on
//! the normal line within [`SnapOptions::reach`]; a point with no ink within reach stays. A
//! light three-point smoothing keeps one noisy point from kinking the path. Then, for a model
//! that stops short of its strokes' tips ([`Ends`]), each free end is lengthened to where its
//! ink ends, less half a stroke width. Written here rather
//! than taken from an image-processing crate: it is a dozen lines over `locate::Gray`, and what
//! matters is the coupling to the AL-DMP refit.

use dmp::{AlDmp, Kind, Solver};
use locate::Gray;
use nalgebra::DMatrix;

use crate::{Error, Head};

/// How [`snap`] moves a path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnapOptions {
    /// Steps.
    pub steps: usize,
    /// How far across the stroke the ink is looked for, either way, in stroke widths
    /// ([`stroke_width`]), and at least one network-grid pixel.
    pub reach: f64,
    /// The fraction of the centroid's offset moved per step.
    pub rate: f64,
    /// Grid values below this are not ink (the crop is stretched: background 0, ink 1).
    pub floor: f32,
    /// Where each stroke's free ends go (not a joint between two segments of one stroke).
    pub ends: Ends,
}

/// Where [`snap_params`] puts a stroke's free ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ends {
    /// As the model's training data calls for ([`Ends::for_kind`]).
    ByModel,
    /// Where the network put them.
    Kept,
    /// Lengthened along the stroke's tangent to where its ink ends, where that is within this
    /// many stroke widths (a tip; see [`snap_params`]).
    ToInk(f64),
}

impl Ends {
    /// [`Ends::ByModel`] for a model trained on `kind`: a model trained on real pen strokes
    /// ([`synth::DatasetKind::Pen`]) stops short of the writer's start and end (on the tuning
    /// writers of `eval --pen`, snapped, a median 0.6–0.7 px along the stroke), so its ends go to
    /// the ink, by at most [`PEN_END_REACH`] widths; the generated kinds' models keep theirs (on
    /// the tuning scenes of `eval --scenes` lengthening them cost 0.02–0.03 px of DTW in every
    /// cell). Other variants are returned as they are.
    pub fn for_kind(self, kind: synth::DatasetKind) -> Ends {
        match (self, kind) {
            (Ends::ByModel, synth::DatasetKind::Pen) => Ends::ToInk(PEN_END_REACH),
            (Ends::ByModel, _) => Ends::Kept,
            (other, _) => other,
        }
    }
}

/// See [`Ends::for_kind`]: the most an end moves, and the ink that must end within it for the
/// end to be a tip. Chosen on the tuning writers of `eval --pen` (40 px / sheet renderings):
/// DTW 0.267 / 0.299 px at 1 width, 0.272 / 0.302 at 0.5 and 0.275 / 0.301 at 2, from 0.276 /
/// 0.307 with the ends kept; start-point error median 0.73 / 0.84 px, from 1.13 / 1.35 (before
/// [`CLOSED_WIDTHS`]).
pub const PEN_END_REACH: f64 = 1.0;

/// See [`snap_params`]: a stroke whose two ends lie closer than this many stroke widths is a
/// closed loop (a 0, an 8 begun and ended at its top), and its ends stay (a straight march
/// from them leaves the curving ink within the reach and crosses the gap). Chosen on the
/// tuning writers of `eval --pen`: DTW 0.266 / 0.297 px at 1, 0.266 / 0.298 at 2, 0.267 /
/// 0.298 at 3, 0.267 / 0.299 without the rule (its sheet 0s 0.36 px, 0.34 with it).
pub const CLOSED_WIDTHS: f64 = 1.0;

impl Default for SnapOptions {
    /// Chosen on generated scenes, whose true paths are known (`cargo xtask eval --scenes`,
    /// docs/nets.md "Snapping onto the ink"): reach 0.75 stroke widths and 8 steps gave a mean
    /// DTW over the twelve cells of 0.149 px (1.0 widths: 0.159; 1.5 widths: 0.182; no
    /// snapping: 0.258). A fixed reach of 1.5 grid px did better there (0.144) on the scenes'
    /// thin strokes but worse on the real photos' thick ones, hence the scaling by the width.
    fn default() -> Self {
        SnapOptions { steps: 8, reach: 0.75, rate: 0.5, floor: 0.25, ends: Ends::ByModel }
    }
}

/// The mean width of the strokes of `grid` along `paths` (in `grid`'s cells): its ink area
/// (cells at 0.5 or more) over the paths' length. Thin strokes want a short reach, thick ones a
/// long one.
pub fn stroke_width(grid: &Gray, n: usize, paths: &[DMatrix<f64>]) -> f64 {
    let k = grid.width as f64 / n as f64;
    let length: f64 = paths.iter().map(|y| (1..y.nrows()).map(|i| (y.row(i) - y.row(i - 1)).norm()).sum::<f64>()).sum::<f64>() * k;
    let ink = grid.data.iter().filter(|&&v| v >= 0.5).count() as f64;
    if length > 0.0 { ink / length } else { 0.0 }
}

/// `path` (rows of points on the network's grid of side `n`) moved onto the ink of `grid`, a
/// sampling of the same square at any resolution (points are scaled by `grid.width / n`);
/// `width` is the strokes' width in `grid`'s cells ([`stroke_width`]).
pub fn snap(grid: &Gray, n: usize, path: &DMatrix<f64>, width: f64, opts: &SnapOptions) -> DMatrix<f64> {
    let k = grid.width as f64 / n as f64;
    let mut p: Vec<[f64; 2]> = (0..path.nrows()).map(|i| [path[(i, 0)] * k, path[(i, 1)] * k]).collect();
    let reach = (opts.reach * width).max(k);
    let step = 0.25_f64.min(reach / 4.0).max(1e-3);
    let taps = (reach / step).floor() as i64;
    for _ in 0..opts.steps {
        if p.len() < 3 {
            break;
        }
        let moved: Vec<[f64; 2]> = (0..p.len())
            .map(|i| {
                let (a, b) = (p[i.saturating_sub(1)], p[(i + 1).min(p.len() - 1)]);
                let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
                let len = tx.hypot(ty);
                if len < 1e-12 {
                    return p[i];
                }
                let normal = [-ty / len, tx / len];
                let (mut sum, mut weight) = (0.0, 0.0);
                for t in -taps..=taps {
                    let u = t as f64 * step;
                    let v = grid.bilinear([p[i][0] + u * normal[0], p[i][1] + u * normal[1]], 0.0) - opts.floor as f64;
                    if v > 0.0 {
                        sum += u * v;
                        weight += v;
                    }
                }
                if weight <= 0.0 {
                    return p[i];
                }
                let shift = opts.rate * sum / weight;
                [p[i][0] + shift * normal[0], p[i][1] + shift * normal[1]]
            })
            .collect();
        p = (0..moved.len())
            .map(|i| {
                if i == 0 || i + 1 == moved.len() {
                    return moved[i];
                }
                let (a, m, b) = (moved[i - 1], moved[i], moved[i + 1]);
                [0.25 * a[0] + 0.5 * m[0] + 0.25 * b[0], 0.25 * a[1] + 0.5 * m[1] + 0.25 * b[1]]
            })
            .collect();
    }
    DMatrix::from_fn(p.len(), 2, |i, j| p[i][j] / k)
}

/// The AL-DMP output `params` of `head` (on the network's grid of side `n`) with every segment
/// snapped onto the ink of `grid` ([`snap`]) and fitted again (`AlDmp::fit_path_optimal`); a
/// segmented head's count logits are kept. Consecutive segments that met before meet again at
/// the mean of their snapped ends; a stroke's free ends (not those of a closed loop,
/// [`CLOSED_WIDTHS`]) go where [`SnapOptions::ends`] says
/// ([`Ends::ByModel`] keeps them here: [`crate::trace`] resolves it for its model). Time-DMP
/// heads are returned as they are.
pub fn snap_params(head: Head, solver: &Solver, grid: &Gray, n: usize, params: &[f64], points: usize, opts: &SnapOptions) -> Result<Vec<f64>, Error> {
    if head.layout.kind != Kind::ArcLength {
        return Ok(params.to_vec());
    }
    let paths: Vec<DMatrix<f64>> =
        head.segment_params(params).into_iter().map(|seg| crate::head::one_path(head.layout, solver, seg, points)).collect::<Result<_, Error>>()?;
    let width = stroke_width(grid, n, &paths);
    let mut snapped: Vec<DMatrix<f64>> = paths.iter().map(|y| snap(grid, n, y, width, opts)).collect();
    // Whether segment `a` ended where `b` begins (one stroke), before the snap.
    let joint = |a: usize, b: usize| (paths[a].row(paths[a].nrows() - 1) - paths[b].row(0)).norm() < 1.0;
    for k in 1..snapped.len() {
        if joint(k - 1, k) {
            let end = snapped[k - 1].nrows() - 1;
            let mean = (snapped[k - 1].row(end) + snapped[k].row(0)) * 0.5;
            snapped[k - 1].row_mut(end).copy_from(&mean);
            snapped[k].row_mut(0).copy_from(&mean);
        }
    }
    if let Ends::ToInk(most) = opts.ends {
        // Each stroke's first and last segment; a stroke whose ends lie within
        // CLOSED_WIDTHS stroke widths of each other is a closed loop, whose ends are no tips.
        let firsts: Vec<usize> = (0..snapped.len()).filter(|&k| k == 0 || !joint(k - 1, k)).collect();
        let scale = grid.width as f64 / n as f64;
        for (j, &a) in firsts.iter().enumerate() {
            let b = firsts.get(j + 1).map_or(snapped.len(), |&next| next) - 1;
            let gap = (snapped[a].row(0) - snapped[b].row(snapped[b].nrows() - 1)).norm() * scale;
            if gap < CLOSED_WIDTHS * width {
                continue;
            }
            snapped[a] = extend(grid, n, &snapped[a], width, End::Start, most);
            snapped[b] = extend(grid, n, &snapped[b], width, End::Finish, most);
        }
    }
    let mut out = params.to_vec();
    let p = head.layout.len();
    for (slot, y) in snapped.iter().enumerate() {
        let fit = AlDmp::fit_path_optimal(solver, y)?.to_vec();
        // A fit that does not follow its snapped points keeps the network's own segment.
        if fits(head, solver, &fit, y)? {
            out[slot * p..(slot + 1) * p].copy_from_slice(&fit);
        }
    }
    Ok(out)
}

/// One end of a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum End {
    Start,
    Finish,
}

/// `y` (points on the network's grid of side `n`) lengthened at `end` along its tangent
/// (from the point a stroke width in) to where the pen must have been for its ink to end
/// where it does: a pen of width `width` (`grid`'s cells) leaves ink half a width beyond its
/// centre, so the end goes to the last point on the tangent with ink (`grid` ≥ 0.5, in
/// quarter-cell steps) less half a width; where the ink does not end within `most` widths
/// of that, the end is no tip and stays; it is never shortened.
fn extend(grid: &Gray, n: usize, y: &DMatrix<f64>, width: f64, end: End, most: f64) -> DMatrix<f64> {
    let (m, k) = (y.nrows(), grid.width as f64 / n as f64);
    if m < 2 || !(width > 0.0) {
        return y.clone();
    }
    let at = |i: usize| [y[(i, 0)] * k, y[(i, 1)] * k];
    let order: Vec<usize> = match end {
        End::Start => (0..m).collect(),
        End::Finish => (0..m).rev().collect(),
    };
    let p0 = at(order[0]);
    let dist = |q: [f64; 2]| (q[0] - p0[0]).hypot(q[1] - p0[1]);
    let inner = order.iter().map(|&i| at(i)).find(|&q| dist(q) >= width).unwrap_or_else(|| at(order[m - 1]));
    let d = dist(inner);
    if d < 1e-9 {
        return y.clone();
    }
    let t = [(p0[0] - inner[0]) / d, (p0[1] - inner[1]) / d];
    let (step, limit) = (0.25 * k.max(1.0), (most + 0.5) * width);
    let on_ink = |s: f64| grid.bilinear([p0[0] + s * t[0], p0[1] + s * t[1]], 0.0) >= 0.5;
    let mut tip = 0.0;
    while tip + step <= limit && on_ink(tip + step) {
        tip += step;
    }
    // Ink that goes on past the reach is no stroke's tip (a loop closing on its start, a
    // junction, another stroke): the end stays.
    let e = tip - 0.5 * width;
    if e <= 0.0 || on_ink(tip + step) {
        return y.clone();
    }
    let count = (e / step).ceil() as usize;
    let added = (1..=count).rev().map(|c| {
        let s = e * c as f64 / count as f64;
        [p0[0] + s * t[0], p0[1] + s * t[1]]
    });
    let mut points: Vec<[f64; 2]> = added.chain(order.iter().map(|&i| at(i))).collect();
    if end == End::Finish {
        points.reverse();
    }
    DMatrix::from_fn(points.len(), 2, |i, j| points[i][j] / k)
}

/// The most DTW (cost / (n + m), network-grid pixels) between a snapped segment's points and
/// the rollout of the AL-DMP fitted to them for the fit to stand. A fit follows its points
/// within a few hundredths of a pixel; where the snap gathered a short stroke's points into a
/// clump or a hairpin, the path-optimal fit (its goal a free parameter) can run off the
/// crop instead: a 5's bar in a number photo of the tuning writers, snapped and fitted, ran
/// about 145 photo pixels to the right of the digit. Set so, before measuring: any bound from
/// 0.5 to several pixels tells the two apart.
pub const SNAP_FIT_PX: f64 = 1.0;

/// Whether the AL-DMP `fit` (its parameter vector) follows the points `y` it was fitted to
/// within [`SNAP_FIT_PX`], and is finite.
fn fits(head: Head, solver: &Solver, fit: &[f64], y: &DMatrix<f64>) -> Result<bool, Error> {
    if fit.iter().any(|v| !v.is_finite()) {
        return Ok(false);
    }
    let rollout = crate::head::one_path(head.layout, solver, fit, y.nrows().max(2))?;
    let (a, b) = (dmp::path::flat_rows(&rollout), dmp::path::flat_rows(y));
    let d = metrics::dtw(metrics::Points::new(&a, head.layout.dim)?, metrics::Points::new(&b, head.layout.dim)?, &Default::default())?.px();
    Ok(d <= SNAP_FIT_PX)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `side`² grid with a horizontal bar of ink: rows whose centres are within `half` of
    /// `y`, columns 4 to side − 4.
    fn bar(side: usize, y: f64, half: f64) -> Gray {
        let mut g = Gray::new(side, side, 0.0);
        for r in 0..side {
            for c in 4..side - 4 {
                if ((r as f64 + 0.5) - y).abs() < half {
                    g.set(c, r, 1.0);
                }
            }
        }
        g
    }

    fn line(x0: f64, x1: f64, y: f64, n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, 2, |i, j| if j == 0 { x0 + (x1 - x0) * i as f64 / (n - 1) as f64 } else { y })
    }

    /// A two-segment head's output for one straight stroke along row `y`, 8 → 20 → 32 px
    /// (each segment fitted to its [`line`]), and count logits for two segments.
    fn two_segments(solver: &Solver, y: f64) -> Vec<f64> {
        let fit = |x0: f64, x1: f64| AlDmp::fit_path_optimal(solver, &line(x0, x1, y, 100)).unwrap().to_vec();
        let mut params = [fit(8.0, 20.0), fit(20.0, 32.0)].concat();
        params.extend([-3.0, 4.0]);
        params
    }

    /// The guard on a snapped segment's fit: the AL-DMP fitted to a stroke's points follows
    /// them and stands; another stroke's parameters, or a non-finite one, do not.
    #[test]
    fn a_fit_stands_only_where_it_follows_its_points() {
        let solver = Solver::new(dmp::Config::default()).unwrap();
        let head = Head { layout: dmp::Layout { kind: Kind::ArcLength, dim: 2, n_basis: 25 }, segments: 1 };
        let arc = DMatrix::from_fn(60, 2, |i, j| {
            let t = std::f64::consts::PI * i as f64 / 59.0;
            if j == 0 { 20.0 + 8.0 * t.cos() } else { 20.0 - 8.0 * t.sin() }
        });
        let fit = AlDmp::fit_path_optimal(&solver, &arc).unwrap().to_vec();
        assert!(fits(head, &solver, &fit, &arc).unwrap(), "its own fit follows the arc");
        let elsewhere = AlDmp::fit_path_optimal(&solver, &line(4.0, 36.0, 30.0, 60)).unwrap().to_vec();
        assert!(!fits(head, &solver, &elsewhere, &arc).unwrap(), "a bar 10 px below does not");
        let mut broken = fit.clone();
        broken[5] = f64::NAN;
        assert!(!fits(head, &solver, &broken, &arc).unwrap());
    }

    #[test]
    fn stroke_width_is_ink_area_over_length() {
        // 3 rows (19, 20, 21: centres 19.5, 20.5, 21.5 within 1.6 of 20.5) × 32 columns.
        let g = bar(40, 20.5, 1.6);
        let w = stroke_width(&g, 40, &[line(4.0, 36.0, 20.5, 50)]);
        assert!((w - 3.0).abs() < 1e-9, "{w}");
        // The same square sampled twice as finely: widths are in the finer cells.
        let fine = bar(80, 41.0, 3.1);
        let w = stroke_width(&fine, 40, &[line(2.0, 38.0, 20.5, 50)]);
        assert!((w - 6.0).abs() < 1e-9, "{w}");
    }

    #[test]
    fn a_path_beside_a_bar_moves_onto_its_centre_line_and_keeps_its_ends() {
        let g = bar(40, 20.5, 1.6);
        let path = line(8.0, 32.0, 19.2, 60);
        let out = snap(&g, 40, &path, 3.0, &SnapOptions::default());
        let worst = (0..out.nrows()).map(|i| (out[(i, 1)] - 20.5).abs()).fold(0.0, f64::max);
        assert!(worst < 0.05, "every point within 0.05 px of the bar's centre row, worst {worst}");
        // Moved across the stroke only: the ends stay at their x.
        assert!((out[(0, 0)] - 8.0).abs() < 1e-9 && (out[(59, 0)] - 32.0).abs() < 1e-9);
    }

    #[test]
    fn on_a_finer_grid_the_same_path_snaps_the_same_way() {
        // The bar of the test above sampled at 2 cells per grid pixel: points are scaled in
        // and out, so the answer is in the network's grid again.
        let g = bar(80, 41.0, 3.1);
        let out = snap(&g, 40, &line(8.0, 32.0, 19.2, 60), 6.0, &SnapOptions::default());
        let worst = (0..out.nrows()).map(|i| (out[(i, 1)] - 20.5).abs()).fold(0.0, f64::max);
        assert!(worst < 0.05, "worst {worst}");
    }

    #[test]
    fn a_path_with_no_ink_in_reach_stays_where_it_is() {
        let g = bar(40, 20.5, 1.6);
        let path = line(8.0, 32.0, 10.0, 30);
        assert!((snap(&g, 40, &path, 3.0, &SnapOptions::default()) - &path).abs().max() < 1e-12);
    }

    /// The default solver and an AL-DMP head of `segments` 2-D segments on its basis.
    fn arc_length_head(segments: usize) -> (Solver, dmp::Layout, Head) {
        let solver = Solver::new(dmp::Config::default()).unwrap();
        let layout = dmp::Layout { kind: Kind::ArcLength, dim: 2, n_basis: solver.config().n_basis };
        (solver, layout, Head { layout, segments })
    }

    /// A ring of radius `r` and width 3 about (`c`, `c`) on a 40 px grid, each pixel its
    /// covered fraction (8 × 8 samples: a thresholded raster has its own centre line, up to
    /// half a pixel off).
    fn ring(c: f64, r: f64) -> Gray {
        let mut g = Gray::new(40, 40, 0.0);
        for y in 0..40 {
            for x in 0..40 {
                let inside = (0..64)
                    .filter(|k| {
                        let (u, v) = (x as f64 + (k % 8) as f64 / 8.0 + 1.0 / 16.0, y as f64 + (k / 8) as f64 / 8.0 + 1.0 / 16.0);
                        ((u - c).hypot(v - c) - r).abs() < 1.5
                    })
                    .count();
                g.set(x, y, inside as f32 / 64.0);
            }
        }
        g
    }

    #[test]
    fn a_ring_pulls_a_smaller_circle_out_to_its_radius() {
        // A ring of radius 12 about (20, 20); the path a circle of radius 11.
        let (c, r) = (20.0, 12.0);
        let g = ring(c, r);
        let n = 200;
        let path = DMatrix::from_fn(n, 2, |i, j| {
            let a = std::f64::consts::TAU * i as f64 / (n - 1) as f64;
            c + 11.0 * if j == 0 { a.cos() } else { a.sin() }
        });
        let w = stroke_width(&g, 40, std::slice::from_ref(&path));
        let out = snap(&g, 40, &path, w, &SnapOptions::default());
        let radii: Vec<f64> = (0..n).map(|i| (out[(i, 0)] - c).hypot(out[(i, 1)] - c)).collect();
        let mean = radii.iter().sum::<f64>() / n as f64;
        let spread = radii.iter().map(|q| (q - r).abs()).fold(0.0, f64::max);
        assert!((mean - r).abs() < 0.05 && spread < 0.15, "mean radius {mean}, worst {spread} off (was 11)");
    }

    #[test]
    fn snapped_parameters_are_an_al_dmp_on_the_ink_and_keep_the_count() {
        let (solver, layout, head) = arc_length_head(2);
        let g = bar(40, 20.5, 1.6);
        let params = two_segments(&solver, 19.0);
        let out = snap_params(head, &solver, &g, 40, &params, 200, &SnapOptions::default()).unwrap();
        assert_eq!(&out[2 * layout.len()..], &params[2 * layout.len()..], "the count logits are kept");
        let y = head.path(&solver, &out, 300).unwrap();
        let worst = (0..y.nrows()).map(|i| (y[(i, 1)] - 20.5).abs()).fold(0.0, f64::max);
        assert!(worst < 0.1, "the refitted primitives lie on the bar's centre row, worst {worst}");
        let time = Head { layout: dmp::Layout { kind: Kind::Time, ..layout }, segments: 1 };
        let p = vec![0.5; time.outputs()];
        assert_eq!(snap_params(time, &solver, &g, 40, &p, 200, &SnapOptions::default()).unwrap(), p, "time DMPs are left alone");
    }

    /// A stroke of two segments (8 → 20 → 32 px) on a bar of ink from x = 4 to 36: lengthened
    /// to the ink, its free start and end go to half a stroke width inside the bar's ends (the
    /// pen's centre where its ink ends there); the joint between the two segments stays; where
    /// the bar's ends lie beyond the reach the ends stay, as with `Ends::Kept` and, without a
    /// model, `Ends::ByModel`.
    #[test]
    fn free_ends_go_to_the_ink_end_less_half_a_width_and_joints_stay() {
        let (solver, layout, head) = arc_length_head(2);
        let g = bar(40, 20.5, 1.6);
        let params = two_segments(&solver, 20.5);
        // The width snap_params measures: the bar's ink (3 rows × 32 columns) over the paths' 24 px.
        let width = stroke_width(&g, 40, &[line(8.0, 20.0, 20.5, 100), line(20.0, 32.0, 20.5, 100)]);
        assert!((width - 4.0).abs() < 1e-9);
        let ends = |ends: Ends| {
            let out = snap_params(head, &solver, &g, 40, &params, 200, &SnapOptions { ends, ..SnapOptions::default() }).unwrap();
            let segs: Vec<DMatrix<f64>> = head.segment_params(&out).into_iter().map(|p| crate::head::one_path(layout, &solver, p, 200).unwrap()).collect();
            let (a, b) = (&segs[0], &segs[1]);
            [a[(0, 0)], a[(a.nrows() - 1, 0)], b[(0, 0)], b[(b.nrows() - 1, 0)]]
        };
        let far = ends(Ends::ToInk(5.0));
        let want = [4.0 + width / 2.0, 20.0, 20.0, 36.0 - width / 2.0];
        assert!(far.iter().zip(want).all(|(x, w)| (x - w).abs() < 0.3), "{far:?}, not {want:?}");
        // With a reach of a quarter width the bar's ends (4 px off) are beyond it: no tip.
        for kept in [Ends::Kept, Ends::ByModel, Ends::ToInk(0.25)] {
            let e = ends(kept);
            assert!(e.iter().zip([8.0, 20.0, 20.0, 32.0]).all(|(x, w)| (x - w).abs() < 0.3), "{kept:?}: {e:?}");
        }
    }

    /// A stroke whose ends lie within a stroke width of each other is a closed loop: lengthened
    /// to the ink, its ends stay where they are, on the ring's centre line (a straight march
    /// from them would leave the curving ring's ink within the reach, and cross the gap).
    #[test]
    fn a_closed_loop_keeps_its_ends() {
        let (solver, _, head) = arc_length_head(1);
        let (c, r) = (20.0, 12.0);
        let g = ring(c, r);
        // Most of the ring, from 0.1 rad to 2π − 0.1: its ends 2.4 px apart, the ring 3 px wide.
        let arc = DMatrix::from_fn(200, 2, |i, j| {
            let a = 0.1 + (std::f64::consts::TAU - 0.2) * i as f64 / 199.0;
            c + r * if j == 0 { a.cos() } else { a.sin() }
        });
        let params = AlDmp::fit_path_optimal(&solver, &arc).unwrap().to_vec();
        let at = |ends: Ends| {
            let out = snap_params(head, &solver, &g, 40, &params, 200, &SnapOptions { ends, ..SnapOptions::default() }).unwrap();
            let y = head.path(&solver, &out, 300).unwrap();
            [y[(0, 0)], y[(0, 1)], y[(299, 0)], y[(299, 1)]]
        };
        let (kept, to_ink) = (at(Ends::Kept), at(Ends::ToInk(PEN_END_REACH)));
        assert!(kept.iter().zip(&to_ink).all(|(a, b)| (a - b).abs() < 1e-9), "{kept:?} against {to_ink:?}");
        assert!(((kept[0] - c).hypot(kept[1] - c) - r).abs() < 0.3, "the start on the ring: {kept:?}");
    }

    /// `Ends::ByModel` lengthens only a model of real pen strokes'; the others are as given.
    #[test]
    fn ends_by_model_follow_the_training_data() {
        assert_eq!(Ends::ByModel.for_kind(synth::DatasetKind::Pen), Ends::ToInk(PEN_END_REACH));
        assert_eq!(Ends::ByModel.for_kind(synth::DatasetKind::Handwriting), Ends::Kept);
        assert_eq!(Ends::Kept.for_kind(synth::DatasetKind::Pen), Ends::Kept);
        assert_eq!(Ends::ToInk(0.5).for_kind(synth::DatasetKind::Handwriting), Ends::ToInk(0.5));
    }
}
