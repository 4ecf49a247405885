//! Every digit of an image, not just the most digit-like one: what a photo of a number needs.
//!
//! [`trace_every`] asks the locator for many candidates (each strong ink piece alone with the
//! pieces that nearly touch it, and the usual looser merges), keeps those the verifier takes
//! for digits, lets the most digit-like of overlapping ones stand for their place, takes the
//! other kept digits' ink out of each one's crop ([`without_neighbours`]), and traces each as
//! [`crate::trace`] traces its single digit (snapped onto the ink). The reader, where the
//! model has one, labels each. The digits come back in reading order
//! ([`locate::reading_order`]). Bounded: at most [`EveryOptions::max_candidates`] pieces are
//! read, and [`Every::truncated`] says when more were there.

use candle_core::{Device, Tensor};
use dmp::Solver;
use locate::{Crop, Found, Gray, Grouping, LocateOptions};
use rayon::prelude::*;

use crate::trace::{Candidate, Scored, cut, cut_over, finish, inverted_copy, score, ways};
use crate::{Error, Label, Model, TraceOptions, Traced};

/// How [`trace_every`] looks for digits.
#[derive(Clone, Debug, PartialEq)]
pub struct EveryOptions {
    /// Most digits returned: the most digit-like by the verifier (a hint, not a requirement:
    /// fewer are returned where fewer are found).
    pub max_digits: usize,
    /// Most locator candidates read per way round (a page of text holds thousands of pieces:
    /// the strongest are read, the rest skipped and [`Every::truncated`] set).
    pub max_candidates: usize,
    /// Smallest digit, input pixels (its box's longer side): smaller ink is text or noise.
    pub min_size: f64,
    /// Two accepted candidates whose boxes overlap by more than this share of the smaller
    /// one's area are one digit framed twice: the more digit-like stands.
    pub same_digit: f64,
    /// Pieces whose boxes lie within this share of the box's side join it (a digit's strokes
    /// touch or nearly do; the digits of a number stand further apart).
    pub merge_gap: f64,
}

impl Default for EveryOptions {
    fn default() -> EveryOptions {
        EveryOptions { max_digits: 32, max_candidates: 256, min_size: 12.0, same_digit: 0.4, merge_gap: 0.12 }
    }
}

impl EveryOptions {
    /// Checks every option, naming it.
    pub fn check(&self) -> Result<(), Error> {
        if self.max_digits == 0 || self.max_candidates == 0 {
            return Err(Error::Config(format!("the most digits ({}) and candidates ({}) must be at least 1", self.max_digits, self.max_candidates)));
        }
        let share = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !(self.min_size.is_finite() && self.min_size >= 0.0) || !share(self.same_digit) || !share(self.merge_gap) {
            return Err(Error::Config(format!(
                "the smallest digit must be ≥ 0 px and the overlap and merge shares 0–1; got {}, {}, {}",
                self.min_size, self.same_digit, self.merge_gap
            )));
        }
        Ok(())
    }
}

/// One digit [`trace_every`] found.
#[derive(Clone, Debug)]
pub struct EveryDigit {
    /// Its trace, as [`crate::trace`] gives a single digit's.
    pub traced: Traced,
    /// The reader's label, where the model has a reader.
    pub label: Option<Label>,
}

/// What [`trace_every`] found.
#[derive(Clone, Debug)]
pub struct Every {
    /// The digits, in reading order.
    pub digits: Vec<EveryDigit>,
    /// Candidates the verifier read.
    pub candidates: usize,
    /// Whether the locator had more candidates than [`EveryOptions::max_candidates`] (the
    /// weakest were not read).
    pub truncated: bool,
}

