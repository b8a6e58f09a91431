"""What averaging a network over the grid's mirror images buys, and what it costs.

For the shipped ``cnn`` and ``depth-cnn`` (or ``--model`` files), on fresh views of the YCB
meshes the networks held out (a seed no training view used; built into a temporary file),
it prints the mean 40^3 Jaccard of one forward pass and of the average over the eight
mirror images (:mod:`visuotactile.models.symmetry`), the paired per-view gain (mean,
median, share of views improved), and the median time per grid of both at batch 1, measured
in the same run. A triplet file may be given instead (``--data FILE --split S``), e.g. the
geometric shapes of ``visuotactile experiment shapes``.

Run: ``python benchmarks/bench_symmetry.py [--views 8] [--threads 2] [--repeats 7]``
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

DEFAULT_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"


def holdout_views(meshes: Path, views: int, out: Path, seed: int = 20261213) -> Path:
    """Fresh views of the meshes the shipped ``cnn`` held out, in one triplet file."""
    from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
    from visuotactile.models.checkpoint import load_checkpoint, shipped_weights

    held = set(load_checkpoint(shipped_weights("cnn"))["meta"]["mesh_splits"]["holdout_mesh"])
    specs = [s for s in mesh_specs(meshes=str(meshes)) if s.name in held]
    cfg = BuildConfig(source="fresh holdout views", views_per_mesh=views, holdout_meshes=0.0,
                      holdout_views=0.0, seed=seed)
    build_dataset(specs, out, cfg, workers=2)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="cnn,depth-cnn", help="shipped names or MODEL.pt files")
    ap.add_argument("--meshes", type=Path, default=DEFAULT_MESHES)
    ap.add_argument("--views", type=int, default=8, help="fresh views per held-out mesh")
    ap.add_argument("--data", type=Path, default=None, help="score this triplet file instead")
    ap.add_argument("--split", default="holdout_mesh", help="split of --data")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    import torch

    sys.path.insert(0, str(Path(__file__).resolve().parent))   # this folder's timing helper
    from bench_models import _median_seconds

    from visuotactile.errors import InputError
    from visuotactile.experiments.grid_scores import view_jaccards
    from visuotactile.models import load_model
    from visuotactile.models.symmetry import average_over_symmetries

    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        if args.data is not None:
            data, split = args.data, args.split
        elif args.meshes.is_dir():
            data, split = holdout_views(args.meshes, args.views, Path(tmp) / "fresh.h5"), "train"
        else:
            print(f"bench_symmetry: no meshes at {args.meshes}; give --meshes or --data",
                  file=sys.stderr)
            return 2
        for name in [m.strip() for m in args.models.split(",") if m.strip()]:
            try:
                net = load_model(name)
            except InputError as exc:
                print(f"bench_symmetry: {exc}", file=sys.stderr)
                return 2
            once = view_jaccards(net, data, split)
            mirrored = view_jaccards(net, data, split, symmetric=True)
            gain = mirrored - once
            x = np.zeros((1, net.in_channels, 40, 40, 40), np.float32)
            x[:, :, 12:28, 12:28, 10:14] = 1
            t1 = 1e3 * _median_seconds(lambda: net.predict_proba(x), args.repeats)
            t8 = 1e3 * _median_seconds(
                lambda: average_over_symmetries(net.predict_proba, x, net.channels), args.repeats)
            print(f"{name:10s} {len(once)} views of {split}: 40^3 Jaccard one pass "
                  f"{once.mean():.3f}, mirror-averaged {mirrored.mean():.3f}; paired gain mean "
                  f"{gain.mean():+.4f}, median {np.median(gain):+.4f}, better on "
                  f"{(gain > 0).mean():.0%} of views, worse on {(gain < 0).mean():.0%}; "
                  f"time per grid at batch 1: {t1:.1f} ms one pass, {t8:.1f} ms averaged "
                  f"({args.threads} threads)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
