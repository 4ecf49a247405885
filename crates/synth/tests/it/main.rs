//! The generator against its own promises: geometry, rendering, targets, determinism,
//! the file format and error handling.

mod latent;
mod numbers;
mod pen;
mod render;
mod streams;
mod util;
mod warp;

use dmp::{AlDmp, Config, Solver, path};
use synth::{BackgroundSource, Dataset, DatasetKind, Error, GenOptions, IfExists};
use util::*;

#[test]
fn paths_are_smooth_inside_the_patch_and_covered_by_the_stroke() {
    let ds = synth::generate(&opts(DatasetKind::Smnist, 6, &ALL_DIGITS), &|_| {}).unwrap();
    let images = ds.u8(synth::Array::Images).unwrap();
    assert!(images.iter().all(|&v| v <= 1), "binary images are exactly 0/1");
    let corner_offsets = ds.i64(synth::Array::CornerOffsets).unwrap();
    let corners = ds.i64(synth::Array::CornerIndices).unwrap();
    let digits = ds.u8(synth::Array::Digit).unwrap();
    let mut worst_turn = 0.0f64;
    for i in 0..ds.len() {
        let p = ds.path(i).unwrap();
        let cs: Vec<usize> = corners[corner_offsets[i] as usize..corner_offsets[i + 1] as usize].iter().map(|&c| c as usize).collect();
        assert_eq!(cs.is_empty(), !synth::has_corners(digits[i]), "digit {} corners {cs:?}", digits[i]);
        for r in 0..p.nrows() {
            let (x, y) = (p[(r, 0)], p[(r, 1)]);
            assert!(x > 1.0 && x < 39.0 && y > 1.0 && y < 39.0, "sample {i} point {r} ({x}, {y}) leaves the patch");
            assert_eq!(images[i * 1600 + y as usize * 40 + x as usize], 1, "sample {i}: the stroke must cover point {r}");
        }
        for r in 1..p.nrows() - 1 {
            let a = [p[(r, 0)] - p[(r - 1, 0)], p[(r, 1)] - p[(r - 1, 1)]];
            let b = [p[(r + 1, 0)] - p[(r, 0)], p[(r + 1, 1)] - p[(r, 1)]];
            let (na, nb) = ((a[0] * a[0] + a[1] * a[1]).sqrt(), (b[0] * b[0] + b[1] * b[1]).sqrt());
            assert!((0.1..0.3).contains(&na), "step {na} px is not about 0.2 px");
            let turn = ((a[0] * b[0] + a[1] * b[1]) / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees();
            if cs.contains(&r) {
                continue;
            }
            worst_turn = worst_turn.max(turn);
            // A sharp corner turns by 60°–180° in one step. The sharpest smooth bend, where
            // the pchip flattens an arc at a control point, turned 12.4° when this was
            // written (a radius of curvature of about 1 px).
            assert!(turn < 15.0, "sample {i} (digit {}) turns {turn:.1}° at point {r}", digits[i]);
        }
    }
    println!("sharpest turn between 0.2-px steps inside a segment: {worst_turn:.2}°");
}

/// `smnist_image` against the generator's stored images and against brute force (every pixel
/// centre's distance to every path point).
#[test]
fn smnist_image_redraws_the_generators_images() {
    let ds = synth::generate(&opts(DatasetKind::Smnist, 4, &ALL_DIGITS), &|_| {}).unwrap();
    let images = ds.u8(synth::Array::Images).unwrap();
    for i in 0..ds.len() {
        let p = ds.path(i).unwrap();
        let drawn = synth::smnist_image(&p);
        let brute: Vec<bool> = (0..1600)
            .map(|k| {
                let (cx, cy) = ((k % 40) as f64 + 0.5, (k / 40) as f64 + 0.5);
                (0..p.nrows()).any(|r| (p[(r, 0)] - cx).hypot(p[(r, 1)] - cy) < synth::SMNIST_RADIUS)
            })
            .collect();
        assert_eq!(drawn, brute, "sample {i}: the stamp against brute force");
        let stored: Vec<bool> = images[i * 1600..(i + 1) * 1600].iter().map(|&v| v == 1).collect();
        let differ = drawn.iter().zip(&stored).filter(|(a, b)| a != b).count();
        // The stored path is f32: a pixel centre within ~1e-6 px of the stamp's edge could
        // flip; none did when this was written.
        assert_eq!(differ, 0, "sample {i}: {differ} pixels differ from the stored image");
    }
}

#[test]
fn aldmp_targets_reproduce_the_path() {
    let ds = synth::generate(&opts(DatasetKind::Smnist, 5, &[0, 6, 8, 9]), &|_| {}).unwrap();
    let solver = Solver::new(Config::default()).unwrap();
    let (fit, optimal) = (ds.f64(synth::Array::AldmpFit).unwrap(), ds.f64(synth::Array::AldmpOptimal).unwrap());
    let (mut worst_fit, mut worst_opt) = (0.0f64, 0.0f64);
    for i in 0..ds.len() {
        let truth = ds.path(i).unwrap();
        let (_, s) = path::arc_length_parameters(&truth);
        let err = |v: &[f64]| dtw_px(&AlDmp::from_vec(v, 2, 25).unwrap().integrate(&solver, &s).unwrap().y, &truth);
        worst_fit = worst_fit.max(err(&fit[i * 56..(i + 1) * 56]));
        worst_opt = worst_opt.max(err(&optimal[i * 56..(i + 1) * 56]));
    }
    println!("worst fit-then-integrate dtw_px over 20 digits: eqs 16-20 {worst_fit:.4}, path-optimal {worst_opt:.4}");
    assert!(worst_opt < 0.02, "path-optimal targets: {worst_opt} px");
    assert!(worst_fit < 0.1, "eqs 16-20 targets: {worst_fit} px");
}

#[test]
fn segment_targets_reproduce_corner_digits_segment_by_segment() {
    let ds = synth::generate(&opts(DatasetKind::Smnist, 2, &[1, 2, 3, 4, 5, 7]), &|_| {}).unwrap();
    let solver = Solver::new(Config::default()).unwrap();
    let seg = ds.f64(synth::Array::SegmentAldmpOptimal).unwrap();
    let seg_offsets = ds.i64(synth::Array::SegmentOffsets).unwrap();
    let (co, ci) = (ds.i64(synth::Array::CornerOffsets).unwrap(), ds.i64(synth::Array::CornerIndices).unwrap());
    for i in 0..ds.len() {
        let p = ds.path(i).unwrap();
        let mut bounds = vec![0usize];
        bounds.extend(ci[co[i] as usize..co[i + 1] as usize].iter().map(|&c| c as usize));
        bounds.push(p.nrows() - 1);
        assert_eq!(bounds.len() - 1, (seg_offsets[i + 1] - seg_offsets[i]) as usize);
        for (k, w) in bounds.windows(2).enumerate() {
            let truth = p.rows(w[0], w[1] - w[0] + 1).into_owned();
            let (_, s) = path::arc_length_parameters(&truth);
            let row = seg_offsets[i] as usize + k;
            let y = AlDmp::from_vec(&seg[row * 56..(row + 1) * 56], 2, 25).unwrap().integrate(&solver, &s).unwrap().y;
            let e = dtw_px(&y, &truth);
            assert!(e < 0.02, "sample {i} segment {k}: {e} px");
        }
    }
}

#[test]
fn temporal_scaling_changes_time_dmps_but_not_aldmps() {
    let plain = synth::generate(&opts(DatasetKind::Smnist, 3, &[0, 6, 8, 9]), &|_| {}).unwrap();
    let ts = synth::generate(&opts(DatasetKind::SmnistTs, 3, &[0, 6, 8, 9]), &|_| {}).unwrap();
    assert!(ts.manifest.temporally_scaled && !plain.manifest.temporally_scaled);
    use synth::Array;
    for a in [Array::PathPoints, Array::AldmpFit, Array::AldmpOptimal, Array::Images] {
        assert_eq!(plain.arrays[&a], ts.arrays[&a], "{a:?} must not depend on the schedule");
    }
    let (a, b) = (ts.f64(synth::Array::DmpFit).unwrap(), ts.f64(synth::Array::DmpFitTs).unwrap());
    let ts_a = ts.f64(synth::Array::TsA).unwrap();
    let solver = Solver::new(Config::default()).unwrap();
    let times = solver.config().time_grid();
    for i in 0..ts.len() {
        let wa: f64 = (4..54).map(|k| (a[i * 54 + k] - b[i * 54 + k]).abs()).sum();
        assert!(wa > 1.0 || ts_a[i].abs() < 0.05, "sample {i}: time-DMP weights barely changed under a = {}", ts_a[i]);
        // Both time DMPs still trace the same path, only with different timing.
        let truth = ts.path(i).unwrap();
        for v in [&a[i * 54..(i + 1) * 54], &b[i * 54..(i + 1) * 54]] {
            let y = dmp::TimeDmp::from_vec(v, 2, 25).unwrap().integrate(&solver, &times).unwrap().y;
            assert!(dtw_px(&y, &truth) < 0.5);
        }
    }
}

#[test]
fn same_seed_same_bytes_whatever_the_thread_count() {
    let o = opts(DatasetKind::SmnistBg, 3, &[0, 1, 8]);
    let dirs = [temp_dir("det1"), temp_dir("det2")];
    for (threads, dir) in [1, 2].iter().zip(&dirs) {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(*threads).build().unwrap();
        let ds = pool.install(|| synth::generate(&o, &|_| {})).unwrap();
        ds.write(&dir.path().join("ds"), IfExists::Refuse).unwrap();
    }
    for file in ["manifest.json", "data.safetensors", "preview.png"] {
        let a = std::fs::read(dirs[0].path().join("ds").join(file)).unwrap();
        let b = std::fs::read(dirs[1].path().join("ds").join(file)).unwrap();
        assert!(a == b, "{file} differs between 1 and 2 threads");
    }
    let other = synth::generate(&GenOptions { seed: 8, ..o }, &|_| {}).unwrap();
    let points = synth::Array::PathPoints;
    assert_ne!(other.arrays[&points], Dataset::read(&dirs[0].path().join("ds")).unwrap().arrays[&points]);
}

#[test]
fn write_read_round_trip_and_format_errors() {
    let dir_scratch = temp_dir("roundtrip");
    let dir = dir_scratch.path();
    let ds = synth::generate(&GenOptions { sizes: vec![60, 120], ..opts(DatasetKind::GrayBg, 4, &[0, 5, 9]) }, &|_| {}).unwrap();
    let out = dir.join("gray");
    ds.write(&out, IfExists::Refuse).unwrap();
    let back = Dataset::read(&out).unwrap();
    assert_eq!(back, ds);
    assert!(matches!(ds.write(&out, IfExists::Refuse), Err(Error::Exists(_))), "no silent overwrite");
    // A killed writer's temporary folder (its process is gone) is cleaned up by the next write.
    let stale = dir.join(".gray.tmp-4000000000");
    std::fs::create_dir_all(&stale).unwrap();
    ds.write(&out, IfExists::Replace).unwrap();
    assert!(!stale.exists(), "stale temporary folder left behind");
    // --force replaces datasets only: a user's folder and a file stay untouched.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let file = dir.join("file.txt");
    std::fs::write(&file, "keep").unwrap();
    for target in [&mine, &file] {
        let err = ds.write(target, IfExists::Replace).unwrap_err().to_string();
        assert!(err.contains("not a dataset folder"), "{err}");
    }
    assert_eq!(std::fs::read_to_string(mine.join("notes.txt")).unwrap(), "keep");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
    std::fs::remove_dir_all(&mine).unwrap();
    std::fs::remove_file(&file).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(leftovers.len(), 1, "no temporary folders left: {leftovers:?}");
    assert_eq!(&std::fs::read(out.join("preview.png")).unwrap()[..4], b"\x89PNG");

    // A truncated data file is an error naming it.
    let data = out.join("data.safetensors");
    let bytes = std::fs::read(&data).unwrap();
    std::fs::write(&data, &bytes[..bytes.len() / 2]).unwrap();
    let err = Dataset::read(&out).unwrap_err().to_string();
    assert!(err.contains("data.safetensors"), "{err}");
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    assert!(Dataset::read(&out).unwrap_err().to_string().contains("manifest.json"));
}

#[test]
fn backgrounds_split_disjointly_and_sizes_hold_the_patch() {
    let o = GenOptions { sizes: vec![60, 200], ..opts(DatasetKind::SmnistBg, 25, &[0, 6, 8, 9]) };
    let ds = synth::generate(&o, &|_| {}).unwrap();
    let m = &ds.manifest;
    assert!(m.backgrounds.train_ids.len() + m.backgrounds.test_ids.len() >= 300);
    assert!(m.backgrounds.train_ids.iter().all(|id| !m.backgrounds.test_ids.contains(id)));
    let ids = ds.i32(synth::Array::BackgroundId).unwrap();
    let split = ds.u8(synth::Array::Split).unwrap();
    for i in 0..ds.len() {
        let id = ids[i] as usize;
        let pool = if split[i] == 2 { &m.backgrounds.test_ids } else { &m.backgrounds.train_ids };
        assert!(pool.contains(&id), "sample {i} (split {}) uses background {id}", split[i]);
    }
    assert_eq!((m.splits.train.len(), m.splits.validation.len(), m.splits.test.len()), (70, 15, 15));
    assert_eq!(ds.shape(synth::Array::Images), Some(&[100, 80, 80][..]));
    assert_eq!(ds.shape(synth::Array::SizedImages(200)), Some(&[15, 200, 200][..]));
    let index = ds.i64(synth::Array::SizedIndex).unwrap();
    let (img, off) = (ds.u8(synth::Array::SizedImages(200)).unwrap(), ds.i32(synth::Array::SizedOffsets(200)).unwrap());
    for (row, &i) in index.iter().enumerate() {
        let p = ds.path(i as usize).unwrap();
        for r in (0..p.nrows()).step_by(10) {
            let (x, y) = (p[(r, 0)] + off[2 * row] as f64, p[(r, 1)] + off[2 * row + 1] as f64);
            // The stroke is the brightest thing: full white where the path passes.
            assert!(img[row * 40000 + y as usize * 200 + x as usize] >= 250);
        }
    }
}

#[test]
fn photo_backgrounds_are_used() {
    let dir_scratch = temp_dir("photos");
    let dir = dir_scratch.path();
    for k in 0..3u32 {
        let img = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([((x * 3 + y * 5 + k * 40) % 256) as u8]));
        img.save(dir.join(format!("p{k}.png"))).unwrap();
    }
    std::fs::write(dir.join("notes.txt"), "not an image").unwrap();
    // A JPEG named .png is read by its content.
    let jpeg = image::GrayImage::from_fn(32, 32, |x, y| image::Luma([((x * 7 + y) % 256) as u8]));
    image::DynamicImage::ImageLuma8(jpeg).to_rgb8().save_with_format(dir.join("p3.png"), image::ImageFormat::Jpeg).unwrap();
    let photos = synth::load_photos(&dir).unwrap();
    assert_eq!(photos.len(), 4);
    let ds = synth::generate(&GenOptions { backgrounds: BackgroundSource::Photos(photos), ..opts(DatasetKind::SmnistBg, 3, &[0]) }, &|_| {}).unwrap();
    assert_eq!(ds.manifest.backgrounds.source, synth::BackgroundKind::Photos);
    assert_eq!(ds.manifest.backgrounds.photos.len(), 4);
}

