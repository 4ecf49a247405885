//! Tests of `experiments::scenes`, through its public API.

use experiments::scenes::*;
use synth::Ink;

#[test]
fn the_shipped_model_traces_scenes_at_80_and_200_px_within_a_pixel_and_a_half() {
    let (_, model) = experiments::load_model(None).unwrap();
    for cell in [
        Cell { image: 80, scale: 1.0, ink: Ink::LightOnClutter },
        Cell { image: 80, scale: 1.0, ink: Ink::DarkOnSheet },
        Cell { image: 200, scale: 1.0, ink: Ink::DarkOnSheet },
        Cell { image: 200, scale: 2.5, ink: Ink::DarkOnSheet },
    ] {
        let r = measure(&model, cell, 3, Some(nets::SnapOptions::default())).unwrap();
        assert!(r.precision_px.median < 1.5 && r.coverage_px.median < 1.5, "{cell:?}: {r:?}");
        assert!(r.locator_px.median < 1.5, "{cell:?}: the digit's box is found to the pixel: {r:?}");
    }
}
