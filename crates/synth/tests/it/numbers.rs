//! Photos of numbers: the strings come from the asked writer part only, and each true box
//! holds the digit's ink (dark) while the paper between digits stays light.

use synth::numbers::{NumberOptions, number_photo, strings};
use synth::pen::{PenDigit, Recording, WriterPart, WriterSplit};

/// A writer's recording of ten digits, each a vertical bar (`label`'s shape does not matter here).
fn recording(writer: &str) -> Recording {
    let symbols = (0..10)
        .map(|label| PenDigit {
            writer: writer.into(),
            instance: label * 5,
            label,
            strokes: vec![vec![[0.5, 0.1], [0.45, 0.5], [0.5, 0.9]], vec![[0.3, 0.2], [0.7, 0.25]]],
        })
        .collect();
    Recording { writer: writer.into(), symbols, problems: Vec::new() }
}

#[test]
fn strings_are_drawn_from_the_asked_writers_and_each_digit_lies_in_its_box() {
    let ids: Vec<String> = (0..20).map(|k| format!("{:03}", 100 + k)).collect();
    let recordings: Vec<Recording> = ids.iter().map(|w| recording(w)).collect();
    let split = WriterSplit::of(&ids);
    let numbers = strings(&recordings, WriterPart::Test, 12, 5);
    assert_eq!(numbers.len(), 12);
    for n in &numbers {
        assert!((2..=6).contains(&n.len()));
        assert!(n.iter().all(|d| d.writer == n[0].writer && split.test.contains(&d.writer)), "one test writer per string");
    }
    let photo = number_photo(&numbers[0], &NumberOptions { seed: 3, ..NumberOptions::default() }).unwrap();
    let img = &photo.image;
    assert_eq!((img.width, img.height, photo.digits.len()), (480, 320, numbers[0].len()));
    let at = |x: f64, y: f64| img.data[(y as usize).min(img.height - 1) * img.width + (x as usize).min(img.width - 1)];
    for (d, want) in photo.digits.iter().zip(&numbers[0]) {
        assert_eq!(d.label as usize, want.label);
        // The darkest pixel inside the box is ink; the box lies on the photo.
        let [x0, y0, x1, y1] = d.bbox;
        assert!(x0 >= 0.0 && y0 >= 0.0 && x1 <= 480.0 && y1 <= 320.0);
        let darkest = (y0 as usize..y1 as usize)
            .flat_map(|y| (x0 as usize..x1 as usize).map(move |x| (x, y)))
            .map(|(x, y)| at(x as f64, y as f64))
            .fold(1.0f32, f32::min);
        assert!(darkest < 0.45, "no ink in the box {:?}: darkest {darkest}", d.bbox);
    }
    // Each digit is drawn at its own height (24–40 px, ±10 %): its patch strokes, 24 px tall
    // (`synth::pen::PATCH_HEIGHT`; these bars are taller than wide), scaled to it.
    for d in &photo.digits {
        assert!((21.6..=44.0).contains(&d.height_px), "{}", d.height_px);
        assert!((d.bbox[3] - d.bbox[1] - d.height_px).abs() < 0.5, "box {:?} against height {}", d.bbox, d.height_px);
    }
    for pair in photo.digits.windows(2) {
        assert!(pair[0].bbox[2] < pair[1].bbox[0], "left to right, apart: {:?} then {:?}", pair[0].bbox, pair[1].bbox);
        // Midway between two digits, at mid-height, is paper.
        let (x, y) = ((pair[0].bbox[2] + pair[1].bbox[0]) / 2.0, (pair[0].bbox[1] + pair[0].bbox[3]) / 2.0);
        assert!(at(x, y) > 0.6, "paper between digits at ({x:.0}, {y:.0}): {}", at(x, y));
    }
    // Deterministic: the same seed gives the same bytes.
    let again = number_photo(&numbers[0], &NumberOptions { seed: 3, ..NumberOptions::default() }).unwrap();
    assert_eq!(again.image.data, photo.image.data);
    assert!(number_photo(&[], &NumberOptions::default()).is_err());
}
