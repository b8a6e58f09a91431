"""``visuotactile grasp plan``: ranked grasps on the completion of a user's cloud."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.completion import Completion, complete
from visuotactile.errors import InputError
from visuotactile.grasping import JOINT_NAMES, plan_grasps_for
from visuotactile.grasping.plan import contact_confidence
from visuotactile.grid import VoxelGrid
from visuotactile.sensing.camera import render_depth

#: a camera-to-world pose: the camera 1 m up, looking 40 degrees down, turned about z
POSE = (trimesh.transformations.translation_matrix([0.3, -0.2, 1.0])
        @ trimesh.transformations.euler_matrix(0.3, -0.4, 2.0))


def _box():
    box = trimesh.creation.box((0.06, 0.08, 0.1))
    box.apply_transform(trimesh.transformations.euler_matrix(0.5, 0.6, 0.2))
    return box.apply_translation([0.0, 0.0, 0.8])       # three faces face the camera


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    np.save(d / "depth.npy", render_depth(_box()))
    np.savetxt(d / "pose.txt", POSE)
    return d


def plan(capsys, *argv):
    rc = main(["grasp", "plan", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def planned(files):
    """The camera-frame and the world-frame plans of the same cloud (convex hull)."""
    out = {}
    for frame, extra in (("camera", []), ("world", ["--camera-pose", files / "pose.txt"])):
        argv = ["grasp", "plan", "--depth", files / "depth.npy", "--method", "convex-hull",
                "--grasps", "3", "--directions", "2", "--out", files / f"{frame}.json",
                "--mesh", files / f"{frame}.ply", *extra]
        assert main([str(a) for a in argv]) == 0
        out[frame] = (json.loads((files / f"{frame}.json").read_text()),
                      trimesh.load(files / f"{frame}.ply"))
    return out


def test_the_json_has_ranked_grasps_with_rigid_poses_and_seven_joints(planned):
    data, mesh = planned["camera"]
    assert data["method"] == "convex-hull" and data["frame"] == "camera"
    assert data["joint_names"] == list(JOINT_NAMES)
    grasps = data["grasps"]
    assert [g["rank"] for g in grasps] == [0, 1, 2]
    energies = [g["quality"]["energy"] for g in grasps]
    assert energies == sorted(energies)
    assert grasps[0]["quality"]["force_closure"] and grasps[0]["quality"]["epsilon"] > 0
    for g in grasps:
        T = np.array(g["pose"])
        assert T.shape == (4, 4)
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
        np.testing.assert_allclose(T[3], [0, 0, 0, 1])
        np.testing.assert_allclose(g["approach"], T[:3, 2])
        # without a table the palm holds still where the approach ended
        assert g["closing"] == "palm_fixed"
        assert list(g["joints"]) == list(JOINT_NAMES)
        assert 0.0 <= g["joints"]["spread"] <= np.pi
        assert g["confidence"] is None                  # the hull has no network
        q = g["quality"]
        assert q["energy"] == pytest.approx(-(30 * q["volume"] + 100 * q["epsilon"]))
        # the contacts lie on the mesh written beside the grasps, and the palm faces them
        contacts = np.array(g["contacts"])
        assert len(contacts) >= 2
        _, dist, _ = trimesh.proximity.closest_point(mesh, contacts)
        assert dist.max() < 1e-3
        to_object = mesh.centroid - T[:3, 3]
        assert np.dot(to_object, T[:3, 2]) > 0
    assert data["timings_s"]["completion"] > 0 and data["timings_s"]["plan"] > 0


def test_a_camera_pose_moves_the_grasps_and_the_mesh_into_the_world(planned):
    cam, cam_mesh = planned["camera"]
    world, world_mesh = planned["world"]
    assert world["frame"] == "world"
    np.testing.assert_allclose(world["inputs"]["camera_pose_matrix"], POSE)
    for gc, gw in zip(cam["grasps"], world["grasps"], strict=True):
        np.testing.assert_allclose(gw["pose"], POSE @ np.array(gc["pose"]), atol=1e-9)
        np.testing.assert_allclose(gw["approach"], POSE[:3, :3] @ np.array(gc["approach"]),
                                   atol=1e-9)
        np.testing.assert_allclose(gw["contacts"],
                                   trimesh.transform_points(np.array(gc["contacts"]), POSE),
                                   atol=1e-9)
        assert gw["joints"] == gc["joints"]
    np.testing.assert_allclose(world_mesh.vertices,
                               trimesh.transform_points(cam_mesh.vertices, POSE), atol=1e-6)


def test_confidence_is_the_probability_at_the_contacts():
    grid = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
    x = grid.centers()[..., 0]
    # a probability linear in x: trilinear interpolation reads it back exactly between
    # voxel centres, and the border clamps it
    probs = np.clip(0.5 + 10.0 * x, 0, 1).astype(np.float32)
    c = Completion(mesh=trimesh.creation.box((0.05,) * 3), method="cnn", grid=grid,
                   probabilities=probs)
    points = np.array([[0.0123, 0.0, 0.0], [-0.02, 0.03, 0.01]])
    expected = np.mean([0.5 + 10.0 * 0.0123, 0.5 + 10.0 * -0.02])
    assert contact_confidence(c, points) == pytest.approx(expected, abs=1e-6)
    assert contact_confidence(c, [[5.0, 0.0, 0.0]]) == pytest.approx(1.0)   # past the grid
    assert contact_confidence(c, np.zeros((0, 3))) is None
    assert contact_confidence(Completion(mesh=c.mesh, method="partial", grid=grid),
                              points) is None


def test_cnn_grasps_carry_a_confidence_between_0_and_1():
    grasps = plan_grasps_for(complete(render_depth(_box()), method="cnn"), n=2, directions=1)
    assert len(grasps) == 2
    for g in grasps:
        assert 0.0 <= g.confidence <= 1.0
    # the network is sure of a box face it saw: most of the contacts are well inside
    assert max(g.confidence for g in grasps) > 0.6


def test_bad_numbers_are_refused_in_python():
    c = complete(render_depth(_box()), method="convex-hull")
    with pytest.raises(InputError, match="at least 1 grasp"):
        plan_grasps_for(c, n=0)
    with pytest.raises(InputError, match="rigid"):
        plan_grasps_for(c, n=1, directions=1, camera_pose=np.diag([1.0, 2.0, 1.0, 1.0]))


@pytest.mark.parametrize("bad, message", [
    (["--grasps", "0"], "--grasps"),
    (["--directions", "0"], "--directions"),
    (["--out", "{d}/g.ply"], "expected a .json"),
    (["--mesh", "{d}/m.xyz"], "unknown mesh extension"),
    (["--camera-pose", "{d}/g.json"], "is also the input --camera-pose"),
    (["--mesh", "{d}/depth.npy"], "unknown mesh extension"),
    (["--depth", "{d}/missing.npy"], "missing.npy"),
    (["--camera-pose", "{d}/depth.npy"], "4 x 4"),
    (["--method", "nonsense"], "nonsense"),
])
def test_bad_flags_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, bad, message):
    np.save(tmp_path / "depth.npy", render_depth(_box()))
    argv = {"--depth": str(tmp_path / "depth.npy"), "--out": str(tmp_path / "g.json"),
            "--method": "convex-hull", "--directions": "1", "--grasps": "1"}
    argv[bad[0]] = bad[1].format(d=tmp_path)
    rc, out, err = plan(capsys, *[v for kv in argv.items() for v in kv])
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["depth.npy"]


def test_an_empty_completion_exits_1_and_writes_nothing(tmp_path, capsys):
    # one face of an unrotated box, seen head on: a flat cloud has no hull
    box = trimesh.creation.box((0.06, 0.08, 0.1)).apply_translation([0.0, 0.0, 0.8])
    np.save(tmp_path / "depth.npy", render_depth(box))
    rc, out, err = plan(capsys, "--depth", tmp_path / "depth.npy", "--method", "convex-hull",
                        "--out", tmp_path / "g.json", "--mesh", tmp_path / "m.ply")
    assert rc == 1 and "empty" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["depth.npy"]
