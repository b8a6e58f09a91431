"""The geometric-shapes experiment (Watkins-Valls et al. 2019, Section IV).

Objects whose front and back are two different primitives are seen from the front, so
depth alone cannot tell what the back is; a few touches on the back can.  Three networks
are trained on the same views, fed touch only, depth only, and depth and touch; the 40^3
Jaccard on the holdout meshes is the result (paper: 0.890 depth only, 0.986 depth and
touch).  One command reproduces the table::

    visuotactile experiment shapes --out runs/shapes

It builds ``shapes.h5`` (unless present), trains the three networks (each resumable), scores
every view of every split and writes ``shapes_results.json`` and ``shapes_results.md``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

__all__ = ["MODES", "run_shapes_experiment", "shapes_markdown", "run_cli"]

MODES = ("tactile", "depth", "depth+tactile")
PAPER = {"depth": 0.890, "depth+tactile": 0.986}


def run_shapes_experiment(out, n_shapes: int = 300, views_per_mesh: int = 20, steps: int = 600,
                          lr: float = 1e-3, arch=None, width=None, seed: int = 0,
                          workers: int = 2, threads=None, modes=MODES,
                          progress=None) -> dict:
    """Build the shapes set, train one network per input mode, score every split.

    Parameters
    ----------
    out : str or Path
        Folder for the dataset, the three checkpoints and the results.
    n_shapes, views_per_mesh : int
        Size of the dataset (the holdout meshes are 20 % of the shapes).
    steps, lr, arch, width, seed
        Training settings shared by the three networks (see :func:`visuotactile.train.train`).
    workers : int
        Dataset build processes.
    threads : int, optional
        Torch threads for training.
    modes : sequence of str

    Returns
    -------
    dict
        ``config`` and ``results``: mode -> split -> ``{"n", "jaccard", "jaccard_std"}``.
    """
    from ..dataset.build import BuildConfig, build_dataset, mesh_specs
    from ..train import train
    from .evaluate import write_json, write_text
    from .grid_scores import split_scores

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = out / "shapes.h5"
    t0 = time.perf_counter()
    if not data.exists():
        cfg = BuildConfig(source=f"shapes:{n_shapes}", views_per_mesh=views_per_mesh, seed=seed)
        build_dataset(mesh_specs(shapes=n_shapes, seed=seed), data, cfg, workers=workers,
                      progress=progress)
    hparams = {"width": width} if width is not None else None
    results, timing = {}, {}
    for mode in modes:
        t = time.perf_counter()
        ckpt = out / f"{mode.replace('+', '_')}.pt"
        train(data, ckpt, inputs=mode, arch=arch, hparams=hparams, steps=steps, lr=lr,
              touch_augment=(mode != "depth"), seed=seed, threads=threads, progress=progress)
        results[mode] = split_scores(ckpt, data)
        timing[mode] = time.perf_counter() - t
    result = {"config": {"n_shapes": n_shapes, "views_per_mesh": views_per_mesh, "steps": steps,
                         "lr": lr, "arch": arch or "vtnet", "width": width, "seed": seed,
                         "data": str(data), "wall_s": time.perf_counter() - t0,
                         "train_wall_s": timing},
              "results": results, "paper": PAPER}
    write_json(out / "shapes_results.json", result)
    write_text(out / "shapes_results.md", shapes_markdown(result))
    return result


def shapes_markdown(result: dict) -> str:
    """The experiment's table: 40^3 Jaccard per input mode and split, beside the paper's."""
    splits = ("train", "holdout_view", "holdout_mesh")
    lines = ["| inputs | " + " | ".join(splits) + " | paper (holdout) |",
             "|---|" + "---|" * (len(splits) + 1)]
    for mode, per_split in result["results"].items():
        cells = [f"{per_split[s]['jaccard']:.3f}" if s in per_split else "-" for s in splits]
        paper = result.get("paper", PAPER).get(mode)
        lines.append(f"| {mode} | " + " | ".join(cells) + f" | {paper if paper else '-'} |")
    c = result["config"]
    lines.append("")
    lines.append(f"{c['n_shapes']} shapes x {c['views_per_mesh']} views, {c['arch']} "
                 f"(width {c['width'] or 1.0}), {c['steps']} steps, lr {c['lr']}, seed {c['seed']}")
    return "\n".join(lines) + "\n"


def run_cli(args) -> int:
    r = run_shapes_experiment(args.out, n_shapes=args.shapes, views_per_mesh=args.views_per_mesh,
                              steps=args.steps, lr=args.lr, arch=args.arch, width=args.width,
                              seed=args.seed, workers=args.workers, threads=args.threads)
    print(shapes_markdown(r))
    print(json.dumps(r["config"]))
    return 0
