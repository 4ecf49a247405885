//! The application crate against independent truths: path documents of both versions, a
//! trajectory that lifts the pen exactly between strokes, and the shipped model on a digit
//! drawn from known strokes.

use im2path::{PathDocument, PredictOptions, Prediction, Predictor, Stroke, TrajectoryOptions};
use nalgebra::DMatrix;

/// A version 1 `path.json` (no version field), as `predict` wrote it before strokes.
const V1: &str = r#"{
  "image": "photo.png", "image_size": [120.0, 80.0], "downscale": 1.0, "inverted": true,
  "model": "models/vimednet-aldmp", "net": "vimednet", "head": "arc-length", "trained_on": "handwriting",
  "frame": "input-image pixels (x right, y down, origin at the top-left corner of the top-left pixel; pixel centres at +0.5)",
  "path_px": [[10.0, 20.0], [11.0, 21.5], [12.0, 23.0]],
  "localization": {"digit_logit": 2.0, "doubtful": false},
  "parameters": [1.0, 2.0], "snapped": true, "segments": 1,
  "dmp_config": DMP
}"#;

/// A version 2 `path.json` (one digit at the top level), as `predict` wrote it before numbers.
const V2: &str = r#"{
  "format": "im2path-path", "version": 2, "image": "seven.png", "image_size": [40, 40], "downscale": 1.0,
  "inverted": false, "model": "models/vimednet-pen", "frame": "crop", "label": null, "confidence": 0.9,
  "doubtful": false,
  "strokes": [{"path_px": [[1.0, 2.0], [3.0, 4.0]], "segments": [[0.5]]}, {"path_px": [[5.0, 6.0], [7.0, 8.0]], "segments": []}],
  "path_px": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]],
  "localization": {"bbox_px": [1.0, 2.0, 7.0, 8.0], "centre_px": [4.0, 5.0], "digit_size_px": 6.0, "crop_origin_px": [0.0, 0.0],
                   "crop_side_px": 10.0, "agreement": 0.5, "digit_logit": 2.2, "doubtful": false},
  "parameters": [1.0, 2.0, 3.0], "snapped": true, "dmp_config": DMP
}"#;

fn with_dmp(text: &str) -> String {
    text.replace("DMP", &serde_json::to_string(&dmp::Config::default()).unwrap())
}

#[test]
fn older_documents_are_read_as_one_digit_and_an_unknown_version_is_refused() {
    let doc = PathDocument::from_json(&with_dmp(V1)).unwrap();
    assert_eq!((doc.version, doc.digits.len()), (1, 1));
    let d = &doc.digits[0];
    assert_eq!(d.strokes.len(), 1);
    assert_eq!(d.strokes[0].path_px, vec![[10.0, 20.0], [11.0, 21.5], [12.0, 23.0]]);
    assert_eq!(d.path_px, d.strokes[0].path_px);
    assert_eq!((doc.image_size, d.ink, d.snapped, doc.frame), ([120, 80], nets::Ink::DarkInk, true, nets::Frame::Crop));
    assert!((d.confidence.unwrap() - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-12);
    assert_eq!(doc.dmp_config, dmp::Config::default());

    let v2 = PathDocument::from_json(&with_dmp(V2)).unwrap();
    assert_eq!((v2.version, v2.digits.len(), v2.text.as_str()), (2, 1, "?"));
    let d = &v2.digits[0];
    assert_eq!((d.strokes.len(), d.strokes[0].segments.clone(), d.bbox_px), (2, vec![vec![0.5]], Some([1.0, 2.0, 7.0, 8.0])));
    assert_eq!((d.parameters.clone(), d.confidence, d.label), (vec![1.0, 2.0, 3.0], Some(0.9), None));

    assert_eq!(d.ink, nets::Ink::LightStrokes, "inverted: false");

    // Version 4 round-trips through its own JSON; version 3 said `inverted` where 4 says
    // `ink`; another version is refused by number.
    let mut v4: serde_json::Value = serde_json::from_str(&v2.to_json()).unwrap();
    v4["version"] = serde_json::json!(4);
    assert_eq!(v4["digits"][0]["ink"], "light-strokes");
    let again = PathDocument::from_json(&v4.to_string()).unwrap();
    assert_eq!(again.digits, v2.digits);
    let mut v3 = v4.clone();
    v3["version"] = serde_json::json!(3);
    for (inverted, ink) in [(true, nets::Ink::DarkInk), (false, nets::Ink::LightStrokes)] {
        let digit = v3["digits"][0].as_object_mut().unwrap();
        digit.remove("ink");
        digit.insert("inverted".into(), inverted.into());
        assert_eq!(PathDocument::from_json(&v3.to_string()).unwrap().digits[0].ink, ink);
    }
    v3["version"] = serde_json::json!(9);
    let err = PathDocument::from_json(&v3.to_string()).unwrap_err().to_string();
    assert!(err.contains("version 9"), "{err}");
    assert!(PathDocument::from_json("{\"image\": 1}").is_err());
}

/// A straight AL-DMP from `a` to `b`, and its points.
fn line(solver: &dmp::Solver, a: [f64; 2], b: [f64; 2]) -> (dmp::AlDmp, DMatrix<f64>) {
    let pts = dmp::path::points_from_rows(&(0..=60).map(|i| i as f64 / 60.0).map(|t| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]).collect::<Vec<_>>());
    (dmp::AlDmp::fit_path_optimal(solver, &pts).unwrap(), pts)
}

