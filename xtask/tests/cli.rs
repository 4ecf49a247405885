//! The command line as a user meets it: bad arguments fail with one clear line and write nothing.

use std::process::Command;

fn xtask(args: &[&str], dir: &std::path::Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).current_dir(dir).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// [`xtask`] that must succeed; its stdout.
fn xtask_ok(args: &[&str], dir: &std::path::Path) -> String {
    let (ok, stdout, stderr) = xtask(args, dir);
    assert!(ok, "{args:?}: {stdout}\n{stderr}");
    stdout
}

/// An empty scratch folder of this test process.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("im2path-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn gen_data_rejects_bad_arguments_without_writing() {
    let dir = std::env::temp_dir().join(format!("im2path-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let cases: [(&[&str], &str); 10] = [
        (&["gen-data", "--sizes", "60"], "always 40×40"),
        (&["gen-data", "--image-size", "120"], "always 40×40"),
        (&["gen-data", "--digits", "0,0"], "lists 0 twice"),
        (&["gen-data", "--dataset", "smnist-bg", "--image-size", "100000"], "over the limit"),
        (&["gen-data", "--threads", "100000"], "four per core"),
        (&["gen-data", "--threads", "0"], "--threads 0"),
        (&["gen-data", "--digits", "0,12"], "unknown digit 12"),
        (&["gen-data", "--per-digit", "0"], "--per-digit"),
        (&["gen-data", "--dataset", "smnist-bg", "--backgrounds", "empty"], "at least 2 are needed"),
        (&["gen-data", "--dataset", "smnist-bg", "--backgrounds", "missing"], "missing"),
    ];
    for (args, needle) in cases {
        let (ok, _, stderr) = xtask(args, &dir);
        assert!(!ok, "{args:?} must fail");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: one error line, got {stderr:?}");
        assert!(lines[0].contains(needle), "{args:?}: {stderr:?}");
    }
    // A value outside a typed flag's list is clap's: exit code 2, naming the possible values.
    let out = Command::new(env!("CARGO_BIN_EXE_xtask")).args(["gen-data", "--dataset", "mnist"]).current_dir(&dir).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("invalid value 'mnist'") && stderr.contains("smnist-ts-bg"), "{stderr}");
    assert!(!dir.join("datasets").exists(), "nothing may be written");

    // A small real run, then the same again without --force is refused.
    let (ok, stdout, stderr) = xtask(&["gen-data", "--per-digit", "2", "--out", "ds"], &dir);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("wrote ds (8 samples)"), "{stdout}");
    let (ok, _, stderr) = xtask(&["gen-data", "--per-digit", "2", "--out", "ds"], &dir);
    assert!(!ok && stderr.contains("--force"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The table file with the wall times taken out (the only field that differs between runs).
fn table_without_times(path: &std::path::Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for row in v["rows"].as_array_mut().unwrap() {
        row.as_object_mut().unwrap().remove("train_seconds");
    }
    v
}

const TINY_ROWS: &str = "t1-imednet-aldmp-path,t1-cimednet-dmp-param,t2-vimednet-80-aldmp-path-ts";

#[test]
fn reproduce_writes_both_tables_and_a_killed_run_resumes_to_the_same_tables() {
    let dir = std::env::temp_dir().join(format!("im2path-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let args = |root: &str, results: &str| -> Vec<String> {
        ["reproduce", "--scale", "tiny", "--only", TINY_ROWS, "--root", root, "--results", results].map(String::from).to_vec()
    };
    let (ok, stdout, stderr) = xtask(&args("a", "res-a").iter().map(String::as_str).collect::<Vec<_>>(), &dir);
    assert!(ok, "{stdout}\n{stderr}");
    for table in [1, 2] {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(format!("res-a/table{table}.json"))).unwrap()).unwrap();
        assert!(v["command"].as_str().unwrap().contains("cargo xtask reproduce"));
        assert!(v["machine"].as_str().unwrap().contains("cores"));
        let rows = v["rows"].as_array().unwrap();
        assert_eq!(rows.len(), if table == 1 { 2 } else { 6 }, "table {table}: {rows:?}");
        for r in rows {
            for key in ["id", "table", "net", "head", "loss", "ts", "train_size", "test_size", "scale", "recipe", "epochs", "train_seconds", "dtw_px", "paper"]
            {
                assert!(r.get(key).is_some(), "table {table} row lacks {key}: {r}");
            }
            assert!(r["dtw_px"]["mean"].as_f64().unwrap().is_finite() && r["dtw_px"]["n"].as_u64().unwrap() > 0);
            assert_eq!(r["scale"], "tiny");
        }
        assert!(std::fs::read_to_string(dir.join(format!("res-a/table{table}.md"))).unwrap().contains("| paper |") || table == 2);
    }
    let t1: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("res-a/table1.json")).unwrap()).unwrap();
    let param = t1["rows"].as_array().unwrap().iter().find(|r| r["loss"] == "param").unwrap();
    assert!(param["eq24"]["raw"].as_f64().unwrap() > param["eq24"]["standardized"].as_f64().unwrap(), "raw eq 24 is on unscaled weights: {param}");
    assert_eq!(t1["rows"][0]["paper"]["mean"], 0.059);
    assert!(dir.join("res-a/fig3_tiny.png").exists());

    // The same rows again, killed as soon as the first checkpoint exists, then rerun.
    let mut child =
        std::process::Command::new(env!("CARGO_BIN_EXE_xtask")).args(args("b", "res-b")).current_dir(&dir).stdout(std::process::Stdio::null()).spawn().unwrap();
    let first = dir.join("b/tiny/t1-imednet-aldmp-path/last.safetensors");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while !first.exists() && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let (ok, stdout, stderr) = xtask(&args("b", "res-b").iter().map(String::as_str).collect::<Vec<_>>(), &dir);
    assert!(ok, "{stdout}\n{stderr}");
    for table in [1, 2] {
        let name = format!("table{table}.json");
        assert_eq!(table_without_times(&dir.join("res-a").join(&name)), table_without_times(&dir.join("res-b").join(&name)), "{name}");
    }
    // A finished reproduction reruns in no time: every row is skipped.
    let (ok, stdout, _) = xtask(&args("b", "res-b").iter().map(String::as_str).collect::<Vec<_>>(), &dir);
    assert!(ok && !stdout.contains("epoch"), "{stdout}");

    // A budget of one epoch, then the budget lifted: the row trains on from its checkpoint to
    // the uncapped run's cell; the tables mark it while it stops at a cap before early stopping.
    let row = "t1-imednet-aldmp-path";
    let capped = |extra: &[&str]| {
        let mut a = vec!["reproduce", "--scale", "tiny", "--only", row, "--root", "c", "--results", "res-c"];
        a.extend_from_slice(extra);
        let (ok, stdout, stderr) = xtask(&a, &dir);
        assert!(ok, "{a:?}: {stdout}\n{stderr}");
        let table = table_without_times(&dir.join("res-c/table1.json"));
        let cell = table["rows"].as_array().unwrap().iter().find(|r| r["id"] == row).unwrap().clone();
        (stdout, cell, std::fs::read_to_string(dir.join("res-c/table1.md")).unwrap())
    };
    let (_, cell, md) = capped(&["--max-epochs", "1"]);
    assert_eq!((cell["epochs"].as_u64(), cell["epoch_cap"].as_u64()), (Some(1), Some(1)), "{cell}");
    assert!(md.contains("‡ N: stopped after N epochs at an epoch cap"), "{md}");
    let (stdout, cell, md) = capped(&[]);
    assert!(stdout.contains("capped at 1 epochs; training on to 2"), "{stdout}");
    let uncapped = table_without_times(&dir.join("res-a/table1.json"));
    assert_eq!(&cell, uncapped["rows"].as_array().unwrap().iter().find(|r| r["id"] == row).unwrap());
    // Trained on to the tiny scale's own cap of 2 epochs without early stopping: still marked.
    assert_eq!((cell["epochs"].as_u64(), cell["early_stopped"].as_bool()), (Some(2), Some(false)), "{cell}");
    assert!(md.contains("‡ N: stopped after N epochs at an epoch cap"), "{md}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reproduce_rejects_unknown_rows_and_scales() {
    let dir = std::env::temp_dir();
    for (args, needle) in [
        (&["reproduce", "--only", "t9-nothing"][..], "no row"),
        (&["reproduce", "--scale", "huge"][..], "invalid value 'huge' for '--scale"),
        (&["reproduce", "--table", "3"][..], "invalid value '3' for '--table"),
        (&["reproduce", "--max-epochs", "0"][..], "at least one epoch"),
        (&["reproduce", "--max-epochs", "5", "--recipe", "ours"][..], "--max-epochs is for --recipe paper"),
    ] {
        let (ok, _, stderr) = xtask(args, &dir);
        assert!(!ok && stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[test]
fn predict_gives_one_line_per_bad_file_or_option_and_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("im2path-predict-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        let (ok, stdout, stderr) = xtask(args, &dir);
        assert!(ok, "{args:?}: {stdout}\n{stderr}");
    };
    run(&["gen-data", "--per-digit", "6", "--out", "ds"]);
    run(&["train", "--net", "vimednet", "--dataset", "ds", "--out", "run", "--epochs", "1"]);
    // Inputs: a good image as PNG and as a JPEG named .png (the format is read from the
    // content), an RGBA one, then the bad ones.
    let digit = image::GrayImage::from_fn(60, 60, |x, y| image::Luma([if (x as i32 - 30).pow(2) + (y as i32 - 30).pow(2) < 100 { 255 } else { 0 }]));
    digit.save(dir.join("good.png")).unwrap();
    image::DynamicImage::ImageLuma8(digit.clone()).to_rgb8().save_with_format(dir.join("jpeg.png"), image::ImageFormat::Jpeg).unwrap();
    image::DynamicImage::ImageLuma8(digit).to_rgba8().save(dir.join("rgba.png")).unwrap();
    std::fs::write(dir.join("empty.png"), b"").unwrap();
    std::fs::write(dir.join("text.png"), b"not an image at all").unwrap();
    let good = std::fs::read(dir.join("good.png")).unwrap();
    std::fs::write(dir.join("truncated.png"), &good[..good.len() / 2]).unwrap();
    image::GrayImage::new(100, 10).save(dir.join("small.png")).unwrap();
    image::GrayImage::new(3000, 3000).save(dir.join("large.png")).unwrap();
    std::fs::write(dir.join("huge.png"), png_header_only(100_000, 100_000)).unwrap();
    for name in ["good.png", "jpeg.png", "rgba.png"] {
        run(&["predict", "--run", "run", "--image", name, "--out", &format!("out-{name}")]);
        let stem = name.trim_end_matches(".png");
        assert!(dir.join(format!("out-{name}/{stem}.path.json")).exists() && dir.join(format!("out-{name}/{stem}.overlay.png")).exists());
    }
    // A 9-megapixel photo is read downscaled to the search's 640×480 pixels (554² of them), or
    // to 2048² with the most `--max-pixels` allows, with a note; the path comes back in its own
    // pixels.
    for (extra, side) in [(None, 554.0), (Some("4194304"), 2048.0)] {
        let mut args = vec!["predict", "--run", "run", "large.png", "--out", "large"];
        args.extend(extra.iter().flat_map(|n| ["--max-pixels", n]));
        let (ok, _, stderr) = xtask(&args, &dir);
        assert!(ok && stderr.contains(&format!("downscaled to {side}×{side}")), "{stderr}");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("large/large.path.json")).unwrap()).unwrap();
        assert!((v["downscale"].as_f64().unwrap() - side / 3000.0).abs() < 1e-12);
    }
    // Dark ink on white paper is detected and inverted: the same path as the original.
    let light = image::open(dir.join("good.png")).unwrap().to_luma8();
    let mut dark = light.clone();
    image::imageops::invert(&mut dark);
    dark.save(dir.join("dark.png")).unwrap();
    run(&["predict", "--run", "run", "dark.png", "good.png", "--out", "polarity"]);
    let path_of = |name: &str| -> (Vec<Vec<f64>>, bool) {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(format!("polarity/{name}.path.json"))).unwrap()).unwrap();
        (serde_json::from_value(v["digits"][0]["path_px"].clone()).unwrap(), v["digits"][0]["ink"] == "dark-ink")
    };
    let ((a, inv_a), (b, inv_b)) = (path_of("dark"), path_of("good"));
    assert!(inv_a && !inv_b, "dark ink is inverted, light strokes are not");
    let worst = a.iter().zip(&b).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).fold(0.0, f64::max);
    assert!(worst < 1e-3, "inverted polarity moved the path by {worst} px");
    // A folder with good and bad images: the good ones are written, each bad one is named,
    // and the exit code says that some failed.
    std::fs::create_dir_all(dir.join("mixed")).unwrap();
    for name in ["good.png", "empty.png", "text.png"] {
        std::fs::copy(dir.join(name), dir.join("mixed").join(name)).unwrap();
    }
    let (ok, _, stderr) = xtask(&["predict", "--run", "run", "mixed", "--out", "mixed-out"], &dir);
    assert!(
        !ok && stderr.contains("empty.png: the file is empty") && stderr.contains("text.png: not a PNG") && stderr.contains("2 of 3 images failed"),
        "{stderr}"
    );
    assert!(dir.join("mixed-out/good.path.json").exists());
    // Every image bad: the last line says nothing was written, not where outputs are.
    let (ok, _, stderr) = xtask(&["predict", "--run", "run", "mixed/empty.png", "mixed/text.png", "--out", "none-out"], &dir);
    assert!(!ok && stderr.contains("all 2 images failed") && stderr.contains("nothing was written") && !stderr.contains("outputs are in"), "{stderr}");
    // A trajectory ends on the dt grid and its CSV's first line is the header.
    run(&["predict", "--run", "run", "good.png", "--out", "traj", "--trajectory", "--dt", "0.004"]);
    let csv = std::fs::read_to_string(dir.join("traj/good.trajectory.csv")).unwrap();
    assert!(csv.starts_with("t_s,x_m,y_m,z_m,vx_m_s,"), "{}", &csv[..80]);
    let last: f64 = csv.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(((last / 0.004) - (last / 0.004).round()).abs() < 1e-6, "last sample at {last} s is off the 4 ms grid");
    // An explicit duration too short for the limits is kept, with a warning that says so.
    let (ok, _, stderr) = xtask(&["predict", "--run", "run", "good.png", "--out", "fast", "--trajectory", "--duration", "0.05"], &dir);
    assert!(ok && stderr.contains("warning: --duration 0.05 s is shorter than"), "{stderr}");
    let cases: [(&[&str], &str); 10] = [
        (&["--image", "empty.png"], "the file is empty"),
        (&["--image", "text.png"], "not a PNG or JPEG image"),
        (&["--image", "truncated.png"], "truncated or corrupt"),
        (&["--image", "small.png"], "got 100×10"),
        (&["--image", "huge.png"], "100000×100000 is larger than the 64 megapixel limit"),
        (&["--image", "missing.png"], "missing.png"),
        (&["--image", "good.png", "--trajectory", "--max-speed=-1"], "--max-speed must be finite and positive, got -1 m/s"),
        (&["--image", "good.png", "--trajectory", "--scale", "0"], "--scale must be finite and positive"),
        (&["--image", "good.png", "--trajectory", "--dt", "1e-9"], "over the limit"),
        (&["--image", "good.png", "--max-pixels", "100"], "--max-pixels: the search's most pixels must be 4096 to 4194304, got 100"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["predict", "--run", "run", "--out", "bad-out"];
        args.extend_from_slice(extra);
        let (ok, _, stderr) = xtask(&args, &dir);
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert!(!ok && lines.len() == 1 && lines[0].contains(needle), "{extra:?}: {stderr:?}");
        assert!(!dir.join("bad-out").exists(), "{extra:?}: nothing may be written");
    }
    // An output folder in use by a live process is refused; a dead owner's lock is taken over.
    std::fs::write(dir.join(".busy.lock"), format!("{}\n", std::process::id())).unwrap();
    let (ok, _, stderr) = xtask(&["predict", "--run", "run", "--image", "good.png", "--out", "busy"], &dir);
    assert!(!ok && stderr.contains("in use by process"), "{stderr}");
    assert!(!dir.join("busy").exists());
    std::fs::write(dir.join(".stale.lock"), "4000000000\n").unwrap();
    let (ok, _, stderr) = xtask(&["predict", "--run", "run", "--image", "good.png", "--out", "stale"], &dir);
    assert!(ok && stderr.contains("taking over the lock"), "{stderr}");
    assert!(!dir.join(".stale.lock").exists(), "the lock is released at exit");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A PNG of only a signature and an IHDR chunk claiming `w × h` gray pixels: readers learn the
/// size from it, and a size check must refuse before any pixel is decoded.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]);
    // The start of the pixel data (a zlib stream of a few zero bytes), then the end: far
    // too little for the size claimed.
    let mut idat = b"IDAT".to_vec();
    idat.extend([0x78, 0x9c, 0x63, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    for chunk in [ihdr, idat, b"IEND".to_vec()] {
        png.extend(((chunk.len() - 4) as u32).to_be_bytes());
        png.extend(&chunk);
        png.extend(crc32(&chunk).to_be_bytes());
    }
    png
}

#[test]
fn predict_with_the_shipped_model_finds_a_drawn_zero_in_either_polarity() {
    let dir = std::env::temp_dir().join(format!("im2path-shipped-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A "0": an ellipse of semi-axes 9 × 14 px, stroke 3 px, centred at (130.5, 70.5), on a
    // lighting gradient, with no model flag (the shipped model finds it).
    let (cx, cy, a, b) = (130.5f64, 70.5f64, 9.0f64, 14.0f64);
    let ring = |x: f64, y: f64| ((((x - cx) / a).powi(2) + ((y - cy) / b).powi(2)).sqrt() - 1.0).abs() * a.min(b) < 1.5;
    let img = image::GrayImage::from_fn(200, 160, |x, y| {
        let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
        image::Luma([if ring(px, py) { 235 } else { (30.0 + 60.0 * px / 200.0) as u8 }])
    });
    img.save(dir.join("zero.png")).unwrap();
    let mut dark = img.clone();
    image::imageops::invert(&mut dark);
    dark.save(dir.join("zero-dark.png")).unwrap();
    let (ok, stdout, stderr) = xtask(&["predict", "zero.png", "zero-dark.png", "--out", "out"], &dir);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let read =
        |name: &str| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(dir.join(format!("out/{name}.path.json"))).unwrap()).unwrap() };
    let (light_doc, dark_doc) = (read("zero"), read("zero-dark"));
    assert_eq!(light_doc["frame"], "crop", "paths in input-image pixels, the crop mapped back");
    assert_eq!(
        (light_doc["version"].as_u64(), light_doc["digits"].as_array().unwrap().len()),
        (Some(u64::from(im2path::PATH_DOCUMENT_VERSION)), 1),
        "one ring, one digit"
    );
    let (light, darkv) = (&light_doc["digits"][0], &dark_doc["digits"][0]);
    assert!(light["ink"] == "light-strokes" && darkv["ink"] == "dark-ink");
    let centre: Vec<f64> = serde_json::from_value(light["localization"]["centre_px"].clone()).unwrap();
    assert!((centre[0] - cx).abs() < 1.0 && (centre[1] - cy).abs() < 1.0, "found at {centre:?}");
    let path: Vec<Vec<f64>> = serde_json::from_value(light["path_px"].clone()).unwrap();
    // Every point within 1.5 px of the ellipse's centre line (distance along the normal,
    // approximated by the radial scale), and the path goes all the way round.
    let off = |p: &[f64]| ((((p[0] - cx) / a).powi(2) + ((p[1] - cy) / b).powi(2)).sqrt() - 1.0).abs() * a.min(b);
    let worst = path.iter().map(|p| off(p)).fold(0.0, f64::max);
    assert!(worst < 1.5, "a path point is {worst} px off the drawn ring");
    let turned: f64 = path
        .windows(2)
        .map(|w| {
            let (a0, a1) = ((w[0][1] - cy).atan2(w[0][0] - cx), (w[1][1] - cy).atan2(w[1][0] - cx));
            let d = a1 - a0;
            d - (d / std::f64::consts::TAU).round() * std::f64::consts::TAU
        })
        .sum();
    assert!(turned.abs() > 1.8 * std::f64::consts::PI, "the path turns {turned} rad around the centre, not a whole loop");
    let other: Vec<Vec<f64>> = serde_json::from_value(darkv["path_px"].clone()).unwrap();
    let moved = path.iter().zip(&other).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).fold(0.0, f64::max);
    assert!(moved < 1e-3, "dark ink moved the path by {moved} px");
    // A photo too small to hold a digit is one line, naming it; a blank one is read as it is:
    // no digit, an empty `digits` array and a note that names it (exit 0).
    image::GrayImage::from_pixel(120, 90, image::Luma([128])).save(dir.join("blank.png")).unwrap();
    image::GrayImage::from_pixel(12, 12, image::Luma([0])).save(dir.join("tiny.png")).unwrap();
    let (ok, _, stderr) = xtask(&["predict", "tiny.png", "--out", "bad"], &dir);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!ok && lines.len() == 1 && lines[0].contains("tiny.png") && lines[0].contains("got 12×12"), "{stderr:?}");
    assert!(!dir.join("bad").exists());
    let (ok, _, stderr) = xtask(&["predict", "blank.png", "--out", "blank"], &dir);
    assert!(ok && stderr.contains("blank.png") && stderr.contains("no digit found"), "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("blank/blank.path.json")).unwrap()).unwrap();
    assert_eq!((doc["digits"].as_array().map(Vec::len), doc["text"].as_str()), (Some(0), Some("")));
    // A real photo with no digit in it: with the 0/6/8/9 model, whose verifier rejects the
    // brick wall, no digit, and a note that names it (the ten-digit verifier the default
    // model carries takes its mortar for a digit: a known limit, models/vimednet-pen/README.md).
    let photo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/photos/brick.png");
    let former = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/vimednet-aldmp");
    let (ok, _, stderr) = xtask(&["predict", photo.to_str().unwrap(), "--model", former.to_str().unwrap(), "--out", "nodigit"], &dir);
    assert!(ok && stderr.contains("brick.png") && stderr.contains("no digit found"), "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("nodigit/brick.path.json")).unwrap()).unwrap();
    assert_eq!(doc["digits"].as_array().map(Vec::len), Some(0));
    assert!(doc["note"].as_str().unwrap().contains("no digit found"));
    assert_eq!(light["localization"]["doubtful"], serde_json::Value::Bool(false));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Without the peer's Python the speed bench still runs and writes its table, which says why
/// the peer's column is empty; the peer's script really runs against a Python that lacks
/// dtaidistance and is reported the same way (one line, no panic).
#[test]
fn a_missing_peer_is_named_in_the_table_and_the_bench_still_runs() {
    let dir = std::env::temp_dir().join(format!("im2path-cli-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = |python: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["bench", "--suite", "dtw", "--peer", "dtaidistance", "--out", "res"])
            .env("IM2PATH_PYTHON", python)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("res/dtw_speed.json")).unwrap()).unwrap();
        assert!(doc["ours_best_seconds_per_pair"].as_f64().unwrap() > 0.0);
        assert!(doc["peer"].is_null());
        let md = std::fs::read_to_string(dir.join("res/dtw_speed.md")).unwrap();
        (doc["peer_missing"].as_str().unwrap().to_string(), md)
    };
    let (why, md) = run("/nonexistent/python3");
    assert!(why.contains("cannot start /nonexistent/python3"), "{why}");
    assert!(md.contains("Peer columns missing: cannot start"), "{md}");
    // A Python that starts but lacks the package: the script's own error, in one line.
    let fake = dir.join("fake-python");
    // It exits without reading the job, as a Python that fails at import may: the job's write
    // then meets a closed pipe, and the reason given must still be the script's own error.
    std::fs::write(&fake, "#!/bin/sh\necho 'ModuleNotFoundError: No module named dtaidistance' >&2\nexit 1\n").unwrap();
    std::process::Command::new("chmod").args(["+x", fake.to_str().unwrap()]).status().unwrap();
    let (why, _) = run(fake.to_str().unwrap());
    assert!(why.contains("failed: ModuleNotFoundError: No module named dtaidistance"), "{why}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_segmented_run_trains_evaluates_and_gives_a_trajectory_that_rests_at_its_corners() {
    let dir = scratch("segments");
    let run = |args: &[&str]| xtask_ok(args, &dir);
    run(&["gen-data", "--per-digit", "8", "--digits", "4,7", "--out", "ds"]);
    run(&["train", "--net", "imednet", "--segments", "3", "--dataset", "ds", "--out", "run", "--epochs", "2"]);
    run(&["eval", "--run", "run", "--dataset", "ds"]);
    let digit = image::GrayImage::from_fn(40, 40, |x, y| {
        image::Luma([if (8..32).contains(&y) && (18..21).contains(&x) || (18..21).contains(&y) && (8..32).contains(&x) { 255 } else { 0 }])
    });
    digit.save(dir.join("cross.png")).unwrap();
    run(&["predict", "--run", "run", "cross.png", "--out", "out", "--trajectory"]);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/cross.path.json")).unwrap()).unwrap();
    let segments: usize = doc["digits"][0]["strokes"].as_array().unwrap().iter().map(|s| s["segments"].as_array().unwrap().len()).sum();
    assert!((1..=3).contains(&segments), "{segments} segments");
    // Each segment has its own quintic: the robot is at rest at as many instants inside the
    // trajectory as there are joins (corners, or pen moves between strokes, which rest at
    // both of their ends too).
    let csv = std::fs::read_to_string(dir.join("out/cross.trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let speed = |r: &Vec<f64>| r[4].hypot(r[5]).hypot(r[6]);
    let at_rest = rows[1..rows.len() - 1].iter().filter(|r| speed(r) < 1e-12).count();
    assert!(at_rest >= segments - 1, "{at_rest} rests inside a trajectory of {segments} segments");
    assert!(speed(&rows[0]) < 1e-12 && speed(rows.last().unwrap()) < 1e-12);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_ts_aldmp_row_trained_alone_equals_its_plain_twin_which_it_then_reuses() {
    let dir = std::env::temp_dir().join(format!("im2path-twin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run_in = |only: &str, root: &str, results: &str| {
        let (ok, stdout, stderr) = xtask(&["reproduce", "--scale", "tiny", "--table", "1", "--only", only, "--root", root, "--results", results], &dir);
        assert!(ok, "{stdout}\n{stderr}");
        stdout
    };
    let run = |only: &str, root: &str| run_in(only, root, root);
    let cells = |root: &str, row: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{root}/tiny/{row}/result.json"))).unwrap()).unwrap()
    };
    // Trained on its own (no finished twin), then the plain row: the same numbers, bit for bit.
    let alone = run("t1-imednet-aldmp-path-ts", "a");
    assert!(alone.contains("epoch") && !alone.contains("same computation"), "{alone}");
    run("t1-imednet-aldmp-path", "a");
    let (ts, plain) = (cells("a", "t1-imednet-aldmp-path-ts"), cells("a", "t1-imednet-aldmp-path"));
    for key in ["dtw_px", "dtw_mean_aligned_px", "best_epoch"] {
        assert_eq!(ts[0][key], plain[0][key], "{key}");
    }
    assert!(ts[0].get("same_as").is_none());
    // Both in one run: the plain row trains, the TS row takes its result and says so.
    let both = run("t1-imednet-aldmp-path,t1-imednet-aldmp-path-ts", "b");
    assert!(both.contains("the same computation as t1-imednet-aldmp-path"), "{both}");
    let reused = cells("b", "t1-imednet-aldmp-path-ts");
    assert_eq!(reused[0]["same_as"], "t1-imednet-aldmp-path");
    assert_eq!((reused[0]["ts"].as_bool(), &reused[0]["dtw_px"], &reused[0]["id"]), (Some(true), &ts[0]["dtw_px"], &ts[0]["id"]));
    assert!(std::fs::read_to_string(dir.join("b/table1.md")).unwrap().contains("(= t1-imednet-aldmp-path: the same inputs"));
    // With the plain row's folder gone, its cells in the results file stand in the same way.
    let from_file = run_in("t1-imednet-aldmp-path-ts", "c", "b");
    assert!(from_file.contains("same computation") && from_file.contains("table1.json") && !from_file.contains("epoch"), "{from_file}");
    assert_eq!(cells("c", "t1-imednet-aldmp-path-ts")[0]["dtw_px"], ts[0]["dtw_px"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `verifier` refuses what it cannot do in one line naming the problem, before writing
/// anything into the model folder.
#[test]
fn verifier_rejects_bad_arguments_without_writing() {
    let dir = std::env::temp_dir().join(format!("im2path-cli-verifier-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/vimednet-aldmp");
    std::fs::create_dir_all(dir.join("model")).unwrap();
    for f in ["best.safetensors", "model.json"] {
        std::fs::copy(shipped.join(f), dir.join("model").join(f)).unwrap();
    }
    let cases: [(&[&str], &str); 3] = [
        (&["verifier", "--model", "model", "--scenes", "5"], "--scenes 5: give 10 to"),
        (&["verifier", "--model", "model", "--scenes", "100000000"], "give 10 to 50000"),
        (&["verifier", "--model", "missing"], "missing"),
    ];
    for (args, needle) in cases {
        let (ok, _, stderr) = xtask(args, &dir);
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert!(!ok && lines.len() == 1 && lines[0].contains(needle), "{args:?}: {stderr:?}");
    }
    let mut left: Vec<String> = std::fs::read_dir(dir.join("model")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    left.sort();
    assert_eq!(left, ["best.safetensors", "model.json"], "nothing written into the model folder");
    assert!(!dir.join(".model.lock").exists(), "the folder's lock is released");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_ensemble_averages_its_members_and_refuses_a_member_of_another_head() {
    let dir = scratch("ensemble");
    let run = |args: &[&str]| xtask_ok(args, &dir);
    run(&["gen-data", "--per-digit", "8", "--digits", "0,6", "--out", "ds"]);
    for (out, seed, head) in [("a", "1", "aldmp"), ("b", "2", "aldmp"), ("d", "1", "dmp")] {
        run(&["train", "--net", "imednet", "--head", head, "--dataset", "ds", "--out", out, "--epochs", "1", "--seed", seed]);
    }
    let per_sample = |file: &str| -> Vec<f64> {
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap();
        doc["report"]["samples"].as_array().unwrap().iter().map(|s| s["dtw_px"].as_f64().unwrap()).collect()
    };
    run(&["eval", "--run", "a", "--dataset", "ds"]);
    let alone = per_sample("a/eval_test.json");
    // The mean of a network and itself is that network: every sample scores the same.
    run(&["eval", "--run", "a", "--ensemble", "a", "--dataset", "ds"]);
    assert_eq!(per_sample("a/eval_test_ensemble_2.json"), alone);
    run(&["eval", "--run", "b", "--dataset", "ds"]);
    run(&["eval", "--run", "a", "--ensemble", "b", "--dataset", "ds"]);
    let mixed = per_sample("a/eval_test_ensemble_2.json");
    assert_ne!(mixed, alone);
    assert_ne!(mixed, per_sample("b/eval_test.json"));
    let (ok, stdout, stderr) = xtask(&["eval", "--run", "a", "--ensemble", "d", "--dataset", "ds"], &dir);
    assert!(!ok, "{stdout}");
    assert!(stderr.contains("head") && stderr.contains('d'), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_floor_walks_a_tiny_scale_and_refuses_an_empty_walk() {
    let dir = scratch("floor");
    let (ok, _, stderr) = xtask(&["reproduce", "--floor", "--scale", "tiny", "--floor-samples", "0", "--root", "r", "--results", "r"], &dir);
    assert!(!ok && stderr.trim().lines().count() == 1 && stderr.contains("--floor-samples 0"), "{stderr}");
    assert!(!dir.join("r").exists(), "an empty walk writes nothing");
    xtask_ok(&["reproduce", "--floor", "--scale", "tiny", "--floor-samples", "2", "--floor-steps", "40", "--root", "r", "--results", "r"], &dir);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("r/floor.json")).unwrap()).unwrap();
    let samples = doc["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 2);
    for s in samples {
        let spread = s["spread_px"].as_f64().unwrap();
        // The image pins the paths to well under a pixel; the walk moved.
        assert!(spread > 0.0 && spread < 0.5, "{s}");
        assert_eq!(s["kept"].as_u64(), Some(40));
    }
    let md = std::fs::read_to_string(dir.join("r/floor.md")).unwrap();
    assert!(md.contains("| **all** | 2 |") && !md.contains("## The digits s-MNIST draws"), "{md}");
    // The generator's prior writes its own file; floor.md then holds both.
    xtask_ok(
        &[
            "reproduce",
            "--floor",
            "--floor-prior",
            "generator",
            "--scale",
            "tiny",
            "--floor-samples",
            "2",
            "--floor-steps",
            "40",
            "--root",
            "r",
            "--results",
            "r",
        ],
        &dir,
    );
    let generator: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("r/floor_generator.json")).unwrap()).unwrap();
    assert_eq!(generator["options"]["prior"], "generator");
    assert!(generator["command"].as_str().unwrap().contains("--floor-prior generator"), "{generator}");
    for s in generator["samples"].as_array().unwrap() {
        let (spread, held) = (s["spread_px"].as_f64().unwrap(), s["held_out_px"]["barycentre"].as_f64().unwrap());
        assert!(spread > 0.0 && spread < 0.5 && held > 0.0 && held < 0.5, "{s}");
    }
    let md = std::fs::read_to_string(dir.join("r/floor.md")).unwrap();
    assert!(md.contains("## Any AL-DMP") && md.contains("## The digits s-MNIST draws"), "{md}");
    // Table I then names the floor of the task: the mean of the samples' refined guesses.
    let guesses: Vec<f64> = generator["samples"].as_array().unwrap().iter().map(|s| s["held_out_px"]["barycentre"].as_f64().unwrap()).collect();
    let floor = guesses.iter().sum::<f64>() / guesses.len() as f64;
    xtask_ok(&["reproduce", "--scale", "tiny", "--only", "t1-imednet-aldmp-path", "--root", "r", "--results", "r"], &dir);
    let table1 = std::fs::read_to_string(dir.join("r/table1.md")).unwrap();
    assert!(table1.contains(&format!("draw the same image) scores {floor:.3} px")), "{floor}: {table1}");
    std::fs::remove_dir_all(&dir).unwrap();
}
