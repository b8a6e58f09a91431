"""The four-protocol table (clean, noisy, hand, live) beside the paper's Table I and II.

Maintainers run this after ``visuotactile evaluate --protocol P`` for each protocol; it
writes one Markdown page of every method's mesh Jaccard 80^3 and Hausdorff distance per
protocol, the paper's Holdout Model (Sim) and Holdout (Live) columns beside them, the touch
curve, and (optionally) the same evaluation of an earlier pair of networks.

Usage::

    python tools/protocol_table.py --results DIR --out DIR/live_grade.md
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visuotactile.io import read_json

#: Watkins-Valls et al. 2019, Table I (mesh Jaccard) and Table II (Hausdorff, mm):
#: (Holdout Model (Sim), Holdout (Live)) of each method
PAPER = {"partial": ((0.01, 0.01), (7.6, 11.9)), "convex-hull": ((0.46, 0.43), (49.1, 11.6)),
         "gpis": ((0.35, 0.48), (118.0, 17.9)), "depth-cnn": ((0.65, 0.37), (6.5, 16.5)),
         "cnn": ((0.65, 0.64), (6.2, 7.4))}
PROTOCOLS = ("clean", "noisy", "hand", "live")
ORDER = ("cnn", "depth-cnn", "convex-hull", "gpis", "partial")


def _load(path: Path):
    # a results file kept gzip-compressed (tools/compress_results.py) reads the same
    for candidate in (path, path.with_name(path.name + ".gz")):
        if candidate.is_file():
            return read_json(candidate)
    return None


def protocol_table(results: Path) -> list:
    runs = {p: _load(results / f"{p}.json") for p in PROTOCOLS}
    runs = {p: r for p, r in runs.items() if r}
    if not runs:
        raise SystemExit(f"no evaluation results in {results}")
    n = {p: max(e["n"] for e in r["methods"].values()) for p, r in runs.items()}
    cols = [p for p in PROTOCOLS if p in runs]
    head = ("| method | " + " | ".join(f"{p} J80" for p in cols) + " | paper holdout model | "
            "paper live | " + " | ".join(f"{p} Hausdorff mm" for p in cols)
            + " | paper model mm | paper live mm |")
    lines = [head, "|---" * (len(cols) * 2 + 5) + "|"]
    for m in ORDER:
        if not any(m in r["methods"] for r in runs.values()):
            continue
        j = [f"{runs[p]['methods'][m]['jaccard_80']:.3f}" if m in runs[p]["methods"] else "-"
             for p in cols]
        h = [f"{runs[p]['methods'][m]['hausdorff_mm']:.2f}" if m in runs[p]["methods"] else "-"
             for p in cols]
        (pj_model, pj_live), (ph_model, ph_live) = PAPER[m]
        lines.append(f"| `{m}` | " + " | ".join(j) + f" | {pj_model:.2f} | {pj_live:.2f} | "
                     + " | ".join(h) + f" | {ph_model} | {ph_live} |")
    views = ", ".join(f"{p} {n[p]}" for p in cols)
    return lines + ["", f"Views per protocol: {views}."]


def curve_table(results: Path) -> list:
    r = _load(results / "touch_curve.json")
    if not r:
        return []
    methods = r["config"]["methods"]
    lines = ["| guarded moves | " + " | ".join(f"`{m}` J80" for m in methods) + " |",
             "|---" * (len(methods) + 1) + "|"]
    for k, summary in r["touch_curve"].items():
        lines.append(f"| {k} | " + " | ".join(f"{summary[m]['jaccard_80']:.3f}"
                                            for m in methods) + " |")
    n = next(iter(r["touch_curve"].values()))[methods[0]]["n"]
    return lines + ["", f"{n} views at each number of moves (the same views and moves: the "
                    "first k moves of each view's 10)."]


def previous_table(results: Path) -> list:
    lines = []
    for p in PROTOCOLS:
        old = _load(results / f"previous_networks_{p}.json")
        new = _load(results / f"{p}.json")
        if not (old and new):
            continue
        for m in ("cnn", "depth-cnn"):
            if m in old["methods"] and m in new["methods"]:
                lines.append(f"| {p} | `{m}` | {old['methods'][m]['jaccard_80']:.3f} | "
                             f"{new['methods'][m]['jaccard_80']:.3f} | "
                             f"{old['methods'][m]['hausdorff_mm']:.2f} | "
                             f"{new['methods'][m]['hausdorff_mm']:.2f} |")
    if not lines:
        return []
    return ["| protocol | method | previous J80 | shipped J80 | previous Hausdorff mm | "
            "shipped Hausdorff mm |", "|---|---|---|---|---|---|"] + lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", required=True, help="folder of PROTOCOL.json evaluations")
    p.add_argument("--out", required=True, help="the Markdown page to write")
    p.add_argument("--intro", default="", help="a paragraph to open the page with")
    args = p.parse_args(argv)
    results = Path(args.results)
    page = ["# Live-grade completion: every method under four sensing protocols", ""]
    if args.intro:
        page += [args.intro, ""]
    page += ["## Mesh Jaccard 80^3 and Hausdorff distance per protocol", ""]
    page += protocol_table(results) + [""]
    stamps = [(_load(results / f"{q}.json") or {}).get("provenance", {}).get("command")
              for q in PROTOCOLS]
    page += ["Commands: " + "; ".join(f"`{c}`" for c in stamps if c) + ".", ""]
    curve = curve_table(results)
    if curve:
        page += ["## The touch curve (live protocol)", ""] + curve + [""]
        c = (_load(results / "touch_curve.json") or {}).get("provenance", {}).get("command")
        if c:
            fig = Path(args.out).parent.resolve()
            rel = (results.resolve() / "touch_curve_touch_curve.png").relative_to(fig)
            page += [f"Command: `{c}`; figure: [touch_curve_touch_curve.png]({rel}).", ""]
    prev = previous_table(results)
    if prev:
        page += ["## Against the networks shipped before (same views)", ""] + prev + [""]
    Path(args.out).write_text("\n".join(page))
    print("\n".join(page))
    return 0


if __name__ == "__main__":
    sys.exit(main())
