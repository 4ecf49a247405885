//! `table{1,2}.{json,md}`: the finished cells of every scale, merged, laid out like the
//! paper's tables with the paper's figure beside ours.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use super::{Cell, Recipe, Row, Scale, ScaleName, Stat, WIDE_CODE, WIDER_BATCH, WIDER_CODE, read_table};
pub use super::{TABLE_FILE_VERSION, TableFile};
use crate::fsutil::write_atomic;

const COMMAND: &str = "cargo xtask reproduce --table all --scale SCALE, SCALE being each cell's scale (one row alone: --only ROW_ID)";

/// The finished cells of the rows of `scale_dir`, in the paper's order.
/// A row's `result.json`.
pub fn read_cells(path: &Path) -> anyhow::Result<Vec<Cell>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a row result; remove it to re-evaluate", path.display()))
}

fn finished(scale_dir: &Path, all: &[Row]) -> anyhow::Result<Vec<Cell>> {
    let mut cells = Vec::new();
    for row in all {
        for recipe in Recipe::ALL {
            let path = scale_dir.join(recipe.folder(row)).join("result.json");
            if !path.exists() {
                continue;
            }
            cells.extend(read_cells(&path)?);
        }
    }
    Ok(cells)
}

use crate::machine;

/// Rewrites both tables with this scale's finished cells replacing the same cells already
/// there (cells of other scales stay).
pub fn write(results: &Path, scale_dir: &Path, all: &[Row]) -> anyhow::Result<()> {
    let fresh = finished(scale_dir, all)?;
    let order = |c: &Cell| {
        let row = all.iter().position(|r| c.id == r.id || c.id.starts_with(&format!("{}@", r.id))).unwrap_or(usize::MAX);
        (row, c.test_size, c.scale, c.recipe.name())
    };
    let mut recipe_cells = Vec::new();
    for table in [1u8, 2] {
        let path = results.join(format!("table{table}.json"));
        let mut cells: Vec<Cell> = read_table(&path)?.map_or_else(Vec::new, |f| f.rows);
        let mine: Vec<&Cell> = fresh.iter().filter(|c| c.table == table).collect();
        cells.retain(|c| !mine.iter().any(|m| m.id == c.id && m.scale == c.scale && m.recipe == c.recipe));
        cells.extend(mine.into_iter().cloned());
        if cells.is_empty() {
            continue;
        }
        cells.sort_by_key(order);
        let file = TableFile { format_version: TABLE_FILE_VERSION, command: COMMAND.into(), machine: machine(), rows: cells };
        write_atomic(&path, (serde_json::to_string_pretty(&file)? + "\n").as_bytes())?;
        let md = if table == 1 { table1_md(&file, all, super::floor::task_floor(results)?) } else { table2_md(&file, all) };
        write_atomic(&results.join(format!("table{table}.md")), md.as_bytes())?;
        recipe_cells.extend(file.rows.iter().filter(|c| c.head == dmp::Kind::ArcLength && c.loss == nets::LossKind::Path).cloned());
    }
    let md = recipe_md(&recipe_cells);
    if !md.is_empty() {
        write_atomic(&results.join("recipe.md"), md.as_bytes())?;
    }
    super::floor::write_md(results)
}

/// The ablation of our levers: every AL-DMP path-loss cell measured under more than one recipe.
/// The cells of row `id` at `scale` under `recipe` recorded in `results`' table file, if any
/// (a row's folder may be gone while its result stays in the table: run folders are not
/// kept, the results files are committed).
pub fn recorded(results: &Path, row: &Row, scale: ScaleName, recipe: Recipe) -> anyhow::Result<Vec<Cell>> {
    let Some(file) = read_table(&results.join(format!("table{}.json", row.table)))? else { return Ok(Vec::new()) };
    let ids: Vec<String> = row.cells.iter().map(|&(s, _)| row.cell_id(s)).collect();
    let cells: Vec<Cell> = file.rows.into_iter().filter(|c| ids.contains(&c.id) && c.scale == scale && c.recipe == recipe).collect();
    // All of the row's cells or none: a partial record is not a result.
    Ok(if cells.len() == ids.len() { cells } else { Vec::new() })
}

