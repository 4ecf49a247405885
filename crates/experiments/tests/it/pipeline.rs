//! Tests of `experiments::pipeline`, through its public API.

use std::path::Path;

use experiments::pipeline::*;
use nets::Model;

/// The shipped model on a few with-background images at two sizes: every path lands on its
/// digit, so the truth moved by the recorded offset and the traced path share a frame
/// (without the offset they would be 10–300 px apart).
#[test]
fn the_shipped_pipeline_traces_with_background_images_in_the_truths_frame() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = Model::load(&dir, nets::Checkpoint::Best, &candle_core::Device::Cpu).unwrap();
    let opts = synth::GenOptions { per_digit: 10, image_size: 80, sizes: vec![200], ..synth::GenOptions::new(synth::DatasetKind::SmnistTsBg) };
    let ds = synth::generate(&opts, &|_| {}).unwrap();
    for size in [80, 200] {
        let r = measure(&model, &ds, size, Some(nets::SnapOptions::default())).unwrap();
        assert_eq!(r.n, ds.manifest.splits.test.len());
        assert!(r.lost == 0 && r.dtw_px.max < 0.5 && r.dtw_px.mean < 0.15, "{size} px: {r:?}");
    }
    assert!(measure(&model, &ds, 120, None).is_err(), "a size the dataset does not hold is an error");
}
