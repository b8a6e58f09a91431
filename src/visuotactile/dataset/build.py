"""Building triplet files: render views, voxelise them, simulate touch.

This is the data pipeline of Varley et al. 2017 and Watkins-Valls et al. 2019: every mesh
is posed in the paper's grid of orientations in front of a simulated Kinect (1 m away, or
at a distance drawn from ``--distance``), each view's depth cloud places a camera-aligned
40^3 grid, the mesh is voxelised solid on that same grid, the view is kept only if its depth
fills at least 100 voxels of which at least 80 % lie inside the truth, and the object is
touched from behind by Algorithm 1 or by guarded moves of the simulated hand
(``--touch-model``).  One view is simulated by :func:`visuotactile.simulation.simulate_view`,
as in the benchmarks.

The unit of work is a mesh.  Workers process meshes independently, here or on Ray
(:mod:`visuotactile.engine`, ``--engine ray``); each result comes back to this process and
is saved atomically as a part file in ``OUT.parts/``, and the final HDF5 file is assembled
from the parts in mesh order and renamed into place.  Re-running the same command therefore resumes
(finished meshes are not redone), an interrupted build never leaves a half-written dataset,
and, as every random draw is seeded by (seed, mesh), a resumed build gives the same file as
an uninterrupted one.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .. import __version__
from ..engine import check_engine, map_tasks
from ..errors import InputError
from ..grid import ANCHOR, FILL_FRACTION, GRID_DIM, pack
from ..io import atomic_write, check_outputs
from ..resume import check_key, key_text
from ..simulation import (MIN_DEPTH_VOXELS, MIN_INSIDE_FRACTION, ObjectScene, SensingConfig,
                          simulate_view)
from ..voxelize import TRUTH_VOXELISER
from .format import (FORMAT_VERSION, SPLIT_CODES, TOUCH_MODEL_CODES, pad_offsets, pad_touches,
                     write_array, write_offsets)

log = logging.getLogger(__name__)

__all__ = ["BuildConfig", "MeshSpec", "mesh_specs", "build_dataset", "process_mesh",
           "assign_mesh_splits", "run_cli"]

STAGES = ("load", "render", "voxelize", "touch")


@dataclass(frozen=True)
class MeshSpec:
    """Where one mesh comes from, small enough to send to a worker process.

    ``kind`` is ``"file"`` (``ref`` a path), ``"shape"`` or ``"procedural"`` (``ref`` is
    ``"index:seed"`` of the object in its generator, and ``":cat1+cat2"`` after it where a
    procedural set draws from some of its categories only).
    """

    name: str
    kind: str
    ref: str


@dataclass
class BuildConfig:
    """Everything that determines a dataset's content (stored in the file)."""

    source: str
    views_per_mesh: Optional[int] = None
    holdout_meshes: float = 0.2
    holdout_views: float = 0.2
    seed: int = 0
    noise: str = "none"
    touches: int = 40
    touch_model: str = "algorithm1"
    moves: list = field(default_factory=lambda: [0, 10])
    contact_error: float = 0.0
    distance: list = field(default_factory=lambda: [1.0, 1.0])
    min_depth_voxels: int = MIN_DEPTH_VOXELS
    min_inside_fraction: float = MIN_INSIDE_FRACTION
    grid: dict = field(default_factory=lambda: {"dim": GRID_DIM, "anchor": list(ANCHOR),
                                                "fill": FILL_FRACTION})
    truth: str = TRUTH_VOXELISER

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    def sensing(self) -> SensingConfig:
        """How each view is sensed (checks the values)."""
        return SensingConfig(noise=self.noise, touch_model=self.touch_model,
                             touches=self.touches, moves=tuple(self.moves),
                             contact_error=self.contact_error, distance=tuple(self.distance))


# ----------------------------------------------------------------------------- sources
#: spec kind of each geometric-shapes variant (the continuous set keeps the original kind,
#: so specs and builds from before the variants existed are unchanged)
_SHAPE_KINDS = {"continuous": "shape", "hypotheses": "shape_hypotheses"}


