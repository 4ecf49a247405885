//! The crop classifiers' commands: how `cargo xtask verifier --numbers` labels the candidates of a
//! number photo, and which readers `cargo xtask reader --member` trains.

use experiments::verifier::number_label;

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
