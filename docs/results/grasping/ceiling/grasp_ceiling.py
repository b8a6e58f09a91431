"""What a perfect choice among the planner's grasps could lift: the truth's ceiling.

For every view of the table-top benchmark (``grasp evaluate --setup tabletop``, the same
views, masses, tables and trial frictions), grasps are planned on the view's *true* mesh
with the default planner and ``lift`` ranking, the first ``--candidates`` are executed on
the truth, and every executed grasp is lifted at each of the view's trial frictions.  A
view's ceiling is how many of its trials some distinct candidate holds (a matching of
trials to grasps that held at their friction): what a ranking that knew the outcome in
advance would lift.  The diagonal (rank k at trial k's friction) is the benchmark's own
truth row, a check that the script replays it.

Every candidate is also lifted as the ``lift`` ranking checks it (its planned pose, the
shape's volume at :data:`~visuotactile.grasping.ranking.LIFT_CHECK_DENSITY`, at 0.3, 0.45 and
0.6) on other models of the object: the check's own convex split of the true mesh, finer
splits, and the lift test's pieces themselves (``--splits``).  ``--summarise`` re-ranks each
view's candidates by those verdicts and prints, per object, what each ranking would hold
beside the benchmark and the ceiling (docs/results/grasping/grasp_ceiling.md).

Run from the repository root (8 to 15 minutes on 2 cores per protocol and set)::

    python docs/results/grasping/ceiling/grasp_ceiling.py --meshes /tmp/tl_holdout \\
        --protocol clean --splits check,test_pieces --out holdout_clean.json
    python docs/results/grasping/ceiling/grasp_ceiling.py --summarise holdout_clean.json
"""
from __future__ import annotations

import argparse
import itertools
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from visuotactile.grasping.evaluate import (N_DIRECTIONS, _posed, tabletop_views,
                                            trial_friction)
from visuotactile.grasping.execution import execute_grasp
from visuotactile.grasping.failures import failure_class, grasp_geometry
from visuotactile.grasping.lift import convex_pieces, lift_test
from visuotactile.grasping.mass import mesh_volume, object_mass
from visuotactile.grasping.planner import plan_grasps
from visuotactile.grasping.quality import object_frame
from visuotactile.grasping.ranking import LIFT_CHECK_DENSITY, LIFT_CHECK_FRICTIONS
from visuotactile.grasping.table import hand_clearance, plane_from_camera_pose, table_slab
from visuotactile.hand.collision import ObjectCollider
from visuotactile.io import read_json
from visuotactile.objects.folder import load_mesh_folder
from visuotactile.completion import complete
from visuotactile.completion.command import NETWORK_METHODS, table_options
from visuotactile.simulation import ObjectScene, grid_touches, protocol_sensing


#: the convex splits the check is tried on: (faces the mesh is simplified to, CoACD options);
#: ``check`` is the ranking's own (:func:`visuotactile.grasping.ranking.lift_check_pieces`)
def _splits() -> dict:
    from visuotactile.grasping.ranking import LIFT_CHECK_FACES

    return {
        "check": (LIFT_CHECK_FACES, {}),
        "check_5000": (5000, {}),
        "check_unsimplified": (None, {}),
        "finer_2000": (LIFT_CHECK_FACES, dict(max_convex_hull=16, resolution=1000,
                                              preprocess_resolution=30)),
        "test_pieces": None,
        # a completion's surface at another level of the network's probabilities (the
        # confident core, the generous hull), split as the check splits: a grasp that holds
        # on more than one is robust to where the network is unsure (network methods only)
        "level_0.35": (LIFT_CHECK_FACES, {}),
        "level_0.65": (LIFT_CHECK_FACES, {}),
    }


#: the frictions every candidate is lifted at on each split: the ranking's two and the top
#: of the benchmark's range
CHECK_SWEEP = (0.3, 0.45, 0.6)


def split(mesh, spec) -> list:
    """The convex pieces of ``mesh`` for a split ``(faces, CoACD changes)`` of :func:`_splits`."""
    from visuotactile.grasping.lift import solid_pieces
    from visuotactile.grasping.ranking import (LIFT_CHECK_COACD, LIFT_CHECK_FACES,
                                               lift_check_pieces, lift_check_threshold)

    faces, changes = spec
    if faces == LIFT_CHECK_FACES and not changes:
        return lift_check_pieces(mesh)                   # the ranking's own split
    options = dict(LIFT_CHECK_COACD, threshold=lift_check_threshold(mesh), **changes)
    if faces is not None and len(mesh.faces) > faces:
        mesh = mesh.simplify_quadric_decimation(face_count=faces)
    return solid_pieces(convex_pieces(mesh, cache_dir=False, **options) or [mesh.convex_hull])


def _holds(pieces, grasp, mass, friction, table) -> bool:
    """The ranking's check of one grasp: its planned pose lifted on ``pieces``."""
    try:
        return bool(lift_test(pieces, grasp.pose, grasp.config, preshape=grasp.preshape,
                              slide=grasp.slide is not None, mass=mass,
                              friction=float(friction), table=table).success)
    except ValueError:                  # MuJoCo could not build it: no hold, as the ranking
        return False