def mesh_specs(meshes: Optional[str] = None, shapes: Optional[int] = None,
               procedural: Optional[int] = None, seed: int = 0,
               shapes_variant: str = "continuous", categories=None) -> list:
    """The meshes of a build, as :class:`MeshSpec` in a fixed order.

    Parameters
    ----------
    meshes : str, optional
        A folder of meshes (see :func:`visuotactile.objects.folder.list_meshes`).
    shapes : int, optional
        Number of objects of the geometric-shapes set.
    procedural : int, optional
        Number of procedural household objects.
    seed : int
        Seed of the generated sets.
    shapes_variant : {"continuous", "hypotheses"}
        Which geometric-shapes set (:mod:`visuotactile.objects.shapes`).
    categories : str or sequence of str, optional
        With ``procedural``: draw from these categories only
        (:func:`visuotactile.objects.procedural.check_categories`), e.g. to train on fewer
        open, hollow objects than the full set's four in eleven.
    """
    if sum(x is not None for x in (meshes, shapes, procedural)) != 1:
        raise InputError("give exactly one source: --meshes DIR, --shapes N or --procedural N")
    if categories is not None and procedural is None:
        raise InputError("--categories chooses procedural objects: use it with --procedural N")
    if meshes is not None:
        from ..objects.folder import list_meshes
        return [MeshSpec(s.name, "file", str(s.path)) for s in list_meshes(meshes)]
    n = shapes if shapes is not None else procedural
    if n < 1:
        raise InputError(f"number of objects must be at least 1; got {n}")
    kind = "procedural"
    if shapes is not None:
        from ..objects.shapes import check_variant, hypothesis_shapes
        kind = _SHAPE_KINDS[check_variant(shapes_variant)]
        available = len(hypothesis_shapes()) if shapes_variant == "hypotheses" else n
        if n > available:
            raise InputError(f"the hypotheses shapes set has {available} objects; "
                             f"asked for {n}")
    subset = ""
    if categories is not None:
        from ..objects.procedural import CATEGORIES, check_categories
        names = check_categories(categories)
        subset = "" if names == CATEGORIES else ":" + "+".join(names)
    # Object i of a generator depends on (i, seed) only, not on how many are asked for.
    return [MeshSpec(f"{kind}_{i:05d}", kind, f"{i}:{seed}{subset}") for i in range(n)]


def load_spec(spec: MeshSpec):
    """The (centred) mesh of a spec, and the view orientations its kind asks for (or None)."""
    if spec.kind == "file":
        from ..objects.folder import load_mesh
        return load_mesh(spec.ref), None
    variants = {kind: variant for variant, kind in _SHAPE_KINDS.items()}
    if spec.kind in variants or spec.kind == "procedural":
        index, seed, *subset = spec.ref.split(":")
        index, seed = int(index), int(seed)
        if spec.kind in variants:
            from ..objects.shapes import geometric_shape
            return geometric_shape(index, seed, variants[spec.kind])[1], "shape"
        from ..objects.procedural import procedural_object
        return procedural_object(index, seed, subset[0].split("+") if subset else None)[1], None
    raise InputError(f"unknown mesh source kind {spec.kind!r}")


def _absolute(spec: MeshSpec) -> MeshSpec:
    if spec.kind != "file":
        return spec
    return MeshSpec(spec.name, spec.kind, str(Path(spec.ref).resolve()))


def assign_mesh_splits(names, fraction: float, seed: int) -> np.ndarray:
    """Seeded choice of holdout meshes: a split code (0 train, 2 holdout_mesh) per mesh.

    ``round(fraction * n)`` meshes are held out, at least one when ``fraction > 0`` and there
    are at least two meshes, and never all of them.
    """
    n = len(names)
    if not 0.0 <= fraction < 1.0:
        raise InputError(f"--holdout-meshes must be in [0, 1); got {fraction}")
    k = int(round(fraction * n))
    if fraction > 0 and n >= 2:
        k = min(max(k, 1), n - 1)
    codes = np.zeros(n, dtype=np.uint8)
    # Sorted names make the choice independent of the order files were listed in.
    order = np.argsort(np.asarray(names, dtype=object).astype(str))
    rng = np.random.default_rng([seed, 0x5EED])
    codes[order[rng.permutation(n)[:k]]] = SPLIT_CODES["holdout_mesh"]
    return codes