/// Finds, traces and labels every digit of `image` (see the module's documentation). A
/// crop-frame model with a verifier only; an image without ink, or with nothing the verifier
/// takes for a digit, gives no digits (not an error).
pub fn trace_every(model: &Model, image: &Gray, opts: &TraceOptions, every: &EveryOptions) -> Result<Every, Error> {
    every.check()?;
    let Some(verifier) = model.verifier.as_ref().filter(|_| model.dataset_kind.crop_frame()) else {
        return Err(Error::Config("finding every digit needs a crop-frame model with a verifier (verifier.safetensors in its folder)".into()));
    };
    if image.width * image.height > crate::MAX_PIXELS {
        return Err(Error::Input(format!("{}×{} is over the {}-pixel limit (2048×2048); downscale it", image.width, image.height, crate::MAX_PIXELS)));
    }
    if image.width.min(image.height) < crate::trace::MIN_SIDE {
        return Err(Error::InputTooSmall { arch: "a digit finder", width: image.width, height: image.height, min: crate::trace::MIN_SIDE });
    }
    let (mut read, mut truncated) = (0, false);
    // Each way round the image allows, its digits; the way whose best digit the verifier
    // takes most surely for one is read. (The first way with any digit was read before: a
    // sheet of dark ink inside a photo guessed light-on-dark gave the photo's clutter.)
    let mut best: Option<(f64, Vec<Candidate>)> = None;
    for inverted in ways(image, opts.polarity) {
        let view = if inverted { inverted_copy(image) } else { image.clone() };
        let (candidates, cut_short) = candidates(&view, inverted, every)?;
        truncated |= cut_short;
        read += candidates.len();
        if candidates.is_empty() {
            continue;
        }
        let n = synth::PATCH;
        let stacked: Vec<f32> = candidates.iter().flat_map(|c| c.grid.data.iter().copied()).collect();
        let logits = verifier.logits(&Tensor::from_vec(stacked, (candidates.len(), 1, n, n), &Device::Cpu)?)?;
        let kept = distinct(&view, &candidates, &logits, every);
        let Some(top) = kept.iter().map(|&i| logits[i]).reduce(f64::max) else { continue };
        if best.as_ref().is_none_or(|(b, _)| top > *b) {
            best = Some((top, kept.into_iter().map(|i| candidates[i].clone()).collect()));
        }
    }
    let Some((_, kept)) = best else { return Ok(Every { digits: Vec::new(), candidates: read, truncated }) };
    let n = synth::PATCH;
    // Each digit without its neighbours' ink, for the reader and the network alike.
    let alone: Vec<Candidate> = (0..kept.len()).map(|i| without_neighbours(&kept, i)).collect();
    let labels = match &model.reader {
        Some(r) => {
            let stacked: Vec<f32> = alone.iter().flat_map(|c| c.grid.data.iter().copied()).collect();
            r.read(&Tensor::from_vec(stacked, (kept.len(), 1, n, n), &Device::Cpu)?)?.into_iter().map(Some).collect()
        }
        None => vec![None; kept.len()],
    };
    // The solver only now: its lattice (built once per process, in the background where
    // `im2path::Predictor` starts it) is not needed by the search above, which a cold start
    // then runs beside it instead of waiting.
    let solver = Solver::new(model.dmp.clone())?;
    let scored: Vec<Scored> = score(model, &solver, alone, opts.points)?;
    let traced: Vec<Traced> = scored.into_par_iter().map(|s| finish(model, &solver, image, s, opts)).collect::<Result<_, _>>()?;
    let boxes: Vec<[f64; 4]> = traced.iter().map(|t| t.found.as_ref().map_or([0.0; 4], |f| f.bbox)).collect();
    let mut digits: Vec<Option<EveryDigit>> = traced.into_iter().zip(labels).map(|(traced, label)| Some(EveryDigit { traced, label })).collect();
    let digits = locate::reading_order(&boxes).into_iter().filter_map(|i| digits[i].take()).collect();
    Ok(Every { digits, candidates: read, truncated })
}

/// Candidate `i` of `kept` with the other digits' ink taken out of its grid, for tracing:
/// each cell that lies wholly outside its own box and touches another kept digit's box is set
/// to the background (0, the grid's median after [`Crop::grid`]'s stretch). A number's digits
/// sit close, so a digit's square crop holds pieces of its neighbours, which the network
/// (trained on digits alone) drew into its path and the reader read as part of the digit.
/// Ink of a neighbour inside the digit's own box (touching digits) stays. The verifier, which
/// chose the digits, read the crops as they are ([`candidate_at`]: it learned from them so).
fn without_neighbours(kept: &[Candidate], i: usize) -> Candidate {
    let c = &kept[i];
    let n = c.grid.width;
    let touches = |b: &[f64; 4], lo: [f64; 2], hi: [f64; 2]| lo[0] < b[2] && hi[0] > b[0] && lo[1] < b[3] && hi[1] > b[1];
    let others: Vec<[f64; 4]> = kept.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, o)| o.found.bbox).collect();
    if others.is_empty() {
        return c.clone();
    }
    let mut grid = c.grid.clone();
    for gy in 0..n {
        for gx in 0..n {
            let (lo, hi) = (c.crop.to_image([gx as f64, gy as f64], n), c.crop.to_image([gx as f64 + 1.0, gy as f64 + 1.0], n));
            if !touches(&c.found.bbox, lo, hi) && others.iter().any(|b| touches(b, lo, hi)) {
                grid.set(gx, gy, 0.0);
            }
        }
    }
    Candidate { grid, ..c.clone() }
}

