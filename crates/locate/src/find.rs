//! The digit's bounding box: ink evidence against the local background, connected
//! components, the most digit-like one and its nearby pieces.

use crate::gray::quantile;
use crate::{Error, Gray};

/// How [`find`] separates ink from its surroundings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocateOptions {
    /// Half-side of the box whose mean is a pixel's local background, in pixels; `None`:
    /// a sixth of the image's shorter side, at least 8 and at most [`MAX_BACKGROUND_RADIUS`].
    /// Larger than a stroke is wide, so strokes stand out; smaller than the lighting varies,
    /// so a gradient does not.
    pub background_radius: Option<usize>,
    /// A pixel is ink when its evidence reaches this fraction of the strongest evidence...
    pub threshold: f32,
    /// ...and its piece holds a pixel reaching this fraction (hysteresis: faint clutter that
    /// never gets this strong is dropped, faint parts of a strong stroke are kept).
    pub seed: f32,
    /// The strongest evidence must reach this, or the image holds no ink.
    pub min_contrast: f32,
    /// Pieces whose box lies within this fraction of the digit's box side are merged in
    /// (a broken stroke, the dot of an open loop).
    pub merge_gap: f64,
    /// Pieces of fewer pixels are noise.
    pub min_pixels: usize,
    /// Candidates of [`find_all`] whose box's longer side is under this many pixels are not
    /// returned (nor counted against its `k`): small print beside a number, say.
    #[serde(default)]
    pub min_side: f64,
}

impl LocateOptions {
    /// The background box's half-side for `img`.
    fn radius(&self, img: &Gray) -> usize {
        self.background_radius.unwrap_or((img.width.min(img.height) / 6).clamp(8, MAX_BACKGROUND_RADIUS))
    }
}

/// The largest default background radius ([`LocateOptions::background_radius`]), pixels. In a
/// large photo a sixth of its side reached far past a digit into the clutter around its sheet:
/// the digit nearest the sheet's edge took the clutter's brightness into its background and
/// fell under the threshold (a number's first digit, a 4 written thin, not found at all). Chosen
/// on the tuning parts (2026-12-25): with no bound, 40, 30 and 24, real MNIST in photos (`eval
/// --real --part tuning --digits 0,…,9`) lost 26, 25, 23 and 27 of 1,500 images, the 600 tuning
/// number photos were found at 99.9, 100, 100 and 100 % (strings in order 99.7, 99.8, 99.8,
/// 99.8 %), the tuning writers' single digits and the tuning scenes the same. Images up to
/// 180 px (every training crop's scene among them) keep a sixth of their side.
pub const MAX_BACKGROUND_RADIUS: usize = 30;

impl Default for LocateOptions {
    fn default() -> Self {
        LocateOptions { background_radius: None, threshold: 0.3, seed: 0.6, min_contrast: 0.1, merge_gap: 0.3, min_pixels: 4, min_side: 0.0 }
    }
}

/// Where the digit is.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Found {
    /// `[x0, y0, x1, y1]`: the ink's bounding box in pixel-edge coordinates (a box of one
    /// pixel at column i spans i..i+1).
    pub bbox: [f64; 4],
    /// Ink pixels inside the digit.
    pub ink_pixels: usize,
    /// Connected pieces merged into the digit.
    pub pieces: usize,
}

impl Found {
    /// The box's centre.
    pub fn centre(&self) -> [f64; 2] {
        let [x0, y0, x1, y1] = self.bbox;
        [(x0 + x1) / 2.0, (y0 + y1) / 2.0]
    }

    /// The box's longer side, in pixels: the digit's size.
    pub fn size(&self) -> f64 {
        side(&self.bbox)
    }

    /// This and `other` as one: the box holding both, their ink pixels and pieces summed (the
    /// way [`find_all`] merges pieces into a digit).
    pub fn joined(&self, other: &Found) -> Found {
        Found { bbox: union(&self.bbox, &other.bbox), ink_pixels: self.ink_pixels + other.ink_pixels, pieces: self.pieces + other.pieces }
    }
}

/// Finds the digit in `img` (light strokes on dark; invert dark ink first).
///
/// Evidence is how much a pixel exceeds the mean of its surrounding box, the ink of a first
/// pass left out of the mean (so uneven lighting cancels and a large digit does not hide
/// itself); ink is evidence above `threshold` × the strongest, in pieces that reach `seed` ×
/// the strongest somewhere. Among the 8-connected ink pieces the digit is the one of
/// the most Σ evidence², discounted when it is line-like (a clutter edge: see
/// `Piece::roundness`); pieces near it are merged in until none is left within `merge_gap`.
pub fn find(img: &Gray, opts: &LocateOptions) -> Result<Found, Error> {
    Ok(find_all(img, opts, 1)?.remove(0))
}

