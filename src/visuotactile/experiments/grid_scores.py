"""40^3 Jaccard of a trained network over whole splits of a triplet file.

This is the measure of the paper's Fig. 6 and of its geometric-shapes experiment (Section
IV): the network's output thresholded at 0.5 against the ground-truth grid, averaged over
views.  Unlike the trainer's periodic evaluation (a fixed sample of batches), it scores every
view of a split, so it is what model cards and tables report.
"""
from __future__ import annotations

import numpy as np

from ..dataset.format import SPLITS

__all__ = ["split_predictions", "view_jaccards", "ensemble_view_jaccards", "split_jaccard",
           "split_scores", "run_cli"]


def _load(model):
    from ..models import load_model

    return (load_model(model) if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__")
            else model)


def split_predictions(models, data, split: str, batch_size: int = 32, max_views=None,
                      symmetric: bool = False, precision: str = "fp32"):
    """The networks' probabilities over the views of one split, batch by batch.

    The loop that every score of this module runs, open for diagnostics that need more than
    a Jaccard (``tools/error_map.py``).

    Parameters
    ----------
    models : sequence of CompletionNet or str
        Networks (or shipped names, checkpoint paths). The inputs are built in the layout
        of an :class:`visuotactile.models.ensemble.Ensemble` of them (the first network's
        when they read the same inputs) and given to each network in its own.
    data, split, batch_size, max_views, symmetric, precision
        As for :func:`view_jaccards`.

    Yields
    ------
    views : (b,) int
        The batch's views, as indices into the split's views (the evenly spaced subset
        when ``max_views`` is given).
    truth : (b, 40, 40, 40) bool
    probabilities : list of (b, 40, 40, 40) float
        One array per network, in order.
    """
    import torch

    from ..models.ensemble import Ensemble
    from ..models.inputs import convert_input
    from ..models.precision import predictor
    from ..models.symmetry import average_over_symmetries
    from ..training_set import TripletDataset

    nets = [_load(m) for m in models]
    reads = Ensemble(nets) if len(nets) > 1 else nets[0]
    layout = (reads.input_mode, reads.channels)
    own = [(net.input_mode, net.channels) for net in nets]
    predicts = [predictor(net, precision) for net in nets]
    ds = TripletDataset(data, split, inputs=layout[0], channels=layout[1])
    idx = np.arange(len(ds))
    if max_views is not None and len(idx) > max_views:
        idx = np.linspace(0, len(idx) - 1, max_views).round().astype(int)
    for start in range(0, len(idx), batch_size):
        views = idx[start:start + batch_size]
        items = [ds[int(i)] for i in views]
        x = torch.stack([a for a, _ in items]).numpy()
        y = torch.stack([b for _, b in items]).numpy() > 0.5
        xs = [convert_input(x, layout, o) for o in own]
        yield views, y, [average_over_symmetries(p, xi, o[1]) if symmetric else p(xi)
                         for p, xi, o in zip(predicts, xs, own)]


def _ious(prob: np.ndarray, y: np.ndarray) -> list:
    pred = prob >= 0.5
    inter = (pred & y).reshape(len(y), -1).sum(1)
    union = (pred | y).reshape(len(y), -1).sum(1)
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0).tolist()


def view_jaccards(model, data, split: str, batch_size: int = 32, max_views=None,
                  symmetric: bool = False, precision: str = "fp32") -> np.ndarray:
    """40^3 Jaccard of a network on each view of one split.

    Parameters
    ----------
    model : CompletionNet, Ensemble or str
        A network, a shipped name or a checkpoint path
        (:func:`visuotactile.models.load_model`).
    data : str or Path
        A triplet file; its stored touches are used (no augmentation).
    split : {"train", "holdout_view", "holdout_mesh"}
    batch_size : int
    max_views : int, optional
        Score an evenly spaced subset of at most this many views.
    symmetric : bool
        Score the network averaged over the grid's mirror images
        (:func:`visuotactile.models.symmetry.average_over_symmetries`), as ``complete``
        runs it with ``symmetric=True``; False scores one forward pass, as the paper did.
    precision : {"fp32", "bf16"}
        The network's arithmetic (:mod:`visuotactile.models.precision`).

    Returns
    -------
    (n,) float
        Per-view IoU of the output thresholded at 0.5 (1 where both are empty), in the
        split's order.
    """
    scores = []
    for _, y, (prob,) in split_predictions([model], data, split, batch_size, max_views,
                                           symmetric, precision):
        scores.extend(_ious(prob, y))
    return np.asarray(scores, dtype=np.float64)


