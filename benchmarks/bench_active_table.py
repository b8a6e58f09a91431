"""Active touch on a table: the 40^3 Jaccard after chosen and after random guarded moves.

Usage::

    python benchmarks/bench_active_table.py [--procedural 16 --views 2 | --meshes DIR --views 3]
                                            [--moves 3] [--out FILE.md]

Stands each object on a table as the table-top grasp benchmark does
(:func:`visuotactile.grasping.evaluate.tabletop_views`, live protocol, without the lift
test's MuJoCo settling step), completes it with the shipped ``cnn`` (its surface bounded by the
table), and compares, per view, the network's 40^3 Jaccard and the contacts made after
``--moves`` moves chosen by ``uncertainty`` or ``candidates``
(:func:`visuotactile.completion.active_touch.explore_view`, table-aware) against the view's
own random moves, ``--moves`` of them and twice as many, and depth alone: the baseline measured
in the same run.  Issue 22 asks that ``uncertainty`` after 3 moves reach ``random`` after 6.
The default (4 procedural objects, 1 view) is a quick check; the figures of
docs/results/completion/active_touch.md are ``--procedural 16 --views 2`` (the design set)
and ``--meshes HOLDOUT --views 3`` (the 12 holdout meshes).
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path


def main(argv=None) -> dict:
    import numpy as np

    from visuotactile.completion import complete
    from visuotactile.completion.active_touch import explore_view
    from visuotactile.completion.command import table_options
    from visuotactile.grasping.evaluate import tabletop_views
    from visuotactile.metrics import jaccard
    from visuotactile.objects.folder import load_mesh_folder
    from visuotactile.objects.procedural import procedural_objects
    from visuotactile.simulation import ObjectScene, grid_touches, protocol_sensing, with_moves

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=None, help="a folder of meshes (else procedural objects)")
    p.add_argument("--procedural", type=int, default=4, help="procedural objects (seed 99)")
    p.add_argument("--views", type=int, default=1, help="table-top views per object")
    p.add_argument("--moves", type=int, default=3)
    p.add_argument("--out", default=None, help="also write the table here (Markdown)")
    args = p.parse_args(argv)
    if args.meshes:
        objects = list(load_mesh_folder(args.meshes))          # (name, mesh) pairs
    else:
        objects = procedural_objects(args.procedural, seed=99)
    k = int(args.moves)
    sensing = protocol_sensing("live", moves=2 * k)
    rows = {name: [] for name in ("depth", f"random {k}", f"random {2 * k}",
                                  f"uncertainty {k}", f"candidates {k}")}
    contacts = {name: [] for name in rows}
    t0 = time.perf_counter()
    for oi, (name, mesh) in enumerate(objects):
        scene = ObjectScene(name, mesh)
        for view, _ in tabletop_views(name, mesh, args.views, seed=[0, oi], sensing=sensing,
                                      scene=scene):
            options = table_options("cnn", view.table)

            def score(c):
                return float(jaccard(c.probabilities > 0.5, view.truth))

            first = complete(view.observation.depth, None, method="cnn", **options)
            rows["depth"].append(score(first))
            contacts["depth"].append(0)
            for m in (k, 2 * k):
                touches = grid_touches(with_moves(view, m))
                c = complete(view.observation.depth, touches, method="cnn", **options)
                rows[f"random {m}"].append(score(c))
                contacts[f"random {m}"].append(0 if touches is None else len(touches))
            for policy in ("uncertainty", "candidates"):
                last = explore_view(view, scene, policy, k, method="cnn", method_options=options,
                                    seed=0, first=first)[-1]
                rows[f"{policy} {k}"].append(score(last.completion))
                contacts[f"{policy} {k}"].append(len(last.tactile))
    wall = time.perf_counter() - t0
    base = np.array(rows[f"random {2 * k}"])
    lines = [f"{len(base)} table-top live views of {len(objects)} objects, {wall:.0f} s",
             "", f"| moves | 40^3 Jaccard (mean) | minus random {2 * k} (views better / worse) "
             "| contacts (mean) |", "|---|---|---|---|"]
    for name, values in rows.items():
        a = np.array(values)
        lines.append(f"| {name} | {a.mean():.3f} | {np.mean(a - base):+.3f} "
                     f"({int((a > base).sum())} / {int((a < base).sum())}) | "
                     f"{statistics.mean(contacts[name]):.1f} |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return {name: float(np.mean(v)) for name, v in rows.items()}


if __name__ == "__main__":
    main()
