"""The PyTorch (and dtaidistance) side of `cargo xtask bench --peer pytorch`.

Reads one JSON job on stdin, written by xtask from our own layer tables (`nets::table`),
so both sides run identical work: the same layers in the same order, the same batch, Adam
with the same settings, the path loss as Φ·p with our Φ's shape. Prints one JSON result
on stdout. Never imported by the project; optional at run time (xtask says when the peer
columns are missing).

Each job tries the peer's configurations and reports the fastest, naming it (`config`), with
every configuration tried (`configs`, an `error` where one does not run here): for training,
eager with the default, foreach and fused Adam, and torch.compile (inductor) with fused Adam;
for inference, eager under inference_mode, channels_last, torch.compile, and ONNX Runtime on the
same layers exported from PyTorch (CPU, every graph optimization). Peak memory is the
process's peak less its resident memory with torch imported, before the first case.

Jobs:
  {"job": "train", "threads", "batch", "steps", "adam": {...}, "phi_rows", "phi_cols",
   "cases": [{"net", "input", "layers": [...]}]}
  {"job": "infer", "threads", "repeats", "timed_pixels", "batches": [1, 32], "cases": [{"net", "input", "layers"}]}
  {"job": "dtw", "n", "m", "pairs", "repeats", "seed"}
  {"job": "roof", "threads", "n", "repeats"}: torch.mm of two n × n f32 matrices, GFLOP/s
"""

import json
import sys
import time


def status_mib(key):
    """The field `key` (e.g. "VmHWM", "VmRSS") of /proc/self/status, MiB; None where unreadable."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def peak_rss_mib():
    """The process's resident peak so far, MiB."""
    return status_mib("VmHWM")


def build(layers):
    import torch.nn as nn

    mods = []
    for layer in layers:
        if isinstance(layer, str):
            kind, args = layer, {}
        else:
            ((kind, args),) = layer.items()
        if kind == "Conv":
            conv = nn.Conv2d(args["cin"], args["cout"], args["k"], padding=args["pad"])
            nn.init.xavier_uniform_(conv.weight)
            nn.init.zeros_(conv.bias)
            mods.append(conv)
        elif kind == "Linear":
            lin = nn.Linear(args["fin"], args["fout"])
            nn.init.xavier_uniform_(lin.weight)
            nn.init.zeros_(lin.bias)
            mods.append(lin)
        elif kind == "MaxPool2":
            mods.append(nn.MaxPool2d(2))
        elif kind == "GlobalMaxPool":
            mods.append(nn.AdaptiveMaxPool2d(1))
            mods.append(nn.Flatten())
        elif kind == "Flatten":
            mods.append(nn.Flatten())
        elif kind == "Tanh":
            mods.append(nn.Tanh())
        else:
            raise ValueError(f"unknown layer {kind}")
    return nn.Sequential(*mods)


def rss_mib():
    """The process's resident memory now, MiB (the interpreter's baseline before a case)."""
    return status_mib("VmRSS")


def adam(torch, params, a, variant):
    """torch.optim.Adam with our settings, its loop implementation `variant`: the default
    (PyTorch's choice), "foreach" (multi-tensor) or "fused" (one kernel)."""
    extra = {"foreach": {"foreach": True}, "fused": {"fused": True}}.get(variant, {})
    return torch.optim.Adam(params, lr=a["lr"], betas=(a["beta1"], a["beta2"]), eps=a["eps"], weight_decay=a["weight_decay"], **extra)


# The training configurations tried, fastest reported: eager with each Adam variant, then
# torch.compile (inductor) of the network with fused Adam, where it compiles.
TRAIN_CONFIGS = [("eager", "default"), ("eager", "foreach"), ("eager", "fused"), ("compile", "fused")]


def train_one(torch, job, case, mode, variant):
    """Mean seconds per step (forward, backward, Adam) of one configuration."""
    torch.manual_seed(1)
    b, steps = job["batch"], job["steps"]
    m_points = job["phi_cols"] // 2
    net = build(case["layers"])
    opt = adam(torch, net.parameters(), job["adam"], variant)
    model = torch.compile(net) if mode == "compile" else net
    side = case["input"]
    x = torch.rand(b, 1, side, side)
    phi_t = torch.randn(job["phi_rows"], job["phi_cols"])
    target = torch.rand(b, job["phi_cols"]) * 40.0

    def step():
        t0 = time.perf_counter()
        out = model(x)
        loss = ((out @ phi_t - target) ** 2).sum() / (2.0 * m_points * b)
        t1 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        t2 = time.perf_counter()
        opt.step()
        t3 = time.perf_counter()
        return [t1 - t0, t2 - t1, t3 - t2]

    # Warm-up: compilation (and its recompiles) happen here, not in the timed steps.
    for _ in range(3 if mode == "compile" else 1):
        step()
    phases = [0.0, 0.0, 0.0]
    for _ in range(steps):
        t = step()
        phases = [p + q / steps for p, q in zip(phases, t)]
    return phases


