"""How much does sweeping each finger's closing save in the guarded touches?

A guarded touch closes every finger until it first touches: GraspIt!'s autoGrasp without
breakaway.  :func:`visuotactile.hand.motion.auto_grasp` takes it pass by pass, all fingers
together; :func:`visuotactile.hand.motion.guarded_close`, which the touches use, lays out
each finger's whole travel at once.  This approaches the object with the random guarded
moves of :func:`visuotactile.sensing.guarded_touch.random_moves` (from behind, 10 per
mesh, a camera 0.8 m away) and closes the fingers from the same pose both ways, in turn,
the order alternating from move to move.  It reports per mesh the median milliseconds of
one closing each way and the farthest any hand keypoint (the fingertips and joints) lies
from where the other way put it, which must stay within the bisection's tolerance (0.1 mm
along each finger).

Figures go to ``docs/results/benchmarks/guarded_touch.md`` with the machine's load.

Run: ``python benchmarks/bench_guarded_touch.py [--meshes DIR] [--every K] [--moves N]``
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
import trimesh

from visuotactile.dataset.build import mesh_specs
from visuotactile.hand.collision import ObjectCollider
from visuotactile.hand.kinematics import HandConfig
from visuotactile.hand.motion import approach_to_contact, auto_grasp, guarded_close
from visuotactile.sensing.guarded_touch import TOUCH_JOINT_STEP, random_moves

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "benchmarks" / "guarded_touch.md"


def _timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, 1000.0 * (time.perf_counter() - t)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--every", type=int, default=3, help="every K-th mesh of the folder (3)")
    p.add_argument("--moves", type=int, default=10, help="guarded moves per mesh (10)")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)

    rows, swept_all, looped_all = [], [], []
    for spec in mesh_specs(meshes=args.meshes)[::args.every]:
        mesh = trimesh.load(spec.ref, force="mesh")
        collider = ObjectCollider(mesh)
        camera = mesh.bounds.mean(axis=0) + np.array([0.0, 0.0, -0.8])
        swept, looped, worst = [], [], 0.0
        for k, move in enumerate(random_moves(collider, camera, args.moves,
                                              np.random.default_rng(1))):
            open_hand = HandConfig(spread=move.spread)
            pose, touched = approach_to_contact(collider, move.start, open_hand,
                                                max_distance=move.travel)
            if not touched:
                continue
            runs = [("swept", guarded_close, {}), ("looped", auto_grasp, {"breakaway": False})]
            out = {}
            for name, fn, kw in (runs if k % 2 == 0 else runs[::-1]):
                out[name] = _timed(fn, collider, pose, open_hand, step=TOUCH_JOINT_STEP, **kw)
            swept.append(out["swept"][1])
            looped.append(out["looped"][1])
            hand = collider.hand
            worst = max(worst, float(np.abs(hand.keypoints(out["swept"][0], pose)
                                            - hand.keypoints(out["looped"][0], pose)).max()))
        if not swept:
            continue
        rows.append((spec.name, len(swept), statistics.median(swept), statistics.median(looped),
                     1000.0 * worst))
        swept_all += swept
        looped_all += looped
        print(f"{spec.name}: {len(swept)} closings, swept {rows[-1][2]:.1f} ms, "
              f"autoGrasp {rows[-1][3]:.1f} ms, farthest keypoint {rows[-1][4]:.3f} mm")
    result = {"swept_ms_median": statistics.median(swept_all),
              "looped_ms_median": statistics.median(looped_all),
              "worst_mm": max(r[4] for r in rows), "closings": len(swept_all)}
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    lines = ["# bench_guarded_touch (the guarded touches' closing: swept against autoGrasp)", "",
             f"`python benchmarks/bench_guarded_touch.py --every {args.every} --moves "
             f"{args.moves}`; load average {load} (1, 5, 15 min) on {os.cpu_count()} cores.  "
             "Each closing runs both ways from the same approached pose, the order "
             "alternating.", "",
             "| mesh | closings | swept ms (median) | autoGrasp ms (median) | speed-up "
             "| farthest keypoint apart, mm |", "|---|---|---|---|---|---|"]
    lines += [f"| {n} | {c} | {a:.1f} | {b:.1f} | {b / a:.2f}x | {w:.3f} |"
              for n, c, a, b, w in rows]
    lines += ["", f"All {result['closings']} closings: {result['swept_ms_median']:.1f} ms "
              f"against {result['looped_ms_median']:.1f} ms (median), "
              f"{result['looped_ms_median'] / result['swept_ms_median']:.2f}x; keypoints at "
              f"most {result['worst_mm']:.3f} mm apart.", ""]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines))
    print(lines[-2])
    return result


if __name__ == "__main__":
    main()