def matched(held: np.ndarray) -> int:
    """The most trials (columns) distinct grasps (rows) can hold, each at its friction."""
    n_grasps, n_trials = held.shape
    for k in range(n_trials, 0, -1):
        for trials in itertools.combinations(range(n_trials), k):
            for rows in itertools.permutations(range(n_grasps), k):
                if all(held[r, t] for r, t in zip(rows, trials)):
                    return k
    return 0


def one_object(task: dict) -> list:
    oi, path, views, seed, protocol, n_candidates, n_trials, method = (
        task[k] for k in ("oi", "path", "views", "seed", "protocol", "candidates", "trials",
                          "method"))
    # the other levels of a completion's probabilities exist for the network methods only
    splits = {k: v for k, v in _splits().items() if k in task["splits"]
              and (method in NETWORK_METHODS or not k.startswith("level_"))}
    # loaded as grasp evaluate loads its folder (centred on the bounding box, metres)
    name, mesh = load_mesh_folder(path)[0]
    pieces = convex_pieces(mesh)
    mass, _ = object_mass(name, mesh)
    sensing = protocol_sensing(protocol)
    seen = tabletop_views(name, mesh, views, seed=[seed, oi], sensing=sensing,
                          scene=ObjectScene(name, mesh), pieces=pieces, mass=mass)
    rows = []
    for view, camera_pose in seen:
        t0 = time.perf_counter()
        truth = ObjectCollider(view.truth_mesh)
        table = plane_from_camera_pose(camera_pose)
        obstacles = ObjectCollider(
            [view.truth_mesh, table_slab(table, view.truth_mesh.bounds.mean(axis=0))])
        frictions = trial_friction([seed, oi], view.view, n_trials)
        posed = _posed(pieces, view.observation.object_to_camera)
        if method == "truth":
            shape = planned_on = view.truth_mesh
        else:
            # the completion the benchmark plans on: bounded by the table, with the view's
            # touches (none for the depth-only network)
            touches = None if method == "depth-cnn" else grid_touches(view)
            planned_on = complete(view.observation.depth, touches, method=method,
                                  **table_options(method, table))
            shape = planned_on.mesh
        grasps = [] if shape is None or not len(shape.faces) else plan_grasps(
            planned_on, n_directions=N_DIRECTIONS, table=table)[:n_candidates]
        center, radius = object_frame(truth.mesh)
        # the ranking's lift check (its frictions in turn, on the planned pose, the shape's
        # volume at the check's density) on other convex splits of the shape planned on:
        # the check's own and finer ones, and the lift test's pieces of the true object
        guessed = max(mesh_volume(shape)[0] * LIFT_CHECK_DENSITY, 1e-3) if grasps else 0.0
        model_checks, sweeps, split_s, n_pieces = {}, {}, {}, {}
        for key in (splits if grasps else ()):
            t1 = time.perf_counter()
            if key == "test_pieces":
                check = posed
            elif key.startswith("level_"):
                other = complete(view.observation.depth, touches, method=method,
                                 surface_options={**table_options(method, table).get(
                                     "surface_options", {}), "level": float(key[6:])})
                check = split(other.mesh, splits[key])
            else:
                check = split(shape, splits[key])
            split_s[key] = time.perf_counter() - t1
            n_pieces[key] = len(check)
            verdicts, sweep = [], []
            for g in grasps:
                held_at = [_holds(check, g, guessed, f, table) for f in CHECK_SWEEP]
                sweep.append(held_at)
                # the ranking's verdict: the first of its frictions the grasp held at
                verdicts.append(next((f for f, h in zip(CHECK_SWEEP, held_at)
                                      if h and f in LIFT_CHECK_FRICTIONS), None))
            sweeps[key] = sweep
            model_checks[key] = verdicts
        held = np.zeros((len(grasps), n_trials), dtype=bool)
        why = [[None] * n_trials for _ in grasps]
        for r, g in enumerate(grasps):
            e = execute_grasp(g, truth, center=center, radius=radius, obstacles=obstacles)
            geometry = dict(grasp_geometry(e, truth.mesh, truth.hand),
                            slide=e.planned.slide is not None,
                            table_clearance_mm=1000.0 * hand_clearance(
                                truth.hand, e.pose, e.config, table),
                            planned_table_clearance_mm=1000.0 * hand_clearance(
                                truth.hand, e.planned.pose, e.planned.config, table))
            for t, f in enumerate(frictions):
                res = lift_test(posed, e.pose, e.config, preshape=e.planned.preshape,
                                slide=e.planned.slide is not None, mass=mass,
                                friction=float(f), table=table)
                held[r, t] = res.success
                trial = dict(success=res.success, in_contact=res.in_contact,
                             touching=res.touching, tilt_deg=float(np.degrees(res.tilt)),
                             shift_mm=1000.0 * res.shift, rise_mm=1000.0 * res.rise,
                             slip_mm=1000.0 * res.slip, **geometry)
                why[r][t] = failure_class(trial)
        rows.append({
            "mesh": name, "view": view.view, "method": method, "frictions": [float(f) for f in frictions],
            "n_candidates": len(grasps), "held": held.astype(int).tolist(),
            "failures": why,
            "lift_check": [None if g.lift_check is None or not np.isfinite(g.lift_check)
                           else float(g.lift_check) for g in grasps],
            "model_checks": model_checks, "check_sweep": sweeps, "split_s": split_s, "n_pieces": n_pieces,
            "benchmark": int(sum(held[k, k] for k in range(min(n_trials, len(grasps))))),
            "ceiling": matched(held) if len(grasps) else 0,
            "time_s": time.perf_counter() - t0})
        print(f"{name} view {view.view}: benchmark {rows[-1]['benchmark']}, ceiling "
              f"{rows[-1]['ceiling']} of {n_trials} ({len(grasps)} candidates, "
              f"{rows[-1]['time_s']:.0f} s)", flush=True)
    return rows


