//! Tests of `experiments::ship`, through its public API.

use experiments::ship::*;

/// Each shipped model describes its own weights, and the two trained on synthetic
/// `handwriting` trace a fresh check set (40 crops of another seed) as closely as their own
/// test split says they trace such digits: the mean of the test split's 0, 6, 8 and 9, within
/// four standard errors of a 40-crop mean. The pen model was trained on real strokes, whose
/// starts and directions the synthetic check does not share; its figures are docs/results/pen.md's.
#[test]
fn the_shipped_models_describe_their_weights_and_trace_a_fresh_check_as_their_test_split_says() {
    let default = experiments::default_model_dir();
    for dir in [default.clone(), default.with_file_name("vimednet-aldmp"), default.with_file_name("vimednet-aldmp-ten")] {
        let (dir, model) = experiments::load_model(Some(&dir)).unwrap();
        let card = im2path::ModelCard::read(&dir).unwrap().expect("a shipped model has a card");
        assert_eq!(card.dataset.hash, model.dataset_hash, "model.json describes these weights");
        assert_eq!(card.train, model.train, "and the run that trained them");
        // And the weights are the size the README promises (well under 20 MB).
        assert!(std::fs::metadata(dir.join("best.safetensors")).unwrap().len() < 1_000_000);
        assert!(model.verifier.is_some(), "{} carries its digit verifier", dir.display());
        // An ensemble's card names each further network, and each is loaded beside the first.
        assert_eq!(card.members.len(), model.members.len(), "{}: the card lists the networks that are averaged", dir.display());
        for m in &card.members {
            assert!(dir.join(&m.file).is_file() && m.dataset_hash == model.dataset_hash, "{}: {} is there, of the same data", dir.display(), m.file);
        }
        let got = check_dtw(&model).unwrap().overall.dtw_px.mean;
        println!("{}: check set dtw_px {got}", dir.display());
        if model.dataset_kind != synth::DatasetKind::Handwriting {
            continue;
        }
        let split = &card.test_split;
        let per_digit: Vec<f64> = ["0", "6", "8", "9"].iter().map(|d| split.per_digit[*d].dtw_px.mean).collect();
        let want = per_digit.iter().sum::<f64>() / 4.0;
        let bound = 4.0 * split.dtw_px.dtw_px.std / (4.0 * CHECK_PER_DIGIT as f64).sqrt();
        assert!((got - want).abs() <= bound, "{}: the check set gives {got}, its test split {want} ± {bound}", dir.display());
    }
}
