//! Tests of `experiments::reproduce::tables`, through its public API.

use experiments::reproduce::tables::*;
use experiments::reproduce::{Cell, Recipe, Stat};

/// The "our recipe" column names the best of `ours`, `long` and `wide`, with its epochs,
/// and shows `ours` plain when it is the best.
#[test]
fn the_our_recipe_column_shows_the_best_recipe_by_name() {
    let all = experiments::reproduce::rows::all();
    let id = "t1-imednet-aldmp-path";
    let cell = |recipe: Recipe, mean: f64, epochs: usize| Cell {
        id: id.into(),
        table: 1,
        net: "imednet".into(),
        head: "aldmp".into(),
        loss: "path".into(),
        ts: false,
        train_size: 40,
        test_size: 40,
        scale: "full".into(),
        recipe: recipe.name().into(),
        epochs,
        epoch_cap: epochs,
        best_epoch: epochs,
        early_stopped: false,
        train_samples: 14_000,
        train_seconds: 1.0,
        dtw_px: Stat { mean, std: 0.01, n: Some(3000) },
        dtw_mean_aligned_px: Stat { mean, std: 0.01, n: Some(3000) },
        snapped_dtw_px: None,
        eq24: None,
        paper: None,
        same_as: None,
    };
    let file = |rows| TableFile { command: String::new(), machine: String::new(), rows };
    let three = file(vec![cell(Recipe::Ours, 0.084, 80), cell(Recipe::Long, 0.059, 300), cell(Recipe::Wide, 0.045, 300)]);
    assert_eq!(best_recipe(&three, &all, id, "full"), "0.045 ± 0.010 (wide, 300 epochs)");
    let long_best = file(vec![cell(Recipe::Ours, 0.084, 80), cell(Recipe::Long, 0.059, 300), cell(Recipe::Wide, 0.07, 300)]);
    assert_eq!(best_recipe(&long_best, &all, id, "full"), "0.059 ± 0.010 (long, 300 epochs)");
    let ours_best = file(vec![cell(Recipe::Ours, 0.05, 80), cell(Recipe::Paper, 0.01, 300)]);
    assert_eq!(best_recipe(&ours_best, &all, id, "full"), "0.050 ± 0.010");
    assert_eq!(best_recipe(&ours_best, &all, id, "quick"), "—");
    // The prose's budgets are the scales' own.
    assert_eq!(budgets(|s| s.long_epochs), "300 epochs at full scale, 150 at quick");
}
