//! Tests of `experiments::reproduce::tables`, through its public API.

use experiments::reproduce::tables::*;
use experiments::reproduce::{Cell, Recipe, ScaleName, Stat};

/// The "our recipe" column names the recipe with the lowest validation loss, whatever the test
/// figures say, with its epochs, shows `ours` plain when it is chosen, and chooses nothing
/// (shows `ours`) where a candidate recorded no validation loss.
#[test]
fn the_our_recipe_column_chooses_by_validation_loss_not_by_the_test_figure() {
    let id = "t1-imednet-aldmp-path";
    let cell = |recipe: Recipe, mean: f64, epochs: usize, val: Option<f64>| Cell {
        id: id.into(),
        table: 1,
        net: nets::Arch::Imednet,
        head: dmp::Kind::ArcLength,
        loss: nets::LossKind::Path,
        ts: false,
        train_size: 40,
        test_size: 40,
        scale: ScaleName::Full,
        recipe,
        epochs,
        epoch_cap: epochs,
        best_epoch: epochs,
        early_stopped: false,
        train_samples: 14_000,
        train_seconds: 1.0,
        best_val_loss: val,
        dtw_px: Stat { mean, std: 0.01, n: Some(3000) },
        dtw_mean_aligned_px: Stat { mean, std: 0.01, n: Some(3000) },
        snapped_dtw_px: None,
        eq24: None,
        paper: None,
        same_as: None,
    };
    let file = |rows| TableFile { format_version: TABLE_FILE_VERSION, command: String::new(), machine: String::new(), rows };
    // `wide` has the best test figure, `long` the best validation loss: `long` is shown.
    let three = file(vec![cell(Recipe::Ours, 0.084, 80, Some(0.9)), cell(Recipe::Long, 0.059, 300, Some(0.5)), cell(Recipe::Wide, 0.045, 300, Some(0.6))]);
    assert_eq!(best_recipe(&three, id, ScaleName::Full), "0.059 ± 0.010 (long, 300 epochs)");
    let ours_best = file(vec![cell(Recipe::Ours, 0.07, 80, Some(0.4)), cell(Recipe::Long, 0.05, 300, Some(0.5)), cell(Recipe::Paper, 0.01, 300, Some(0.1))]);
    assert_eq!(best_recipe(&ours_best, id, ScaleName::Full), "0.070 ± 0.010");
    // One candidate without a validation loss: nothing is chosen.
    let unrecorded = file(vec![cell(Recipe::Ours, 0.084, 80, None), cell(Recipe::Wide, 0.045, 300, Some(0.1))]);
    assert_eq!(best_recipe(&unrecorded, id, ScaleName::Full), "0.084 ± 0.010");
    assert_eq!(best_recipe(&ours_best, id, ScaleName::Quick), "—");
    // The prose's budgets are the scales' own.
    assert_eq!(budgets(|s| s.long_epochs), "300 epochs at full scale, 150 at quick");
}

/// A table file of version 1 (no version field; cells as they were before they were typed,
/// `"head": "aldmp"` or `"dmp"`) reads as the same typed cells that are written now (version
/// 2, `"arc_length"`, `"time"`).
#[test]
fn cells_written_with_the_older_head_spellings_read_the_same() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/results/table1.json")).unwrap();
    let file: TableFile = serde_json::from_str(&text).unwrap();
    let kinds: Vec<dmp::Kind> = file.rows.iter().map(|c| c.head).collect();
    assert!(kinds.contains(&dmp::Kind::ArcLength) && kinds.contains(&dmp::Kind::Time));
    assert_eq!(file.format_version, TABLE_FILE_VERSION);
    // Version 1: no version field, the older spellings.
    let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
    old.as_object_mut().unwrap().remove("format_version");
    let old = old.to_string().replace("\"head\":\"arc_length\"", "\"head\":\"aldmp\"").replace("\"head\":\"time\"", "\"head\":\"dmp\"");
    assert!(old.contains("\"head\":\"aldmp\"") && old.contains("\"head\":\"dmp\""));
    let read: TableFile = serde_json::from_str(&old).unwrap();
    assert_eq!(read.format_version, 1);
    let read = TableFile { format_version: TABLE_FILE_VERSION, ..read };
    assert_eq!(serde_json::to_string(&read).unwrap(), serde_json::to_string(&file).unwrap());
}

/// A missing full-scale cell's cost is its quick cell's seconds per sample and epoch times the
/// full scale's samples and cap, worked out by hand: 126 s for 30 epochs of 420 samples is
/// 0.01 s a sample and epoch; Table II's full scale trains 14,000 samples (a full cell of the
/// table says so) to 80 epochs, 11,200 s; CIMEDNet at 120 px to its 30, 4,200 s. Without a quick
/// cell there is nothing to time it by.
#[test]
fn a_missing_full_cell_costs_its_quick_rate_times_the_full_work() {
    let rows = experiments::reproduce::rows::all();
    let row = |id: &str| rows.iter().find(|r| r.id == id).unwrap().clone();
    let (r80, r120) = (row("t2-cimednet-80-dmp-path"), row("t2-cimednet-120-dmp-path"));
    let cell = |id: String, scale: ScaleName, epochs: usize, samples: usize, seconds: f64| Cell {
        id,
        table: 2,
        net: nets::Arch::Cimednet,
        head: dmp::Kind::Time,
        loss: nets::LossKind::Path,
        ts: false,
        train_size: 80,
        test_size: 80,
        scale,
        recipe: Recipe::Paper,
        epochs,
        epoch_cap: epochs,
        best_epoch: epochs,
        early_stopped: false,
        train_samples: samples,
        train_seconds: seconds,
        best_val_loss: None,
        dtw_px: Stat { mean: 1.0, std: 0.1, n: Some(10) },
        dtw_mean_aligned_px: Stat { mean: 1.0, std: 0.1, n: Some(10) },
        snapped_dtw_px: None,
        eq24: None,
        paper: None,
        same_as: None,
    };
    let full_other = cell("t2-cimednet-60-dmp-path@60".into(), ScaleName::Full, 14, 14_000, 1641.0);
    let file = TableFile {
        format_version: TABLE_FILE_VERSION,
        command: String::new(),
        machine: String::new(),
        rows: vec![full_other, cell(r80.cell_id(80), ScaleName::Quick, 30, 420, 126.0), cell(r120.cell_id(120), ScaleName::Quick, 30, 420, 126.0)],
    };
    let full = experiments::reproduce::Scale::of(ScaleName::Full);
    let h80 = full_cost_hours(&file, &r80, &r80.cell_id(80), &full).unwrap();
    let h120 = full_cost_hours(&file, &r120, &r120.cell_id(120), &full).unwrap();
    assert!((h80 - 11_200.0 / 3600.0).abs() < 1e-9, "{h80}");
    assert!((h120 - 4_200.0 / 3600.0).abs() < 1e-9, "{h120}");
    assert_eq!(full_cost_hours(&file, &r80, "t2-cimednet-80-dmp-path-ts@80", &full), None);
    // Without a full cell to read the count from, the full scale's own split: 5,000 per digit
    // of four digits, 70 % of them, the same 14,000.
    let no_full = TableFile { rows: file.rows[1..].to_vec(), ..file };
    assert_eq!(full_cost_hours(&no_full, &r80, &r80.cell_id(80), &full), Some(h80));
}
