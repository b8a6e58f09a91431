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
