"""How faithful and how fast is the ``lift`` ranking's check, per setting of its convex split?

The ``lift`` lever of :mod:`visuotactile.grasping.ranking` lifts the best candidates on the
shape planned on, split into convex pieces by CoACD at coarse settings so that the check
costs about a second, not the tens of seconds of the benchmark's split of the true object.
This measures what the coarse split costs in fidelity.  Each YCB mesh stands on a table in
a stable pose, as in ``grasp evaluate`` (:func:`visuotactile.grasping.evaluate.tabletop_views`);
grasps are planned on its true mesh (energy ranking, the ``--grasps`` best), and each is
lifted at friction 0.3 and 0.45 on the benchmark's fine pieces of the true object (the
reference: the verdict the check tries to predict) and on the check's pieces at each
setting, all at the check's mass (volume x 500 kg/m^3), so that only the pieces differ:

- ``fixed 0.2``: CoACD's concavity threshold 0.2 for every object (the check before
  2026-12-22);
- ``scaled``: :func:`visuotactile.grasping.ranking.lift_check_threshold` (2 cm over the
  object's largest extent, within 0.05 to 0.2), the check's setting now;
- ``fixed 0.1``: threshold 0.1 and up to 16 pieces for every object (finer, slower).

It reports the agreement of the verdicts with the reference, the rate of "false holds" (the
check holds, the reference does not: grasps the ranking would wrongly put first) and the
time of the split per view (median and mean).  The default meshes are training meshes, not
the 12 holdout meshes the benchmark scores on.

Run: ``python benchmarks/bench_lift_check.py [--meshes DIR] [--names A,B] [--views N]``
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

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MESHES = ROOT.parent / "shared" / "ycb"
DEFAULT_NAMES = ("044_flat_screwdriver", "073-b_lego_duplo", "065-d_cups", "072-b_toy_airplane",
                 "037_scissors", "005_tomato_soup_can", "042_adjustable_wrench")
OUT = ROOT / "docs" / "results" / "benchmarks" / "bench_lift_check.md"
FRICTIONS = (0.3, 0.45)


def settings() -> dict:
    """The splits compared: name -> CoACD options of the check (None: its own, scaled)."""
    from visuotactile.grasping.ranking import LIFT_CHECK_COACD

    return {
        "fixed 0.2": dict(LIFT_CHECK_COACD, threshold=0.2),
        "scaled": None,
        "fixed 0.1": dict(LIFT_CHECK_COACD, threshold=0.1, max_convex_hull=16),
    }


def bench_view(view, camera_pose, pieces, n_grasps: int) -> dict:
    """Verdicts of the reference and of each setting on one view's best grasps."""
    from visuotactile.grasping.evaluate import _posed
    from visuotactile.grasping.lift import lift_test
    from visuotactile.grasping.mass import DENSITY, mesh_volume
    from visuotactile.grasping.planner import plan_grasps
    from visuotactile.grasping.ranking import lift_check_pieces
    from visuotactile.grasping.table import plane_from_camera_pose

    table = plane_from_camera_pose(camera_pose)
    truth = view.truth_mesh
    mass = max(mesh_volume(truth)[0] * DENSITY, 1e-3)
    grasps = plan_grasps(truth, n_directions=24, table=table, ranking="energy")[:n_grasps]

    def verdicts(p):
        return [lift_test(p, g.pose, g.config, preshape=g.preshape, mass=mass, table=table,
                          friction=f).success for f in FRICTIONS for g in grasps]

    row = {"reference": verdicts(_posed(pieces, view.observation.object_to_camera)),
           "settings": {}}
    for name, options in settings().items():
        t0 = time.perf_counter()
        p = lift_check_pieces(truth, options)
        elapsed = time.perf_counter() - t0
        row["settings"][name] = {"time_s": elapsed, "pieces": len(p), "verdicts": verdicts(p)}
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default=str(DEFAULT_MESHES))
    parser.add_argument("--names", default=",".join(DEFAULT_NAMES))
    parser.add_argument("--views", type=int, default=2, help="table-top views per mesh")
    parser.add_argument("--grasps", type=int, default=8, help="best grasps lifted per view")
    parser.add_argument("--seed", type=int, default=9)
    parser.add_argument("--out", default=str(OUT))
    args = parser.parse_args(argv)
    folder = Path(args.meshes)
    if not folder.is_dir():
        print(f"no meshes at {folder}; pass --meshes DIR", file=sys.stderr)
        return 1
    from visuotactile.grasping.evaluate import tabletop_views
    from visuotactile.grasping.lift import convex_pieces
    from visuotactile.grasping.mass import object_mass
    from visuotactile.io import write_text_atomic

    load = os.getloadavg()
    per = {name: {"agree": [], "false": [], "time": [], "pieces": []} for name in settings()}
    n_views = 0
    for i, name in enumerate(n for n in args.names.split(",") if n):
        mesh = trimesh.load(folder / f"{name}.stl", force="mesh")
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        pieces = convex_pieces(mesh)
        mass, _ = object_mass(name, mesh)
        for view, camera_pose in tabletop_views(name, mesh, args.views, seed=[args.seed, i],
                                                pieces=pieces, mass=mass):
            row = bench_view(view, camera_pose, pieces, args.grasps)
            ref = np.array(row["reference"])
            n_views += 1
            for k, s in row["settings"].items():
                v = np.array(s["verdicts"])
                per[k]["agree"] += list(v == ref)
                per[k]["false"] += list(v & ~ref)
                per[k]["time"].append(s["time_s"])
                per[k]["pieces"].append(s["pieces"])
            print(f"{name} view {view.view}: " + ", ".join(
                f"{k} {s['pieces']} pieces {s['time_s']:.2f} s "
                f"{np.mean(np.array(s['verdicts']) == ref):.2f} agree"
                for k, s in row["settings"].items()), flush=True)
    n_lifts = len(per["scaled"]["agree"])
    lines = ["# The lift ranking's check: fidelity and time per convex split "
             "(benchmarks/bench_lift_check.py)", "",
             f"Command: `python benchmarks/bench_lift_check.py --views {args.views} --grasps "
             f"{args.grasps} --seed {args.seed}` on {', '.join(args.names.split(','))} "
             f"(training meshes); {n_views} table-top views, {n_lifts} lifts per setting "
             f"(the best grasps planned on the true mesh, at friction "
             f"{' and '.join(str(f) for f in FRICTIONS)}); load average at the start "
             f"{load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} (2 cores).  The reference is the "
             "same lift on the benchmark's fine split of the true object.", "",
             "| split | agrees with the reference | false holds | pieces per view (median) | "
             "split s per view (median) | split s per view (mean) |",
             "|---|---|---|---|---|---|"]
    for k, r in per.items():
        if not r["agree"]:
            continue
        lines.append(f"| {k} | {np.mean(r['agree']):.3f} | {np.mean(r['false']):.3f} | "
                     f"{statistics.median(r['pieces']):.0f} | "
                     f"{statistics.median(r['time']):.2f} | {np.mean(r['time']):.2f} |")
        print(f"{k}: agree {np.mean(r['agree']):.3f}, false holds {np.mean(r['false']):.3f}, "
              f"split {statistics.median(r['time']):.2f} s median, {np.mean(r['time']):.2f} s "
              "mean", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
