//! The networks against independent references: candle's own convolution, the `dmp`
//! crate's f64 losses, an optimisation that must succeed, and exact checkpoints.

mod segments;
mod util;
mod verify;

use candle_core::{DType, Device, Tensor, Var};
use dmp::{Kind, Solver};
use nets::{AdamConfig, Arch, LossKind, Model, Net, PathLoss, TrainConfig};
use synth::{DatasetKind, GenOptions};
use util::*;

#[test]
fn custom_convolution_matches_candle_forward_and_backward() {
    let dev = cpu();
    // One sample of 37 rows (padded) is computed in bands of output rows (five rows each on
    // two threads), the last one short; one of 60 × 61 with 20 channels in bands of four rows,
    // as many as fit the band's cache budget. The last case has more samples than the pool has
    // threads: ten whole gradient chunks of four samples and a partial one of two.
    for (pad, k, c, o, hw, b) in [(0, 5, 1, 10, 12, 3), (1, 3, 3, 4, 9, 3), (0, 3, 2, 5, 7, 1), (1, 3, 2, 4, 37, 1), (0, 5, 20, 3, 60, 1), (0, 3, 2, 6, 16, 42)]
    {
        let x = Var::from_tensor(&noise((b, c, hw, hw + 1), -1.0, 1.0, 1).unwrap()).unwrap();
        let w = Var::from_tensor(&noise((o, c, k, k), -1.0, 1.0, 2).unwrap()).unwrap();
        let bias = Var::from_tensor(&noise(o, -1.0, 1.0, 3).unwrap()).unwrap();
        let ours = nets::conv2d(x.as_tensor(), w.as_tensor(), bias.as_tensor(), pad).unwrap();
        let reference = x.as_tensor().conv2d(w.as_tensor(), pad, 1, 1, 1).unwrap().broadcast_add(&bias.as_tensor().reshape((1, o, 1, 1)).unwrap()).unwrap();
        assert_eq!(ours.dims(), reference.dims());
        assert!(max_diff(&ours, &reference) < 1e-4);
        // Gradients of the same scalar function of the output.
        let probe = noise(ours.dims(), -1.0, 1.0, 4).unwrap();
        let g1 = (ours * &probe).unwrap().sum_all().unwrap().backward().unwrap();
        let g2 = (reference * &probe).unwrap().sum_all().unwrap().backward().unwrap();
        for v in [&x, &w, &bias] {
            let (a, b) = (g1.get(v.as_tensor()).unwrap(), g2.get(v.as_tensor()).unwrap());
            assert!(max_diff(a, b) < 1e-3, "pad {pad} k {k}: gradient differs by {}", max_diff(a, b));
        }
    }
    // Samples of large images with a thread each are unfolded in bands too (one sample's
    // unfolding here is 750 × 3,416 values, 10.2 MB; on two threads): each sample's output is
    // the same bits as that sample alone, read in bands of rows on every thread, and as
    // candle's convolution.
    let (b, c, o, hw) = (3, 30, 6, 60);
    let x = noise((b, c, hw, hw + 1), -1.0, 1.0, 11).unwrap();
    let w = noise((o, c, 5, 5), -1.0, 1.0, 12).unwrap();
    let bias = noise(o, -1.0, 1.0, 13).unwrap();
    let batch = nets::conv2d(&x, &w, &bias, 0).unwrap();
    let reference = x.conv2d(&w, 0, 1, 1, 1).unwrap().broadcast_add(&bias.reshape((1, o, 1, 1)).unwrap()).unwrap();
    assert!(max_diff(&batch, &reference) < 1e-4);
    for i in 0..b {
        let alone = nets::conv2d(&x.narrow(0, i, 1).unwrap(), &w, &bias, 0).unwrap();
        let mine = batch.narrow(0, i, 1).unwrap();
        assert_eq!(mine.flatten_all().unwrap().to_vec1::<f32>().unwrap(), alone.flatten_all().unwrap().to_vec1::<f32>().unwrap(), "sample {i}");
    }
    // An input that is data, not a variable, gets no gradient (and costs none).
    let w = Var::from_tensor(&noise((2, 1, 3, 3), -1.0, 1.0, 5).unwrap()).unwrap();
    let image = noise((2, 1, 6, 6), -1.0, 1.0, 6).unwrap();
    let bias = Var::zeros(2, DType::F32, &dev).unwrap();
    let g = nets::conv2d(&image, w.as_tensor(), bias.as_tensor(), 0).unwrap().sum_all().unwrap().backward().unwrap();
    assert!(g.get(&image).is_none() && g.get(w.as_tensor()).is_some());
}

#[test]
fn linear_layer_matches_the_textbook_product_and_its_gradients() {
    let (b, fin, fout) = (7, 33, 5);
    let x = Var::from_tensor(&noise((b, fin), -1.0, 1.0, 7).unwrap()).unwrap();
    let w = Var::from_tensor(&noise((fout, fin), -1.0, 1.0, 8).unwrap()).unwrap();
    let bias = Var::from_tensor(&noise(fout, -1.0, 1.0, 9).unwrap()).unwrap();
    let layer = nets::Linear::new(w.as_tensor().clone(), bias.as_tensor().clone());
    let ours = candle_core::Module::forward(&layer, x.as_tensor()).unwrap();
    // candle's own ops as the reference: x·wᵀ + b.
    let reference = x.as_tensor().matmul(&w.as_tensor().t().unwrap()).unwrap().broadcast_add(bias.as_tensor()).unwrap();
    assert!(max_diff(&ours, &reference) < 1e-5);
    let probe = noise((b, fout), -1.0, 1.0, 10).unwrap();
    let g1 = (ours * &probe).unwrap().sum_all().unwrap().backward().unwrap();
    let g2 = (reference * &probe).unwrap().sum_all().unwrap().backward().unwrap();
    for v in [&x, &w, &bias] {
        let (a, r) = (g1.get(v.as_tensor()).unwrap(), g2.get(v.as_tensor()).unwrap());
        assert_eq!(a.dims(), r.dims());
        assert!(max_diff(a, r) < 1e-4, "gradient differs by {}", max_diff(a, r));
    }
}

#[test]
fn a_training_step_gives_the_same_bytes_on_one_and_two_threads() {
    // Same seed, same bytes: the kernels must not let the thread count change rounding.
    let step = |threads: usize| -> Vec<f32> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let dev = cpu();
            let n = Net::new(net(Arch::Cimednet, Kind::ArcLength, 20), 3, &dev).unwrap();
            let mut adam = nets::Adam::new(n.params().iter().map(|(_, v)| v.clone()).collect(), AdamConfig::default()).unwrap();
            let images = Tensor::from_vec((0..9 * 400).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect::<Vec<_>>(), (9, 1, 20, 20), &dev).unwrap();
            for _ in 0..2 {
                let loss = n.forward(&images).unwrap().sqr().unwrap().mean_all().unwrap();
                adam.step(&loss.backward().unwrap()).unwrap();
            }
            n.params().iter().flat_map(|(_, v)| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()).collect()
        })
    };
    let (one, two) = (step(1), step(2));
    assert!(one.iter().zip(&two).all(|(a, b)| a.to_bits() == b.to_bits()), "weights differ between 1 and 2 threads");
}

