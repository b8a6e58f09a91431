"""How long does one kinematic grasp take, and one physics lift trial?

For a few YCB meshes placed 1 m in front of the camera this plans grasps on a stand-in
completion (the mesh's convex hull) with the GraspIt!-style planner, executes each on the
true mesh with the paper's protocol, and lifts the best ones in MuJoCo.  It reports medians
per grasp: planning one candidate (approach, autoGrasp, quality), executing one planned grasp
(20 cm back-off, approach, close to the plan, close to contact), their sum (the target is at
most 0.2 s on 2 cores), and one lift trial (with the convex decomposition cached; the
one-off CoACD time is reported separately).

Run: ``python benchmarks/bench_grasping.py [--meshes DIR] [--directions N] [--lifts K]``
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from visuotactile.hand.collision import ObjectCollider
from visuotactile.grasping.execution import execute_grasp
from visuotactile.grasping.planner import (DEFAULT_ROLLS, DEFAULT_SPREADS, fibonacci_sphere,
                                           grasp_from_approach)
from visuotactile.grasping.quality import object_frame

DEFAULT_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"
DEFAULT_NAMES = ("002_master_chef_can", "013_apple", "044_flat_screwdriver")


def bench_mesh(mesh, n_directions: int, n_lifts: int, cache_dir) -> dict:
    """Time planning, execution and lifting on one mesh (in the camera frame)."""
    completion = mesh.convex_hull
    plan_col = ObjectCollider(completion)
    truth = ObjectCollider(mesh)
    center, radius = object_frame(completion)
    plan_t, grasps = [], []
    for d in fibonacci_sphere(n_directions):
        for roll in DEFAULT_ROLLS:
            for spread in DEFAULT_SPREADS:
                t0 = time.perf_counter()
                g = grasp_from_approach(plan_col, d, roll, spread, center, radius)
                plan_t.append(time.perf_counter() - t0)
                if g is not None:
                    grasps.append(g)
    grasps.sort(key=lambda g: g.energy)
    exec_t, executions = [], []
    c_true, r_true = object_frame(mesh)
    for g in grasps:
        t0 = time.perf_counter()
        executions.append(execute_grasp(g, truth, center=c_true, radius=r_true))
        exec_t.append(time.perf_counter() - t0)
    row = {"candidates": len(plan_t), "plan_s": statistics.median(plan_t),
           "execute_s": statistics.median(exec_t),
           "pose_error_mm": float(np.mean([e.pose_error_mm for e in executions])),
           "joint_error_deg": float(np.mean([e.joint_error_deg for e in executions]))}
    row["grasp_s"] = row["plan_s"] + row["execute_s"]
    try:
        from visuotactile.grasping.lift import convex_pieces, lift_test
    except ImportError:              # pragma: no cover - physics extra not installed
        return row
    t0 = time.perf_counter()
    pieces = convex_pieces(mesh, cache_dir=cache_dir)
    row["coacd_s"] = time.perf_counter() - t0
    row["pieces"] = len(pieces)
    lift_t, ok = [], []
    for e in executions[:n_lifts]:
        t0 = time.perf_counter()
        ok.append(lift_test(pieces, e.pose, e.config).success)
        lift_t.append(time.perf_counter() - t0)
    row["lift_s"] = statistics.median(lift_t)
    row["lift_success"] = float(np.mean(ok))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default=str(DEFAULT_MESHES))
    parser.add_argument("--names", default=",".join(DEFAULT_NAMES))
    parser.add_argument("--directions", type=int, default=8,
                        help="approach directions (times 4 spreads and 2 rolls)")
    parser.add_argument("--lifts", type=int, default=5, help="lift trials per mesh")
    parser.add_argument("--cache", default=None,
                        help="CoACD cache folder (default: a fresh temporary one, so the "
                             "one-off decomposition time is measured)")
    args = parser.parse_args(argv)
    folder = Path(args.meshes)
    if not folder.is_dir():
        print(f"no meshes at {folder}; pass --meshes DIR", file=sys.stderr)
        return 1
    cache = args.cache or tempfile.mkdtemp(prefix="coacd-")
    rows = {}
    for name in [n for n in args.names.split(",") if n]:
        mesh = trimesh.load(folder / f"{name}.stl", force="mesh")
        mesh.apply_translation(np.array([0.0, 0.0, 1.0]) - mesh.bounds.mean(axis=0))
        rows[name] = bench_mesh(mesh, args.directions, args.lifts, cache)
        r = rows[name]
        print(f"{name}: {r['candidates']} candidates | plan {1000 * r['plan_s']:.1f} ms, "
              f"execute {1000 * r['execute_s']:.1f} ms, "
              f"kinematic grasp {1000 * r['grasp_s']:.1f} ms"
              f" | hull-vs-truth error {r['pose_error_mm']:.1f} mm, {r['joint_error_deg']:.2f} deg"
              + (f" | CoACD {r['coacd_s']:.1f} s ({r['pieces']} pieces), lift {r['lift_s']:.2f} s, "
                 f"success {100 * r['lift_success']:.0f} %" if "lift_s" in r else ""), flush=True)
    grasp = statistics.median(r["grasp_s"] for r in rows.values())
    print(f"median time per kinematic grasp (plan + execute): {1000 * grasp:.1f} ms "
          f"(target <= 200 ms)")
    lifts = [r["lift_s"] for r in rows.values() if "lift_s" in r]
    if lifts:
        print(f"median time per lift trial: {statistics.median(lifts):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