/// The tallest of `among` whose box holds candidate `i`'s and grows it only up or down, in
/// its own columns ([`STACK_WIDEN`], [`STACK_TALLEST`]), by more than a tenth of its height;
/// `i` itself where none does.
fn whole_of(candidates: &[Candidate], among: &[usize], i: usize) -> usize {
    let a = candidates[i].found.bbox;
    let (wa, ha) = (a[2] - a[0], a[3] - a[1]);
    let holds = |b: &[f64; 4]| b[0] <= a[0] + 1.0 && b[1] <= a[1] + 1.0 && b[2] >= a[2] - 1.0 && b[3] >= a[3] - 1.0;
    let grows = |b: &[f64; 4]| b[2] - b[0] <= STACK_WIDEN * wa && (1.1 * ha..=STACK_TALLEST * ha).contains(&(b[3] - b[1]));
    let height = |j: usize| candidates[j].found.bbox[3] - candidates[j].found.bbox[1];
    among
        .iter()
        .copied()
        .filter(|&j| j != i && holds(&candidates[j].found.bbox) && grows(&candidates[j].found.bbox))
        .max_by(|&x, &y| height(x).total_cmp(&height(y)))
        .unwrap_or(i)
}

/// The candidates [`trace_every`] gives the verifier, every way round `polarity` allows (an
/// image without ink has none): for training a verifier on the crops it will see.
pub fn every_candidates(image: &Gray, polarity: crate::Polarity, every: &EveryOptions) -> Result<Vec<Candidate>, Error> {
    every.check()?;
    let mut all = Vec::new();
    for inverted in ways(image, polarity) {
        let view = if inverted { inverted_copy(image) } else { image.clone() };
        all.extend(candidates(&view, inverted, every)?.0);
    }
    Ok(all)
}

/// The locator's candidates one way round: each piece alone, pieces merged within
/// [`EveryOptions::merge_gap`], and the locator's usual merges, each box once, none under
/// [`EveryOptions::min_size`]; and whether the locator had more than it was asked for.
/// `view` is the image the right way round (light ink; `inverted` says whether it was flipped).
fn candidates(view: &Gray, inverted: bool, every: &EveryOptions) -> Result<(Vec<Candidate>, bool), Error> {
    // Each piece alone (digits of a number often nearly touch), pieces merged when they
    // nearly touch (a digit's strokes), and the locator's usual merges; last, every piece
    // alone, small ones too, which only the stacked columns take in (a 9's tail can be a
    // short tick).
    let group = |merge_gap: f64, most: usize| Grouping { merge_gap, most: most.max(1), min_side: every.min_size };
    let k = every.max_candidates;
    let groupings =
        [group(0.0, k), group(every.merge_gap, k / 2), group(LocateOptions::default().merge_gap, k / 4), Grouping { merge_gap: 0.0, most: k, min_side: 0.0 }];
    let mut all = match locate::find_all_gaps(view, &LocateOptions::default(), &groupings) {
        Ok(f) => f,
        Err(locate::Error::NoInk { .. }) => return Ok((Vec::new(), false)),
        Err(e) => return Err(e.into()),
    };
    let parts = all.pop().unwrap_or_default();
    let truncated = all.iter().zip(&groupings).any(|(f, g)| f.len() == g.most);
    let columns = stacked(&all[0][..all[0].len().min(k / 4)], &parts);
    let mut found: Vec<Found> = Vec::new();
    for f in all.into_iter().flatten().chain(columns) {
        if !found.iter().any(|c| c.bbox == f.bbox) {
            found.push(f);
        }
    }
    found.retain(|f| f.size() >= every.min_size);
    let outside = view.median();
    let candidate = |found: Found| {
        let crop = Crop::around(&found);
        let grid = cut_over(view, &crop, outside);
        Candidate { found, crop, inverted, grid }
    };
    Ok((found.into_iter().map(candidate).collect(), truncated))
}

/// Each of `starts` (the strongest of the locator's pieces alone) with the `pieces` (every
/// piece alone, small ones too) stacked over or under it merged in ([`stacks_on`]), where any
/// are: a digit whose parts sit one above the other (a 9's small loop over its detached tail,
/// a 5's bar over its body). The locator's own merges grow a box by at most twice its strongest piece
/// and reach sideways as far as down, so in a number they join such a part to the neighbour
/// beside it, or leave it out.
fn stacked(starts: &[Found], pieces: &[Found]) -> Vec<Found> {
    let mut out: Vec<Found> = Vec::new();
    for start in starts {
        let mut column = start.clone();
        let mut taken: Vec<bool> = pieces.iter().map(|p| p.bbox == start.bbox).collect();
        while let Some(j) = (0..pieces.len()).find(|&j| !taken[j] && stacks_on(&pieces[j].bbox, &column.bbox)) {
            taken[j] = true;
            column = column.joined(&pieces[j]);
        }
        if column.pieces > start.pieces && !out.iter().any(|c| c.bbox == column.bbox) {
            out.push(column);
        }
    }
    out
}

