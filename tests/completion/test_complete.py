"""The one interface: registry, input checks, frames, timings."""
import numpy as np
import pytest
import trimesh

from visuotactile.completion import METHODS, Completion, complete, register
from visuotactile.completion.base import MIN_DEPTH_POINTS
from visuotactile.errors import InputError


def test_every_paper_method_is_registered():
    assert {"cnn", "depth-cnn", "partial", "convex-hull", "gpis"} <= set(METHODS)


def test_register_rejects_a_second_method_under_one_name():
    with pytest.raises(ValueError, match="twice"):
        register("partial")(lambda *a: None)


def test_result_carries_mesh_grid_occupancy_and_timings(sphere_view):
    c = complete(sphere_view.depth, sphere_view.tactile, method="partial")
    assert isinstance(c, Completion)
    assert c.method == "partial"
    assert isinstance(c.mesh, trimesh.Trimesh) and len(c.mesh.faces) > 0
    assert c.grid.to_dict() == sphere_view.grid.to_dict()
    assert c.occupancy.shape == (40, 40, 40) and c.occupancy.dtype == bool
    assert c.probabilities is None
    assert {"validate", "voxelize", "marching_cubes", "smooth", "total"} <= set(c.timings)
    assert c.timings["total"] >= sum(v for k, v in c.timings.items() if k != "total") * 0.99
    assert c.warnings == []


def test_unknown_method_and_option_are_input_errors(sphere_view):
    with pytest.raises(InputError, match="unknown completion method 'magic'"):
        complete(sphere_view.depth, method="magic")
    with pytest.raises(InputError, match="no option 'model'"):
        complete(sphere_view.depth, method="partial", model="cnn")


@pytest.mark.parametrize("n", [0, 1, MIN_DEPTH_POINTS - 1])
def test_too_few_points_is_an_input_error(sphere_view, n):
    with pytest.raises(InputError, match=f"depth cloud has {n} finite points; need at least 10"):
        complete(sphere_view.depth[:n], method="partial")


def test_all_nan_cloud_counts_no_finite_points():
    with pytest.raises(InputError, match="has 0 finite points"):
        complete(np.full((50, 3), np.nan), method="partial")


def test_non_finite_rows_are_dropped_with_a_warning(sphere_view):
    depth = sphere_view.depth.copy()
    depth[:7, 1] = np.nan
    depth[7:10, 2] = np.inf
    c = complete(depth, method="partial")
    assert c.warnings == [f"dropped 10 of {len(depth)} depth points that are not finite"]
    ref = complete(sphere_view.depth[10:], method="partial")
    np.testing.assert_allclose(c.mesh.vertices, ref.mesh.vertices)


def test_cloud_in_millimetres_is_refused(sphere_view):
    with pytest.raises(InputError, match="millimetres"):
        complete(sphere_view.depth * 1000.0, method="partial")


def test_points_behind_the_camera_are_refused(sphere_view):
    with pytest.raises(InputError, match="behind the camera"):
        complete(sphere_view.depth - [0, 0, 2.0], method="partial")


def test_bad_shapes_are_refused():
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        complete(np.zeros((20, 2)) + 1.0, method="partial")
    with pytest.raises(InputError, match="numbers"):
        complete([["a", "b", "c"]] * 20, method="partial")


def test_touches_outside_the_grid(sphere_view):
    far = sphere_view.tactile + [0.0, 0.0, 1.0]
    with pytest.raises(InputError, match=f"all {len(far)} tactile points lie outside"):
        complete(sphere_view.depth, far, method="partial")
    some = np.vstack([sphere_view.tactile, far[:3]])
    c = complete(sphere_view.depth, some, method="partial")
    assert c.warnings == [f"dropped 3 of {len(some)} tactile points outside the grid"]


def test_no_touches_equals_an_empty_touch_cloud(sphere_view):
    a = complete(sphere_view.depth, None, method="convex-hull")
    b = complete(sphere_view.depth, np.zeros((0, 3)), method="convex-hull")
    np.testing.assert_array_equal(a.occupancy, b.occupancy)


def test_camera_pose_returns_the_mesh_in_the_input_frame(sphere_view):
    # the clouds given in a world frame in which the camera sits at `pose`
    pose = trimesh.transformations.euler_matrix(0.3, -1.1, 2.0)
    pose[:3, 3] = [0.4, -0.2, 1.5]
    to_world = lambda p: p @ pose[:3, :3].T + pose[:3, 3]  # noqa: E731
    in_cam = complete(sphere_view.depth, sphere_view.tactile, method="partial")
    in_world = complete(to_world(sphere_view.depth), to_world(sphere_view.tactile),
                        method="partial", camera_pose=pose)
    np.testing.assert_allclose(in_world.mesh.vertices, to_world(in_cam.mesh.vertices), atol=1e-9)
    with pytest.raises(InputError, match="4x4"):
        complete(sphere_view.depth, method="partial", camera_pose=np.eye(3))


def test_the_hands_sweeps_carve_the_touch_network_in_any_frame(sphere_view, tmp_path, capsys):
    import json

    from visuotactile.cli import main
    from visuotactile.sensing.free_space import free_space_distance
    from visuotactile.sensing.guarded_touch import guarded_moves

    v = sphere_view
    touches, _, sweeps = guarded_moves(v.mesh, n_moves=6, seed=4, return_sweeps=True)
    plain = complete(v.depth, touches, method="cnn")
    carved = complete(v.depth, touches, method="cnn", sweeps=sweeps)
    assert not np.array_equal(plain.mesh.vertices, carved.mesh.vertices)
    h = v.grid.voxel_size / 2
    assert free_space_distance(sweeps, carved.mesh.vertices).min() > -h
    # in a world frame, the sweeps move with the clouds
    pose = trimesh.transformations.euler_matrix(0.3, -1.1, 2.0)
    pose[:3, 3] = [0.4, -0.2, 1.5]
    to_world = lambda p: p @ pose[:3, :3].T + pose[:3, 3]  # noqa: E731
    in_world = complete(to_world(v.depth), to_world(touches), method="cnn", camera_pose=pose,
                        sweeps=[s.transformed(pose) for s in sweeps])
    np.testing.assert_allclose(in_world.mesh.vertices, to_world(carved.mesh.vertices), atol=1e-6)
    # a method that does not use them says so; a wrong object is refused
    other = complete(v.depth, touches, method="depth-cnn", sweeps=sweeps)
    assert any("sweeps" in w for w in other.warnings)
    with pytest.raises(InputError, match="HandSweep"):
        complete(v.depth, touches, method="cnn", sweeps=[np.eye(4)])
    # the command line reads them from JSON, and says what is wrong with a bad file
    depth, tact, sw = tmp_path / "d.npy", tmp_path / "t.npy", tmp_path / "sweeps.json"
    np.save(depth, v.depth)
    np.save(tact, touches)
    sw.write_text(json.dumps([s.to_dict() for s in sweeps]))
    out = tmp_path / "m.ply"
    assert main(["complete", "--depth", str(depth), "--tactile", str(tact), "--sweeps", str(sw),
                 "--out", str(out)]) == 0
    np.testing.assert_allclose(trimesh.load(out).vertices, carved.mesh.vertices, atol=1e-5)
    sw.write_text(json.dumps([{"start_pose": np.eye(4).tolist()}]))
    assert main(["complete", "--depth", str(depth), "--sweeps", str(sw),
                 "--out", str(tmp_path / "n.ply")]) == 2
    assert "sweep 0" in capsys.readouterr().err and not (tmp_path / "n.ply").exists()
