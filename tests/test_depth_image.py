"""Depth images in: intrinsics files, image formats, back-projection, the command line."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.depth_image import (Intrinsics, cloud_from_depth_image, read_depth_image,
                                      read_intrinsics)
from visuotactile.errors import InputError
from visuotactile.sensing.camera import Camera, object_pose, render_depth, render_depth_image


@pytest.fixture(scope="module")
def view():
    cam = Camera()
    box = trimesh.creation.box((0.12, 0.08, 0.1))
    pose = object_pose((0.4, 0.3, 0.2), cam)
    return cam, box, pose


def test_a_rendered_image_back_projects_to_the_rendered_cloud(view):
    cam, box, pose = view
    cloud = render_depth(box, cam, pose=pose)
    image = render_depth_image(box, cam, pose=pose)
    assert np.isfinite(image).sum() == len(cloud)
    back = cloud_from_depth_image(image, cam.image_intrinsics())
    # the same points, pixel for pixel (rays through the pixel centres)
    np.testing.assert_allclose(np.sort(back, axis=0), np.sort(cloud, axis=0), atol=1e-9)


def test_png_in_millimetres_npy_and_tiff_in_metres(view, tmp_path):
    import imageio.v3 as iio
    import tifffile

    cam, box, pose = view
    image = render_depth_image(box, cam, pose=pose)
    mm = np.where(np.isfinite(image), np.round(image * 1000), 0).astype(np.uint16)
    iio.imwrite(tmp_path / "d.png", mm)
    np.save(tmp_path / "d.npy", image.astype(np.float32))
    tifffile.imwrite(tmp_path / "d.tif", image.astype(np.float32))
    png = read_depth_image(tmp_path / "d.png")
    np.testing.assert_allclose(png, image, atol=0.0005 + 1e-9, equal_nan=True)
    for ext in ("npy", "tif"):
        np.testing.assert_allclose(read_depth_image(tmp_path / f"d.{ext}"), image, rtol=1e-6,
                                   equal_nan=True)
    # another unit: 0.1 mm per count
    np.testing.assert_allclose(read_depth_image(tmp_path / "d.png", depth_scale=1e-4),
                               png / 10, equal_nan=True)
    iio.imwrite(tmp_path / "picture.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="single-channel|16-bit"):
        read_depth_image(tmp_path / "picture.png")


def test_intrinsics_from_json_and_ros_camera_info(tmp_path):
    want = Intrinsics(fx=525.0, fy=526.0, cx=319.5, cy=239.5, width=640, height=480)
    (tmp_path / "a.json").write_text(json.dumps({"fx": 525, "fy": 526, "cx": 319.5,
                                                  "cy": 239.5, "width": 640, "height": 480}))
    (tmp_path / "b.json").write_text(json.dumps({"K": [[525, 0, 319.5], [0, 526, 239.5],
                                                       [0, 0, 1]], "width": 640, "height": 480}))
    (tmp_path / "ros1.yaml").write_text("header: {frame_id: camera}\nheight: 480\nwidth: 640\n"
                                        "distortion_model: plumb_bob\n"
                                        "K: [525.0, 0.0, 319.5, 0.0, 526.0, 239.5, 0.0, 0.0, 1.0]\n")
    (tmp_path / "ros2.yaml").write_text("height: 480\nwidth: 640\n"
                                        "k: [525.0, 0.0, 319.5, 0.0, 526.0, 239.5, 0.0, 0.0, 1.0]\n")
    (tmp_path / "calib.yaml").write_text("image_width: 640\nimage_height: 480\ncamera_matrix:\n"
                                         "  rows: 3\n  cols: 3\n  data: [525, 0, 319.5, 0, 526, "
                                         "239.5, 0, 0, 1]\n")
    for name in ("a.json", "b.json", "ros1.yaml", "ros2.yaml", "calib.yaml"):
        assert read_intrinsics(tmp_path / name) == want, name
    (tmp_path / "bad.json").write_text(json.dumps({"fx": 525, "width": 640}))
    with pytest.raises(InputError, match="lack 'fy'"):
        read_intrinsics(tmp_path / "bad.json")
    with pytest.raises(InputError, match="fx, fy > 0"):
        Intrinsics(fx=0.0, fy=1.0, cx=0.0, cy=0.0, width=2, height=2)


def test_masks_and_mismatched_sizes():
    K = Intrinsics(fx=100.0, fy=100.0, cx=1.5, cy=1.5, width=4, height=4)
    depth = np.full((4, 4), 0.8)
    depth[0, 0] = 0.0            # no return
    depth[1, 1] = np.nan         # no return
    assert len(cloud_from_depth_image(depth, K)) == 14
    mask = np.zeros((4, 4), bool)
    mask[2:, 2:] = True
    pts = cloud_from_depth_image(depth, K, mask=mask)
    assert len(pts) == 4 and (pts[:, :2] > 0).all()
    with pytest.raises(InputError, match="intrinsics are for 4 x 4"):
        cloud_from_depth_image(np.ones((3, 4)), K)
    with pytest.raises(InputError, match="mask"):
        cloud_from_depth_image(depth, K, mask=np.ones((2, 2), bool))


def test_complete_takes_a_depth_image(view, tmp_path, capsys):
    import imageio.v3 as iio

    cam, box, pose = view
    image = render_depth_image(box, cam, pose=pose)
    iio.imwrite(tmp_path / "d.png",
                np.where(np.isfinite(image), np.round(image * 1000), 0).astype(np.uint16))
    K = cam.image_intrinsics()
    (tmp_path / "k.json").write_text(json.dumps({"fx": K.fx, "fy": K.fy, "cx": K.cx,
                                                  "cy": K.cy, "width": K.width,
                                                  "height": K.height}))
    out = tmp_path / "m.ply"
    assert main(["complete", "--depth-image", str(tmp_path / "d.png"), "--intrinsics",
                 str(tmp_path / "k.json"), "--method", "convex-hull", "--out", str(out),
                 "--report", str(tmp_path / "r.json")]) == 0
    mesh = trimesh.load(out)
    # the completed box lies where the box is, 1 m in front of the camera
    assert np.linalg.norm(mesh.bounds.mean(axis=0) - pose[:3, 3]) < 0.05
    assert json.loads((tmp_path / "r.json").read_text())["depth_image"].endswith("d.png")
    capsys.readouterr()
    assert main(["complete", "--depth-image", str(tmp_path / "d.png"), "--out",
                 str(tmp_path / "x.ply")]) == 2
    assert "needs --intrinsics" in capsys.readouterr().err
    empty = tmp_path / "mask.png"
    iio.imwrite(empty, np.zeros(image.shape, np.uint8))
    assert main(["complete", "--depth-image", str(tmp_path / "d.png"), "--intrinsics",
                 str(tmp_path / "k.json"), "--mask", str(empty), "--out",
                 str(tmp_path / "x.ply")]) == 2
    assert "inside the mask" in capsys.readouterr().err
    assert not (tmp_path / "x.ply").exists()
