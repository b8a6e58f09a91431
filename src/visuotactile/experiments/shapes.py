"""The geometric-shapes experiment (Watkins-Valls et al. 2019, Section IV).

Objects whose front and back are two different primitives are seen from the front, so
depth alone cannot tell what the back is; a few touches on the back can.  Three networks
are trained on the same views, fed touch only, depth only, and depth and touch; the 40^3
Jaccard on the holdout meshes is the result (paper: 0.890 depth only, 0.986 depth and
touch).  One command reproduces the table::

    visuotactile experiment shapes --out runs/shapes

It builds ``shapes_hypotheses.h5`` (unless present), trains the three networks
(``hypotheses_depth.pt`` and so on, each resumable), scores every view of every split and
writes ``hypotheses_results.json`` and ``hypotheses_results.md``.  ``--variant continuous``
runs the harder set of random sizes (:mod:`visuotactile.objects.shapes`) with files named
``shapes_continuous.h5``, ``continuous_*``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from ..errors import InputError
from ..objects.shapes import check_variant

__all__ = ["MODES", "run_shapes_experiment", "shapes_markdown", "run_cli"]

MODES = ("tactile", "depth", "depth+tactile")
PAPER = {"depth": 0.890, "depth+tactile": 0.986}


#: objects in the set when not given: all of the hypotheses set, 300 of the continuous one
DEFAULT_SHAPES = {"hypotheses": 256, "continuous": 300}


def run_shapes_experiment(out, variant: str = "hypotheses", n_shapes=None,
                          views_per_mesh: int = 20, steps: int = 6000,
                          single_steps: int = 2000,
                          lr: float = 1e-3, schedule: str = "cosine", arch=None, width=1.0,
                          single_width=0.5, hparams=None, channels: str = "merged",
                          loss: str = "bce", seed: int = 0,
                          symmetric: bool = True,
                          workers: int = 2, threads=None, precision: str = "fp32",
                          modes=MODES, progress=None) -> dict:
    """Build the shapes set, train one network per input mode, score every split.

    Parameters
    ----------
    out : str or Path
        Folder for the dataset, the three checkpoints and the results.
    variant : {"hypotheses", "continuous"}
        Which geometric-shapes set (:mod:`visuotactile.objects.shapes`).
    n_shapes : int, optional
        Objects in the set (default :data:`DEFAULT_SHAPES`); the holdout meshes are 20 %.
    views_per_mesh : int
    steps : int
        Training steps of the depth-and-touch network.
    single_steps : int
        Training steps of the touch-only and depth-only networks. They learn what one
        modality can tell within a few hundred steps and then only fit the training views
        (depth only on the hypotheses set: holdout-mesh Jaccard 0.808 at step 500, 0.798 at
        1000, while training Jaccard still rose), so the CPU goes to the fused network; the
        best holdout checkpoint of each is scored.
    lr, schedule, arch, seed
        Training settings shared by the three networks (see :func:`visuotactile.train.train`).
    width : float, optional
        Width factor of the depth-and-touch network (None: the architecture's default).
    single_width : float, optional
        Width factor of the touch-only and depth-only networks, which are limited by what
        one modality tells, not by their size.
    hparams : dict, optional
        More hyper-parameters of every network's architecture, e.g. ``{"refine": 1}``
        (:class:`visuotactile.models.vtnet.VTNet`).
    channels : {"merged", "separate", "offsets"}
        Input channel layout of every network (:mod:`visuotactile.models.inputs`).
    loss : {"bce", "bce+lovasz"}
        Training loss of every network (:mod:`visuotactile.losses`).
    symmetric : bool
        Also score every network averaged over the grid's mirror images
        (:mod:`visuotactile.models.symmetry`), in ``results_symmetric``.
    workers : int
        Dataset build processes.
    threads : int, optional
        Torch threads for training.
    precision : {"fp32", "bf16"}
        Training arithmetic (:mod:`visuotactile.models.precision`); the splits are scored
        in float32 either way.
    modes : sequence of str
        Input modes to train and score (default all three, one after the other). Separate
        processes may train one mode each into the same ``out``; a last run with every mode
        then finds them trained and writes the table.

    Returns
    -------
    dict
        ``config`` and ``results``: mode -> split -> ``{"n", "jaccard", "jaccard_std"}``;
        ``results_symmetric`` likewise, if asked for.
    """
    from ..dataset.build import BuildConfig, build_dataset, mesh_specs
    from ..dataset.format import open_dataset, read_config
    from ..train import train
    from ..io import write_text_atomic
    from .evaluate import write_json
    from .grid_scores import split_scores

    check_variant(variant)
    n_shapes = DEFAULT_SHAPES[variant] if n_shapes is None else int(n_shapes)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file; the shapes experiment writes a folder")
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"--out {out} lies under {parent}, which is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    data = out / f"shapes_{variant}.h5"
    t0 = time.perf_counter()
    cfg = BuildConfig(source=f"shapes:{n_shapes}:{variant}", views_per_mesh=views_per_mesh,
                      seed=seed)
    if data.exists():
        with open_dataset(data) as f:
            have = read_config(f)
        want = json.loads(cfg.to_json())
        if have != want:
            raise InputError(f"{data} was built with {have}, not {want}; delete it or choose "
                             "another --out")
    else:
        build_dataset(mesh_specs(shapes=n_shapes, seed=seed, shapes_variant=variant), data,
                      cfg, workers=workers, progress=progress)
    results, mirrored, timing = {}, {}, {}
    for mode in modes:
        ckpt = out / f"{variant}_{mode.replace('+', '_')}.pt"
        fused = mode == "depth+tactile"
        w = width if fused else single_width
        train(data, ckpt, inputs=mode, channels=channels, arch=arch,
              hparams={**(hparams or {}), **({} if w is None else {"width": w})},
              steps=steps if fused else single_steps, lr=lr, schedule=schedule, loss=loss,
              touch_augment=(mode != "depth"), seed=seed, threads=threads,
              precision=precision, progress=progress)
        results[mode] = split_scores(ckpt, data)
        if symmetric:
            mirrored[mode] = split_scores(ckpt, data, symmetric=True)
        timing[mode] = _training_wall(ckpt)
    result = {"config": {"variant": variant, "n_shapes": n_shapes,
                         "views_per_mesh": views_per_mesh, "steps": steps,
                         "single_steps": single_steps, "lr": lr, "schedule": schedule,
                         "arch": arch or "vtnet", "width": width,
                         "single_width": single_width, "hparams": dict(hparams or {}),
                         "channels": channels, "loss": loss, "seed": seed,
                         "precision": precision,
                         "data": str(data), "wall_s": time.perf_counter() - t0,
                         "train_wall_s": timing},  # training only, from the logs
              "results": results, "paper": PAPER}
    if symmetric:
        result["results_symmetric"] = mirrored
    write_json(out / f"{variant}_results.json", result)
    write_text_atomic(out / f"{variant}_results.md", shapes_markdown(result))
    return result


def _training_wall(ckpt) -> float:
    """Seconds the run behind ``ckpt`` trained, over all its resumptions (from its log)."""
    import csv

    from ..train import run_paths

    with open(run_paths(ckpt)[2], newline="") as fh:
        rows = list(csv.DictReader(fh))
    return float(rows[-1]["wall_s"]) if rows else 0.0


def shapes_markdown(result: dict) -> str:
    """The experiment's table: 40^3 Jaccard per input mode and split, beside the paper's."""
    splits = ("train", "holdout_view", "holdout_mesh")
    lines = ["| inputs | " + " | ".join(splits) + " | paper (holdout) |",
             "|---|" + "---|" * (len(splits) + 1)]
    rows = [(mode, per_split, result.get("paper", PAPER).get(mode))
            for mode, per_split in result["results"].items()]
    rows += [(f"{mode}, mirror-averaged", per_split, None)
             for mode, per_split in result.get("results_symmetric", {}).items()]
    for name, per_split, paper in rows:
        cells = [f"{per_split[s]['jaccard']:.3f}" if s in per_split else "-" for s in splits]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {paper if paper else '-'} |")
    c = result["config"]
    width = c["width"] or 1.0
    single = c.get("single_width", c["width"]) or 1.0
    if "results_symmetric" in result:
        lines.append("")
        lines.append("mirror-averaged: the same networks, their probabilities averaged over the "
                     "grid's 8 mirror images of each input (visuotactile.models.symmetry)")
    lines.append("")
    lines.append(f"{c.get('variant', 'continuous')} set, {c['n_shapes']} shapes x "
                 f"{c['views_per_mesh']} views, {c['arch']} (width {width}"
                 + (f" for depth+tactile, {single} for one modality" if single != width else "")
                 + "".join(f", {k} {v}" for k, v in c.get("hparams", {}).items())
                 + f"), {c['steps']} steps for depth+tactile, "
                 f"{c.get('single_steps', c['steps'])} for one modality, lr {c['lr']} "
                 f"({c.get('schedule', 'constant')}), "
                 + _LAYOUT_NOTES.get(c.get("channels", "merged"), f"{c['channels']} input")
                 + (f", loss {c['loss']}" if c.get("loss", "bce") != "bce" else "")
                 + f", seed {c['seed']}"
                 + (", trained in bfloat16 mixed precision" if c.get("precision") == "bf16"
                    else ""))
    return "\n".join(lines) + "\n"


#: how the table's footer names each input layout (visuotactile.models.inputs)
_LAYOUT_NOTES = {"merged": "merged occupancy input (the paper's)",
                 "separate": "depth and touch as two input channels",
                 "offsets": "merged occupancy and the depth points' sub-voxel offsets as input"}


def run_cli(args) -> int:
    r = run_shapes_experiment(args.out, variant=args.variant, n_shapes=args.shapes,
                              views_per_mesh=args.views_per_mesh,
                              steps=args.steps, single_steps=args.single_steps,
                              lr=args.lr, schedule=args.schedule,
                              arch=args.arch, width=args.width,
                              single_width=args.single_width,
                              hparams=dict(args.hparam or []), channels=args.channels,
                              loss=args.loss, seed=args.seed,
                              workers=args.workers, threads=args.threads,
                              precision=args.precision, modes=args.modes or MODES)
    print(shapes_markdown(r))
    print(json.dumps(r["config"]))
    return 0
