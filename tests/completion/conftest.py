"""Shared views for the completion tests: analytic shapes 1 m in front of the camera."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import trimesh

from visuotactile.grid import VoxelGrid
from visuotactile.sensing.camera import Camera, render_depth
from visuotactile.sensing.touch import algorithm1
from visuotactile.voxelize import solid_occupancy

#: sphere radius and centre (camera frame, metres)
RADIUS = 0.05
CENTRE = np.array([0.01, -0.02, 1.0])


@dataclass
class View:
    mesh: trimesh.Trimesh      # the true object, camera frame
    depth: np.ndarray          # rendered depth cloud
    tactile: np.ndarray        # Algorithm 1 touches
    grid: VoxelGrid
    truth: np.ndarray          # solid occupancy on grid


def make_view(mesh: trimesh.Trimesh, seed: int = 0) -> View:
    depth = render_depth(mesh, Camera())
    grid = VoxelGrid.from_points(depth)
    truth = solid_occupancy(mesh, grid)
    return View(mesh, depth, algorithm1(truth, grid, n=40, seed=seed), grid, truth)


@pytest.fixture(scope="session")
def sphere_view() -> View:
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=RADIUS)
    mesh.apply_translation(CENTRE)
    return make_view(mesh)


@pytest.fixture(scope="session")
def box_view() -> View:
    mesh = trimesh.creation.box(extents=(0.08, 0.05, 0.06))
    mesh.apply_transform(trimesh.transformations.euler_matrix(0.4, 0.5, 0.1))
    mesh.apply_translation([0.0, 0.0, 1.0])
    return make_view(mesh, seed=1)


class DilateBehind:
    """A stand-in network: the input's occupied voxels extended ``depth`` voxels along +z.

    Records the inputs it was given, so tests can check what the pipeline fed it.
    """

    def __init__(self, depth: int = 12, input_mode: str = "depth+tactile", channels: str = "merged"):
        self.depth = depth
        self.input_mode = input_mode
        self.channels = channels
        self.inputs = []

    def predict_proba(self, x):
        self.inputs.append(np.array(x))
        occ = np.asarray(x).max(axis=1) > 0.5              # (B, 40, 40, 40)
        out = occ.copy()
        for k in range(1, self.depth + 1):
            out[:, :, :, k:] |= occ[:, :, :, :-k]
        return out.astype(np.float32) * 0.9 + 0.05
