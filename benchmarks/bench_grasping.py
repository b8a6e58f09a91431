"""How long does one kinematic grasp take, and one physics lift trial?

For a few YCB meshes this plans grasps on a stand-in completion (the mesh's convex hull)
with the GraspIt!-style planner, executes each on the true mesh with the paper's protocol,
and lifts the best ones in MuJoCo.  With ``--setup tabletop`` (the default, the set-up of
``grasp evaluate``) each mesh stands on a table in a stable pose seen by a camera 0.8 m away
looking down 40 degrees: approaches that start below the table are skipped, the table stops
the hand in planning and execution, and the lift starts on the table under world gravity;
the planner tries its table pre-shapes (``--preshapes``, default the planner's
``TABLE_PRESHAPES``; ``0`` times the open hand alone as a baseline in the same run).
With ``--setup floating`` the mesh floats 1 m in front of a level camera (the paper's).

It reports medians: planning one candidate (approach, autoGrasp, quality), executing one
planned grasp (20 cm back-off, approach, close to the plan, close to contact), their sum
(the target is at most 0.2 s on 2 cores), planning a whole completion (every candidate),
one lift trial (the convex decomposition cached; the one-off CoACD time is reported
separately), and the time of one ``grasp evaluate`` case without the completion (plan a
completion, execute 5 grasps, lift 3).  Figures go to
``docs/results/benchmarks/grasping.md`` with the machine's load.

Run: ``python benchmarks/bench_grasping.py [--meshes DIR] [--setup tabletop|floating]
[--directions N] [--lifts K] [--preshapes A,B,...]``
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from visuotactile.hand.collision import ObjectCollider
from visuotactile.grasping.execution import execute_grasp
from visuotactile.grasping.planner import (DEFAULT_PRESHAPES, DEFAULT_ROLLS, DEFAULT_SPREADS,
                                           TABLE_PRESHAPES, candidate_hands,
                                           grasp_from_approach)
from visuotactile.grasping.quality import object_frame
from visuotactile.grasping.table import plane_from_camera_pose, table_slab
from visuotactile.grasping.table import table_feasible

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MESHES = ROOT.parent / "shared" / "ycb"
DEFAULT_NAMES = ("002_master_chef_can", "013_apple", "044_flat_screwdriver", "008_pudding_box")
OUT = ROOT / "docs" / "results" / "benchmarks" / "grasping.md"
N_EXECUTE, N_LIFTS = 5, 3


def _on_table(mesh, seed: int = 0):
    from visuotactile.tabletop import camera_looking_at, stable_pose

    T = stable_pose(mesh, np.random.default_rng(seed))
    world = mesh.copy().apply_transform(T)
    cam = camera_looking_at(world.bounds.mean(axis=0), 0.8, np.radians(40.0), 0.6)
    return world.apply_transform(np.linalg.inv(cam)), plane_from_camera_pose(cam)


def bench_mesh(mesh, n_directions: int, n_lifts: int, cache_dir, table=None,
               preshapes=None) -> dict:
    """Time planning, execution and lifting on one mesh (in the camera frame)."""
    completion = mesh.convex_hull
    plan_col = ObjectCollider(completion)
    truth = ObjectCollider(mesh)
    center, radius = object_frame(completion)
    plan_obst = truth_obst = None
    if table is not None:
        plan_obst = ObjectCollider([completion, table_slab(table, center)])
        truth_obst = ObjectCollider([mesh, table_slab(table, mesh.bounds.mean(axis=0))])
    hand = plan_col.hand
    plan_t, grasps, skipped = [], [], 0
    t_all = time.perf_counter()
    # the planner's candidates (on a table: its pre-shapes, table-referenced rolls and the
    # approach from straight above; a start under the table is skipped)
    if preshapes is None:
        preshapes = DEFAULT_PRESHAPES if table is None else TABLE_PRESHAPES
    t0 = time.perf_counter()
    for d, roll, spread, preshape, under in candidate_hands(
            center, radius, n_directions, DEFAULT_ROLLS, DEFAULT_SPREADS, preshapes, hand,
            table):
        if under:
            skipped += 1
            t0 = time.perf_counter()
            continue
        g = grasp_from_approach(plan_col, d, roll, spread, center, radius, plan_obst,
                                preshape=preshape)
        if g is not None and table is not None and not (
                len(g.contacts) > 0 and table_feasible(hand, g.pose, g.config, table,
                                                       preshape=g.approach_config)):
            g = None
        # the time of one candidate includes its clearance test
        plan_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        if g is not None:
            grasps.append(g)
    plan_all = time.perf_counter() - t_all
    grasps.sort(key=lambda g: g.energy)
    exec_t, executions = [], []
    c_true, r_true = object_frame(mesh)
    for g in grasps:
        t0 = time.perf_counter()
        executions.append(execute_grasp(g, truth, center=c_true, radius=r_true,
                                        obstacles=truth_obst))
        exec_t.append(time.perf_counter() - t0)
    row = {"candidates": len(plan_t), "skipped": skipped, "grasps": len(grasps),
           "plan_s": statistics.median(plan_t), "plan_all_s": plan_all,
           "execute_s": statistics.median(exec_t) if exec_t else float("nan"),
           "pose_error_mm": float(np.mean([e.pose_error_mm for e in executions]))
           if executions else float("nan")}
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
        ok.append(lift_test(pieces, e.pose, e.config, table=table,
                            preshape=e.planned.preshape).success)
        lift_t.append(time.perf_counter() - t0)
    row["lift_s"] = statistics.median(lift_t) if lift_t else float("nan")
    row["lift_success"] = float(np.mean(ok)) if ok else float("nan")
    row["case_s"] = (row["plan_all_s"] + N_EXECUTE * row["execute_s"]
                     + N_LIFTS * row["lift_s"])
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default=str(DEFAULT_MESHES))
    parser.add_argument("--names", default=",".join(DEFAULT_NAMES))
    parser.add_argument("--setup", choices=["tabletop", "floating"], default="tabletop")
    parser.add_argument("--directions", type=int, default=24,
                        help="approach directions (times 4 spreads and 2 rolls; default 24, "
                             "grasp evaluate's)")
    parser.add_argument("--lifts", type=int, default=N_LIFTS, help="lift trials per mesh")
    parser.add_argument("--preshapes", default=None,
                        help="proximal pre-shapes in radians, comma-separated (default: the "
                             "planner's for the set-up)")
    parser.add_argument("--cache", default=None,
                        help="CoACD cache folder (default: a fresh temporary one, so the "
                             "one-off decomposition time is measured)")
    parser.add_argument("--out", default=str(OUT), help="Markdown file of the figures")
    args = parser.parse_args(argv)
    folder = Path(args.meshes)
    if not folder.is_dir():
        print(f"no meshes at {folder}; pass --meshes DIR", file=sys.stderr)
        return 1
    cache = args.cache or tempfile.mkdtemp(prefix="coacd-")
    load = os.getloadavg()
    rows = {}
    for name in [n for n in args.names.split(",") if n]:
        mesh = trimesh.load(folder / f"{name}.stl", force="mesh")
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        table = None
        if args.setup == "tabletop":
            mesh, table = _on_table(mesh)
        else:
            mesh.apply_translation([0.0, 0.0, 1.0])
        preshapes = (None if args.preshapes is None
                     else tuple(float(v) for v in args.preshapes.split(",")))
        rows[name] = bench_mesh(mesh, args.directions, args.lifts, cache, table, preshapes)
        r = rows[name]
        print(f"{name}: {r['candidates']} candidates ({r['skipped']} skipped under the table), "
              f"{r['grasps']} grasps | plan {1000 * r['plan_s']:.1f} ms, "
              f"execute {1000 * r['execute_s']:.1f} ms, kinematic grasp "
              f"{1000 * r['grasp_s']:.1f} ms, whole completion {r['plan_all_s']:.2f} s"
              + (f" | CoACD {r['coacd_s']:.1f} s ({r['pieces']} pieces), lift "
                 f"{r['lift_s']:.2f} s, held {100 * r['lift_success']:.0f} %, case "
                 f"{r['case_s']:.2f} s" if "lift_s" in r else ""), flush=True)
    grasp = statistics.median(r["grasp_s"] for r in rows.values())
    print(f"median time per kinematic grasp (plan + execute): {1000 * grasp:.1f} ms "
          f"(target <= 200 ms)")
    lines = [f"# bench_grasping ({args.setup} set-up)", "",
             f"`python benchmarks/bench_grasping.py --setup {args.setup} --directions "
             f"{args.directions}"
             + ("" if args.preshapes is None else f" --preshapes {args.preshapes}")
             + "`; pre-shapes "
             + (args.preshapes or ", ".join(f"{v:g}" for v in (
                 TABLE_PRESHAPES if args.setup == "tabletop" else DEFAULT_PRESHAPES)))
             + f" rad; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
             f"(1, 5, 15 min) on {os.cpu_count()} cores; the convex hull stands in for the "
             "completion.", "",
             "| mesh | candidates planned | skipped (start under the table) | grasps | plan one "
             "candidate ms | execute one grasp ms | plan + execute ms | plan the completion s "
             "| lift s | case s (plan, 5 executions, 3 lifts) |", "|---" * 10 + "|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['candidates']} | {r['skipped']} | {r['grasps']} | "
                     f"{1000 * r['plan_s']:.1f} | {1000 * r['execute_s']:.1f} | "
                     f"{1000 * r['grasp_s']:.1f} | {r['plan_all_s']:.2f} | "
                     f"{r.get('lift_s', float('nan')):.2f} | {r.get('case_s', float('nan')):.2f} |")
    lines += ["", f"Median plan + execute per grasp: {1000 * grasp:.1f} ms (target <= 200 ms)."]
    cases = [r["case_s"] for r in rows.values() if np.isfinite(r.get("case_s", np.nan))]
    if cases:
        case = statistics.median(cases)
        print(f"median time per lift trial: "
              f"{statistics.median(r['lift_s'] for r in rows.values()):.2f} s; per case "
              f"without the completion {case:.2f} s; 12 objects x 3 views x 5 methods: "
              f"{180 * case / 60:.1f} min plus the completions")
        lines.append(f"Median case without the completion: {case:.2f} s, so 12 objects x 3 "
                     f"views x 5 methods take {180 * case / 60:.1f} min plus the completions' "
                     "time on one core.")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