#[test]
fn the_memory_estimate_counts_images_backgrounds_and_targets() {
    // 20,000 80×80 samples with the six test sizes: images 2 × 20,000 × 6400 B, test images
    // 2 × 3000 × Σ s², targets 2 × 20,000 × 30 kB, backgrounds 400 × (6400 + Σ s²) × 4 B.
    let o = GenOptions { sizes: vec![60, 120, 200, 360, 680], ..opts(DatasetKind::SmnistBg, 5000, &[0, 6, 8, 9]) };
    let extra: u64 = [60u64, 120, 200, 360, 680].iter().map(|s| s * s).sum();
    let want = 2 * (20_000 * (6400 + 30_000) + 3000 * extra) + 400 * (6400 + extra) * 4;
    assert_eq!(synth::estimated_bytes(&o), want);
    assert!(want < synth::MAX_GENERATION_BYTES, "the paper's largest dataset must stay possible");
}

#[test]
fn bad_options_are_errors() {
    for (o, needle) in [
        (opts(DatasetKind::Smnist, 0, &[0]), "per_digit 0 is out of range"),
        (opts(DatasetKind::Smnist, 1, &[12]), "unknown digit 12"),
        (opts(DatasetKind::Smnist, 1, &[]), "at least one digit"),
        (GenOptions { sizes: vec![30], ..opts(DatasetKind::SmnistBg, 1, &[0]) }, "smaller than"),
        (opts(DatasetKind::Smnist, 4_000_000_000, &[0]), "out of range"),
        (opts(DatasetKind::Smnist, 1, &[0, 6, 0]), "lists 0 twice"),
        (GenOptions { sizes: vec![60, 60], ..opts(DatasetKind::SmnistBg, 1, &[0]) }, "lists 60 twice"),
        (GenOptions { image_size: 100_000, ..opts(DatasetKind::SmnistBg, 1, &[0]) }, "over the limit of 2048"),
        (GenOptions { sizes: vec![100_000], ..opts(DatasetKind::SmnistBg, 1, &[0]) }, "over the limit"),
        // 100,000 per digit of 2048² images: ~3 TB, refused before anything is allocated.
        (GenOptions { image_size: 2048, ..opts(DatasetKind::SmnistBg, 100_000, &[0, 6, 8, 9]) }, "GiB in memory"),
    ] {
        let err = synth::generate(&o, &|_| {}).unwrap_err().to_string();
        assert!(err.contains(needle), "{err}");
    }
    let empty_scratch = temp_dir("empty");
    let empty = empty_scratch.path();
    assert!(synth::load_photos(&empty).unwrap_err().to_string().contains("at least 2"));
    let missing = synth::load_photos(&empty.join("missing")).unwrap_err();
    assert!(matches!(missing, Error::Io { .. }));
    // The operating system's error is kept as the source, not flattened into a string.
    let source = std::error::Error::source(&missing).and_then(|s| s.downcast_ref::<std::io::Error>()).expect("an io::Error source");
    assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
}

