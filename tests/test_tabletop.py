"""Table-top scenes: made as a robot sees them, segmented back to the object, completed."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.depth_image import cloud_from_depth_image
from visuotactile.errors import InputError
from visuotactile.segmentation import segment_scene
from visuotactile.tabletop import (TABLE_THICKNESS, camera_looking_at, read_camera_pose,
                                   table_scene, write_table_scene)


@pytest.fixture(scope="module")
def scene():
    can = trimesh.creation.cylinder(radius=0.035, height=0.11, sections=48)
    return table_scene(can, seed=4, name="can")


def test_the_object_rests_on_the_table_and_the_camera_looks_down_at_it(scene):
    assert scene.object_mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    pose = scene.camera_pose
    forward, position = pose[:3, 2], pose[:3, 3]
    elevation = np.degrees(np.arcsin(-forward[2]))
    assert 20.0 <= elevation <= 60.0 and elevation == pytest.approx(scene.meta["elevation_deg"])
    target = scene.object_mesh.bounds.mean(axis=0)
    assert 0.5 <= np.linalg.norm(position - target) <= 1.2
    # the optical frame's +y points down: the image's rows run down the world
    assert pose[2, 1] < 0
    assert scene.object_mask.sum() > 500 and np.isfinite(scene.depth).sum() > scene.object_mask.sum()
    for d in scene.distractors:   # standing on the table, apart from the object
        assert d.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
        assert not (d.bounds[0, :2] < scene.object_mesh.bounds[1, :2]).all() or \
            not (d.bounds[1, :2] > scene.object_mesh.bounds[0, :2]).all()


def test_segmentation_finds_the_table_and_the_object(scene):
    K = scene.camera.image_intrinsics()
    pts, px = cloud_from_depth_image(scene.depth, K, return_pixels=True)
    seg = segment_scene(pts, px, scene.depth.shape)
    truth = scene.object_mask[px[:, 0], px[:, 1]]
    precision = (seg.object_mask & truth).sum() / seg.object_mask.sum()
    recall = (seg.object_mask & truth).sum() / truth.sum()
    assert precision > 0.99 and recall > 0.9, (precision, recall)
    # the plane is the table top, in the camera frame
    world_normal = scene.camera_pose[:3, :3] @ seg.plane[:3]
    assert world_normal[2] > 0.999
    assert seg.n_clusters == 1 + len(scene.distractors)
    # choosing another object by its pixel
    other = np.flatnonzero((seg.labels >= 0) & ~seg.object_mask)
    v, u = px[other[len(other) // 2]]
    picked = segment_scene(pts, px, scene.depth.shape, pixel=(u, v))
    assert not (picked.object_mask & seg.object_mask).any()


def test_bad_scenes_get_one_clear_error(scene):
    K = scene.camera.image_intrinsics()
    pts, px = cloud_from_depth_image(scene.depth, K, return_pixels=True)
    seg = segment_scene(pts, px, scene.depth.shape)
    with pytest.raises(InputError, match="no support plane"):
        segment_scene(np.random.default_rng(0).normal(size=(3000, 3)) * [0.2, 0.2, 0.2] + [0, 0, 1])
    table_only = pts[seg.labels < 0]
    with pytest.raises(InputError, match="nothing stands on the table|no cluster"):
        segment_scene(table_only)
    with pytest.raises(InputError, match="no object stands at pixel"):
        segment_scene(pts, px, scene.depth.shape, pixel=(2, 2))
    # the object cut by the border: keep only the image's left part up to its middle
    cols = px[seg.object_mask, 1]
    cut = px[:, 1] < int(np.median(cols))
    with pytest.raises(InputError, match="cut by the image border"):
        segment_scene(pts[cut], px[cut], (scene.depth.shape[0], int(np.median(cols))))


def test_complete_a_written_scene_in_the_world_frame(scene, tmp_path, capsys):
    paths = write_table_scene(scene, tmp_path / "scene")
    assert sorted(p.name for p in (tmp_path / "scene").iterdir()) == sorted(paths)
    np.testing.assert_allclose(read_camera_pose(paths["camera_pose.txt"]), scene.camera_pose,
                               atol=1e-8)
    out = tmp_path / "can.ply"
    assert main(["complete", "--depth-image", str(paths["depth.png"]), "--intrinsics",
                 str(paths["intrinsics.json"]), "--scene", "--camera-pose",
                 str(paths["camera_pose.txt"]), "--frame", "world", "--method", "convex-hull",
                 "--out", str(out)]) == 0
    mesh = trimesh.load(out)
    truth = scene.object_mesh
    assert np.linalg.norm(mesh.bounds.mean(axis=0)[:2] - truth.bounds.mean(axis=0)[:2]) < 0.02
    assert mesh.bounds[0, 2] > -TABLE_THICKNESS      # nothing of the table came along
    assert "objects on the table" in capsys.readouterr().err
    assert main(["complete", "--depth-image", str(paths["depth.png"]), "--intrinsics",
                 str(paths["intrinsics.json"]), "--frame", "world", "--out",
                 str(tmp_path / "x.ply")]) == 2
    assert "needs --camera-pose" in capsys.readouterr().err


def test_camera_pose_files_are_checked(tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"camera_pose": np.eye(4).tolist()}))
    np.testing.assert_array_equal(read_camera_pose(tmp_path / "p.json"), np.eye(4))
    np.savetxt(tmp_path / "bad.txt", np.eye(4) * 2)
    with pytest.raises(InputError, match="rigid"):
        read_camera_pose(tmp_path / "bad.txt")
    T = camera_looking_at([0, 0, 0], 1.0, np.radians(45), 0.0)
    assert T[:3, 3] == pytest.approx([np.sqrt(0.5), 0, np.sqrt(0.5)])


def _table_cloud(rng, n=40000, half=0.3):
    """A level table top at z = 0 seen from above: camera frame +z down the world's -z."""
    xy = rng.uniform(-half, half, size=(n, 2))
    return np.c_[xy, np.full(n, 1.0)]


