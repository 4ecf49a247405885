//! Tests of `experiments::ship`, through its public API.

use experiments::ship::*;

#[test]
fn the_shipped_models_measure_what_their_metadata_says() {
    let default = experiments::default_model_dir();
    for dir in [default.clone(), default.with_file_name("vimednet-aldmp"), default.with_file_name("vimednet-aldmp-ten")] {
        let (dir, model) = experiments::load_model(Some(&dir)).unwrap();
        let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("model.json")).unwrap()).unwrap();
        assert_eq!(meta["dataset"]["hash"].as_str().unwrap(), model.dataset_hash, "model.json describes these weights");
        let want = meta["check"]["dtw_px_mean"].as_f64().unwrap();
        let got = check_dtw(&model).unwrap().overall.dtw_px.mean;
        assert!((got - want).abs() <= 1e-6 * want, "{}: the check set gives {got}, model.json says {want}", dir.display());
        // And the weights are the size the README promises (well under 20 MB).
        assert!(std::fs::metadata(dir.join("best.safetensors")).unwrap().len() < 1_000_000);
        assert!(model.verifier.is_some(), "{} carries its digit verifier", dir.display());
    }
}