fn recipe_md(cells: &[Cell]) -> String {
    let mut keys: Vec<(String, ScaleName)> = Vec::new();
    for c in cells {
        let key = (c.id.clone(), c.scale);
        if c.recipe != Recipe::Paper && !keys.contains(&key) {
            keys.push(key);
        }
    }
    if keys.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "# Our recipe, lever by lever\n\nWritten by `cargo xtask reproduce --recipe RECIPE --scale SCALE --only ROW_ID`. \
         `paper`: the dataset's fixed training split, constant lr 5e-4, early stopping (patience 60). \
         `fresh`: fresh samples from the generator every epoch, as many as the training split holds (seed of epoch e from (seed, e)). \
         `cosine`: lr 1e-3, 3 warm-up epochs, cosine decay to 1 % at the epoch budget. `ours`: both ({}). \
         `long`: `ours` over a longer budget ({}), the cosine stretched to it. \
         `wide`: `long` with the decoder's narrow layers {WIDE_CODE} wide (IMEDNet's 200-20-35-P becomes 200-{WIDE_CODE}-{WIDE_CODE}-P; \
         nothing else changes). `wider`: `wide` with the code {WIDER_CODE} wide and mini-batches of {WIDER_BATCH} instead of 140 \
         (twice the steps per epoch). \
         Our recipes run their whole epoch budget and keep the best validation epoch; validation and test splits are the dataset's own.\n\n\
         Snapped: the same predictions moved onto the test image's ink (Table I's AL-DMP cells; table1.md, \"Snapped onto the ink\").\n\n\
         | cell | scale | recipe | dtw_px | snapped | epochs (best) | train s |\n|---|---|---|---|---|---|---|\n",
        budgets(|s| s.recipe_t1_epochs),
        budgets(|s| s.long_epochs),
    );
    for (id, scale) in keys {
        for recipe in Recipe::ALL {
            if let Some(c) = cells.iter().find(|c| c.id == id && c.scale == scale && c.recipe == recipe) {
                let snapped = c.snapped_dtw_px.as_ref().map_or("—".into(), stat);
                let _ = writeln!(
                    md,
                    "| {id} | {scale} | {} | {} | {snapped} | {} ({}) | {:.0} |",
                    c.recipe,
                    stat(&c.dtw_px),
                    c.epochs,
                    c.best_epoch,
                    c.train_seconds
                );
            }
        }
    }
    md
}

/// "A epochs at full scale, B at quick": an epoch budget of [`super::Scale`], for the prose.
pub fn budgets(budget: impl Fn(&super::Scale) -> usize) -> String {
    let of = |name| budget(&super::Scale::of(name));
    format!("{} epochs at full scale, {} at quick", of(ScaleName::Full), of(ScaleName::Quick))
}

fn stat(s: &Stat) -> String {
    format!("{:.3} ± {:.3}", s.mean, s.std)
}

fn find<'a>(file: &'a TableFile, id: &str, scale: ScaleName, recipe: Recipe) -> Option<&'a Cell> {
    file.rows.iter().find(|c| c.id == id && c.scale == scale && c.recipe == recipe)
}

/// Whether `c`, a cell of the paper's protocol, stopped at an epoch cap before its early
/// stopping came: a `--max-epochs` budget below its scale's cap, or the scale's own cap (Table
/// II's 80 epochs at full scale, where the paper trained 130–230). Either way it trained fewer
/// epochs than the protocol would, and the tables mark it with its epochs.
fn stopped_at_cap(c: &Cell) -> bool {
    c.recipe == Recipe::Paper && !c.early_stopped && c.epochs == c.epoch_cap
}

/// The marker and footnote of [`stopped_at_cap`] cells.
const CAPPED: &str = "‡";

fn ours(file: &TableFile, id: &str, scale: ScaleName, recipe: Recipe) -> String {
    find(file, id, scale, recipe).map_or("—".into(), |c| cell_stat(c))
}

/// `c`'s `dtw_px`, marked when [`stopped_at_cap`].
fn cell_stat(c: &Cell) -> String {
    if stopped_at_cap(c) { format!("{} {CAPPED} {}", stat(&c.dtw_px), c.epochs) } else { stat(&c.dtw_px) }
}