#[test]
fn the_trajectory_lifts_the_pen_between_strokes_and_not_at_a_corner() {
    // A 7 of two strokes: bar and leg (one stroke, a corner), then the crossbar.
    let solver = dmp::Solver::new(dmp::Config::default()).unwrap();
    let (bar, p1) = line(&solver, [10.0, 8.0], [28.0, 8.0]);
    let (leg, p2) = line(&solver, [28.0, 8.0], [16.0, 32.0]);
    let (cross, p3) = line(&solver, [15.0, 20.0], [26.0, 20.0]);
    let traced = nets::Traced {
        params: Vec::new(),
        path: p1.clone(),
        frame: nets::Frame::Crop,
        found: None,
        crop: None,
        agreement: None,
        ink: nets::Ink::LightStrokes,
        digit_logit: None,
        snapped: false,
    };
    let strokes = vec![Stroke { path_px: p1, segments: vec![bar, leg] }, Stroke { path_px: p3.clone(), segments: vec![cross] }];
    let prediction = Prediction { traced, strokes, path_px: p2, input_scale: 1.0, dmp: dmp::Config::default(), pen_lift_gap_px: 1.5, label: None };
    let opts = TrajectoryOptions::default();
    let (t, _) = prediction.trajectory(&opts).unwrap();
    // Runs of pen-down samples: exactly two (the first stroke across its corner, then the
    // crossbar), so the pen lifts once.
    let runs = t.pen_down.windows(2).filter(|w| !w[0] && w[1]).count() + usize::from(t.pen_down[0]);
    assert_eq!(runs, 2, "pen down twice");
    // The last pen-down run is the crossbar: on the plane (x right, y down the image is −y of
    // the table) at 2 mm per px, from (15, 20) to (26, 20).
    let last_down: Vec<usize> = (0..t.len()).filter(|&i| t.pen_down[i]).collect();
    let i = *last_down.last().unwrap();
    let plane = robot::WritingPlane { scale: opts.metres_per_px, ..robot::WritingPlane::default() };
    let expect = [plane.origin[0] + 26.0 * opts.metres_per_px, plane.origin[1] - 20.0 * opts.metres_per_px];
    assert!(
        (t.position[(i, 0)] - expect[0]).abs() < 1e-4 && (t.position[(i, 1)] - expect[1]).abs() < 1e-4,
        "ends at ({}, {})",
        t.position[(i, 0)],
        t.position[(i, 1)]
    );
    // Bad options are one clear error naming the option.
    let err = prediction.trajectory(&TrajectoryOptions { dt: 0.0, ..opts }).unwrap_err().to_string();
    assert!(err.contains("controller step"), "{err}");
}