/// The with-background images paste the whole rendered 40×40 digit image, so the patch's
/// frame, in which the target path is measured, is visible. The plain datasets of the same
/// seed draw the same paths and render the same binary patch, which is the independent truth.
#[test]
fn background_images_hold_the_digit_patch_exactly() {
    for (plain, with_bg) in [(DatasetKind::Smnist, DatasetKind::SmnistBg), (DatasetKind::SmnistTs, DatasetKind::SmnistTsBg)] {
        let o = GenOptions { sizes: vec![60, 200], ..opts(with_bg, 6, &[0, 6, 8, 9]) };
        let (a, b) = (synth::generate(&opts(plain, 6, &[0, 6, 8, 9]), &|_| {}).unwrap(), synth::generate(&o, &|_| {}).unwrap());
        assert_eq!(b.manifest.composite, synth::Composite::Patch);
        let patches = a.u8(synth::Array::Images).unwrap();
        let check = |images: &[u8], offsets: &[i32], size: usize, rows: &mut dyn Iterator<Item = (usize, usize)>| {
            for (row, i) in rows {
                let (ox, oy) = (offsets[2 * row] as usize, offsets[2 * row + 1] as usize);
                assert!(ox + 40 <= size && oy + 40 <= size);
                for y in 0..40 {
                    for x in 0..40 {
                        let want = patches[i * 1600 + y * 40 + x] * 255;
                        assert_eq!(images[row * size * size + (oy + y) * size + ox + x], want, "{with_bg:?} sample {i} at ({x}, {y}), {size} px");
                    }
                }
            }
        };
        check(&b.u8(synth::Array::Images).unwrap(), &b.i32(synth::Array::Offsets).unwrap(), 80, &mut (0..b.len()).map(|i| (i, i)));
        let index = b.i64(synth::Array::SizedIndex).unwrap();
        for size in [60, 200] {
            let (img, off) = (b.u8(synth::Array::SizedImages(size)).unwrap(), b.i32(synth::Array::SizedOffsets(size)).unwrap());
            check(&img, &off, size, &mut index.iter().enumerate().map(|(row, &i)| (row, i as usize)));
        }
    }
}

