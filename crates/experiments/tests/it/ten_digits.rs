//! Tests of `experiments::ten_digits`, through its public API.

use experiments::ten_digits::*;

#[test]
fn the_index_has_a_row_per_run_and_model_and_reads_nothing_else() {
    let dir = std::env::temp_dir().join(format!("im2path-ten-index-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = |mean: f64| metrics::Summary { count: 2, mean, std: 0.0, median: mean, min: mean, max: mean };
    let model = |id: &str, mean: f64| ModelResult {
        id: id.into(),
        what: String::new(),
        epochs: 3,
        best_epoch: 2,
        early_stopped: false,
        train_seconds: 1.0,
        overall: summary(mean),
        per_digit: [("0".to_string(), summary(mean)), ("5".to_string(), summary(2.0 * mean))].into(),
        count_accuracy: None,
    };
    let run = |kind: &str, a: f64| serde_json::json!({ "command": format!("run {kind}"), "dataset": { "kind": kind }, "models": [model("segmented", a), model("aldmp", a + 0.5)] });
    std::fs::write(dir.join("ten_digits_b.json"), run("smnist", 0.25).to_string()).unwrap();
    std::fs::write(dir.join("ten_digits_a.json"), run("handwriting", 0.125).to_string()).unwrap();
    std::fs::write(dir.join("other.json"), "not read").unwrap();
    write_index(&dir).unwrap();
    let md = std::fs::read_to_string(dir.join("ten_digits.md")).unwrap();
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| [")).collect();
    assert_eq!(rows.len(), 4, "{md}");
    assert!(rows[0].starts_with("| [ten_digits_a](ten_digits_a.md) | handwriting | segmented | 0.125 | — | — | — | — | 0.250 |"), "{}", rows[0]);
    assert!(rows[3].ends_with("| 0.750 |"), "{}", rows[3]);
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("ten_digits.json")).unwrap()).unwrap();
    assert_eq!(doc["runs"].as_array().unwrap().len(), 4);
    assert_eq!(doc["runs"][1]["per_digit_mean"]["5"], 1.25);
    // Written again, the index does not read itself.
    write_index(&dir).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("ten_digits.md")).unwrap(), md);
    std::fs::remove_dir_all(&dir).unwrap();
}
