"""``visuotactile dataset info``: what a triplet file holds."""
from __future__ import annotations

import json

import numpy as np

from .format import (SPLITS, SPLIT_CODES, TOUCH_MODELS_OF_CODE, open_dataset, read_config,
                     read_touch_model, reading)

__all__ = ["dataset_info", "format_info", "run_cli"]


def _popcount(packed: np.ndarray) -> np.ndarray:
    """Occupied voxels per row of packed grids."""
    return np.unpackbits(packed, axis=1).sum(axis=1)


def dataset_info(path) -> dict:
    """Counts per split, occupancy statistics and the build configuration of a triplet file.

    Returns
    -------
    dict
        ``config``, ``n_views``, ``meshes`` (total, ok, skipped with reasons) and, per split,
        ``n_views``, ``n_meshes`` and mean/min/max occupied voxels of depth, touch and truth;
        ``depth_offsets``: whether the file records the depth points' sub-voxel offsets
        (needed by the offset channel layouts); ``touch``: views and mean contacts per touch
        model (and guarded moves per view of the hand's); ``distance_m``: the range of
        camera distances.
    """
    with open_dataset(path) as f, reading(path):
        config = read_config(f)
        split = f["views/split"][:]
        mesh_index = f["views/mesh_index"][:]
        counts = {k: _popcount(f[f"views/{k}"][:]) for k in ("depth", "tactile", "truth")}
        names = [s.decode() if isinstance(s, bytes) else s for s in f["meshes/name"][:]]
        # older or hand-made files may lack the build's bookkeeping
        status = ([s.decode() if isinstance(s, bytes) else s for s in f["meshes/status"][:]]
                  if "status" in f["meshes"] else ["ok"] * len(names))
        n_rendered = (int(f["meshes/n_rendered"][:].sum()) if "n_rendered" in f["meshes"]
                      else int(len(split)))
        has_offsets = "depth_offsets" in f["views"]
        codes, moves = read_touch_model(f)
        distance = f["views/distance"][:] if "distance" in f["views"] else np.ones(len(split))
    splits = {}
    for name in SPLITS:
        rows = split == SPLIT_CODES[name]
        entry = {"n_views": int(rows.sum()), "n_meshes": int(len(np.unique(mesh_index[rows])))}
        for k, c in counts.items():
            c = c[rows]
            entry[f"{k}_voxels"] = ({"mean": float(c.mean()), "min": int(c.min()),
                                     "max": int(c.max())} if len(c) else None)
        splits[name] = entry
    skipped = {n: s for n, s in zip(names, status) if s != "ok"}
    return {"path": str(path), "config": config, "n_views": int(len(split)),
            "n_rendered": n_rendered,
            "meshes": {"total": len(names), "ok": len(names) - len(skipped), "skipped": skipped},
            "splits": splits, "depth_offsets": has_offsets,
            "touch": _touch_summary(codes, moves), "distance_m": _range(distance)}


def _range(x) -> dict | None:
    return {"min": float(x.min()), "max": float(x.max())} if len(x) else None


def _touch_summary(codes, moves) -> dict:
    # views and mean contacts per touch model, and the guarded moves of the hand's views
    out = {}
    for code, name in enumerate(TOUCH_MODELS_OF_CODE):
        rows = codes == code
        if not rows.any():
            continue
        entry = {"n_views": int(rows.sum()),
                 "contacts_per_view": float((moves[rows] >= 0).sum(axis=1).mean())}
        if name == "hand":
            entry["moves_per_view"] = float(moves[rows].max(axis=1, initial=-1).mean() + 1)
        out[name] = entry
    return out


def format_info(info: dict) -> str:
    """A human-readable summary of :func:`dataset_info`."""
    lines = [f"{info['path']}: {info['n_views']} views kept of {info['n_rendered']} rendered, "
             f"{info['meshes']['ok']} of {info['meshes']['total']} meshes used"]
    lines.append(f"{'split':<14}{'views':>8}{'meshes':>8}{'depth vox':>11}{'touch vox':>11}"
                 f"{'truth vox':>11}")
    for name, e in info["splits"].items():
        def mean(k):
            return f"{e[k]['mean']:.0f}" if e[k] else "-"
        lines.append(f"{name:<14}{e['n_views']:>8}{e['n_meshes']:>8}{mean('depth_voxels'):>11}"
                     f"{mean('tactile_voxels'):>11}{mean('truth_voxels'):>11}")
    for n, s in info["meshes"]["skipped"].items():
        lines.append(f"skipped {n}: {s}")
    lines.append("depth offsets: " + ("recorded" if info.get("depth_offsets") else
                                      "not recorded (rebuild to train --channels offsets)"))
    touch = []
    for name, e in info.get("touch", {}).items():
        t = f"{name} {e['n_views']} views, {e['contacts_per_view']:.1f} contacts"
        if "moves_per_view" in e:
            t += f" from {e['moves_per_view']:.1f} guarded moves"
        touch.append(t + " per view")
    if touch:
        lines.append("touch: " + "; ".join(touch))
    if info.get("distance_m"):
        d = info["distance_m"]
        lines.append(f"camera distance: {d['min']:.2f} to {d['max']:.2f} m")
    lines.append("config: " + json.dumps(info["config"], sort_keys=True))
    return "\n".join(lines)


def run_cli(args) -> int:
    print(format_info(dataset_info(args.file)))
    return 0