#[test]
fn the_shipped_model_writes_a_two_stroke_seven_in_two_strokes_from_where_the_writer_started() {
    // A 7 as most writers draw it: the bar and the leg in one stroke, then the crossbar.
    let digit = synth::pen::PenDigit {
        writer: "000".into(),
        instance: 0,
        label: 7,
        strokes: vec![vec![[0.30, 0.20], [0.50, 0.20], [0.70, 0.21], [0.62, 0.40], [0.55, 0.60], [0.48, 0.80]], vec![[0.45, 0.50], [0.55, 0.50], [0.68, 0.50]]],
    };
    let shown = synth::pen::render(&digit, synth::pen::Rendering::Plain40, 1).unwrap();
    let predictor = Predictor::load(None).unwrap();
    let p = predictor.predict(&shown.image, &PredictOptions::default()).unwrap();
    assert_eq!(p.strokes.len(), 2, "two strokes");
    let start = (p.strokes[0].path_px.row(0) - shown.strokes[0].row(0)).norm();
    assert!(start < 2.0, "the first stroke starts {start:.2} px from the writer's start");
    let second = (p.strokes[1].path_px.row(0) - shown.strokes[1].row(0)).norm();
    assert!(second < 3.0, "the crossbar starts {second:.2} px from the writer's");
}

