"""Time to choose the next guarded move (active touch) among 64 to 512 candidates.

Usage::

    python benchmarks/bench_active.py [--meshes ../shared/ycb] [--views 4] [--repeats 7]
                                      [--counts 64,128,256,512]
                                      [--out docs/results/benchmarks/active.md]

Completes live-protocol views (Kinect depth, no touch yet) of fixed YCB holdout meshes with
the shipped ``cnn``, then times, on each completion, :func:`candidate_moves` plus
:func:`score_moves` (what ``--touch-policy uncertainty`` spends per touch) for each count of
candidates, interleaved, ``--repeats`` times each.  The baseline measured in the same run is
one ``cnn`` completion of the same view (the loop completes once per touch).  Target: the
median choice among the default number of candidates
(:data:`visuotactile.sensing.active.N_CANDIDATES`, at least 64) <= 100 ms on the 2-core
machine.
"""
from __future__ import annotations

import argparse
import datetime
import os
import statistics
import time
from pathlib import Path

from page import Page

ROOT = Path(__file__).resolve().parents[1]
#: fixed holdout meshes: a can, a box, a fruit, a flat tool
MESHES = ("002_master_chef_can", "008_pudding_box", "016_pear", "030_fork")
TARGET_MS = 100.0
COUNTS = (64, 128, 256, 512)


def main(argv=None) -> dict:
    from visuotactile.completion import complete
    from visuotactile.objects.folder import load_mesh_folder
    from visuotactile.sensing.active import N_CANDIDATES, candidate_moves, score_moves
    from visuotactile.simulation import protocol_sensing, simulate_views

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--views", type=int, default=1, help="views per mesh")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--counts", default=",".join(map(str, COUNTS)),
                   help="comma-separated numbers of candidates (default 64,128,256,512)")
    p.add_argument("--out", default=None, help="also write the figures as Markdown here")
    args = p.parse_args(argv)
    counts = sorted({int(n) for n in args.counts.split(",")} | {N_CANDIDATES})

    objects = [(n, m) for n, m in load_mesh_folder(args.meshes, skip_invalid=True) if n in MESHES]
    if len(objects) != len(MESHES):
        raise SystemExit(f"{args.meshes} lacks some of {', '.join(MESHES)}")
    sensing = protocol_sensing("live", moves=0)
    completions = []
    for oi, (name, mesh) in enumerate(objects):
        for v in simulate_views(name, mesh, args.views, seed=[0, oi], sensing=sensing):
            completions.append((name, v, complete(v.observation.depth, None, method="cnn")))
    load_before = os.getloadavg()[1]
    choose = {n: [] for n in counts}
    base = []
    for r in range(args.repeats):
        for name, v, c in completions:
            t0 = time.perf_counter()
            complete(v.observation.depth, None, method="cnn")
            base.append(time.perf_counter() - t0)
            for n in counts:
                t0 = time.perf_counter()
                moves = candidate_moves(c, n, seed=r)
                score_moves(moves, c)
                choose[n].append(time.perf_counter() - t0)
    load = (load_before, os.getloadavg()[1])
    page = Page()
    say = page.say

    med = {n: 1000 * statistics.median(t) for n, t in choose.items()}
    say(f"choosing the next guarded move on {len(completions)} cnn completions "
        f"({', '.join(MESHES)}; live protocol, depth only), {args.repeats} interleaved repeats:")
    say()
    say("| candidates | median ms (candidates + scores) | max ms | per candidate ms |")
    say("| --- | --- | --- | --- |")
    for n in counts:
        say(f"| {n}{' (default)' if n == N_CANDIDATES else ''} | {med[n]:.1f} | {1000 * max(choose[n]):.1f} | {med[n] / n:.2f} |")
    say(f"| baseline: one cnn completion | {1000 * statistics.median(base):.1f} | "
        f"{1000 * max(base):.1f} | |")
    say()
    met = "met" if med[N_CANDIDATES] <= TARGET_MS else "missed"
    say(f"target: choose among the default {N_CANDIDATES} (>= 64) candidates in <= "
        f"{TARGET_MS:.0f} ms: {met} ({med[N_CANDIDATES]:.1f} ms; "
        + "; ".join(f"{n}: {med[n]:.1f} ms" for n in counts if n != N_CANDIDATES) + ")")
    say(f"(python benchmarks/bench_active.py, {datetime.date.today()}, load average "
        f"{load[0]:.1f} before and {load[1]:.1f} after (5 min))")
    if args.out:
        page.write(args.out, "Active touch: choosing the next guarded move",
                   f"python benchmarks/bench_active.py --out {args.out}")
    return {"median_ms": med, "baseline_ms": 1000 * statistics.median(base)}


if __name__ == "__main__":
    main()