/// The `k` most digit-like candidates, best first (see [`find`]; the first is what `find`
/// returns): each the box of one strong piece with the pieces near it. A piece already merged
/// into an earlier candidate starts none of its own. For a caller that can check a candidate (a
/// network tracing its crop) where clutter competes with the digit.
pub fn find_all(img: &Gray, opts: &LocateOptions, k: usize) -> Result<Vec<Found>, Error> {
    Ok(find_all_gaps(img, opts, &[Grouping { merge_gap: opts.merge_gap, most: k, min_side: opts.min_side }])?.remove(0))
}

/// One way [`find_all_gaps`] groups the ink's pieces into candidates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grouping {
    /// Pieces within this share of the box's side are merged (0: each piece alone).
    pub merge_gap: f64,
    /// The most candidates, best first.
    pub most: usize,
    /// Candidates whose box's longer side is under this (px) are left out.
    pub min_side: f64,
}

/// [`find_all`] for several groupings at once: for each of `groupings`, its best candidates
/// (`opts.merge_gap` and `opts.min_side` are not used). The ink is found once, so asking for
/// the pieces alone and merged costs one search.
pub fn find_all_gaps(img: &Gray, opts: &LocateOptions, groupings: &[Grouping]) -> Result<Vec<Vec<Found>>, Error> {
    let (pieces, scores) = scored_pieces(img, opts)?;
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    Ok(groupings.iter().map(|g| candidates(&pieces, &order, g.merge_gap, g.most, g.min_side)).collect())
}

/// The ink's pieces of `img` and how digit-like each is.
fn scored_pieces(img: &Gray, opts: &LocateOptions) -> Result<(Vec<Piece>, Vec<f64>), Error> {
    if img.width == 0 || img.height == 0 || img.data.len() != img.width * img.height {
        return Err(Error::BadImage(format!("{}×{} with {} values", img.width, img.height, img.data.len())));
    }
    let r = opts.radius(img);
    // Two passes: a first guess at the ink, then each pixel's background as the mean of the
    // box without that ink, so a digit filling its box does not raise its own background.
    let rough: Vec<f32> = contrast(img, r, None).into_iter().map(|d| d.max(0.0)).collect();
    let rough_peak = strongest(&rough);
    if !(rough_peak >= opts.min_contrast) {
        return Err(Error::NoInk { min_contrast: opts.min_contrast });
    }
    let guess: Vec<bool> = rough.iter().map(|&e| e >= opts.threshold * rough_peak).collect();
    let evidence: Vec<f32> = contrast(img, r, Some(&guess)).into_iter().map(|d| d.max(0.0)).collect();
    let peak = strongest(&evidence);
    if !(peak >= opts.min_contrast) {
        return Err(Error::NoInk { min_contrast: opts.min_contrast });
    }
    // Hysteresis: ink is evidence above `threshold` × peak, in pieces holding at least one
    // pixel above `seed` × peak.
    let mask: Vec<bool> = evidence.iter().map(|&e| e >= opts.threshold * peak).collect();
    let pieces: Vec<Piece> = components(&mask, img.width, img.height)
        .into_iter()
        .filter(|p| p.pixels >= opts.min_pixels && p.members.iter().any(|&i| evidence[i] >= opts.seed * peak))
        .collect();
    if pieces.is_empty() {
        return Err(Error::NoInk { min_contrast: opts.min_contrast });
    }
    let score = |p: &Piece| {
        // Line-like pieces (clutter edges) and pieces spanning most of the image (the edges
        // of large regions) are discounted.
        let (w, h) = (p.bbox[2] - p.bbox[0], p.bbox[3] - p.bbox[1]);
        let span = w.max(h) / img.width.min(img.height) as f64;
        p.strength(&evidence, img) * (3.0 * p.roundness(img.width)).min(1.0) / (1.0 + (span / 0.75).powi(4))
    };
    let scores = pieces.iter().map(score).collect();
    Ok((pieces, scores))
}

/// The `k` best candidates of `pieces` (`order`: best first), pieces merged within `merge_gap`.
fn candidates(pieces: &[Piece], order: &[usize], merge_gap: f64, k: usize, min_side: f64) -> Vec<Found> {
    let mut found: Vec<Found> = Vec::new();
    // Pieces already part of a candidate do not start one of their own.
    let mut used = vec![false; pieces.len()];
    for &main in order {
        if found.len() == k {
            break;
        }
        if used[main] {
            continue;
        }
        let taken = grow(pieces, main, merge_gap);
        let digit = merged(pieces, &taken);
        // A piece much smaller than the box it was merged into may be a digit of its own
        // beside larger clutter: it keeps its chance to start a candidate.
        for (i, _) in taken.iter().enumerate().filter(|(_, t)| **t) {
            used[i] |= side(&pieces[i].bbox) >= OWN_CANDIDATE * digit.size();
        }
        if digit.size() >= min_side {
            found.push(digit);
        }
    }
    found
}

