//! Real pen recordings: reading (good, bad and truncated instances), the writer split, where
//! strokes are split, the dataset's targets and the measuring renderings.

use crate::util::temp_dir;
use nalgebra::DMatrix;
use synth::pen::{self, CornerOptions, PenGenOptions, Pieces, ProblemKind, Rendering, WriterPart, WriterSplit};

/// One instance's two lines: `strokes` of (x, y) in the unit square with y up, each point at
/// pressure 0.5 and a pen-in-the-air point after each stroke; `label` the one-hot index.
fn instance(strokes: &[&[(f64, f64)]], label: usize) -> String {
    let mut points = Vec::new();
    let mut t = 0.0;
    for s in strokes {
        for (k, (x, y)) in s.iter().enumerate() {
            points.push(format!("{x} {y} 0.5 {} {t}", u8::from(k == 0)));
            t += 0.02;
        }
        let (x, y) = s[s.len() - 1];
        points.push(format!("{x} {y} 0 0 {t}"));
    }
    let hot: Vec<&str> = (0..pen::LABELS).map(|k| if k == label { "1.0" } else { "0.0" }).collect();
    format!("{}\n{}\n", points.join(" "), hot.join(" "))
}

/// A ring of `n` points about (cx, cy) with radii (rx, ry), unit square, y up.
fn ring(cx: f64, cy: f64, rx: f64, ry: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n).map(|i| i as f64 / n as f64 * std::f64::consts::TAU).map(|a| (cx - rx * a.sin(), cy + ry * a.cos())).collect()
}

#[test]
fn a_recording_is_read_into_strokes_in_writing_order_and_bad_instances_are_reported_without_stopping() {
    let dir_scratch = temp_dir("pen-read");
    let dir = dir_scratch.path();
    let seven_bar = [(0.3, 0.8), (0.5, 0.8), (0.7, 0.8)];
    let seven_leg = [(0.7, 0.8), (0.55, 0.5), (0.4, 0.2)];
    let mut text = instance(&[&seven_bar, &seven_leg], 7);
    // Instance 1: a label that is not one-hot.
    text += &instance(&[&seven_bar], 3).replace("1.0", "0.5");
    // Instance 2: a good 1 with a one-point tap before it.
    text += &instance(&[&[(0.5, 0.5)], &[(0.5, 0.9), (0.5, 0.1)]], 1);
    // Instance 3: its label line is missing (the file ends).
    text += &instance(&[&seven_bar], 0).lines().next().unwrap().to_string();
    let file = dir.join("007-f-20-right_2019-01-01");
    std::fs::write(&file, text).unwrap();
    let rec = pen::read_recording(&file).unwrap();
    assert_eq!(rec.writer, "007");
    let labels: Vec<usize> = rec.symbols.iter().map(|d| d.label).collect();
    assert_eq!(labels, [7, 1], "the good instances, in file order");
    let seven = &rec.symbols[0];
    assert_eq!(seven.strokes.len(), 2, "pen-down flags start strokes; in-air points belong to none");
    // y is flipped (image coordinates, y down); the air points are not part of any stroke.
    assert_eq!(seven.strokes[0], vec![[0.3, 1.0 - 0.8], [0.5, 1.0 - 0.8], [0.7, 1.0 - 0.8]]);
    assert_eq!(seven.strokes[1][2], [0.4, 1.0 - 0.2]);
    assert_eq!(rec.symbols[1].strokes.len(), 1, "the one-point tap is dropped");
    let problems: Vec<(usize, ProblemKind)> = rec.problems.iter().map(|p| (p.instance, p.kind)).collect();
    assert_eq!(problems, [(1, ProblemKind::Skipped), (2, ProblemKind::StrokesDropped(1)), (3, ProblemKind::Skipped)]);
    let line = rec.problems[0].to_string();
    assert!(line.contains("007-f-20-right") && line.contains("instance 1") && line.contains("one-hot"), "{line}");
    assert!(rec.problems[2].message.contains("truncated"), "{}", rec.problems[2].message);

    std::fs::write(dir.join("008-empty"), "").unwrap();
    let err = pen::read_recording(&dir.join("008-empty")).unwrap_err().to_string();
    assert!(err.contains("008-empty") && err.contains("empty"), "{err}");
    std::fs::write(dir.join("009-numbers"), "0.1 0.2 nan 1\n").unwrap();
    let rec = pen::read_recording(&dir.join("009-numbers")).unwrap();
    assert!(rec.symbols.is_empty() && rec.problems.len() == 1, "{:?}", rec.problems);
    let err = pen::read_folder(&dir.join("absent")).unwrap_err().to_string();
    assert!(err.contains("absent"), "{err}");
}

