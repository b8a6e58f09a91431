"""The triplet file: one HDF5 file of (depth, touch, truth) grids and their provenance.

Layout (format version 1)::

    /                      attrs: format_version, config (JSON), camera (JSON), grid (JSON)
    /views/depth           uint8 [N, 8000]   packed bool[40,40,40] (numpy.packbits, C order)
    /views/tactile         uint8 [N, 8000]   packed touch occupancy (Algorithm 1)
    /views/truth           uint8 [N, 8000]   packed solid ground truth
    /views/touch_points    float32 [N, T, 3] camera-frame contacts, NaN-padded to T
    /views/touch_move      int16 [N, T]      the guarded move (hand) or probe (Algorithm 1)
                                             of each contact, -1 for padding
    /views/touch_model     uint8 [N]         0 Algorithm 1, 1 guarded moves of the hand
    /views/distance        float64 [N]       camera-to-object distance, metres
    /views/split           uint8 [N]         0 train, 1 holdout_view, 2 holdout_mesh
    /views/mesh_index      int32 [N]         row of /meshes
    /views/view_index      int32 [N]         index into the paper's 726 orientations (-1: other)
    /views/rpy             float32 [N, 3]    object orientation, radians
    /views/object_to_camera float64 [N, 4, 4]
    /views/grid_center     float64 [N, 3]    VoxelGrid centre, metres (camera frame)
    /views/voxel_size      float64 [N]
    /views/depth_offsets   float16 [N, K, 3]  mean depth-point offset in each depth voxel, in
                                             voxels from its centre, the voxels in C order,
                                             NaN-padded to K (older files lack it)
    /meshes/name           str [M]
    /meshes/split          uint8 [M]         the split of the mesh's views (0 or 2)
    /meshes/status         str [M]           "ok" or "skipped: <reason>"
    /meshes/n_views        int32 [M]         views kept after the paper's filter

Files built before the hand touch model existed lack ``touch_move``, ``touch_model`` and
``distance``; their views are Algorithm 1's at 1 m (:func:`read_touch_model`).
The camera intrinsics are the same for every view and live in the root's ``camera`` attribute.
The ``config`` attribute is the build's :class:`~visuotactile.dataset.build.BuildConfig`;
its ``truth`` key names the rule that voxelised ``/views/truth`` (``"exact"``; read as
``"lattice"`` in files built before the key existed, :func:`read_config`).
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import InputError, one_line
from ..grid import VoxelGrid, unpack

__all__ = ["FORMAT_VERSION", "SPLITS", "SPLIT_CODES", "open_dataset", "read_config",
           "mesh_names_by_split", "split_rows", "view_grid", "pad_offsets", "write_offsets",
           "read_offsets", "dense_offsets", "pad_touches", "write_array", "reading", "TOUCH_MODEL_CODES", "read_touch_model", "TOUCH_MODELS_OF_CODE"]

FORMAT_VERSION = 1
#: split names in code order
SPLITS = ("train", "holdout_view", "holdout_mesh")
SPLIT_CODES = {name: code for code, name in enumerate(SPLITS)}
GRID_FIELDS = ("depth", "tactile", "truth")


def open_dataset(path):
    """Open a triplet file read-only, checking that it is one.

    Raises
    ------
    InputError
        If the file is missing, unreadable, or not a visuotactile triplet file.
    """
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError, ValueError) as exc:
        raise InputError(f"cannot read dataset {path}: {exc}; expected an HDF5 file written "
                         "by 'visuotactile dataset build'") from None
    try:
        problem = _structure(f, path)
    except (KeyError, RuntimeError, OSError, ValueError, TypeError) as exc:
        # h5py's own report on a file whose object headers were overwritten
        problem = f"damaged ({one_line(exc)})"
    if problem:
        f.close()
        raise InputError(f"{path} is not a readable visuotactile triplet file: {problem}")
    return f


def _structure(f, path) -> str:
    """What is wrong with an open HDF5 file as a triplet file, or ''."""
    if "views" not in f or "format_version" not in f.attrs:
        return "no /views group (not a triplet file)"
    try:
        v = int(f.attrs["format_version"])
    except (TypeError, ValueError):
        return "a damaged format_version attribute; expected an integer"
    if v != FORMAT_VERSION:
        return f"format version {v}; this version reads {FORMAT_VERSION}"
    problem = _damage(f)
    if problem:
        return (f"damaged or incomplete: {problem}; rebuild it with 'visuotactile dataset "
                "build'")
    return ""


#: what every reader of a triplet file relies on: dataset -> (dtype kind, row shape)
REQUIRED = {"views/depth": ("u", (8000,)), "views/tactile": ("u", (8000,)),
            "views/truth": ("u", (8000,)), "views/split": ("u", ()),
            "views/mesh_index": ("i", ()), "meshes/name": (None, ()), "meshes/split": ("u", ())}
#: what the builder writes besides, checked where present
OPTIONAL = {"views/grid_center": ("f", (3,)), "views/voxel_size": ("f", ()),
            "views/touch_points": ("f", None), "views/touch_move": ("i", None),
            "views/touch_model": ("u", ()), "views/distance": ("f", ()),
            "views/view_index": ("i", ()), "views/rpy": ("f", (3,)),
            "views/object_to_camera": ("f", (4, 4)), "meshes/status": (None, ()),
            "meshes/n_views": ("i", ()), "meshes/n_rendered": ("i", ())}


def _damage(f) -> str:
    """What is wrong with an open triplet file's structure, or '' if nothing."""
    try:
        config = json.loads(f.attrs["config"])
        if not isinstance(config, dict):
            return "its config attribute is not a JSON object"
    except KeyError:
        return "it has no config attribute"
    except (TypeError, ValueError):
        return "its config attribute is not JSON"
    n = None
    for name, (kind, row) in {**REQUIRED, **OPTIONAL}.items():
        if name not in f:
            if name in REQUIRED:
                return f"it has no /{name}"
            continue
        d = f[name]
        if not hasattr(d, "shape") or d.ndim == 0:
            return f"/{name} is not an array"
        if kind is not None and d.dtype.kind != kind:
            return f"/{name} has dtype {d.dtype}; expected kind {kind!r}"
        if row is not None and tuple(d.shape[1:]) != row:
            return f"/{name} has rows of shape {tuple(d.shape[1:])}; expected {row}"
        if name.startswith("views/"):
            if n is not None and len(d) != n:
                return f"/{name} has {len(d)} rows; the other views arrays have {n}"
            n = len(d)
    n_meshes = len(f["meshes/name"])
    for name in ("meshes/split", "meshes/status", "meshes/n_views", "meshes/n_rendered"):
        if name in f and len(f[name]) != n_meshes:
            return f"/{name} and /meshes/name differ in length"
    try:
        index = f["views/mesh_index"][()]
        split = f["views/split"][()]
    except OSError as exc:   # overwritten bytes inside the datasets themselves
        return f"its arrays cannot be read ({one_line(exc)})"
    if len(index) and (index.min() < 0 or index.max() >= n_meshes):
        return "/views/mesh_index points outside /meshes"
    if len(split) and split.max() >= len(SPLITS):
        return f"/views/split holds codes other than {list(range(len(SPLITS)))}"
    return ""