/// Whether the piece at `b` sits over or under the column `a` within one digit: its columns
/// lie mostly within `a`'s (at least [`STACK_OVERLAP`] of the narrower width shared, and the
/// column no wider for it than [`STACK_WIDEN`] of `a`'s width), at most [`STACK_GAP`] of
/// `a`'s height above or below it, and the two no taller than [`STACK_TALLEST`] × `a`.
fn stacks_on(b: &[f64; 4], a: &[f64; 4]) -> bool {
    let (wa, ha, wb) = (a[2] - a[0], a[3] - a[1], b[2] - b[0]);
    let shared = shared_width(a, b);
    let wide = a[2].max(b[2]) - a[0].min(b[0]);
    let gap = (b[1] - a[3]).max(a[1] - b[3]);
    let tall = a[3].max(b[3]) - a[1].min(b[1]);
    shared >= STACK_OVERLAP * wa.min(wb) && wide <= STACK_WIDEN * wa && gap <= STACK_GAP * ha && tall <= STACK_TALLEST * ha && tall > ha
}

/// The width two boxes' columns share (negative: the gap between them).
fn shared_width(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a[2].min(b[2]) - a[0].max(b[0])
}

/// See [`stacks_on`]. The shared width and the gap were set before measuring (a part shares
/// half its width with the column and lies within half its height); the widening and the
/// height were 1.25 and 2 then, and went to 1.5 and 2.5 on the tuning numbers, where four 9s'
/// tails widened their loop's column 1.25–1.27 times and made it 2.06–2.1 times as tall
/// (docs/nets.md "Stacked parts").
const STACK_OVERLAP: f64 = 0.5;
const STACK_WIDEN: f64 = 1.5;
const STACK_GAP: f64 = 0.5;
const STACK_TALLEST: f64 = 2.5;

/// The candidates that stand for a digit each: accepted by the verifier (logit ≥ 0) and not a
/// box around two or more accepted smaller ones (neighbouring digits merged), from the most
/// digit-like down, each overlapping every better kept one by at most
/// [`EveryOptions::same_digit`] of the smaller box; at most [`EveryOptions::max_digits`]. Of
/// several, those under [`SMALL_BESIDE`] of the most digit-like one's height, or over its
/// inverse, are dropped (a speck or a word of small print beside a number's digits, a large
/// piece of clutter). Pieces the image's edge cuts ([`EDGE`]) are left out first, unless
/// every accepted piece is cut. (A rule that dropped pieces with ink close above or below, a
/// word inside a page of text, went when the verifier learned from number photos: on the
/// tuning writers of `eval --numbers` it then only dropped digits, and on the tuning part of
/// `eval --real` it dropped digits on a small sheet whose photo showed above or below them.)
fn distinct(view: &Gray, candidates: &[Candidate], logits: &[f64], every: &EveryOptions) -> Vec<usize> {
    let mut accepted: Vec<usize> = (0..candidates.len()).filter(|&i| logits[i] >= 0.0).collect();
    // A piece the image's frame cuts is not a whole digit (a photo's clutter runs off its
    // edges; a number is framed inside): kept only where every accepted piece is cut.
    let cut: Vec<bool> = candidates.iter().map(|c| cut_by_frame(&c.found.bbox, view.width, view.height)).collect();
    if accepted.iter().any(|&i| !cut[i]) {
        accepted.retain(|&i| !cut[i]);
    }
    let area = |b: &[f64; 4]| (b[2] - b[0]) * (b[3] - b[1]);
    let holds_two = |i: usize| {
        let b = &candidates[i].found.bbox;
        let inside: Vec<usize> = accepted
            .iter()
            .copied()
            .filter(|&j| j != i && area(&candidates[j].found.bbox) < 0.7 * area(b) && overlap(b, &candidates[j].found.bbox) > 0.8)
            .collect();
        let beside = |a: &[f64; 4], c: &[f64; 4]| overlap(a, c) < 0.2 && shared_width(a, c) < STACK_OVERLAP * (a[2] - a[0]).min(c[2] - c[0]);
        inside.iter().any(|&a| inside.iter().any(|&c| beside(&candidates[a].found.bbox, &candidates[c].found.bbox)))
    };
    let mut order: Vec<usize> = accepted.iter().copied().filter(|&i| !holds_two(i)).collect();
    order.sort_by(|&a, &b| logits[b].total_cmp(&logits[a]));
    // A part of a digit the verifier takes for one (a 9's small loop without its tail) gives
    // way to the whole it is stacked in, where the verifier takes that too.
    let order: Vec<usize> = order.iter().map(|&i| whole_of(candidates, &order, i)).collect();
    let mut kept: Vec<usize> = Vec::new();
    for i in order {
        if kept.len() == every.max_digits {
            break;
        }
        if kept.iter().all(|&k| overlap(&candidates[k].found.bbox, &candidates[i].found.bbox) <= every.same_digit) {
            kept.push(i);
        }
    }
    // Heights against the most digit-like one's (a large piece of clutter the verifier takes
    // barely must not make the digits beside it small print).
    let height = |i: usize| candidates[i].found.bbox[3] - candidates[i].found.bbox[1];
    if let Some(&first) = kept.first() {
        let h = height(first);
        kept.retain(|&i| (SMALL_BESIDE * h..=h / SMALL_BESIDE).contains(&height(i)));
    }
    let kept = lines(candidates, kept);
    join_lines(candidates, &cut, logits, every, kept)
}