#[test]
fn the_writer_split_is_disjoint_complete_and_fixed_by_the_ids_alone() {
    let ids: Vec<String> = (2..=55).step_by(2).map(|i| format!("{i:03}")).collect();
    let split = WriterSplit::of(&ids);
    let mut reversed = ids.clone();
    reversed.reverse();
    assert_eq!(WriterSplit::of(&reversed), split, "the order of the files does not matter");
    let (n, t, v) = (ids.len(), split.test.len(), split.validation.len());
    assert_eq!((t, v), (((n as f64) * 0.2).round() as usize, ((n as f64) * 0.15).round() as usize));
    let mut all: Vec<String> = split.train.iter().chain(&split.validation).chain(&split.test).cloned().collect();
    all.sort();
    assert_eq!(all, ids, "every writer in exactly one part");
    for w in &ids {
        let part = split.part(w).unwrap();
        let holders = [&split.train, &split.validation, &split.test].iter().filter(|p| p.contains(w)).count();
        assert_eq!(holders, 1);
        assert_eq!(part == WriterPart::Test, split.test.contains(w));
    }
    assert_eq!(split.part("999"), None);
}

/// Points every 0.2 px along a polyline of `corners`.
fn polyline(corners: &[[f64; 2]]) -> DMatrix<f64> {
    let mut rows = vec![corners[0]];
    for w in corners.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        let n = (d / 0.2).round() as usize;
        rows.extend((1..=n).map(|k| k as f64 / n as f64).map(|t| [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])]));
    }
    dmp::path::points_from_rows(&rows)
}

/// Mean distance between `points` and their path-optimal AL-DMP at equal normalized arc
/// length, computed here from `dmp` directly.
fn fit_error(solver: &dmp::Solver, points: &DMatrix<f64>) -> f64 {
    let clean = dmp::path::dedup_consecutive(points).unwrap();
    let (_, s) = dmp::path::arc_length_parameters(&clean);
    let y = dmp::AlDmp::fit_path_optimal(solver, &clean).unwrap().integrate(solver, &s).unwrap().y;
    (0..clean.nrows()).map(|i| ((y[(i, 0)] - clean[(i, 0)]).powi(2) + (y[(i, 1)] - clean[(i, 1)]).powi(2)).sqrt()).sum::<f64>() / clean.nrows() as f64
}

