"""VTNet: the project's own completion network, a 3D U-Net with a transformer bottleneck.

Designed to beat Varley et al. 2017's conv3_dense2 (:mod:`.varley2017`) where this project
runs: two CPU cores. That network spends 23 GFLOP and 430 M parameters per grid, nearly all in
one dense layer that maps a 5000-unit code to 64,000 voxels; on two cores it trains at about
3 grids a second, so the paper's 40,000 steps of 32 would take four and a half days. VTNet
(about 1 M parameters and 1.7 GFLOP per grid; ``benchmarks/bench_models.py``) keeps what
makes it work, a *global* view of the scene (a touch on the back of an object must be able to
change the whole completion: Watkins-Valls et al. 2019, Sec. I), and replaces the rest:

- it downsamples at once (a strided 4^3 convolution takes 40^3 to 20^3), so no wide feature
  map ever lives at full resolution, where 3D convolutions are costliest;
- two more strided convolutions reach 5^3; there, a small transformer encoder lets each of
  the 125 cells attend to all others (Vaswani et al. 2017), the global context that the dense
  layers gave the original at a fraction of the cost;
- transposed convolutions climb back to 20^3 with additive skip connections from the encoder
  (Ronneberger et al. 2015, "U-Net"; Cicek et al. 2016, "3D U-Net"), so the observed
  surface, which the truth always contains, is passed through rather than re-learned;
- the last step to 40^3 is a sub-voxel ("pixel shuffle") layer (Shi et al. 2016, "Real-time
  single image and video super-resolution using an efficient sub-pixel convolutional
  neural network"): each 20^3 cell predicts the logits of its 2^3 children with a
  1^3 convolution. The cell's features already see its children through the stride-2 stem,
  so nothing is lost, and no feature map is ever computed at 40^3: convolutions with one or
  a few channels at 40^3 were the slowest layers of every variant timed, forward and back;
- the raw input reaches the last two layers at full resolution, folded into the 20^3 cells
  ("space to depth", the inverse of the sub-voxel layer): a cell sees exactly which of its
  children were seen or touched. Through the stem alone that fact is blurred by every layer
  on the way, and the completions of the geometric shapes (Section IV) spent a sixth of
  their errors on voxels the depth image had observed;
- optionally (``refine``) more residual 3^3 convolutions at 10^3 and 20^3 (He et al. 2016,
  "Deep residual learning for image recognition"): without them the decoder has one
  convolution per level, and what is left of the geometric shapes' errors is the position,
  to a fraction of a voxel, of occluded slanted faces. One block at each level, on the
  hypotheses set at width 0.5 (1000 steps, bf16, same seed): holdout-mesh Jaccard 0.941
  against 0.938, cross-entropy 0.0196 against 0.0232; giving those layers each cell's
  position as three more channels (CoordConv; Liu et al. 2018) did not help (0.938). At
  width 2 the block costs a quarter more time per step, and 5000 steps with it (6,144 s)
  matched 6000 without it (6,093 s): 0.978 on holdout meshes either way. It is therefore
  off by default;
- a learned per-voxel logit offset, started at the training data's mean occupancy, gives it
  what the original's per-voxel output layer had for free: the grid is centred on the
  object, so how likely a voxel is to be full depends on where it is.

Batch normalisation (Ioffe and Szegedy 2015) lets it train fast, with Adam at 1e-3 rather
than the paper's 1e-4 (:attr:`VTNet.default_lr`). Channel counts are multiples of 16 at
``width=1``: oneDNN's blocked 3D convolution kernels, which PyTorch uses on CPU, fall back to
a path several times slower for 8 channels.
"""
from __future__ import annotations

import math

import torch
from torch import nn

from ..errors import InputError
from ..grid import GRID_DIM
from .base import CompletionNet

__all__ = ["VTNet"]

