"""``visuotactile complete``: clouds in, a mesh (and optionally a JSON report) out.

The depth is a cloud file, a depth image file with its intrinsics, or a robot's recording
(``--bag``, read by :mod:`visuotactile.rosbag`); a depth image, from a file or a bag, goes
through one path (:func:`_cloud_from_image`: back-projection, mask, ``--scene``).

Bad input -- an unreadable or empty cloud, too few finite points, a cloud in millimetres,
touches outside the depth cloud's grid, an unknown method or output format -- raises
:class:`~visuotactile.errors.InputError`, which the command line prints as one line with exit
status 2. Nothing is written unless the completion succeeds, and every file is written
atomically (the mesh first, then the report, then the ``--html`` page of
:mod:`visuotactile.viewer`), so a failure never leaves a partial file.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from .base import complete

__all__ = ["run_cli", "report"]

#: the methods that take a network (``--model``)
NETWORK_METHODS = ("cnn", "depth-cnn")


def report(result, args, reading=None, mesh_checks: bool = True) -> dict:
    """The JSON report of a completion: inputs, grid, mesh summary, timings, warnings.

    ``reading`` (a :class:`visuotactile.rosbag.BagReading`) adds which messages of a
    recording were read, under ``"bag"``. ``mesh_checks=False`` leaves the mesh's
    ``watertight`` and ``volume_m3`` out (None): the two take some 10 ms on a 20,000-face
    mesh, which the completion service does not spend on every answer.
    """
    mesh = result.mesh
    watertight = bool(mesh.is_watertight) if mesh_checks else None
    return {
        "method": result.method,
        "depth": str(args.depth) if args.depth is not None else None,
        "depth_image": (None if getattr(args, "depth_image", None) is None
                        else str(args.depth_image)),
        "bag": None if reading is None else reading.to_dict(),
        "tactile": None if args.tactile is None else str(args.tactile),
        "sweeps": None if getattr(args, "sweeps", None) is None else str(args.sweeps),
        "model": _model_arg(args.model),
        "symmetric": bool(getattr(args, "symmetric", False)),
        "precision": getattr(args, "precision", "fp32"),
        "out": str(args.out),
        "grid": None if result.grid is None else result.grid.to_dict(),
        "mesh": {"vertices": int(len(mesh.vertices)), "faces": int(len(mesh.faces)),
                 "watertight": watertight,
                 "volume_m3": float(mesh.volume) if watertight else None,
                 "bounds_m": _mesh_bounds(mesh).tolist()},
        "uncertainty": _uncertainty_summary(result),
        "timings_s": {k: float(v) for k, v in result.timings.items()},
        "warnings": list(result.warnings),
    }


def _mesh_bounds(mesh) -> np.ndarray:
    """``mesh.bounds`` (the box of the vertices the faces use), computed faster.

    trimesh's reduces the ``(N, 3)`` vertices along their first axis, which numpy does some
    20 times slower than along contiguous rows (0.8 ms against 0.05 on a 12,000-vertex mesh,
    a served completion's answer), after hashing the arrays for its cache. The same numbers:
    a minimum and a maximum are exact.
    """
    vertices = np.asarray(mesh.vertices)
    used = np.zeros(len(vertices), dtype=bool)
    used[np.asarray(mesh.faces).ravel()] = True
    if not used.all():
        vertices = vertices[used]
    if len(vertices) == 0:
        return mesh.bounds          # None, as trimesh says of a mesh without faces
    rows = np.ascontiguousarray(vertices.T)
    return np.array([rows.min(axis=1), rows.max(axis=1)])


def _uncertainty_summary(result):
    # how unsure the network is, in a few numbers (network methods only)
    if result.uncertainty is None:
        return None
    h = result.uncertainty
    out = {"mean_entropy_bits_occupied": float(h[result.occupancy].mean())
           if result.occupancy.any() else 0.0,
           "voxels_over_half_a_bit": int((h > 0.5).sum()), "max_entropy_bits": float(h.max())}
    if result.mirror_spread is not None:
        out["max_mirror_spread"] = float(result.mirror_spread.max())
        out["voxels_mirror_spread_over_0.1"] = int((result.mirror_spread > 0.1).sum())
    return out


def _model_arg(model):
    # one --model is recorded as it always was, a string; several as their list
    if isinstance(model, (list, tuple)):
        return model[0] if len(model) == 1 else list(model)
    return model


def _check_bag_flags(args) -> None:
    # --topic and its company make sense only with --bag, and --bag only with a topic
    bag_flags = ("topic", "info_topic", "touch_topic", "time")
    if getattr(args, "bag", None) is None:
        for flag in bag_flags:
            if getattr(args, flag, None) is not None:
                raise InputError(f"--{flag.replace('_', '-')} goes with --bag")
        return
    if args.topic is None:
        raise InputError("--bag needs --topic: the depth topic (a sensor_msgs/PointCloud2 or "
                         "a depth sensor_msgs/Image)")
    if args.tactile is not None and args.touch_topic is not None:
        raise InputError("--tactile and --touch-topic both give the touches; use one")


def _scene_object(points, pixels, image_shape, args):
    """The segmentation of a table-top scene (``--scene``, ``--pixel``): the object's points,
    the table and the rest."""
    from ..segmentation import segment_scene

    at = None
    if getattr(args, "pixel", None):
        parts = str(args.pixel).split(",")
        if len(parts) != 2 or not all(p.strip().lstrip("-").isdigit() for p in parts):
            raise InputError(f"--pixel takes U,V (column, row); got {args.pixel!r}")
        at = (int(parts[0]), int(parts[1]))
    seg = segment_scene(points, pixels, image_shape, pixel=at)
    for w in seg.warnings:
        print(f"visuotactile complete: warning: {w}", file=sys.stderr)
    return seg


def scene_surface_options(seg) -> dict:
    """What a scene adds to the carved surface of a network completion: the rest of the
    scene as occluders (nothing hidden behind them is carved) and the table as the plane
    the object stands on (nothing of it lies inside the table)."""
    return {"occluders": seg.occluders, "support_plane": seg.plane}


def _weighted(spec: str):
    """``PATH`` or ``PATH@WEIGHT`` -> (path, weight or None); an ``@`` not followed by a
    number is part of the path."""
    path, sep, tail = spec.rpartition("@")
    if sep:
        try:
            weight = float(tail)
        except ValueError:
            return spec, None
        if np.isfinite(weight) and weight >= 0:
            return path, weight
        raise InputError(f"--model weight must be a non-negative number; got {tail!r}")
    return spec, None


def _members(weighted) -> list:
    """``(path, weight or None)`` pairs -> the ``[path, weight]`` members of an ensemble
    (an unweighted member weighs 1)."""
    return [[path, 1.0 if weight is None else weight] for path, weight in weighted]


def network_options(models=(), symmetric: bool = False, methods=NETWORK_METHODS) -> dict:
    """The per-method keywords of :func:`visuotactile.completion.complete` that the
    experiments' ``--model METHOD=MODEL.pt`` and ``--symmetric`` ask for.

    Parameters
    ----------
    models : sequence of str
        ``METHOD=MODEL.pt`` items, METHOD a network method and MODEL.pt an existing file.
        A method given several files runs their ensemble
        (:class:`visuotactile.models.ensemble.Ensemble`), each weighted by an optional
        ``@WEIGHT`` suffix (default 1; the weights are normalised), e.g.
        ``cnn=cnn.pt@0.7 cnn=depth-cnn.pt@0.3``.
    symmetric : bool
        Average every network method of ``methods`` over the grid's 8 mirror images.
    methods : sequence of str
        The methods of the run (``symmetric`` applies to its network methods only).

    Returns
    -------
    dict
        Method -> keywords (``model``, ``symmetric``); methods without any are absent.

    Examples
    --------
    >>> network_options(symmetric=True, methods=["cnn", "convex-hull"])
    {'cnn': {'symmetric': True}}
    >>> network_options(["cnn"])
    Traceback (most recent call last):
    ...
    visuotactile.errors.InputError: --model takes METHOD=MODEL.pt[@WEIGHT] with METHOD cnn or depth-cnn and an existing file; got 'cnn'
    """
    options: dict = {}
    given: dict = {}
    for item in models or ():
        method, sep, spec = str(item).partition("=")
        path, weight = _weighted(spec)
        if not sep or method not in NETWORK_METHODS or not Path(path).is_file():
            raise InputError(f"--model takes METHOD=MODEL.pt[@WEIGHT] with METHOD "
                             f"{' or '.join(NETWORK_METHODS)} and an existing file; got {item!r}")
        given.setdefault(method, []).append((path, weight))
    for method, members in given.items():
        # one file is the method's network; several are their (weighted) ensemble
        if len(members) == 1 and members[0][1] is None:
            options.setdefault(method, {})["model"] = members[0][0]
        else:
            options.setdefault(method, {})["model"] = _members(members)
    if symmetric:
        for method in methods:
            if method in NETWORK_METHODS:
                options.setdefault(method, {})["symmetric"] = True
    return options


def network_config(method_options) -> dict:
    """What a run's network options add to its configuration: ``models`` (method -> the
    weights' path) and ``symmetric``, each only where it was asked for, so that runs
    without them stay resumable (:mod:`visuotactile.resume` compares configurations).

    >>> network_config({"cnn": {"model": "cnn.pt", "symmetric": True}, "depth-cnn": {}})
    {'models': {'cnn': 'cnn.pt'}, 'symmetric': True}
    >>> network_config(None)
    {}
    """
    options = method_options or {}
    out = {}
    models = {m: o["model"] for m, o in options.items() if "model" in o}
    if models:
        out["models"] = models
    if any(o.get("symmetric") for o in options.values()):
        out["symmetric"] = True
    return out


def table_options(method: str, plane) -> dict:
    """The keywords of :func:`visuotactile.completion.complete` that bound a network
    method's surface by the table the object stands on (nothing of it inside the table);
    none for another method or without a table."""
    if plane is None or method not in NETWORK_METHODS:
        return {}
    return {"surface_options": {"support_plane": plane}}


def _cloud_from_image(image, intrinsics, args, source: str):
    """The depth cloud of a depth image in metres: back-projected, masked, and with
    ``--scene`` the one object's (a file's image and a bag's alike).

    Parameters
    ----------
    image : (height, width) float
        Metres, NaN where there is no return.
    intrinsics : visuotactile.depth_image.Intrinsics
    args : argparse.Namespace
        ``mask``, ``scene`` and ``pixel`` are read from it.
    source : str
        How to name the image in errors.

    Returns
    -------
    depth : (N, 3) float64
    scene : SceneSegmentation or None
        With ``--scene``, the segmentation.
    """
    mask = getattr(args, "mask", None)
    depth, pixels = io.cloud_from_depth_image(image, intrinsics, mask=mask, return_pixels=True)
    if not len(depth):
        raise InputError(f"{source}: no pixel with a depth" +
                         (" inside the mask" if mask else ""))
    if getattr(args, "scene", False):
        seg = _scene_object(depth, pixels, image.shape, args)
        return seg.object_points, seg
    return depth, None


def _page(depth, tactile, result, args, pose) -> str:
    """The ``--html`` page: the clouds completed and the mesh, in the mesh's frame."""
    from ..viewer import comparison_panels, page_html

    world = getattr(args, "frame", "camera") == "world"
    if world:
        import trimesh
        depth = trimesh.transform_points(depth, pose)
        tactile = None if tactile is None else trimesh.transform_points(tactile, pose)
    source = next((str(v) for v in (args.depth, getattr(args, "depth_image", None),
                                     getattr(args, "bag", None)) if v is not None), "")
    return page_html(comparison_panels(depth, tactile, {args.method: result.mesh}),
                     title=f"visuotactile complete: {args.method}, {Path(source).name}",
                     frame="world" if world else "camera")


def _check_move_flags(args, move_out) -> None:
    """``--next-move`` needs a network's probabilities; its options need ``--next-move``."""
    from ..sensing.active import N_CANDIDATES

    if move_out is None:
        for flag, default in (("move_policy", "uncertainty"), ("candidates", N_CANDIDATES)):
            if getattr(args, flag, default) != default:
                raise InputError(f"--{flag.replace('_', '-')} goes with --next-move")
        return
    if Path(move_out).suffix.lower() != ".json":
        raise InputError(f"--next-move {move_out}: expected a .json file")
    if args.method not in NETWORK_METHODS:
        raise InputError(f"--next-move weighs the occupancy probabilities of a network "
                         f"({', '.join(NETWORK_METHODS)}); method {args.method!r} has none")
    if int(getattr(args, "candidates", N_CANDIDATES)) < 1:
        raise InputError(f"--candidates must be >= 1; got {args.candidates}")


def next_move_report(result, tactile, args, table=None, pose=None) -> dict:
    """The ``--next-move`` JSON: the guarded move to make next after this completion.

    Parameters
    ----------
    result : Completion
        A network's (it has probabilities), camera frame.
    tactile : (K, 3) float or None
        The contacts made so far, camera frame.
    args : argparse.Namespace
        ``move_policy``, ``candidates``, ``seed`` and ``frame`` are read from it.
    table : (4,) float, optional
        The table plane (camera frame) of a ``--scene``: the move starts above it.
    pose : (4, 4) float, optional
        Camera to world, for ``--frame world``.

    Returns
    -------
    dict
        ``move`` (:meth:`visuotactile.sensing.guarded_touch.GuardedMove.to_dict`), ``frame``,
        ``policy``, ``score``, ``candidates``, ``touches``, ``table`` (camera frame, or
        null) and ``choose_s``.
    """
    import time

    from ..sensing.active import next_move

    t0 = time.perf_counter()
    move, score = next_move(result, tactile, policy=args.move_policy,
                            n_candidates=args.candidates, seed=args.seed, table=table)
    elapsed = time.perf_counter() - t0
    frame = getattr(args, "frame", "camera")
    if frame == "world":
        move = move.transformed(pose)
    return {"frame": frame, "policy": args.move_policy, "move": move.to_dict(),
            "score": score, "candidates": int(args.candidates),
            "touches": 0 if tactile is None else int(len(tactile)),
            "table": None if table is None else [float(v) for v in table],
            "choose_s": elapsed}


def run_cli(args) -> int:
    """Run ``visuotactile complete`` (flags: see :mod:`visuotactile.cli`).

    Returns
    -------
    int
        0 on success, 1 if the method produced an empty mesh (nothing is written).
    """
    out = Path(args.out)
    if out.suffix.lower() not in io.MESH_FORMATS:
        raise InputError(f"--out {out}: unknown mesh extension {out.suffix!r}; expected one of "
                         f"{', '.join(io.MESH_FORMATS)}")
    page = getattr(args, "html", None)
    if page is not None:
        from ..viewer import check_page_path
        check_page_path(page)
    image = getattr(args, "depth_image", None)
    bag = getattr(args, "bag", None)
    move_out = getattr(args, "next_move", None)
    _check_move_flags(args, move_out)
    io.check_outputs({"--out": out, "--report": args.report, "--html": page,
                      "--next-move": move_out},
                     {"--depth": args.depth, "--depth-image": image, "--bag": bag,
                      "--intrinsics": getattr(args, "intrinsics", None),
                      "--mask": getattr(args, "mask", None), "--tactile": args.tactile,
                      "--sweeps": getattr(args, "sweeps", None),
                      "--camera-pose": getattr(args, "camera_pose", None),
                      "--model": [m for m in (args.model or []) if Path(m).exists()]})
    if getattr(args, "frame", "camera") == "world" and getattr(args, "camera_pose", None) is None:
        raise InputError("--frame world needs --camera-pose (camera to world)")
    pose = None
    if getattr(args, "camera_pose", None) is not None:
        from ..tabletop import read_camera_pose
        pose = read_camera_pose(args.camera_pose)
    if image is None:
        # a bag's depth image takes a mask and a pixel as a file's does
        for flag in ("intrinsics", "depth_scale") + (() if bag else ("mask", "pixel")):
            if getattr(args, flag, None) is not None:
                raise InputError(f"--{flag.replace('_', '-')} goes with --depth-image")
    _check_bag_flags(args)
    symmetric = bool(getattr(args, "symmetric", False))
    precision = getattr(args, "precision", "fp32")
    for flag, given in (("--model", args.model is not None), ("--symmetric", symmetric),
                        ("--precision", precision != "fp32")):
        if given and args.method not in NETWORK_METHODS:
            raise InputError(f"{flag} applies to the network methods "
                             f"({', '.join(NETWORK_METHODS)}); method {args.method!r} takes none")
    reading = scene = None
    if image is not None:
        if getattr(args, "intrinsics", None) is None:
            raise InputError("--depth-image needs --intrinsics (JSON or a ROS CameraInfo YAML)")
        img = io.read_depth_image(image, getattr(args, "depth_scale", None))
        depth, scene = _cloud_from_image(img, io.read_intrinsics(args.intrinsics), args,
                                         str(image))
    elif bag is not None:
        from ..rosbag import read_recording
        reading = read_recording(bag, args.topic, info_topic=args.info_topic,
                                 touch_topic=args.touch_topic, time_s=args.time)
        if reading.image is not None:
            depth, scene = _cloud_from_image(reading.image, reading.intrinsics, args,
                                             f"{bag} {args.topic}")
        elif getattr(args, "mask", None) is not None:
            raise InputError(f"--mask goes with a depth image; {args.topic} is a PointCloud2")
        elif getattr(args, "scene", False):
            scene = _scene_object(reading.points, reading.pixels, reading.image_shape, args)
            depth = scene.object_points
        else:
            depth = reading.points
    elif getattr(args, "scene", False):
        raise InputError("--scene goes with --depth-image or --bag")
    else:
        depth = io.read_cloud(args.depth)
    tactile = None if args.tactile is None else io.read_cloud(args.tactile)
    if reading is not None and reading.touches is not None:
        tactile = reading.touches
    model = _model_arg(args.model)
    if isinstance(model, list):
        # several networks: their ensemble, each weighted by an optional @WEIGHT suffix
        model = _members(map(_weighted, model))
    options = {} if model is None else {"model": model}
    if symmetric:
        options["symmetric"] = True
    if precision != "fp32":
        options["precision"] = precision
    if scene is not None and args.method in NETWORK_METHODS:
        options["surface_options"] = scene_surface_options(scene)
    sweeps = None
    if getattr(args, "sweeps", None) is not None:
        from ..sensing.free_space import read_sweeps
        sweeps = read_sweeps(args.sweeps)
    result = complete(depth, tactile, method=args.method, sweeps=sweeps, **options)
    for warning in result.warnings:
        print(f"visuotactile complete: warning: {warning}", file=sys.stderr)
    if len(result.mesh.faces) == 0:
        print(f"visuotactile complete: error: the {args.method} completion is empty; "
              "no mesh written", file=sys.stderr)
        return 1
    if getattr(args, "frame", "camera") == "world":
        result.mesh.apply_transform(pose)
    # the page is made before anything is written, so that its failure leaves nothing
    text = None if page is None else _page(depth, tactile, result, args, pose)
    move = None if move_out is None else next_move_report(
        result, tactile, args, None if scene is None else scene.plane, pose)
    io.write_mesh(out, result.mesh)
    if move is not None:
        io.write_json_atomic(move_out, move)
    if args.report is not None:
        with io.atomic_write(args.report, "w") as f:
            json.dump(report(result, args, reading), f, indent=2)
            f.write("\n")
    if text is not None:
        io.write_text_atomic(page, text)
    print(f"wrote {out} ({len(result.mesh.faces)} faces, {args.method}, "
          f"{result.timings['total'] * 1e3:.0f} ms)")
    return 0