#[test]
fn strokes_are_split_only_at_corners_one_aldmp_cannot_follow() {
    let solver = dmp::Solver::new(dmp::Config::default()).unwrap();
    let fits = dmp::GridFit::uniform(&solver, PenGenOptions::default().resample_points).unwrap();
    let opts = CornerOptions::default();
    let circle = dmp::path::points_from_rows(
        &(0..=300).map(|i| i as f64 / 300.0 * std::f64::consts::TAU).map(|a| [20.0 + 8.0 * a.cos(), 20.0 + 8.0 * a.sin()]).collect::<Vec<_>>(),
    );
    // A zig-zag of twelve sharp turns, 15 px legs 2 px apart: too much for one AL-DMP.
    let zig: Vec<[f64; 2]> = (0..13).map(|k| [if k % 2 == 0 { 5.0 } else { 20.0 }, 5.0 + 2.0 * k as f64]).collect();
    let shapes = [
        ("line", polyline(&[[5.0, 5.0], [30.0, 20.0]])),
        ("circle", circle),
        ("7's elbow", polyline(&[[10.0, 8.0], [25.0, 8.0], [13.0, 24.0]])),
        ("hairpin", polyline(&[[10.0, 8.0], [25.0, 8.0], [10.0, 12.0]])),
        ("zig-zag", polyline(&zig)),
    ];
    for (name, shape) in &shapes {
        let c = pen::corners(&fits, shape, &opts).unwrap();
        let whole = fit_error(&solver, shape);
        // Whole where one AL-DMP follows within the tolerance, split where it does not.
        assert_eq!(c.is_empty(), whole <= opts.tolerance_px, "{name}: fit error {whole:.3}, splits {c:?}");
        assert!(c.windows(2).all(|w| w[0] < w[1]), "{name}: {c:?}");
        let pieces = Pieces::split(std::slice::from_ref(shape), std::slice::from_ref(&c));
        assert_eq!(&pieces.joined(), shape, "{name}: the pieces joined give the stroke back, each corner once");
        assert_eq!(pieces.unjoin(shape).0, pieces.points, "{name}: and split back into the same pieces");
        assert_eq!(pieces.pen_down_before.iter().filter(|&&b| b).count(), 1, "{name}: one stroke");
        if !c.is_empty() {
            // Every split is at one of the zig-zag's turns: legs of 15.13 px take 76 points each.
            assert!(
                c.iter().all(|&i| {
                    let r = i % 76;
                    r <= 1 || r >= 75
                }),
                "{name}: {c:?}"
            );
            let worst = pieces.points.iter().map(|p| fit_error(&solver, p)).fold(0.0, f64::max);
            assert!(worst <= opts.tolerance_px, "{name}: every piece is followed within the tolerance ({worst:.3}; the whole {whole:.3})");
        }
    }
    assert!(!pen::corners(&fits, &shapes[4].1, &opts).unwrap().is_empty(), "the zig-zag is split");
}

#[test]
fn a_pen_dataset_trains_on_the_writers_pieces_and_keeps_writers_apart() {
    let dir_scratch = temp_dir("pen-dataset");
    let dir = dir_scratch.path();
    let zero = ring(0.5, 0.5, 0.18, 0.25, 40);
    let bar = [(0.3, 0.8), (0.7, 0.8)];
    let leg = [(0.7, 0.8), (0.4, 0.2)];
    for (k, id) in ["002", "004", "005", "007", "008"].iter().enumerate() {
        let shift = 0.01 * k as f64;
        let z: Vec<(f64, f64)> = zero.iter().map(|&(x, y)| (x + shift, y)).collect();
        std::fs::write(dir.join(format!("{id}-x")), instance(&[&z], 0) + &instance(&[&bar, &leg], 7)).unwrap();
    }
    let recordings = pen::read_folder(&dir).unwrap();
    let opts = pen::PenGenOptions { renders_train: 3, renders_eval: 2, digits: vec![0, 7], ..Default::default() };
    let ds = pen::generate(&recordings, &opts, &|_| {}).unwrap();
    let info = ds.manifest.pen.clone().unwrap();
    assert_eq!(info.writers, WriterSplit::of(&recordings.iter().map(|r| r.writer.clone()).collect::<Vec<_>>()));
    let per = |ws: &Vec<String>| ws.len() * 2;
    assert_eq!(info.instances, [per(&info.writers.train), per(&info.writers.validation), per(&info.writers.test)]);
    let sp = &ds.manifest.splits;
    assert_eq!([sp.train.len(), sp.validation.len(), sp.test.len()], [3 * info.instances[0], 2 * info.instances[1], 2 * info.instances[2]]);
    let offsets = ds.i64(synth::Array::SegmentOffsets).unwrap();
    let digits = ds.u8(synth::Array::Digit).unwrap();
    let fits = ds.f64(synth::Array::SegmentAldmpOptimal).unwrap();
    let solver = dmp::Solver::new(dmp::Config::default()).unwrap();
    for i in 0..ds.len() {
        let pieces = (offsets[i + 1] - offsets[i]) as usize;
        // The zero is one smooth stroke; the 7 is two strokes (pen lifted at the bar's end).
        assert_eq!(pieces, if digits[i] == 0 { 1 } else { 2 }, "sample {i}");
        if digits[i] == 7 {
            let row = offsets[i] as usize;
            let (a, b) = (
                dmp::AlDmp::from_vec(&fits[row * 56..(row + 1) * 56], 2, 25).unwrap(),
                dmp::AlDmp::from_vec(&fits[(row + 1) * 56..(row + 2) * 56], 2, 25).unwrap(),
            );
            let end = a.integrate(&solver, &[0.0, 1.0]).unwrap().y.row(1).into_owned();
            let start = b.integrate(&solver, &[0.0, 1.0]).unwrap().y.row(0).into_owned();
            // The leg starts where the bar ended (the recording's strokes share that point).
            assert!(((end[(0, 0)] - start[(0, 0)]).powi(2) + (end[(0, 1)] - start[(0, 1)]).powi(2)).sqrt() < 0.5);
        }
    }
    let again = pen::generate(&recordings, &opts, &|_| {}).unwrap();
    assert_eq!(again.arrays, ds.arrays, "the same seed gives the same bytes");
}

