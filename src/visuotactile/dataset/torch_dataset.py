"""A torch ``Dataset`` over a triplet file.

The packed grids of the chosen split are read into memory once (24 kB a view), and each
item is unpacked on the fly.  With ``touch_augment`` every access draws a fresh set of
Algorithm 1 touches from the ground truth, so a network sees new contacts each epoch
instead of memorising the ones stored in the file.  With ``mirror_augment`` every access
maps the view (input and truth together) by one of the grid's eight mirror symmetries
(:mod:`visuotactile.models.symmetry`), drawn at random: each stored view is eight views.
The ``"offsets"`` channel layout also reads the depth points' sub-voxel offsets that the
builder records (:mod:`visuotactile.models.inputs`).
"""
from __future__ import annotations

import numpy as np

from ..grid import unpack
from ..sensing.touch import algorithm1_indices
from ..models.inputs import check_input_spec, in_channels, make_input
from ..models.symmetry import SYMMETRIES, apply_symmetry
from .format import dense_offsets, open_dataset, read_config, read_offsets, split_rows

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
    seed : int
        Seed of the augmentations; item ``i`` at its ``k``-th access draws from
        ``(seed, i, k)``, so runs are reproducible.

    Notes
    -----
    Items are ``(x, y)``: ``x`` float32 ``[C, 40, 40, 40]`` and ``y`` float32 ``[40, 40, 40]``,
    as torch tensors.  ``len`` is the number of views in the split (possibly 0).
    """

    def __init__(self, path, split: str = "train", inputs: str = "depth+tactile",
                 channels: str = "merged", touch_augment: bool = False,
                 mirror_augment: bool = False, seed: int = 0):
        check_input_spec(inputs, channels)
        with open_dataset(path) as f:
            rows = split_rows(f, split)
            self.config = read_config(f)
            # h5py fancy indexing needs increasing indices; rows are sorted already.
            self._depth = f["views/depth"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self._tactile = f["views/tactile"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self._truth = f["views/truth"][rows] if len(rows) else np.zeros((0, 8000), np.uint8)
            self.mesh_index = f["views/mesh_index"][rows]
            self._offsets = read_offsets(f, rows) if channels == "offsets" else None
        self.rows = rows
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

    def _view(self, i: int):
        # (depth, tactile, truth, depth offsets or None), augmented
        depth, truth = unpack(self._depth[i]), unpack(self._truth[i])
        offsets = dense_offsets(depth, self._offsets[i]) if self._offsets is not None else None
        touch = self.touch_augment and "tactile" in self.inputs
        rng = None
        if touch or self.mirror_augment:
            rng = np.random.default_rng([self.seed, int(i), int(self._access[i])])
            self._access[i] += 1
        if touch:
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
        return depth, tactile, truth, offsets

    def __getitem__(self, i):
        import torch

        if not -len(self) <= i < len(self):
            raise IndexError(f"item {i} out of range for a split of {len(self)} views")
        i = int(i) % len(self)
        depth, tactile, truth, offsets = self._view(i)
        x = make_input(depth, tactile, self.inputs, self.channels, depth_offsets=offsets)
        return torch.from_numpy(x), torch.from_numpy(truth.astype(np.float32))
