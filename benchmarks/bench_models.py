"""Speed of the completion networks on this machine: forward time per grid and training rate.

For each architecture (the project's ``vtnet`` and Varley et al. 2017's ``varley2017``) and
input layout (one merged channel, or depth and touch as two), it reports the parameter
count, the forward FLOPs per grid (``torch.utils.flop_counter``), the median forward time per
grid at batch 1 and at batch 32 (no grad, eval mode), and training samples per second (one
Adam step of voxel-wise cross-entropy on a batch of 32, median over repeats). Where the CPU
has fast bfloat16 (AVX512-BF16 or AMX), ``vtnet`` is timed again in bfloat16 mixed precision
(:mod:`visuotactile.models.precision`, ``train --precision bf16``), at width 1 and 2, beside
its float32 rows of the same run; so is ``vtnet`` with one residual refinement block per
decoder level (``refine=1``, :class:`visuotactile.models.vtnet.VTNet`), the last column.

``varley2017`` at full width holds 430 M parameters (1.7 GB; with gradients and Adam's two
moments about 7 GB): it is timed at full width where the machine's free memory allows, and
otherwise at a reduced width, which the table names.

Run: ``python benchmarks/bench_models.py [--threads 2] [--json OUT.json]``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

from visuotactile.models import build_model
from visuotactile.models.precision import autocast, bf16_supported, memory_format

#: bytes a full training step of varley2017 needs, with room for activations and others
VARLEY_TRAIN_BYTES = 12e9


def _available_bytes() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float("nan")


def _median_seconds(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _batch(n: int, channels: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    # about the occupancies of real views: ~2 % of the input, ~15 % of the truth
    x = (torch.rand(n, channels, 40, 40, 40, generator=g) < 0.02).float()
    y = (torch.rand(n, 40, 40, 40, generator=g) < 0.15).float()
    return x, y


def bench_model(arch: str, channels: int, width: float, repeats: int = 5,
                train_repeats: int = 3, train: bool = True, device="cpu",
                precision: str = "fp32", hparams=None) -> dict:
    """Time one architecture.

    Parameters
    ----------
    arch : str
    channels : int
        Input channels (1 merged, 2 separate, 4 offsets).
    width : float
        The architecture's width factor.
    repeats, train_repeats : int
        Timed repeats of the forward passes and of the training step (medians reported).
    train : bool
        Also time a training step.
    device : str
    precision : {"fp32", "bf16"}
        Arithmetic, as ``train --precision`` runs it (autocast, channels-last on a CPU).
    hparams : dict, optional
        More hyper-parameters of the architecture (``train --hparam``).

    Returns
    -------
    dict
        ``params``, ``gflop_per_grid``, ``forward_ms_b1``, ``forward_ms_per_grid_b32``,
        ``train_samples_per_s`` (None when not timed), plus the settings.
    """
    torch.manual_seed(0)
    dev = torch.device(device)
    fmt = memory_format(precision, dev)
    hparams = dict(hparams or {})
    net = build_model(arch, channels, width=width, **hparams).to(dev, memory_format=fmt)
    row = {"arch": arch, "channels": channels, "width": width, "precision": precision,
           "hparams": hparams, "params": net.num_parameters()}
    x1, _ = _batch(1, channels)
    x32, y32 = _batch(32, channels)
    x1, x32 = (x.to(dev).contiguous(memory_format=fmt) for x in (x1, x32))
    y32 = y32.to(dev)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)

    def forward(x):
        with autocast(precision, dev):
            return net(x).float()

    net.eval()
    with torch.no_grad():
        counter = FlopCounterMode(display=False)
        with counter:
            net(x1)
        row["gflop_per_grid"] = counter.get_total_flops() / 1e9
        row["forward_ms_b1"] = 1e3 * _median_seconds(lambda: (forward(x1), sync()), repeats)
        row["forward_ms_per_grid_b32"] = 1e3 / 32 * _median_seconds(
            lambda: (forward(x32), sync()), max(1, repeats // 2))
    row["train_samples_per_s"] = None
    if train:
        net.train()
        opt = torch.optim.Adam(net.parameters(), lr=1e-4)

        def step():
            opt.zero_grad(set_to_none=True)
            F.binary_cross_entropy_with_logits(forward(x32), y32).backward()
            opt.step()
            sync()

        row["train_samples_per_s"] = 32 / _median_seconds(step, train_repeats)
    return row


def main(argv=None) -> list:
    """Run the benchmark, print a table, and return its rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--varley-width", type=float, default=None,
                    help="width of varley2017 (default 1.0, or 0.25 if memory is short)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    avail = _available_bytes()
    vw = args.varley_width
    if vw is None:
        vw = 1.0 if not avail < VARLEY_TRAIN_BYTES else 0.25
    runs = [("vtnet", 1, 1.0, {}), ("vtnet", 2, 1.0, {}), ("vtnet", 4, 1.0, {}),
            ("vtnet", 4, 2.0, {}),
            ("varley2017", 1, vw, {"train_repeats": 1 if vw >= 0.5 else 3}),
            ("varley2017", 2, vw, {"train": False}),
            ("vtnet", 4, 1.0, {"hparams": {"refine": 1}})]
    if bf16_supported(torch.device(args.device)):
        bf16 = {"precision": "bf16"}
        runs += [("vtnet", 1, 1.0, bf16), ("vtnet", 4, 1.0, bf16), ("vtnet", 4, 2.0, bf16),
                 ("vtnet", 4, 2.0, {**bf16, "hparams": {"refine": 1}})]
    print(f"# torch {torch.__version__}, {args.threads} threads, device {args.device}, "
          f"{os.cpu_count()} CPUs visible, load average {os.getloadavg()[0]:.1f}, "
          f"{avail / 1e9:.1f} GB available", flush=True)
    header = (f"{'arch':<11} {'ch':>2} {'width':>5} {'prec':>4} {'params':>12} {'GFLOP':>7} "
              f"{'fwd b1 ms':>9} {'fwd b32 ms/grid':>15} {'train samples/s':>15} hparams")
    print(header)
    rows = []
    for arch, ch, width, kw in runs:
        r = bench_model(arch, ch, width, repeats=args.repeats, device=args.device, **kw)
        rows.append(r)
        tr = "-" if r["train_samples_per_s"] is None else f"{r['train_samples_per_s']:.2f}"
        print(f"{arch:<11} {ch:>2} {width:>5.2f} {r['precision']:>4} {r['params']:>12,} "
              f"{r['gflop_per_grid']:>7.2f} "
              f"{r['forward_ms_b1']:>9.1f} {r['forward_ms_per_grid_b32']:>15.1f} {tr:>15} "
              + (" ".join(f"{k}={v}" for k, v in r["hparams"].items()) or "-"),
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"threads": args.threads, "device": args.device, "rows": rows}, fh, indent=1)
    return rows


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