def read_config(f) -> dict:
    """The build configuration stored in an open triplet file.

    A configuration written before the ground truth was voxelised exactly lacks the
    ``truth`` key; it is filled in as ``"lattice"``
    (:data:`visuotactile.voxelize.TRUTH_VOXELISER`), in a merged file's sources too, so
    comparing two configurations tells the truths apart.
    """
    def fill(config):
        config.setdefault("truth", "lattice")
        config.setdefault("touch_model", "algorithm1")
        for source in config.get("sources", []):
            fill(source)
        return config

    return fill(json.loads(f.attrs["config"]))


def mesh_names_by_split(path) -> dict:
    """Names of a triplet file's training and holdout meshes, in the file's order.

    Kept with trained weights, so that an evaluation can tell which meshes a network never
    saw.

    Returns
    -------
    dict
        ``{"train_mesh": [...], "holdout_mesh": [...]}``.
    """
    with open_dataset(path) as f:
        names = f["meshes/name"][:].astype(str)
        codes = f["meshes/split"][:]
    return {"train_mesh": names[codes == SPLIT_CODES["train"]].tolist(),
            "holdout_mesh": names[codes == SPLIT_CODES["holdout_mesh"]].tolist()}


def split_rows(f, split: str) -> np.ndarray:
    """Row indices of ``/views`` belonging to a split."""
    if split not in SPLIT_CODES:
        raise InputError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    return np.flatnonzero(f["views/split"][:] == SPLIT_CODES[split])