/// The candidates the verifier doubts (a lone 1's square crop holds its neighbours' ink) but
/// that sit close in a line of kept digits, added to `kept`: from the most digit-like down, a
/// candidate with a logit of at least [`IN_LINE_LOGIT`] that the frame does not cut (`cut`,
/// [`cut_by_frame`] of each candidate, as for the accepted ones), that overlaps no kept digit by more than
/// [`EveryOptions::same_digit`], whose height is 0.7–1.4 of a kept digit's beside it (at
/// most [`JOIN_GAP`] of that one's heights apart), and whose centre is within a third of
/// that height of its centre's height.
fn join_lines(candidates: &[Candidate], cut: &[bool], logits: &[f64], every: &EveryOptions, mut kept: Vec<usize>) -> Vec<usize> {
    let b = |i: usize| candidates[i].found.bbox;
    let mut doubted: Vec<usize> = (0..candidates.len()).filter(|&i| (IN_LINE_LOGIT..0.0).contains(&logits[i]) && !cut[i]).collect();
    doubted.sort_by(|&a, &c| logits[c].total_cmp(&logits[a]));
    loop {
        let beside = |i: usize| kept.iter().any(|&k| in_line_within(&b(i), &b(k), JOIN_RATIO, JOIN_GAP, JOIN_DY));
        let fits = |i: usize| kept.len() < every.max_digits && kept.iter().all(|&k| overlap(&b(k), &b(i)) <= every.same_digit) && beside(i);
        let Some(pos) = doubted.iter().position(|&i| fits(i)) else { break };
        kept.push(doubted.remove(pos));
    }
    kept
}

/// Whether a box `a` sits in a line beside `k`, within limits: the range of `a`'s height over
/// `k`'s, the most gap and centre-height difference, in `k`'s heights.
fn in_line_within(a: &[f64; 4], k: &[f64; 4], ratio: (f64, f64), gap_heights: f64, dy_heights: f64) -> bool {
    let (ha, hk) = (a[3] - a[1], k[3] - k[1]);
    let gap = (a[0] - k[2]).max(k[0] - a[2]).max(0.0);
    let dy = ((a[1] + a[3]) - (k[1] + k[3])).abs() / 2.0;
    (ratio.0..=ratio.1).contains(&(ha / hk)) && gap <= gap_heights * hk && dy <= dy_heights * hk
}

/// The kept candidates (`kept`, most digit-like first) grouped into lines ([`in_line`] with a
/// neighbour, transitively): the line of the most digit-like one stands, and any other line
/// of two or more. A lone piece away from the digits is clutter (a photo's texture the
/// verifier takes for a digit beside a single digit); a number is written in lines.
fn lines(candidates: &[Candidate], kept: Vec<usize>) -> Vec<usize> {
    let b = |i: usize| candidates[kept[i]].found.bbox;
    let near = |a: &[f64; 4], k: &[f64; 4]| in_line_within(a, k, LINE_RATIO, LINE_GAP, LINE_DY);
    let mut line: Vec<usize> = (0..kept.len()).collect();
    // Union by relabelling: small sets (at most `max_digits`), so quadratic is fine.
    for i in 0..kept.len() {
        for j in 0..i {
            if line[i] != line[j] && (near(&b(i), &b(j)) || near(&b(j), &b(i))) {
                let (from, to) = (line[i], line[j]);
                line.iter_mut().filter(|l| **l == from).for_each(|l| *l = to);
            }
        }
    }
    let size = |l: usize| line.iter().filter(|&&m| m == l).count();
    (0..kept.len()).filter(|&i| i == 0 || line[i] == line[0] || size(line[i]) >= 2).map(|i| kept[i]).collect()
}

/// See [`lines`]: the least height ratio, the most gap and the most centre-height difference
/// (in the neighbour's heights) of two digits of one line.
const LINE_RATIO: (f64, f64) = (0.5, 2.0);
const LINE_GAP: f64 = 3.0;
const LINE_DY: f64 = 0.5;

/// See [`join_lines`]: the least verifier logit of a doubted candidate taken for a digit
/// because it sits in a line of digits.
const IN_LINE_LOGIT: f64 = -8.0;

