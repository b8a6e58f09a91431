"""Dataset build speed over the YCB meshes: views per second and time per stage.

Usage::

    python benchmarks/bench_dataset.py [--meshes ../shared/ycb] [--views-per-mesh 20]
                                       [--workers 2] [--repeats 3]
                                       [--touch-models algorithm1,hand]

Prints, for each touch model, the median views/s of whole builds (rendered views, the
number the paper's filter starts from) and the per-view median milliseconds of each stage,
summed over workers.  The Algorithm 1 build runs first, in the same run, as the baseline of
the hand's.  Targets: at least 20 views/s with Algorithm 1 touches (issue 2) and at least 15
with the hand's guarded moves (0 to 10 per view, the builder's default; issue 18), with 2
workers on 2 cores.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--views-per-mesh", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--touch-models", default="algorithm1,hand",
                   help="comma-separated touch models to time (default algorithm1,hand)")
    args = p.parse_args(argv)

    specs = mesh_specs(meshes=args.meshes)
    targets = {"algorithm1": 20, "hand": 15, "mixed": 15}
    results = {}
    for model in args.touch_models.split(","):
        rates, stage_ms = [], {}
        for r in range(args.repeats):
            with tempfile.TemporaryDirectory() as d:
                cfg = BuildConfig(source=args.meshes, views_per_mesh=args.views_per_mesh,
                                  seed=r, touch_model=model)
                s = build_dataset(specs, Path(d) / "bench.h5", cfg, workers=args.workers,
                                  progress=False)
            rates.append(s["n_rendered"] / s["wall_s"])
            for k, v in s["timing"].items():
                stage_ms.setdefault(k, []).append(1000 * v / s["n_rendered"])
            print(f"{model} run {r}: {s['n_rendered']} views rendered, {s['n_views']} kept, "
                  f"{s['wall_s']:.1f} s, {rates[-1]:.1f} views/s")
        result = {"views_per_s_median": statistics.median(rates),
                  "stage_ms_per_view_median": {k: statistics.median(v)
                                               for k, v in stage_ms.items()}}
        print(f"dataset build, touch model {model}, {len(specs)} meshes x "
              f"{args.views_per_mesh} views, {args.workers} workers: median "
              f"{result['views_per_s_median']:.1f} views/s (target >= {targets.get(model)})")
        print("  per view (CPU ms, summed over workers): " + ", ".join(
            f"{k} {v:.1f}" for k, v in result["stage_ms_per_view_median"].items()))
        results[model] = result
    return results


if __name__ == "__main__":
    main()
