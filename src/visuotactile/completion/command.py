"""``visuotactile complete``: clouds in, a mesh (and optionally a JSON report) out.

Bad input -- an unreadable or empty cloud, too few finite points, a cloud in millimetres,
touches outside the depth cloud's grid, an unknown method or output format -- raises
:class:`~visuotactile.errors.InputError`, which the command line prints as one line with exit
status 2. Nothing is written unless the completion succeeds, and both files are written
atomically (the mesh first, then the report), so a failure never leaves a partial file.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .. import io
from ..errors import InputError
from .base import complete

__all__ = ["run_cli", "report"]

#: the methods that take a network (``--model``)
NETWORK_METHODS = ("cnn", "depth-cnn")


def report(result, args) -> dict:
    """The JSON report of a completion: inputs, grid, mesh summary, timings, warnings."""
    mesh = result.mesh
    return {
        "method": result.method,
        "depth": str(args.depth) if args.depth is not None else None,
        "depth_image": (None if getattr(args, "depth_image", None) is None
                        else str(args.depth_image)),
        "tactile": None if args.tactile is None else str(args.tactile),
        "model": _model_arg(args.model),
        "symmetric": bool(getattr(args, "symmetric", False)),
        "precision": getattr(args, "precision", "fp32"),
        "out": str(args.out),
        "grid": None if result.grid is None else result.grid.to_dict(),
        "mesh": {"vertices": int(len(mesh.vertices)), "faces": int(len(mesh.faces)),
                 "watertight": bool(mesh.is_watertight),
                 "volume_m3": float(mesh.volume) if mesh.is_watertight else None,
                 "bounds_m": mesh.bounds.tolist()},
        "uncertainty": _uncertainty_summary(result),
        "timings_s": {k: float(v) for k, v in result.timings.items()},
        "warnings": list(result.warnings),
    }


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
    image = getattr(args, "depth_image", None)
    io.check_outputs({"--out": out, "--report": args.report},
                     {"--depth": args.depth, "--depth-image": image,
                      "--intrinsics": getattr(args, "intrinsics", None),
                      "--mask": getattr(args, "mask", None), "--tactile": args.tactile,
                      "--camera-pose": getattr(args, "camera_pose", None),
                      "--model": [m for m in (args.model or []) if Path(m).exists()]})
    if getattr(args, "frame", "camera") == "world" and getattr(args, "camera_pose", None) is None:
        raise InputError("--frame world needs --camera-pose (camera to world)")
    pose = None
    if getattr(args, "camera_pose", None) is not None:
        from ..tabletop import read_camera_pose
        pose = read_camera_pose(args.camera_pose)
    if image is None:
        for flag in ("intrinsics", "mask", "depth_scale", "pixel"):
            if getattr(args, flag, None) is not None:
                raise InputError(f"--{flag.replace('_', '-')} goes with --depth-image")
    symmetric = bool(getattr(args, "symmetric", False))
    precision = getattr(args, "precision", "fp32")
    for flag, given in (("--model", args.model is not None), ("--symmetric", symmetric),
                        ("--precision", precision != "fp32")):
        if given and args.method not in NETWORK_METHODS:
            raise InputError(f"{flag} applies to the network methods "
                             f"({', '.join(NETWORK_METHODS)}); method {args.method!r} takes none")
    if image is not None:
        if getattr(args, "intrinsics", None) is None:
            raise InputError("--depth-image needs --intrinsics (JSON or a ROS CameraInfo YAML)")
        img = io.read_depth_image(image, getattr(args, "depth_scale", None))
        depth, pixels = io.cloud_from_depth_image(img, io.read_intrinsics(args.intrinsics),
                                                  mask=getattr(args, "mask", None),
                                                  return_pixels=True)
        if not len(depth):
            raise InputError(f"{image}: no pixel with a depth" +
                             (" inside the mask" if getattr(args, "mask", None) else ""))
        if getattr(args, "scene", False):
            from ..segmentation import segment_scene
            at = None
            if getattr(args, "pixel", None):
                parts = str(args.pixel).split(",")
                if len(parts) != 2 or not all(p.strip().lstrip("-").isdigit() for p in parts):
                    raise InputError(f"--pixel takes U,V (column, row); got {args.pixel!r}")
                at = (int(parts[0]), int(parts[1]))
            seg = segment_scene(depth, pixels, img.shape, pixel=at)
            for w in seg.warnings:
                print(f"visuotactile complete: warning: {w}", file=sys.stderr)
            depth = seg.object_points
    elif getattr(args, "scene", False):
        raise InputError("--scene goes with --depth-image")
    else:
        depth = io.read_cloud(args.depth)
    tactile = None if args.tactile is None else io.read_cloud(args.tactile)
    model = _model_arg(args.model)
    if isinstance(model, list):
        from ..models.ensemble import load_ensemble
        model = load_ensemble(model)
    options = {} if model is None else {"model": model}
    if symmetric:
        options["symmetric"] = True
    if precision != "fp32":
        options["precision"] = precision
    result = complete(depth, tactile, method=args.method, **options)
    for warning in result.warnings:
        print(f"visuotactile complete: warning: {warning}", file=sys.stderr)
    if len(result.mesh.faces) == 0:
        print(f"visuotactile complete: error: the {args.method} completion is empty; "
              "no mesh written", file=sys.stderr)
        return 1
    if getattr(args, "frame", "camera") == "world":
        result.mesh.apply_transform(pose)
    io.write_mesh(out, result.mesh)
    if args.report is not None:
        with io.atomic_write(args.report, "w") as f:
            json.dump(report(result, args), f, indent=2)
            f.write("\n")
    print(f"wrote {out} ({len(result.mesh.faces)} faces, {args.method}, "
          f"{result.timings['total'] * 1e3:.0f} ms)")
    return 0