# ----------------------------------------------------------------------------- one mesh
def _view_orientations(config: BuildConfig, rng, kind: Optional[str]):
    from ..sensing.camera import sample_views, view_orientations
    if kind == "shape":
        from ..objects.shapes import shape_views
        n = config.views_per_mesh or 20
        rpy = np.asarray(shape_views(n, seed=rng), dtype=np.float64).reshape(-1, 3)
        return rpy, np.full(len(rpy), -1, dtype=np.int32)
    idx = sample_views(config.views_per_mesh, seed=rng)
    return view_orientations()[idx], idx.astype(np.int32)


def process_mesh(spec: MeshSpec, config: BuildConfig, mesh_split: int, mesh_seed) -> dict:
    """Render, voxelise and touch every view of one mesh.

    Returns
    -------
    dict
        ``status`` ("ok" or "skipped: reason"), per-view arrays (see
        :mod:`visuotactile.dataset.format`), ``n_rendered`` and per-stage seconds ``timing``.
    """
    from ..sensing.camera import Camera

    timing = dict.fromkeys(STAGES, 0.0)
    t0 = time.perf_counter()
    try:
        mesh, kind = load_spec(spec)
    except InputError as exc:
        return {"status": f"skipped: {exc}", "timing": timing, "n_rendered": 0}
    except Exception as exc:  # a corrupt file must not stop a build of thousands
        return {"status": f"skipped: unreadable mesh ({type(exc).__name__}: {exc})",
                "timing": timing, "n_rendered": 0}
    timing["load"] += time.perf_counter() - t0

    scene = ObjectScene(spec.name, mesh, Camera())
    sensing = config.sensing()
    rng = np.random.default_rng(mesh_seed)
    rpys, view_idx = _view_orientations(config, rng, kind)
    n_views = len(rpys)
    # The holdout views of a training mesh: a seeded 20 % of its views.
    view_split = np.full(n_views, mesh_split, dtype=np.uint8)
    if mesh_split == SPLIT_CODES["train"] and config.holdout_views > 0:
        k = int(round(config.holdout_views * n_views))
        view_split[rng.permutation(n_views)[:k]] = SPLIT_CODES["holdout_view"]
    view_seeds = rng.integers(0, 2**63 - 1, size=(n_views, 2))

    rows = {k: [] for k in ("depth", "tactile", "truth", "touch_points", "touch_move",
                            "touch_model", "distance", "split", "view_index", "rpy",
                            "object_to_camera", "grid_center", "voxel_size", "depth_offsets")}
    for i in range(n_views):
        # The per-view draws of a distance range or a mixed model have their own stream,
        # so a build without them is the same as before they existed.
        v = simulate_view(scene, rpys[i], sensing, render_seed=int(view_seeds[i, 0]),
                          touch_seed=int(view_seeds[i, 1]),
                          choice_seed=[int(view_seeds[i, 0]), 0xC401], view=int(view_idx[i]),
                          min_depth_voxels=config.min_depth_voxels,
                          min_inside_fraction=config.min_inside_fraction, timing=timing)
        if v is None:
            continue
        grid, pts, touch = v.grid, v.observation.depth, v.observation.tactile
        rows["depth"].append(pack(v.depth_occupancy))
        rows["tactile"].append(pack(grid.voxelize(touch)))
        rows["truth"].append(pack(v.truth))
        rows["touch_points"].append(touch.astype(np.float32))
        rows["touch_move"].append(v.touch_moves)
        rows["touch_model"].append(TOUCH_MODEL_CODES[v.touch_model])
        rows["distance"].append(v.observation.meta["distance"])
        rows["split"].append(view_split[i])
        rows["view_index"].append(view_idx[i])
        rows["rpy"].append(rpys[i].astype(np.float32))
        rows["object_to_camera"].append(v.observation.object_to_camera)
        rows["grid_center"].append(grid.center)
        rows["voxel_size"].append(grid.voxel_size)
        # where in its voxel the camera saw the surface, for the "offsets" input layout
        rows["depth_offsets"].append(grid.point_offsets(pts)[:, v.depth_occupancy].T
                                     .astype(np.float16))

    n_kept = len(rows["depth"])
    out = {"status": "ok" if n_kept else "skipped: no view passed the filter (>= "
           f"{config.min_depth_voxels} depth voxels, >= {config.min_inside_fraction:.0%} inside)",
           "timing": timing, "n_rendered": n_views}
    dtypes = {"split": np.uint8, "view_index": np.int32, "voxel_size": np.float64,
              "touch_model": np.uint8, "distance": np.float64}
    offsets = rows.pop("depth_offsets")
    touch_points, touch_move = rows.pop("touch_points"), rows.pop("touch_move")
    for k, v in rows.items():
        if v:
            out[k] = np.asarray(v, dtype=dtypes.get(k))
    if offsets:
        out["depth_offsets"] = pad_offsets(offsets)
    if touch_points:
        # Algorithm 1's rows keep their width of --touches, so such builds stay as before
        out["touch_points"], out["touch_move"] = pad_touches(touch_points, touch_move,
                                                             width=config.touches)
    return out


