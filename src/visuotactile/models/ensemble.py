"""Several trained networks read as one: the mean of their occupancy probabilities.

Averaging the predictions of networks trained apart is the oldest reliable way to buy
accuracy with compute (Hansen and Salamon 1990, "Neural network ensembles"; Lakshminarayanan
et al. 2017, "Simple and scalable predictive uncertainty estimation using deep ensembles"):
their errors are partly independent, so the mean is right more often than any member.  On the
geometric shapes the errors that remain are single voxels, one voxel off an occluded face,
where two networks often disagree.  An :class:`Ensemble` has the ``predict_proba``,
``input_mode`` and ``channels`` that the completion pipeline and the scorers read from a
network, so it goes wherever one network goes (``complete(..., model=Ensemble(...))``,
:func:`visuotactile.experiments.grid_scores.view_jaccards`); it costs one forward pass per
member.

Examples
--------
>>> import numpy as np
>>> from visuotactile.models import build_model
>>> a, b = (build_model("vtnet", 1, width=0.25) for _ in range(2))
>>> ens = Ensemble([a, b])
>>> x = np.zeros((1, 1, 40, 40, 40), np.float32)
>>> bool(np.allclose(ens.predict_proba(x), (a.predict_proba(x) + b.predict_proba(x)) / 2))
True
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..grid import GRID_DIM
from .inputs import CHANNEL_COUNTS, convert_input
from .precision import predictor

__all__ = ["Ensemble", "load_ensemble"]


class Ensemble:
    """The mean of several networks' occupancy probabilities.

    Parameters
    ----------
    members : sequence of CompletionNet
        Two or more networks. They may read the sensors differently where one member's
        input holds what every other reads (a depth + touch network with separate channels
        and a depth-only one): the ensemble then reads that member's layout and gives each
        member its own (:func:`visuotactile.models.inputs.convert_input`).

    weights : sequence of float, optional
        Each member's weight in the mean (normalised to sum to 1); default equal.

    Attributes
    ----------
    input_mode, channels, in_channels
        The layout the ensemble reads.
    weights : (M,) float
        The normalised weights.
    layouts : list of (str, str)
        Each member's ``(input_mode, channels)``.

    Raises
    ------
    InputError
        Fewer than two networks, or layouts no member's input can serve all of (a depth-only
        network beside a touch-only one).
    """

    arch = "ensemble"

    def __init__(self, members, weights=None):
        members = list(members)
        if len(members) < 2:
            raise InputError(f"an ensemble needs at least two networks; got {len(members)}")
        if weights is None:
            weights = np.full(len(members), 1.0 / len(members))
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if (len(weights) != len(members) or not np.all(np.isfinite(weights))
                or np.any(weights < 0) or weights.sum() <= 0):
            raise InputError(f"an ensemble's weights must be {len(members)} non-negative "
                             f"numbers, not all 0; got {weights.tolist()}")
        if not all(hasattr(m, "predict_proba") for m in members):
            raise InputError("every member of an ensemble must be a network (have "
                             "predict_proba)")
        specs = [(getattr(m, "input_mode", "depth+tactile"), getattr(m, "channels", "merged"))
                 for m in members]
        # the ensemble reads the first member layout that every member's can be made from
        # (a depth + touch network's separate channels serve a depth-only one too)
        layout = next((s for s in specs if all(_carries(s, t) for t in specs)), None)
        if layout is None:
            raise InputError("no member's input carries what every other member reads; got "
                             f"(inputs, channels) {sorted(set(map(str, specs)))}")
        self.members = members
        self.weights = weights / weights.sum()
        self.layouts = specs
        self.input_mode, self.channels = layout
        self.in_channels = CHANNEL_COUNTS[self.channels]

    def __len__(self) -> int:
        return len(self.members)

    def predict_proba(self, x: np.ndarray, batch_size: int = 32,
                      precision: str = "fp32") -> np.ndarray:
        """Weighted mean of the members' :meth:`~.base.CompletionNet.predict_proba` (same
        parameters).

        Returns
        -------
        (B, 40, 40, 40) float32
        """
        own = (self.input_mode, self.channels)
        out = None
        for m, layout, w in zip(self.members, self.layouts, self.weights):
            p = w * np.asarray(predictor(m, precision, batch_size)(convert_input(x, own, layout)),
                               dtype=np.float64)
            out = p if out is None else out + p
        return out.astype(np.float32)


@lru_cache(maxsize=None)
def _carries(source: tuple, target: tuple) -> bool:
    """Whether inputs laid out as ``source`` hold what ``target`` reads
    (:func:`visuotactile.models.inputs.convert_input` can make one from the other)."""
    x = np.zeros((1, CHANNEL_COUNTS[source[1]]) + (GRID_DIM,) * 3, dtype=np.float32)
    try:
        convert_input(x, source, target)
    except InputError:
        return False
    return True


def load_ensemble(models, device="auto") -> Ensemble:
    """An :class:`Ensemble` of shipped names or checkpoint paths
    (:func:`visuotactile.models.load_model` each)."""
    from .checkpoint import load_model

    return Ensemble([load_model(m, device=device) for m in models])