def train(job):
    import torch

    torch.set_num_threads(job["threads"])
    baseline = rss_mib()
    rows = []
    for case in job["cases"]:
        tried = []
        for mode, variant in TRAIN_CONFIGS:
            name = f"{mode} + {variant} Adam"
            try:
                phases = train_one(torch, job, case, mode, variant)
            except Exception as e:  # a configuration this PyTorch or CPU does not support
                tried.append({"config": name, "error": f"{type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}"})
                continue
            tried.append({"config": name, "forward_s": phases[0], "backward_s": phases[1], "adam_s": phases[2], "samples_per_second": job["batch"] / sum(phases)})
        ok = [t for t in tried if "samples_per_second" in t]
        if not ok:
            raise RuntimeError(f"no configuration ran: {tried}")
        best = max(ok, key=lambda t: t["samples_per_second"])
        peak = peak_rss_mib()
        row = {"net": case["net"], "input": case["input"], **best, "seconds_per_step": job["batch"] / best["samples_per_second"], "configs": tried}
        # Peak over all configurations, less the interpreter with torch imported.
        row["peak_rss_mib"] = None if peak is None or baseline is None else peak - baseline
        rows.append(row)
    return {"peer": f"PyTorch {torch.__version__}", "threads": torch.get_num_threads(), "results": rows}


def best_of(run, repeats):
    """The best of `repeats` timed calls of `run`, after one untimed call."""
    run()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def ort_session(torch, net, x, threads):
    """An ONNX Runtime CPU session of `net` exported at `x`'s shape, every graph optimization on."""
    import io

    import onnxruntime as ort

    import warnings

    buf = io.BytesIO()
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated, but it needs no onnxscript and exports these
        # plain layers exactly.
        warnings.simplefilter("ignore")
        try:
            torch.onnx.export(net, (x,), buf, input_names=["x"], output_names=["y"], dynamo=False)
        except TypeError:  # a PyTorch without the `dynamo` argument
            torch.onnx.export(net, (x,), buf, input_names=["x"], output_names=["y"])
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(buf.getvalue(), opts, providers=["CPUExecutionProvider"]), ort.__version__


def infer_repeats(job, side, batch):
    """Timed calls of one inference case, by the rule `bench --suite infer` times its own:
    at least `repeats`, until `timed_pixels` input pixels are timed, at most 20 × `repeats`."""
    return min(max(job.get("timed_pixels", 0) // max(side * side * batch, 1), job["repeats"]), 20 * job["repeats"])


def infer(job):
    import torch

    torch.set_num_threads(job["threads"])
    torch.manual_seed(1)
    rows = []
    versions = {}
    for case in job["cases"]:
        net = build(case["layers"]).eval()
        side = case["input"]
        for batch in job["batches"]:
            x = torch.rand(batch, 1, side, side)
            repeats = infer_repeats(job, side, batch)
            tried = []

            def attempt(name, make):
                try:
                    tried.append({"config": name, "best_seconds": make()})
                except Exception as e:  # not supported here: said, and the others go on
                    tried.append({"config": name, "error": f"{type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}"})

            with torch.inference_mode():
                attempt("PyTorch eager", lambda: best_of(lambda: net(x), repeats))
                xc = x.contiguous(memory_format=torch.channels_last)
                nc = build(case["layers"]).eval().to(memory_format=torch.channels_last)
                nc.load_state_dict(net.state_dict())
                attempt("PyTorch eager, channels_last", lambda: best_of(lambda: nc(xc), repeats))
            compiled = torch.compile(net)
            with torch.inference_mode():
                attempt("PyTorch torch.compile", lambda: best_of(lambda: compiled(x), repeats))

            def onnx():
                sess, version = ort_session(torch, net, x, job["threads"])
                versions["onnxruntime"] = version
                feed = {"x": x.numpy()}
                return best_of(lambda: sess.run(None, feed), repeats)

            attempt("ONNX Runtime (CPU, all graph optimizations)", onnx)
            ok = [t for t in tried if "best_seconds" in t]
            if not ok:
                raise RuntimeError(f"no configuration ran: {tried}")
            best = min(ok, key=lambda t: t["best_seconds"])
            rows.append({"net": case["net"], "input": side, "batch": batch, "best_seconds": best["best_seconds"], "config": best["config"], "configs": tried})
    peer = f"PyTorch {torch.__version__}" + (f", ONNX Runtime {versions['onnxruntime']}" if "onnxruntime" in versions else "")
    return {"peer": peer, "threads": torch.get_num_threads(), "results": rows}


def dtw(job):
    import numpy as np
    from dtaidistance import dtw_ndim

    rng = np.random.default_rng(job["seed"])
    n, m = job["n"], job.get("m", job["n"])
    pairs = [(rng.random((n, 2)) * 40.0, rng.random((m, 2)) * 40.0) for _ in range(job["pairs"])]
    # Each pair timed alone (its best of `repeats` calls); the median over the pairs.
    per_pair = []
    for a, b in pairs:
        best_pair = float("inf")
        for _ in range(job["repeats"]):
            t0 = time.perf_counter()
            dtw_ndim.distance_fast(a, b, use_pruning=False)
            best_pair = min(best_pair, time.perf_counter() - t0)
        per_pair.append(best_pair)
    best = sorted(per_pair)[len(per_pair) // 2]
    import dtaidistance

    return {"peer": f"dtaidistance {dtaidistance.__version__} (C, dtw_ndim.distance_fast)", "best_seconds_per_pair": best}


def roof(job):
    """torch.mm's f32 rate on two n × n matrices (2n³ per product), best of `repeats`."""
    import torch

    torch.set_num_threads(job["threads"])
    n = job["n"]
    a, b = torch.ones(n, n), torch.ones(n, n)
    with torch.inference_mode():
        seconds = best_of(lambda: torch.mm(a, b), job["repeats"])
    return {"peer": f"PyTorch {torch.__version__} (torch.mm)", "threads": torch.get_num_threads(), "gflops": 2.0 * n**3 / seconds / 1e9}


def main():
    job = json.load(sys.stdin)
    result = {"train": train, "infer": infer, "dtw": dtw, "roof": roof}[job["job"]](job)
    json.dump(result, sys.stdout)


if __name__ == "__main__":
    main()
