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

fn v1() -> String {
    V1.replace("DMP", &serde_json::to_string(&dmp::Config::default()).unwrap())
}

#[test]
fn a_version_1_document_is_read_as_one_stroke_and_an_unknown_version_is_refused() {
    let doc = PathDocument::from_json(&v1()).unwrap();
    assert_eq!(doc.version, 1);
    assert_eq!(doc.strokes.len(), 1);
    assert_eq!(doc.strokes[0].path_px, vec![[10.0, 20.0], [11.0, 21.5], [12.0, 23.0]]);
    assert_eq!(doc.path_px, doc.strokes[0].path_px);
    assert_eq!((doc.image_size, doc.inverted, doc.snapped, doc.frame), ([120, 80], true, true, nets::Frame::Crop));
    assert!((doc.confidence.unwrap() - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-12);
    assert_eq!(doc.dmp_config, dmp::Config::default());

    let mut v2: serde_json::Value = serde_json::from_str(&doc.to_json()).unwrap();
    assert_eq!(v2["version"], 1, "an upgraded document keeps the version it was read from");
    v2["version"] = serde_json::json!(2);
    let again = PathDocument::from_json(&v2.to_string()).unwrap();
    assert_eq!(again.strokes, doc.strokes);
    v2["version"] = serde_json::json!(9);
    let err = PathDocument::from_json(&v2.to_string()).unwrap_err().to_string();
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
        inverted: false,
        digit_logit: None,
        snapped: false,
    };
    let strokes = vec![Stroke { path_px: p1, segments: vec![bar, leg] }, Stroke { path_px: p3.clone(), segments: vec![cross] }];
    let prediction = Prediction { traced, strokes, path_px: p2, input_scale: 1.0, dmp: dmp::Config::default(), pen_lift_gap_px: 1.5 };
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