#[test]
fn the_measuring_renderings_draw_the_writers_strokes_where_they_say() {
    let zero = ring(0.5, 0.5, 0.18, 0.25, 60);
    let digit = pen::PenDigit { writer: "002".into(), instance: 0, label: 0, strokes: vec![zero.iter().map(|&(x, y)| [x, 1.0 - y]).collect()] };
    for rendering in Rendering::ALL {
        let r = pen::render(&digit, rendering, 1).unwrap();
        let (side, height) = match rendering {
            Rendering::Plain40 => (40, 24.0),
            Rendering::Sheet200 => (200, 28.0),
        };
        assert_eq!((r.image.width, r.image.height), (side, side));
        let s = &r.strokes[0];
        let ys = s.column(1);
        assert!((ys.max() - ys.min() - height).abs() < 0.5, "{rendering:?}: {} px tall", ys.max() - ys.min());
        let median = {
            let mut v = r.image.data.clone();
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        };
        // Under every point of the path the ink differs from the background by most of the
        // contrast: light on black (40 px), dark on the sheet (200 px).
        for i in 0..s.nrows() {
            let v = r.image.get(s[(i, 0)] as usize, s[(i, 1)] as usize);
            match rendering {
                Rendering::Plain40 => assert!(v > 0.4 && median < 0.05, "point {i}: {v}"),
                Rendering::Sheet200 => assert!(v < median - 0.3, "point {i}: {v} against {median}"),
            }
        }
    }
}

#[test]
fn the_development_recordings_read_whole_and_split_as_the_results_say_where_they_exist() {
    // `../shared/pen-dev` sits beside the checkout on the development machine and in CI, not
    // in a user's clone: there this test says so and checks nothing.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/pen-dev");
    if !dir.is_dir() {
        eprintln!("skipped: {} is absent (the pen recordings are not part of the repository)", dir.display());
        return;
    }
    let recordings = pen::read_folder(&dir).unwrap();
    assert_eq!(recordings.len(), 29);
    for r in &recordings {
        let skipped = r.problems.iter().filter(|p| p.kind == ProblemKind::Skipped).count();
        assert_eq!(r.symbols.len() + skipped, pen::LABELS * pen::INSTANCES_PER_SYMBOL, "writer {}", r.writer);
        for d in 0..10 {
            assert_eq!(r.symbols.iter().filter(|s| s.label == d).count(), pen::INSTANCES_PER_SYMBOL, "writer {} digit {d}", r.writer);
        }
    }
    // The writers docs/results/pen.md reports on and tunes on.
    let split = WriterSplit::of(&recordings.iter().map(|r| r.writer.clone()).collect::<Vec<_>>());
    assert_eq!(split.test, ["002", "012", "036", "045", "051", "053"]);
    assert_eq!(split.validation, ["008", "020", "033", "038"]);
    assert_eq!(split.train.len(), 19);
}

