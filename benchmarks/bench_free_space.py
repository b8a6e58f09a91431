"""What carving the hand's swept free space costs a ``cnn`` completion.

Usage::

    python benchmarks/bench_free_space.py [--meshes ../shared/ycb] [--views 2] [--repeats 5]
                                          [--out docs/results/benchmarks/free_space.md]

Simulates live-protocol views (Kinect depth, 6 guarded moves of the hand) of fixed YCB
holdout meshes, then times, interleaved, the ``cnn`` completion of each view with its
contacts alone (the baseline, measured in the same run) and with the contacts and the six
moves' sweeps (``complete(..., sweeps=...)``, :mod:`visuotactile.sensing.free_space`).
Prints the medians and the cost per view.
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


def main(argv=None) -> dict:
    from visuotactile.completion import complete
    from visuotactile.objects.folder import load_mesh_folder
    from visuotactile.simulation import grid_touches, protocol_sensing, simulate_views

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--views", type=int, default=2, help="views per mesh")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default=None, help="also write the figures as Markdown here")
    args = p.parse_args(argv)

    objects = [(n, m) for n, m in load_mesh_folder(args.meshes, skip_invalid=True) if n in MESHES]
    if len(objects) != len(MESHES):
        raise SystemExit(f"{args.meshes} lacks some of {', '.join(MESHES)}")
    sensing = protocol_sensing("live", moves=6)
    views = []
    for oi, (name, mesh) in enumerate(objects):
        for v in simulate_views(name, mesh, args.views, seed=[0, oi], sensing=sensing):
            views.append((v.observation.depth, grid_touches(v), v.observation.free_space()))
    for depth, touches, sweeps in views:    # warm up: the network, the caches
        complete(depth, touches, method="cnn", sweeps=sweeps)
    load_before = os.getloadavg()[1]
    plain, carved = [], []
    for _ in range(args.repeats):
        for depth, touches, sweeps in views:
            t0 = time.perf_counter()
            complete(depth, touches, method="cnn")
            plain.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            complete(depth, touches, method="cnn", sweeps=sweeps)
            carved.append(time.perf_counter() - t0)
    load = (load_before, os.getloadavg()[1])
    page = Page()
    say = page.say

    med_plain, med_carved = (1000 * statistics.median(t) for t in (plain, carved))
    extra = [1000 * (b - a) for a, b in zip(plain, carved)]
    say(f"cnn completions of {len(views)} live views ({', '.join(MESHES)}; 6 guarded moves "
        f"each), {args.repeats} interleaved repeats:")
    say()
    say("| completion | median ms | max ms |")
    say("| --- | --- | --- |")
    say(f"| baseline: the contacts alone | {med_plain:.1f} | {1000 * max(plain):.1f} |")
    say(f"| the contacts and the six sweeps | {med_carved:.1f} | {1000 * max(carved):.1f} |")
    say()
    say(f"the sweeps cost {statistics.median(extra):.1f} ms per view (median of the paired "
        f"differences)")
    say(f"(python benchmarks/bench_free_space.py, {datetime.date.today()}, load average "
        f"{load[0]:.1f} before and {load[1]:.1f} after (5 min))")
    if args.out:
        page.write(args.out, "Carving the hand's free space: its cost",
                   f"python benchmarks/bench_free_space.py --out {args.out}")
    return {"plain_ms": med_plain, "carved_ms": med_carved,
            "extra_ms": statistics.median(extra)}


if __name__ == "__main__":
    main()
