"""How much do the guarded motions gain from passing over the steps that cannot touch?

:func:`visuotactile.hand.motion.approach_to_contact` and
:func:`~visuotactile.hand.motion.auto_grasp` take GraspIt!'s fixed steps (10 mm, 0.01 rad)
but query fcl only where a lower bound on the links' clearance
(:meth:`~visuotactile.hand.collision.ObjectCollider.clearance`) does not rule a collision
out.  This plans every one of the planner's candidate hands on a few YCB meshes standing on
a table (camera 0.8 m away, looking down 40 degrees; the true mesh stands in for the
completion), each twice in turn: with the bound, and with a collider whose bound is 0, which
checks every step as GraspIt! does (the baseline, measured in the same run).  It reports
the median time of one candidate (approach, autoGrasp, contacts, quality) both ways, the
narrow-phase queries made, and how many candidates came out bit for bit the same grasp
(palm pose, joints, contacts) both ways, which must be all of them.

Figures go to ``docs/results/benchmarks/motion.md`` with the machine's load.

Run: ``python benchmarks/bench_motion.py [--meshes DIR] [--names A,B] [--directions N]``
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

from visuotactile.grasping.planner import (DEFAULT_ROLLS, DEFAULT_SPREADS, TABLE_PRESHAPES,
                                           candidate_hands, grasp_from_approach)
from visuotactile.grasping.quality import object_frame
from visuotactile.grasping.table import table_slab
from visuotactile.hand.collision import ObjectCollider

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_grasping import DEFAULT_MESHES, _on_table  # noqa: E402 - this folder's scene

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_NAMES = ("002_master_chef_can", "016_pear", "065-b_cups", "043_phillips_screwdriver")
OUT = ROOT / "docs" / "results" / "benchmarks" / "motion.md"


class EveryStep(ObjectCollider):
    """A collider whose clearance bound rules nothing out: every step is queried."""

    def clearance(self, links, poses):
        return np.zeros(len(np.atleast_1d(links)))


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return (np.array_equal(a.pose, b.pose) and a.config.spread == b.config.spread
            and np.array_equal(a.config.proximal, b.config.proximal)
            and np.array_equal(a.config.distal, b.config.distal)
            and np.array_equal(a.contacts.points, b.contacts.points)
            and np.array_equal(a.contacts.links, b.contacts.links))


def bench_mesh(mesh, plane, n_directions: int) -> dict:
    center, radius = object_frame(mesh)
    slab = table_slab(plane, center)
    sides = {"bound": (ObjectCollider(mesh), ObjectCollider([mesh, slab])),
             "every step": (EveryStep(mesh), EveryStep([mesh, slab]))}
    times = {k: [] for k in sides}
    same = total = 0
    for direction, roll, spread, preshape, skipped in candidate_hands(
            center, radius, n_directions, DEFAULT_ROLLS, DEFAULT_SPREADS, TABLE_PRESHAPES,
            sides["bound"][0].hand, plane):
        if skipped:
            continue
        out = {}
        for k, (collider, obstacles) in sides.items():
            t0 = time.perf_counter()
            out[k] = grasp_from_approach(collider, direction, roll, spread, center, radius,
                                         obstacles=obstacles, preshape=preshape)
            times[k].append(time.perf_counter() - t0)
        same += _same(out["bound"], out["every step"])
        total += 1
    queries = {k: sum(c.n_queries for c in cs) for k, cs in sides.items()}
    return {"candidates": total, "same": same,
            "bound_ms": 1000 * statistics.median(times["bound"]),
            "every_ms": 1000 * statistics.median(times["every step"]),
            "bound_total_s": sum(times["bound"]), "every_total_s": sum(times["every step"]),
            "bound_queries": queries["bound"], "every_queries": queries["every step"]}


def _mesh_files(folder: Path, names: str):
    """``(name, path)`` of each comma-separated name, path None where the file is missing."""
    for name in [n for n in names.split(",") if n]:
        path = folder / f"{name}.stl"
        yield name, path if path.is_file() else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default=str(DEFAULT_MESHES))
    parser.add_argument("--names", default=",".join(DEFAULT_NAMES))
    parser.add_argument("--directions", type=int, default=24,
                        help="approach directions (default 24, grasp evaluate's)")
    parser.add_argument("--out", default=str(OUT), help="Markdown file of the figures")
    args = parser.parse_args(argv)
    load = os.getloadavg()
    rows = {}
    for name, path in _mesh_files(Path(args.meshes), args.names):
        if path is None:
            print(f"no mesh {name} in {args.meshes}; pass --meshes DIR", file=sys.stderr)
            return 1
        mesh = trimesh.load(path, force="mesh")
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        # as bench_grasping stands it: a stable pose, a camera 0.8 m away looking down 40 deg
        world, plane = _on_table(mesh)
        rows[name] = r = bench_mesh(world, plane, args.directions)
        print(f"{name}: {r['candidates']} candidates, {r['same']} the same grasp both ways | "
              f"one candidate {r['bound_ms']:.1f} ms with the bound, {r['every_ms']:.1f} ms "
              f"checking every step ({r['every_ms'] / r['bound_ms']:.2f}x) | fcl queries "
              f"{r['bound_queries']} against {r['every_queries']}", flush=True)
    bound = statistics.median(r["bound_ms"] for r in rows.values())
    every = statistics.median(r["every_ms"] for r in rows.values())
    same = sum(r["same"] for r in rows.values())
    total = sum(r["candidates"] for r in rows.values())
    print(f"median per candidate: {bound:.1f} ms with the bound, {every:.1f} ms checking every "
          f"step; {same} of {total} candidates the same grasp")
    lines = ["# bench_motion (guarded motions: steps passed over by the clearance bound)", "",
             f"`python benchmarks/bench_motion.py --directions {args.directions}`; load "
             f"average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min) on "
             f"{os.cpu_count()} cores.  Each candidate hand of the table-top planner "
             "(approach, autoGrasp, contacts, quality on the true mesh and its table) is "
             "planned with the bound and then checking every step, in turn.", "",
             "| mesh | candidates | the same grasp both ways | one candidate ms, bound | "
             "one candidate ms, every step | speed-up | all candidates s, bound | "
             "all candidates s, every step | fcl queries, bound | fcl queries, every step |",
             "|---" * 10 + "|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['candidates']} | {r['same']} | {r['bound_ms']:.1f} | "
                     f"{r['every_ms']:.1f} | {r['every_ms'] / r['bound_ms']:.2f}x | "
                     f"{r['bound_total_s']:.2f} | {r['every_total_s']:.2f} | "
                     f"{r['bound_queries']} | {r['every_queries']} |")
    lines += ["", f"Median over the meshes: {bound:.1f} ms against {every:.1f} ms per candidate; "
              f"{same} of {total} candidates the same grasp bit for bit.", ""]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}")
    return 0 if same == total else 1


if __name__ == "__main__":
    sys.exit(main())
