"""ROS recordings in: bags written with rosbags' own writers, read back to the same numbers,
completed from the command line; bad recordings and topics are one line, exit 2."""
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from visuotactile.cli import main
from visuotactile.depth_image import Intrinsics, cloud_from_depth_image
from visuotactile.errors import InputError
from visuotactile.rosbag import (camera_info_topic, depth_from_image, points_from_pointcloud2,
                                 read_recording)
from visuotactile.sensing.camera import Camera, render_depth_image

#: the first record time of every test recording: an epoch time, so that offsets matter
START_NS = 1_700_000_000 * 10**9
#: a small camera keeps the images and completions quick
CAMERA = Camera(width=160, height=120)
CENTRE = np.array([0.01, -0.02, 0.6])
RADIUS = 0.06


# ----------------------------------------------------------------------------- messages

def _typestore(kind):
    return get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)


def _header(ts, frame, stamp=1.0):
    T = ts.types
    extra = {"seq": 0} if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__ else {}
    sec = int(stamp)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((stamp - sec) * 1e9)),
        frame_id=frame, **extra)


def pointcloud2(ts, points, frame="camera_depth_optical_frame", big_endian=False,
                coord="f4", height=1, row_pad=0, order="xyz"):
    """A PointCloud2 of ``points`` with an rgb field and padding between the coordinates."""
    T = ts.types
    size = np.dtype(coord).itemsize
    # x, y, z in the given order, each followed by 2 bytes of padding, then rgb, then 3 spare
    offsets = {name: i * (size + 2) for i, name in enumerate(order)}
    rgb_at = 3 * (size + 2)
    step = rgb_at + 4 + 3
    endian = ">" if big_endian else "<"
    dtype = np.dtype({"names": [*order, "rgb"], "formats": [endian + coord] * 3 + [endian + "u4"],
                      "offsets": [offsets[n] for n in order] + [rgb_at], "itemsize": step})
    width = len(points) // height
    rows = np.zeros((height, width * step + row_pad), np.uint8)
    cells = np.zeros(height * width, dtype)
    for i, name in enumerate("xyz"):
        cells[name] = points[:, i]
    cells["rgb"] = 0x00FF8800
    rows[:, :width * step] = cells.view(np.uint8).reshape(height, width * step)
    code = {"f4": 7, "f8": 8}[coord]
    fields = [T["sensor_msgs/msg/PointField"](name=n, offset=offsets[n], datatype=code, count=1)
              for n in order]
    fields.append(T["sensor_msgs/msg/PointField"](name="rgb", offset=rgb_at, datatype=6, count=1))
    return T["sensor_msgs/msg/PointCloud2"](
        header=_header(ts, frame), height=height, width=width, fields=fields,
        is_bigendian=big_endian, point_step=step, row_step=width * step + row_pad,
        data=rows.ravel(), is_dense=False)


def image(ts, depth_m, encoding="16UC1", frame="camera_depth_optical_frame", big_endian=False,
          row_pad=0):
    """A depth Image of a metres array (16UC1 / mono16 rounded to millimetres)."""
    T = ts.types
    if encoding == "32FC1":
        values = np.where(np.isfinite(depth_m), depth_m, np.nan).astype(np.float32)
    else:
        values = np.where(np.isfinite(depth_m), np.round(depth_m * 1000), 0).astype(np.uint16)
    values = values.astype(values.dtype.newbyteorder(">" if big_endian else "<"))
    h, w = depth_m.shape
    raw = values.view(np.uint8).reshape(h, -1)
    data = np.zeros((h, raw.shape[1] + row_pad), np.uint8)
    data[:, :raw.shape[1]] = raw
    return T["sensor_msgs/msg/Image"](header=_header(ts, frame), height=h, width=w,
                                      encoding=encoding, is_bigendian=big_endian,
                                      step=data.shape[1], data=data.ravel())


