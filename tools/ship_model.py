"""Ship a trained network: float16 weights in the package and a model card beside them.

Maintainers run this after ``visuotactile train``; users never need it.  It

1. loads the best checkpoint a training run wrote,
2. records which meshes of the training data were trained on and which were held out
   (``meta["mesh_splits"]``; ``visuotactile evaluate`` labels its rows with it),
3. stores the weights as float16 in ``src/visuotactile/models/weights/NAME.pt``,
4. scores the shipped file (as users will load it) on every split of the data, 40^3 Jaccard,
5. writes ``NAME.md``: the exact commands, the data, steps, wall time and the scores.

Usage::

    python tools/ship_model.py --name cnn --run runs/cnn.pt --data ycb+procedural.h5 \\
        --command "visuotactile train ..." [--max-views 1500]
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from visuotactile.dataset.format import mesh_names_by_split, open_dataset, read_config
from visuotactile.experiments.grid_scores import split_scores
from visuotactile.io import read_json
from visuotactile.models import load_model, save_checkpoint
from visuotactile.models.checkpoint import load_checkpoint, shipped_weights


def mesh_splits(data) -> dict:
    """Names of the meshes whose views were trained on, and of those held out, sorted."""
    return {k: sorted(v) for k, v in mesh_names_by_split(data).items()}


def training_log(run: Path):
    log = run.with_name(run.stem + ".log.csv")
    if not log.exists():
        return []
    with open(log) as f:
        return list(csv.DictReader(f))


def evaluation_table(name: str, evaluations, command: str) -> list:
    """Markdown lines: this method's mesh Jaccard@80 and Hausdorff per evaluation protocol."""
    lines = ["## Per protocol, on the 12 holdout YCB meshes", "",
             f"`{command}` (`PROTOCOL` one of the rows), mesh Jaccard 80^3 and mean Hausdorff "
             "distance of this method against the truth:", "",
             "| protocol | views | Jaccard 80^3 | Hausdorff mm |", "|---|---|---|---|"]
    for item in evaluations:
        protocol, _, path = item.partition("=")
        res = read_json(path)
        m = res["methods"][name]
        lines.append(f"| {protocol} | {m['n']} | {m['jaccard_80']:.3f} | "
                     f"{m['hausdorff_mm']:.2f} |")
    return lines + [""]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--name", required=True, choices=["cnn", "depth-cnn"])
    p.add_argument("--run", required=True, help="best checkpoint written by visuotactile train")
    p.add_argument("--data", required=True, help="the triplet file it was trained on")
    p.add_argument("--command", required=True, help="the exact training command, for the card")
    p.add_argument("--data-commands", default="", help="the commands that built the data")
    p.add_argument("--max-views", type=int, default=1500, help="views scored per split")
    p.add_argument("--evaluation", action="append", default=[], metavar="PROTOCOL=RESULTS.json",
                   help="an 'evaluate' result of the shipped weights to tabulate in the card "
                        "(repeatable; see --evaluation-command)")
    p.add_argument("--evaluation-command", default="",
                   help="the evaluate command that made the --evaluation files, for the card")
    p.add_argument("--notes", default="", help="a paragraph for the card (what the data holds)")
    p.add_argument("--weights-only", action="store_true",
                   help="write the weights (and their mesh splits) but no card: to evaluate the "
                        "shipped file before its card is written")
    args = p.parse_args(argv)

    run = Path(args.run)
    net = load_model(run)
    version = load_checkpoint(run).get("version", "")
    meta = dict(net.checkpoint_meta)
    meta["mesh_splits"] = mesh_splits(args.data)
    # a fine-tune has seen its starting weights' training meshes too (read before the
    # shipped file is replaced, when it started from the shipped network)
    init = meta.get("config", {}).get("init")
    seen = set(meta["mesh_splits"].get("train_mesh", []))
    seen |= set((net.checkpoint_meta.get("mesh_splits") or {}).get("train_mesh", []))
    if init:
        seen |= set((load_model(init).checkpoint_meta.get("mesh_splits") or {})
                    .get("train_mesh", []))
    meta["mesh_splits"]["train_mesh"] = sorted(seen)
    rows = training_log(run)
    wall = max((float(r["wall_s"]) for r in rows), default=float("nan"))
    last_step = max((int(r["step"]) for r in rows), default=meta.get("step", 0))
    meta["training_wall_s"] = wall
    meta["training_steps_run"] = last_step
    out = shipped_weights(args.name)
    save_checkpoint(out, net, meta, half=True)
    if args.weights_only:
        print(f"wrote {out}")
        return 0

    scores = split_scores(str(out), args.data, max_views=args.max_views)
    mirrored = split_scores(str(out), args.data, max_views=args.max_views, symmetric=True)
    with open_dataset(args.data) as f:
        data_config = read_config(f)
        n_views = {s: int((f["views/split"][:] == c).sum()) for c, s in enumerate(
            ("train", "holdout_view", "holdout_mesh"))}
    card = [f"# Model card: `{args.name}`", "",
            f"- method: `{args.name}` ({'depth and touch' if net.input_mode != 'depth' else 'depth only'}"
            f" input, {net.channels} channels)",
            f"- architecture: `{net.arch}` {json.dumps(net.hparams)}, "
            f"{sum(p.numel() for p in net.parameters()):,} parameters, stored as float16 "
            f"({out.stat().st_size / 2**20:.1f} MB)",
            f"- trained with: `{args.command}`",
            f"- data: `{args.data}` built by: {args.data_commands or json.dumps(data_config)}",
            f"- data views per split: {json.dumps(n_views)}",
            f"- steps: best holdout Jaccard at step {meta.get('step')} of {last_step} run "
            f"(batch 32, {meta.get('config', {}).get('lr')} learning rate)",
            f"- training wall time: {wall / 60:.0f} min on the 2-core CPU development machine, "
            "shared with other jobs",
            f"- package version: {version}",
            "", "## 40^3 Jaccard of the shipped file (output >= 0.5 against the truth)", "",
            "| split | views scored | Jaccard | std | mirror-averaged (`symmetric=True`) |",
            "|---|---|---|---|---|"]
    for split, r in scores.items():
        card.append(f"| {split} | {r['n']} | {r['jaccard']:.3f} | {r['jaccard_std']:.3f} | "
                    f"{mirrored[split]['jaccard']:.3f} |")
    card += ["", f"Scored with `python tools/ship_model.py` (at most {args.max_views} evenly "
             "spaced views per split, the stored touches). Mirror-averaged: the network's "
             "probabilities averaged over the grid's 8 mirror images of each input "
             "(`visuotactile.models.symmetry`).", "",
             "Meshes held out of training (never seen): "
             + ", ".join(meta["mesh_splits"]["holdout_mesh"]) + ".", ""]
    if args.notes:
        card += [args.notes, ""]
    if args.evaluation:
        card += evaluation_table(args.name, args.evaluation, args.evaluation_command)
    out.with_suffix(".md").write_text("\n".join(card))
    print("\n".join(card))
    return 0


if __name__ == "__main__":
    sys.exit(main())
