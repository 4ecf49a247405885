//! `find` against drawn shapes of known place and size, under lighting, clutter and noise.

use locate::{Error, Gray, LocateOptions, find};

/// Draws a ring (centre, radius, half stroke width) of value `ink` over `img`.
fn ring(img: &mut Gray, c: [f64; 2], r: f64, half: f64, ink: f32) {
    for y in 0..img.height {
        for x in 0..img.width {
            if ((x as f64 + 0.5 - c[0]).hypot(y as f64 + 0.5 - c[1]) - r).abs() < half {
                img.set(x, y, ink);
            }
        }
    }
}

#[test]
fn a_ring_on_a_lighting_gradient_is_found_where_it_is() {
    // Background from 0.05 at the left to 0.6 at the right: brighter than the ink's
    // surroundings on one side, so a global threshold would fail.
    let mut img = Gray::new(200, 160, 0.0);
    for y in 0..160 {
        for x in 0..200 {
            img.set(x, y, 0.05 + 0.55 * x as f32 / 199.0);
        }
    }
    ring(&mut img, [60.0, 90.0], 20.0, 1.5, 0.5);
    let f = find(&img, &LocateOptions::default()).unwrap();
    let [x0, y0, x1, y1] = f.bbox;
    // The ring's outer edge: centre ± (r + half) = ± 21.5, to the pixel.
    for (got, want) in [(x0, 38.5), (y0, 68.5), (x1, 81.5), (y1, 111.5)] {
        assert!((got - want).abs() <= 1.0, "bbox {:?}", f.bbox);
    }
    assert_eq!(f.pieces, 1);
}

#[test]
fn a_long_thin_line_brighter_than_the_digit_does_not_win() {
    let mut img = Gray::new(160, 160, 0.1);
    for x in 5..155 {
        img.set(x, 20, 0.9);
        img.set(x, 21, 0.9);
    }
    ring(&mut img, [100.0, 100.0], 15.0, 1.5, 0.7);
    let f = find(&img, &LocateOptions::default()).unwrap();
    assert!((f.centre()[0] - 100.0).abs() < 1.0 && (f.centre()[1] - 100.0).abs() < 1.0, "{f:?}");
}

#[test]
fn a_broken_stroke_is_merged_and_far_specks_are_not() {
    let mut img = Gray::new(200, 200, 0.0);
    ring(&mut img, [100.0, 100.0], 20.0, 1.5, 1.0);
    // Cut the ring at the top (a gap of 4 px) and put a speck far away.
    for y in 70..90 {
        for x in 98..102 {
            img.set(x, y, 0.0);
        }
    }
    for (x, y) in [(10, 10), (11, 10), (10, 11), (11, 11), (12, 12)] {
        img.set(x, y, 1.0);
    }
    let f = find(&img, &LocateOptions::default()).unwrap();
    assert!((f.size() - 43.0).abs() <= 1.0, "{f:?}");
    assert!((f.centre()[0] - 100.0).abs() < 1.0 && (f.centre()[1] - 100.0).abs() < 1.0, "{f:?}");
}

#[test]
fn a_blank_image_has_no_ink() {
    let img = Gray::new(64, 64, 0.3);
    assert!(matches!(find(&img, &LocateOptions::default()), Err(Error::NoInk { .. })));
}

#[test]
fn polarity_is_the_sheet_not_the_ink() {
    let mut sheet = Gray::new(80, 80, 0.85);
    ring(&mut sheet, [40.0, 40.0], 15.0, 1.5, 0.1);
    assert!(sheet.is_dark_on_light());
    sheet.invert();
    assert!(!sheet.is_dark_on_light());
    let f = find(&sheet, &LocateOptions::default()).unwrap();
    assert!((f.size() - 33.0).abs() <= 1.0, "{f:?}");
}

