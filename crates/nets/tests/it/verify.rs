//! The digit verifier: how `trace` chooses among candidates, a tiny verifier that must learn,
//! exact files, and the shipped one on crops it never saw.

use candle_core::{Device, Tensor};
use nets::{Examples, Verifier, VerifierTraining, choose};

/// Known choices: the locator's order and the switching margin (0.3) without a verifier; with
/// one, its accepted candidates from the most digit-like down, or all of them in that order
/// when it accepts none.
#[test]
fn choose_follows_the_documented_order() {
    assert_eq!(choose(&[0.2, 0.6, 0.4], None), 1, "0.6 beats 0.2 by more than the margin");
    assert_eq!(choose(&[0.2, 0.45, 0.4], None), 0, "0.45 does not");
    // Accepted: 1 (z 2) and 2 (z 5); 2 comes first, and 1 does not agree better by 0.3.
    assert_eq!(choose(&[0.9, 0.2, 0.3], Some(&[-1.0, 2.0, 5.0])), 2);
    // Accepted: 0 (z 0.5) and 2 (z 3); 2 comes first, 0 agrees better by more than 0.3.
    assert_eq!(choose(&[0.8, 0.9, 0.3], Some(&[0.5, -1.0, 3.0])), 0);
    // None accepted: order 1, 2, 0 by logit; 0 agrees better than 1 by more than 0.3.
    assert_eq!(choose(&[0.5, 0.1, 0.2], Some(&[-3.0, -1.0, -2.0])), 0);
    assert_eq!(choose(&[0.3, 0.1, 0.2], Some(&[-3.0, -1.0, -2.0])), 1);
}

/// A ring centred in the crop (a framed "digit") or, as clutter, a few straight edges at
/// random places; both with noise.
fn example(k: u64, digit: bool) -> Vec<f32> {
    let mut state = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (r, t) = (9.0 + 6.0 * next(), 1.5 + next());
    let lines: Vec<(f64, f64, f64)> = (0..3).map(|_| (next() * std::f64::consts::PI, 40.0 * next(), 40.0 * next())).collect();
    let mut img = vec![0f32; 1600];
    for y in 0..40 {
        for x in 0..40 {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let on = if digit {
                ((px - 20.0).hypot(py - 20.0) - r).abs() < t
            } else {
                lines.iter().any(|&(a, cx, cy)| ((px - cx) * a.sin() - (py - cy) * a.cos()).abs() < t)
            };
            img[y * 40 + x] = (if on { 0.9 } else { 0.1 } + 0.1 * next()) as f32;
        }
    }
    img
}

fn examples(range: std::ops::Range<u64>) -> Examples {
    let mut ex = Examples { grid: 40, ..Examples::default() };
    for k in range {
        ex.push(&example(k, k % 3 == 0), k % 3 == 0).unwrap();
    }
    ex
}

#[test]
fn a_tiny_verifier_learns_rings_from_lines_and_its_file_is_exact() {
    let (train, held) = (examples(0..300), examples(1000..1150));
    let mut losses = Vec::new();
    let training = VerifierTraining { epochs: 8, batch: 32, lr: 3e-3, seed: 2, warp: None };
    let v = Verifier::train(&train, &held, training, &mut |_, l| losses.push(l)).unwrap();
    let s = v.doc().validation.clone().unwrap();
    assert!(losses[losses.len() - 1] < 0.3 * losses[0], "{losses:?}");
    assert!(s.digits_accepted > 0.95 && s.clutter_rejected > 0.95 && s.auc > 0.99, "{s:?}");
    // Saved and read back: the same logits, bit for bit; half a file names itself.
    let dir_scratch = crate::util::temp_dir("verifier");
    let dir = dir_scratch.path();
    let file = dir.join(nets::VERIFIER_FILE);
    v.save(&file).unwrap();
    let back = Verifier::load(&file, &Device::Cpu).unwrap();
    let x = Tensor::from_vec(held.images.clone(), (held.len(), 1, 40, 40), &Device::Cpu).unwrap();
    assert_eq!(v.logits(&x).unwrap(), back.logits(&x).unwrap());
    assert_eq!(back.doc(), v.doc());
    let bytes = std::fs::read(&file).unwrap();
    let err = Verifier::from_bytes(&bytes[..bytes.len() / 2], "half a verifier", &Device::Cpu).unwrap_err().to_string();
    assert!(err.starts_with("checkpoint: half a verifier:"), "{err}");
    // One class only cannot be learned from.
    let mut rings = Examples { grid: 40, ..Examples::default() };
    rings.push(&example(3, true), true).unwrap();
    assert!(Verifier::train(&rings, &held, VerifierTraining::default(), &mut |_, _| {}).is_err());
}

