//! How `cargo xtask verifier --numbers` labels the candidates of a number photo.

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