#[test]
fn every_net_and_head_runs_forward_and_backward() {
    let dev = cpu();
    for arch in [Arch::Imednet, Arch::Cimednet, Arch::Vimednet] {
        for head in [Kind::ArcLength, Kind::Time] {
            let n = Net::new(net(arch, head, 40), 1, &dev).unwrap();
            let x = noise((3, 1, 40, 40), 0.0, 1.0, 11).unwrap();
            let y = n.forward(&x).unwrap();
            let p = if head == Kind::ArcLength { 56 } else { 54 };
            assert_eq!(y.dims(), &[3, p]);
            let grads = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
            assert!(n.params().iter().all(|(_, v)| grads.get(v.as_tensor()).is_some()), "{arch:?}: every parameter gets a gradient");
        }
    }
    let v = Net::new(net(Arch::Vimednet, Kind::ArcLength, 80), 1, &dev).unwrap();
    for side in [40, 60, 80] {
        let y = v.forward(&noise((2, 1, side, side), 0.0, 1.0, 12).unwrap()).unwrap();
        assert_eq!(y.dims(), &[2, 56], "VIMEDNet on {side}×{side}");
    }
    let err = v.forward(&Tensor::zeros((1, 1, 16, 16), DType::F32, &dev).unwrap()).unwrap_err().to_string();
    assert!(err.contains("at least 20×20"), "{err}");
    let c = Net::new(net(Arch::Cimednet, Kind::ArcLength, 40), 1, &dev).unwrap();
    assert!(c.forward(&Tensor::zeros((1, 1, 60, 60), DType::F32, &dev).unwrap()).unwrap_err().to_string().contains("40×40"));
    // The original's sizes (docs/nets.md): CIMEDNet flattens 20·32·32 = 20480 values.
    assert!(nets::table(Arch::Cimednet, 40, 56, None).contains(&nets::Layer::Linear { fin: 20480, fout: 600 }));
}

