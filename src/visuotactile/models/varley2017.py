"""The shape-completion CNN of Varley et al. 2017, reused unchanged by Watkins-Valls et al. 2019.

J. Varley, C. DeChant, A. Richardson, J. Ruales, P. Allen, "Shape Completion Enabled Robotic
Grasping", IROS 2017 (the "conv3_dense2" network; docs/architecture.md, section 4):

=========  =======================================================  ========
layer      setting                                                  output
=========  =======================================================  ========
Conv3D     64 filters, 4^3, valid, ReLU, He-normal                  37^3
Conv3D     64 filters, 4^3, valid, ReLU, He-normal                  34^3
MaxPool3D  2^3                                                      17^3
Conv3D     64 filters, 4^3, valid, ReLU, He-normal                  14^3
MaxPool3D  2^3                                                      7^3
Flatten    64 * 7^3                                                 21,952
Dense      5000, ReLU, He-normal                                    5000
Dense      64,000, sigmoid, Glorot-normal                           40^3
=========  =======================================================  ========

About 430 M parameters, nearly all in the last dense layer. No dropout, no batch norm. Here the
last layer returns logits (the sigmoid lives in the loss and in ``predict_proba``) and output
unit ``i`` is voxel ``numpy.unravel_index(i, (40, 40, 40))``, i.e. ``[x, y, z]`` in C order.
"""
from __future__ import annotations

from torch import nn

from ..errors import InputError
from ..grid import GRID_DIM
from .base import CompletionNet

__all__ = ["Varley2017", "varley2017_num_parameters"]

FILTERS = 64
UNITS = 5000
KERNEL = 4


def _scaled(n: int, width: float) -> int:
    return max(1, int(round(n * width)))


def _flat_side(dim: int = GRID_DIM) -> int:
    # Three valid 4^3 convolutions and two 2^3 poolings: 40 -> 37 -> 34 -> 17 -> 14 -> 7.
    s = dim - KERNEL + 1
    s = s - KERNEL + 1
    s //= 2
    s = s - KERNEL + 1
    return s // 2


def varley2017_num_parameters(in_channels: int = 1, width: float = 1.0) -> int:
    """Parameter count of :class:`Varley2017`, in closed form.

    Parameters
    ----------
    in_channels : int
    width : float
        Width factor scaling the filters (64) and the hidden units (5000).

    Returns
    -------
    int
        430,357,576 for one input channel at full width.
    """
    f, u = _scaled(FILTERS, width), _scaled(UNITS, width)
    k3 = KERNEL ** 3
    flat = f * _flat_side() ** 3
    n_out = GRID_DIM ** 3
    return ((in_channels * k3 + 1) * f + 2 * (f * k3 + 1) * f
            + (flat + 1) * u + (u + 1) * n_out)


class Varley2017(CompletionNet):
    """Varley et al. 2017's conv3_dense2 network (module docstring), with logits out.

    Parameters
    ----------
    in_channels : int
        1 (merged occupancy, the paper) or 2 (depth and touch channels).
    width : float
        Scales the 64 filters and the 5000 hidden units (default 1.0, the full network of
        about 430 M parameters; smaller values only make tests and benchmarks affordable).
    """

    arch = "varley2017"
    #: the paper's schedule: 400 "epochs" of 100 random batches
    default_steps = 40_000

    def __init__(self, in_channels: int = 1, width: float = 1.0):
        super().__init__(in_channels)
        if not width > 0:
            raise InputError(f"width factor must be positive; got {width}")
        self.hparams = {"width": float(width)}
        f, u = _scaled(FILTERS, width), _scaled(UNITS, width)
        self.features = nn.Sequential(
            nn.Conv3d(in_channels, f, KERNEL), nn.ReLU(inplace=True),
            nn.Conv3d(f, f, KERNEL), nn.ReLU(inplace=True),
            nn.MaxPool3d(2),
            nn.Conv3d(f, f, KERNEL), nn.ReLU(inplace=True),
            nn.MaxPool3d(2),
            nn.Flatten(),
        )
        self.hidden = nn.Linear(f * _flat_side() ** 3, u)
        self.out = nn.Linear(u, GRID_DIM ** 3)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """The paper's initialisation: He-normal for the ReLU layers, Glorot-normal for the
        logistic output (He et al. 2015; Glorot and Bengio 2010), zero biases (Keras's)."""
        for m in list(self.features) + [self.hidden]:
            if isinstance(m, (nn.Conv3d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
                nn.init.zeros_(m.bias)
        nn.init.xavier_normal_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x):
        h = nn.functional.relu(self.hidden(self.features(x)))
        # Row-major reshape: unit i -> voxel unravel_index(i, (40, 40, 40)).
        return self.out(h).view(-1, GRID_DIM, GRID_DIM, GRID_DIM)