def _worker(job):
    # one task of visuotactile.engine.map_tasks: its result goes back to the driver, which
    # alone writes the part (a worker on another node cannot write the driver's disk)
    spec, config, mesh_split, mesh_seed = job
    return process_mesh(spec, config, mesh_split, mesh_seed)


# ----------------------------------------------------------------------------- parts
def _save_part(parts: Path, index: int, spec: MeshSpec, result: dict) -> None:
    arrays = {k: v for k, v in result.items() if isinstance(v, np.ndarray)}
    meta = {"name": spec.name, "status": result["status"], "timing": result["timing"],
            "n_rendered": result["n_rendered"]}
    with atomic_write(parts / f"{index:06d}.npz", "wb") as fh:
        np.savez(fh, meta=np.asarray(json.dumps(meta)), **arrays)


def _load_part(parts: Path, index: int):
    p = parts / f"{index:06d}.npz"
    if not p.exists():
        return None
    try:
        with np.load(p, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except Exception:
        return None  # a damaged part is simply redone
    meta = json.loads(str(d.pop("meta")))
    meta.update(d)
    return meta


_DTYPES = {"touch_model": np.uint8, "view_index": np.int32, "split": np.uint8}


def _assemble(out: Path, results: list, specs, mesh_splits, config: BuildConfig) -> dict:
    """Write the triplet file from every mesh's loaded part, in mesh order."""
    import h5py

    from ..sensing.camera import Camera

    fields = ("depth", "tactile", "truth", "split", "view_index", "rpy",
              "object_to_camera", "grid_center", "voxel_size", "touch_model", "distance")
    cols = {k: [] for k in fields}
    mesh_index, offsets, touch_points, touch_move = [], [], [], []
    for i, r in enumerate(results):
        if "depth" in r:
            for k in fields:
                cols[k].append(r[k])
            mesh_index.append(np.full(len(r["depth"]), i, dtype=np.int32))
            offsets.append(r.get("depth_offsets"))
            touch_points.extend(r["touch_points"])
            touch_move.extend(r["touch_move"])
    # every view's contacts, NaN-padded to the widest view (at least --touches wide)
    touch_points, touch_move = pad_touches(touch_points, touch_move, width=config.touches)
    # parts written before the offsets existed have none: the file then has none either
    with_offsets = bool(offsets) and all(o is not None for o in offsets)
    empty = {"depth": (0, 8000), "tactile": (0, 8000), "truth": (0, 8000),
             "rpy": (0, 3),
             "object_to_camera": (0, 4, 4), "grid_center": (0, 3)}
    tmp = out.with_name(f".{out.name}.tmp")
    with h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["config"] = config.to_json()
        f.attrs["camera"] = json.dumps({**Camera().to_dict(), "K": Camera().intrinsics.tolist()})
        f.attrs["package_version"] = __version__
        g = f.create_group("views")
        for k in fields:
            arr = np.concatenate(cols[k]) if cols[k] else np.zeros(empty.get(k, (0,)),
                                                                   dtype=_DTYPES.get(k))
            if k in ("depth", "tactile", "truth"):
                write_array(g, k, arr.astype(np.uint8), compress=True)
            else:
                write_array(g, k, arr)
        write_array(g, "mesh_index", np.concatenate(mesh_index) if mesh_index
                    else np.zeros(0, dtype=np.int32))
        write_array(g, "touch_points", touch_points)
        write_array(g, "touch_move", touch_move)
        if with_offsets:
            write_offsets(g, [row for part in offsets for row in part])
        m = f.create_group("meshes")
        write_array(m, "name", [s.name for s in specs], dtype=h5py.string_dtype())
        write_array(m, "status", [r["status"] for r in results], dtype=h5py.string_dtype())
        write_array(m, "split", np.asarray(mesh_splits, dtype=np.uint8))
        write_array(m, "n_views", np.array([len(r.get("depth", ())) for r in results],
                                                  dtype=np.int32))
        write_array(m, "n_rendered", np.array([r["n_rendered"] for r in results],
                                                     dtype=np.int32))
    os.replace(tmp, out)
    timing = {s: float(sum(r["timing"][s] for r in results)) for s in STAGES}
    return {"results": results, "timing": timing}


# ----------------------------------------------------------------------------- build
def build_dataset(specs, out, config: BuildConfig, workers: Optional[int] = None,
                  progress: Optional[bool] = None, max_meshes: Optional[int] = None,
                  engine: str = "local", address: Optional[str] = None) -> dict:
    """Build a triplet file from a list of :class:`MeshSpec`.

    Parameters
    ----------
    specs : list of MeshSpec
    out : path
        The HDF5 file to write; ``OUT.parts/`` holds the per-mesh parts while it builds.
    config : BuildConfig
    workers : int, optional
        Worker processes (default: the CPU count); 1 builds in this process.  With
        ``engine="ray"``, the CPUs of the Ray started here.
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    max_meshes : int, optional
        Stop after this many meshes have been processed in this call (used to test
        resuming); the file is then not assembled.
    engine : {"local", "ray"}
        Where the per-mesh tasks run (:func:`visuotactile.engine.map_tasks`); the file is
        the same, byte for byte, on either.
    address : str, optional
        With ``engine="ray"``: a running Ray cluster to run them on.

    Returns
    -------
    dict
        ``n_views`` kept, ``n_rendered``, ``skipped`` (name -> reason), ``timing`` (seconds
        per stage, summed over workers), ``wall_s``, ``complete`` (False if stopped early).
    """
    from tqdm import tqdm

    out = Path(out)
    if out.suffix not in (".h5", ".hdf5"):
        raise InputError(f"output must be an .h5 file; got {out}")
    parts = out.with_name(out.name + ".parts")
    if parts.exists() and not parts.is_dir():
        raise InputError(f"{parts} is a file; the build keeps its parts in that folder")
    check_outputs({"--out": out}, {"--meshes": [s.ref for s in specs if s.kind == "file"]
                                   + sorted({str(Path(s.ref).parent) for s in specs
                                             if s.kind == "file"})})
    if not specs:
        raise InputError("no meshes to build from")
    check_engine(engine, workers, address)
    names = [s.name for s in specs]
    # checked before anything is written, so a bad value leaves no unfinished build behind
    mesh_splits = assign_mesh_splits(names, config.holdout_meshes, config.seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    parts.mkdir(exist_ok=True)
    cfg_path = parts / "config.json"
    key = {"config": json.loads(config.to_json()), "meshes": names,
           "refs": [s.ref for s in specs]}
    if cfg_path.exists():
        try:
            stored = json.loads(cfg_path.read_text())
        except ValueError:
            stored = None   # a damaged key file: the parts cannot be trusted to match
        check_key(parts, stored, key, "build (configuration or mesh list)")
    cfg_path.write_text(key_text(key))

    seeds = np.random.SeedSequence(config.seed).spawn(len(specs))
    todo = [i for i in range(len(specs)) if _load_part(parts, i) is None]
    if max_meshes is not None:
        todo = todo[:max_meshes]
    # a file's path made absolute: a Ray worker need not start in this folder
    jobs = [(_absolute(specs[i]), config, int(mesh_splits[i]), seeds[i]) for i in todo]
    if progress is None:
        progress = sys.stderr.isatty()
    t0 = time.perf_counter()
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), unit="mesh",
               disable=not progress, desc="dataset")
    n_views = 0
    results = map_tasks(_worker, jobs, engine=engine, workers=workers, address=address)
    try:
        for j, result in results:
            index = todo[j]
            _save_part(parts, index, specs[index], result)
            n_views += len(result.get("depth", ()))
            bar.update(1)
            bar.set_postfix(views=n_views)
            if not result["status"].startswith("ok"):
                log.warning("%s %s", specs[index].name, result["status"])
    finally:
        bar.close()
        results.close()   # stops the workers of an interrupted build
    # every part is read once here, and the file assembled from what was read
    kept = [_load_part(parts, i) for i in range(len(specs))]
    remaining = [i for i, r in enumerate(kept) if r is None]
    summary = {"wall_s": time.perf_counter() - t0, "complete": not remaining}
    if remaining:
        summary.update(n_views=n_views, remaining=len(remaining))
        return summary
    if not any("depth" in r for r in kept):
        # a file of 0 views would "succeed" with nothing: say why instead, and leave no
        # parts behind to block a corrected command
        reasons = sorted({r["status"] for r in kept})
        shutil.rmtree(parts, ignore_errors=True)
        raise InputError(f"no view of the {len(specs)} meshes passed the filter, nothing was "
                         f"written: {'; '.join(reasons[:3])}"
                         + (f" (and {len(reasons) - 3} other reasons)" if len(reasons) > 3 else ""))
    assembled = _assemble(out, kept, specs, mesh_splits, config)
    shutil.rmtree(parts, ignore_errors=True)
    res = assembled["results"]
    summary.update(
        n_views=int(sum(len(r.get("depth", ())) for r in res)),
        n_rendered=int(sum(r["n_rendered"] for r in res)),
        skipped={s.name: r["status"] for s, r in zip(specs, res) if r["status"] != "ok"},
        timing=assembled["timing"])
    return summary