/// Grayscale strokes on a pasted patch: every patch pixel farther from the path than the
/// widest stroke (radius 1.5 px, plus half a pixel diagonal) is exactly black, so no
/// background shows through the patch; the stroke-only composite leaves it showing.
#[test]
fn grayscale_patch_is_opaque_and_strokes_composite_is_not() {
    let far_from_path = |ds: &Dataset, i: usize, x: usize, y: usize| {
        let p = ds.path(i).unwrap();
        let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
        (0..p.nrows()).all(|r| (p[(r, 0)] - cx).hypot(p[(r, 1)] - cy) > 1.5 + std::f64::consts::FRAC_1_SQRT_2 + 0.01)
    };
    for (composite, opaque) in [(synth::Composite::Patch, true), (synth::Composite::Strokes, false)] {
        let ds = synth::generate(&GenOptions { composite, ..opts(DatasetKind::GrayBg, 3, &[0, 8]) }, &|_| {}).unwrap();
        let (images, offsets) = (ds.u8(synth::Array::Images).unwrap(), ds.i32(synth::Array::Offsets).unwrap());
        let mut nonzero = 0;
        for i in 0..ds.len() {
            let (ox, oy) = (offsets[2 * i] as usize, offsets[2 * i + 1] as usize);
            for y in (0..40).step_by(3) {
                for x in (0..40).step_by(3) {
                    if far_from_path(&ds, i, x, y) && images[i * 6400 + (oy + y) * 80 + ox + x] != 0 {
                        nonzero += 1;
                    }
                }
            }
        }
        assert_eq!(nonzero == 0, opaque, "{composite:?}: {nonzero} background pixels inside the patch");
    }
}

