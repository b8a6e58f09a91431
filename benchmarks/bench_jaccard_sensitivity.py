"""How precise must a completion be to reach a given 40^3 Jaccard?

The paper's ground truth marks every voxel the object intersects (docs/architecture.md, section 2;
:func:`visuotactile.voxelize.solid_occupancy`), so a voxel that a face clips by a sliver is
full, and a completion that puts the surface a little too far in or out loses every such
voxel at once. This benchmark measures how fast: it takes views of the geometric-shapes
set ("hypotheses" variant, the objects of Section IV's experiment), builds their true
occupancy as the dataset builder does, then the occupancy of the *same* object misplaced by
a fraction of a voxel, and scores one against the other. The misplacements are rigid: a
shift along the optical axis, a shift in a random direction, and a turn about the object's
centroid by which its farthest vertex moves the given distance. A network's errors are not
rigid, but the figures say what a Jaccard means in voxels: a perfect shape placed 0.05
voxel off already scores about 0.99.

Run: ``python benchmarks/bench_jaccard_sensitivity.py [--objects 40] [--views 3]
[--json OUT.json]``
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import trimesh

from visuotactile.grid import VoxelGrid
from visuotactile.metrics import jaccard
from visuotactile.objects.shapes import geometric_shape, shape_views
from visuotactile.sensing.camera import Camera, object_pose, render_depth
from visuotactile.voxelize import solid_occupancy

#: misplacements, in voxels
DISTANCES = (0.02, 0.05, 0.1, 0.2)
KINDS = ("shift along the optical axis", "shift in a random direction",
         "turn about the centroid")


def _misplaced(vertices: np.ndarray, kind: str, distance: float, rng) -> np.ndarray:
    """The vertices moved rigidly so that no point moves more than ``distance`` (metres)."""
    if kind == KINDS[0]:
        return vertices + np.array([0.0, 0.0, distance])
    if kind == KINDS[1]:
        u = rng.normal(size=3)
        return vertices + distance * u / np.linalg.norm(u)
    centre = vertices.mean(0)
    radius = np.linalg.norm(vertices - centre, axis=1).max()
    axis = rng.normal(size=3)
    turn = trimesh.transformations.rotation_matrix(distance / radius, axis / np.linalg.norm(axis))
    return (vertices - centre) @ turn[:3, :3].T + centre


def jaccard_sensitivity(n_objects: int = 40, views: int = 3, seed: int = 0) -> dict:
    """Mean 40^3 Jaccard of each misplacement against the true occupancy.

    Parameters
    ----------
    n_objects : int
        Objects of the hypotheses set (the first of its seeded order).
    views : int
        Views per object, drawn as the dataset builder draws them (:func:`shape_views`).
    seed : int

    Returns
    -------
    dict
        ``jaccard``: kind -> distance in voxels (as a string) -> mean Jaccard; ``n_views``;
        ``mean_voxel_size_mm``; ``seconds``.
    """
    t0 = time.perf_counter()
    camera = Camera()
    rng = np.random.default_rng(seed)
    scores = {k: {d: [] for d in DISTANCES} for k in KINDS}
    sizes = []
    for index in range(n_objects):
        _, mesh = geometric_shape(index, seed=seed, variant="hypotheses")
        for rpy in shape_views(views, seed=rng):
            pose = object_pose(rpy, camera)
            pts = render_depth(mesh, camera, pose=pose)
            grid = VoxelGrid.from_points(pts)
            posed = mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
            truth = solid_occupancy(trimesh.Trimesh(posed, mesh.faces, process=False), grid)
            sizes.append(grid.voxel_size)
            for kind in KINDS:
                for d in DISTANCES:
                    moved = _misplaced(posed, kind, d * grid.voxel_size, rng)
                    occ = solid_occupancy(trimesh.Trimesh(moved, mesh.faces, process=False),
                                          grid)
                    scores[kind][d].append(jaccard(occ, truth))
    return {"jaccard": {k: {str(d): float(np.mean(v)) for d, v in per.items()}
                        for k, per in scores.items()},
            "n_views": len(sizes), "mean_voxel_size_mm": 1e3 * float(np.mean(sizes)),
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> dict:
    """Run the benchmark, print a table, and return its figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=40)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    res = jaccard_sensitivity(args.objects, args.views, args.seed)
    print(f"# {res['n_views']} views of the hypotheses shapes, voxels of "
          f"{res['mean_voxel_size_mm']:.2f} mm on average, {res['seconds']:.0f} s")
    print(f"{'misplacement (rigid)':<30} " + " ".join(f"{d:>6} vx" for d in DISTANCES))
    for kind, per in res["jaccard"].items():
        print(f"{kind:<30} " + " ".join(f"{per[str(d)]:>9.4f}" for d in DISTANCES))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)
    return res


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
