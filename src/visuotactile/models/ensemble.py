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

import numpy as np

from ..errors import InputError
from .precision import predictor

__all__ = ["Ensemble", "load_ensemble"]


class Ensemble:
    """The mean of several networks' occupancy probabilities.

    Parameters
    ----------
    members : sequence of CompletionNet
        Two or more networks that read the same sensors with the same channel layout.

    Attributes
    ----------
    input_mode, channels, in_channels
        Those of the members.
    """

    arch = "ensemble"

    def __init__(self, members):
        members = list(members)
        if len(members) < 2:
            raise InputError(f"an ensemble needs at least two networks; got {len(members)}")
        specs = {(getattr(m, "input_mode", None), getattr(m, "channels", None)) for m in members}
        if len(specs) != 1 or not all(hasattr(m, "predict_proba") for m in members):
            raise InputError("the networks of an ensemble must read the same inputs with the "
                             f"same channel layout; got (inputs, channels) {sorted(map(str, specs))}")
        self.members = members
        self.input_mode, self.channels = specs.pop()
        self.in_channels = getattr(members[0], "in_channels", None)

    def __len__(self) -> int:
        return len(self.members)

    def predict_proba(self, x: np.ndarray, batch_size: int = 32,
                      precision: str = "fp32") -> np.ndarray:
        """Mean of the members' :meth:`~.base.CompletionNet.predict_proba` (same parameters).

        Returns
        -------
        (B, 40, 40, 40) float32
        """
        return np.mean([predictor(m, precision, batch_size)(x) for m in self.members],
                       axis=0).astype(np.float32, copy=False)


def load_ensemble(models, device="auto") -> Ensemble:
    """An :class:`Ensemble` of shipped names or checkpoint paths
    (:func:`visuotactile.models.load_model` each)."""
    from .checkpoint import load_model

    return Ensemble([load_model(m, device=device) for m in models])