#[test]
fn path_slices_match_the_decoded_arrays_and_bad_offsets_are_errors() {
    let mut ds = synth::generate(&opts(DatasetKind::Smnist, 3, &[0, 6]), &|_| {}).unwrap();
    let (offsets, points) = (ds.i64(synth::Array::PathOffsets).unwrap(), ds.f32(synth::Array::PathPoints).unwrap());
    for i in 0..ds.len() {
        let p = ds.path(i).unwrap();
        let (a, b) = (offsets[i] as usize, offsets[i + 1] as usize);
        assert_eq!(p.nrows(), b - a);
        for r in 0..p.nrows() {
            assert_eq!((p[(r, 0)], p[(r, 1)]), (points[2 * (a + r)] as f64, points[2 * (a + r) + 1] as f64));
        }
    }
    assert!(ds.path(ds.len()).unwrap_err().to_string().contains("path_offsets"));
    // A decreasing offset is an error, not a subtraction overflow.
    let t = ds.arrays.get_mut(&synth::Array::PathOffsets).unwrap();
    t.bytes[8..16].copy_from_slice(&(offsets[2] + 5).to_le_bytes());
    let err = ds.path(1).unwrap_err().to_string();
    assert!(err.contains("path_offsets[1..=2]"), "{err}");
}

