import numpy as np
import trimesh

from visuotactile.grid import VoxelGrid
from visuotactile.sensing.camera import Camera, object_pose, render_depth
from visuotactile.sensing.touch import algorithm1, algorithm1_indices
from visuotactile.voxelize import solid_occupancy


def test_touches_lie_on_the_back_surface_of_a_box():
    cam = Camera()
    # 5 cm deep: the grid only reaches 22 voxels (0.69 x the 10 cm face) behind the face's
    # centre, so a deeper box would be cut off by the paper's grid convention.
    box = trimesh.creation.box((0.1, 0.1, 0.05))
    pose = object_pose((0, 0, 0), cam)
    pts = render_depth(box, cam, pose=pose)
    grid = VoxelGrid.from_points(pts)
    posed = box.copy()
    posed.apply_transform(pose)
    truth = solid_occupancy(posed, grid)
    touch = algorithm1(truth, grid, n=200, seed=0)
    assert len(touch) > 50                    # the box covers a good part of the columns
    # The back face is at z = 1.025; contacts are centres of the voxels it passes through.
    assert np.all(np.abs(touch[:, 2] - 1.025) <= grid.voxel_size)
    assert np.all(np.abs(touch[:, :2]) <= 0.05 + grid.voxel_size)


def test_algorithm1_is_seeded_and_misses_give_no_contact():
    truth = np.zeros((40, 40, 40), dtype=bool)
    truth[10:20, 10:20, 5:15] = True
    a = algorithm1_indices(truth, n=40, seed=7)
    assert np.array_equal(a, algorithm1_indices(truth, n=40, seed=7))
    assert len(a) < 40 and np.all(a[:, 2] == 14)
    assert len(algorithm1_indices(np.zeros((40, 40, 40), bool), n=40, seed=0)) == 0
