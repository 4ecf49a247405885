"""The PyTorch (and dtaidistance) side of `cargo xtask bench --peer pytorch`.

Reads one JSON job on stdin, written by xtask from our own layer tables (`nets::table`),
so both sides run identical work: the same layers in the same order, the same batch, Adam
with the same settings, the path loss as Φ·p with our Φ's shape. Prints one JSON result
on stdout. Never imported by the project; optional at run time (xtask says when the peer
columns are missing).

Jobs:
  {"job": "train", "threads", "batch", "steps", "adam": {...}, "phi_rows", "phi_cols",
   "cases": [{"net", "input", "layers": [...]}]}
  {"job": "infer", "threads", "repeats", "batches": [1, 32], "cases": [{"net", "input", "layers"}]}
  {"job": "dtw", "n", "pairs", "repeats", "seed"}
"""

import json
import sys
import time


def peak_rss_mib():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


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


def train(job):
    import torch

    torch.set_num_threads(job["threads"])
    torch.manual_seed(1)
    rows = []
    b, steps = job["batch"], job["steps"]
    m_points = job["phi_cols"] // 2
    for case in job["cases"]:
        net = build(case["layers"])
        a = job["adam"]
        opt = torch.optim.Adam(net.parameters(), lr=a["lr"], betas=(a["beta1"], a["beta2"]), eps=a["eps"], weight_decay=a["weight_decay"])
        side = case["input"]
        x = torch.rand(b, 1, side, side)
        phi_t = torch.randn(job["phi_rows"], job["phi_cols"])
        target = torch.rand(b, job["phi_cols"]) * 40.0

        def step():
            t0 = time.perf_counter()
            out = net(x)
            loss = ((out @ phi_t - target) ** 2).sum() / (2.0 * m_points * b)
            t1 = time.perf_counter()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            t2 = time.perf_counter()
            opt.step()
            t3 = time.perf_counter()
            return [t1 - t0, t2 - t1, t3 - t2]

        step()
        phases = [0.0, 0.0, 0.0]
        for _ in range(steps):
            t = step()
            phases = [p + q / steps for p, q in zip(phases, t)]
        per_step = sum(phases)
        rows.append({"net": case["net"], "input": side, "forward_s": phases[0], "backward_s": phases[1], "adam_s": phases[2], "seconds_per_step": per_step, "samples_per_second": b / per_step, "peak_rss_mib": peak_rss_mib()})
        del net, opt
    return {"peer": f"PyTorch {torch.__version__}", "threads": torch.get_num_threads(), "results": rows}


def infer(job):
    import torch

    torch.set_num_threads(job["threads"])
    torch.manual_seed(1)
    rows = []
    for case in job["cases"]:
        net = build(case["layers"]).eval()
        side = case["input"]
        for batch in job["batches"]:
            x = torch.rand(batch, 1, side, side)
            with torch.inference_mode():
                net(x)
                best = float("inf")
                for _ in range(job["repeats"]):
                    t0 = time.perf_counter()
                    net(x)
                    best = min(best, time.perf_counter() - t0)
            rows.append({"net": case["net"], "input": side, "batch": batch, "best_seconds": best})
    return {"peer": f"PyTorch {torch.__version__}", "threads": torch.get_num_threads(), "results": rows}


def dtw(job):
    import numpy as np
    from dtaidistance import dtw_ndim

    rng = np.random.default_rng(job["seed"])
    n = job["n"]
    pairs = [(rng.random((n, 2)) * 40.0, rng.random((n, 2)) * 40.0) for _ in range(job["pairs"])]
    best = float("inf")
    for _ in range(job["repeats"]):
        t0 = time.perf_counter()
        for a, b in pairs:
            dtw_ndim.distance_fast(a, b, use_pruning=False)
        best = min(best, (time.perf_counter() - t0) / len(pairs))
    import dtaidistance

    return {"peer": f"dtaidistance {dtaidistance.__version__} (C, dtw_ndim.distance_fast)", "best_seconds_per_pair": best}


def main():
    job = json.load(sys.stdin)
    result = {"train": train, "infer": infer, "dtw": dtw}[job["job"]](job)
    json.dump(result, sys.stdout)


if __name__ == "__main__":
    main()