def view_grid(f, row: int) -> VoxelGrid:
    """The :class:`VoxelGrid` of one view."""
    return VoxelGrid(center=f["views/grid_center"][row], voxel_size=float(f["views/voxel_size"][row]))


def read_grids(f, row: int) -> dict:
    """The unpacked depth, tactile and truth grids of one view."""
    return {k: unpack(f[f"views/{k}"][row]) for k in GRID_FIELDS}


# ----------------------------------------------------------------------------- writing
def write_array(group, name: str, data, dtype=None, compress: bool = False):
    """Create ``group[name]`` with a Fletcher-32 checksum on every chunk.

    HDF5 keeps no checksum by default, so a file with overwritten bytes reads back as wrong
    numbers without a word; with the checksum the read fails instead, and the readers here
    report the file as damaged (:func:`reading`).  Strings are stored without it (HDF5 does
    not filter variable-length data).

    Parameters
    ----------
    group : h5py.Group
    name : str
    data : array_like
    dtype : optional
        h5py dtype (e.g. ``h5py.string_dtype()``).
    compress : bool
        LZF-compress, in chunks of 64 rows.
    """
    arr = np.asarray(data) if dtype is None else np.asarray(data, dtype=object)
    kw = {}
    if arr.size and dtype is None and arr.dtype.kind != "O":
        kw["fletcher32"] = True
        if compress:
            kw.update(compression="lzf", chunks=(max(1, min(64, len(arr))),) + arr.shape[1:])
    return group.create_dataset(name, data=arr, dtype=dtype, **kw)


class reading:
    """Context manager: a read error inside a triplet file becomes an :class:`InputError`.

    >>> with reading("d.h5"):                       # doctest: +SKIP
    ...     grids = f["views/depth"][rows]
    """

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None and issubclass(kind, (OSError, RuntimeError, KeyError)) and \
                not issubclass(kind, FileNotFoundError):
            raise InputError(f"{self.path} is damaged: a stored array cannot be read "
                             f"({one_line(exc)}); rebuild it with 'visuotactile "
                             "dataset build'") from None
        return False


# ----------------------------------------------------------------------------- touches
#: touch model of each code of ``/views/touch_model``
TOUCH_MODELS_OF_CODE = ("algorithm1", "hand")
#: the code of each concrete touch model of :mod:`visuotactile.simulation`
TOUCH_MODEL_CODES = {name: code for code, name in enumerate(TOUCH_MODELS_OF_CODE)}


def pad_touches(points, moves, width: int = 0):
    """Stack per-view contacts ``(K_i, 3)`` and their moves ``(K_i,)`` into padded arrays.

    Rows may be NaN-padded already (their padding is dropped first).

    Returns
    -------
    points : (N, T, 3) float32
        NaN-padded; T is the most contacts of a view, and at least ``width``.
    moves : (N, T) int16
        -1 where padded.
    """
    pts = [np.asarray(p, dtype=np.float32).reshape(-1, 3) for p in points]
    mvs = [np.asarray(m, dtype=np.int64).reshape(-1) for m in moves]
    keep = [~np.isnan(p[:, 0]) for p in pts]
    t = max([int(k.sum()) for k in keep] + [int(width)])
    out_p = np.full((len(pts), t, 3), np.nan, dtype=np.float32)
    out_m = np.full((len(pts), t), -1, dtype=np.int16)
    for i, (p, m, k) in enumerate(zip(pts, mvs, keep)):
        n = int(k.sum())
        out_p[i, :n] = p[k]
        out_m[i, :n] = m[k[:len(m)]] if len(m) else np.arange(n)
    return out_p, out_m