def test_a_flat_object_on_a_clean_table_is_found():
    # a 5 mm coaster: within the widest table band, above a clean table's measured one
    rng = np.random.default_rng(0)
    table = _table_cloud(rng)
    table = table[np.hypot(table[:, 0], table[:, 1]) > 0.05]
    disc = rng.uniform(-0.05, 0.05, size=(20000, 2))
    disc = disc[np.hypot(disc[:, 0], disc[:, 1]) <= 0.05]
    coaster = np.c_[disc, np.full(len(disc), 1.0 - 0.005)]
    seg = segment_scene(np.vstack([table, coaster]))
    assert seg.n_clusters == 1
    assert seg.object_mask[len(table):].all() and not seg.object_mask[:len(table)].any()


def test_a_part_standing_over_another_is_the_same_object():
    # a lid seen from above: its dome, and its knob 3 cm above the dome's middle with the
    # stem hidden, fall apart by distance alone
    rng = np.random.default_rng(1)
    table = _table_cloud(rng)
    table = table[np.hypot(table[:, 0] - 0.15, table[:, 1]) > 0.04]
    dome = rng.uniform(-0.1, 0.1, size=(30000, 2))
    dome = dome[np.hypot(dome[:, 0], dome[:, 1]) <= 0.1]
    dome = np.c_[dome, 1.0 - 0.01 - 0.01 * (1 - np.hypot(dome[:, 0], dome[:, 1]) / 0.1)]
    knob = np.c_[rng.uniform(-0.01, 0.01, size=(2000, 2)), np.full(2000, 1.0 - 0.05)]
    # and a separate can beside it, which stays apart
    can = np.c_[rng.uniform(-0.03, 0.03, size=(3000, 2)) + [0.15, 0.0], np.full(3000, 0.9)]
    pts = np.vstack([table, dome, knob, can])
    seg = segment_scene(pts)
    assert seg.n_clusters == 2
    n0 = len(table)
    lid = slice(n0, n0 + len(dome) + len(knob))
    assert seg.object_mask[lid].mean() > 0.99 and not seg.object_mask[-len(can):].any()
    assert len(seg.occluders) == len(pts) - seg.object_mask.sum()


def test_next_move_of_a_scene_starts_above_the_table_in_the_world(scene, tmp_path, capsys):
    """A robot's active-touch step: complete a table scene, get the guarded move to make."""
    from visuotactile.hand import BarrettHand, HandConfig
    from visuotactile.hand.clearance import hand_clearance

    paths = write_table_scene(scene, tmp_path / "scene")
    common = ["complete", "--depth-image", str(paths["depth.png"]), "--intrinsics",
              str(paths["intrinsics.json"]), "--scene", "--camera-pose",
              str(paths["camera_pose.txt"]), "--frame", "world"]
    out, move_file = tmp_path / "can.ply", tmp_path / "next.json"
    assert main(common + ["--out", str(out), "--next-move", str(move_file),
                          "--candidates", "32"]) == 0
    got = json.loads(move_file.read_text())
    assert got["frame"] == "world" and got["policy"] == "uncertainty"
    assert got["candidates"] == 32 and got["touches"] == 0 and got["score"] > 0
    start = np.array(got["move"]["start_pose"])
    # the world's table top is z = 0: the open hand starts above it, on the object's far
    # side from the camera, and moves towards the camera's side
    floor = np.array([0.0, 0.0, 1.0, 0.0])
    clear = hand_clearance(BarrettHand(), start, HandConfig(spread=got["move"]["spread_rad"]),
                           floor)
    assert clear > 0.0
    obj = scene.object_mesh.bounds.mean(axis=0)
    camera = scene.camera_pose[:3, 3]
    away = (obj - camera)[:2] / np.linalg.norm((obj - camera)[:2])
    assert float((start[:2, 3] - obj[:2]) @ away) > 0.0           # behind the object
    assert float(np.array(got["move"]["direction"])[:2] @ away) < 0.0  # towards the camera
    # the table plane it used is the scene's, in the camera frame
    assert got["table"] is not None and len(got["table"]) == 4
    # bad combinations are one line, exit 2
    capsys.readouterr()
    assert main(common + ["--out", str(out), "--next-move", str(tmp_path / "m.json"),
                          "--method", "convex-hull"]) == 2
    assert "network" in capsys.readouterr().err
    assert main(common + ["--out", str(tmp_path / "b.ply"), "--candidates", "8"]) == 2
    assert "goes with --next-move" in capsys.readouterr().err