def camera_info(ts, K: Intrinsics, frame="camera_depth_optical_frame"):
    T = ts.types
    names = T["sensor_msgs/msg/CameraInfo"].__dataclass_fields__
    up = "K" in names                       # ROS 1 spells the matrices in capitals
    matrix = np.array([K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1.0])
    values = {"d": np.zeros(5), "k": matrix, "r": np.eye(3).ravel(), "p": np.zeros(12)}
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                do_rectify=False)
    return T["sensor_msgs/msg/CameraInfo"](
        header=_header(ts, frame), height=K.height, width=K.width, distortion_model="plumb_bob",
        binning_x=0, binning_y=0, roi=roi,
        **{(k.upper() if up else k): v for k, v in values.items()})


def point_stamped(ts, p, frame="camera_depth_optical_frame"):
    T = ts.types
    return T["geometry_msgs/msg/PointStamped"](
        header=_header(ts, frame), point=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]))


def write_bag(folder: Path, kind: str, items, empty_topics=()) -> Path:
    """A recording of ``items`` (topic, seconds after START_NS, make(typestore) -> message).

    ``kind``: ``ros1`` (a .bag), ``db3`` or ``mcap`` (a ROS 2 folder), ``db3-file`` or
    ``mcap-file`` (the storage file of such a folder, given on its own).
    """
    ts = _typestore(kind)
    plugin = StoragePlugin.MCAP if kind.startswith("mcap") else StoragePlugin.SQLITE3
    path = folder / ("rec.bag" if kind == "ros1" else "rec")
    writer = Writer1(path) if kind == "ros1" else Writer2(path, version=9, storage_plugin=plugin)
    conns = {}
    with writer:
        for topic, msgtype in empty_topics:
            writer.add_connection(topic, msgtype, typestore=ts)
        for topic, t, make in items:
            msg = make(ts)
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ts)
            c = conns[topic]
            raw = (ts.serialize_ros1 if kind == "ros1" else ts.serialize_cdr)(msg, c.msgtype)
            writer.write(c, START_NS + round(t * 1e9), raw)
    if kind.endswith("-file"):
        (path,) = path.glob("*.db3" if kind == "db3-file" else "*.mcap")
    return path


def sphere_points(n=600, seed=0):
    """The camera's side of a sphere, float32 as a driver sends it, with NaN rows."""
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = -np.abs(v[:, 2])
    pts = (v * RADIUS + CENTRE).astype(np.float32)
    pts[::50] = np.nan                     # invalid returns, as an organised cloud has
    return pts


@pytest.fixture(scope="module")
def sphere_image():
    mesh = trimesh.creation.icosphere(3, radius=RADIUS).apply_translation(CENTRE)
    return render_depth_image(mesh, CAMERA), CAMERA.image_intrinsics()


def _finite(pts):
    return pts[np.isfinite(pts).all(axis=1)].astype(np.float64)


# ----------------------------------------------------------------------------- reading

@pytest.mark.parametrize("layout", [
    dict(), dict(big_endian=True), dict(coord="f8", order="zxy"),
    dict(height=20, row_pad=6, big_endian=True)])