/// The "our recipe" column of cell `id` at `scale`: among [`Recipe::OURS`], the one with the
/// lowest best validation loss (never the test figure shown); any but `ours` is named with
/// its epochs. Where a candidate recorded no validation loss nothing is chosen, and `ours`
/// itself is shown.
pub fn best_recipe(file: &TableFile, id: &str, scale: ScaleName) -> String {
    let candidates: Vec<&Cell> = Recipe::OURS.into_iter().filter_map(|r| find(file, id, scale, r)).collect();
    let best = if candidates.iter().all(|c| c.best_val_loss.is_some()) {
        candidates.into_iter().min_by(|a, b| a.best_val_loss.unwrap_or(f64::INFINITY).total_cmp(&b.best_val_loss.unwrap_or(f64::INFINITY)))
    } else {
        find(file, id, scale, Recipe::Ours)
    };
    match best {
        Some(c) if c.recipe != Recipe::Ours => format!("{} ({}, {} epochs)", cell_stat(c), c.recipe, c.epochs),
        Some(c) => cell_stat(c),
        None => "—".into(),
    }
}

/// The footnote under a table with [`stopped_at_cap`] cells.
fn capped_note(file: &TableFile) -> String {
    if !file.rows.iter().any(|c| stopped_at_cap(c)) {
        return String::new();
    }
    format!(
        "\n{CAPPED} N: stopped after N epochs at an epoch cap, before the protocol's early stopping came, so fewer epochs than the paper's protocol \
         would train: a `--max-epochs` time budget (`cargo xtask reproduce --scale full --only ROW_ID` without it trains on from the last checkpoint) \
         or the scale's own cap (Table II's 80 epochs at full scale; quick scale's caps). Epochs and caps are in the table below.\n"
    )
}

fn paper(row: &Row, size: usize) -> String {
    row.cells.iter().find(|(s, _)| *s == size).and_then(|(_, p)| *p).map_or("—".into(), |(m, s)| format!("{m:.3} ± {s:.3}"))
}

/// How each cell was trained, and which cells of the paper's protocol are still missing.
fn details(file: &TableFile, all: &[Row], table: u8) -> String {
    let mut md = String::from(
        "\n## How each cell was trained\n\n| cell | scale | recipe | epochs (cap) | best epoch | early stop | train samples | train s | dtw_mean_aligned_px | eq 24 raw / standardized |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in &file.rows {
        let eq24 = c.eq24.map_or("—".into(), |e| format!("{:.3} / {:.3}", e.raw, e.standardized));
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} ({}) | {} | {} | {} | {:.0} | {} | {} |",
            c.id,
            c.same_as.as_ref().map_or(String::new(), |t| format!(" (= {t}: the same inputs, the same computation)")),
            c.scale,
            c.recipe,
            c.epochs,
            c.epoch_cap,
            c.best_epoch,
            if c.early_stopped { "yes" } else { "no" },
            c.train_samples,
            c.train_seconds,
            stat(&c.dtw_mean_aligned_px),
            eq24
        );
    }
    let full = Scale::of(ScaleName::Full);
    let missing: Vec<String> = all
        .iter()
        .filter(|r| r.table == table)
        .flat_map(|r| r.cells.iter().map(move |&(s, _)| (r, r.cell_id(s))))
        .filter(|(_, id)| find(file, id, ScaleName::Full, Recipe::Paper).is_none())
        .map(|(r, id)| match full_cost_hours(file, r, &id, &full) {
            Some(h) => format!("{id} (about {h:.1} h)"),
            None => id,
        })
        .collect();
    if !missing.is_empty() {
        let spread = match rate_spread(file, table) {
            Some((lo, hi)) => format!(
                "; the full cells of this table measured so far ran at {lo:.1}–{hi:.1}× their quick cell's seconds per sample and epoch, \
                 measured in different sessions on different code and machines, so each figure is an estimate within that spread"
            ),
            None => String::new(),
        };
        let _ = write!(
            md,
            "\nCells not yet measured at full scale, with what each would take on this machine to its full-scale cap of epochs (the quick cell's \
             measured seconds per sample and epoch × the full scale's training samples × the cap{spread}): {}.\n",
            missing.join(", ")
        );
    }
    let capped: Vec<&str> = file.rows.iter().filter(|c| c.table == table && c.scale == ScaleName::Full && stopped_at_cap(c)).map(|c| c.id.as_str()).collect();
    if !capped.is_empty() {
        let _ = write!(md, "\nFull-scale cells stopped at an epoch cap before early stopping ({CAPPED}): {}.\n", capped.join(", "));
    }
    md
}

