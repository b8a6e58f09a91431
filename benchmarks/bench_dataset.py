"""Dataset build speed over the YCB meshes: views per second and time per stage.

Usage::

    python benchmarks/bench_dataset.py [--meshes ../shared/ycb] [--views-per-mesh 20]
                                       [--workers 2] [--repeats 3]

Prints the median views/s of whole builds (rendered views, the number the paper's filter
starts from) and the per-view median milliseconds of each stage, summed over workers.
Target (issue 2): at least 20 views/s with 2 workers on 2 cores.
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
    args = p.parse_args(argv)

    specs = mesh_specs(meshes=args.meshes)
    rates, stage_ms = [], {}
    for r in range(args.repeats):
        with tempfile.TemporaryDirectory() as d:
            cfg = BuildConfig(source=args.meshes, views_per_mesh=args.views_per_mesh, seed=r)
            s = build_dataset(specs, Path(d) / "bench.h5", cfg, workers=args.workers,
                              progress=False)
        rates.append(s["n_rendered"] / s["wall_s"])
        for k, v in s["timing"].items():
            stage_ms.setdefault(k, []).append(1000 * v / s["n_rendered"])
        print(f"run {r}: {s['n_rendered']} views rendered, {s['n_views']} kept, "
              f"{s['wall_s']:.1f} s, {rates[-1]:.1f} views/s")
    result = {"views_per_s_median": statistics.median(rates),
              "stage_ms_per_view_median": {k: statistics.median(v) for k, v in stage_ms.items()}}
    print(f"dataset build, {len(specs)} meshes x {args.views_per_mesh} views, "
          f"{args.workers} workers: median {result['views_per_s_median']:.1f} views/s "
          f"(target >= 20)")
    print("per view (CPU ms, summed over workers): " + ", ".join(
        f"{k} {v:.1f}" for k, v in result["stage_ms_per_view_median"].items()))
    return result


if __name__ == "__main__":
    main()
