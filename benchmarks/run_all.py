"""Run every benchmark in this folder (``make bench``) and print its figures.

Each ``bench_*.py`` module has a ``main(argv=None)``; they run one after another so their
timings do not compete for the cores.  Figures are medians over repeats, each compared with
a baseline measured in the same run where the benchmark has one.
"""
from __future__ import annotations

import importlib.util
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    failed = []
    only = sys.argv[1:]
    for path in sorted(HERE.glob("bench_*.py")):
        if only and path.stem not in only:
            continue
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        t0 = time.perf_counter()
        try:
            spec.loader.exec_module(mod)
            mod.main([])
        except Exception:
            traceback.print_exc()
            failed.append(path.stem)
        print(f"--- {path.stem}: {time.perf_counter() - t0:.0f} s", flush=True)
    if failed:
        print("benchmarks that failed: " + ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
