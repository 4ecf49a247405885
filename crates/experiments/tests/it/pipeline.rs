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
    // The model's handwriting data (32,000 at seed 1) was drawn before it had a stream of its
    // own: a test digit is seen exactly when its index is in that set's training split.
    let training = training_manifest(&dir).unwrap().expect("model.json names the training data");
    assert_eq!((training.kind, training.samples, training.digit_stream), (synth::DatasetKind::Handwriting, 32_000, 1));
    let train_split = synth::split(32_000, 1).train;
    let seen_here = ds.manifest.splits.test.iter().filter(|i| train_split.binary_search(i).is_ok()).count();
    for size in [80, 200] {
        let r = measure(&model, Some(&training), &ds, size, Some(nets::SnapOptions::default())).unwrap();
        assert_eq!(r.n, ds.manifest.splits.test.len());
        let seen = r.seen.as_ref().unwrap();
        assert_eq!((seen.seen_n, seen.unseen_n), (seen_here, r.n - seen_here));
        assert!(r.lost == 0 && r.dtw_px.max < 0.5 && r.dtw_px.mean < 0.15, "{size} px: {r:?}");
    }
    assert!(measure(&model, None, &ds, 120, None).is_err(), "a size the dataset does not hold is an error");
}
