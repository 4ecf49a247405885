//! Tests of `experiments::scenes`, through its public API.

use std::path::Path;

use experiments::Part;
use experiments::scenes::*;
use synth::Ink;

/// The model trained on synthetic digits traces synthetic scenes of its own digits (0, 6, 8, 9)
/// about as closely as the results file reports (scenes.md: a DTW median of 0.05–0.07 patch px
/// snapped): a bound of 0.15 catches a path two or three times further off, and the box is
/// found to the pixel.
#[test]
fn the_synthetic_model_traces_scenes_at_80_and_200_px_as_reported() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &candle_core::Device::Cpu).unwrap();
    for cell in [
        Cell { image: 80, scale: 1.0, ink: Ink::LightOnClutter },
        Cell { image: 80, scale: 1.0, ink: Ink::DarkOnSheet },
        Cell { image: 200, scale: 1.0, ink: Ink::DarkOnSheet },
        Cell { image: 200, scale: 2.5, ink: Ink::DarkOnSheet },
    ] {
        let r = measure(&model, cell, 3, Part::Tuning, Some(nets::SnapOptions::default())).unwrap();
        assert!(r.dtw_patch_px.median < 0.15, "{cell:?}: {r:?}");
        assert!(r.precision_px.median < 0.5 * cell.scale && r.coverage_px.median < 0.5 * cell.scale, "{cell:?}: {r:?}");
        assert!(r.locator_px.median < 1.5, "{cell:?}: the digit's box is found to the pixel: {r:?}");
    }
}
