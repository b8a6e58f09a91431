"""40^3 Jaccard of a trained network over whole splits of a triplet file.

This is the measure of the paper's Fig. 6 and of its geometric-shapes experiment (Section
IV): the network's output thresholded at 0.5 against the ground-truth grid, averaged over
views.  Unlike the trainer's periodic evaluation (a fixed sample of batches), it scores every
view of a split, so it is what model cards and tables report.
"""
from __future__ import annotations

import numpy as np

from ..dataset.format import SPLITS

__all__ = ["view_jaccards", "split_jaccard", "split_scores"]


def view_jaccards(model, data, split: str, batch_size: int = 32, max_views=None,
                  symmetric: bool = False) -> np.ndarray:
    """40^3 Jaccard of a network on each view of one split.

    Parameters
    ----------
    model : CompletionNet or str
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

    Returns
    -------
    (n,) float
        Per-view IoU of the output thresholded at 0.5 (1 where both are empty), in the
        split's order.
    """
    import torch

    from ..dataset.torch_dataset import TripletDataset
    from ..models import load_model
    from ..models.symmetry import average_over_symmetries

    net = load_model(model) if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__") else model
    ds = TripletDataset(data, split, inputs=net.input_mode, channels=net.channels)
    idx = np.arange(len(ds))
    if max_views is not None and len(idx) > max_views:
        idx = np.linspace(0, len(idx) - 1, max_views).round().astype(int)
    scores = []
    for start in range(0, len(idx), batch_size):
        items = [ds[int(i)] for i in idx[start:start + batch_size]]
        x = torch.stack([a for a, _ in items]).numpy()
        y = torch.stack([b for _, b in items]).numpy() > 0.5
        prob = (average_over_symmetries(net.predict_proba, x, net.channels) if symmetric
                else net.predict_proba(x))
        pred = prob >= 0.5
        inter = (pred & y).reshape(len(y), -1).sum(1)
        union = (pred | y).reshape(len(y), -1).sum(1)
        scores.extend(np.where(union > 0, inter / np.maximum(union, 1), 1.0).tolist())
    return np.asarray(scores, dtype=np.float64)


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