/// A merged piece whose side is under this fraction of its candidate's may start a
/// candidate of its own.
const OWN_CANDIDATE: f64 = 0.4;

/// How much larger than its strongest piece a digit's box may grow by merging: two halves of
/// a broken loop double it; clutter all around a small digit would grow it without end.
const GROW_LIMIT: f64 = 2.0;

/// Which pieces make up the digit around piece `main`: the pieces near it merged in, until
/// none is left within `merge_gap` × the box's side whose merging keeps the box's side within
/// [`GROW_LIMIT`] × `main`'s.
fn grow(pieces: &[Piece], main: usize, merge_gap: f64) -> Vec<bool> {
    let mut taken = vec![false; pieces.len()];
    taken[main] = true;
    let limit = GROW_LIMIT * side(&pieces[main].bbox);
    let mut bbox = pieces[main].bbox;
    loop {
        let reach = merge_gap * side(&bbox);
        let fits = |i: usize| !taken[i] && within(&bbox, &pieces[i].bbox, reach) && side(&union(&bbox, &pieces[i].bbox)) <= limit;
        let Some(i) = (0..pieces.len()).find(|&i| fits(i)) else { break };
        taken[i] = true;
        bbox = union(&bbox, &pieces[i].bbox);
    }
    taken
}

/// The digit made of the `taken` pieces.
fn merged(pieces: &[Piece], taken: &[bool]) -> Found {
    let chosen: Vec<&Piece> = pieces.iter().zip(taken).filter(|(_, t)| **t).map(|(p, _)| p).collect();
    let bbox = chosen.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| union(&b, &p.bbox));
    Found { bbox, ink_pixels: chosen.iter().map(|p| p.pixels).sum(), pieces: chosen.len() }
}

/// Whether `img` shows dark ink (on a lighter sheet) rather than light strokes: the strongest
/// local contrasts are darker than their surroundings. A stroke is thin, so it differs from
/// its surroundings one way only, while the edges of large regions (a sheet, a shadow) differ
/// both ways: compared are the 50 strongest pixels of each sign (fewer in a small image).
pub fn dark_ink(img: &Gray, opts: &LocateOptions) -> bool {
    let d = contrast(img, opts.radius(img), None);
    let k = 50.min(d.len() / 20).max(1);
    let top = |mut v: Vec<f32>| -> f32 {
        let n = v.len();
        v.select_nth_unstable_by(n - k, f32::total_cmp);
        v[n - k..].iter().sum()
    };
    top(d.iter().map(|x| -x).collect()) > top(d)
}

/// The tenth largest value (so a few hot pixels do not set the scale): `quantile` at
/// 1 − 10 / n, found by keeping the few largest values in one pass instead of selecting
/// among a copy of them all (the same value, by the same order).
fn strongest(evidence: &[f32]) -> f32 {
    let n = evidence.len();
    let q = 1.0 - 10.0 / n as f64;
    let k = ((q.clamp(0.0, 1.0) * (n - 1) as f64).round() as usize).min(n - 1);
    let m = n - k;
    if m > 32 {
        return quantile(evidence, q);
    }
    // The m largest so far, ascending; a value enters where it beats the smallest.
    let mut top: Vec<f32> = Vec::with_capacity(m + 1);
    for &v in evidence {
        if top.len() < m || v.total_cmp(&top[0]).is_gt() {
            let at = top.partition_point(|t| t.total_cmp(&v).is_lt());
            top.insert(at, v);
            if top.len() > m {
                top.remove(0);
            }
        }
    }
    top[0]
}

/// `v − mean of the (2r+1)² box around it`, the box clipped to the image and the pixels of
/// `exclude` left out of the mean (a box of nothing but excluded pixels takes the mean of
/// all pixels not excluded). Integral images make it O(1) per pixel.
fn contrast(img: &Gray, r: usize, exclude: Option<&[bool]>) -> Vec<f32> {
    match exclude {
        None => contrast_kept(img, r, |_| true),
        Some(m) => contrast_kept(img, r, |i| !m[i]),
    }
}