def test_pointcloud2_layouts_read_back_exactly(layout):
    pts = sphere_points()
    msg = pointcloud2(_typestore("ros2"), pts, **layout)
    got, pixels, shape = points_from_pointcloud2(msg, return_pixels=True)
    np.testing.assert_array_equal(got, _finite(pts))
    height = layout.get("height", 1)
    assert shape == (height, len(pts) // height)
    # each point's (row, column) is where it lies in the organised cloud
    flat = pixels[:, 0] * shape[1] + pixels[:, 1]
    np.testing.assert_array_equal(got, pts[flat].astype(np.float64))


@pytest.mark.parametrize("kind", ["ros1", "db3", "mcap", "db3-file", "mcap-file"])
def test_a_sphere_cloud_reads_back_from_every_kind_of_recording(tmp_path, kind):
    pts = sphere_points()
    path = write_bag(tmp_path, kind, [("/camera/depth/points", 0.0,
                                       lambda ts: pointcloud2(ts, pts))])
    r = read_recording(path, "/camera/depth/points")
    np.testing.assert_array_equal(r.points, _finite(pts))
    assert r.depth.frame_id == "camera_depth_optical_frame" and r.depth.time_s == 0.0
    assert r.depth.stamp_s == 1.0 and r.image is None and r.pixels is None


@pytest.mark.parametrize("encoding, big_endian, row_pad",
                         [("16UC1", False, 0), ("32FC1", False, 8), ("mono16", True, 4)])
def test_a_depth_image_and_camera_info_give_the_cloud_of_cloud_from_depth_image(
        tmp_path, sphere_image, encoding, big_endian, row_pad):
    depth, K = sphere_image
    path = write_bag(tmp_path, "mcap", [
        ("/camera/depth/image_raw", 0.0,
         lambda ts: image(ts, depth, encoding, big_endian=big_endian, row_pad=row_pad)),
        ("/camera/depth/camera_info", 0.0, lambda ts: camera_info(ts, K))])
    r = read_recording(path, "/camera/depth/image_raw")      # camera_info found beside it
    assert r.info.topic == "/camera/depth/camera_info" and r.intrinsics == K
    expected = depth if encoding == "32FC1" else np.round(depth * 1000) * 0.001
    np.testing.assert_array_equal(cloud_from_depth_image(r.image, r.intrinsics),
                                  cloud_from_depth_image(expected.astype(
                                      np.float32 if encoding == "32FC1" else np.float64), K))
    assert np.isfinite(r.image).sum() > 500


def test_depth_images_of_other_encodings_are_refused():
    msg = image(_typestore("ros2"), np.ones((3, 4)))
    msg.encoding = "rgb8"
    with pytest.raises(InputError, match="encoding 'rgb8' is not supported"):
        depth_from_image(msg)
    assert camera_info_topic("/camera/depth/image_raw") == "/camera/depth/camera_info"


@pytest.fixture(scope="module")
def timeline(tmp_path_factory):
    """Clouds at 0, 1, 2 s (the i-th at z + 0.1 i), touches at 0.2, 0.9, 1.7 s, a sparse
    topic at 0 and 100 s, and a last message at 300 s."""
    pts = sphere_points()
    items = [("/points", float(i), lambda ts, i=i: pointcloud2(ts, pts + [0, 0, 0.1 * i]))
             for i in range(3)]
    items += [("/touches", t, lambda ts, t=t: point_stamped(ts, (0.0, 0.0, 0.6 + t)))
              for t in (0.2, 0.9, 1.7)]
    items += [("/sparse", t, lambda ts, t=t: pointcloud2(ts, pts + [0, 0, t])) for t in (0, 100)]
    items += [("/late", 300.0, lambda ts: point_stamped(ts, (0.0, 0.0, 1.0)))]
    return write_bag(tmp_path_factory.mktemp("timeline"), "ros1", sorted(items, key=lambda x: x[1]))


@pytest.mark.parametrize("time_s, index", [(None, 0), (0.4, 0), (0.6, 1), (1.5, 1), (1.51, 2),
                                           (2.0, 2), (250.0, 2)])
def test_time_picks_the_nearest_message(timeline, time_s, index):
    pts = sphere_points()
    r = read_recording(timeline, "/points", touch_topic="/touches", time_s=time_s)
    assert r.depth.time_s == index
    np.testing.assert_allclose(r.points, _finite(pts) + [0, 0, 0.1 * index], atol=1e-6)
    # touches: all those recorded up to the time, or all without one
    n = 3 if time_s is None else sum(t <= time_s for t in (0.2, 0.9, 1.7))
    np.testing.assert_allclose(r.touches[:, 2], [0.6 + t for t in (0.2, 0.9, 1.7)][:n])


def test_a_far_time_finds_the_last_message_long_before_it(timeline):
    # the search reaches back past a long gap (150 s before the time asked for)
    assert read_recording(timeline, "/sparse", time_s=250.0).depth.time_s == 100.0
    assert read_recording(timeline, "/sparse", time_s=40.0).depth.time_s == 0.0
    with pytest.raises(InputError, match="past the recording's end; it lasts 300.000 s"):
        read_recording(timeline, "/points", time_s=301.0)
    with pytest.raises(InputError, match=r"no message on /touches at or before 0.1 s \(its "
                                         r"first is at 0.200 s\)"):
        read_recording(timeline, "/points", touch_topic="/touches", time_s=0.1)


# ----------------------------------------------------------------------------- the command

def run(capsys, *argv):
    rc = main([*map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_complete_from_a_bag_writes_a_mesh_and_reports_the_messages(tmp_path, sphere_image,
                                                                   capsys):
    depth, K = sphere_image
    # two touches on the hidden back (inside the depth's grid), and one after --time
    touches = [CENTRE + [0.0, 0.0, 0.04], CENTRE + [0.03, 0.0, 0.03], CENTRE + [9, 9, 9]]
    items = [("/camera/depth/image_raw", t, lambda ts: image(ts, depth)) for t in (0.0, 1.0)]
    items += [("/camera/depth/camera_info", t, lambda ts: camera_info(ts, K)) for t in (0.0, 1.0)]
    items += [("/touches", 0.5 + 0.1 * i, lambda ts, p=p: point_stamped(ts, p))
              for i, p in enumerate(touches)]
    bag = write_bag(tmp_path, "mcap", sorted(items, key=lambda x: x[1]))
    out, rep = tmp_path / "mesh.ply", tmp_path / "r.json"
    rc, stdout, err = run(capsys, "complete", "--bag", bag, "--topic", "/camera/depth/image_raw",
                          "--touch-topic", "/touches", "--time", "0.65", "--method", "convex-hull",
                          "--out", out, "--report", rep)
    assert rc == 0 and err == "", err
    assert "wrote" in stdout
    mesh = trimesh.load(out)
    # the hull of the sphere's front (up to z = 0.6) and the two touches behind it
    assert np.linalg.norm(mesh.bounds.mean(axis=0)[:2] - CENTRE[:2]) < 0.01
    assert mesh.bounds[1, 2] == pytest.approx(CENTRE[2] + 0.04, abs=0.004)
    report = json.loads(rep.read_text())["bag"]
    assert report["path"] == str(bag) and report["time_s"] == 0.65
    assert report["depth"]["topic"] == "/camera/depth/image_raw"
    assert report["depth"]["time_s"] == 1.0
    assert report["camera_info"]["topic"] == "/camera/depth/camera_info"
    assert report["touch"]["messages"] == 2 and report["touch"]["last_time_s"] == 0.6


def test_complete_from_a_bag_with_the_default_network(tmp_path, capsys):
    bag = write_bag(tmp_path, "ros1", [("/camera/depth/points", 0.0,
                                        lambda ts: pointcloud2(ts, sphere_points(2000)))])
    rc, _, err = run(capsys, "complete", "--bag", bag, "--topic", "/camera/depth/points",
                     "--out", tmp_path / "m.obj")
    assert rc == 0, err
    mesh = trimesh.load(tmp_path / "m.obj", force="mesh")
    # the network fills in the back: the mesh reaches behind the visible front half
    assert mesh.bounds[1, 2] > CENTRE[2] + 0.5 * RADIUS


def test_a_table_scene_from_a_bag_completes_as_from_image_files(tmp_path, capsys):
    from visuotactile.tabletop import table_scene, write_table_scene

    scene = table_scene(trimesh.creation.cylinder(radius=0.035, height=0.1), seed=2,
                        camera=Camera(width=160, height=120), n_distractors=1,
                        distance=(0.5, 0.6))
    files = write_table_scene(scene, tmp_path / "files")
    K = scene.camera.image_intrinsics()
    # the same view as an organised cloud (a driver's /points: NaN where no return)
    mm = np.round(scene.depth * 1000) * 0.001
    pts, px = cloud_from_depth_image(mm, K, return_pixels=True)
    organised = np.full((K.height, K.width, 3), np.nan, np.float32)
    organised[px[:, 0], px[:, 1]] = pts
    bag = write_bag(tmp_path, "db3", [
        ("/rgbd/depth/image_rect_raw", 0.0, lambda ts: image(ts, scene.depth)),
        ("/rgbd/info", 0.0, lambda ts: camera_info(ts, K)),
        ("/rgbd/points", 0.0, lambda ts: pointcloud2(ts, organised.reshape(-1, 3),
                                                     height=K.height))])
    rows, cols = np.nonzero(scene.object_mask)
    at = f"{cols[len(cols) // 2]},{rows[len(rows) // 2]}"     # a pixel of the object
    common = ["--scene", "--pixel", at, "--method", "convex-hull"]
    assert run(capsys, "complete", "--depth-image", files["depth.png"], "--intrinsics",
               files["intrinsics.json"], *common, "--out", tmp_path / "a.ply")[0] == 0
    rc, _, err = run(capsys, "complete", "--bag", bag, "--topic", "/rgbd/depth/image_rect_raw",
                     "--info-topic", "/rgbd/info", *common, "--out", tmp_path / "b.ply")
    assert rc == 0, err
    assert run(capsys, "complete", "--bag", bag, "--topic", "/rgbd/points", *common,
               "--out", tmp_path / "c.ply")[0] == 0
    a, b, c = (trimesh.load(tmp_path / f"{x}.ply") for x in "abc")
    np.testing.assert_allclose(a.vertices, b.vertices)     # one path, the same object
    # the organised cloud's pixels find the same object (--pixel needs them; its float32
    # points give the same mesh but for rounding)
    np.testing.assert_allclose(c.bounds, b.bounds, atol=1e-3)
    centre_cam = np.linalg.inv(scene.camera_pose) @ np.r_[scene.object_mesh.bounds.mean(0), 1]
    assert np.linalg.norm(b.bounds.mean(axis=0) - centre_cam[:3]) < 0.03


@pytest.fixture(scope="module")
def mixed_bag(tmp_path_factory, sphere_image):
    depth, K = sphere_image
    folder = tmp_path_factory.mktemp("mixed")
    items = [("/camera/depth/image_raw", 0.0, lambda ts: image(ts, depth)),
             ("/camera/depth/camera_info", 0.0, lambda ts: camera_info(ts, K)),
             ("/other/image", 0.0, lambda ts: image(ts, depth)),
             ("/camera/depth/points", 0.0, lambda ts: pointcloud2(ts, sphere_points())),
             ("/touches", 0.5, lambda ts: point_stamped(ts, CENTRE)),
             ("/palm_touches", 0.5, lambda ts: point_stamped(ts, CENTRE, frame="palm"))]
    bag = write_bag(folder, "ros1", items,
                    empty_topics=[("/silent", "sensor_msgs/msg/PointCloud2")])
    (folder / "garbage.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x07" * 300)
    (folder / "garbage.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 100)
    (folder / "notes.txt").write_text("not a recording")
    return bag


@pytest.mark.parametrize("argv, message", [
    (["--topic", "/nope"], "no topic '/nope'; the recording has /camera/depth/camera_info "
                           "(sensor_msgs/CameraInfo), /camera/depth/image_raw (sensor_msgs/Image)"),
    (["--topic", "/touches"], "/touches carries geometry_msgs/PointStamped; expected "
                              "sensor_msgs/PointCloud2 or sensor_msgs/Image"),
    (["--topic", "/camera/depth/points", "--touch-topic", "/camera/depth/camera_info"],
     "carries sensor_msgs/CameraInfo; expected geometry_msgs/PointStamped or "
     "sensor_msgs/PointCloud2"),
    (["--topic", "/silent"], "/silent has no message"),
    (["--topic", "/other/image"], "no CameraInfo topic '/other/camera_info' for the image on "
                                  "/other/image (give --info-topic)"),
    (["--topic", "/camera/depth/image_raw", "--touch-topic", "/palm_touches"],
     "the touches on /palm_touches are in frame 'palm' but the depth on /camera/depth/image_raw "
     "is in 'camera_depth_optical_frame'"),
    (["--topic", "/camera/depth/points", "--info-topic", "/camera/depth/camera_info"],
     "a CameraInfo topic goes with a depth image"),
    (["--topic", "/camera/depth/points", "--time", "3"], "past the recording's end"),
    (["--topic", "/camera/depth/points", "--time", "nan"], "at least 0; got nan"),
    (["--topic", "/camera/depth/points", "--mask", "m.png"], "--mask goes with a depth image"),
    (["--topic", "/camera/depth/points", "--intrinsics", "k.json"],
     "--intrinsics goes with --depth-image"),
    (["--topic", "/camera/depth/points", "--tactile", "t.xyz", "--touch-topic", "/touches"],
     "--tactile and --touch-topic both give the touches"),
    ([], "--bag needs --topic"),
])
def test_bad_topics_and_flags_are_one_line_and_write_nothing(mixed_bag, tmp_path, capsys, argv,
                                                             message):
    rc, _, err = run(capsys, "complete", "--bag", mixed_bag, *argv, "--method", "convex-hull",
                     "--out", tmp_path / "m.ply", "--report", tmp_path / "r.json")
    assert rc == 2 and err.count("\n") == 1 and " error: " in err, err
    assert message in err, err
    assert list(tmp_path.iterdir()) == []


def test_an_rgb_image_is_refused_by_its_encoding(tmp_path, capsys):
    def rgb(ts):
        msg = image(ts, np.ones((CAMERA.height, CAMERA.width)))
        msg.encoding, msg.step = "rgb8", CAMERA.width * 3
        msg.data = np.zeros(CAMERA.height * CAMERA.width * 3, np.uint8)
        return msg
    bag = write_bag(tmp_path, "ros1", [("/cam/image", 0.0, rgb), ("/cam/camera_info", 0.0,
                                        lambda ts: camera_info(ts, CAMERA.image_intrinsics()))])
    rc, _, err = run(capsys, "complete", "--bag", bag, "--topic", "/cam/image", "--out",
                     tmp_path / "m.ply")
    assert rc == 2 and "/cam/image: image encoding 'rgb8' is not supported" in err
    assert not (tmp_path / "m.ply").exists()


@pytest.mark.parametrize("name, message", [
    ("missing.bag", "no such recording"),
    ("garbage.bag", "cannot read as a ROS 1 recording"),
    ("garbage.mcap", "cannot read as a ROS 2 recording"),
    ("notes.txt", "unknown recording format '.txt'"),
    (".", "a folder without metadata.yaml is not a ROS 2 bag"),
])
def test_missing_and_unreadable_recordings_are_one_line(mixed_bag, tmp_path, capsys, name,
                                                        message):
    rc, _, err = run(capsys, "complete", "--bag", mixed_bag.parent / name, "--topic", "/points",
                     "--out", tmp_path / "m.ply")
    assert rc == 2 and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []
    rc, _, err = run(capsys, "bag", "info", mixed_bag.parent / name)
    assert rc == 2 and err.startswith("visuotactile bag info: error:") and message in err, err


def test_bag_flags_need_a_bag(tmp_path, capsys):
    np.save(tmp_path / "d.npy", _finite(sphere_points()))
    rc, _, err = run(capsys, "complete", "--depth", tmp_path / "d.npy", "--time", "1",
                     "--out", tmp_path / "m.ply")
    assert rc == 2 and "--time goes with --bag" in err


def test_bag_info_lists_the_topics(mixed_bag, capsys):
    rc, out, _ = run(capsys, "bag", "info", mixed_bag)
    assert rc == 0
    lines = out.splitlines()
    assert lines[0] == f"{mixed_bag}: 7 topics, 6 messages, 0.500 s"
    assert lines[1].split() == ["/camera/depth/camera_info", "sensor_msgs/CameraInfo", "1"]
    assert any(line.split() == ["/silent", "sensor_msgs/PointCloud2", "0"] for line in lines)