/// A circle of `n` equal chords (so its points are uniform in arc length) about (cx, cy) in
/// patch px, starting at the top and going the way `sign` says.
fn circle(cx: f64, cy: f64, r: f64, n: usize, sign: f64) -> DMatrix<f64> {
    let rows: Vec<[f64; 2]> = (0..=n).map(|i| sign * i as f64 / n as f64 * std::f64::consts::TAU).map(|a| [cx - r * a.sin(), cy - r * a.cos()]).collect();
    dmp::path::points_from_rows(&rows)
}

#[test]
fn a_blend_moves_each_point_by_the_weight_times_the_partners_offset() {
    // Known values: the partner is the anchor moved by (2, -1) and drawn with twice the
    // points; each point of a blend of weight w is the anchor's moved by w (2, -1).
    let a = vec![circle(20.0, 20.0, 10.0, 60, 1.0)];
    let b = vec![circle(22.0, 19.0, 10.0, 120, 1.0)];
    for w in [0.0, 0.3, 1.0] {
        let m = &pen::blend::blend(&a, &b, w)[0];
        assert_eq!(m.nrows(), a[0].nrows(), "the blend keeps the anchor's points (and so its corner indices)");
        for i in 0..m.nrows() {
            let (dx, dy) = (m[(i, 0)] - a[0][(i, 0)], m[(i, 1)] - a[0][(i, 1)]);
            assert!((dx - 2.0 * w).abs() < 1e-9 && (dy + w).abs() < 1e-9, "w {w} point {i}: moved ({dx}, {dy})");
        }
    }
    assert!((pen::blend::mean_distance(&a, &b).unwrap() - 5f64.sqrt()).abs() < 1e-9);
}

#[test]
fn only_instances_written_alike_are_partners() {
    let zero = vec![circle(20.0, 20.0, 10.0, 60, 1.0)];
    let near = vec![circle(20.5, 20.0, 10.0, 60, 1.0)];
    // The same ring the other way round: a writer's other direction, never blended with it.
    let reversed = vec![circle(20.0, 20.0, 10.0, 60, -1.0)];
    let two = vec![circle(20.0, 20.0, 10.0, 30, 1.0), circle(20.0, 20.0, 10.0, 30, 1.0)];
    assert!(pen::blend::mean_distance(&zero, &reversed).unwrap() > 8.0);
    assert_eq!(pen::blend::mean_distance(&zero, &two), None, "stroke counts differ");
    let all: Vec<&[DMatrix<f64>]> = vec![&zero, &near, &reversed, &two, &near];
    let labels = [0, 0, 0, 0, 6];
    let eligible = [true, true, true, true, true];
    let p = pen::blend::partners(&all, &labels, &eligible, 2.5);
    assert_eq!(p, [vec![1], vec![0], vec![], vec![], vec![]], "the near ring of another digit is no partner");
    let p = pen::blend::partners(&all, &labels, &[true, false, true, true, true], 2.5);
    assert_eq!(p[0], Vec::<usize>::new(), "a writer outside training is nobody's partner");
}