#: channels at 20^3, 10^3 and 5^3 for width 1
BASE_CHANNELS = (32, 64, 128)
#: the occupancy the output starts at before the trainer reads the data's own
#: (:meth:`VTNet.init_output_prior`); grids are mostly empty, and starting the logits near the
#: data's mean rather than at p = 0.5 spares the first steps from unlearning a wrong prior
#: (Lin et al. 2017, "Focal loss for dense object detection", Sec. 4.1)
PRIOR_OCCUPANCY = 0.1


def _conv(cin: int, cout: int, kernel: int = 3, stride: int = 1) -> nn.Sequential:
    # padding 1 keeps a 3^3 convolution's size, and halves it exactly at stride 2 for 3^3 and
    # 4^3 kernels on even sides (40 -> 20 -> 10 -> 5)
    return nn.Sequential(nn.Conv3d(cin, cout, kernel, stride=stride, padding=1, bias=False),
                         nn.BatchNorm3d(cout), nn.ReLU(inplace=True))


def _up(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose3d(cin, cout, 2, stride=2, bias=False),
                         nn.BatchNorm3d(cout), nn.ReLU(inplace=True))


def _fold(x: torch.Tensor) -> torch.Tensor:
    """[B, C, 2n, 2n, 2n] -> [B, 8C, n, n, n]: the inverse of :func:`_shuffle_up` per channel."""
    b, c, m, _, _ = x.shape
    n = m // 2
    x = x.view(b, c, n, 2, n, 2, n, 2).permute(0, 1, 3, 5, 7, 2, 4, 6)
    return x.reshape(b, 8 * c, n, n, n)


def _shuffle_up(h: torch.Tensor) -> torch.Tensor:
    """[B, 8, n, n, n] child logits -> [B, 2n, 2n, 2n]; channel 4i + 2j + k is child (i, j, k)."""
    b, _, n, _, _ = h.shape
    h = h.view(b, 2, 2, 2, n, n, n).permute(0, 4, 1, 5, 2, 6, 3)
    return h.reshape(b, 2 * n, 2 * n, 2 * n)