#[test]
fn a_jpeg_cut_off_halfway_is_one_error_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("im2path-jpeg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let img = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([((x * 3 + y * 5) % 256) as u8]));
    let whole = dir.join("whole.jpg");
    img.save(&whole).unwrap();
    let loaded = im2path::load_image(&whole).unwrap();
    assert_eq!((loaded.gray.width, loaded.gray.height, loaded.scale), (64, 48, 1.0));
    // Bytes after the end of the image (as some phones append) are not a truncation.
    let mut bytes = std::fs::read(&whole).unwrap();
    let appended = dir.join("appended.jpg");
    std::fs::write(&appended, [bytes.as_slice(), b"trailing data"].concat()).unwrap();
    assert!(im2path::load_image(&appended).is_ok());
    bytes.truncate(bytes.len() / 2);
    let cut = dir.join("cut.jpg");
    std::fs::write(&cut, &bytes).unwrap();
    let err = im2path::load_image(&cut).unwrap_err().to_string();
    assert!(err.contains("cut.jpg") && err.contains("truncated"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A colour JPEG reads as its encoded luma: Rec. 601 Y of the RGB the image crate decodes
/// (within the rounding of the two conversions), at full size and, over `nets::MAX_PIXELS`,
/// downscaled with the scale recorded.
#[test]
fn a_colour_jpeg_reads_as_its_luma_and_a_large_one_is_downscaled() {
    let dir = std::env::temp_dir().join(format!("im2path-luma-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Smooth and unsaturated: the chroma the JPEG subsamples is then restored nearly exactly,
    // and no channel clips.
    let colour = |w: u32, h: u32| {
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(60 + x * 120 / w) as u8, (70 + y * 110 / h) as u8, (90 + (x + y) * 60 / (w + h)) as u8]))
    };
    let small = dir.join("small.jpg");
    colour(96, 64).save(&small).unwrap();
    let loaded = im2path::load_image(&small).unwrap();
    let rgb = image::open(&small).unwrap().to_rgb8();
    let worst = rgb
        .enumerate_pixels()
        .map(|(x, y, p)| {
            let y601 = (0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64) / 255.0;
            (loaded.gray.get(x as usize, y as usize) as f64 - y601).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst <= 2.5 / 255.0, "gray differs from the RGB's Rec. 601 luma by {:.1} levels", worst * 255.0);
    let large = dir.join("large.jpg");
    let (w, h) = (2600u32, 2000u32);
    colour(w, h).save(&large).unwrap();
    let loaded = im2path::load_image(&large).unwrap();
    assert!(loaded.gray.width * loaded.gray.height <= nets::MAX_PIXELS && loaded.gray.width * loaded.gray.height > nets::MAX_PIXELS * 99 / 100);
    assert!((loaded.scale - loaded.gray.width as f64 / w as f64).abs() < 1e-12 && loaded.original == (w, h));
    assert!(loaded.gray.data.iter().all(|v| (0.0..=1.0).contains(v)));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A large JPEG read at the search's size is decoded at a reduced size in the DCT domain
/// (`load_image_within`: a quarter of its sides for both photos here, the smallest eighth that
/// covers 640×480-ish) and averaged down the rest of the way. Against the full decode (the
/// image crate's) box-averaged to that quarter size and then down the same way, it is within
/// a level or two everywhere, the sharp edges of its rings included; against the full decode
/// averaged straight down, within half a level on average (the two-stage average only softens
/// hard edges by a fraction of a pixel).
#[test]
fn a_large_jpeg_decoded_at_a_reduced_scale_matches_the_full_decode_averaged_down() {
    let dir = std::env::temp_dir().join(format!("im2path-reduced-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (w, h) in [(2560u32, 1920u32), (3000, 2000)] {
        // Hard-edged dark rings of several sizes on a graded sheet.
        let ring = |x: f64, y: f64| {
            (0..6)
                .any(|k| (((x - 300.0 - 380.0 * k as f64).powi(2) + (y - 0.4 * h as f64).powi(2)).sqrt() - 60.0 - 20.0 * k as f64).abs() < 6.0 + 3.0 * k as f64)
        };
        let sheet = image::GrayImage::from_fn(w, h, |x, y| image::Luma([if ring(x as f64, y as f64) { 30 } else { (200 - 60 * y / h + 30 * x / w) as u8 }]));
        let path = dir.join(format!("large-{w}.jpg"));
        sheet.save(&path).unwrap();
        let loaded = im2path::load_image_within(&path, im2path::SEARCH_PIXELS).unwrap();
        let (to, size, quarter) = ((loaded.gray.width, loaded.gray.height), (w as usize, h as usize), (w as usize / 4, h as usize / 4));
        assert!(to.0 * to.1 <= im2path::SEARCH_PIXELS && to.0 * to.1 > im2path::SEARCH_PIXELS * 98 / 100 && loaded.original == (w, h));
        assert!(quarter.0 >= to.0 && w as usize / 8 < to.0, "a quarter is the smallest eighth covering {to:?}");
        let full = image::open(&path).unwrap().to_luma8();
        let levels = |g: &locate::Gray| g.data.iter().zip(&loaded.gray.data).map(|(&t, &v)| (v * 255.0 - t).abs()).collect::<Vec<f32>>();
        let two_stage = locate::area_average(&locate::area_average(full.as_raw(), size, quarter).unwrap().data, quarter, to).unwrap();
        let worst = levels(&two_stage).into_iter().fold(0.0, f32::max);
        assert!(worst < 2.0, "{w}×{h} read at {to:?}: {worst:.1} levels off the quarter-size box average at worst");
        let direct = levels(&locate::area_average(full.as_raw(), size, to).unwrap());
        let mean = direct.iter().sum::<f32>() / direct.len() as f32;
        assert!(mean < 0.5, "{w}×{h} read at {to:?}: {mean:.2} levels off the direct average on average");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Three rings ("000") of known centres, dark ink on a lit sheet: all three are found, in
/// reading order, each traced on its own ring; one trajectory writes them with the pen lifted
/// between them; the document lists them in the same order.
#[test]
fn a_number_of_three_rings_is_read_left_to_right_and_written_in_one_trajectory() {
    let reading = three_rings(1.0);
    assert_eq!(reading.input_scale, 1.0, "read at its own size");
    let opts = TrajectoryOptions::default();
    let (t, _) = reading.trajectory(&opts).unwrap();
    // Sample by sample within the limits: writing at --max-speed / --max-accel (the segments'
    // peaks are found on a dense grid, so 1 % is left for the peak between its points), the
    // pen-up moves between the rings, 50 px = 10 cm apart, at the travel limits.
    for i in 0..t.len() {
        let (v, a) = (t.velocity.row(i).norm(), t.acceleration.row(i).norm());
        let (vmax, amax) = if t.pen_down[i] { (opts.max_speed, opts.max_accel) } else { (opts.travel_speed, opts.travel_accel) };
        assert!(v <= vmax * 1.01 && a <= amax * 1.01, "sample {i} (pen down: {}): {v:.4} m/s, {a:.4} m/s²", t.pen_down[i]);
    }
    let fastest_up = (0..t.len()).filter(|&i| !t.pen_down[i]).map(|i| t.velocity.row(i).norm()).fold(0.0, f64::max);
    assert!(fastest_up > opts.max_speed, "the pen travels faster than it writes: {fastest_up} m/s");
    let (low, _) = reading.trajectory(&TrajectoryOptions { lift_height: 0.005, ..opts.clone() }).unwrap();
    let top = (0..low.len()).map(|i| low.position[(i, 2)]).fold(f64::NEG_INFINITY, f64::max);
    assert!((top - 0.005).abs() < 1e-12 && low.duration() < t.duration(), "lifted {top} m, {} s against {} s", low.duration(), t.duration());
    let runs = t.pen_down.windows(2).filter(|w| !w[0] && w[1]).count() + usize::from(t.pen_down[0]);
    let strokes: usize = reading.digits.iter().map(|d| d.strokes.len()).sum();
    assert_eq!(runs, strokes, "the pen goes down once per stroke, {strokes} in all");
    let doc = PathDocument::new(&reading, "rings.png", [220, 120], "shipped", im2path::MIN_LABEL_PROBABILITY);
    let xs: Vec<f64> = doc.digits.iter().map(|d| d.bbox_px.unwrap()[0]).collect();
    assert!(xs.windows(2).all(|p| p[0] < p[1]), "left to right: {xs:?}");
    assert_eq!(doc.text.chars().count(), 3);
    assert!(doc.note.is_none());
}

/// The same three rings four times as large (880 × 480, over `SEARCH_PIXELS`): read
/// downscaled, and traced on their rings in the image's own pixels.
#[test]
fn a_large_photo_is_read_downscaled_and_its_paths_come_back_in_its_own_pixels() {
    let reading = three_rings(4.0);
    let expected = ((im2path::SEARCH_PIXELS as f64 / (880.0 * 480.0)).sqrt() * 880.0).floor() / 880.0;
    assert!((reading.input_scale - expected).abs() < 1e-12, "read at ×{} (expected ×{expected})", reading.input_scale);
}

/// Reads three rings drawn at `scale` times 220 × 120 and checks each digit is traced on its
/// own ring, within 2 px at scale 1 (and `scale` times that), in reading order.
fn three_rings(scale: f64) -> im2path::Reading {
    let centres = [(60.0f64, 60.0f64), (110.0, 58.0), (160.0, 62.0)].map(|(x, y)| (x * scale, y * scale));
    let (a, b) = (11.0 * scale, 16.0 * scale);
    let off_ring = |x: f64, y: f64, (cx, cy): (f64, f64)| ((((x - cx) / a).powi(2) + ((y - cy) / b).powi(2)).sqrt() - 1.0).abs() * a.min(b);
    let on_ring = |x: f64, y: f64| centres.iter().any(|&c| off_ring(x, y, c) < 1.4 * scale);
    let (w, h) = ((220.0 * scale) as usize, (120.0 * scale) as usize);
    let data: Vec<f32> = (0..w * h)
        .map(|i| ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5))
        .map(|(x, y)| if on_ring(x, y) { 0.15 } else { 0.9 - 0.1 * x / w as f64 } as f32)
        .collect();
    let image = locate::Gray { width: w, height: h, data };
    let predictor = Predictor::load(None).unwrap();
    let reading = predictor.read(&image, &im2path::ReadOptions::default()).unwrap();
    assert_eq!(reading.digits.len(), 3, "three rings, three digits");
    for (d, &c) in reading.digits.iter().zip(&centres) {
        let path = &d.path_px;
        let worst = (0..path.nrows()).map(|i| off_ring(path[(i, 0)], path[(i, 1)], c)).fold(0.0, f64::max);
        assert!(worst < 2.0 * scale, "the digit at {c:?} is traced {worst:.2} px off its ring");
        assert_eq!(d.traced.ink, nets::Ink::DarkInk);
    }
    reading
}

/// A blank sheet: no digit, no error, and the document says so.
#[test]
fn a_blank_image_reads_as_no_digit_with_a_note() {
    let image = locate::Gray::new(120, 90, 0.8);
    let predictor = Predictor::load(None).unwrap();
    let reading = predictor.read(&image, &im2path::ReadOptions::default()).unwrap();
    assert!(reading.digits.is_empty());
    let doc = PathDocument::new(&reading, "blank.png", [120, 90], "shipped", im2path::MIN_LABEL_PROBABILITY);
    assert!(doc.note.unwrap().contains("no digit found") && doc.text.is_empty());
    assert!(reading.trajectory(&TrajectoryOptions::default()).is_err());
}

/// The shipped model folders, from this crate's directory.
fn shipped() -> Vec<std::path::PathBuf> {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut dirs: Vec<_> = std::fs::read_dir(&models).unwrap().map(|e| e.unwrap().path()).filter(|p| p.join("model.json").is_file()).collect();
    dirs.sort();
    dirs
}

#[test]
fn every_shipped_model_card_reads_and_a_version_1_card_reads_the_same() {
    let dirs = shipped();
    assert!(dirs.len() >= 3, "{dirs:?}");
    for dir in dirs {
        let card = im2path::ModelCard::read(&dir).unwrap().unwrap();
        assert_eq!(card.format_version, im2path::MODEL_CARD_VERSION, "{}", dir.display());
        assert_eq!(card.name.as_deref(), dir.file_name().and_then(|n| n.to_str()));
        // The weights' own metadata agrees with the card (an independent record of the run).
        let model = nets::Model::load(&dir, nets::Checkpoint::Best, &candle_core::Device::Cpu).unwrap();
        assert_eq!((&card.dataset.hash, &card.train, card.parameters), (&model.dataset_hash, &model.train, model.net.parameter_count()));
        // Version 1 is this layout without the field: read as version 1, every field kept.
        let text = std::fs::read_to_string(dir.join("model.json")).unwrap();
        let mut v1: serde_json::Value = serde_json::from_str(&text).unwrap();
        v1.as_object_mut().unwrap().remove("format_version");
        let old = im2path::ModelCard::parse(&v1.to_string()).unwrap();
        assert_eq!(old.format_version, 1);
        assert_eq!(im2path::ModelCard { format_version: card.format_version, ..old.clone() }, card);
        // Written again, a card reads back equal at the current version.
        assert_eq!(im2path::ModelCard::parse(&old.to_json()).unwrap(), card);
        assert!(card.dataset.manifest().is_ok(), "{}: the training manifest reads", dir.display());
    }
}

#[test]
fn a_card_of_another_format_or_a_later_version_is_refused_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("im2path-card-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert!(im2path::ModelCard::read(&dir).unwrap().is_none(), "a folder with no card (a run) has none");
    let card = im2path::ModelCard::read(&shipped()[0]).unwrap().unwrap();
    let mut later: serde_json::Value = serde_json::from_str(&card.to_json()).unwrap();
    later["format_version"] = (im2path::MODEL_CARD_VERSION + 1).into();
    let mut other = later.clone();
    other["format_version"] = 2.into();
    other["format"] = "im2path-path".into();
    for (text, want) in [(later.to_string(), "format_version 3"), (other.to_string(), "im2path-path"), ("{\"format\": \"im2path-model\", ".to_string(), "EOF")]
    {
        std::fs::write(dir.join("model.json"), &text).unwrap();
        let e = im2path::ModelCard::read(&dir).unwrap_err().to_string();
        assert!(e.contains("model.json") && e.contains(want), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A dark ring on a small lit sheet inside a dark photo whose light bars run off the frame at
/// its bottom, with the photo showing in the bands right above the ring: the ring is read,
/// alone, as dark ink, on its ink. (`nets::every`'s unit tests hold each rule of the search.)
#[test]
fn a_ring_on_a_small_sheet_in_a_busy_photo_is_read_alone_and_dark() {
    let (w, h) = (200usize, 200usize);
    let (cx, cy, a, b) = (100.0f64, 68.0f64, 9.0f64, 13.0f64);
    let ring = |x: f64, y: f64| ((((x - cx) / a).powi(2) + ((y - cy) / b).powi(2)).sqrt() - 1.0).abs() * a.min(b) < 1.3;
    let sheet = |x: f64, y: f64| (70.0..130.0).contains(&x) && (46.0..100.0).contains(&y);
    let bar = |x: f64, y: f64| y > 150.0 && ((30.0..36.0).contains(&x) || (150.0..157.0).contains(&x));
    let data: Vec<f32> = (0..w * h)
        .map(|i| ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5))
        .map(|(x, y)| match () {
            _ if sheet(x, y) && ring(x, y) => 0.12,
            _ if sheet(x, y) => 0.9 - 0.1 * (x - 70.0) / 60.0,
            _ if bar(x, y) => 0.95,
            _ => 0.2 + 0.05 * ((x * 0.3).sin() * (y * 0.2).cos()),
        } as f32)
        .collect();
    let image = locate::Gray { width: w, height: h, data };
    let predictor = Predictor::load(None).unwrap();
    let reading = predictor.read(&image, &im2path::ReadOptions::default()).unwrap();
    assert_eq!(reading.digits.len(), 1, "one ring, one digit");
    let d = &reading.digits[0];
    assert_eq!(d.traced.ink, nets::Ink::DarkInk);
    let path = &d.path_px;
    let worst =
        (0..path.nrows()).map(|i| ((((path[(i, 0)] - cx) / a).powi(2) + ((path[(i, 1)] - cy) / b).powi(2)).sqrt() - 1.0).abs() * a.min(b)).fold(0.0, f64::max);
    assert!(worst < 2.0, "the ring is traced {worst:.2} px off");
}

/// [`PredictOptions::reframe`] (`nets::Reframe`), against the ink itself: two real MNIST
/// digits of the tuning part of `eval --real` (`data/mnist-check`, 0 #10, thick and slanted,
/// and 8 #22), each scaled to a black 40 px square inside a dim (0.1) 60 px image. Read once,
/// the default model traces part of each as a knot (the ink's mean distance to the path, its
/// coverage, 3.7 and 3.0 px); read again, each is traced whole, near the 1 px a path along the
/// stroke's middle gets. A model trained on generated digits reads its crop once either way.
#[test]
fn a_digit_traced_as_a_knot_is_traced_whole_when_read_again() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let pen = Predictor::load(None).unwrap();
    let generated = Predictor::load(Some(&root.join("models/vimednet-aldmp"))).unwrap();
    let once_opts = PredictOptions { reframe: nets::Reframe::Never, ..PredictOptions::default() };
    let png = image::open(root.join("data/mnist-check/digits.png")).unwrap().to_luma8();
    for (d, k, once_over, again_under) in [(0u32, 10u32, 3.0, 1.3), (8, 22, 2.5, 1.8)] {
        let mut cell = locate::Gray::new(28, 28, 0.0);
        (0..28).for_each(|y| (0..28).for_each(|x| cell.set(x, y, png.get_pixel(k * 28 + x as u32, d * 28 + y as u32)[0] as f32 / 255.0)));
        let digit = locate::Crop { origin: [0.0, 0.0], side: 28.0 }.sample(&cell, 40);
        let mut img = locate::Gray::new(60, 60, 0.1);
        (0..40).for_each(|y| (0..40).for_each(|x| img.set(x + 10, y + 10, digit.get(x, y))));
        let ink: Vec<[f64; 2]> = (0..img.data.len()).filter(|&i| img.data[i] >= 0.5).map(|i| [(i % 60) as f64 + 0.5, (i / 60) as f64 + 0.5]).collect();
        let coverage = |p: &Prediction| {
            let nearest = |q: &[f64; 2]| (0..p.path_px.nrows()).map(|i| (p.path_px[(i, 0)] - q[0]).hypot(p.path_px[(i, 1)] - q[1])).fold(f64::MAX, f64::min);
            ink.iter().map(nearest).sum::<f64>() / ink.len() as f64
        };
        let once = pen.predict(&img, &once_opts).unwrap();
        let again = pen.predict(&img, &PredictOptions::default()).unwrap();
        assert!(coverage(&once) > once_over, "{d} #{k} read once covers its ink at {:.2} px", coverage(&once));
        assert!(coverage(&again) < again_under, "{d} #{k} read again covers its ink at {:.2} px", coverage(&again));
        assert!(again.traced.agreement > once.traced.agreement);
        let by_model = generated.predict(&img, &PredictOptions::default()).unwrap();
        let never = generated.predict(&img, &once_opts).unwrap();
        assert_eq!(by_model.traced.params, never.traced.params, "a generated-digit model reads once");
    }
}