/// [`contrast`] with the pixels `keep` accepts, monomorphized so that the image without
/// exclusions tests nothing per pixel; rows are slices, so the loops carry no index checks
/// (the locator's two passes over every image were a tenth of making a pen dataset).
fn contrast_kept(img: &Gray, r: usize, keep: impl Fn(usize) -> bool) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let stride = w + 1;
    let mut sum = vec![0f64; stride * (h + 1)];
    let mut count = vec![0f64; stride * (h + 1)];
    for (y, pixels) in img.data.chunks_exact(w).enumerate() {
        let (above_sum, below_sum) = sum.split_at_mut((y + 1) * stride);
        let (above_count, below_count) = count.split_at_mut((y + 1) * stride);
        let (above_sum, above_count) = (&above_sum[y * stride + 1..], &above_count[y * stride + 1..]);
        let (mut row, mut row_n) = (0f64, 0f64);
        for x in 0..w {
            if keep(y * w + x) {
                row += pixels[x] as f64;
                row_n += 1.0;
            }
            below_sum[x + 1] = above_sum[x] + row;
            below_count[x + 1] = above_count[x] + row_n;
        }
    }
    let total = (sum[stride * (h + 1) - 1], count[stride * (h + 1) - 1]);
    let fallback = if total.1 > 0.0 { total.0 / total.1 } else { 0.0 };
    let mut out = vec![0f32; w * h];
    for (y, (pixels, out)) in img.data.chunks_exact(w).zip(out.chunks_exact_mut(w)).enumerate() {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        let (s0, s1) = (&sum[y0 * stride..][..stride], &sum[y1 * stride..][..stride]);
        let (c0, c1) = (&count[y0 * stride..][..stride], &count[y1 * stride..][..stride]);
        for (x, (o, &v)) in out.iter_mut().zip(pixels).enumerate() {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let n = c1[x1] - c0[x1] - c1[x0] + c0[x0];
            let mean = if n > 0.0 { (s1[x1] - s0[x1] - s1[x0] + s0[x0]) / n } else { fallback };
            *o = v - mean as f32;
        }
    }
    out
}

/// One 8-connected piece of the ink mask.
struct Piece {
    pixels: usize,
    /// Pixel-edge bounding box.
    bbox: [f64; 4],
    members: Vec<usize>,
}

impl Piece {
    /// Σ (evidence · value)²: strong contrast counts more than a large area of weak
    /// contrast, and bright strokes more than the dimmer edges of clutter.
    fn strength(&self, evidence: &[f32], img: &Gray) -> f64 {
        self.members.iter().map(|&i| (evidence[i] as f64 * img.data[i] as f64).powi(2)).sum()
    }

    /// √(λmin / λmax) of the pixels' coordinate covariance: near 0 for a line (a clutter
    /// edge), 0.3–1 for a digit.
    fn roundness(&self, width: usize) -> f64 {
        let n = self.members.len() as f64;
        let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &i in &self.members {
            let (x, y) = ((i % width) as f64, (i / width) as f64);
            (sx, sy, sxx, syy, sxy) = (sx + x, sy + y, sxx + x * x, syy + y * y, sxy + x * y);
        }
        let (mx, my) = (sx / n, sy / n);
        let (a, b, c) = (sxx / n - mx * mx + 1.0 / 12.0, syy / n - my * my + 1.0 / 12.0, sxy / n - mx * my);
        let (mean, diff) = ((a + b) / 2.0, (((a - b) / 2.0).powi(2) + c * c).sqrt());
        ((mean - diff).max(0.0) / (mean + diff)).sqrt()
    }
}