def run_cli(args) -> int:
    """``visuotactile dataset build``."""
    variant = getattr(args, "shapes_variant", "continuous")
    categories = getattr(args, "categories", None)
    specs = mesh_specs(meshes=args.meshes, shapes=args.shapes, procedural=args.procedural,
                       seed=args.seed, shapes_variant=variant, categories=categories)
    shapes_source = f"shapes:{args.shapes}" + ("" if variant == "continuous" else f":{variant}")
    # a subset of the categories is part of what the set is: "procedural:N:box+can"
    subset = specs[0].ref.split(":")[2:] if args.procedural is not None else []
    procedural_source = ":".join([f"procedural:{args.procedural}", *subset])
    source = (f"meshes:{args.meshes}" if args.meshes else
              shapes_source if args.shapes is not None else procedural_source)
    if args.views_per_mesh is not None and args.views_per_mesh < 1:
        raise InputError(f"--views-per-mesh must be at least 1; got {args.views_per_mesh}")
    if not 0.0 <= args.holdout_views < 1.0:
        raise InputError(f"--holdout-views must be in [0, 1); got {args.holdout_views}")
    from ..simulation import parse_range

    config = BuildConfig(source=source, views_per_mesh=args.views_per_mesh,
                         holdout_meshes=args.holdout_meshes, holdout_views=args.holdout_views,
                         seed=args.seed, noise=args.noise, touches=args.touches,
                         touch_model=args.touch_model,
                         moves=list(parse_range(args.moves, int, "--moves")),
                         contact_error=args.contact_error,
                         distance=list(parse_range(args.distance, float, "--distance")))
    config.sensing()  # every value checked before anything is written
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    s = build_dataset(specs, args.out, config, workers=args.workers,
                      engine=getattr(args, "engine", "local"),
                      address=getattr(args, "address", None))
    print(f"wrote {args.out}: {s['n_views']} views of {len(specs) - len(s['skipped'])} meshes "
          f"({s['n_rendered']} rendered, {len(s['skipped'])} meshes skipped) "
          f"in {s['wall_s']:.1f} s ({s['n_rendered'] / max(s['wall_s'], 1e-9):.1f} views/s)")
    for name, reason in s["skipped"].items():
        print(f"  skipped {name}: {reason}")
    return 0
