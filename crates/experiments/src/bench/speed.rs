//! The speed suites measured side by side with a peer: training steps and inference latency
//! (against PyTorch, the same layer tables) and DTW (against dtaidistance, the same pairs'
//! sizes). Each writes `docs/results/{train,infer,dtw}_speed.{json,md}` from one run.

use std::path::Path;

use anyhow::Context;
use candle_core::{Device, Tensor};
use nets::{Adam, AdamConfig, Arch, Layer, Net, NetConfig, PathLoss, Tape};
use serde_json::{Value, json};

use super::peer::{self, Peer};
use crate::fsutil::write_atomic;
use crate::machine;

/// Batch of a training step (the paper's).
const BATCH: usize = 140;
/// Timed training steps per case, after one warm-up step.
const STEPS: usize = 8;
/// Grid points of the path loss.
const GRID: usize = 200;
/// Alternations of ours and the peer per training case.
const ROUNDS: usize = 2;

/// Every network and input size the speed goals name.
const TRAIN_CASES: &[(Arch, usize)] = &[
    (Arch::Imednet, 40),
    (Arch::Cimednet, 40),
    (Arch::Cimednet, 60),
    (Arch::Cimednet, 80),
    (Arch::Cimednet, 120),
    (Arch::Vimednet, 40),
    (Arch::Vimednet, 80),
    (Arch::Vimednet, 200),
];

/// Side of the square f32 product both sides time as the GEMM roof (the 4096²).
const ROOF_N: usize = 4096;

/// Multiply-adds of one sample's training step through `layers` on a `side`² image: the
/// forward pass, and the backward pass (each weight gradient as many as its forward product,
/// each input gradient as many again, none for the first layer with weights, whose input is
/// the image). Convolutions and linear layers only: pooling and tanh add no products.
pub fn multiply_adds(layers: &[Layer], side: usize) -> [f64; 2] {
    let (mut c, mut h, mut w) = (1usize, side, side);
    let (mut forward, mut backward, mut first) = (0f64, 0f64, true);
    for layer in layers {
        let macs = match *layer {
            Layer::Conv { cin, cout, k, pad } => {
                (h, w, c) = (h + 2 * pad + 1 - k, w + 2 * pad + 1 - k, cout);
                (cin * cout * k * k * h * w) as f64
            }
            Layer::Linear { fin, fout } => {
                (c, h, w) = (fout, 1, 1);
                (fin * fout) as f64
            }
            Layer::MaxPool2 => {
                (h, w) = (h / 2, w / 2);
                continue;
            }
            Layer::GlobalMaxPool => {
                (h, w) = (1, 1);
                continue;
            }
            Layer::Flatten => {
                (c, h, w) = (c * h * w, 1, 1);
                continue;
            }
            Layer::Tanh => continue,
        };
        forward += macs;
        backward += if first { macs } else { 2.0 * macs };
        first = false;
    }
    [forward, backward]
}

/// The GEMM roof, alternating ours ([`nets::gemm_rate`], faer) and the peer's (`torch.mm`),
/// [`ROUNDS`] times each, best of each: `{"ours_gflops", "peer"}`.
fn roof(peers: &[Peer]) -> Value {
    let (mut ours, mut peer): (f64, Result<Value, String>) = (0.0, Err(String::new()));
    for _ in 0..ROUNDS {
        ours = ours.max(nets::gemm_rate(ROOF_N, 3));
        match ask(peers, Peer::Pytorch, json!({"job": "roof", "threads": rayon::current_num_threads(), "n": ROOF_N, "repeats": 3})) {
            Ok(one) if f(&one["gflops"]) > peer.as_ref().map_or(0.0, |p| f(&p["gflops"])) => peer = Ok(one),
            Ok(_) => {}
            Err(why) if peer.is_err() => peer = Err(why),
            Err(_) => {}
        }
    }
    println!("GEMM roof {ROOF_N}²: ours {ours:.0} GFLOP/s, peer {}", peer.as_ref().map_or("—".to_string(), |p| format!("{:.0} GFLOP/s", f(&p["gflops"]))));
    json!({"n": ROOF_N, "ours_gflops": ours, "peer": peer.ok()})
}

