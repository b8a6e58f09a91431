"""Where a network's 40^3 errors lie, relative to the object and to the touches.

A maintainer's diagnostic for the geometric-shapes experiment (Watkins-Valls et al. 2019,
Section IV): after the levers of ``docs/results/shapes/shapes.md`` the remaining errors are single
voxels on the boundary, and what to try next depends on *which* boundary. For the views of
one split of a triplet file it counts, per view, the wrong voxels (false positives and false
negatives at 0.5)

- by region: the front half of each column of the true object (from its first occupied voxel
  to the middle of the column's run), the back half (the occluded side, which only touch
  informs), and columns the object does not reach at all;
- by the distance, in columns, from each column to the nearest touched column: Algorithm 1
  probes 40 of the 1600 columns, so most of the back lies several columns from any touch;
- by depth relative to the true back surface (the column's last occupied voxel).

Usage::

    python tools/error_map.py --model C.pt --data shapes_hypotheses.h5 --split holdout_view \\
        [--max-views 320] [--symmetric] [--precision bf16] [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np
from scipy import ndimage

from visuotactile.training_set import TripletDataset
from visuotactile.experiments.grid_scores import split_predictions
from visuotactile.io import atomic_write

#: bins of the distance (columns) from a column to the nearest touched column; the last is
#: open (a view without touches has every column in it)
DISTANCE_BINS = (0, 1, 2, 4, 6, 8, 12, float("inf"))


def column_errors(prob, truth, touch) -> dict:
    """Error counts of one view (see the module docstring).

    Parameters
    ----------
    prob : (40, 40, 40) float
        The network's probabilities, indexed ``[x, y, z]`` (z along the optical axis).
    truth, touch : (40, 40, 40) bool
        Ground truth and touched voxels of the view.

    Returns
    -------
    dict
        ``truth`` (true voxels), ``fp``, ``fn``; ``front``, ``back``, ``outside`` (errors by region);
        ``by_distance``: ``[columns, errors]`` per :data:`DISTANCE_BINS` bin, over columns the
        object reaches; ``behind_back``: errors at ``k`` voxels from the true back, ``k`` in
        -3..3 (negative: inside the object).
    """
    pred = np.asarray(prob) >= 0.5
    truth = np.asarray(truth, bool)
    wrong = pred ^ truth
    z = np.arange(truth.shape[2])
    reached = truth.any(2)
    first = np.where(reached, truth.argmax(2), 0)
    last = np.where(reached, truth.shape[2] - 1 - truth[:, :, ::-1].argmax(2), 0)
    middle = (first + last) / 2.0
    back_half = reached[..., None] & (z >= middle[..., None])
    out = {"truth": int(truth.sum()), "fp": int((pred & ~truth).sum()), "fn": int((~pred & truth).sum()),
           "front": int((wrong & reached[..., None] & ~back_half).sum()),
           "back": int((wrong & back_half).sum()),
           "outside": int((wrong & ~reached[..., None]).sum())}
    touched = np.asarray(touch, bool).any(2)
    # distance from every column to the nearest touched one (all in the last, open bin when
    # none was touched)
    dist = (ndimage.distance_transform_edt(~touched) if touched.any()
            else np.full(touched.shape, 1e9))
    per_column = wrong.sum(2)
    out["by_distance"] = []
    for lo, hi in zip(DISTANCE_BINS[:-1], DISTANCE_BINS[1:]):
        bin_ = reached & (dist >= lo) & (dist < hi)
        out["by_distance"].append([int(bin_.sum()), int(per_column[bin_].sum())])
    rel = z[None, None, :] - last[..., None]
    out["behind_back"] = {int(k): int((wrong & reached[..., None] & (rel == k)).sum())
                          for k in range(-3, 4)}
    return out


def error_map(model, data, split="holdout_view", max_views=320, symmetric=False,
              precision="fp32", batch_size=16) -> dict:
    """Mean per-view error counts of a network over (an even subset of) one split.

    Parameters
    ----------
    model : str or CompletionNet
        A checkpoint path, a shipped name or a network.
    data : str or Path
        A triplet file.
    split : {"train", "holdout_view", "holdout_mesh"}
    max_views : int
        Score an evenly spaced subset of at most this many views.
    symmetric : bool
        Average the network over the grid's mirror images first.
    precision : {"fp32", "bf16"}
    batch_size : int

    Returns
    -------
    dict
        ``views``, ``jaccard`` (mean over the views), ``truth_voxels``, and the means over
        views of :func:`column_errors`'s counts (``by_distance`` as columns and errors per
        view, and errors per column).
    """
    # the stored touches of the same views: split_predictions hands back only the network's
    # input, in which depth and touch are merged
    touches = TripletDataset(data, split)
    rows = []
    for views, truth, (prob,) in split_predictions([model], data, split, batch_size, max_views,
                                                   symmetric, precision):
        for k, i in enumerate(views):
            rows.append(column_errors(prob[k], truth[k], touches.grids(int(i))[1]))
    if not rows:
        raise SystemExit(f"error_map: split {split!r} of {data} has no views")
    n = len(rows)
    mean = {key: sum(r[key] for r in rows) / n
            for key in ("fp", "fn", "front", "back", "outside")}
    columns = np.sum([r["by_distance"] for r in rows], axis=0)
    # the open bin's upper bound as None: JSON has no infinity
    mean["by_distance"] = [{"columns": [lo, hi if hi < float("inf") else None],
                            "columns_per_view": c / n,
                            "errors_per_column": e / max(c, 1)}
                           for (lo, hi), (c, e) in zip(zip(DISTANCE_BINS[:-1], DISTANCE_BINS[1:]),
                                                       columns.tolist())]
    mean["behind_back"] = {k: sum(r["behind_back"][k] for r in rows) / n for k in range(-3, 4)}
    # intersection = truth - fn, union = truth + fp (1 where both are empty, as the scorers)
    ious = [(r["truth"] - r["fn"]) / (r["truth"] + r["fp"]) if r["truth"] + r["fp"] else 1.0
            for r in rows]
    return {"views": n, "jaccard": float(np.mean(ious)),
            "truth_voxels": float(np.mean([r["truth"] for r in rows])), **mean}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="holdout_view",
                    choices=("train", "holdout_view", "holdout_mesh"))
    ap.add_argument("--max-views", type=int, default=320)
    ap.add_argument("--symmetric", action="store_true")
    ap.add_argument("--precision", default="fp32", choices=("fp32", "bf16"))
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    r = error_map(args.model, args.data, args.split, args.max_views, args.symmetric,
                  args.precision)
    print(f"{r['views']} views of {args.split}: Jaccard {r['jaccard']:.4f}, "
          f"{r['truth_voxels']:.0f} true voxels per view")
    print(f"wrong voxels per view: {r['fp']:.1f} false positives, {r['fn']:.1f} false negatives;"
          f" front half {r['front']:.1f}, back half {r['back']:.1f}, "
          f"outside the object's columns {r['outside']:.1f}")
    print("distance to the nearest touched column   columns/view   errors/column")
    for b in r["by_distance"]:
        lo, hi = b["columns"]
        span = f"[{lo:g}, {hi:g})" if hi is not None else f"{lo:g} or more"
        print(f"  {span:<38s} {b['columns_per_view']:7.1f}"
              f"         {b['errors_per_column']:.3f}")
    print("errors by voxels behind the true back: "
          + ", ".join(f"{k:+d}: {v:.1f}" for k, v in r["behind_back"].items()))
    if args.json:
        with atomic_write(args.json, "w") as f:
            json.dump({**{k: v for k, v in vars(args).items() if k != "json"}, **r}, f,
                      indent=1, allow_nan=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