#[test]
fn inference_gives_the_candle_ops_bits_for_every_net_size_and_batch() {
    let bits = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap().into_iter().map(f32::to_bits).collect::<Vec<_>>();
    let dev = cpu();
    for arch in [Arch::Imednet, Arch::Cimednet] {
        let n = Net::new(net(arch, Kind::ArcLength, 40), 2, &dev).unwrap();
        let x = noise((3, 1, 40, 40), 0.0, 1.0, 13).unwrap();
        assert_eq!(bits(&n.infer(&x).unwrap()), bits(&n.forward(&x).unwrap()), "{arch:?}");
    }
    // VIMEDNet on sizes that grow and shrink, so the kept buffers are reused at every size,
    // with odd sides (pooling drops a row) and both batch paths (by sample, by row band).
    let v = Net::new(net(Arch::Vimednet, Kind::ArcLength, 80), 2, &dev).unwrap();
    // Biases that are not zero (a fresh network's are), so a convolution pooled in one pass
    // must add each where the two layers in turn would.
    for (k, (name, p)) in v.params().iter().enumerate().filter(|(_, (name, _))| name.ends_with(".bias")) {
        p.set(&noise(p.dims(), -0.5, 0.5, 60 + k as u64).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    for (k, (side, batch)) in [(60, 1), (121, 1), (41, 3), (200, 1), (80, 5), (60, 1)].into_iter().enumerate() {
        let x = noise((batch, 1, side, side), 0.0, 1.0, 20 + k as u64).unwrap();
        let y = v.infer(&x).unwrap();
        assert_eq!(y.dims(), &[batch, 56]);
        assert_eq!(bits(&y), bits(&v.forward(&x).unwrap()), "VIMEDNet {side} px, batch {batch}");
    }
    // Passes at once on several threads: each its own answer (one holds the kept buffers,
    // the others their own).
    let inputs: Vec<Tensor> = (0..4).map(|k| noise((1, 1, 64 + 8 * k, 64 + 8 * k), 0.0, 1.0, 40 + k as u64).unwrap()).collect();
    let want: Vec<_> = inputs.iter().map(|x| bits(&v.forward(x).unwrap())).collect();
    std::thread::scope(|s| {
        let runs: Vec<_> = inputs.iter().map(|x| s.spawn(|| (0..20).map(|_| bits(&v.infer(x).unwrap())).collect::<Vec<_>>())).collect();
        for (run, want) in runs.into_iter().zip(&want) {
            assert!(run.join().unwrap().iter().all(|got| got == want), "a concurrent pass differs");
        }
    });
    let err = v.infer(&Tensor::zeros((1, 1, 16, 16), DType::F32, &dev).unwrap()).unwrap_err().to_string();
    assert!(err.contains("at least 20×20"), "{err}");
}

#[test]
fn path_loss_gradient_equals_eq26_and_paths_equal_integration() {
    let dev = cpu();
    let solver = Solver::new(dmp::Config::default()).unwrap();
    let grid = dmp::path::uniform_grid(50);
    let phi = solver.sensitivities(Kind::ArcLength, &grid, 2).unwrap();
    let loss = PathLoss::new(&phi, &dev).unwrap();
    // Three AL-DMPs fitted to the built-in curves, targets from perturbed ones.
    let shapes = dmp::shapes::Shape::ALL;
    let params: Vec<Vec<f64>> = shapes.iter().map(|s| dmp::AlDmp::fit(&solver, &s.sample(0.5)).unwrap().to_vec()).collect();
    let targets: Vec<nalgebra::DMatrix<f64>> = params
        .iter()
        .map(|p| {
            let mut q = p.clone();
            q[5] += 3.0;
            q[20] -= 200.0;
            dmp::AlDmp::from_vec(&q, 2, 25).unwrap().integrate(&solver, &grid).unwrap().y
        })
        .collect();
    let p = Var::from_tensor(&Tensor::from_vec(params.concat().iter().map(|&v| v as f32).collect::<Vec<_>>(), (3, 56), &dev).unwrap()).unwrap();
    let t: Vec<f32> = targets.iter().flat_map(|m| m.transpose().as_slice().iter().map(|&v| v as f32).collect::<Vec<_>>()).collect();
    let t = Tensor::from_vec(t, (3, 100), &dev).unwrap();
    // The paths computed in the loss are the dmp integration of the same parameters.
    let paths = loss.paths(p.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
    for (k, prm) in params.iter().enumerate() {
        let y = dmp::AlDmp::from_vec(prm, 2, 25).unwrap().integrate(&solver, &grid).unwrap().y;
        for i in 0..50 {
            for l in 0..2 {
                assert!((paths[k][i * 2 + l] as f64 - y[(i, l)]).abs() < 1e-3);
            }
        }
    }
    let value = loss.loss(p.as_tensor(), &t).unwrap();
    let grad = value.backward().unwrap().get(p.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
    let mut reference_loss = 0.0;
    for k in 0..3 {
        let (l, g) = dmp::loss::path_loss_and_gradient(&phi, &params[k], &targets[k]).unwrap();
        reference_loss += l / 3.0;
        for a in 0..56 {
            let expected = g[a] / 3.0; // the batch loss is the mean over samples
            assert!((grad[k][a] as f64 - expected).abs() < 1e-3 * (1.0 + expected.abs()), "sample {k} param {a}: {} vs {expected}", grad[k][a]);
        }
    }
    let v = value.to_scalar::<f32>().unwrap() as f64;
    assert!((v - reference_loss).abs() < 1e-3 * reference_loss, "{v} vs {reference_loss}");
}

fn tiny_dataset(kind: DatasetKind) -> synth::Dataset {
    synth::generate(&GenOptions { per_digit: 16, digits: vec![0, 6, 8, 9], seed: 3, ..GenOptions::new(kind) }, &|_| {}).unwrap()
}

pub(crate) fn train_config(arch: Arch, loss: LossKind, epochs: usize) -> TrainConfig {
    TrainConfig {
        net: net(arch, Kind::ArcLength, 40),
        loss,
        epochs,
        patience: 1000,
        batch: 16,
        adam: AdamConfig { lr: 2e-3, ..AdamConfig::default() },
        seed: 5,
        schedule: nets::LrSchedule::Constant,
        fresh: None,
    }
}

#[test]
fn a_small_model_overfits_its_training_set() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dir_scratch = temp_dir("overfit");
    let dir = dir_scratch.path();
    let cfg = train_config(Arch::Vimednet, LossKind::Path, 60);
    let summary = nets::train(&dir, &cfg, &ds, nets::Start::Fresh, &cpu(), &mut |_| {}).unwrap();
    let (first, last) = (summary.history[0].train_loss, summary.history.last().unwrap().train_loss);
    println!("path loss on 45 training samples: {first:.3} → {last:.3} px² after {} epochs", summary.epochs);
    assert!(first / last >= 10.0, "path loss fell only {first} → {last}");
}

#[test]
fn checkpoints_round_trip_and_resume_equals_uninterrupted() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let (a_scratch, b_scratch) = (temp_dir("straight"), temp_dir("resumed"));
    let (a, b) = (a_scratch.path(), b_scratch.path());
    let cfg = train_config(Arch::Cimednet, LossKind::Path, 3);
    nets::train(&a, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    // "Killed" after epoch 2: a run with a smaller budget, then resumed to 3.
    nets::train(&b, &TrainConfig { epochs: 2, ..cfg.clone() }, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let err = nets::train(&b, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("already holds a run"), "{err}");
    nets::train(&b, &cfg, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap();
    let (ma, mb) = (Model::load(&a, nets::Checkpoint::Last, &dev).unwrap(), Model::load(&b, nets::Checkpoint::Last, &dev).unwrap());
    for ((na, va), (nb, vb)) in ma.net.params().iter().zip(mb.net.params()) {
        assert_eq!(na, nb);
        assert_eq!(max_diff(va.as_tensor(), vb.as_tensor()), 0.0, "{na} differs after resume");
    }
    assert!(!std::fs::read(a.join("log.jsonl")).unwrap().is_empty());

    // The loaded weights are the bytes in the file, read here with the safetensors crate
    // alone (not through nets' checkpoint reader).
    let bytes = std::fs::read(a.join("last.safetensors")).unwrap();
    let raw = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    for (name, var) in ma.net.params() {
        let view = raw.tensor(name).unwrap();
        let stored: Vec<f32> = view.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(view.shape(), var.as_tensor().dims(), "{name}");
        assert_eq!(stored, var.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap(), "{name} differs from the file");
    }

    // Resuming with other settings is refused.
    let other = TrainConfig { seed: 6, ..cfg.clone() };
    assert!(nets::train(&b, &other, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap_err().to_string().contains("refusing to resume"));

    // The header alone says what the run was trained on, as the whole file does.
    assert_eq!(Model::trained_on(&a, nets::Checkpoint::Best).unwrap(), DatasetKind::Smnist);
    assert_eq!(ma.dataset_kind, DatasetKind::Smnist);
    // A truncated checkpoint is an error naming the file; cut inside its header, for the
    // header reader too, and a file that is not a checkpoint is refused before its claimed
    // header size is allocated.
    let file = a.join("best.safetensors");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 3]).unwrap();
    let err = Model::load(&a, nets::Checkpoint::Best, &dev).unwrap_err().to_string();
    assert!(err.contains("best.safetensors"), "{err}");
    std::fs::write(&file, &bytes[..20]).unwrap();
    let err = Model::trained_on(&a, nets::Checkpoint::Best).unwrap_err().to_string();
    assert!(err.contains("best.safetensors") && err.contains("cut short"), "{err}");
    std::fs::write(&file, u64::MAX.to_le_bytes()).unwrap();
    let err = Model::trained_on(&a, nets::Checkpoint::Best).unwrap_err().to_string();
    assert!(err.contains("best.safetensors") && err.contains("not a checkpoint"), "{err}");
    // Weights of one network do not load into another.
    let (tensors, _) = (ma.net.params().iter().map(|(n, v)| (n.clone(), v.as_tensor().clone())).collect::<Vec<_>>(), ());
    let wrong = Net::from_tensors(net(Arch::Cimednet, Kind::Time, 40), tensors).unwrap_err().to_string();
    assert!(wrong.contains("shape"), "{wrong}");
}

#[test]
fn evaluation_reports_dtw_per_digit_and_rejects_mismatched_data() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let dir_scratch = temp_dir("eval");
    let dir = dir_scratch.path();
    nets::train(&dir, &train_config(Arch::Vimednet, LossKind::Path, 2), &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let model = Model::load(&dir, nets::Checkpoint::Best, &dev).unwrap();
    let data = nets::Data::load(&ds, Kind::ArcLength, &dev).unwrap();
    let test = &ds.manifest.splits.test;
    let idx = Tensor::from_vec(test.iter().map(|&i| i as u32).collect::<Vec<_>>(), test.len(), &dev).unwrap();
    let (report, paths) = nets::evaluate(&model, &ds, &data.images.index_select(&idx, 0).unwrap(), test, "test").unwrap();
    assert_eq!(report.samples.len(), test.len());
    assert_eq!(paths[0].nrows(), ds.path(test[0]).unwrap().nrows(), "predictions are integrated at the truth's sample count");
    assert!(report.overall.dtw_px.mean.is_finite() && report.per_digit.len() == 4);
    // A dataset made with other DMP constants is refused.
    let mut other = ds.clone();
    other.manifest.dmp_config = dmp::Config::with_basis(20);
    assert!(nets::evaluate(&model, &other, &data.images.index_select(&idx, 0).unwrap(), test, "test").is_err());
    // A missing dataset file is a typed error.
    assert!(synth::Dataset::read(&dir.join("nope")).is_err());
}

/// A model folder with `member-k.safetensors` beside its best checkpoint is an ensemble: its
/// raw outputs join each network's (by default their mean, the image's ink unseen here; with
/// `Combine::Majority`, that of the networks that read the image alike),
/// computed here from the networks loaded alone.
/// The last checkpoint is one network; a member of another head is refused, naming its file.
#[test]
fn a_model_folder_with_members_joins_their_raw_outputs() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let (a_scratch, b_scratch, c_scratch) = (temp_dir("ens-a"), temp_dir("ens-b"), temp_dir("ens-c"));
    let (a, b, c) = (a_scratch.path(), b_scratch.path(), c_scratch.path());
    let cfg = train_config(Arch::Vimednet, LossKind::Path, 1);
    nets::train(a, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    nets::train(b, &TrainConfig { seed: 6, ..cfg.clone() }, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let data = nets::Data::load(&ds, Kind::ArcLength, &dev).unwrap();
    let images = data.images.narrow(0, 0, 6).unwrap();
    let alone = |dir: &std::path::Path| Model::load(dir, nets::Checkpoint::Best, &dev).unwrap().predict(&images, 4).unwrap();
    let (pa, pb) = (alone(a), alone(b));
    assert_ne!(pa, pb, "two seeds give two networks");
    std::fs::copy(b.join("best.safetensors"), a.join(nets::member_file(1))).unwrap();
    let mut ensemble = Model::load(a, nets::Checkpoint::Best, &dev).unwrap();
    assert_eq!(ensemble.members.len(), 1);
    assert_eq!(ensemble.combine, nets::Combine::BestOnInk { margin: nets::INK_MARGIN }, "the default: the mean where no image is at hand");
    for ((e, x), y) in ensemble.predict(&images, 4).unwrap().iter().zip(&pa).zip(&pb) {
        assert!((e - (x + y) / 2.0).abs() <= 1e-6 * (1.0 + e.abs()), "{e} against the mean of {x} and {y}");
    }
    // By the majority, image by image: the mean where the two paths agree within
    // nets::AGREE_PX (the same segment count, DTW of their paths), else the first network's.
    ensemble.combine = nets::Combine::Majority { agree_px: nets::AGREE_PX };
    let head = ensemble.train.net.output();
    let solver = dmp::Solver::new(ensemble.dmp.clone()).unwrap();
    let p = head.outputs();
    for (i, e) in ensemble.predict(&images, 4).unwrap().chunks(p).enumerate() {
        let (x, y) = (&pa[i * p..(i + 1) * p], &pb[i * p..(i + 1) * p]);
        let flat = |o: &[f64]| dmp::path::flat_rows(&head.path(&solver, o, 64).unwrap());
        let (fx, fy) = (flat(x), flat(y));
        let d = metrics::dtw(metrics::Points::new(&fx, 2).unwrap(), metrics::Points::new(&fy, 2).unwrap(), &Default::default()).unwrap().px();
        let alike = d <= nets::AGREE_PX && head.count(x) == head.count(y);
        let want: Vec<f64> = if alike { x.iter().zip(y).map(|(x, y)| (x + y) / 2.0).collect() } else { x.to_vec() };
        for (e, w) in e.iter().zip(&want) {
            assert!((e - w).abs() <= 1e-6 * (1.0 + e.abs()), "image {i}: {e} against {w} (paths {d:.2} px apart)");
        }
    }
    assert!(Model::load(a, nets::Checkpoint::Last, &dev).unwrap().members.is_empty());
    // A network of the time-DMP head cannot be averaged with these.
    let time = TrainConfig { net: net(Arch::Vimednet, Kind::Time, 40), loss: LossKind::Param, ..cfg.clone() };
    nets::train(c, &time, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    std::fs::copy(c.join("best.safetensors"), a.join(nets::member_file(2))).unwrap();
    let err = Model::load(a, nets::Checkpoint::Best, &dev).unwrap_err().to_string();
    assert!(err.contains("member-2.safetensors") && err.contains("head"), "{err}");
}

/// A VIMEDNet of the paper's patch frame reads an image smaller than its training size as the
/// same image padded by hand to that size, centred, with its median (to the last bit), and
/// not as the image padded otherwise; a crop-frame model (the shipped one) pads nothing.
#[test]
fn a_patch_frame_vimednet_reads_a_small_image_padded_with_its_median() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let dir_scratch = temp_dir("padded");
    let dir = dir_scratch.path();
    nets::train(&dir, &train_config(Arch::Vimednet, LossKind::Path, 1), &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let model = Model::load(&dir, nets::Checkpoint::Best, &dev).unwrap();
    let (h, w) = (30usize, 37usize);
    let small: Vec<f32> = (0..h * w).map(|i| (i * 37 % 101) as f32 / 100.0).collect();
    let mut sorted = small.clone();
    sorted.sort_by(f32::total_cmp);
    let by_hand = |fill: f32| {
        let mut big = vec![fill; 40 * 40];
        for y in 0..h {
            for x in 0..w {
                big[(y + 5) * 40 + x + 1] = small[y * w + x];
            }
        }
        model.predict(&Tensor::from_vec(big, (1, 1, 40, 40), &dev).unwrap(), 1).unwrap()
    };
    let small_tensor = Tensor::from_vec(small.clone(), (1, 1, h, w), &dev).unwrap();
    let read = model.predict(&small_tensor, 1).unwrap();
    assert_eq!(read, by_hand(sorted[sorted.len() / 2]), "padded with the median, centred");
    assert_ne!(read, by_hand(0.0), "the fill is read");
    let tiny = Tensor::zeros((1, 1, 12, 37), candle_core::DType::F32, &dev).unwrap();
    assert!(model.padded(&tiny).unwrap().is_none(), "under the network's least input: not padded, refused as before");
    let shipped = Model::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-pen"), nets::Checkpoint::Best, &dev).unwrap();
    assert!(shipped.padded(&small_tensor).unwrap().is_none(), "a crop-frame model pads nothing");
}

#[test]
fn a_non_finite_loss_stops_training_and_keeps_the_last_good_checkpoint() {
    let mut ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let dir_scratch = temp_dir("nonfinite");
    let dir = dir_scratch.path();
    let cfg = train_config(Arch::Vimednet, LossKind::Path, 1);
    nets::train(&dir, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let good = std::fs::read(dir.join("last.safetensors")).unwrap();
    // Corrupt every target path (the manifest, and so the dataset hash, stays the same).
    let t = ds.arrays.get_mut(&synth::Array::PathsResampled).unwrap();
    for chunk in t.bytes.chunks_exact_mut(4) {
        chunk.copy_from_slice(&f32::NAN.to_le_bytes());
    }
    let err = nets::train(&dir, &TrainConfig { epochs: 2, ..cfg }, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("epoch 2") && err.contains("last good checkpoint") && err.contains("last.safetensors"), "{err}");
    assert_eq!(std::fs::read(dir.join("last.safetensors")).unwrap(), good, "the last good checkpoint is untouched");
}

/// `x`'s gradient of `Σ op(x)·probe` through candle's autograd (our op's `bwd`) against
/// central finite differences, value by value; `probe` is noise of `op`'s output shape.
fn assert_grad_matches_finite_differences(op: &dyn Fn(&Tensor) -> Tensor, x: &Var, seed: u64) {
    let dims = x.as_tensor().dims().to_vec();
    let probe = noise(op(x.as_tensor()).dims(), -1.0, 1.0, seed).unwrap();
    let f = |t: &Tensor| (op(t) * &probe).unwrap().sum_all().unwrap();
    let grad = f(x.as_tensor()).backward().unwrap().get(x.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let xv = x.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    for i in 0..xv.len() {
        let at = |d: f32| {
            let mut v = xv.clone();
            v[i] += d;
            f(&Tensor::from_vec(v, dims.as_slice(), &cpu()).unwrap()).to_scalar::<f32>().unwrap()
        };
        let fd = (at(1e-3) - at(-1e-3)) / 2e-3;
        assert!((fd - grad[i]).abs() < 1e-2, "{dims:?} element {i}: {} vs finite difference {fd}", grad[i]);
    }
}

#[test]
fn global_max_pool_matches_candle_forward_and_finite_differences_backward() {
    for (h, w) in [(5, 5), (3, 7), (1, 1)] {
        let x = Var::from_tensor(&noise((2, 3, h, w), -1.0, 1.0, 16).unwrap()).unwrap();
        let ours = nets::global_max_pool(x.as_tensor()).unwrap();
        assert_eq!(ours.dims(), &[2, 3]);
        let candle = x.as_tensor().max_keepdim(3).unwrap().max_keepdim(2).unwrap().flatten_from(1).unwrap();
        assert_eq!(max_diff(&ours, &candle), 0.0);
        assert_grad_matches_finite_differences(&|t| nets::global_max_pool(t).unwrap(), &x, 17);
    }
}

#[test]
fn max_pool_matches_candle_forward_and_finite_differences_backward() {
    // Backward is checked against finite differences, not candle: candle 0.11's
    // `max_pool2d` backward scales gradients by 1/4 (found while writing this test).
    for (h, w) in [(8, 8), (7, 9)] {
        let x = Var::from_tensor(&noise((2, 3, h, w), -1.0, 1.0, 14).unwrap()).unwrap();
        let ours = nets::max_pool2(x.as_tensor()).unwrap();
        assert_eq!(max_diff(&ours, &x.as_tensor().max_pool2d(2).unwrap()), 0.0);
        assert_grad_matches_finite_differences(&|t| nets::max_pool2(t).unwrap(), &x, 15);
    }
}

#[test]
fn vimednet_gradients_match_finite_differences() {
    // The whole chain — custom convolution and pooling, global max pool, tanh, linear —
    // against central differences of the network's own output, one weight at a time.
    let dev = cpu();
    let cfg = net(Arch::Vimednet, Kind::ArcLength, 24);
    let base = Net::new(cfg.clone(), 3, &dev).unwrap();
    let x = noise((2, 1, 24, 24), 0.0, 1.0, 16).unwrap();
    let probe = noise((2, 56), -1.0, 1.0, 17).unwrap();
    let objective = |n: &Net| (n.forward(&x).unwrap() * &probe).unwrap().sum_all().unwrap();
    let grads = objective(&base).backward().unwrap();
    let tensors: Vec<(String, Tensor)> = base.params().iter().map(|(k, v)| (k.clone(), v.as_tensor().copy().unwrap())).collect();
    for (name, index) in [("layers.0.weight", 7), ("layers.3.weight", 101), ("layers.9.weight", 333), ("layers.12.weight", 50)] {
        let g = grads.get(base.params().iter().find(|(k, _)| k == name).unwrap().1.as_tensor()).unwrap();
        let analytic = g.flatten_all().unwrap().to_vec1::<f32>().unwrap()[index] as f64;
        let at = |d: f64| {
            let moved: Vec<(String, Tensor)> = tensors
                .iter()
                .map(|(k, t)| {
                    if k != name {
                        return (k.clone(), t.clone());
                    }
                    let mut v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                    v[index] += d as f32;
                    (k.clone(), Tensor::from_vec(v, t.dims(), &dev).unwrap())
                })
                .collect();
            objective(&Net::from_tensors(cfg.clone(), moved).unwrap()).to_scalar::<f32>().unwrap() as f64
        };
        // Max pooling makes the output piecewise smooth: where a step crosses a switch of
        // maxima the central difference mixes two pieces, but the gradient (that of the
        // piece we are on) still equals the one-sided slope on that side.
        let d = 1e-3;
        let (plus, zero, minus) = (at(d), at(0.0), at(-d));
        let slopes = [(plus - minus) / (2.0 * d), (plus - zero) / d, (zero - minus) / d];
        let close = |fd: f64| (fd - analytic).abs() < 0.02 * (analytic.abs() + 0.05);
        assert!(slopes.iter().any(|&fd| close(fd)), "{name}[{index}]: autograd {analytic} vs finite differences {slopes:?}");
    }
}

/// Evaluation against known answers: the ground truth's own fitted parameters score at the
/// representation's floor, a translated prediction scores by the translation (an n-point
/// path against its copy moved by d aligns pairwise at distance d, so `dtw_px` ≤ d·n/(2n)
/// = d/2), and swapped axes are caught.
#[test]
fn scoring_known_parameters_gives_the_floor_the_shift_and_catches_swapped_axes() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let layout = dmp::Layout { kind: Kind::ArcLength, dim: 2, n_basis: 25 };
    let p = layout.len();
    let test = ds.manifest.splits.test.clone();
    let rows = |name: synth::Array| -> Vec<f64> {
        let all = ds.f64(name).unwrap();
        test.iter().flat_map(|&i| all[i * p..(i + 1) * p].to_vec()).collect()
    };
    let one = |layout| nets::Head { layout, segments: 1 };
    let score = |params: &[f64]| nets::score(&ds, one(layout), params, &test, "test", 40).unwrap().0.overall;
    let optimal = rows(synth::Array::AldmpOptimal);
    let floor = score(&optimal);
    // The path-optimal fit, scored against the stored (f32) path at its own point count:
    // mean 0.0055, worst 0.0081 px on this set when written.
    assert!(floor.dtw_px.mean < 0.01 && floor.dtw_px.max < 0.016, "path-optimal fit floor {:?}", floor.dtw_px);
    let eqs = score(&rows(synth::Array::AldmpFit));
    assert!(eqs.dtw_px.mean < 0.05 && eqs.dtw_px.mean > floor.dtw_px.mean, "eqs 16–20 fit {:?}", eqs.dtw_px);

    // y0 and g are the first and third blocks of 2 (dmp::Layout); moving both by d moves the
    // whole AL-DMP path by d (the system only sees g − y).
    let shift = |d: [f64; 2]| -> Vec<f64> {
        let mut v = optimal.clone();
        for k in 0..test.len() {
            for (block, axis) in [(0, 0), (0, 1), (2, 0), (2, 1)] {
                v[k * p + block * 2 + axis] += d[axis];
            }
        }
        v
    };
    for d in [1.0, 3.0] {
        for dir in [[d, 0.0], [0.0, d]] {
            let s = score(&shift(dir));
            assert!(s.dtw_px.max <= d / 2.0 + 0.01, "shift {dir:?}: {:?}", s.dtw_px);
            // Alignment along strokes parallel to the shift hides part of it, but digits run
            // in every direction (measured when written: dtw_px 0.27–0.43 d, mean aligned
            // distance 0.51–0.76 d, the vertical shifts lower).
            assert!(s.dtw_px.mean > 0.2 * d, "shift {dir:?}: {:?}", s.dtw_px);
            assert!(s.dtw_mean_aligned_px.mean > 0.4 * d && s.dtw_mean_aligned_px.mean <= d + 0.01, "shift {dir:?}: {:?}", s.dtw_mean_aligned_px);
        }
    }
    // Swapping x and y of every parameter block draws the digit mirrored about the diagonal.
    let mut swapped = optimal.clone();
    for k in 0..test.len() {
        for j in 0..p / 2 {
            swapped.swap(k * p + 2 * j, k * p + 2 * j + 1);
        }
    }
    assert!(score(&swapped).dtw_px.mean > 1.0, "swapped axes must be far off");
    // A time DMP fitted to the quintic trajectory, integrated over time, traces the path too.
    let time = dmp::Layout { kind: Kind::Time, ..layout };
    let all = ds.f64(synth::Array::DmpFit).unwrap();
    let tp: Vec<f64> = test.iter().flat_map(|&i| all[i * time.len()..(i + 1) * time.len()].to_vec()).collect();
    let t = nets::score(&ds, one(time), &tp, &test, "test", 40).unwrap().0.overall;
    assert!(t.dtw_px.mean < 0.1, "time-DMP fit {:?}", t.dtw_px);
    assert!(nets::score(&ds, one(layout), &optimal[..p], &test, "test", 40).is_err(), "a parameter count mismatch is an error");
}

#[test]
fn warmup_cosine_schedule_has_the_hand_computed_factors() {
    let s = nets::LrSchedule::WarmupCosine { warmup: 3, floor: 0.01 };
    // Warm-up: e/(w+1); then the cosine from 1 at epoch w+1 to the floor at the last epoch.
    for (epoch, want) in [(1, 0.25), (2, 0.5), (3, 0.75), (4, 1.0), (7, 0.01 + 0.99 * 0.5), (10, 0.01)] {
        assert!((s.factor(epoch, 10) - want).abs() < 1e-12, "epoch {epoch}: {} vs {want}", s.factor(epoch, 10));
    }
    assert_eq!(nets::LrSchedule::Constant.factor(5, 10), 1.0);
}

/// Fresh samples every epoch and a schedule that depends on the epoch budget: a run killed
/// right after a checkpoint and resumed ends with the same bytes as an uninterrupted one.
#[test]
fn fresh_samples_and_a_schedule_resume_exactly_after_a_kill() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let cfg = TrainConfig {
        schedule: nets::LrSchedule::WarmupCosine { warmup: 1, floor: 0.01 },
        fresh: Some(nets::FreshData { per_digit: 12, seed: 99 }),
        ..train_config(Arch::Vimednet, LossKind::Path, 3)
    };
    let (a_scratch, b_scratch) = (temp_dir("fresh-straight"), temp_dir("fresh-killed"));
    let (a, b) = (a_scratch.path(), b_scratch.path());
    let straight = nets::train(&a, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        nets::train(&b, &cfg, &ds, nets::Start::Fresh, &dev, &mut |e| {
            if let nets::Event::EpochEnd(log) = e
                && log.epoch == 2
            {
                panic!("killed after epoch 2's checkpoint");
            }
        })
    }));
    assert!(killed.is_err());
    let resumed = nets::train(&b, &cfg, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap();
    let (ma, mb) = (Model::load(&a, nets::Checkpoint::Last, &dev).unwrap(), Model::load(&b, nets::Checkpoint::Last, &dev).unwrap());
    for ((name, va), (_, vb)) in ma.net.params().iter().zip(mb.net.params()) {
        assert_eq!(max_diff(va.as_tensor(), vb.as_tensor()), 0.0, "{name} differs after resume");
    }
    let losses = |s: &nets::Summary| s.history.iter().map(|l| (l.train_loss, l.val_loss)).collect::<Vec<_>>();
    assert_eq!(losses(&straight), losses(&resumed));
    // The fresh samples are not the dataset's: the same run on the fixed split differs.
    let fixed_scratch = temp_dir("fresh-fixed");
    let fixed = fixed_scratch.path();
    let plain = nets::train(&fixed, &TrainConfig { fresh: None, ..cfg.clone() }, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    assert_ne!(plain.history[0].train_loss, straight.history[0].train_loss);
    // A changed epoch budget would change the schedule, so it is refused on resume.
    let err = nets::train(&b, &TrainConfig { epochs: 5, ..cfg.clone() }, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("train differ"), "{err}");
    // Fresh samples are for the path loss.
    let param_scratch = temp_dir("fresh-param");
    let param = param_scratch.path();
    let err = nets::train(&param, &TrainConfig { loss: LossKind::Param, ..cfg }, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("path loss only"), "{err}");
}

#[test]
fn meaningless_training_settings_are_refused_before_anything_is_written() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let base = train_config(Arch::Imednet, LossKind::Path, 1);
    let mut no_validation = ds.clone();
    let moved = std::mem::take(&mut no_validation.manifest.splits.validation);
    no_validation.manifest.splits.train.extend(moved);
    let cases: [(TrainConfig, &synth::Dataset, &str); 6] = [
        (TrainConfig { adam: AdamConfig { lr: 0.0, ..base.adam }, ..base.clone() }, &ds, "the learning rate must be finite and positive"),
        (TrainConfig { adam: AdamConfig { lr: f64::NAN, ..base.adam }, ..base.clone() }, &ds, "learning rate"),
        (TrainConfig { adam: AdamConfig { weight_decay: -1e-3, ..base.adam }, ..base.clone() }, &ds, "weight decay"),
        (TrainConfig { patience: 0, ..base.clone() }, &ds, "patience"),
        (TrainConfig { batch: 1_000_000, ..base.clone() }, &ds, "a batch of 1000000 is over the limit"),
        (base.clone(), &no_validation, "validation splits must both hold samples"),
    ];
    for (cfg, data, needle) in cases {
        let dir_scratch = temp_dir("refused");
        let dir = dir_scratch.path();
        std::fs::remove_dir_all(&dir).unwrap();
        let err = nets::train(&dir, &cfg, data, nets::Start::Fresh, &dev, &mut |_| {}).unwrap_err().to_string();
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!dir.exists(), "{needle}: nothing may be written");
    }
    let dir_scratch = temp_dir("no-checkpoint");
    let dir = dir_scratch.path();
    let err = nets::train(&dir, &base, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("nothing to resume") && err.contains("last.safetensors"), "{err}");
}

/// A checkpoint written before a setting existed (here: no `schedule` and `fresh` in its
/// run description) resumes as that setting's default instead of being refused.
#[test]
fn checkpoints_from_before_a_new_setting_still_resume() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let dir_scratch = temp_dir("older");
    let dir = dir_scratch.path();
    let cfg = train_config(Arch::Vimednet, LossKind::Path, 2);
    nets::train(&dir, &TrainConfig { epochs: 1, ..cfg.clone() }, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    let file = dir.join("last.safetensors");
    let bytes = std::fs::read(&file).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&meta.metadata().as_ref().unwrap()["im2path"]).unwrap();
    let train = doc["run"]["train"].as_object_mut().unwrap();
    assert!(train.remove("schedule").is_some() && train.remove("fresh").is_some());
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = st.tensors();
    let metadata = std::collections::HashMap::from([("im2path".to_string(), doc.to_string())]);
    std::fs::write(&file, safetensors::serialize(views, Some(metadata)).unwrap()).unwrap();
    let summary = nets::train(&dir, &cfg, &ds, nets::Start::Resume, &dev, &mut |_| {}).unwrap();
    assert_eq!(summary.epochs, 2);
}

/// Two Adam steps on loss = Σ θ² against PyTorch's update written out by hand in f64:
/// g ← ∇ + λθ; m ← β1 m + (1 − β1) g; v ← β2 v + (1 − β2) g²;
/// θ ← θ − lr · (m / (1 − β1ᵗ)) / (√(v / (1 − β2ᵗ)) + ε).
#[test]
fn two_adam_steps_equal_the_hand_computed_update_with_bias_correction() {
    let cfg = AdamConfig { lr: 0.1, beta1: 0.9, beta2: 0.999, eps: 1e-3, weight_decay: 0.01 };
    let start = [1.0f64, -2.0, 0.5];
    let theta = Var::from_vec(start.iter().map(|&v| v as f32).collect::<Vec<_>>(), 3, &cpu()).unwrap();
    let mut adam = nets::Adam::new(vec![theta.clone()], cfg).unwrap();
    let (mut want, mut m, mut v) = (start.to_vec(), [0.0f64; 3], [0.0f64; 3]);
    for t in 1..=2 {
        let loss = theta.as_tensor().sqr().unwrap().sum_all().unwrap();
        adam.step(&loss.backward().unwrap()).unwrap();
        for k in 0..3 {
            let g = 2.0 * want[k] + cfg.weight_decay * want[k];
            m[k] = cfg.beta1 * m[k] + (1.0 - cfg.beta1) * g;
            v[k] = cfg.beta2 * v[k] + (1.0 - cfg.beta2) * g * g;
            let (mh, vh) = (m[k] / (1.0 - cfg.beta1.powi(t)), v[k] / (1.0 - cfg.beta2.powi(t)));
            want[k] -= cfg.lr * mh / (vh.sqrt() + cfg.eps);
        }
        let got = theta.as_tensor().to_vec1::<f32>().unwrap();
        for k in 0..3 {
            // f32 arithmetic: about 1e-6; a missing bias correction would be off by ~0.1.
            assert!((got[k] as f64 - want[k]).abs() < 1e-5, "step {t}, θ{k}: {} vs {}", got[k], want[k]);
        }
    }
    assert_eq!(adam.steps(), 2);
}

/// The standardizer's statistics are the training rows' population mean and standard
/// deviation (a constant parameter gets 1), and raw(standardize(x)) = x.
#[test]
fn the_standardizer_fits_the_training_rows_and_round_trips() {
    // Rows (p = 3): the third parameter is constant on the training rows 0 and 2.
    let targets = [1.0, 10.0, 7.0, 100.0, -5.0, 3.0, 3.0, 30.0, 7.0];
    let s = nets::Standardizer::fit(&targets, 3, &[0, 2]).unwrap();
    assert_eq!(s.mean, vec![2.0, 20.0, 7.0]);
    assert_eq!(s.std, vec![1.0, 10.0, 1.0]);
    let raw = Tensor::from_vec(targets.iter().map(|&v| v as f32).collect::<Vec<_>>(), (3, 3), &cpu()).unwrap();
    let z = s.standardize(&raw).unwrap();
    assert_eq!(z.to_vec2::<f32>().unwrap()[0], vec![-1.0, -1.0, 0.0]);
    assert!(max_diff(&s.raw(&z).unwrap(), &raw) < 1e-5);
    assert!(nets::Standardizer::fit(&targets, 3, &[]).is_err());
}

/// Our tanh's backward pass against candle's own tanh, on a range that covers saturation.
#[test]
fn tanh_backward_matches_candles() {
    let xs: Vec<f32> = (0..2001).map(|i| (i as f32 - 1000.0) / 100.0).collect();
    let weights: Vec<f32> = (0..2001).map(|i| ((i * 37 % 11) as f32 - 5.0) / 5.0).collect();
    let w = Tensor::from_vec(weights, 2001, &cpu()).unwrap();
    let grad = |f: &dyn Fn(&Tensor) -> Tensor| {
        let x = Var::from_vec(xs.clone(), 2001, &cpu()).unwrap();
        let y = f(x.as_tensor());
        let grads = (y * &w).unwrap().sum_all().unwrap().backward().unwrap();
        grads.get(x.as_tensor()).unwrap().clone()
    };
    let ours = grad(&|x| nets::tanh(x).unwrap());
    let candles = grad(&|x| x.tanh().unwrap());
    assert!(max_diff(&ours, &candles) < 1e-6, "{}", max_diff(&ours, &candles));
}

#[test]
fn the_shipped_model_loads_from_bytes_and_its_image_frame_parameters_trace_its_path() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let from_dir = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let bytes = std::fs::read(dir.join("best.safetensors")).unwrap();
    let mut from_bytes = nets::Model::from_checkpoint_bytes(&bytes, "shipped", &Device::Cpu).unwrap();
    let verifier = std::fs::read(dir.join(nets::VERIFIER_FILE)).unwrap();
    from_bytes.verifier = Some(nets::Verifier::from_bytes(&verifier, "shipped verifier", &Device::Cpu).unwrap());
    let scene = synth::scene(&synth::SceneOptions { digit: 6, image_size: 160, digit_scale: 1.6, ink: synth::Ink::LightOnClutter, seed: 3 }).unwrap();
    let opts = nets::TraceOptions { points: 300, ..Default::default() };
    let (a, b) = (nets::trace(&from_dir, &scene.image, &opts).unwrap(), nets::trace(&from_bytes, &scene.image, &opts).unwrap());
    assert_eq!(a.params, b.params, "the same weights, whichever way they were read");
    // The grid-frame parameters mapped into image pixels, integrated independently, give
    // the path that `trace` mapped point by point through the crop.
    let head = from_dir.train.net.output();
    let solver = dmp::Solver::new(from_dir.dmp.clone()).unwrap();
    let mapped = head.path(&solver, &a.path_params(head).unwrap(), 300).unwrap();
    assert!(a.crop.is_some_and(|c| c.side > 40.0), "a 1.6× digit is cut from a crop larger than the grid");
    assert!((&mapped - &a.path).abs().max() < 1e-6, "mapped parameters trace the mapped path");
    let err = nets::Model::from_checkpoint_bytes(&bytes[..bytes.len() / 2], "half a file", &Device::Cpu).unwrap_err().to_string();
    assert!(err.starts_with("checkpoint: half a file:"), "{err}");
}

#[test]
fn auto_polarity_traces_both_ways_when_dark_clutter_fools_the_guess() {
    // A light 0 (an ellipse, 3 px stroke) on gray, and thin black hatching beside it that
    // makes the image look like dark ink to `locate::dark_ink`. Read as dark ink, only the
    // hatching stands out; read as light strokes, the 0 does: `Polarity::Auto` must find it.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let mut img = locate::Gray::new(160, 120, 0.6);
    let (c, r) = ([50.0, 60.0], [13.0, 20.0]);
    for y in 0..120 {
        for x in 0..160 {
            let (u, v) = ((x as f64 + 0.5 - c[0]) / r[0], (y as f64 + 0.5 - c[1]) / r[1]);
            if ((u.hypot(v) - 1.0) * 16.0).abs() < 1.5 {
                img.set(x, y, 0.95);
            }
            if x >= 100 && x < 150 && y >= 20 && y < 100 && (x + y) % 7 == 0 {
                img.set(x, y, 0.0);
            }
        }
    }
    assert!(locate::dark_ink(&img, &locate::LocateOptions::default()), "the hatching fools the polarity guess");
    let auto = nets::trace(&model, &img, &nets::TraceOptions::default()).unwrap();
    assert_eq!(auto.ink, nets::Ink::LightStrokes, "read as light strokes");
    let on_ellipse = |p: [f64; 2]| (((p[0] - c[0]) / r[0]).hypot((p[1] - c[1]) / r[1]) - 1.0).abs() * 16.0;
    let worst = (0..auto.path.nrows()).map(|i| on_ellipse([auto.path[(i, 0)], auto.path[(i, 1)]])).fold(0.0, f64::max);
    assert!(worst < 3.0, "every path point within about 3 px of the 0 (radial distance scaled to a 16 px radius), worst {worst:.2}");
    // Forced the other way, the same image gives a path off the 0.
    let dark = nets::TraceOptions { polarity: nets::Polarity::DarkInk, ..Default::default() };
    let forced = nets::trace(&model, &img, &dark).unwrap();
    assert!(forced.ink == nets::Ink::DarkInk && forced.agreement < auto.agreement);
}

#[test]
fn snapping_onto_the_ink_brings_the_shipped_models_path_closer_to_the_true_one() {
    // Generated scenes, whose true paths are known: a digit at 1× and at 2.5× (a 100 px
    // patch) at a random place. The snapped path is a refitted AL-DMP (its parameters
    // integrate to it) and, over the scenes, closer to the truth by DTW than the network's.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-aldmp");
    let model = nets::Model::load(&dir, nets::Checkpoint::Best, &Device::Cpu).unwrap();
    let head = model.train.net.output();
    let solver = Solver::new(model.dmp.clone()).unwrap();
    let (mut raw, mut snapped) = (Vec::new(), Vec::new());
    for (digit, scale, seed) in [(0, 1.0, 1), (6, 1.0, 2), (8, 2.5, 3), (9, 2.5, 4), (0, 2.5, 5), (8, 1.0, 6)] {
        let scene = synth::scene(&synth::SceneOptions { digit, image_size: 200, digit_scale: scale, ink: synth::Ink::LightOnClutter, seed }).unwrap();
        let n = scene.path.nrows();
        let dtw = |t: &nets::Traced| {
            let (p, q) = (dmp::path::flat_rows(&t.path), dmp::path::flat_rows(&scene.path));
            metrics::dtw(metrics::Points::new(&p, 2).unwrap(), metrics::Points::new(&q, 2).unwrap(), &Default::default()).unwrap().px()
        };
        let off = nets::trace(&model, &scene.image, &nets::TraceOptions { points: n, snap: None, ..Default::default() }).unwrap();
        let on = nets::trace(&model, &scene.image, &nets::TraceOptions { points: n, ..Default::default() }).unwrap();
        assert!(on.snapped && !off.snapped && on.crop == off.crop, "the same crop, snapped or not");
        let integrated = head.path(&solver, &on.path_params(head).unwrap(), n).unwrap();
        assert!((&integrated - &on.path).abs().max() < 1e-6, "the snapped parameters trace the snapped path");
        raw.push(dtw(&off));
        snapped.push(dtw(&on));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // Measured: 0.072 px against 0.254 (every scene closer).
    assert!(mean(&snapped) < 0.5 * mean(&raw) && snapped.iter().zip(&raw).all(|(s, r)| s < r), "snapped {snapped:?} against the network's {raw:?}");
}

/// A code width replaces exactly the decoder's narrow layers (the layer table's own count,
/// against sizes written out by hand), survives a checkpoint, and leaves a paper-sized
/// network's header as it was (no `code_width` key), so older checkpoints read as `None`.
#[test]
fn a_code_width_widens_only_the_decoders_narrow_layers_and_survives_a_checkpoint() {
    use nets::Layer::Linear;
    let (p, w) = (56, 64);
    let fc = |fin: usize, fout: usize| fin * fout + fout;
    // (arch, input, the paper's narrow layers, the same widened), as (fin, fout) pairs.
    let cases = [
        (Arch::Imednet, 40, vec![(200, 20), (20, 35), (35, p)], vec![(200, w), (w, w), (w, p)]),
        (Arch::Cimednet, 40, vec![(200, 20), (20, 35), (35, p)], vec![(200, w), (w, w), (w, p)]),
        (Arch::Vimednet, 40, vec![(200, 35), (35, p)], vec![(200, w), (w, p)]),
    ];
    for (arch, input, paper, wide) in cases {
        let (a, b) = (nets::table(arch, input, p, None), nets::table(arch, input, p, Some(w)));
        let linears = |t: &[nets::Layer]| t.iter().filter_map(|l| if let Linear { fin, fout } = *l { Some((fin, fout)) } else { None }).collect::<Vec<_>>();
        let (la, lb) = (linears(&a), linears(&b));
        assert_eq!(la[la.len() - paper.len()..], paper[..], "{arch:?}: the paper's decoder");
        assert_eq!(lb[lb.len() - wide.len()..], wide[..], "{arch:?}: widened");
        assert_eq!(la[..la.len() - paper.len()], lb[..lb.len() - wide.len()], "{arch:?}: the layers before are unchanged");
        assert_eq!(a.len(), b.len(), "{arch:?}: same depth");
        let delta = wide.iter().map(|&(i, o)| fc(i, o)).sum::<usize>() as i64 - paper.iter().map(|&(i, o)| fc(i, o)).sum::<usize>() as i64;
        assert_eq!(nets::parameter_count(&b) as i64 - nets::parameter_count(&a) as i64, delta, "{arch:?}");
    }
    let zero = nets::NetConfig { code_width: Some(0), ..net(Arch::Imednet, Kind::ArcLength, 40) };
    assert!(zero.validate().unwrap_err().to_string().contains("code width 0"));

    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    for (code_width, dir) in [(None, temp_dir("paper-code")), (Some(w), temp_dir("wide-code"))] {
        let dir = dir.path();
        let mut cfg = train_config(Arch::Vimednet, LossKind::Path, 1);
        cfg.net.code_width = code_width;
        nets::train(&dir, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
        let model = Model::load(&dir, nets::Checkpoint::Last, &dev).unwrap();
        assert_eq!(model.net.config().code_width, code_width);
        let bytes = std::fs::read(dir.join("last.safetensors")).unwrap();
        let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
        let header = &meta.metadata().as_ref().unwrap()["im2path"];
        assert_eq!(header.contains("code_width"), code_width.is_some(), "{header}");
    }
}

#[test]
fn fine_tuning_starts_from_the_given_weights_and_records_them() {
    let ds = tiny_dataset(DatasetKind::Smnist);
    let dev = cpu();
    let (a_scratch, b_scratch) = (temp_dir("pretrained"), temp_dir("fine-tuned"));
    let (a, b) = (a_scratch.path(), b_scratch.path());
    let cfg = train_config(Arch::Vimednet, LossKind::Path, 2);
    nets::train(&a, &cfg, &ds, nets::Start::Fresh, &dev, &mut |_| {}).unwrap();
    // One epoch at a learning rate far below f32's resolution of the weights: they stay the
    // weights of a's best checkpoint, which a fresh draw from the same seed is not.
    let still = TrainConfig { epochs: 1, adam: AdamConfig { lr: 1e-30, ..cfg.adam }, ..cfg.clone() };
    let init = a.join("best.safetensors");
    nets::train(&b, &still, &ds, nets::Start::FineTune(init.clone()), &dev, &mut |_| {}).unwrap();
    let (ma, mb) = (Model::load(&a, nets::Checkpoint::Best, &dev).unwrap(), Model::load(&b, nets::Checkpoint::Last, &dev).unwrap());
    let fresh = nets::Net::new(cfg.net.clone(), cfg.seed, &dev).unwrap();
    for (((name, va), (_, vb)), (_, v0)) in ma.net.params().iter().zip(mb.net.params()).zip(fresh.params()) {
        assert_eq!(max_diff(va.as_tensor(), vb.as_tensor()), 0.0, "{name} moved");
        assert!(max_diff(va.as_tensor(), v0.as_tensor()) > 0.0 || name.ends_with("bias"), "{name} is the seed's draw");
    }
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(b.join("config.json")).unwrap()).unwrap();
    assert_eq!(meta["init"], init.display().to_string());
    // Another network's weights are refused, naming the file.
    let other = TrainConfig { net: net(Arch::Cimednet, Kind::ArcLength, 40), ..still };
    let err = nets::train(temp_dir("mismatch").path(), &other, &ds, nets::Start::FineTune(init.clone()), &dev, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("best.safetensors") && err.contains("not weights of this network"), "{err}");
}

/// A model folder with `reader-member-k.safetensors` beside its reader reads labels with all
/// of them (from 1 up to the first one missing), and one that reads crops of another size is
/// refused, naming its file.
#[test]
fn a_model_folder_with_reader_members_loads_them_in_turn() {
    let dev = cpu();
    let scratch = temp_dir("reader-members");
    let dir = scratch.path();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/vimednet-pen/best.safetensors");
    std::fs::copy(shipped, dir.join("best.safetensors")).unwrap();
    let training = |seed| nets::ReaderTraining { epochs: 1, batch: 8, lr: 1e-3, seed, warp: None };
    let save = |grid: usize, seed: u64, file: &str| nets::Reader::new(grid, training(seed), "test".into(), &dev).unwrap().save(&dir.join(file)).unwrap();
    let networks = || Model::load(dir, nets::Checkpoint::Best, &dev).unwrap().reader.map(|r| r.networks());
    assert_eq!(networks(), None, "no reader file, no reader");
    save(40, 1, nets::READER_FILE);
    assert_eq!(networks(), Some(1));
    save(40, 2, &nets::reader_member_file(1));
    save(40, 3, &nets::reader_member_file(2));
    save(40, 4, &nets::reader_member_file(4));
    assert_eq!(networks(), Some(3), "members 1 and 2; 4 comes after the missing 3");
    save(24, 5, &nets::reader_member_file(3));
    let err = Model::load(dir, nets::Checkpoint::Best, &dev).unwrap_err().to_string();
    assert!(err.contains("reader-member-3.safetensors") && err.contains("24×24"), "{err}");
}