/// The shipped verifier accepts the model's own kind of crop — `handwriting` crops from a seed
/// it was not trained on — and rejects what the locator finds in crops of the check photos
/// (`data/photos/`, which nothing is trained on) where there is no digit.
#[test]
fn the_shipped_verifier_accepts_digit_crops_and_rejects_photo_clutter() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let verifier = model.verifier.as_ref().expect("the shipped model has a verifier");
    let opts = synth::GenOptions { per_digit: 25, seed: 7, ..synth::GenOptions::new(synth::DatasetKind::Handwriting) };
    let ds = synth::generate(&opts, &|_| {}).unwrap();
    let crops = nets::Data::load(&ds, dmp::Kind::ArcLength, &Device::Cpu).unwrap().images;
    let z = verifier.logits(&crops).unwrap();
    let accepted = z.iter().filter(|&&z| z >= 0.0).count() as f64 / z.len() as f64;
    assert!(accepted > 0.95, "{accepted}");
    let (mut clutter, mut rejected) = (0, 0);
    for name in ["camera", "brick", "gravel"] {
        let img = image::open(dir.join(format!("../../data/photos/{name}.png"))).unwrap().to_luma32f();
        let photo = locate::Gray { width: img.width() as usize, height: img.height() as usize, data: img.into_raw() };
        for (x0, y0) in [(0, 0), (200, 40), (300, 300), (100, 250)] {
            let mut crop = locate::Gray::new(200, 200, 0.0);
            for y in 0..200 {
                for x in 0..200 {
                    crop.set(x, y, photo.get(x0 + x, y0 + y));
                }
            }
            let candidates = nets::candidates(&crop, nets::Polarity::Auto).unwrap();
            let n = candidates.len();
            let grids: Vec<f32> = candidates.into_iter().flat_map(|c| c.grid.data).collect();
            let z = verifier.logits(&Tensor::from_vec(grids, (n, 1, 40, 40), &Device::Cpu).unwrap()).unwrap();
            clutter += n;
            rejected += z.iter().filter(|&&z| z < 0.0).count();
        }
    }
    assert!(rejected as f64 > 0.9 * clutter as f64, "{rejected} of {clutter} rejected");
}

/// A faint 0 among brighter clutter: the locator's few candidates are all bright squares,
/// the verifier accepts none of them, and its window search finds the 0, whose path then lies
/// on it. Without the verifier the path misses it.
#[test]
fn the_window_search_finds_a_digit_the_locator_ranks_below_clutter() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let mut model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let (c, r) = ([100.0, 100.0], [12.0, 17.0]);
    let squares = [(20, 20), (160, 30), (30, 150), (150, 160), (95, 20), (20, 90), (170, 95), (95, 170)];
    let mut img = locate::Gray::new(200, 200, 0.1);
    for y in 0..200 {
        for x in 0..200 {
            let (u, v) = ((x as f64 + 0.5 - c[0]) / r[0], (y as f64 + 0.5 - c[1]) / r[1]);
            if ((u.hypot(v) - 1.0) * 14.0).abs() < 1.5 {
                img.set(x, y, 0.35);
            }
            if squares.iter().any(|&(sx, sy)| (sx..sx + 12).contains(&x) && (sy..sy + 12).contains(&y)) {
                img.set(x, y, 1.0);
            }
        }
    }
    let truth =
        locate::Crop::around(&locate::Found { bbox: [c[0] - r[0] - 1.5, c[1] - r[1] - 1.5, c[0] + r[0] + 1.5, c[1] + r[1] + 1.5], ink_pixels: 0, pieces: 1 });
    let best = nets::candidates(&img, nets::Polarity::Auto).unwrap().iter().map(|c| c.crop.iou(&truth)).fold(0.0, f64::max);
    assert!(best < 0.5, "the locator alone frames the 0 (IoU {best:.2}): nothing for the search to do");
    let on_ring = |p: [f64; 2]| (((p[0] - c[0]) / r[0]).hypot((p[1] - c[1]) / r[1]) - 1.0).abs() * 14.0;
    let worst = |t: &nets::Traced| (0..t.path.nrows()).map(|i| on_ring([t.path[(i, 0)], t.path[(i, 1)]])).fold(0.0, f64::max);
    let found = nets::trace(&model, &img, &nets::TraceOptions::default()).unwrap();
    assert!(!found.doubtful() && worst(&found) < 3.0, "every path point within about 3 px of the 0, worst {:.2}", worst(&found));
    model.verifier = None;
    let missed = nets::trace(&model, &img, &nets::TraceOptions::default()).unwrap();
    assert!(worst(&missed) > 6.0, "without the verifier the path is off the 0 somewhere: worst {:.2}", worst(&missed));
}

