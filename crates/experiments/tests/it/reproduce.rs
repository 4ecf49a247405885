//! Tests of `experiments::reproduce`, through its public API.

use candle_core::Device;
use experiments::reproduce::*;
use nets::{AdamConfig, NetConfig, TrainConfig};
use synth::GenOptions;

/// Each recipe's settings as `recipe.md` states them: `paper` leaves the row's protocol as
/// it is; `long` is `ours` (fresh samples, warm-up + cosine, no early stop) over a budget
/// longer than `ours`'s at every scale.
#[test]
fn recipes_change_the_protocol_as_documented() {
    let row = rows::all().into_iter().find(|r| r.id == "t1-imednet-aldmp-path").unwrap();
    let net = NetConfig { arch: row.net, head: row.head, input: row.train_size, n_basis: 25, dim: 2, segments: 1, code_width: None };
    let paper = TrainConfig::paper(net, row.loss, 1000);
    // The paper's protocol, as docs/nets.md states it.
    assert_eq!((paper.batch, paper.patience, paper.adam.lr, paper.adam.eps, paper.adam.weight_decay), (140, 60, 5e-4, 1e-3, 2.5e-5));
    assert_eq!((paper.schedule, paper.fresh.is_none(), paper.epochs), (nets::LrSchedule::Constant, true, 1000));
    for name in ["quick", "full", "tiny"] {
        let scale = Scale::from_name(name).unwrap();
        let same = Recipe::Paper.apply(paper.clone(), &row, &scale, 14_000, 4);
        assert_eq!((same.epochs, same.patience, same.adam.lr, same.fresh.is_none()), (1000, 60, paper.adam.lr, true), "{name}");
        let ours = Recipe::Ours.apply(paper.clone(), &row, &scale, 14_000, 4);
        let long = Recipe::Long.apply(paper.clone(), &row, &scale, 14_000, 4);
        let wide = Recipe::Wide.apply(paper.clone(), &row, &scale, 14_000, 4);
        let wider = Recipe::Wider.apply(paper.clone(), &row, &scale, 14_000, 4);
        assert_eq!(
            (ours.epochs, long.epochs, wide.epochs, wider.epochs),
            (scale.recipe_t1_epochs, scale.long_epochs, scale.long_epochs, scale.long_epochs),
            "{name}"
        );
        assert!(long.epochs > ours.epochs, "{name}: long {} epochs, ours {}", long.epochs, ours.epochs);
        // Only `wide` and `wider` change the network, and only its code width; only
        // `wider` the batch.
        assert_eq!(wide.net, NetConfig { code_width: Some(WIDE_CODE), ..paper.net.clone() }, "{name}");
        assert_eq!(wider.net, NetConfig { code_width: Some(WIDER_CODE), ..paper.net.clone() }, "{name}");
        assert_eq!(wider.batch, WIDER_BATCH, "{name}");
        for cfg in [&same, &ours, &long] {
            assert_eq!(cfg.net, paper.net, "{name}");
        }
        for cfg in [&same, &ours, &long, &wide] {
            assert_eq!(cfg.batch, 140, "{name}");
        }
        for cfg in [&ours, &long, &wide, &wider] {
            assert_eq!((cfg.patience, cfg.adam.lr), (cfg.epochs, 1e-3), "{name}: no early stop, lr 1e-3");
            assert!(matches!(cfg.schedule, nets::LrSchedule::WarmupCosine { warmup: 3, .. }), "{name}");
            assert_eq!(cfg.fresh.as_ref().map(|f| f.per_digit), Some(3500), "{name}: as many fresh samples as the split holds");
        }
    }
    // And recipe.md, as committed, says the same budgets and batch.
    let doc = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results/recipe.md")).unwrap();
    let (full, quick) = (Scale::from_name("full").unwrap(), Scale::from_name("quick").unwrap());
    assert_eq!(AdamConfig::default().lr, 5e-4, "the paper's constant learning rate, as recipe.md says");
    for said in [
        format!("`ours`: both ({} epochs at full scale, {} at quick)", full.recipe_t1_epochs, quick.recipe_t1_epochs),
        format!("`long`: `ours` over a longer budget ({} epochs at full scale, {} at quick)", full.long_epochs, quick.long_epochs),
        format!("mini-batches of {WIDER_BATCH} instead of 140"),
        "constant lr 5e-4, early stopping (patience 60)".to_string(),
        "lr 1e-3, 3 warm-up epochs".to_string(),
    ] {
        assert!(doc.contains(&said), "recipe.md does not say {said:?}");
    }
}