#[test]
fn dark_ink_is_told_from_the_strokes_not_from_the_median() {
    use locate::dark_ink;
    // A light sheet covering a tenth of a dark photo, a dark ring on it: the median is dark,
    // yet the ink is dark.
    let mut img = Gray::new(300, 300, 0.2);
    for y in 100..180 {
        for x in 60..160 {
            img.set(x, y, 0.9);
        }
    }
    ring(&mut img, [110.0, 140.0], 15.0, 1.5, 0.15);
    assert!(!img.is_dark_on_light() && dark_ink(&img, &LocateOptions::default()));
    // Light strokes on a dark background: not dark ink, and inverted they are.
    let mut light = Gray::new(120, 120, 0.1);
    ring(&mut light, [60.0, 60.0], 20.0, 1.5, 0.9);
    assert!(!dark_ink(&light, &LocateOptions::default()));
    light.invert();
    assert!(dark_ink(&light, &LocateOptions::default()));
}

#[test]
fn find_all_ranks_the_stronger_digit_first_with_boxes_of_its_size() {
    use locate::find_all;
    let mut img = Gray::new(240, 160, 0.05);
    ring(&mut img, [60.0, 80.0], 20.0, 2.0, 0.9);
    ring(&mut img, [180.0, 80.0], 12.0, 1.0, 0.6);
    let all = find_all(&img, &LocateOptions::default(), 5).unwrap();
    assert_eq!(all.len(), 2, "{all:?}");
    // The stronger, larger ring first; each box the ring's outer diameter (2 (r + w/2) + 1 px).
    let centres: Vec<[f64; 2]> = all.iter().map(|f| f.centre()).collect();
    assert!((centres[0][0] - 60.0).abs() < 1.0 && (centres[1][0] - 180.0).abs() < 1.0, "{centres:?}");
    assert!((all[0].size() - 43.0).abs() <= 1.5 && (all[1].size() - 26.0).abs() <= 1.5, "{all:?}");
    assert_eq!(find_all(&img, &LocateOptions::default(), 1).unwrap().len(), 1);
}

/// Draws the outline of the square `[x0, x1) × [y0, y1)`, `width` px wide, of value `ink`.
fn frame(img: &mut Gray, [x0, y0, x1, y1]: [usize; 4], width: usize, ink: f32) {
    for y in y0..y1 {
        for x in x0..x1 {
            if x < x0 + width || x >= x1 - width || y < y0 + width || y >= y1 - width {
                img.set(x, y, ink);
            }
        }
    }
}

#[test]
fn a_small_digit_beside_larger_clutter_stays_a_candidate_of_its_own() {
    use locate::find_all;
    // A strong square outline of side 120 and, 10 px to its right, a ring of side 23: close
    // enough to be merged into the outline's box, small enough to start its own candidate.
    let mut img = Gray::new(240, 180, 0.05);
    frame(&mut img, [20, 20, 140, 140], 3, 1.0);
    ring(&mut img, [161.5, 80.0], 10.0, 1.5, 0.8);
    let all = find_all(&img, &LocateOptions::default(), 3).unwrap();
    assert_eq!(all[0].bbox, [20.0, 20.0, 173.0, 140.0], "the outline with the ring merged in: {all:?}");
    let own = all.iter().find(|f| f.size() < 30.0).expect("the ring as a candidate of its own");
    assert!((own.centre()[0] - 161.5).abs() < 1.0 && (own.centre()[1] - 80.0).abs() < 1.0, "{own:?}");
    assert!((own.size() - 23.0).abs() <= 1.0, "{own:?}");
}

#[test]
fn a_digit_does_not_grow_into_the_clutter_around_it() {
    // A strong ring of side 23 and, 4 px from it, a thin outline of side 100: merging
    // it would more than double the box, so the digit stays the ring.
    let mut img = Gray::new(200, 200, 0.05);
    ring(&mut img, [60.0, 60.0], 10.0, 1.5, 1.0);
    frame(&mut img, [76, 20, 176, 120], 1, 0.7);
    let f = find(&img, &LocateOptions::default()).unwrap();
    assert!((f.size() - 23.0).abs() <= 1.0 && (f.centre()[0] - 60.0).abs() < 1.0, "{f:?}");
    assert_eq!(f.pieces, 1);
}
