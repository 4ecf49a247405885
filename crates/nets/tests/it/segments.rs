//! Segmented heads (paths with sharp corners as several AL-DMPs): the joined path against
//! the generator's ground truth, the targets against the generator's split, the loss against
//! a hand computation in f64, and a tiny model that must learn two corner digits.

use candle_core::{Device, Tensor};
use dmp::{Kind, Solver};
use nets::{Arch, Data, Head, LossKind, PathLoss};
use synth::{Array, DatasetKind, GenOptions};

use crate::util::{cpu, net, temp_dir};

const AL: dmp::Layout = dmp::Layout { kind: Kind::ArcLength, dim: 2, n_basis: 25 };

fn corner_digits(per_digit: usize, digits: Vec<u8>) -> synth::Dataset {
    synth::generate(&GenOptions { per_digit, digits, seed: 9, ..GenOptions::new(DatasetKind::Smnist) }, &|_| {}).unwrap()
}

/// The output vector a perfect segmented head gives for sample `i`: its segments' path-optimal
/// fits in the first slots, and logits that pick `count` segments.
fn ideal_output(ds: &synth::Dataset, head: Head, i: usize, count: usize) -> Vec<f64> {
    let (p, fits, offsets) = (AL.len(), ds.f64(Array::SegmentAldmpOptimal).unwrap(), ds.i64(Array::SegmentOffsets).unwrap());
    let mut out = vec![0.0; head.outputs()];
    for (slot, row) in (offsets[i] as usize..offsets[i + 1] as usize).enumerate() {
        out[slot * p..(slot + 1) * p].copy_from_slice(&fits[row * p..(row + 1) * p]);
    }
    out[head.segments * p + count - 1] = 4.0;
    out
}

fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> f64 {
    let (fa, fb) = (dmp::path::flat_rows(a), dmp::path::flat_rows(b));
    metrics::dtw(metrics::Points::new(&fa, 2).unwrap(), metrics::Points::new(&fb, 2).unwrap(), &Default::default()).unwrap().px()
}

#[test]
fn segments_joined_at_the_corners_trace_the_whole_path() {
    let ds = corner_digits(3, vec![1, 4, 5, 7]);
    let head = Head { layout: AL, segments: 3 };
    let solver = Solver::new(ds.manifest.dmp_config.clone()).unwrap();
    let offsets = ds.i64(Array::SegmentOffsets).unwrap();
    for i in 0..ds.len() {
        let truth = ds.path(i).unwrap();
        let count = (offsets[i + 1] - offsets[i]) as usize;
        assert!(count >= 2, "sample {i}: a corner digit has at least two segments");
        let out = ideal_output(&ds, head, i, count);
        assert_eq!(head.count(&out), count);
        let path = head.path(&solver, &out, truth.nrows()).unwrap();
        // One stroke: no jump at the joins (the 0.2 px truth spacing, scaled by the length
        // share rounding, stays well under a pixel).
        let steps = (1..path.nrows()).map(|r| (path.row(r) - path.row(r - 1)).norm()).fold(0.0, f64::max);
        assert!(steps < 0.5, "sample {i}: a {steps:.2} px jump in the joined path");
        let whole = dtw_px(&path, &truth);
        // Measured when written: 0.0075–0.0254 px over these 12 (the short segments of 4s
        // and 5s fit least well); the bound is twice the worst.
        println!("sample {i} ({count} segments): {whole:.4} px");
        assert!(whole < 0.05, "sample {i}: joined segments {whole:.4} px from the truth");
        // Dropping the last segment leaves part of the digit out: clearly worse.
        let short = head.path(&solver, &ideal_output(&ds, head, i, count - 1), truth.nrows()).unwrap();
        assert!(dtw_px(&short, &truth) > 10.0 * whole.max(0.01), "sample {i}: a missing segment must cost");
    }
}

