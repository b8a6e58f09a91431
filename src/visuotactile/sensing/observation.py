"""What a robot has sensed of one object: a depth cloud and tactile contacts."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

__all__ = ["Observation"]


@dataclass
class Observation:
    """One view of an object, in the camera's optical frame (metres).

    Parameters
    ----------
    depth : (N, 3) float
        Points seen by the depth camera.
    tactile : (K, 3) float
        Contact points (may be empty).
    object_to_camera : (4, 4) float, optional
        Pose of the object's mesh frame in the camera frame, when known (simulation).
    meta : dict
        Free-form provenance (mesh name, view index, orientation).
    sweeps : tuple of HandSweep
        What the guarded moves that made the contacts swept, one per move in order (None
        for a move that never started; :mod:`visuotactile.sensing.free_space`); empty for
        touches of other kinds.
    """

    depth: np.ndarray
    tactile: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    object_to_camera: Optional[np.ndarray] = None
    meta: dict = field(default_factory=dict)
    sweeps: tuple = ()

    def free_space(self) -> list:
        """The sweeps of the moves that started (what :func:`carved_surface` takes)."""
        return [s for s in self.sweeps if s is not None]