fn components(mask: &[bool], w: usize, h: usize) -> Vec<Piece> {
    let mut seen = vec![false; mask.len()];
    let mut pieces = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut members = Vec::new();
        let mut bbox = [f64::INFINITY, f64::INFINITY, 0.0, 0.0];
        while let Some(i) = stack.pop() {
            members.push(i);
            let (x, y) = (i % w, i / w);
            bbox = [bbox[0].min(x as f64), bbox[1].min(y as f64), bbox[2].max(x as f64 + 1.0), bbox[3].max(y as f64 + 1.0)];
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if mask[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        pieces.push(Piece { pixels: members.len(), bbox, members });
    }
    pieces
}

/// A box's longer side.
fn side(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(b[3] - b[1])
}

/// The smallest box holding both.
fn union(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
}

/// Whether two boxes lie within `reach` of each other (their distance, 0 when they overlap).
/// The distance is `hypot(dx, dy)`, never below the larger of the two, so a pair apart by more
/// than `reach` along either axis is out without it: a page of text asks this of every pair of
/// pieces, and most are far apart (`hypot` was an eighth of a number photo's search).
fn within(a: &[f64; 4], b: &[f64; 4], reach: f64) -> bool {
    let dx = (b[0] - a[2]).max(a[0] - b[2]).max(0.0);
    let dy = (b[1] - a[3]).max(a[1] - b[3]).max(0.0);
    dx <= reach && dy <= reach && dx.hypot(dy) <= reach
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A faint thin stroke 20 px beside a large bright region of a 480×320 photo, with a bright
    /// line elsewhere setting the strongest evidence: with the background box reaching a sixth
    /// of the photo's side (53 px) the region's brightness enters the stroke's background and
    /// the stroke is not found among `find_all`'s candidates; with the default box (at most
    /// [`MAX_BACKGROUND_RADIUS`]) it is, framed on its own pixels.
    #[test]
    fn a_faint_stroke_beside_a_bright_region_is_found_in_a_large_photo() {
        let (w, h) = (480, 320);
        let stroke = [120.0, 140.0, 123.0, 166.0];
        let img = Gray::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                    if x < 100.0 {
                        0.95
                    } else if (stroke[0]..stroke[2]).contains(&x) && (stroke[1]..stroke[3]).contains(&y) {
                        0.72
                    } else if (300.0..302.0).contains(&y) && x > 200.0 {
                        1.0
                    } else {
                        0.2
                    }
                })
                .collect(),
        )
        .unwrap();
        let found = |opts: &LocateOptions| find_all(&img, opts, 8).unwrap().iter().any(|f| f.bbox == stroke);
        assert_eq!(LocateOptions::default().radius(&img), MAX_BACKGROUND_RADIUS);
        assert!(found(&LocateOptions::default()), "found with the default background box");
        assert!(!found(&LocateOptions { background_radius: Some(h / 6), ..LocateOptions::default() }), "a box of a sixth of the side misses it");
    }

    #[test]
    fn the_strongest_value_is_the_quantiles() {
        let mut state = 99u64;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        for n in [1, 2, 5, 11, 12, 20, 21, 40, 333, 4096] {
            let mut v: Vec<f32> = (0..n).map(|_| rnd()).collect();
            // Ties, and the same value at both ends.
            if n > 4 {
                v[1] = v[0];
                v[n - 1] = v[0];
            }
            let mut sorted = v.clone();
            sorted.sort_by(f32::total_cmp);
            let k = (((1.0 - 10.0 / n as f64).clamp(0.0, 1.0) * (n - 1) as f64).round() as usize).min(n - 1);
            assert_eq!(strongest(&v).to_bits(), sorted[k].to_bits(), "n {n}");
        }
    }

    /// [`contrast`] against the box mean summed pixel by pixel: the integral images give
    /// every box, at the image's edges and with pixels left out (all of them too, where the
    /// mean of the kept pixels stands in, and none kept at all).
    #[test]
    fn contrast_is_the_brute_force_box_mean() {
        let mut state = 12345u64;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 33) as f64 / (1u64 << 31) as f64) as f32
        };
        for &(w, h, r) in &[(1, 1, 8), (5, 3, 8), (40, 40, 8), (200, 130, 21), (97, 20, 2), (30, 90, 3)] {
            let img = Gray::from_vec(w, h, (0..w * h).map(|_| rnd()).collect()).unwrap();
            let mut some: Vec<bool> = (0..w * h).map(|_| rnd() < 0.3).collect();
            // A block of excluded pixels wider than a box, so some boxes hold none.
            for y in 0..h.min(2 * r + 3) {
                for x in 0..w.min(2 * r + 3) {
                    some[y * w + x] = true;
                }
            }
            let every = vec![true; w * h];
            for exclude in [None, Some(&some[..]), Some(&every[..])] {
                let got = contrast(&img, r, exclude);
                let kept = |i: usize| exclude.is_none_or(|m| !m[i]);
                let (all, all_n) = (0..w * h).filter(|&i| kept(i)).fold((0.0, 0.0), |(s, n), i| (s + img.data[i] as f64, n + 1.0));
                for y in 0..h {
                    for x in 0..w {
                        let (mut s, mut n) = (0.0, 0.0);
                        for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                            for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                                if kept(yy * w + xx) {
                                    (s, n) = (s + img.data[yy * w + xx] as f64, n + 1.0);
                                }
                            }
                        }
                        let mean = if n > 0.0 {
                            s / n
                        } else if all_n > 0.0 {
                            all / all_n
                        } else {
                            0.0
                        };
                        let want = img.data[y * w + x] - mean as f32;
                        assert!((got[y * w + x] - want).abs() < 1e-5, "{w}×{h}, r {r}, ({x}, {y}): {} against {want}", got[y * w + x]);
                    }
                }
            }
        }
    }
}