#[test]
fn segment_targets_follow_the_generators_split() {
    let ds = corner_digits(2, (0..10).collect());
    let head = Head { layout: AL, segments: 3 };
    let data = Data::load_for(&ds, head, &cpu()).unwrap();
    let targets = data.segments.as_ref().unwrap();
    let (mask, count) = (targets.mask.to_vec2::<f32>().unwrap(), targets.count.to_vec2::<f32>().unwrap());
    let paths = data.paths.to_vec2::<f32>().unwrap();
    let m = data.grid.len();
    assert_eq!(data.p, 3 * 56 + 3);
    for i in 0..ds.len() {
        let c = targets.counts[i];
        let smooth = matches!(data.digits[i], 0 | 6 | 8 | 9);
        assert_eq!(c == 1, smooth, "sample {i} (a {}): {c} segments", data.digits[i]);
        // Each used slot weighs its share of the length (‖y0'‖ of its fit, eq 15).
        let (fits, offsets) = (ds.f64(Array::SegmentAldmpOptimal).unwrap(), ds.i64(Array::SegmentOffsets).unwrap());
        let lengths: Vec<f64> = (offsets[i] as usize..offsets[i + 1] as usize).map(|r| fits[r * 56 + 2].hypot(fits[r * 56 + 3])).collect();
        let total: f64 = lengths.iter().sum();
        for slot in 0..3 {
            let want = if slot < c { lengths[slot] / total } else { 0.0 };
            assert!((mask[i][slot] as f64 - want).abs() < 1e-6, "sample {i} slot {slot}: {} vs {want}", mask[i][slot]);
        }
        assert_eq!(count[i], (0..3).map(|k| if k == c - 1 { 1.0 } else { 0.0 }).collect::<Vec<f32>>());
        // The first slot starts where the path starts, the last used one ends where it ends,
        // consecutive slots meet, and unused slots are zero.
        let truth = ds.path(i).unwrap();
        let at = |slot: usize, j: usize| [paths[i][(slot * m + j) * 2] as f64, paths[i][(slot * m + j) * 2 + 1] as f64];
        let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 0.05;
        assert!(near(at(0, 0), [truth[(0, 0)], truth[(0, 1)]]), "sample {i} start");
        let end = truth.nrows() - 1;
        assert!(near(at(c - 1, m - 1), [truth[(end, 0)], truth[(end, 1)]]), "sample {i} end");
        for slot in 1..c {
            assert!(near(at(slot - 1, m - 1), at(slot, 0)), "sample {i}: slots {} and {slot} meet at the corner", slot - 1);
        }
        assert!(paths[i][c * m * 2..].iter().all(|&v| v == 0.0));
    }
    let err = Data::load_for(&ds, Head { layout: AL, segments: 2 }, &cpu()).unwrap_err().to_string();
    assert!(err.contains("has 3 segments; the head has 2 slots"), "{err}");
}

#[test]
fn the_segmented_loss_equals_a_hand_computation() {
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let grid = dmp::path::uniform_grid(30);
    let phi = solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap();
    let pl = PathLoss::new(&phi, &Device::Cpu).unwrap();
    let head = Head { layout: AL, segments: 2 };
    let (b, k, p, m) = (3, 2, AL.len(), grid.len());
    let value = |i: usize| ((i * 37 % 101) as f64 / 101.0 - 0.5) * if i % (p + 1) < 6 { 20.0 } else { 2.0 };
    let raw: Vec<f64> = (0..b * head.outputs()).map(value).collect();
    let target: Vec<f64> = (0..b * k * m * 2).map(|i| value(i + 7) * 10.0).collect();
    let mask = [0.25, 0.75, 1.0, 0.0, 1.0, 0.0];
    let count = [0.0, 1.0, 1.0, 0.0, 1.0, 0.0];
    // By hand, in f64: ½/M Σ over slots (weighted by mask) ‖Φp − y*‖², and log Σ exp(logits)
    // − the picked logit, each averaged over the batch.
    let mut expected = 0.0;
    for s in 0..b {
        let row = &raw[s * head.outputs()..(s + 1) * head.outputs()];
        for slot in 0..k {
            let y = phi.apply(&row[slot * p..(slot + 1) * p]).unwrap();
            let t = &target[(s * k + slot) * m * 2..][..m * 2];
            let sq: f64 = (0..m * 2).map(|j| (y[(j / 2, j % 2)] - t[j]).powi(2)).sum();
            expected += mask[s * k + slot] * sq / (2.0 * m as f64 * b as f64);
        }
        let logits = &row[k * p..];
        let lse = logits.iter().map(|v| v.exp()).sum::<f64>().ln();
        let picked: f64 = (0..k).map(|j| logits[j] * count[s * k + j]).sum();
        expected += (lse - picked) / b as f64;
    }
    let t = |v: &[f64], shape: (usize, usize)| Tensor::from_vec(v.iter().map(|&x| x as f32).collect::<Vec<_>>(), shape, &Device::Cpu).unwrap();
    let got = pl
        .segmented_loss(head, &t(&raw, (b, head.outputs())), &t(&target, (b, k * m * 2)), &t(&mask, (b, k)), &t(&count, (b, k)))
        .unwrap()
        .to_scalar::<f32>()
        .unwrap() as f64;
    assert!((got - expected).abs() < 1e-4 * expected, "{got} vs {expected}");
}