/// A cell's seconds per training sample and epoch (`None` for a cell that trained nothing).
fn seconds_per_sample_epoch(c: &Cell) -> Option<f64> {
    (c.epochs > 0 && c.train_samples > 0).then(|| c.train_seconds / (c.epochs * c.train_samples) as f64)
}

/// What training row `row` at full scale to its epoch cap would take, hours: its quick cell
/// `id`'s seconds per training sample and epoch times the full scale's training samples
/// (those of any full cell of its table; where none is recorded, the training split
/// `synth::split` cuts from the full scale's samples of the row's digits) times the cap.
/// `None` without a quick cell to time it by.
pub fn full_cost_hours(file: &TableFile, row: &Row, id: &str, full: &Scale) -> Option<f64> {
    let per_sample_epoch = find(file, id, ScaleName::Quick, Recipe::Paper).and_then(seconds_per_sample_epoch)?;
    let samples = file
        .rows
        .iter()
        .find(|c| c.table == row.table && c.scale == ScaleName::Full)
        .map_or_else(|| synth::split(full.per_digit(row) * synth::GenOptions::new(row.kind()).digits.len(), 0).train.len(), |c| c.train_samples);
    Some(per_sample_epoch * samples as f64 * full.epochs(row) as f64 / 3600.0)
}

/// The lowest and highest ratio, over the full cells of `table` (the paper's protocol) with a
/// quick cell of the same id, of the full cell's [`seconds_per_sample_epoch`] to the quick
/// cell's: how far [`full_cost_hours`] may be off.
fn rate_spread(file: &TableFile, table: u8) -> Option<(f64, f64)> {
    file.rows
        .iter()
        .filter(|c| c.table == table && c.scale == ScaleName::Full && c.recipe == Recipe::Paper)
        .filter_map(|c| Some(seconds_per_sample_epoch(c)? / seconds_per_sample_epoch(find(file, &c.id, ScaleName::Quick, Recipe::Paper)?)?))
        .fold(None, |acc, r| Some(acc.map_or((r, r), |(lo, hi): (f64, f64)| (lo.min(r), hi.max(r)))))
}

fn header(file: &TableFile, title: &str) -> String {
    format!(
        "# {title}\n\nWritten by `{}` on {}. `dtw_px` (DTW cost / (n + m), px) over the test split, mean ± std. \
         `full` is the paper's protocol (5000 per digit, 70/15/15, Adam with the original settings, patience 60); \
         `quick` is a small version (fewer samples, capped epochs; see the table below). \
         Differences from the paper and what they do: [README.md](README.md).\n\n",
        file.command, file.machine
    )
}

/// Table I's markdown; `floor` is the floor of the task where it was measured (floor.md).
fn table1_md(file: &TableFile, all: &[Row], floor: Option<f64>) -> String {
    let mut md = header(file, "Table I — DMP and AL-DMP heads, four losses, s-MNIST digits 0, 6, 8, 9 (40×40)");
    if let Some(floor) = floor {
        let _ = write!(
            md,
            "An estimate of the task's floor, not a bound: on these images one guess made with s-MNIST's exact generator (from the paths a random walk \
             keeps that draw the same image) scores {floor:.3} px ([floor.md](floor.md)). A guess fitted better to DTW would score less and a walk \
             that mixed further could find more spread, so a predictor may average below it or not reach it.\n\n"
        );
    }
    md += "Ours under the paper's protocol (`full`, `quick`), and under our recipe (fresh samples every epoch, \
           lr 1e-3 with warm-up and cosine decay; AL-DMP path-loss rows only; levers in [recipe.md](recipe.md)): \
           `ours` or, where its best validation loss is lower, `long` or `wide` (recipe.md), named. The test figures of the recipes \
           never choose: cells that recorded no validation loss (all before it was kept) show `ours`, and the others' test figures are \
           recipe.md's ablation.\n\n";
    md += "| network | row | paper | full | quick | our recipe, full | our recipe, quick |\n|---|---|---|---|---|---|---|\n";
    for r in all.iter().filter(|r| r.table == 1) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.net.name(),
            r.label(),
            paper(r, 40),
            ours(file, &r.id, ScaleName::Full, Recipe::Paper),
            ours(file, &r.id, ScaleName::Quick, Recipe::Paper),
            best_recipe(file, &r.id, ScaleName::Full),
            best_recipe(file, &r.id, ScaleName::Quick)
        );
    }
    md + &capped_note(file) + &snapped_md(file) + &details(file, all, 1)
}

