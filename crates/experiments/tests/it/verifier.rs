//! The crop classifiers' commands: how `cargo xtask verifier --numbers` labels the candidates of a
//! number photo, and which readers `cargo xtask reader --member` trains.

use experiments::verifier::number_label;
use locate::Gray;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Three digits of a number, 14 × 30 px each, 2 px apart.
const DIGITS: [[f64; 4]; 3] = [[10.0, 10.0, 24.0, 40.0], [26.0, 10.0, 40.0, 40.0], [42.0, 10.0, 56.0, 40.0]];

#[test]
fn a_digit_of_a_number_is_one_framed_alone_the_right_way_round() {
    // Its own box, and one a pixel larger all round (IoU 14·30 / 16·32 = 0.82).
    assert_eq!(number_label(&DIGITS[1], true, &DIGITS), Some(true));
    assert_eq!(number_label(&[25.0, 9.0, 41.0, 41.0], true, &DIGITS), Some(true));
    // Dark ink read as light strokes is clutter, however well framed.
    assert_eq!(number_label(&DIGITS[1], false, &DIGITS), Some(false));
}

#[test]
fn two_digits_in_one_box_and_a_box_beside_them_are_clutter() {
    // The first two merged: IoU with each 420 / 900 = 0.47, under the digit threshold, but
    // it holds both.
    assert_eq!(number_label(&[10.0, 10.0, 40.0, 40.0], true, &DIGITS), Some(false));
    // Far from every digit.
    assert_eq!(number_label(&[100.0, 10.0, 114.0, 40.0], true, &DIGITS), Some(false));
}

#[test]
fn half_a_digit_is_left_out() {
    // The top 12 of a digit's 30 rows: IoU 0.4, between the two thresholds, holding none.
    assert_eq!(number_label(&[26.0, 10.0, 40.0, 22.0], true, &DIGITS), None);
}

/// `reader --member K` refuses a member whose predecessor is not in the folder (the folder's
/// members are read from 1 up to the first missing one, so it would never be read), and member
/// 0, in one line naming the folder, before reading any data.
#[test]
fn a_reader_member_needs_the_ones_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let opts = |member| experiments::reader::Options {
        model: dir.path().to_path_buf(),
        dataset: dir.path().join("no-such-dataset"),
        epochs: 1,
        seed: 2,
        numbers: None,
        photos: 0,
        warp: None,
        results: dir.path().join("results"),
        member: Some(member),
        mnist_renders: 0,
    };
    let err = experiments::reader::run(&opts(1)).unwrap_err().to_string();
    assert!(err.contains("no reader.safetensors") && err.contains("member 1"), "{err}");
    std::fs::write(dir.path().join(nets::READER_FILE), b"weights").unwrap();
    let err = experiments::reader::run(&opts(2)).unwrap_err().to_string();
    assert!(err.contains("no reader-member-1.safetensors") && err.contains(&dir.path().display().to_string()), "{err}");
    // With member 1 there, member 2 gets past the check and fails on the missing dataset.
    std::fs::write(dir.path().join(nets::reader_member_file(1)), b"weights").unwrap();
    let err = format!("{:#}", experiments::reader::run(&opts(2)).unwrap_err());
    assert!(err.contains("no-such-dataset"), "{err}");
    assert!(experiments::reader::run(&opts(0)).unwrap_err().to_string().contains("counts from 1"));
    assert!(!dir.path().join("results").exists(), "nothing written");
}

/// A 28 px cell with a bar of full ink over rows 4..24 (20 px tall) and columns `x0..x1`.
fn bar(x0: usize, x1: usize) -> Gray {
    let mut g = Gray::new(28, 28, 0.0);
    for y in 4..24 {
        for x in x0..x1 {
            g.set(x, y, 1.0);
        }
    }
    g
}

/// Each cell's ink is drawn 22–44 px (±10 %) tall at its own width-to-height ratio, left to
/// right with a gap, dark on the sheet; and, checked pixel by pixel, the image is the lit
/// sheet (≥ 0.65) everywhere but within 1.5 px of the boxes returned.
#[test]
fn a_sheet_row_draws_each_digit_where_its_box_says() {
    let widths = [12.0, 4.0, 16.0];
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (image, boxes) = experiments::reader::sheet_row(&[bar(8, 20), bar(12, 16), bar(6, 22)], &mut rng);
        assert_eq!(boxes.len(), 3);
        for (b, w) in boxes.iter().zip(widths) {
            let height = b[3] - b[1];
            assert!((22.0 * 0.9 - 1.0..=44.0 * 1.1 + 1.0).contains(&height), "seed {seed}: {b:?}");
            assert!((b[2] - b[0] - height * w / 20.0).abs() <= 2.0, "seed {seed}: {b:?} is not {w}:20");
            let centre = image.get(((b[0] + b[2]) / 2.0) as usize, ((b[1] + b[3]) / 2.0) as usize);
            assert!(centre < 0.2, "seed {seed}: the middle of {b:?} is {centre}");
        }
        assert!(boxes[0][2] < boxes[1][0] && boxes[1][2] < boxes[2][0], "seed {seed}: {boxes:?}");
        for y in 0..image.height {
            for x in 0..image.width {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let near = |b: &[f64; 4]| px > b[0] - 1.5 && px < b[2] + 1.5 && py > b[1] - 1.5 && py < b[3] + 1.5;
                assert!(image.get(x, y) >= 0.65 || boxes.iter().any(near), "seed {seed}: ({x}, {y}) is dark outside {boxes:?}");
            }
        }
    }
}
