"""``visuotactile dataset merge``: one triplet file from several.

Training on real scans plus procedural objects (or any mix of sources) needs their views in
one file; each source keeps its own splits, so a mesh held out in its own build stays held
out.  The merged file records every source's configuration.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from ..io import check_outputs
from .format import (FORMAT_VERSION, open_dataset, pad_touches, read_config, read_touch_model,
                     reading, write_array, write_offsets)

__all__ = ["merge_datasets", "run_cli"]

VIEW_FIELDS = ("depth", "tactile", "truth", "split", "view_index", "rpy",
               "object_to_camera", "grid_center", "voxel_size", "mesh_index")
MESH_FIELDS = ("name", "status", "split", "n_views", "n_rendered")


def merge_datasets(inputs, out) -> dict:
    """Concatenate triplet files.

    Parameters
    ----------
    inputs : list of path
        Two or more files of the same format version and touch count.
    out : path
        The merged file (written atomically).

    Returns
    -------
    dict
        ``n_views`` and ``n_meshes`` of the merged file.
    """
    import h5py

    if len(inputs) < 2:
        raise InputError("merge needs at least two input files")
    out = Path(out)
    check_outputs({"--out": out}, {"input": list(inputs)})
    views = {k: [] for k in VIEW_FIELDS}
    meshes = {k: [] for k in MESH_FIELDS}
    configs, offset, depth_offsets = [], 0, []
    touch_points, touch_move, touch_model, distance = [], [], [], []
    for p in inputs:
        with open_dataset(p) as f, reading(p):
            missing = [f"/views/{k}" for k in VIEW_FIELDS + ("touch_points",)
                       if k not in f["views"]]
            missing += [f"/meshes/{k}" for k in MESH_FIELDS if k not in f["meshes"]]
            if missing:
                raise InputError(f"{p} lacks {', '.join(missing)}, which a merged file keeps; "
                                 "merge files written by 'visuotactile dataset build'")
            configs.append(read_config(f))
            # each source keeps its own touch model per view (older files: Algorithm 1, 1 m)
            codes, moves = read_touch_model(f)
            touch_model.append(codes)
            touch_move.extend(moves)
            touch_points.extend(f["views/touch_points"][()])
            distance.append(f["views/distance"][()] if "distance" in f["views"]
                            else np.ones(len(codes)))
            camera = f.attrs["camera"]
            for k in VIEW_FIELDS:
                arr = f[f"views/{k}"][()]
                views[k].append(arr + offset if k == "mesh_index" else arr)
            depth_offsets.append(f["views/depth_offsets"][()] if "depth_offsets" in f["views"]
                                 else None)
            for k in MESH_FIELDS:
                meshes[k].append(f[f"meshes/{k}"][()])
            offset += len(f["meshes/name"])
    touches = {c.get("touches") for c in configs}
    if len(touches) != 1:
        counts = sorted(map(str, touches))
        raise InputError(f"inputs were built with different touch counts {counts}; "
                         "merge files built with the same --touches")
    truths = {c.get("truth") for c in configs}
    if len(truths) != 1:
        rules = sorted(map(str, truths))
        raise InputError(f"inputs were voxelised differently {rules}; rebuild the "
                         "older files so that every ground truth is voxelised the same way")
    names = np.concatenate(meshes["name"])
    if len(set(names.tolist())) != len(names):
        raise InputError("inputs share mesh names; merge files built from different meshes")
    models = sorted({c.get("touch_model", "algorithm1") for c in configs})
    config = {"merged": [str(p) for p in inputs], "sources": configs, "touches": touches.pop(),
              "truth": truths.pop(),
              "touch_model": models[0] if len(models) == 1 else "mixed"}
    tmp = out.with_name(f".{out.name}.tmp")
    with h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["config"] = json.dumps(config, sort_keys=True)
        f.attrs["camera"] = camera
        f.attrs["package_version"] = __version__
        g = f.create_group("views")
        for k in VIEW_FIELDS:
            arr = np.concatenate(views[k])
            write_array(g, k, arr, compress=k in ("depth", "tactile", "truth"))
        points, moves = pad_touches(touch_points, touch_move, width=config["touches"])
        write_array(g, "touch_points", points)
        write_array(g, "touch_move", moves)
        write_array(g, "touch_model", np.concatenate(touch_model).astype(np.uint8))
        write_array(g, "distance", np.concatenate(distance).astype(np.float64))
        if all(o is not None for o in depth_offsets):   # only if every input has them
            write_offsets(g, [row for part in depth_offsets for row in part])
        m = f.create_group("meshes")
        for k in MESH_FIELDS:
            arr = np.concatenate(meshes[k])
            if k in ("name", "status"):
                write_array(m, k, arr, dtype=h5py.string_dtype())
            else:
                write_array(m, k, arr)
        n_views = len(f["views/split"])
    os.replace(tmp, out)
    return {"n_views": int(n_views), "n_meshes": int(len(names))}


def run_cli(args) -> int:
    s = merge_datasets(args.inputs, args.out)
    print(f"wrote {args.out}: {s['n_views']} views of {s['n_meshes']} meshes")
    return 0
