"""Dataset build speed per engine, and the wall time of a paper-scale build on a cluster.

Usage::

    python benchmarks/bench_scale.py [--meshes ../shared/ycb] [--views-per-mesh 20]
                                     [--repeats 3] [--out docs/results/benchmarks/scale.md]

Builds the same fixed six YCB meshes (Algorithm 1 touches, the builder's defaults) with the
local engine on 1 and 2 workers and with Ray on 2 CPUs (``--engine ray``), in one run and
interleaved, so that a busy machine slows every engine alike.  Ray is started once in this
process, as a cluster would be running already; the local builds run in a fresh process of
their own (forking a process connected to Ray would hand its children Ray's threads and
signal handlers).  Each engine's first build (Ray's on fresh workers, which import the
package) is reported apart, and the medians are over the builds that follow.  Prints the median views/s of each engine (rendered views, as
``bench_dataset.py``), the ratio of Ray to local with 2 workers (target: within 15 %), and
the wall time of a paper-scale build (Varley et al. 2017: 608 meshes x 726 orientations,
about 440,000 views) on 1, 8 and 64 such 2-CPU machines: the Ray rate times the machines
("ideal"), and with whole meshes as tasks (the last round of meshes leaves CPUs idle).
"""
from __future__ import annotations

import argparse
import datetime
import logging
import math
import multiprocessing
import os
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import h5py

import visuotactile.dataset.build as build
from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs

from page import Page

ROOT = Path(__file__).resolve().parents[1]
#: a fixed small set spanning the YCB shapes: a box, a can, a fruit, a bottle, a flat
#: tool and a cup
MESHES = ("003_cracker_box", "005_tomato_soup_can", "013_apple", "022_windex_bottle",
          "037_scissors", "065-a_cups")
#: Varley et al. 2017: 608 meshes, 726 orientations each
PAPER_MESHES, PAPER_VIEWS_PER_MESH = 608, 726
TARGET_RATIO = 0.85


def _timed_assembly():
    """Wrap the builder's assembly of the file to time it (the driver's serial step)."""
    seconds = []
    original = build._assemble

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - t0)
    build._assemble = timed
    return seconds