/// The AL-DMP cells with their predictions also snapped onto the test image's ink
/// ([`Cell::snapped_dtw_px`]).
fn snapped_md(file: &TableFile) -> String {
    let with: Vec<&Cell> = file.rows.iter().filter(|c| c.snapped_dtw_px.is_some()).collect();
    if with.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n## Snapped onto the ink (beyond the paper)\n\nThe same predictions, each AL-DMP path moved onto its test image's strokes and fitted again \
         (`nets::snap_params` with its defaults, what `predict` does; docs/nets.md, \"Snapping onto the ink\"): \
         a step after the network that reads the image again, not a way of training it. \
         It has a floor of its own on these images: the true paths' own path-optimal fits, snapped, score about 0.077 px \
         (against 0.006 unsnapped: s-MNIST's strokes are binary disc stamps, whose ink centre is quantized to the pixel grid, and the snapped paths wander 0.2–0.4 px rms about the true ones; \
         `snapping_brings_shifted_fits_back_onto_the_strokes` in crates/experiments/tests/it/reproduce.rs), \
         so it helps a network far above that floor and cannot take one near it lower.\n\n\
         | cell | scale | recipe | network's paths | snapped onto the ink |\n|---|---|---|---|---|\n",
    );
    for c in with {
        let _ = writeln!(md, "| {} | {} | {} | {} | {} |", c.id, c.scale, c.recipe, stat(&c.dtw_px), c.snapped_dtw_px.as_ref().map_or("—".into(), stat));
    }
    md
}

fn table2_md(file: &TableFile, all: &[Row]) -> String {
    let mut md = header(file, "Table II — input images of different sizes, with background");
    md += "CIMEDNet is trained at each size; VIMEDNet once at 80×80 and tested at every size. \
           Beyond the paper, the shipped model run as `predict` runs it (it finds the digit, crops, traces and snaps the path onto the ink) \
           on the same TS test images: [table2_pipeline.md](table2_pipeline.md). \
           VIMEDNet reads a test image smaller than its 80×80 training size padded to 80×80, centred, with the image's median \
           (`nets::Model::padded`): read as they are, its 60×60 images cost far more the nearer the digit patch lies to their border, \
           and more than 80×80 ones at any distance; padded, as much as 80×80 ones. The paper does not say how it read them. \
           The measurement: [table2_small.md](table2_small.md).\n\n";
    md += "| network | test size | TS DMP traj.: paper | full | quick | DMP traj.: paper | full | quick | TS AL-DMP path: paper | full | quick | our recipe, full | our recipe, quick |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let t2: Vec<&Row> = all.iter().filter(|r| r.table == 2).collect();
    let mut lines: Vec<(String, usize)> = Vec::new();
    for r in &t2 {
        for &(s, _) in &r.cells {
            if !lines.contains(&(r.net.name().to_string(), s)) {
                lines.push((r.net.name().to_string(), s));
            }
        }
    }
    for (net, size) in lines {
        let mut line = format!("| {net} | {size}×{size} |");
        for (head, ts) in [(dmp::Kind::Time, true), (dmp::Kind::Time, false), (dmp::Kind::ArcLength, true)] {
            match t2.iter().find(|r| r.net.name() == net && r.head == head && r.ts == ts && r.cells.iter().any(|(s, _)| *s == size)) {
                Some(r) => {
                    let id = r.cell_id(size);
                    let _ = write!(
                        line,
                        " {} | {} | {} |",
                        paper(r, size),
                        ours(file, &id, ScaleName::Full, Recipe::Paper),
                        ours(file, &id, ScaleName::Quick, Recipe::Paper)
                    );
                    if head == dmp::Kind::ArcLength {
                        let _ = write!(line, " {} | {} |", best_recipe(file, &id, ScaleName::Full), best_recipe(file, &id, ScaleName::Quick));
                    }
                }
                None if head == dmp::Kind::ArcLength => line += " — | — | — | — | — |",
                None => line += " — | — | — |",
            }
        }
        md += &line;
        md.push('\n');
    }
    md + &capped_note(file) + &details(file, all, 2)
}