/// VIMEDNet, what `predict` runs, at the sizes of Table II.
const INFER_SIZES: &[usize] = &[60, 80, 120, 200, 360, 680];
const INFER_BATCHES: &[usize] = &[1, 32];

fn net_config(arch: Arch, input: usize) -> NetConfig {
    NetConfig { arch, head: dmp::Kind::ArcLength, input, n_basis: 25, dim: 2, segments: 1, code_width: None }
}

/// The layer table both sides build.
fn layers(arch: Arch, input: usize) -> Value {
    json!(nets::table(arch, input, loss_params(), None))
}

/// The peer's result for one job, or the reason it is missing.
fn ask(peers: &[Peer], want: Peer, job: Value) -> Result<Value, String> {
    if !peers.contains(&want) {
        return Err(format!("not requested (pass --peer {})", if want == Peer::Pytorch { "pytorch" } else { "dtaidistance" }));
    }
    peer::run(&job)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The environment variable that makes `xtask bench --suite train` measure one case
/// (`NET:SIDE`) in this process and print its row as JSON: each case runs in a fresh process,
/// so its peak memory is its own, not what the allocator kept from the case before.
const CASE_VAR: &str = "IM2PATH_BENCH_CASE";

/// Forward + backward + Adam with the path loss (Φ·p), batch 140, on random images (speed
/// does not depend on them), per network and input size, each case in its own process (ours
/// and the peer's); peak resident memory per case.
pub fn train(out: &Path, peers: &[Peer]) -> anyhow::Result<()> {
    if let Ok(case) = std::env::var(CASE_VAR) {
        let (arch, side) = case
            .split_once(':')
            .and_then(|(a, s)| Some((Arch::from_name(a)?, s.parse().ok()?)))
            .with_context(|| format!("{CASE_VAR}={case}: expected NET:SIDE"))?;
        println!("{}", train_case(arch, side)?);
        return Ok(());
    }
    let exe = std::env::current_exe().context("finding this program")?;
    let a = AdamConfig::default();
    let mut rows = Vec::new();
    let mut peer: Result<Value, String> = Ok(json!({"results": []}));
    for &(arch, side) in TRAIN_CASES {
        // Ours and the peer alternate, ROUNDS times, each round in fresh processes; the best
        // round of each side is reported (this VM's speed drifts over minutes, so
        // alternating keeps the two sides under the same conditions).
        let mut ours: Option<Value> = None;
        for _ in 0..ROUNDS {
            let run = std::process::Command::new(&exe)
                .args(["bench", "--suite", "train"])
                .env(CASE_VAR, format!("{}:{side}", arch.name()))
                .stderr(std::process::Stdio::inherit())
                .output()
                .context("running one training case")?;
            anyhow::ensure!(run.status.success(), "the {} {side}×{side} case failed", arch.name());
            let text = String::from_utf8_lossy(&run.stdout);
            let row: Value = serde_json::from_str(text.lines().last().unwrap_or("")).context("reading a case's result")?;
            println!("ours {} {side}×{side}: {:.0} samples/s, peak {:.0} MiB", arch.name(), f(&row["samples_per_second"]), f(&row["peak_rss_mib"]));
            ours = faster(ours, row);
            let job = json!({"job": "train", "threads": rayon::current_num_threads(), "batch": BATCH, "steps": STEPS,
                "adam": {"lr": a.lr, "beta1": a.beta1, "beta2": a.beta2, "eps": a.eps, "weight_decay": a.weight_decay},
                "phi_rows": loss_params(), "phi_cols": 2 * GRID,
                "cases": [{"net": arch.name(), "input": side, "layers": layers(arch, side)}]});
            match (ask(peers, Peer::Pytorch, job), &mut peer) {
                (Ok(mut one), Ok(all)) => {
                    let row = one["results"].as_array_mut().and_then(|r| r.pop()).context("the peer returned no row")?;
                    println!("peer {} {side}×{side}: {:.0} samples/s", arch.name(), f(&row["samples_per_second"]));
                    let list = all["results"].as_array_mut().expect("an array");
                    let before = list.iter().position(|p| p["net"] == row["net"] && p["input"] == row["input"]).map(|k| list.remove(k));
                    list.extend(faster(before, row));
                    all["peer"] = one["peer"].take();
                    all["threads"] = one["threads"].take();
                }
                (Err(why), Ok(_)) => peer = Err(why),
                _ => {}
            }
        }
        rows.extend(ours.map(|mut row| {
            row["gflop_per_sample"] = json!(2.0 * multiply_adds(&nets::table(arch, side, loss_params(), None), side).iter().sum::<f64>() / 1e9);
            row
        }));
    }
    let roof = roof(peers);
    let doc = json!({"command": "cargo xtask bench --suite train --peer pytorch", "machine": machine(), "batch": BATCH, "steps": STEPS,
        "loss": format!("path (Φ·p, {GRID} points)"), "optimizer": "Adam (lr 5e-4, eps 1e-3, weight decay 2.5e-5)",
        "roof": roof, "results": rows, "peer": peer.as_ref().ok(), "peer_missing": peer.as_ref().err()});
    let peer_roof = roof["peer"]["gflops"].as_f64();
    let mut md = format!(
        "# Training throughput, side by side\n\nProduced by `cargo xtask bench --suite train --peer pytorch` on {}: forward + backward + \
         Adam with the path loss as Φ·p ({GRID} points), batch {BATCH}, mean of {STEPS} steps after one warm-up, best of {ROUNDS} alternating rounds per side, the same layer \
         tables on both sides (`nets::table`, sent to `bench/pytorch/peer.py`). Each case runs in its own process on both sides; peak memory is that \
         process's resident peak (`VmHWM`, read before the autograd step runs). `autograd samples/s`: the same step through candle's autograd and \
         `Adam::step` (how training ran before `nets::Tape`), timed in the same process after ours, with candle-core as the workspace builds it \
         (opt-level 0 in the dev profile since 2026-12-25, where it ran at about 0.4 times its opt-level-1 speed; `Cargo.toml`).\n\n{}\n\n\
         The peer is at its best: each figure is the fastest of eager PyTorch with the default, foreach and fused Adam and torch.compile (inductor) \
         with fused Adam, named in `peer's best` (`train_speed.json` has every one); its peak memory is its process's peak less the interpreter's \
         own with torch imported.\n\n\
         **The GEMM roof**: an f32 product of two {ROOF_N}² matrices on the same threads, best of 3 after one untimed, {ROUNDS} alternating rounds: \
         ours (faer, `nets::gemm_rate`) {:.0} GFLOP/s, the peer's `torch.mm` {}. `GFLOP/s` below is the step's products (2 FLOP per multiply-add of \
         every convolution and linear layer, forward and backward, no input gradient for the first; pooling, tanh and Adam not counted, \
         `gflop_per_sample` in the JSON) over its time, and `of roof` that rate over `torch.mm`'s.\n\n\
         | net | input | parameters | forward s | backward s | Adam s | ours samples/s | peer samples/s | peer's best | ours / peer | ours GFLOP/s (of roof) | peer GFLOP/s (of roof) | ours peak MiB | peer peak MiB | autograd samples/s | ours / autograd |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        machine(),
        peer_line(&peer),
        f(&roof["ours_gflops"]),
        peer_roof.map_or("— (no peer)".to_string(), |g| format!("{g:.0} GFLOP/s"))
    );
    let rate = |samples: f64, per_sample: f64| match peer_roof {
        Some(top) => format!("{:.0} ({:.0} %)", samples * per_sample, 100.0 * samples * per_sample / top),
        None => format!("{:.0}", samples * per_sample),
    };
    for r in &rows {
        let p = peer_row(&peer, |p| p["net"] == r["net"] && p["input"] == r["input"]);
        let theirs = p.map(|p| f(&p["samples_per_second"]));
        md += &format!(
            "| {} | {}×{} | {} | {:.3} | {:.3} | {:.3} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.2} |\n",
            r["net"].as_str().unwrap_or(""),
            r["input"],
            r["input"],
            r["parameters"],
            f(&r["forward_s"]),
            f(&r["backward_s"]),
            f(&r["adam_s"]),
            f(&r["samples_per_second"]),
            cell(theirs, 0),
            p.and_then(|p| p["config"].as_str()).unwrap_or("—"),
            cell(theirs.map(|t| f(&r["samples_per_second"]) / t), 2),
            rate(f(&r["samples_per_second"]), f(&r["gflop_per_sample"])),
            theirs.map_or("—".to_string(), |t| rate(t, f(&r["gflop_per_sample"]))),
            cell(r["peak_rss_mib"].as_f64(), 0),
            cell(p.and_then(|p| p["peak_rss_mib"].as_f64()), 0),
            f(&r["autograd_samples_per_second"]),
            f(&r["samples_per_second"]) / f(&r["autograd_samples_per_second"]),
        );
    }
    md += "\nWhere our step's time goes, per layer (mean seconds per step of the fastest round, forward / backward; `Tape::layer_seconds`; \
           flatten costs nothing, the layers below the first convolution or linear layer get no backward pass):\n";
    for r in &rows {
        md += &format!("\n{} {}×{}: ", r["net"].as_str().unwrap_or(""), r["input"], r["input"]);
        let parts: Vec<String> = r["layers"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|l| l["layer"] != "flatten")
            .map(|l| format!("{} {:.4} / {:.4}", l["layer"].as_str().unwrap_or(""), f(&l["forward_s"]), f(&l["backward_s"])))
            .collect();
        md += &parts.join("; ");
        md += "\n";
    }
    publish(out, "train_speed", &doc, &md)
}

/// One training case measured in this process: its row of `train_speed.json`. The step is
/// what `train` runs (`nets::Tape`); the same step through candle's autograd and
/// `Adam::step` (how training ran before the tape) is timed after it, for the
/// `autograd samples/s` column.
fn train_case(arch: Arch, side: usize) -> anyhow::Result<Value> {
    let dev = Device::Cpu;
    let solver = dmp::Solver::new(dmp::Config::default())?;
    let loss = PathLoss::new(&solver.sensitivities(dmp::Kind::ArcLength, &dmp::path::uniform_grid(GRID), 2)?, &dev)?;
    let net = Net::new(net_config(arch, side), 1, &dev)?;
    let mut adam = Adam::new(net.params().iter().map(|(_, v)| v.clone()).collect(), AdamConfig::default())?;
    let x = Tensor::rand(0f32, 1.0, (BATCH, 1, side, side), &dev)?;
    let target = Tensor::rand(0f32, 40.0, (BATCH, 2 * GRID), &dev)?;
    let (images, paths) = (x.flatten_all()?.to_vec1::<f32>()?, target.flatten_all()?.to_vec1::<f32>()?);
    let mut tape = Tape::new(&net, &adam)?;
    let mut grad = vec![0f32; BATCH * loss_params()];
    // Per-layer seconds after the warm-up step and after the last one.
    let mut profile: Vec<Vec<[f64; 2]>> = Vec::new();
    // One step in its three phases, timed separately so the table shows where time goes.
    let mut step = || -> anyhow::Result<[f64; 3]> {
        let t0 = std::time::Instant::now();
        tape.input(BATCH, side, side).copy_from_slice(&images);
        loss.gradient(tape.forward()?, &paths, None, BATCH, &mut grad)?;
        let t1 = std::time::Instant::now();
        tape.backward(&grad)?;
        let t2 = std::time::Instant::now();
        tape.step(&mut adam);
        let t3 = std::time::Instant::now();
        profile.truncate(1);
        profile.push(tape.layer_seconds().to_vec());
        Ok([(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64()])
    };
    let phases = mean_phases(&mut step)?;
    let layers: Vec<Value> = net
        .config()
        .layers()
        .iter()
        .zip(profile[1].iter().zip(&profile[0]))
        .map(|(layer, (end, warm))| json!({"layer": describe(layer), "forward_s": (end[0] - warm[0]) / STEPS as f64, "backward_s": (end[1] - warm[1]) / STEPS as f64}))
        .collect();
    let peak = peer::peak_rss_mib();
    drop(tape);
    let mut autograd = || -> anyhow::Result<[f64; 3]> {
        let t0 = std::time::Instant::now();
        let l = loss.loss(&net.forward(&x)?, &target)?;
        let t1 = std::time::Instant::now();
        let grads = l.backward()?;
        let t2 = std::time::Instant::now();
        adam.step(&grads)?;
        let t3 = std::time::Instant::now();
        Ok([(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64()])
    };
    let before: f64 = mean_phases(&mut autograd)?.iter().sum();
    let per_step: f64 = phases.iter().sum();
    Ok(json!({"net": arch.name(), "input": side, "parameters": net.parameter_count(), "seconds_per_step": per_step,
        "forward_s": phases[0], "backward_s": phases[1], "adam_s": phases[2], "samples_per_second": BATCH as f64 / per_step,
        "autograd_samples_per_second": BATCH as f64 / before, "peak_rss_mib": peak, "layers": layers}))
}

/// A layer of a table in a few words, for the per-layer profile.
fn describe(layer: &Layer) -> String {
    match *layer {
        Layer::Conv { cin, cout, k, pad } => format!("conv {cin}→{cout} {k}×{k}{}", if pad > 0 { format!(" pad {pad}") } else { String::new() }),
        Layer::MaxPool2 => "max pool 2×2".into(),
        Layer::GlobalMaxPool => "global max pool".into(),
        Layer::Flatten => "flatten".into(),
        Layer::Linear { fin, fout } => format!("linear {fin}→{fout}"),
        Layer::Tanh => "tanh".into(),
    }
}

/// The mean time of each phase of `step` over [`STEPS`] runs after one warm-up.
fn mean_phases(step: &mut dyn FnMut() -> anyhow::Result<[f64; 3]>) -> anyhow::Result<[f64; 3]> {
    step()?;
    let mut phases = [0f64; 3];
    for _ in 0..STEPS {
        let t = step()?;
        (0..3).for_each(|i| phases[i] += t[i] / STEPS as f64);
    }
    Ok(phases)
}

/// The row with more samples/s.
fn faster(best: Option<Value>, row: Value) -> Option<Value> {
    match best {
        Some(b) if f(&b["samples_per_second"]) >= f(&row["samples_per_second"]) => Some(b),
        _ => Some(row),
    }
}

/// P, the AL-DMP parameters the path loss multiplies.
pub fn loss_params() -> usize {
    dmp::Layout { kind: dmp::Kind::ArcLength, dim: 2, n_basis: 25 }.len()
}

/// Input pixels each side times per inference case, at least (see [`infer_repeats`]).
const INFER_TIMED_PIXELS: usize = 4_000_000;

/// Timed calls of one inference case: at least `repeats`, more for small inputs, until
/// [`INFER_TIMED_PIXELS`] input pixels are timed, at most 20 × `repeats`. A pass at 60 px
/// batch 1 takes about 0.1 ms, where one preempted call of 20 moved the best by half;
/// `bench/pytorch/peer.py` counts its calls by the same rule.
fn infer_repeats(repeats: usize, side: usize, batch: usize) -> usize {
    (INFER_TIMED_PIXELS / (side * side * batch).max(1)).clamp(repeats, 20 * repeats)
}

/// VIMEDNet forward latency at batch 1 and 32, best of `infer_repeats` calls, at every
/// Table II size.
pub fn infer(out: &Path, peers: &[Peer]) -> anyhow::Result<()> {
    let dev = Device::Cpu;
    let net = Net::new(net_config(Arch::Vimednet, 80), 1, &dev)?;
    let repeats = 20;
    let job = json!({"job": "infer", "threads": rayon::current_num_threads(), "repeats": repeats, "timed_pixels": INFER_TIMED_PIXELS, "batches": INFER_BATCHES,
        "cases": INFER_SIZES.iter().map(|&s| json!({"net": "vimednet", "input": s, "layers": layers(Arch::Vimednet, s)})).collect::<Vec<_>>()});
    // Ours and the peer alternate ROUNDS times; each figure is its side's best over all rounds.
    let mut best = vec![f64::INFINITY; INFER_SIZES.len() * INFER_BATCHES.len()];
    let mut peer: Result<Value, String> = Err("not run".into());
    for _ in 0..ROUNDS {
        for (k, (&side, &batch)) in INFER_SIZES.iter().flat_map(|s| INFER_BATCHES.iter().map(move |b| (s, b))).enumerate() {
            let x = Tensor::rand(0f32, 1.0, (batch, 1, side, side), &dev)?;
            net.infer(&x)?;
            for _ in 0..infer_repeats(repeats, side, batch) {
                let t = std::time::Instant::now();
                net.infer(&x)?;
                best[k] = best[k].min(t.elapsed().as_secs_f64());
            }
        }
        peer = match (ask(peers, Peer::Pytorch, job.clone()), peer) {
            (Ok(mut now), Ok(before)) => {
                // Each row keeps the faster round's figure and the configuration that gave it.
                for (row, old) in now["results"].as_array_mut().into_iter().flatten().zip(before["results"].as_array().into_iter().flatten()) {
                    if f(&old["best_seconds"]) < f(&row["best_seconds"]) {
                        *row = old.clone();
                    }
                }
                Ok(now)
            }
            (now, _) => now,
        };
    }
    let rows: Vec<Value> = INFER_SIZES
        .iter()
        .flat_map(|s| INFER_BATCHES.iter().map(move |b| (*s, *b)))
        .zip(&best)
        .map(|((side, batch), &t)| json!({"net": "vimednet", "input": side, "batch": batch, "best_seconds": t}))
        .collect();
    let doc = json!({"command": "cargo xtask bench --suite infer --peer pytorch", "machine": machine(), "repeats": repeats, "timed_pixels": INFER_TIMED_PIXELS,
        "results": rows, "peer": peer.as_ref().ok(), "peer_missing": peer.as_ref().err()});
    let mut md = format!(
        "# Inference latency, side by side\n\nProduced by `cargo xtask bench --suite infer --peer pytorch` on {}: VIMEDNet (AL-DMP \
         head) forward pass as `predict` runs it (`Net::infer`), best of {repeats} calls after one warm-up (more for small inputs: until {} M input pixels are timed, at most {}) in each of {ROUNDS} alternating rounds per side, the same layer table on both sides.\n\n{}\n\n\
         The peer is at its best: each figure is the fastest of PyTorch eager (inference_mode), channels_last, torch.compile and ONNX Runtime \
         (the same layers exported from PyTorch; CPU, every graph optimization), named in `peer's best`; `infer_speed.json` has every one.\n\n\
         | input | batch | ours ms | peer ms | peer's best | peer / ours (speed-up) |\n|---|---|---|---|---|---|\n",
        machine(),
        INFER_TIMED_PIXELS / 1_000_000,
        20 * repeats,
        peer_line(&peer)
    );
    for r in &rows {
        let p = peer_row(&peer, |p| p["input"] == r["input"] && p["batch"] == r["batch"]);
        let theirs = p.map(|p| f(&p["best_seconds"]));
        let ours = f(&r["best_seconds"]);
        md += &format!(
            "| {}×{} | {} | {:.3} | {} | {} | {} |\n",
            r["input"],
            r["input"],
            r["batch"],
            ours * 1e3,
            cell(theirs.map(|t| t * 1e3), 3),
            p.and_then(|p| p["config"].as_str()).unwrap_or("—"),
            cell(theirs.map(|t| t / ours), 2)
        );
    }
    publish(out, "infer_speed", &doc, &md)
}

/// Rounds of the DTW suite, ours and the peer alternating.
const DTW_ROUNDS: usize = 3;

/// DTW of random 2-D 500-point pairs, exact (no band), cost only; best of 20 passes in each of
/// `DTW_ROUNDS` alternating rounds.
pub fn dtw(out: &Path, peers: &[Peer]) -> anyhow::Result<()> {
    // Unequal lengths, as a user's two paths are, and one pair per timed call.
    let (n, m, pairs, repeats, seed) = (500usize, 537usize, 20usize, 20usize, 7u64);
    let mut state = seed;
    let mut next = move || {
        // xorshift64*: any fixed stream does; the values do not change the work.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 * 40.0
    };
    let data: Vec<(Vec<f64>, Vec<f64>)> = (0..pairs).map(|_| ((0..2 * n).map(|_| next()).collect(), (0..2 * m).map(|_| next()).collect())).collect();
    // Each pair timed alone, its best of `repeats` calls; the median over the pairs.
    let time = |options: metrics::DtwOptions| -> anyhow::Result<f64> {
        let mut per_pair = Vec::with_capacity(pairs);
        for (a, b) in &data {
            let mut best = f64::INFINITY;
            for _ in 0..repeats {
                let t = std::time::Instant::now();
                let r = metrics::dtw(metrics::Points::new(a, 2)?, metrics::Points::new(b, 2)?, &options)?;
                std::hint::black_box(r.cost);
                best = best.min(t.elapsed().as_secs_f64());
            }
            per_pair.push(best);
        }
        per_pair.sort_by(f64::total_cmp);
        Ok(per_pair[pairs / 2])
    };
    // This VM's speed drifts over seconds: the two sides alternate, and each keeps its best
    // round.
    let (mut best, mut rows, mut peer) = (f64::INFINITY, f64::INFINITY, Err("not run".to_string()));
    for _ in 0..DTW_ROUNDS {
        best = best.min(time(metrics::DtwOptions::default())?);
        // A band wider than the sequences selects the row-by-row kernel: the same result,
        // the kernel every evaluation used before the anti-diagonal one.
        rows = rows.min(time(metrics::DtwOptions { band: Some(m), with_path: false })?);
        let round = ask(peers, Peer::Dtaidistance, json!({"job": "dtw", "n": n, "m": m, "pairs": pairs, "repeats": repeats, "seed": seed}));
        let seconds = |r: &Result<Value, String>| r.as_ref().map_or(f64::INFINITY, |p| f(&p["best_seconds_per_pair"]));
        if round.is_ok() && seconds(&round) < seconds(&peer) || peer.is_err() {
            peer = round;
        }
    }
    println!("ours dtw {n}×{m}: {:.3} ms per pair (row kernel {:.3} ms)", best * 1e3, rows * 1e3);
    let theirs = peer.as_ref().ok().map(|p| f(&p["best_seconds_per_pair"]));
    let doc = json!({"command": "cargo xtask bench --suite dtw --peer dtaidistance", "machine": machine(), "n": n, "m": m, "pairs": pairs,
        "repeats": repeats, "rounds": DTW_ROUNDS, "ours_best_seconds_per_pair": best, "ours_row_kernel_best_seconds_per_pair": rows, "peer": peer.as_ref().ok(), "peer_missing": peer.as_ref().err()});
    let md = format!(
        "# DTW speed, side by side\n\nProduced by `cargo xtask bench --suite dtw --peer dtaidistance` on {}: exact DTW (no band, cost \
         only) of {pairs} random 2-D pairs of {n} and {m} points, each pair timed alone (one call, as a user's crate makes it; its best of {repeats} calls, the median over the pairs), \
         in each of {DTW_ROUNDS} rounds, ours and the peer alternating, each side's best round. Ours sums Euclidean point distances \
         (`metrics::dtw`, the paper's metric); dtaidistance's `dtw_ndim.distance_fast` sums squared distances and takes one root at \
         the end, so it does one square root fewer per cell: the same table, slightly less work.\n\n{}\n\n\
         | ours ms / pair (anti-diagonal kernel) | ours, row kernel | peer ms / pair | peer / ours (speed-up) |\n|---|---|---|---|\n| {:.3} | {:.3} | {} | {} |\n",
        machine(),
        peer_line(&peer),
        best * 1e3,
        rows * 1e3,
        cell(theirs.map(|t| t * 1e3), 3),
        cell(theirs.map(|t| t / best), 2)
    );
    publish(out, "dtw_speed", &doc, &md)
}

/// Writes `STEM.json` and `STEM.md` into `out` and prints the Markdown.
fn publish(out: &Path, stem: &str, doc: &Value, md: &str) -> anyhow::Result<()> {
    write_atomic(&out.join(format!("{stem}.json")), serde_json::to_string_pretty(doc)?.as_bytes()).with_context(|| format!("writing {stem}.json"))?;
    write_atomic(&out.join(format!("{stem}.md")), md.as_bytes()).with_context(|| format!("writing {stem}.md"))?;
    println!("{md}");
    Ok(())
}

fn peer_line(peer: &Result<Value, String>) -> String {
    match peer {
        Ok(p) => match p["threads"].as_u64() {
            Some(t) => format!("Peer: {}, {t} threads (ours: {} rayon threads).", p["peer"].as_str().unwrap_or("?"), rayon::current_num_threads()),
            None => format!("Peer: {} (single-threaded, as ours).", p["peer"].as_str().unwrap_or("?")),
        },
        Err(why) => format!("Peer columns missing: {why}."),
    }
}

fn peer_row<'a>(peer: &'a Result<Value, String>, matches: impl Fn(&Value) -> bool) -> Option<&'a Value> {
    peer.as_ref().ok()?["results"].as_array()?.iter().find(|p| matches(p))
}

fn cell(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => "—".into(),
    }
}