/// See [`join_lines`]: the most gap (in the kept neighbour's heights) between a doubted
/// candidate and the digit it joins. The verifier doubts a digit of a number because its
/// square crop, as wide as the digit is tall, holds its neighbours' ink: that is a neighbour
/// within about half a height. On the tuning writers of `eval --numbers` every doubted digit
/// joined sat at most 0.18 heights from its neighbour; on the tuning part of `eval --real`
/// (single digits) the clutter joined beside a digit sat 0.75–1.44 heights off (1.5 before:
/// four single digits read as two).
const JOIN_GAP: f64 = 0.5;

/// See [`join_lines`]: the range of a doubted candidate's height over the kept digit's, and the
/// most centre-height difference (in that digit's heights), for it to join.
const JOIN_RATIO: (f64, f64) = (0.7, 1.4);
const JOIN_DY: f64 = 1.0 / 3.0;

/// See [`distinct`]: a box this close to the image's edge (px) is cut by the frame.
const EDGE: f64 = 0.5;

/// See [`distinct`]: the least height of a digit beside others, as a share of the most
/// digit-like one's; its inverse is the most. Chosen on the tuning writers of `eval --numbers`:
/// small print is under 0.4 of a number's digits there, a writer's small 0 above 0.5.
const SMALL_BESIDE: f64 = 0.45;

/// Whether the frame of a `width` × `height` image cuts a box (it lies within `EDGE` of an
/// edge): a piece the frame cuts is not a whole digit, as a photo's clutter runs off its edges.
pub fn cut_by_frame(bbox: &[f64; 4], width: usize, height: usize) -> bool {
    let [x0, y0, x1, y1] = *bbox;
    x0 < EDGE || y0 < EDGE || x1 > width as f64 - EDGE || y1 > height as f64 - EDGE
}

/// The least verifier logit of a lone digit the verifier doubts (no candidate of the image
/// is taken for a digit) that is still read, flagged (`Traced::doubtful`): a lone 1's thin
/// stroke is often doubted. Chosen on the tuning part of `eval --real`: there the doubted
/// lone digits the single-digit search traces on their ink sit at −0.2 to −4.6 (ten of them
/// 1s, 4s, 5s and 7s), and the brick wall of `data/photos` with the 0/6/8/9 model at −5.8.
pub const LONE_LOGIT: f64 = -5.0;

/// The intersection of two boxes over the smaller one's area (0 apart, 1 when one holds the other).
pub fn overlap(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let area = |b: &[f64; 4]| (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0);
    let inter = [a[0].max(b[0]), a[1].max(b[1]), a[2].min(b[2]), a[3].min(b[3])];
    let smaller = area(a).min(area(b));
    if smaller <= 0.0 { 0.0 } else { area(&inter) / smaller }
}

/// The reader's label for the square `traced` read (a crop-frame trace), where the model has a
/// reader: the crop cut again the way round it was read.
pub fn read_label(model: &Model, image: &Gray, traced: &Traced) -> Result<Option<Label>, Error> {
    let (Some(reader), Some(crop)) = (model.reader.as_ref(), traced.crop) else { return Ok(None) };
    let view = if traced.ink.inverted() { inverted_copy(image) } else { image.clone() };
    let n = synth::PATCH;
    let grid = cut(&view, &crop);
    Ok(reader.read(&Tensor::from_vec(grid.data, (1, 1, n, n), &Device::Cpu)?)?.into_iter().next())
}