/// A window that frames a 0 off-centre and too large, as the search's coarse grid often does
/// (a quarter of a side apart, 1.25× apart in size): refining it by the verifier's logit moves
/// it onto the crop the locator would cut around the 0 alone.
#[test]
fn refining_a_window_centres_it_on_the_digit() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let (c, r) = ([70.0, 64.0], [11.0, 15.0]);
    let mut img = locate::Gray::new(140, 140, 0.1);
    for y in 0..140 {
        for x in 0..140 {
            let (u, v) = ((x as f64 + 0.5 - c[0]) / r[0], (y as f64 + 0.5 - c[1]) / r[1]);
            if ((u.hypot(v) - 1.0) * 14.0).abs() < 1.5 {
                img.set(x, y, 0.9);
            }
            // A bright bar beside it, inside the starting window.
            if (96..100).contains(&x) && (40..100).contains(&y) {
                img.set(x, y, 0.9);
            }
        }
    }
    let truth =
        locate::Crop::around(&locate::Found { bbox: [c[0] - r[0] - 1.5, c[1] - r[1] - 1.5, c[0] + r[0] + 1.5, c[1] + r[1] + 1.5], ink_pixels: 0, pieces: 1 });
    let side = truth.side * 1.2;
    let start = locate::Crop { origin: [c[0] + 0.15 * side - side / 2.0, c[1] - 0.1 * side - side / 2.0], side };
    let refined = nets::refine_window(&img, start, model.verifier.as_ref().unwrap()).unwrap();
    let centre = |k: &locate::Crop| [k.origin[0] + k.side / 2.0, k.origin[1] + k.side / 2.0];
    let off = |k: &locate::Crop| (centre(k)[0] - c[0]).hypot(centre(k)[1] - c[1]);
    assert!(start.iou(&truth) < 0.6, "the start is off: IoU {:.2}", start.iou(&truth));
    assert!(
        refined.iou(&truth) > 0.75 && off(&refined) < 0.08 * truth.side,
        "IoU {:.2}, centre {:.1} px off (start {:.1})",
        refined.iou(&truth),
        off(&refined),
        off(&start)
    );
}