/// Against the stored true paths of a small s-MNIST set: the path-optimal fits moved 1.5 px
/// to the right score well off the truth, and snapped onto their images' strokes they come
/// back to about the snap's own floor on these images. That floor is not the fit's: the true
/// fits snapped score 0.077 px (0.005–0.01 unsnapped) when written — no mean shift, but
/// 0.2–0.4 px rms of local wander: s-MNIST's strokes are binary disc stamps, whose ink
/// centre is quantized to the pixel grid, an error that is constant along a straight stroke
/// (smoothing the snapped path 4 or 16 times as much moved the floor by under 0.004 px).
/// The shifted fits come back to 0.091.
#[test]
fn snapping_brings_shifted_fits_back_onto_the_strokes() {
    let ds = synth::generate(&GenOptions { per_digit: 6, seed: 3, ..GenOptions::new(synth::DatasetKind::Smnist) }, &|_| {}).unwrap();
    let head = nets::Head { layout: dmp::Layout { kind: dmp::Kind::ArcLength, dim: 2, n_basis: ds.manifest.dmp_config.n_basis }, segments: 1 };
    let p = head.outputs();
    let all: Vec<usize> = (0..ds.manifest.samples).collect();
    let optimal = ds.f64(synth::Array::AldmpOptimal).unwrap();
    let mut shifted = optimal.clone();
    for k in &all {
        // y0 and g, the first and third blocks of 2: moving both moves the whole path.
        shifted[k * p] += 1.5;
        shifted[k * p + 4] += 1.5;
    }
    let images = nets::Data::load(&ds, dmp::Kind::ArcLength, &Device::Cpu).unwrap().images;
    let score = |params: &[f64]| nets::score(&ds, head, params, &all, "all", 40).unwrap().0.overall.dtw_px;
    let (floor, off) = (score(&optimal), score(&shifted));
    let back = score(&snapped(head, &ds.manifest.dmp_config, &images, &shifted).unwrap());
    let stay = score(&snapped(head, &ds.manifest.dmp_config, &images, &optimal).unwrap());
    assert!(off.mean > 0.4, "the shift is visible: {off:?}");
    assert!(back.mean < 0.25 * off.mean && back.mean < 0.12, "snapped back: {back:?} (shifted {off:?}, floor {floor:?})");
    assert!(stay.mean < 0.1 && back.mean < stay.mean + 0.03, "the true fits snapped: {stay:?}, the shifted ones: {back:?} (floor {floor:?})");
}

/// The patch-to-border distance of `reproduce --small-images`, against every pixel of the
/// patch measured by brute force; the window cut around a patch holds it whole, with the
/// margins as even as the image allows, by brute force over every window.
#[test]
fn the_patch_border_distance_and_the_window_around_it_match_brute_force() {
    use experiments::reproduce::small::{border_distance, window_around};
    let p = synth::PATCH as i32;
    for side in [60usize, 80] {
        for (ox, oy) in [(0, 0), (3, 17), (20, 20), (side as i32 - p, 5), (11, side as i32 - p - 2)] {
            let brute = (ox..ox + p)
                .flat_map(|x| (oy..oy + p).map(move |y| (x, y)))
                .map(|(x, y)| x.min(y).min(side as i32 - 1 - x).min(side as i32 - 1 - y))
                .min()
                .unwrap();
            assert_eq!(border_distance([ox, oy], side), brute, "side {side}, patch at ({ox}, {oy})");
            let [x0, y0] = window_around([ox, oy], side, 60);
            let margins = |w: i32, o: i32| (o - w, w + 60 - (o + p));
            let best = (0..=side as i32 - 60).map(|w| margins(w, ox)).filter(|&(a, b)| a >= 0 && b >= 0).map(|(a, b)| (a - b).abs()).min();
            let (a, b) = margins(x0 as i32, ox);
            assert!(a >= 0 && b >= 0 && Some((a - b).abs()) == best, "side {side}: window at {x0} for a patch at {ox}");
            let (a, b) = margins(y0 as i32, oy);
            assert!(a >= 0 && b >= 0, "side {side}: window at {y0} cuts the patch at {oy}");
        }
    }
}
