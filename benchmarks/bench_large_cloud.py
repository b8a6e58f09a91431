"""A 2-million-point depth cloud: time and memory of a ``cnn`` completion.

Usage::

    python benchmarks/bench_large_cloud.py [--points 2000000] [--repeats 3] [--threads 1]

Prints the median wall time of ``complete(cloud, method="cnn")`` for a dense cloud of the
front of a 10 cm ball 1 m away, against a 20,000-point cloud of the same ball measured in
the same run, and the process's peak memory after each.  Target (issue 24): at most 3 s,
with bounded memory (the completion uses at most 250,000 of the points and rasterises the
view no finer than 640 pixels a side).
"""
from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np
import torch

from visuotactile.completion import complete


def ball_front(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = -np.abs(v[:, 2])
    return v * 0.05 + np.array([0.0, 0.0, 1.0])


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=2_000_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    complete(ball_front(2000), None, method="cnn")          # load the network once
    out = {}
    for label, n in (("baseline", 20_000), ("large", args.points)):
        cloud = ball_front(n)
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            c = complete(cloud, None, method="cnn")
            times.append(time.perf_counter() - t)
        out[label] = {"points": n, "median_s": statistics.median(times), "peak_mb": peak_mb(),
                      "faces": len(c.mesh.faces), "warnings": list(c.warnings)}
        print(f"{label}: {n:,} points, median {out[label]['median_s']:.2f} s over "
              f"{args.repeats}, peak memory so far {out[label]['peak_mb']:.0f} MB")
    print(f"2-million-point cloud: {out['large']['median_s']:.2f} s (target <= 3 s), "
          f"{out['large']['median_s'] / out['baseline']['median_s']:.1f}x the 20,000-point "
          f"cloud; warnings: {out['large']['warnings']}")
    return out


if __name__ == "__main__":
    main()