def read_touch_model(f, rows=None) -> tuple:
    """Per-view touch model codes and contact moves of an open triplet file.

    Returns
    -------
    codes : (N,) uint8
        :data:`TOUCH_MODELS_OF_CODE` index of each view (0, Algorithm 1, for older files).
    moves : (N, T) int16
        Move (hand) or probe (Algorithm 1) of each stored contact, -1 for padding; in older
        files each contact is its own probe.
    """
    g = f["views"]
    rows = np.arange(len(g["split"])) if rows is None else np.asarray(rows)
    if "touch_model" in g:
        if not len(rows):
            return np.zeros(0, np.uint8), np.zeros((0, g["touch_move"].shape[1]), np.int16)
        return g["touch_model"][rows], g["touch_move"][rows]
    if "touch_points" not in g:
        return np.zeros(len(rows), np.uint8), np.full((len(rows), 0), -1, np.int16)
    pts = g["touch_points"][rows] if len(rows) else np.zeros((0,) + g["touch_points"].shape[1:])
    valid = ~np.isnan(pts[..., 0])
    moves = np.where(valid, np.arange(pts.shape[1])[None], -1).astype(np.int16)
    return np.zeros(len(rows), np.uint8), moves


# ----------------------------------------------------------------------------- offsets
def pad_offsets(offsets) -> np.ndarray:
    """Stack per-view ``(K_i, 3)`` depth offsets into ``(N, K, 3)`` float16, NaN-padded.

    Rows may be NaN-padded already; K is the most offsets of a view.
    """
    rows = []
    for o in offsets:
        r = np.asarray(o, dtype=np.float16).reshape(-1, 3)
        rows.append(r[~np.isnan(r[:, 0])])
    out = np.full((len(rows), max([len(r) for r in rows] + [0]), 3), np.nan, dtype=np.float16)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def write_offsets(group, offsets) -> None:
    """Write ``/views/depth_offsets`` from per-view offset rows (:func:`pad_offsets`)."""
    write_array(group, "depth_offsets", pad_offsets(offsets), compress=True)


def read_offsets(f, rows) -> np.ndarray:
    """``(len(rows), K, 3)`` float16 depth offsets of some views of an open triplet file.

    Raises
    ------
    InputError
        If the file was built before the offsets were recorded.
    """
    if "depth_offsets" not in f["views"]:
        raise InputError(f"dataset {f.filename} has no depth offsets (built before they "
                         "were recorded); rebuild it with 'visuotactile dataset build' to use "
                         "the 'offsets' channel layout")
    rows = np.asarray(rows)
    if not len(rows):
        return np.zeros((0, f["views/depth_offsets"].shape[1], 3), np.float16)
    return f["views/depth_offsets"][rows]


def dense_offsets(depth, row) -> np.ndarray:
    """The ``(3, 40, 40, 40)`` offsets grid of one view from its depth grid and offset row.

    The inverse of the layout written by the builder: the i-th offset belongs to the i-th
    occupied depth voxel in C order.
    """
    depth = np.asarray(depth, dtype=bool)
    row = np.asarray(row, dtype=np.float32)
    k = int(depth.sum())
    if k > len(row) or (k < len(row) and not np.isnan(row[k:, 0]).all()):
        raise InputError(f"the view has {k} depth voxels but its offset row holds "
                         f"{int((~np.isnan(row[:, 0])).sum())} offsets; the file is damaged")
    out = np.zeros((3,) + depth.shape, dtype=np.float32)
    out[:, depth] = row[:k].T
    return out