def ensemble_view_jaccards(models, data, split: str, batch_size: int = 32, max_views=None,
                           symmetric: bool = False, precision: str = "fp32") -> list:
    """Per-view Jaccard of each of several networks and of their mean, in one pass.

    The members' probabilities are computed once per view and reused for the ensemble
    (:class:`visuotactile.models.Ensemble`), so scoring the members beside it, a baseline
    measured in the same run, costs nothing extra.

    Parameters
    ----------
    models : sequence of CompletionNet or str
        Two or more networks that one input layout serves (each is given its own,
        :class:`visuotactile.models.ensemble.Ensemble`).
    data, split, batch_size, max_views, symmetric, precision
        As for :func:`view_jaccards`.

    Returns
    -------
    list of (n,) float
        One array per member, in order, then the ensemble's.
    """
    from ..models.ensemble import Ensemble

    nets = Ensemble([_load(m) for m in models]).members   # refuses layouts none serves
    scores = [[] for _ in range(len(nets) + 1)]
    for _, y, probs in split_predictions(nets, data, split, batch_size, max_views, symmetric,
                                         precision):
        for k, prob in enumerate(probs + [np.mean(probs, axis=0)]):
            scores[k].extend(_ious(prob, y))
    return [np.asarray(s, dtype=np.float64) for s in scores]


def split_jaccard(model, data, split: str, batch_size: int = 32, max_views=None,
                  symmetric: bool = False) -> dict:
    """Mean 40^3 Jaccard of a network on one split (:func:`view_jaccards`, same parameters).

    Returns
    -------
    dict
        ``n`` views, ``jaccard`` (mean of per-view IoU) and ``jaccard_std``.
    """
    s = view_jaccards(model, data, split, batch_size, max_views, symmetric)
    return {"n": int(len(s)), "jaccard": float(s.mean()) if len(s) else float("nan"),
            "jaccard_std": float(s.std()) if len(s) else float("nan")}


def split_scores(model, data, splits=SPLITS, max_views=None, symmetric: bool = False) -> dict:
    """:func:`split_jaccard` on every split that has views."""
    out = {}
    for split in splits:
        r = split_jaccard(model, data, split, max_views=max_views, symmetric=symmetric)
        if r["n"]:
            out[split] = r
    return out


def run_cli(args) -> int:
    """``visuotactile score``: the 40^3 Jaccard of networks, and of their ensemble, per split."""
    from pathlib import Path

    from ..dataset.format import open_dataset, split_rows
    from ..errors import InputError
    from ..models import load_model
    from ..io import write_json_atomic

    if not Path(args.data).is_file():
        raise InputError(f"dataset {args.data} does not exist")
    from ..io import check_outputs
    check_outputs({"--out": args.out},
                  {"--data": args.data, "--model": [m for m in args.model if Path(m).exists()]})
    unknown = [s for s in args.splits if s not in SPLITS]
    if unknown:
        raise InputError(f"unknown split(s) {unknown}; expected {', '.join(SPLITS)}")
    if args.max_views is not None and args.max_views < 1:
        raise InputError(f"--max-views must be at least 1; got {args.max_views}")
    if len(set(args.model)) != len(args.model):
        raise InputError(f"--model names a network twice ({', '.join(args.model)})")
    nets = [load_model(m) for m in args.model]
    names = list(args.model) + (["ensemble (mean)"] if len(nets) > 1 else [])
    with open_dataset(args.data) as f:
        splits = [s for s in args.splits if len(split_rows(f, s))]
    if not splits:
        raise InputError(f"{args.data} has no views in split(s) {', '.join(args.splits)}")
    table = {name: {} for name in names}
    for split in splits:
        if len(nets) > 1:
            per = ensemble_view_jaccards(nets, args.data, split, max_views=args.max_views,
                                         symmetric=args.symmetric, precision=args.precision)
        else:
            per = [view_jaccards(nets[0], args.data, split, max_views=args.max_views,
                                 symmetric=args.symmetric, precision=args.precision)]
        for name, s in zip(names, per):
            table[name][split] = {"n": int(len(s)), "jaccard": float(s.mean()),
                                  "jaccard_std": float(s.std())}
    how = "mirror-averaged" if args.symmetric else "one forward pass"
    lines = [f"40^3 Jaccard on {args.data} ({how}, {args.precision})", "",
             "| network | " + " | ".join(f"{s} ({table[names[0]][s]['n']})" for s in splits) + " |",
             "|---|" + "---|" * len(splits)]
    lines += [f"| {name} | " + " | ".join(f"{table[name][s]['jaccard']:.4f}" for s in splits)
              + " |" for name in names]
    from ..provenance import file_hash, provenance, stamp

    from ..models.checkpoint import shipped_weights

    prov = provenance(getattr(args, "command_line", None))
    # a shipped name is hashed by its file, as a path is
    files = {m: Path(m) if Path(m).is_file() or m not in ("cnn", "depth-cnn")
             else Path(shipped_weights(m)) for m in args.model}
    prov["weights"] = {m: {"path": m, "sha256": file_hash(f) if f.is_file() else None}
                       for m, f in files.items()}
    prov["data_sha256"] = file_hash(args.data)
    lines += ["", stamp(prov).strip()]
    print("\n".join(lines))
    if args.out:
        write_json_atomic(args.out, {"data": str(args.data), "symmetric": bool(args.symmetric),
                                     "precision": args.precision, "max_views": args.max_views,
                                     "models": list(args.model), "scores": table,
                                     "provenance": prov})
        print(f"wrote {args.out}")
    return 0