class VTNet(CompletionNet):
    """3D encoder-decoder with a transformer over the 5^3 bottleneck (module docstring).

    Parameters
    ----------
    in_channels : int
        1 (merged occupancy), 2 (depth and touch channels) or 4 (merged occupancy and
        the depth points' sub-voxel offsets); see :mod:`visuotactile.models.inputs`.
    width : float
        Scales every channel count (default 1.0).
    layers : int
        Transformer encoder layers at the bottleneck (0 disables global attention, for
        ablations).
    heads : int
        Attention heads; must divide the bottleneck channels.
    prior : bool
        Add a learned per-voxel logit offset, initialised from the training data
        (:meth:`init_output_prior`). Networks saved before it existed have none.
    skip : bool
        Feed the full-resolution input to the last decoder layer and the output layer
        (module docstring). Networks saved before it existed have none.
    refine : int
        Extra residual 3^3 convolutions at each of the decoder's 10^3 and 20^3 levels
        (default 0). Networks saved before it existed have none.
    """

    arch = "vtnet"
    default_steps = 6_000
    #: Its convolutions feed batch norm, which makes their output blind to their weights'
    #: scale; Adam moves each weight by about the learning rate per step, so the relative
    #: step is lr / |w| and the paper's 1e-4, chosen for a network without normalisation,
    #: crawls here. Holdout-mesh Jaccard after 300 steps on 3600 procedural views (merged
    #: input): 0.37 at 1e-4, 0.73 at 1e-3 (with the prior map, which alone took step 50
    #: from 0.19 to 0.34 at 1e-4).
    default_lr = 1e-3

    #: values of hyper-parameters added after networks were shipped, for checkpoints that
    #: predate them (the networks were built without the feature)
    added_hparams = {"prior": False, "skip": False, "refine": 0}

    def __init__(self, in_channels: int = 1, width: float = 1.0, layers: int = 2, heads: int = 4,
                 prior: bool = True, skip: bool = True, refine: int = 0):
        super().__init__(in_channels)
        if not width > 0:
            raise InputError(f"width factor must be positive; got {width}")
        c1, c2, c3 = (max(heads, int(round(c * width))) for c in BASE_CHANNELS)
        c3 = int(math.ceil(c3 / heads) * heads)  # attention needs heads | channels
        if layers < 0 or heads < 1:
            raise InputError(f"need layers >= 0 and heads >= 1; got layers={layers}, heads={heads}")
        if refine < 0 or refine != int(refine):
            raise InputError(f"refine must be a whole number >= 0; got {refine}")
        self.hparams = {"width": float(width), "layers": int(layers), "heads": int(heads),
                        "prior": bool(prior), "skip": bool(skip), "refine": int(refine)}
        cells = (GRID_DIM // 8) ** 3

        self.stem = _conv(in_channels, c1, kernel=4, stride=2)       # 40 -> 20
        self.enc1 = _conv(c1, c1)
        self.down2 = _conv(c1, c2, stride=2)                         # 20 -> 10
        self.enc2 = _conv(c2, c2)
        self.down3 = _conv(c2, c3, stride=2)                         # 10 -> 5
        self.position = nn.Parameter(torch.zeros(1, cells, c3))
        layer = nn.TransformerEncoderLayer(c3, heads, dim_feedforward=2 * c3, dropout=0.0,
                                           batch_first=True, norm_first=True)
        self.context = (nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
                        if layers else nn.Identity())
        self.up2 = _up(c3, c2)                                        # 5 -> 10
        self.dec2 = _conv(c2, c2)
        self.refine2 = nn.ModuleList(_conv(c2, c2) for _ in range(int(refine)))
        self.up1 = _up(c2, c1)                                        # 10 -> 20
        fine = 8 * in_channels if skip else 0                         # input folded to 20^3
        self.skip = bool(skip)
        self.dec1 = _conv(c1 + fine, c1)
        self.refine1 = nn.ModuleList(_conv(c1 + fine, c1) for _ in range(int(refine)))
        self.head = nn.Conv3d(c1 + fine, 8, 1)                        # 20 -> 40, 2^3 children
        # A per-voxel logit offset: the grid is centred on the object (docs/architecture.md, section 2),
        # so where occupancy is likely depends on the voxel, which convolutions alone (shift
        # invariant) cannot express but Varley et al.'s per-voxel output layer can.
        self.prior = nn.Parameter(torch.zeros((GRID_DIM,) * 3)) if prior else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """He-normal convolutions, small position embeddings, output bias at the prior."""
        for m in self.modules():
            if isinstance(m, (nn.Conv3d, nn.ConvTranspose3d)):
                nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        nn.init.normal_(self.position, std=0.02)
        nn.init.xavier_normal_(self.head.weight)
        logit = math.log(PRIOR_OCCUPANCY / (1 - PRIOR_OCCUPANCY))
        if self.prior is None:
            nn.init.constant_(self.head.bias, logit)
        else:
            nn.init.zeros_(self.head.bias)
            nn.init.constant_(self.prior, logit)

    #: more attention layers at the bottleneck can start from a trained network with fewer
    #: (:meth:`grow_from`). Not ``refine``: its block ends in a ReLU, so a block that adds
    #: nothing (zero scale and shift) also passes no gradient, and would never learn.
    growable_hparams = ("layers",)

    @torch.no_grad()
    def grow_from(self, smaller: "VTNet") -> list:
        """Start this network from a trained one with fewer attention layers.

        The shared weights are copied. A new attention layer starts as an identity: its
        residual branches' output projections (the attention's and the feed-forward's)
        are zero, and with the pre-norm layers used here (``norm_first``) the layer then
        passes its input through unchanged, while the gradient still reaches those
        projections (the zero-initialised residual branch of Goyal et al. 2017, "Accurate,
        large minibatch SGD"). The grown network's output equals the smaller one's until
        training moves them (Chen, Goodfellow and Shlens 2016, "Net2Net: accelerating
        learning via knowledge transfer"). New layers go after the trained ones, so the
        position embeddings and the layers that read them are unchanged.

        Parameters
        ----------
        smaller : VTNet
            Trained weights of the same width, inputs and options, with no more ``layers``
            than this network.

        Returns
        -------
        list of str
            What grew, e.g. ``["layers 2 -> 4"]``.

        Examples
        --------
        >>> small, big = VTNet(in_channels=2, width=0.25), VTNet(in_channels=2, width=0.25, layers=3)
        >>> big.grow_from(small.eval())
        ['layers 2 -> 3']
        >>> x = torch.rand(1, 2, 40, 40, 40)
        >>> bool(torch.allclose(big.eval()(x), small(x), atol=1e-5))
        True
        """
        if type(smaller) is not type(self) or smaller.in_channels != self.in_channels:
            raise InputError(f"grow_from needs a {type(self).__name__} with "
                             f"{self.in_channels} input channels")
        mine, theirs = dict(self.hparams), dict(smaller.hparams)
        fixed = {k: (theirs.get(k), v) for k, v in mine.items()
                 if k not in self.growable_hparams and theirs.get(k) != v}
        if fixed:
            raise InputError("grow_from: the networks differ in "
                             + ", ".join(f"{k} ({a} against {b})" for k, (a, b) in fixed.items())
                             + f"; only {' and '.join(self.growable_hparams)} may grow")
        shrunk = [k for k in self.growable_hparams if theirs[k] > mine[k]]
        if shrunk:
            raise InputError(f"grow_from: these weights have more {', '.join(shrunk)} than "
                             "this network; a network can grow, not shrink")
        own = self.state_dict()
        for name, value in smaller.state_dict().items():
            own[name].copy_(value)        # every shared name has the same shape
        if mine["layers"] > theirs["layers"]:
            for layer in list(self.context.layers)[theirs["layers"]:]:
                for proj in (layer.self_attn.out_proj, layer.linear2):
                    nn.init.zeros_(proj.weight)
                    nn.init.zeros_(proj.bias)
        return [f"{k} {theirs[k]} -> {mine[k]}" for k in self.growable_hparams
                if mine[k] != theirs[k]]

    @torch.no_grad()
    def init_output_prior(self, occupancy: torch.Tensor) -> None:
        """Start the per-voxel offset at the logit of the training data's mean occupancy.

        A data-dependent initialisation (Kraehenbuehl et al. 2016, "Data-dependent
        initializations of convolutional neural networks"): Adam moves a parameter by about
        the learning rate per step, so at the paper's 1e-4 a voxel's offset would need
        thousands of steps to travel the few units of logit between the empty fringe and
        the always-occupied centre; read off the data, it starts there.
        """
        p = occupancy.to(self.head.bias).clamp(0.01, 0.99)
        if self.prior is None:  # one offset for all voxels: the overall mean
            p = p.mean().expand_as(self.head.bias)
            self.head.bias.copy_(torch.log(p / (1 - p)))
        else:
            self.prior.copy_(torch.log(p / (1 - p)))

    def forward(self, x):
        s1 = self.enc1(self.stem(x))
        s2 = self.enc2(self.down2(s1))
        h = self.down3(s2)
        b, c, *cells = h.shape
        tokens = h.flatten(2).transpose(1, 2) + self.position
        h = self.context(tokens).transpose(1, 2).reshape(b, c, *cells)
        h = self.dec2(self.up2(h) + s2)
        for block in self.refine2:      # residual: each block adds a correction
            h = h + block(h)
        h = self.up1(h) + s1
        extra = [_fold(x)] if self.skip else []
        h = self.dec1(torch.cat([h, *extra], 1))
        for block in self.refine1:
            h = h + block(torch.cat([h, *extra], 1))
        out = _shuffle_up(self.head(torch.cat([h, *extra], 1)))
        return out if self.prior is None else out + self.prior