#[test]
fn blends_change_only_training_renders_and_are_recorded() {
    let dir_scratch = temp_dir("pen-blend");
    let dir = dir_scratch.path();
    for (k, id) in ["002", "004", "005", "007", "008", "010", "013"].iter().enumerate() {
        let z = ring(0.5 + 0.01 * k as f64, 0.5, 0.18 + 0.01 * k as f64, 0.25, 40);
        std::fs::write(dir.join(format!("{id}-x")), instance(&[&z], 0)).unwrap();
    }
    let recordings = pen::read_folder(&dir).unwrap();
    let plain = pen::PenGenOptions { renders_train: 4, renders_eval: 2, digits: vec![0], ..Default::default() };
    let blended = pen::PenGenOptions { blend: pen::BlendOptions { fraction: 1.0, ..Default::default() }, ..plain.clone() };
    let (a, b) = (pen::generate(&recordings, &plain, &|_| {}).unwrap(), pen::generate(&recordings, &blended, &|_| {}).unwrap());
    assert_eq!(a.manifest.pen.as_ref().unwrap().blend, None, "no blends, nothing recorded (older manifests read the same)");
    assert_eq!(b.manifest.pen.as_ref().unwrap().blend, Some(blended.blend.clone()));
    let sp = &a.manifest.splits;
    assert_eq!(sp, &b.manifest.splits);
    for i in sp.validation.iter().chain(&sp.test) {
        assert_eq!(a.path(*i).unwrap(), b.path(*i).unwrap(), "held-out writer's sample {i} is never blended");
    }
    let moved = sp.train.iter().filter(|&&i| a.path(i).unwrap() != b.path(i).unwrap()).count();
    assert_eq!(moved, sp.train.len(), "every training render is a blend (each ring has partners)");
    let bad = pen::PenGenOptions { blend: pen::BlendOptions { fraction: 1.5, ..Default::default() }, ..plain };
    assert!(matches!(pen::generate(&recordings, &bad, &|_| {}), Err(synth::Error::Options(_))));
}

#[test]
fn jpeg_renders_change_only_the_images_and_only_a_little_and_are_recorded() {
    let dir_scratch = temp_dir("pen-jpeg");
    let dir = dir_scratch.path();
    for (k, id) in ["002", "004", "005", "007", "008"].iter().enumerate() {
        let z = ring(0.5 + 0.01 * k as f64, 0.5, 0.18 + 0.01 * k as f64, 0.25, 40);
        std::fs::write(dir.join(format!("{id}-x")), instance(&[&z], 0)).unwrap();
    }
    let recordings = pen::read_folder(&dir).unwrap();
    let plain = pen::PenGenOptions { renders_train: 4, renders_eval: 2, digits: vec![0], ..Default::default() };
    let photo = pen::PenGenOptions { jpeg: 1.0, ..plain.clone() };
    let (a, b) = (pen::generate(&recordings, &plain, &|_| {}).unwrap(), pen::generate(&recordings, &photo, &|_| {}).unwrap());
    assert_eq!(a.manifest.pen.as_ref().unwrap().jpeg, None, "no JPEG renders, nothing recorded (older manifests read the same)");
    assert_eq!(b.manifest.pen.as_ref().unwrap().jpeg, Some(1.0));
    // The JPEG draws from its own stream: every render is the same digit at the same place
    // (only the locator's framing of the JPEG scene may move its crop a little), every image a
    // little off.
    for i in 0..a.len() {
        let (p, q) = (a.path(i).unwrap(), b.path(i).unwrap());
        assert_eq!(p.shape(), q.shape(), "render {i}");
        let off = (p - q).abs().max();
        assert!(off < 1.5, "render {i}: the path moved {off} grid px");
    }
    let (ia, ib) = (a.u8(synth::Array::Images).unwrap(), b.u8(synth::Array::Images).unwrap());
    let side = synth::PATCH * synth::PATCH;
    for (i, (x, y)) in ia.chunks_exact(side).zip(ib.chunks_exact(side)).enumerate() {
        let mean = x.iter().zip(y).map(|(&p, &q)| (p as f64 - q as f64).abs()).sum::<f64>() / side as f64;
        // A JPEG at quality 60–95 (and the crop's small shift) moves a level by a few of 255
        // on average, far below the ink's own contrast (at least 0.3 · 255 here).
        assert!(mean > 0.0 && mean < 12.0, "render {i}: mean level change {mean}");
    }
    let bad = pen::PenGenOptions { jpeg: -0.1, ..plain };
    assert!(matches!(pen::generate(&recordings, &bad, &|_| {}), Err(synth::Error::Options(_))));
}
