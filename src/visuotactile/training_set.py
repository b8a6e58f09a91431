"""A torch ``Dataset`` over a triplet file: stored views as network inputs, for training.

It sits above both the triplet files (:mod:`visuotactile.dataset`) and the networks' input
layouts (:mod:`visuotactile.models.inputs`), which it joins.

The packed grids of the chosen split are read into memory once (24 kB a view), and each
item is unpacked on the fly.  With ``touch_augment`` every access draws fresh touches, so a
network sees new contacts each epoch instead of memorising the ones stored in the file: a
fresh set of Algorithm 1 touches from the ground truth for a view touched by Algorithm 1,
and a random subset (0 to all) of the recorded guarded moves for a view touched by the
hand (:mod:`visuotactile.simulation`), so that the network learns from any number of moves.
With ``touch_drop`` a view loses all its touches at that rate: no touch is a valid input,
and a touch network must do as well as a depth network then.  With ``mirror_augment`` every access
maps the view (input and truth together) by one of the grid's eight mirror symmetries
(:mod:`visuotactile.models.symmetry`), drawn at random: each stored view is eight views.
The ``"offsets"`` channel layout also reads the depth points' sub-voxel offsets that the
builder records (:mod:`visuotactile.models.inputs`).
"""
from __future__ import annotations

import numpy as np

from .dataset.format import (dense_offsets, open_dataset, read_config, read_offsets,
                             read_touch_model, reading, split_rows)
from .errors import InputError
from .grid import VoxelGrid, unpack
from .models.inputs import OFFSET_LAYOUTS, check_input_spec, in_channels, make_input
from .models.symmetry import SYMMETRIES, apply_symmetry
from .sensing.touch import algorithm1_indices

__all__ = ["TripletDataset"]



class TripletDataset:
    """(input, target) pairs of one split of a triplet file.

    Parameters
    ----------
    path : str or Path
    split : {"train", "holdout_view", "holdout_mesh"}
    inputs : {"depth", "tactile", "depth+tactile"}
    channels : {"merged", "separate", "offsets"}
    touch_augment : bool
        Draw fresh touches (Algorithm 1 with the file's touch count) at every access instead
        of using the stored ones.
    mirror_augment : bool
        Map every item by a random symmetry of the grid (module docstring).
    touch_drop : float
        Probability that an item has no touch at all (only with ``touch_augment``).
    seed : int
        Seed of the augmentations.  An item asked for as ``ds[(i, key)]`` (what the trainer's
        batch sampler does, ``key`` being its step and slot) draws from ``(seed, i, *key)``,
        so a run is the same whatever the DataLoader workers and resumes; a plain ``ds[i]``
        at its ``k``-th access in this process draws from ``(seed, i, k)``.

    Notes
    -----
    Items are ``(x, y)``: ``x`` float32 ``[C, 40, 40, 40]`` and ``y`` float32 ``[40, 40, 40]``,
    as torch tensors.  ``len`` is the number of views in the split (possibly 0).
    """

    #: the trainer's sampler may ask for ``ds[(i, *key)]`` (see ``seed``)
    keyed_items = True

    def __init__(self, path, split: str = "train", inputs: str = "depth+tactile",
                 channels: str = "merged", touch_augment: bool = False,
                 mirror_augment: bool = False, seed: int = 0, touch_drop: float = 0.0):
        check_input_spec(inputs, channels)
        if not 0.0 <= float(touch_drop) <= 1.0:
            raise InputError(f"touch_drop must be a probability in [0, 1]; got {touch_drop}")
        with open_dataset(path) as f, reading(path):
            rows = split_rows(f, split)
            self.config = read_config(f)
            # h5py fancy indexing needs increasing indices; rows are sorted already.
            self._depth = f["views/depth"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self._tactile = f["views/tactile"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self._truth = f["views/truth"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self.mesh_index = f["views/mesh_index"][rows]
            self._offsets = (read_offsets(f, rows) if channels in OFFSET_LAYOUTS else None)
            self.touch_model, moves = read_touch_model(f, rows)
            self._hand = None
            if touch_augment and (self.touch_model == 1).any():
                # what redrawing a subset of the guarded moves needs: contacts, moves, grids
                self._hand = {"points": f["views/touch_points"][rows],
                              "moves": moves,
                              "center": f["views/grid_center"][rows],
                              "voxel_size": f["views/voxel_size"][rows]}
        self.rows = rows
        self.touch_drop = float(touch_drop)
        self.split, self.inputs, self.channels = split, inputs, channels
        self.touch_augment, self.mirror_augment, self.seed = touch_augment, mirror_augment, seed
        self.n_touches = int(self.config.get("touches", 40))
        self._access = np.zeros(len(rows), dtype=np.int64)

    @property
    def in_channels(self) -> int:
        return in_channels(self.channels)

    def __len__(self) -> int:
        return len(self.rows)

    def grids(self, i: int):
        """Unpacked (depth, tactile, truth) of item i, with augmentation applied to touch."""
        depth, tactile, truth, _ = self._view(i)
        return depth, tactile, truth

    def _view(self, i: int, key=None):
        # (depth, tactile, truth, depth offsets or None), augmented
        depth, truth = unpack(self._depth[i]), unpack(self._truth[i])
        offsets = dense_offsets(depth, self._offsets[i]) if self._offsets is not None else None
        touch = self.touch_augment and "tactile" in self.inputs
        rng = None
        if touch or self.mirror_augment:
            if key is None:
                key = (int(self._access[i]),)
                self._access[i] += 1
            rng = np.random.default_rng([self.seed, int(i), *(int(k) for k in key)])
        if touch and self.touch_model[i] == 1:
            tactile = self._hand_subset(i, rng)
        elif touch:
            idx = algorithm1_indices(truth, n=self.n_touches, seed=rng)
            tactile = np.zeros_like(truth)
            tactile[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        else:
            tactile = unpack(self._tactile[i])
        if self.mirror_augment:
            sym = SYMMETRIES[int(rng.integers(len(SYMMETRIES)))]
            depth, tactile, truth = (np.ascontiguousarray(apply_symmetry(g, sym))
                                     for g in (depth, tactile, truth))
            if offsets is not None:
                offsets = apply_symmetry(offsets, sym, vector_axis=0)
        # drawn last, so that runs without dropping draw as they did before it existed
        if touch and self.touch_drop > 0 and rng.random() < self.touch_drop:
            tactile = np.zeros_like(tactile)
        return depth, tactile, truth, offsets

    def _hand_subset(self, i: int, rng) -> np.ndarray:
        # the contacts of a random subset of the view's guarded moves, on the view's grid
        h = self._hand
        moves = h["moves"][i]
        made = np.unique(moves[moves >= 0])
        k = int(rng.integers(0, len(made) + 1))
        kept = rng.choice(made, size=k, replace=False) if k else made[:0]
        points = h["points"][i][np.isin(moves, kept)]
        grid = VoxelGrid(center=h["center"][i], voxel_size=float(h["voxel_size"][i]))
        return grid.voxelize(points)

    def __getitem__(self, i):
        import torch

        key = None
        if isinstance(i, tuple):
            i, key = i[0], tuple(i[1:])
        if not -len(self) <= i < len(self):
            raise IndexError(f"item {i} out of range for a split of {len(self)} views")
        i = int(i) % len(self)
        depth, tactile, truth, offsets = self._view(i, key)
        x = make_input(depth, tactile, self.inputs, self.channels, depth_offsets=offsets)
        return torch.from_numpy(x), torch.from_numpy(truth.astype(np.float32))