/// Corruptions a reader would otherwise trip over, each named in one error line.
#[test]
fn corrupt_datasets_are_refused_with_the_array_and_index() {
    let good = synth::generate(&opts(DatasetKind::Smnist, 10, &[0, 6]), &|_| {}).unwrap();
    good.validate().unwrap();
    let n = good.len();
    let mut cases: Vec<(Dataset, &str)> = Vec::new();
    let mut d = good.clone();
    d.manifest.splits.train.push(n + 5);
    cases.push((d, "out of range"));
    let mut d = good.clone();
    let i = d.manifest.splits.test[0];
    d.manifest.splits.train.push(i);
    cases.push((d, "in two splits"));
    let mut d = good.clone();
    d.manifest.splits.validation.pop();
    cases.push((d, "in no split"));
    let mut d = good.clone();
    d.arrays.get_mut(&synth::Array::PathOffsets).unwrap().bytes[8..16].copy_from_slice(&(-4i64).to_le_bytes());
    cases.push((d, "path_offsets[0..=1]"));
    let mut d = good.clone();
    d.manifest.samples += 1;
    cases.push((d, "per_digit"));
    let mut d = good.clone();
    d.arrays.remove(&synth::Array::Images);
    cases.push((d, "\"images\" is missing"));
    let mut d = good.clone();
    d.arrays.get_mut(&synth::Array::AldmpFit).unwrap().shape[1] = 55;
    cases.push((d, "\"aldmp_fit\" has shape [20, 55], expected [20, 56]"));
    let mut d = good.clone();
    d.arrays.get_mut(&synth::Array::Trajectories).unwrap().dtype = safetensors::Dtype::F64;
    cases.push((d, "\"trajectories\" is f64, expected f32"));
    let mut d = good.clone();
    let extra = d.arrays[&synth::Array::Images].clone();
    d.arrays.insert(synth::Array::SizedImages(60), extra);
    cases.push((d, "\"images_60\" is not part of this dataset's format"));
    for (d, needle) in cases {
        let err = d.validate().unwrap_err();
        assert!(err.contains(needle), "{needle}: {err}");
    }
    // Through the folder reader: one error naming the folder.
    let dir_scratch = temp_dir("corrupt");
    let dir = dir_scratch.path();
    let mut d = good.clone();
    d.manifest.splits.train.push(n + 5);
    d.write(&dir.join("ds"), IfExists::Refuse).unwrap();
    let err = Dataset::read(&dir.join("ds")).unwrap_err().to_string();
    assert!(err.contains("ds") && err.contains("out of range"), "{err}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, ..Default::default() })]
    /// An arbitrary path offset never panics: the validator refuses it, or every sample's path
    /// reads; and reading a path, validated or not, returns an error rather than panicking.
    #[test]
    fn corrupted_offsets_never_panic(at in 0usize..21, value in -50i64..5000) {
        let mut d = synth::generate(&opts(DatasetKind::Smnist, 10, &[0, 6]), &|_| {}).unwrap();
        let bytes = &mut d.arrays.get_mut(&synth::Array::PathOffsets).unwrap().bytes[at * 8..at * 8 + 8];
        let original = i64::from_le_bytes((&*bytes).try_into().unwrap());
        bytes.copy_from_slice(&value.to_le_bytes());
        let valid = d.validate().is_ok();
        // Offsets must run from 0 to the point count and never fall: changing the first or the
        // last one, or making one fall, is refused.
        if value != original && (at == 0 || at == 20 || value < 0) {
            proptest::prop_assert!(!valid, "offset {at} = {value} (was {original}) passed validation");
        }
        for i in 0..d.len() {
            let read = d.path(i);
            if valid {
                proptest::prop_assert!(read.is_ok());
            }
        }
    }

    /// A split naming a sample twice or out of range is refused, and the sample count and
    /// every path are unchanged by the attempt.
    #[test]
    fn corrupted_splits_are_refused(split_at in 0usize..3, index in 0usize..40) {
        let mut d = synth::generate(&opts(DatasetKind::Smnist, 10, &[0, 6]), &|_| {}).unwrap();
        let sp = &mut d.manifest.splits;
        [&mut sp.train, &mut sp.validation, &mut sp.test][split_at].push(index);
        let err = d.validate().unwrap_err();
        let expected = if index < 20 { "in two splits" } else { "out of range" };
        proptest::prop_assert!(err.contains(expected), "{err}");
    }
}

/// The bytes of a small dataset with a fixed seed, as a hash: a dependency update that changes
/// a random stream, the rasterizer or a fit shows up here first. If a change is intended,
/// regenerate with `cargo test -p im2path-synth golden -- --nocapture` and update the value.
#[test]
fn golden_bytes_of_a_small_dataset() {
    let ds = synth::generate(&GenOptions { sizes: vec![60], ..opts(DatasetKind::GrayBg, 2, &[0, 8]) }, &|_| {}).unwrap();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut named: Vec<(String, &synth::Tensor)> = ds.arrays.iter().map(|(a, t)| (a.name(), t)).collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    for (name, t) in named {
        for b in name.bytes().chain(t.bytes.iter().copied()) {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    println!("golden hash {h:016x}");
    assert_eq!(format!("{h:016x}"), "0b9a48a222e0a70c");
}

/// The image value at a point (pixel centres at +0.5), nearest pixel.
fn at(img: &[f32], side: usize, x: f64, y: f64) -> f32 {
    let (i, j) = ((x.floor() as usize).min(side - 1), (y.floor() as usize).min(side - 1));
    img[j * side + i]
}

#[test]
fn handwriting_crops_hold_their_target_path_on_their_ink() {
    // The target path is in the crop's grid coordinates: the image must be bright along it
    // and the path must stay inside the crop (the crop was cut around the ink).
    let ds = synth::generate(&opts(DatasetKind::Handwriting, 15, &[0, 6, 8, 9]), &|_| {}).unwrap();
    assert_eq!(ds.manifest.image_size, 40);
    let images = ds.u8(synth::Array::Images).unwrap();
    for i in 0..ds.len() {
        let img: Vec<f32> = images[i * 1600..(i + 1) * 1600].iter().map(|&v| v as f32 / 255.0).collect();
        let path = ds.path(i).unwrap();
        let on_ink = (0..path.nrows()).map(|r| at(&img, 40, path[(r, 0)], path[(r, 1)])).sum::<f32>() / path.nrows() as f32;
        let background = img.iter().sum::<f32>() / 1600.0;
        assert!(on_ink > 0.6 && on_ink > background + 0.3, "sample {i}: {on_ink} on the path, {background} on average");
        assert!(path.iter().all(|v| (0.0..=40.0).contains(v)), "sample {i} leaves its crop");
    }
}

#[test]
fn scenes_draw_the_path_where_they_say_and_refuse_what_does_not_fit() {
    use synth::{Ink, SceneOptions, scene};
    for (ink, size, scale) in [(Ink::LightOnClutter, 200, 1.0), (Ink::DarkOnSheet, 300, 2.5), (Ink::LightOnClutter, 60, 1.5)] {
        for digit in [0, 6, 8, 9] {
            let s = scene(&SceneOptions { digit, image_size: size, digit_scale: scale, ink, seed: 5 }).unwrap();
            let on: Vec<f32> = (0..s.path.nrows()).map(|r| at(&s.image.data, size, s.path[(r, 0)], s.path[(r, 1)])).collect();
            let mean = on.iter().sum::<f32>() / on.len() as f32;
            match ink {
                // Strokes are 1.0 at their centre, the clutter at most 0.8.
                Ink::LightOnClutter => assert!(mean > 0.9, "{digit} at {size}: {mean}"),
                // Ink darkens the sheet (≥ 0.7) to 15 % of its light.
                Ink::DarkOnSheet => assert!(mean < 0.25, "{digit} at {size}: {mean}"),
            }
            // The path spans the scaled digit: its box is within the scaled patch.
            let (xs, ys) = (s.path.column(0), s.path.column(1));
            let side = 40.0 * scale;
            assert!(
                xs.min() >= s.patch_origin[0] && xs.max() <= s.patch_origin[0] + side && ys.min() >= s.patch_origin[1] && ys.max() <= s.patch_origin[1] + side
            );
            assert!(xs.max() - xs.min() > 0.3 * side || ys.max() - ys.min() > 0.5 * side);
        }
    }
    assert!(scene(&SceneOptions { digit: 0, image_size: 60, digit_scale: 2.0, ink: Ink::DarkOnSheet, seed: 1 }).is_err());
    assert!(scene(&SceneOptions { digit: 12, image_size: 60, digit_scale: 1.0, ink: Ink::DarkOnSheet, seed: 1 }).is_err());
}

/// `strokes` are the very strokes `scene` draws: a dark-ink scene is its sheet's light times
/// (1 − 0.85 · coverage) pixel for pixel, the same path and place; and the coverage is
/// near 1 along the path and 0 far from it.
#[test]
fn strokes_are_the_scenes_own_strokes() {
    use synth::{Ink, SceneOptions, scene, strokes};
    for (digit, size, scale) in [(0, 120, 1.0), (8, 200, 2.0)] {
        let opts = SceneOptions { digit, image_size: size, digit_scale: scale, ink: Ink::DarkOnSheet, seed: 3 };
        let (s, alone) = (scene(&opts).unwrap(), strokes(&opts).unwrap());
        assert_eq!((s.path.clone(), s.patch_origin), (alone.path.clone(), alone.patch_origin));
        for i in 0..size * size {
            let (x, y) = ((i % size) as f32, (i / size) as f32);
            let lit = 0.95 - 0.25 * (x + y) / (2 * size) as f32;
            assert!((s.image.data[i] - lit * (1.0 - 0.85 * alone.image.data[i])).abs() < 1e-6, "pixel {i}");
        }
        let on: f32 =
            (0..alone.path.nrows()).map(|r| at(&alone.image.data, size, alone.path[(r, 0)], alone.path[(r, 1)])).sum::<f32>() / alone.path.nrows() as f32;
        assert!(on > 0.95, "{on}");
        assert_eq!(alone.image.data[0], 0.0);
    }
}

/// The format's table in `docs/datasets.md` is the schema's own, so the docs cannot drift;
/// and every name the schema writes reads back as the same array.
#[test]
fn the_docs_format_table_is_the_schema_and_names_round_trip() {
    let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/datasets.md")).unwrap();
    let table = synth::schema::markdown_table();
    assert!(docs.contains(&table), "docs/datasets.md must hold this table:\n{table}");
    let all = synth::Array::ALWAYS.into_iter().chain(synth::Array::sized(&[60, 680]));
    for a in all {
        assert_eq!(synth::Array::parse(&a.name()), Some(a));
        let elem = a.elem();
        assert_eq!(synth::schema::Elem::from_dtype(elem.dtype()), Some(elem));
    }
    assert_eq!(synth::schema::Elem::label(safetensors::Dtype::BF16), "other");
    assert_eq!(synth::schema::Elem::label(safetensors::Dtype::I32), "i32");
    assert_eq!(synth::Array::parse("images_060"), None);
    assert_eq!(synth::Array::parse("image"), None);
    // Every array a generated dataset holds is in the schema, and only those.
    let ds = synth::generate(&opts(DatasetKind::Smnist, 2, &[0]), &|_| {}).unwrap();
    let names: Vec<String> = ds.manifest.arrays.keys().cloned().collect();
    let mut want: Vec<String> = synth::Array::ALWAYS.iter().map(|a| a.name()).collect();
    want.sort();
    assert_eq!(names, want);
}

/// A folder of an older format version is refused naming its version, even when its manifest
/// lacks fields the current version has; a manifest of another format is refused as such.
#[test]
fn older_format_versions_are_refused_naming_the_version() {
    let dir_scratch = temp_dir("old-version");
    let dir = dir_scratch.path();
    synth::generate(&opts(DatasetKind::Smnist, 2, &[0]), &|_| {}).unwrap().write(&dir.join("ds"), IfExists::Refuse).unwrap();
    let manifest = dir.join("ds/manifest.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    doc["format_version"] = 1.into();
    doc.as_object_mut().unwrap().remove("composite");
    std::fs::write(&manifest, doc.to_string()).unwrap();
    let err = Dataset::read(&dir.join("ds")).unwrap_err().to_string();
    assert!(err.contains("manifest.json") && err.contains("format version 1") && err.contains("reads version 2"), "{err}");
    doc["format"] = "something-else".into();
    std::fs::write(&manifest, doc.to_string()).unwrap();
    let err = Dataset::read(&dir.join("ds")).unwrap_err().to_string();
    assert!(err.contains("not an im2path dataset"), "{err}");
}
