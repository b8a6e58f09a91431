"""Which surface extractor turns a CNN's 40^3 probabilities into the best mesh?

For views of YCB meshes (rendered by the virtual camera, touched by Algorithm 1) this meshes
the same probabilities with every extractor of :mod:`visuotactile.completion.surface` and
scores the meshes against the true mesh: mesh Jaccard at 80^3 (Table I), the Hausdorff mean
(Table II) and the extraction time.

The probabilities come from a trained network (``--model``), from the true occupancy
itself (``--model truth``: what a perfect 40^3 network would give, so the figure is the ceiling
that the grid's resolution and the extractor set), or from a
synthetic stand-in: the ground truth thickened or thinned behind its visible surface (the
typical error of a completion network: how far the unseen back extends), blurred, and
perturbed near the surface by smooth noise.

Run: ``python benchmarks/bench_surface.py [--meshes DIR] [--model MODEL.pt] [--out FILE.json]``
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

from visuotactile import metrics
from visuotactile.completion.base import Stopwatch
from visuotactile.completion.surface import extract_surface

DEFAULT_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"
#: variant label -> (extractor name, options)
VARIANTS = {
    "marching-cubes": ("marching-cubes", {}),
    "varley2017": ("varley2017", {}),
    "carved": ("carved", {}),
    "carved-no-erode": ("carved", {"erode": 0.0}),
    "carved-no-silhouette": ("carved", {"silhouette": False}),
    "carved-no-smooth": ("carved", {"smooth_iterations": 0}),
    "carved-x3": ("carved", {"upsample": 3}),
}


def synthetic_probabilities(truth: np.ndarray, rng, blur: float = 1.0, noise: float = 0.25,
                            thickness=(0.8, 1.25)) -> np.ndarray:
    """A stand-in for a completion network's output on one view.

    Parameters
    ----------
    truth : (40, 40, 40) bool
        Ground-truth occupancy on the view's grid.
    rng : numpy.random.Generator
    blur : float
        Gaussian blur in voxels (a network's output is smooth).
    noise : float
        Amplitude of the smooth noise added near the surface.
    thickness : (float, float)
        Range of the factor by which the object is stretched behind its first voxel along
        each camera column (the unseen depth a network gets wrong).

    Returns
    -------
    (40, 40, 40) float32 in [0, 1]
    """
    occ = truth.astype(np.float32)
    dim = truth.shape[2]
    front = np.where(truth.any(axis=2), np.argmax(truth, axis=2), dim).astype(np.float32)
    factor = rng.uniform(*thickness)
    X, Y, Z = np.meshgrid(*[np.arange(n, dtype=np.float32) for n in truth.shape], indexing="ij")
    zs = np.where(Z > front[..., None], front[..., None] + (Z - front[..., None]) / factor, Z)
    p = ndimage.map_coordinates(occ, [X, Y, zs], order=1, mode="constant")
    p = ndimage.gaussian_filter(p, blur)
    n = ndimage.gaussian_filter(rng.standard_normal(truth.shape).astype(np.float32), 2.0)
    p = p + noise * (n / n.std()) * 4.0 * p * (1.0 - p)
    return np.clip(p, 0.0, 1.0).astype(np.float32)


def views(mesh_dir: Path, n_meshes: int, n_views: int, seed: int):
    """Yield (name, view, mesh in camera frame, depth, touches, grid, truth) for a few meshes."""
    import trimesh

    from visuotactile.grid import VoxelGrid
    from visuotactile.sensing.camera import object_pose, render_depth, sample_views, view_orientations
    from visuotactile.sensing.touch import algorithm1
    from visuotactile.voxelize import solid_occupancy

    files = sorted(p for p in mesh_dir.iterdir() if p.suffix.lower() in (".stl", ".ply", ".obj"))
    rng = np.random.default_rng(seed)
    files = [files[i] for i in np.sort(rng.choice(len(files), min(n_meshes, len(files)), replace=False))]
    orientations = view_orientations()
    for f in files:
        base = trimesh.load(f, force="mesh")
        base.apply_translation(-base.bounds.mean(axis=0))
        for v in sample_views(n_views, seed=int(rng.integers(1 << 31))):
            mesh = base.copy()
            mesh.apply_transform(object_pose(orientations[v]))
            depth = render_depth(mesh)
            if len(depth) < 100:
                continue
            grid = VoxelGrid.from_points(depth)
            truth = solid_occupancy(mesh, grid)
            touches = algorithm1(truth, grid, seed=int(v))
            yield f.stem, int(v), mesh, depth, touches, grid, truth


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", type=Path, default=DEFAULT_MESHES)
    ap.add_argument("--n-meshes", type=int, default=6)
    ap.add_argument("--views", type=int, default=2, help="views per mesh")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default=None,
                    help="a trained MODEL.pt or shipped name; 'truth' meshes the true 40^3 "
                         "occupancy itself (what a perfect network would give: the ceiling of "
                         "the 40^3 representation and the extractor); default: synthetic outputs")
    ap.add_argument("--variants", default="marching-cubes,varley2017,carved",
                    help=f"comma-separated, of: {', '.join(VARIANTS)}")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = ap.parse_args(argv)
    if not args.meshes.is_dir():
        print(f"bench_surface: no mesh folder at {args.meshes}", file=sys.stderr)
        return 2
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        print(f"bench_surface: unknown variants {unknown}; known: {list(VARIANTS)}", file=sys.stderr)
        return 2
    net = None
    if args.model and args.model != "truth":
        from visuotactile.completion.cnn import network_input, resolve_model
        net = resolve_model(args.model, "cnn")
    rng = np.random.default_rng(args.seed)
    cases = []
    for name, view, mesh, depth, touches, grid, truth in views(args.meshes, args.n_meshes,
                                                                 args.views, args.seed):
        if args.model == "truth":
            prob = truth.astype(np.float32)
        elif net is None:
            prob = synthetic_probabilities(truth, rng)
        else:
            x = network_input(net, grid.voxelize(depth), grid.voxelize(touches),
                              grid.point_offsets(depth))
            prob = np.asarray(net.predict_proba(x))[0]
        row = {"mesh": name, "view": view,
               "jaccard_40": metrics.jaccard(prob >= 0.5, truth)}
        for label in variants:
            method, options = VARIANTS[label]
            extra = {} if method == "marching-cubes" else {"stopwatch": Stopwatch()}
            t0 = time.perf_counter()
            out = extract_surface(prob, grid, depth, touches, method=method, **options, **extra)
            dt = time.perf_counter() - t0
            if len(out.faces) == 0:
                # an empty mesh: no overlap, and as far from the object as the grid allows
                row[label] = {"jaccard_80": 0.0, "hausdorff_mm": float(np.ptp(grid.bounds, 0).max() * 1e3),
                              "time_ms": dt * 1e3}
                continue
            row[label] = {"jaccard_80": metrics.mesh_jaccard(out, mesh),
                          "hausdorff_mm": metrics.hausdorff(out, mesh).mean * 1e3,
                          "time_ms": dt * 1e3}
        cases.append(row)
        print(f"{name:>28s} view {view:3d}  " + "  ".join(
            f"{v}: J={row[v]['jaccard_80']:.3f} H={row[v]['hausdorff_mm']:.1f}" for v in variants),
            flush=True)
    summary = {}
    for label in variants:
        vals = [c[label] for c in cases]
        summary[label] = {k: statistics.median(v[k] for v in vals)
                          for k in ("jaccard_80", "hausdorff_mm", "time_ms")}
        summary[label]["jaccard_80_mean"] = statistics.fmean(v["jaccard_80"] for v in vals)
    print(f"\n{'extractor':24s} {'J80 median':>10s} {'J80 mean':>9s} {'H mean mm':>10s} {'ms':>8s}")
    for label, s in summary.items():
        print(f"{label:24s} {s['jaccard_80']:10.3f} {s['jaccard_80_mean']:9.3f} "
              f"{s['hausdorff_mm']:10.2f} {s['time_ms']:8.1f}")
    if args.out:
        # written to a temporary name and renamed, so an interrupted run leaves no half file
        config = dict(vars(args), meshes=str(args.meshes), out=str(args.out))
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps({"config": config, "summary": summary, "cases": cases}, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