/// The crop of `image` a candidate at `bbox` gets, as [`trace_every`] cuts it (inverted first
/// where `inverted`), with its neighbours' ink as it is: what the verifier reads, and what the
/// shipped reader was trained on (trained so, it reads digits without their neighbours' ink
/// better than a reader trained on such crops, docs/nets.md "Every digit").
pub fn candidate_at(image: &Gray, bbox: [f64; 4], inverted: bool) -> Candidate {
    let view = if inverted { inverted_copy(image) } else { image.clone() };
    let found = Found { bbox, ink_pixels: 0, pieces: 0 };
    let crop = Crop::around(&found);
    Candidate { grid: cut(&view, &crop), found, crop, inverted }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A candidate at `bbox` (its crop and grid do not matter to [`distinct`]).
    fn at(bbox: [f64; 4]) -> Candidate {
        let found = Found { bbox, ink_pixels: 0, pieces: 1 };
        Candidate { crop: Crop::around(&found), found, inverted: false, grid: Gray::new(1, 1, 0.0) }
    }

    /// Which of `boxes` (with their verifier logits) [`distinct`] keeps in a 200 × 200 image,
    /// as indices, sorted.
    fn kept(boxes: &[([f64; 4], f64)]) -> Vec<usize> {
        let view = Gray::new(200, 200, 0.0);
        let candidates: Vec<Candidate> = boxes.iter().map(|(b, _)| at(*b)).collect();
        let logits: Vec<f64> = boxes.iter().map(|(_, z)| *z).collect();
        let mut k = distinct(&view, &candidates, &logits, &EveryOptions::default());
        k.sort_unstable();
        k
    }

    /// Two bars side by side, the second inside the first's square crop, and a speck of
    /// clutter in no digit's box: the first's crop loses the second bar's ink (it has it when
    /// cut alone) and keeps every cell touching its own box, and the speck, as they were.
    #[test]
    fn a_digit_is_traced_without_its_neighbours_ink() {
        let mut image = Gray::new(120, 60, 0.0);
        let mut fill = |x0: usize, x1: usize, y0: usize, y1: usize| (y0..y1).for_each(|y| (x0..x1).for_each(|x| image.set(x, y, 1.0)));
        fill(40, 44, 15, 45);
        fill(52, 56, 15, 45);
        fill(25, 27, 20, 22);
        let (a, b) = ([40.0, 15.0, 44.0, 45.0], [52.0, 15.0, 56.0, 45.0]);
        let (cut_alone, other) = (candidate_at(&image, a, false), candidate_at(&image, b, false));
        let masked = &without_neighbours(&[cut_alone.clone(), other], 0);
        assert_eq!(masked.crop, cut_alone.crop);
        let n = masked.grid.width;
        let cell = |gx: usize, gy: usize| (masked.crop.to_image([gx as f64, gy as f64], n), masked.crop.to_image([gx as f64 + 1.0, gy as f64 + 1.0], n));
        let touches = |bx: &[f64; 4], (lo, hi): ([f64; 2], [f64; 2])| lo[0] < bx[2] && hi[0] > bx[0] && lo[1] < bx[3] && hi[1] > bx[1];
        let (mut removed, mut kept_own) = (0, 0);
        for gy in 0..n {
            for gx in 0..n {
                let (m, c) = (masked.grid.get(gx, gy), cut_alone.grid.get(gx, gy));
                if touches(&a, cell(gx, gy)) {
                    assert_eq!(m, c, "cell {gx},{gy} touches the digit's own box");
                    kept_own += usize::from(c > 0.5);
                } else if touches(&b, cell(gx, gy)) {
                    assert_eq!(m, 0.0, "cell {gx},{gy} holds only the neighbour");
                    removed += usize::from(c > 0.5);
                } else {
                    assert_eq!(m, c, "cell {gx},{gy} is in neither box");
                }
            }
        }
        assert!(removed >= 20 && kept_own >= 20, "the neighbour's ink was in the crop ({removed} cells) and the digit's stays ({kept_own})");
        let speck = masked.crop.to_grid([26.0, 21.0], n).map(|v| v as usize);
        assert!(masked.grid.get(speck[0], speck[1]) > 0.3, "clutter in no digit's box stays");
    }

    /// A 9 drawn as a small loop over a detached tail, beside a 1: the loop gets its tail (a
    /// column), the 1 beside it joins neither, and a piece too far below or too wide for the
    /// loop's column starts nothing.
    #[test]
    fn the_parts_of_a_digit_stacked_in_its_column_make_one_candidate() {
        let f = |bbox: [f64; 4]| Found { bbox, ink_pixels: 10, pieces: 1 };
        let (lp, tail, one) = ([66.0, 176.0, 77.0, 191.0], [72.0, 195.0, 80.0, 207.0], [90.0, 176.0, 94.0, 207.0]);
        let pieces = [f(lp), f(tail), f(one)];
        let columns = stacked(&pieces, &pieces);
        let boxes: Vec<[f64; 4]> = columns.iter().map(|c| c.bbox).collect();
        assert_eq!(boxes, vec![[66.0, 176.0, 80.0, 207.0]], "loop and tail, from either start, once");
        assert_eq!((columns[0].pieces, columns[0].ink_pixels), (2, 20));
        // 9 px below a 15 px loop is more than half its height away; a bar 3× its width
        // widens the column too much; a piece that only touches its corner shares too little.
        for other in [[70.0, 200.0, 76.0, 212.0], [60.0, 192.0, 93.0, 196.0], [76.0, 192.0, 86.0, 200.0]] {
            assert!(stacked(&[f(lp), f(other)], &[f(lp), f(other)]).is_empty(), "{other:?} is not the loop's tail");
        }
        assert!(stacked(&[f(one)], &pieces).is_empty(), "a column starts only from the starts");
        // A tail too short to be a candidate of its own still joins its loop's column.
        let tick = f([72.0, 194.0, 76.0, 200.0]);
        let grown: Vec<[f64; 4]> = stacked(&[f(lp)], &[f(lp), tick]).iter().map(|c| c.bbox).collect();
        assert_eq!(grown, vec![[66.0, 176.0, 77.0, 200.0]]);
    }

    /// The verifier takes the 9's loop alone for a digit (its logit highest), and its tail
    /// alone too (it looks like a 1): the loop with its tail stands for them, where a box
    /// around two digits side by side still stands for neither.
    #[test]
    fn a_digit_stands_whole_over_its_stacked_part_and_two_digits_beside_stay_two() {
        let (lp, tail, whole) = (([66.0, 76.0, 77.0, 91.0], 15.8), ([72.0, 95.0, 80.0, 107.0], 11.0), ([66.0, 76.0, 80.0, 107.0], 11.9));
        let neighbour = ([90.0, 78.0, 102.0, 106.0], 12.0);
        assert_eq!(kept(&[lp, tail, whole, neighbour]), vec![2, 3], "the whole 9 and the digit beside it");
        assert_eq!(kept(&[lp, tail, neighbour]), vec![0, 2], "without the whole, its loop");
        let (a, b, both) = (([40.0, 60.0, 60.0, 90.0], 10.0), ([65.0, 62.0, 85.0, 92.0], 8.0), ([40.0, 60.0, 85.0, 92.0], 12.0));
        assert_eq!(kept(&[a, b, both]), vec![0, 1], "two digits beside each other stay two");
        // Taller than STACK_TALLEST × the part, the box is not its digit.
        let tower = ([66.0, 76.0, 80.0, 120.0], 16.0);
        assert_eq!(kept(&[lp, tower]), vec![1], "the surer box stands, as before");
        assert_eq!(kept(&[([66.0, 76.0, 77.0, 91.0], 17.0), tower]), vec![0], "a part under a box too tall for it is not given way");
    }

    #[test]
    fn a_piece_the_frame_cuts_is_clutter_unless_every_piece_is_cut() {
        let digit = ([90.0, 60.0, 110.0, 90.0], 6.0);
        let bar = ([30.0, 160.0, 36.0, 200.0], 9.0);
        assert_eq!(kept(&[digit, bar]), vec![0], "the bar runs off the bottom edge");
        assert_eq!(kept(&[bar]), vec![0], "alone, a cut piece is all there is");
    }

    #[test]
    fn heights_are_measured_against_the_surest_digit_not_the_tallest_piece() {
        let digit = ([90.0, 60.0, 110.0, 90.0], 12.0);
        let large = ([20.0, 10.0, 180.0, 190.0], 1.0);
        let speck = ([120.0, 70.0, 126.0, 80.0], 3.0);
        assert_eq!(kept(&[digit, large, speck]), vec![0], "a large barely-taken box and a speck beside a 30 px digit are clutter");
    }

    #[test]
    fn a_lone_piece_off_the_digits_line_is_clutter_and_a_number_stays_whole() {
        let number = [([40.0, 60.0, 60.0, 90.0], 10.0), ([65.0, 62.0, 85.0, 92.0], 8.0), ([92.0, 59.0, 110.0, 89.0], 9.0)];
        let far = ([150.0, 150.0, 170.0, 180.0], 4.0);
        let mut all = number.to_vec();
        all.push(far);
        assert_eq!(kept(&all), vec![0, 1, 2], "the piece far below the number is alone");
        // A second line of two digits stands; one digit with a lone piece keeps only the digit.
        let second = [([40.0, 120.0, 60.0, 150.0], 5.0), ([66.0, 121.0, 86.0, 151.0], 4.0)];
        let mut lines = number.to_vec();
        lines.extend(second);
        assert_eq!(kept(&lines), vec![0, 1, 2, 3, 4]);
        assert_eq!(kept(&[number[0], far]), vec![0]);
    }

    #[test]
    fn a_doubted_piece_joins_a_digit_only_close_beside_it_and_whole() {
        // A 30 px digit the verifier takes; a doubted 1 of 28 px beside it, 3 px (0.1 of the
        // digit's height) away, is a number's 1 whose crop holds the digit's ink.
        let digit = ([90.0, 60.0, 110.0, 90.0], 6.0);
        let close = ([113.0, 61.0, 119.0, 89.0], -3.0);
        assert_eq!(kept(&[digit, close]), vec![0, 1]);
        // The same piece a full height away is clutter beside a single digit.
        let far = ([140.0, 61.0, 146.0, 89.0], -3.0);
        assert_eq!(kept(&[digit, far]), vec![0]);
        // Close but cut by the image's right edge: not a whole digit.
        let edge_digit = ([170.0, 60.0, 190.0, 90.0], 6.0);
        let cut = ([193.0, 61.0, 200.0, 89.0], -3.0);
        assert_eq!(kept(&[edge_digit, cut]), vec![0]);
        // Too doubted to join, however close.
        let rejected = ([113.0, 61.0, 119.0, 89.0], -9.0);
        assert_eq!(kept(&[digit, rejected]), vec![0]);
    }
}