#[test]
fn a_tiny_segmented_model_learns_two_corner_digits() {
    let ds = corner_digits(16, vec![4, 7]);
    let dir_scratch = temp_dir("segments");
    let dir = dir_scratch.path();
    let mut cfg = crate::train_config(Arch::Vimednet, LossKind::Path, 60);
    cfg.net = nets::NetConfig { segments: 3, ..net(Arch::Vimednet, Kind::ArcLength, 40) };
    let summary = nets::train(&dir, &cfg, &ds, nets::Start::Fresh, &cpu(), &mut |_| {}).unwrap();
    let (first, last) = (summary.history[0].train_loss, summary.history.last().unwrap().train_loss);
    println!("segmented loss on {} training samples: {first:.3} → {last:.3} after {} epochs", ds.manifest.splits.train.len(), summary.epochs);
    assert!(first / last >= 10.0, "the loss fell only {first} → {last}");
    // The counts of the training images are right: a 4 has three segments, a 7 two.
    let model = nets::Model::load(&dir, nets::Checkpoint::Last, &cpu()).unwrap();
    let train = ds.manifest.splits.train.clone();
    let data = Data::load(&ds, Kind::ArcLength, &cpu()).unwrap();
    let idx = Tensor::from_vec(train.iter().map(|&i| i as u32).collect::<Vec<_>>(), train.len(), &cpu()).unwrap();
    let out = model.predict(&data.images.index_select(&idx, 0).unwrap(), 64).unwrap();
    let head = model.train.net.output();
    for (r, &i) in train.iter().enumerate() {
        let want = if data.digits[i] == 4 { 3 } else { 2 };
        assert_eq!(head.count(&out[r * head.outputs()..(r + 1) * head.outputs()]), want, "training sample {i} (a {})", data.digits[i]);
    }
}

/// A segmented head's raw output of `segments` (each an AL-DMP), with the count logit picking
/// all of them.
fn output(head: Head, segments: &[dmp::AlDmp]) -> Vec<f64> {
    let mut v: Vec<f64> = segments.iter().flat_map(|a| a.to_vec()).collect();
    v.resize(head.segments * head.layout.len(), 0.0);
    v.extend((0..head.segments).map(|k| if k + 1 == segments.len() { 1.0 } else { 0.0 }));
    v
}

/// The path-optimal AL-DMP of the straight stroke from `a` to `b` (51 points).
fn line(solver: &Solver, a: [f64; 2], b: [f64; 2]) -> dmp::AlDmp {
    let pts = dmp::path::points_from_rows(&(0..=50).map(|i| i as f64 / 50.0).map(|t| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]).collect::<Vec<_>>());
    dmp::AlDmp::fit_path_optimal(solver, &pts).unwrap()
}

