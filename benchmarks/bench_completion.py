"""Time every completion method end to end: a depth cloud and touches in, a mesh out.

In process and warm (one untimed run first, so model loading and imports are excluded), the
median over ``--repeats`` runs of :func:`visuotactile.completion.complete`, with the median of
every stage. The paper's Table V measured the same thing (wall time from the clouds to a
mesh): 0.198 s for the convex hull, 1.533 s partial, 3.3 s for its CNNs and 45.5 s for GPIS.
Targets here: ``cnn`` at most 100 ms on 2 cores, ``gpis`` at the paper's settings at most 5 s.

The view is a YCB mesh (default ``010_potted_meat_can`` if present, else a capsule) rendered
by the virtual camera and touched by Algorithm 1. Without shipped weights or ``--model`` the
CNN methods run a freshly initialised network of the default architecture, which costs the
same time as a trained one.

With ``--symmetric`` the CNN methods are also timed averaged over the grid's eight mirror
images (``complete(..., symmetric=True)``, rows ``cnn+mirrors``), which has no target. With
``--bf16`` they are timed again with the network in bfloat16 (``precision="bf16"``, rows
``cnn@bf16``), where the CPU has AVX512-BF16 or AMX.

Run: ``python benchmarks/bench_completion.py [--threads 2] [--repeats 7] [--symmetric] [--bf16]
[--out FILE.json]``
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path


DEFAULT_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"
METHODS = ("cnn", "depth-cnn", "partial", "convex-hull", "gpis")
#: median seconds each method should stay under
TARGETS = {"cnn": 0.100, "gpis": 5.0}


def make_view(mesh_path: Path | None, seed: int = 0):
    """(depth, touches) of one view of a mesh 1 m in front of the camera."""
    import trimesh

    from visuotactile.grid import VoxelGrid
    from visuotactile.sensing.camera import object_pose, render_depth
    from visuotactile.sensing.touch import algorithm1
    from visuotactile.voxelize import solid_occupancy

    if mesh_path is not None and mesh_path.is_file():
        mesh = trimesh.load(mesh_path, force="mesh")
    else:
        mesh = trimesh.creation.capsule(height=0.08, radius=0.035)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    mesh.apply_transform(object_pose((0.3, 0.6, 0.2)))
    depth = render_depth(mesh)
    grid = VoxelGrid.from_points(depth)
    touches = algorithm1(solid_occupancy(mesh, grid), grid, seed=seed)
    return depth, touches


def network(name: str, model_arg: str | None):
    """The network a CNN method runs: ``--model``, the shipped weights, or an untrained stand-in."""
    from visuotactile.completion.cnn import resolve_model
    from visuotactile.errors import InputError

    try:
        return resolve_model(model_arg, name), "trained"
    except InputError:
        if model_arg is not None:        # a model was asked for: its error is the answer
            raise
        from visuotactile.models import DEFAULT_ARCH, build_model

        net = build_model(DEFAULT_ARCH, in_channels=1).eval()
        net.set_input_spec("depth+tactile" if name == "cnn" else "depth", "merged")
        return net, f"untrained {DEFAULT_ARCH} (no weights found)"


def time_method(method: str, depth, touches, repeats: int, **options) -> dict:
    """Median total and per-stage seconds of ``repeats`` warm runs."""
    from visuotactile.completion import complete

    complete(depth, touches, method=method, **options)          # warm-up, untimed
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        c = complete(depth, touches, method=method, **options)
        wall = time.perf_counter() - t0
        runs.append(dict(c.timings, wall=wall))
    stages = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in runs[0]}
    return {"median_s": statistics.median(r["wall"] for r in runs),
            "min_s": min(r["wall"] for r in runs), "stages_s": stages,
            "faces": int(len(c.mesh.faces))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--mesh", type=Path, default=DEFAULT_MESHES / "010_potted_meat_can.stl")
    ap.add_argument("--model", default=None, help="MODEL.pt for the CNN methods")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--gpis-repeats", type=int, default=3, help="GPIS takes seconds a run")
    ap.add_argument("--threads", type=int, default=2, help="torch threads (the target is 2 cores)")
    ap.add_argument("--symmetric", action="store_true",
                    help="also time the CNN methods averaged over the 8 mirror images")
    ap.add_argument("--bf16", action="store_true",
                    help="also time the CNN methods with the network in bfloat16")
    ap.add_argument("--mix", type=float, default=None, metavar="W",
                    help="also time cnn as the ensemble of the shipped depth + touch network "
                         "(weight W) and the depth-only one (1 - W)")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = ap.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        print(f"bench_completion: unknown methods {unknown}; known: {list(METHODS)}", file=sys.stderr)
        return 2
    if any(m in ("cnn", "depth-cnn") for m in methods):
        import torch

        torch.set_num_threads(args.threads)
    depth, touches = make_view(args.mesh)
    print(f"view: {args.mesh.stem if args.mesh.is_file() else 'capsule'}, {len(depth)} depth points, "
          f"{len(touches)} touches, {args.threads} torch threads")
    results = {}
    from visuotactile.completion.command import NETWORK_METHODS

    nets = [m for m in methods if m in NETWORK_METHODS]
    runs = [(m, False, "fp32") for m in methods]
    if args.mix is not None:
        runs.append(("cnn+depth-cnn", False, "fp32"))
    if args.symmetric:
        runs += [(m, True, "fp32") for m in nets]
    if args.bf16 and nets:
        import torch

        from visuotactile.models.precision import bf16_supported

        if not bf16_supported(torch.device("cpu")):
            print("bench_completion: --bf16: this CPU has no AVX512-BF16/AMX", file=sys.stderr)
            return 2
        runs += [(m, sym, "bf16") for sym in (False, True)[:1 + args.symmetric] for m in nets]
    for method, symmetric, precision in runs:
        options, note = {}, ""
        if method == "cnn+depth-cnn":
            options["model"] = [("cnn", args.mix), ("depth-cnn", 1.0 - args.mix)]
            note = f"shipped cnn x {args.mix:g} + depth-cnn x {1.0 - args.mix:g}"
        elif method in ("cnn", "depth-cnn"):
            from visuotactile.errors import InputError

            try:
                options["model"], note = network(method, args.model)
            except InputError as exc:
                print(f"bench_completion: {exc}", file=sys.stderr)
                return 2
        if symmetric:
            options["symmetric"] = True
        if precision != "fp32":
            options["precision"] = precision
        repeats = args.gpis_repeats if method == "gpis" else args.repeats
        # the ensemble row is the cnn method with both networks as its model
        r = time_method("cnn" if method == "cnn+depth-cnn" else method, depth, touches,
                        repeats, **options)
        r["network"] = note or None
        row = method + ("+mirrors" if symmetric else "") + ("" if precision == "fp32" else "@bf16")
        results[row] = r
        target = None if symmetric or precision != "fp32" else TARGETS.get(method)
        verdict = "" if target is None else (" (target %.0f ms: %s)" % (
            target * 1e3, "met" if r["median_s"] <= target else "MISSED"))
        stages = ", ".join(f"{k} {v * 1e3:.1f}" for k, v in r["stages_s"].items()
                           if k not in ("total", "wall"))
        print(f"{row:16s} median {r['median_s'] * 1e3:8.1f} ms{verdict}  [{stages}]"
              + (f"  network: {note}" if note else ""), flush=True)
    if args.out:
        # written to a temporary name and renamed, so an interrupted run leaves no half file
        tmp = args.out.with_name(args.out.name + ".tmp")
        config = dict(vars(args), mesh=str(args.mesh), out=str(args.out))
        tmp.write_text(json.dumps({"config": config, "methods": results}, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