def reranked(view: dict, key) -> int:
    """The trials a view's candidates would hold ranked by ``key(i)`` (smaller first; ties
    keep the ranking's order), each rank lifted at its trial's friction."""
    held = view["held"]
    order = sorted(range(len(held)), key=key)
    return int(sum(held[order[t]][t] for t in range(min(len(view["frictions"]), len(held)))))


def policies(view: dict) -> dict:
    """The candidates re-ranked by the check on each split, per way of reading its lifts."""
    out = {}
    for name, verdicts in view["model_checks"].items():
        out[f"{name}: first of {LIFT_CHECK_FRICTIONS}"] = reranked(
            view, lambda i: (0, verdicts[i]) if verdicts[i] is not None else (1, 0.0))
        sweep = view.get("check_sweep", {}).get(name)
        if sweep is not None:
            out[f"{name}: held at all of {CHECK_SWEEP}"] = reranked(
                view, lambda i: (not all(sweep[i]),
                                 (0, verdicts[i]) if verdicts[i] is not None else (1, 0.0)))
            out[f"{name}: most of {CHECK_SWEEP}"] = reranked(view, lambda i: -sum(sweep[i]))
    checks = view["model_checks"]
    if "check" in checks:
        # held on the completion's own surface and on another level's: held on both first,
        # then on the completion's alone, in the ranking's order
        for name in [k for k in checks if k.startswith("level_")]:
            both = [a is not None and b is not None for a, b in zip(checks["check"], checks[name])]
            own = checks["check"]
            out[f"check and {name}"] = reranked(
                view, lambda i: (not both[i], (0, own[i]) if own[i] is not None else (1, 0.0)))
    return out


def summarise(path) -> None:
    """Print per object and in all what the benchmark, its ceiling and the re-rankings hold."""
    result = read_json(path)   # plain or .json.gz
    rows, total = {}, {}
    for v in result["views"]:
        figures = {"benchmark": v["benchmark"], "ceiling": v["ceiling"], **policies(v)}
        for k, x in figures.items():
            rows.setdefault(v["mesh"], {}).setdefault(k, 0)
            rows[v["mesh"]][k] += x
            total[k] = total.get(k, 0) + x
    n = len(result["views"][0]["frictions"]) * len(result["views"])
    names = list(total)
    print("| object | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for mesh, r in rows.items():
        print(f"| {mesh} | " + " | ".join(str(r[k]) for k in names) + " |")
    print("| all (of %d) | " % n + " | ".join(str(total[k]) for k in names) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes")
    ap.add_argument("--summarise", metavar="JSON",
                    help="print the tables of a finished run instead of running")
    ap.add_argument("--protocol", default="clean")
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--candidates", type=int, default=16)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--method", default="truth",
                    help="plan on the true mesh (truth) or on this completion method's")
    ap.add_argument("--splits", default=",".join(_splits()),
                    help="the convex splits the check is tried on (comma-separated)")
    ap.add_argument("--out")
    args = ap.parse_args()
    if args.summarise:
        summarise(args.summarise)
        return
    if not args.meshes or not args.out:
        ap.error("--meshes and --out are needed to run")
    paths = sorted(Path(args.meshes).glob("*.stl"))
    tasks = [dict(oi=oi, path=str(p), views=args.views, seed=args.seed,
                  protocol=args.protocol, candidates=args.candidates, trials=args.trials,
                  splits=args.splits.split(","), method=args.method)
             for oi, p in enumerate(paths)]
    t0 = time.perf_counter()
    with Pool(args.workers) as pool:
        rows = [r for rs in pool.imap(one_object, tasks) for r in rs]
    n = args.trials * len(rows)
    summary = {"views": len(rows), "trials": n,
               "benchmark": sum(r["benchmark"] for r in rows),
               "ceiling": sum(r["ceiling"] for r in rows),
               "wall_s": time.perf_counter() - t0}
    Path(args.out).write_text(json.dumps({"config": vars(args), "summary": summary,
                                          "views": rows}, indent=1))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