/// DTW between two paths (rows of points), px.
fn dtw_px(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> f64 {
    let rows = |m: &nalgebra::DMatrix<f64>| (0..m.nrows()).flat_map(|i| [m[(i, 0)], m[(i, 1)]]).collect::<Vec<f64>>();
    let (fa, fb) = (rows(a), rows(b));
    metrics::dtw(metrics::Points::new(&fa, 2).unwrap(), metrics::Points::new(&fb, 2).unwrap(), &Default::default()).unwrap().px()
}

/// Table II's small test images: a 40 px s-MNIST patch pasted on a light 60 px background.
/// In a few, the locator's kept candidate holds part of the patch and the light frame beside
/// it, or the window search keeps a window around one loop of an 8; the network's path there
/// misses the digit (agreement under `LOW_AGREEMENT`, over 2 px off the true path). `trace`
/// then searches windows and keeps the best if it agrees better. Of these 400 images the kept
/// candidate misses 2, and 1 stays lost. Without that step both are lost, and with the
/// search's old overlap rule (IoU 0.3, which dropped the whole 8's window beside its loop's)
/// one more is.
#[test]
fn a_candidate_that_misses_the_digit_gives_way_to_the_window_search() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let solver = dmp::Solver::new(model.dmp.clone()).unwrap();
    let opts = synth::GenOptions { per_digit: 100, seed: 1, image_size: 60, ..synth::GenOptions::new(synth::DatasetKind::SmnistTsBg) };
    let ds = synth::generate(&opts, &|_| {}).unwrap();
    let (images, offsets) = (ds.u8(synth::Array::Images).unwrap(), ds.i32(synth::Array::Offsets).unwrap());
    let (mut missed, mut lost) = (Vec::new(), Vec::new());
    for i in 0..ds.len() {
        let gray = locate::Gray { width: 60, height: 60, data: images[i * 3600..(i + 1) * 3600].iter().map(|&v| v as f32 / 255.0).collect() };
        let mut truth = ds.path(i).unwrap();
        for k in 0..truth.nrows() {
            truth[(k, 0)] += offsets[2 * i] as f64;
            truth[(k, 1)] += offsets[2 * i + 1] as f64;
        }
        let opts = nets::TraceOptions { points: truth.nrows(), ..Default::default() };
        let scored = nets::score_candidates(&model, &solver, &gray, &opts).unwrap();
        let agreements: Vec<f64> = scored.iter().map(|s| s.agreement).collect();
        let logits: Option<Vec<f64>> = scored.iter().map(|s| s.logit).collect();
        let kept = &scored[choose(&agreements, logits.as_deref())];
        let mut before = kept.path.clone();
        for k in 0..before.nrows() {
            let p = kept.candidate.crop.to_image([before[(k, 0)], before[(k, 1)]], synth::PATCH);
            (before[(k, 0)], before[(k, 1)]) = (p[0], p[1]);
        }
        if kept.agreement < nets::LOW_AGREEMENT && dtw_px(&before, &truth) > 2.0 {
            missed.push(i);
        }
        if dtw_px(&nets::trace(&model, &gray, &opts).unwrap().path, &truth) > 2.0 {
            lost.push(i);
        }
    }
    assert!(missed.len() >= 2 && lost.len() <= 1, "{} of 400 missed by the kept candidate ({missed:?}), {} lost ({lost:?})", missed.len(), lost.len());
}

/// The single-digit search's windows (`nets::search_windows`, the crops `verifier
/// --mine-windows` learns from) on a ring touching a bright bar, which the locator merges into
/// one box: one of them frames the ring as the locator would cut it alone. A flat image has
/// no window the verifier accepts.
#[test]
fn the_search_windows_frame_a_digit_the_locator_merged_with_clutter() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let verifier = model.verifier.as_ref().unwrap();
    let (c, r) = ([70.0, 64.0], [11.0, 15.0]);
    let mut img = locate::Gray::new(140, 140, 0.1);
    for y in 0..140 {
        for x in 0..140 {
            let (u, v) = ((x as f64 + 0.5 - c[0]) / r[0], (y as f64 + 0.5 - c[1]) / r[1]);
            if ((u.hypot(v) - 1.0) * 14.0).abs() < 1.5 || ((82..86).contains(&x) && (20..120).contains(&y)) {
                img.set(x, y, 0.9);
            }
        }
    }
    let truth =
        locate::Crop::around(&locate::Found { bbox: [c[0] - r[0] - 1.5, c[1] - r[1] - 1.5, c[0] + r[0] + 1.5, c[1] + r[1] + 1.5], ink_pixels: 0, pieces: 1 });
    let found = locate::find_all(&img, &locate::LocateOptions::default(), 8).unwrap();
    assert!(found.iter().all(|f| f.bbox[2] > 84.0), "the locator has no box of the ring alone: {:?}", found.iter().map(|f| f.bbox).collect::<Vec<_>>());
    let windows = nets::search_windows(&img, nets::Polarity::LightStrokes, verifier).unwrap();
    let best = windows.iter().map(|w| w.crop.iou(&truth)).fold(0.0, f64::max);
    assert!(best >= 0.5, "best window IoU with the ring's crop {best:.2} of {} windows", windows.len());
    let flat = nets::search_windows(&locate::Gray::new(140, 140, 0.1), nets::Polarity::Auto, verifier).unwrap();
    assert!(flat.is_empty(), "{} windows on a flat image", flat.len());
}