def _stored_bytes_per_view(path: Path) -> float:
    """Uncompressed bytes per view of a built file (what the driver holds to assemble it)."""
    total = 0
    with h5py.File(path, "r") as f:
        n = len(f["views/split"])
        for name in f["views"]:
            d = f["views"][name]
            if isinstance(d, h5py.Dataset):
                total += d.size * d.dtype.itemsize
            else:   # a group of ragged arrays (the depth offsets)
                total += sum(x.size * x.dtype.itemsize for x in d.values()
                             if isinstance(x, h5py.Dataset))
    return total / max(n, 1)


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--views-per-mesh", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="also write the figures as Markdown here")
    args = p.parse_args(argv)

    try:
        import ray
    except ImportError:
        print("skipped: Ray is not installed (pip install -e '.[cluster]')")
        return {}

    specs = [s for s in mesh_specs(meshes=args.meshes) if s.name in MESHES]
    if len(specs) != len(MESHES):
        raise SystemExit(f"{args.meshes} lacks some of {', '.join(MESHES)}")
    cfg = BuildConfig(source=args.meshes, views_per_mesh=args.views_per_mesh)
    assembly = _timed_assembly()
    t0 = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    ray_start_s = time.perf_counter() - t0
    engines = {"local, 1 worker": dict(engine="local", workers=1),
               "local, 2 workers": dict(engine="local", workers=2),
               "ray, 2 CPUs": dict(engine="ray")}
    page = Page()
    say = page.say

    rates = {name: [] for name in engines}
    local = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))

    def run(out, **kw):
        if kw["engine"] == "local":
            return local.submit(build_dataset, specs, out, cfg, progress=False, **kw).result()
        return build_dataset(specs, out, cfg, progress=False, **kw)

    load_before = os.getloadavg()[1]
    with tempfile.TemporaryDirectory() as d, local:
        # the first build of each engine (Ray's on fresh workers): reported apart
        s = run(Path(d) / "cold_local.h5", engine="local", workers=1)
        local_cold = s["n_rendered"] / s["wall_s"]
        s = run(Path(d) / "cold.h5", engine="ray")
        ray_cold = s["n_rendered"] / s["wall_s"]
        n_rendered = s["n_rendered"]
        bytes_per_view = _stored_bytes_per_view(Path(d) / "cold.h5")
        for r in range(args.repeats):
            for name, kw in engines.items():
                out = Path(d) / f"r{r}_{kw['engine']}{kw.get('workers', 2)}.h5"
                s = run(out, **kw)
                rates[name].append(s["n_rendered"] / s["wall_s"])
                print(f"  run {r} {name}: {s['wall_s']:.2f} s, {rates[name][-1]:.1f} views/s",
                      flush=True)
                out.unlink()
    ray.shutdown()
    # other work on the machine slows every engine; the load says how much there was
    load = (load_before, os.getloadavg()[1])
    median = {name: statistics.median(v) for name, v in rates.items()}
    ratio = median["ray, 2 CPUs"] / median["local, 2 workers"]
    assembly_s_per_view = statistics.median(assembly) / n_rendered

    say(f"dataset build, {len(specs)} YCB meshes x {args.views_per_mesh} views "
        f"({n_rendered} rendered), Algorithm 1 touches, median of {args.repeats} "
        f"interleaved builds per engine:")
    say()
    say("| engine | views/s (median) | runs |")
    say("| --- | --- | --- |")
    for name, v in rates.items():
        say(f"| {name} | {median[name]:.1f} | {', '.join(f'{x:.1f}' for x in v)} |")
    say()
    verdict = "met" if ratio >= TARGET_RATIO else "MISSED"
    say(f"Ray / local with 2 workers: {ratio:.2f} (target >= {TARGET_RATIO}: {verdict}); "
        f"local 2 workers / 1 worker: {median['local, 2 workers'] / median['local, 1 worker']:.2f}")
    say(f"first builds (not in the medians): Ray on fresh workers {ray_cold:.1f} views/s, "
        f"local 1 worker {local_cold:.1f}; Ray's start-up (ray.init, 2 CPUs) {ray_start_s:.1f} s")
    say(f"driver: assembling the file {1e6 * assembly_s_per_view:.0f} us per view; "
        f"{bytes_per_view / 1e3:.1f} kB per view held in memory to assemble")
    say()
    n_views = PAPER_MESHES * PAPER_VIEWS_PER_MESH
    per_machine = median["ray, 2 CPUs"]
    per_task_s = PAPER_VIEWS_PER_MESH / (per_machine / 2)   # one mesh on one CPU
    say(f"paper-scale build: {PAPER_MESHES} meshes x {PAPER_VIEWS_PER_MESH} views = "
        f"{n_views:,} views, at {per_machine:.1f} views/s per 2-CPU machine (Ray, above), "
        f"one mesh a task ({per_task_s / 60:.1f} min on one CPU):")
    say()
    say("| machines | CPUs | ideal | whole meshes as tasks | + assembly on the driver |")
    say("| --- | --- | --- | --- | --- |")
    extrapolated = {}
    for machines in (1, 8, 64):
        cpus = 2 * machines
        ideal = n_views / (per_machine * machines)
        rounds = math.ceil(PAPER_MESHES / cpus)
        tasks = rounds * per_task_s
        total = tasks + assembly_s_per_view * n_views
        extrapolated[machines] = {"ideal_s": ideal, "tasks_s": tasks, "total_s": total}
        say(f"| {machines} | {cpus} | {_hours(ideal)} | {_hours(tasks)} ({rounds} rounds) | "
            f"{_hours(total)} |")
    say()
    say(f"(python benchmarks/bench_scale.py, {datetime.date.today()}, the 2-core development "
        f"machine, load average {load[0]:.1f} before and {load[1]:.1f} after (5 min))")
    if args.out:
        page.write(args.out, "Dataset build at scale: the local and Ray engines",
                   f"python benchmarks/bench_scale.py --repeats {args.repeats} "
                   "--out docs/results/benchmarks/scale.md",
                   run_by="`make bench` where Ray is installed")
    return {"views_per_s_median": median, "ray_over_local2": ratio, "ray_start_s": ray_start_s,
            "ray_cold_views_per_s": ray_cold, "local_cold_views_per_s": local_cold,
            "assembly_s_per_view": assembly_s_per_view,
            "bytes_per_view": bytes_per_view, "paper_scale": extrapolated, "load": load}


if __name__ == "__main__":
    main()