#[test]
fn segments_that_start_away_from_the_last_goal_are_new_strokes() {
    // A 7 drawn in two strokes: the top bar with the leg (two segments meeting at the elbow),
    // then the crossbar, started 9 px away from where the leg ended.
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let line = |a, b| line(&solver, a, b);
    let (bar, leg, cross) = (line([10.0, 8.0], [28.0, 8.0]), line([28.0, 8.0], [16.0, 32.0]), line([15.0, 20.0], [26.0, 20.0]));
    let head = Head { layout: AL, segments: 3 };
    let out = output(head, &[bar.clone(), leg.clone(), cross.clone()]);
    assert_eq!(head.pen_lifts(&solver, &out, nets::PEN_LIFT_GAP).unwrap(), [true, false, true]);
    let strokes = head.strokes(&solver, &out, 300, nets::PEN_LIFT_GAP).unwrap();
    assert_eq!(strokes.iter().map(|(k, _)| *k).collect::<Vec<_>>(), [0, 2], "each stroke's first segment");
    // The first stroke runs from the bar's start through the elbow to the leg's end; the
    // second is the crossbar alone (each end within the fit, a small fraction of a pixel).
    let near = |p: nalgebra::RowDVector<f64>, q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() < 0.05;
    let (first, second) = (&strokes[0].1, &strokes[1].1);
    assert!(near(first.row(0).into_owned(), [10.0, 8.0]) && near(first.row(first.nrows() - 1).into_owned(), [16.0, 32.0]));
    assert!(near(second.row(0).into_owned(), [15.0, 20.0]) && near(second.row(second.nrows() - 1).into_owned(), [26.0, 20.0]));
    // The elbow lies on the first stroke: its closest point is within the fit of it.
    let elbow = (0..first.nrows()).map(|i| ((first[(i, 0)] - 28.0).powi(2) + (first[(i, 1)] - 8.0).powi(2)).sqrt()).fold(f64::INFINITY, f64::min);
    assert!(elbow < 0.3, "{elbow}");
    // With a gap larger than the crossbar's jump, the pen never lifts: one stroke.
    assert_eq!(head.strokes(&solver, &out, 300, 20.0).unwrap().len(), 1);
    // A single-primitive head is one stroke.
    let one = Head { layout: head.layout, segments: 1 };
    assert_eq!(one.strokes(&solver, &bar.to_vec(), 100, nets::PEN_LIFT_GAP).unwrap().len(), 1);
}

/// An ensemble whose networks read a stroke two ways (one left to right, one right to left,
/// as writers start an 8 at either side) is joined by the majority: the two alike averaged,
/// the third outvoted. Their plain mean is a knot far from both ways (what the majority is
/// for); a network whose path coincides but in another number of segments is not averaged
/// with the others (its slots hold other pieces); and a tie goes to the earlier network.
#[test]
fn an_ensemble_is_joined_by_the_networks_that_read_the_digit_alike() {
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let line = |a, b| line(&solver, a, b);
    let head = Head { layout: AL, segments: 3 };
    let right = output(head, &[line([10.0, 10.0], [30.0, 10.0])]);
    let right_too = output(head, &[line([10.0, 10.4], [30.0, 10.4])]);
    let left = output(head, &[line([30.0, 10.0], [10.0, 10.0])]);
    let halves = output(head, &[line([10.0, 10.0], [20.0, 10.0]), line([20.0, 10.0], [30.0, 10.0])]);
    let mean = |outs: &[&Vec<f64>]| (0..head.outputs()).map(|i| outs.iter().map(|o| o[i]).sum::<f64>() / outs.len() as f64).collect::<Vec<f64>>();
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs()));
    let majority = nets::Combine::Majority { agree_px: 1.0 };
    let joined = majority.join(head, &solver, &[&right, &left, &right_too]).unwrap();
    assert!(close(&joined, &mean(&[&right, &right_too])), "the two alike, averaged");
    let all = nets::Combine::Mean.join(head, &solver, &[&right, &left, &right_too]).unwrap();
    assert!(close(&all, &mean(&[&right, &left, &right_too])));
    let path = |o: &[f64]| head.path(&solver, o, 200).unwrap();
    assert!(dtw_px(&path(&joined), &path(&right)) < 0.3, "the majority's path is the stroke as they drew it");
    let knot = nets::Combine::Mean.join(head, &solver, &[&right, &left]).unwrap();
    let (kr, kl) = (dtw_px(&path(&knot), &path(&right)), dtw_px(&path(&knot), &path(&left)));
    assert!(kr > 2.0 && kl > 2.0, "the mean of the two ways is neither: {kr:.2} and {kl:.2} px from them");
    // The same path in two segments coincides with `right` but is not averaged with it.
    assert!(dtw_px(&path(&halves), &path(&right)) < 0.3);
    let joined = majority.join(head, &solver, &[&halves, &right, &right_too]).unwrap();
    assert!(close(&joined, &mean(&[&right, &right_too])), "the segment counts differ");
    // Two networks that disagree: the earlier stands; one network is itself.
    assert!(close(&majority.join(head, &solver, &[&left, &right]).unwrap(), &left));
    assert!(close(&majority.join(head, &solver, &[&right]).unwrap(), &right));
    assert!(nets::Combine::Majority { agree_px: f64::NAN }.check().is_err());
    assert!(nets::Combine::Majority { agree_px: -1.0 }.check().is_err());
}
