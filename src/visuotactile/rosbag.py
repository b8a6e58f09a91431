"""A robot's recording: the depth and touches of a ROS bag at one moment.

A robot running ROS records what its sensors publish into a *bag*: ROS 1 ``.bag`` files,
ROS 2 folders (``metadata.yaml`` beside ``.db3`` or ``.mcap`` storage files), or one such
storage file on its own.  All of them are opened with the pure-Python ``rosbags`` library
(its ``AnyReader``), so no ROS installation is needed, and read as follows:

==============================  =============================================================
message type                    what it gives
==============================  =============================================================
``sensor_msgs/PointCloud2``     the depth cloud (fields ``x y z``, FLOAT32 or FLOAT64 at any
                                offset, either byte order; non-finite points dropped), or the
                                touches
``sensor_msgs/Image``           a depth image: ``16UC1`` / ``mono16`` millimetres, ``32FC1``
                                metres (REP 118); back-projected with the camera's intrinsics
``sensor_msgs/CameraInfo``      those intrinsics (``K``, ``width``, ``height``)
``geometry_msgs/PointStamped``  one touch per message
==============================  =============================================================

Times are the bag's record times, in seconds from the recording's first message (as
``rosbag play --start`` counts them).  A topic is read at the message nearest a time ``T``
(the first message when no time is given); point touches are all those recorded up to
``T`` (all of them when no time is given).  The depth must be in the camera's optical frame
(REP 103: +z forward, +x right, +y down, as a driver's ``*_optical_frame`` is), since the
completion's grid is aligned with it (docs/architecture.md, "Conventions"); touches must be
in the same frame as the depth, which is checked on the messages' ``frame_id``.

Every problem -- a missing or unreadable recording, an unknown topic (the message lists the
recording's topics), a message of the wrong type, no message, an encoding that is not
depth, frames that do not match -- is an :class:`~visuotactile.errors.InputError`.
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from .depth_image import Intrinsics
from .errors import InputError, one_line

__all__ = ["Topic", "Message", "BagReading", "open_recording", "topics", "message_near",
           "messages_until", "points_from_pointcloud2", "depth_from_image",
           "intrinsics_from_camera_info", "camera_info_topic", "read_recording",
           "RECORDING_SUFFIXES"]

#: the storage files a recording may be given as (or a ROS 2 folder)
RECORDING_SUFFIXES = (".bag", ".db3", ".mcap")

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"

# sensor_msgs/PointField datatypes that can hold a coordinate
_FIELD_TYPES = {7: ("FLOAT32", "f4"), 8: ("FLOAT64", "f8")}
# REP 118 depth encodings (mono16 is what some OpenNI drivers publish for 16UC1)
_DEPTH_ENCODINGS = {"16UC1": ("u2", 0.001), "mono16": ("u2", 0.001), "32FC1": ("f4", 1.0)}
# how many topics an "unknown topic" message names before it says how many more there are
_LISTED_TOPICS = 30


@dataclass(frozen=True)
class Topic:
    """One topic of a recording.

    Parameters
    ----------
    name : str
    msgtype : str
        ROS 2 spelling, e.g. ``sensor_msgs/msg/Image`` (ROS 1 types are spelt so too).
    count : int
        Messages recorded on it.
    """

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class Message:
    """A message read from a recording.

    Parameters
    ----------
    topic, msgtype : str
    time_s : float
        Record time, seconds from the recording's first message.
    stamp_s : float
        The header's stamp, seconds since the epoch (NaN for a message without a header).
    frame_id : str
        The header's frame ("" if none).
    data : object
        The message as ``rosbags`` deserialises it.
    """

    topic: str
    msgtype: str
    time_s: float
    stamp_s: float
    frame_id: str
    data: object

    def summary(self) -> dict:
        """The message's topic, type, times and frame, for a report."""
        return {"topic": self.topic, "type": _short(self.msgtype), "time_s": self.time_s,
                "stamp_s": None if math.isnan(self.stamp_s) else self.stamp_s,
                "frame_id": self.frame_id}


@dataclass(frozen=True)
class BagReading:
    """What a recording holds at one time: the depth, as a cloud or an image, and touches.

    Parameters
    ----------
    path : str
    depth : Message
        The depth topic's message.
    points : (N, 3) float64 or None
        A PointCloud2 depth: its finite points.
    pixels : (N, 2) int or None
        The (row, column) of each point of an organised PointCloud2 (height > 1).
    image_shape : (height, width) or None
        An organised PointCloud2's grid (what ``pixels`` index).
    image : (height, width) float64 or None
        An Image depth, in metres (NaN where there is no return).
    intrinsics : Intrinsics or None
        The Image's camera, from ``info``.
    info : Message or None
        The CameraInfo message.
    touches : (K, 3) float64 or None
        Touches of the touch topic, in the depth's frame.
    touch_messages : list of Message
        The messages the touches came from.
    time_s : float or None
        The time asked for.
    """

    path: str
    depth: Message
    points: Optional[np.ndarray] = None
    pixels: Optional[np.ndarray] = None
    image_shape: Optional[tuple] = None
    image: Optional[np.ndarray] = None
    intrinsics: Optional[Intrinsics] = None
    info: Optional[Message] = None
    touches: Optional[np.ndarray] = None
    touch_messages: tuple = ()
    time_s: Optional[float] = None

    def to_dict(self) -> dict:
        """Which messages were read, for a report."""
        touch = None
        if self.touch_messages:
            first, last = self.touch_messages[0], self.touch_messages[-1]
            touch = {"topic": first.topic, "type": _short(first.msgtype),
                     "frame_id": first.frame_id, "messages": len(self.touch_messages),
                     "points": 0 if self.touches is None else int(len(self.touches)),
                     "first_time_s": first.time_s, "last_time_s": last.time_s}
        return {"path": self.path, "time_s": self.time_s, "depth": self.depth.summary(),
                "camera_info": None if self.info is None else self.info.summary(),
                "touch": touch}


def _short(msgtype: str) -> str:
    # sensor_msgs/msg/Image -> sensor_msgs/Image, the spelling ROS 1 users know
    return msgtype.replace("/msg/", "/")


# ----------------------------------------------------------------------------- recordings

@contextlib.contextmanager
def open_recording(path) -> Iterator:
    """Open a ROS 1 or ROS 2 recording for reading.

    Parameters
    ----------
    path : str or Path
        A ROS 1 ``.bag`` file, a ROS 2 bag folder (with ``metadata.yaml``), or one ROS 2
        ``.db3`` or ``.mcap`` storage file.

    Yields
    ------
    rosbags.highlevel.AnyReader
        Open; ROS 2 recordings made without embedded message definitions are read with
        ``rosbags``' latest ROS 2 types.

    Raises
    ------
    InputError
        A missing path, something that is not a recording, or one that cannot be read.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    expected = ("expected a ROS 1 .bag file, a ROS 2 bag folder (with metadata.yaml) or a "
                ".db3 or .mcap file")
    if not path.exists():
        raise InputError(f"{path}: no such recording; {expected}")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise InputError(f"{path}: a folder without metadata.yaml is not a ROS 2 bag; {expected}")
    if path.is_file() and path.suffix.lower() not in RECORDING_SUFFIXES:
        raise InputError(f"{path}: unknown recording format {path.suffix!r}; {expected}")
    ros = "ROS 1" if path.suffix.lower() == ".bag" else "ROS 2"
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:   # the storage back-ends raise assorted errors on a damaged file
        raise InputError(f"{path}: cannot read as a {ros} recording ({type(exc).__name__}: "
                         f"{one_line(exc, 160)})") from None
    try:
        yield reader
    finally:
        reader.close()


def topics(reader) -> list:
    """The topics of an open recording, by name.

    Returns
    -------
    list of Topic
    """
    return [Topic(name, info.msgtype or "(several types)", int(info.msgcount))
            for name, info in sorted(reader.topics.items())]


def _topic_list(reader) -> str:
    listed = [f"{t.name} ({_short(t.msgtype)})" for t in topics(reader)]
    if not listed:
        return "the recording has no topics"
    more = len(listed) - _LISTED_TOPICS
    text = ", ".join(listed[:_LISTED_TOPICS])
    return f"the recording has {text}" + (f" and {more} more" if more > 0 else "")


def _connections(reader, topic: str, types, path):
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise InputError(f"{path}: no topic {topic!r}; {_topic_list(reader)}")
    found = {c.msgtype for c in conns}
    if types is not None and not found <= set(types):
        raise InputError(f"{topic} carries {' and '.join(sorted(map(_short, found)))}; "
                         f"expected {' or '.join(map(_short, types))}")
    return conns


def _message(reader, topic: str, conn, t_ns: int, raw) -> Message:
    try:
        msg = reader.deserialize(raw, conn.msgtype)
    except Exception as exc:   # a damaged payload
        raise InputError(f"{topic}: the message at {(t_ns - reader.start_time) / 1e9:.3f} s "
                         f"cannot be decoded ({one_line(exc, 160)})") from None
    header = getattr(msg, "header", None)
    stamp, frame = math.nan, ""
    if header is not None:
        stamp = header.stamp.sec + header.stamp.nanosec * 1e-9
        frame = str(header.frame_id)
    return Message(topic, conn.msgtype, (t_ns - reader.start_time) / 1e9, stamp, frame, msg)


def _offset_ns(reader, time_s: float) -> int:
    if not math.isfinite(time_s) or time_s < 0:
        raise InputError(f"the time must be a number of seconds from the recording's start, "
                         f"at least 0; got {time_s}")
    length = (reader.end_time - reader.start_time) / 1e9
    if time_s > length:
        raise InputError(f"time {time_s:g} s lies past the recording's end; it lasts "
                         f"{max(length - 1e-9, 0.0):.3f} s")
    return reader.start_time + round(time_s * 1e9)


def message_near(reader, topic: str, time_s: Optional[float] = None, types=None,
                 path="the recording") -> Message:
    """The message of a topic recorded nearest a time (the earlier one of a tie).

    Parameters
    ----------
    reader : rosbags.highlevel.AnyReader
        From :func:`open_recording`.
    topic : str
    time_s : float, optional
        Seconds from the recording's start; None: the topic's first message.
    types : sequence of str, optional
        The message types accepted (``sensor_msgs/msg/Image`` spelling).
    path : str
        How to name the recording in errors.

    Returns
    -------
    Message

    Raises
    ------
    InputError
        An unknown topic (the error lists the recording's), the wrong type, no message, or
        a time outside the recording.
    """
    conns = _connections(reader, topic, types, path)
    if time_s is None:
        first = next(reader.messages(connections=conns), None)
        if first is None:
            raise InputError(f"{topic} has no message in {path}")
        return _message(reader, topic, *first)
    t = _offset_ns(reader, float(time_s))
    after = next(reader.messages(connections=conns, start=t), None)
    # the last message before t: search back only as far as the one after it lies ahead,
    # so that a long recording is not read from its start
    before, reach = None, (after[1] - t if after is not None else 10**9)
    while before is None:
        lo = max(reader.start_time, t - reach)
        for item in reader.messages(connections=conns, start=lo, stop=t):
            before = item
        if after is not None or lo == reader.start_time:
            break
        reach *= 4
    if before is None and after is None:
        raise InputError(f"{topic} has no message in {path}")
    if after is None or (before is not None and t - before[1] <= after[1] - t):
        return _message(reader, topic, *before)
    return _message(reader, topic, *after)


def messages_until(reader, topic: str, time_s: Optional[float] = None, types=None,
                   path="the recording") -> list:
    """Every message of a topic recorded at or before a time (all of them if None).

    Returns
    -------
    list of Message
        In record order; raises :class:`InputError` rather than return none.
    """
    conns = _connections(reader, topic, types, path)
    stop = None if time_s is None else _offset_ns(reader, float(time_s)) + 1
    found = [_message(reader, topic, *item)
             for item in reader.messages(connections=conns, stop=stop)]
    if not found:
        if time_s is None:
            raise InputError(f"{topic} has no message in {path}")
        first = next(reader.messages(connections=conns), None)
        later = ("" if first is None else
                 f" (its first is at {(first[1] - reader.start_time) / 1e9:.3f} s)")
        raise InputError(f"no message on {topic} at or before {time_s:g} s{later}")
    return found


# ----------------------------------------------------------------------------- messages

def points_from_pointcloud2(msg, return_pixels: bool = False, topic: str = "the PointCloud2"):
    """The x, y, z of a ``sensor_msgs/PointCloud2`` as an (N, 3) array.

    The points are read in place through a NumPy structured dtype built from the message's
    ``fields`` (the layout of ``sensor_msgs/PointField``): each point is ``point_step``
    bytes, each row ``row_step``, x, y and z at their own offsets, in the byte order of
    ``is_bigendian``; other fields (rgb, intensity, padding) are skipped.

    Parameters
    ----------
    msg : sensor_msgs/PointCloud2
        As ``rosbags`` deserialises it.
    return_pixels : bool
        Also return the (row, column) of every point, and the cloud's (height, width).
    topic : str
        How to name the message in errors.

    Returns
    -------
    (N, 3) float64
        The finite points, row by row.
    pixels : (N, 2) int, optional
    shape : (height, width), optional

    Raises
    ------
    InputError
        No x, y or z field, a coordinate that is not FLOAT32 or FLOAT64, or a layout the
        data does not fill.
    """
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in "xyz" if n not in fields]
    if missing:
        raise InputError(f"{topic}: the PointCloud2 has fields {sorted(fields)}; expected x, y "
                         f"and z (missing {', '.join(missing)})")
    order = ">" if msg.is_bigendian else "<"
    formats, offsets = [], []
    step, row_step = int(msg.point_step), int(msg.row_step)
    height, width = int(msg.height), int(msg.width)
    for name in "xyz":
        f = fields[name]
        if f.datatype not in _FIELD_TYPES or f.count > 1:
            raise InputError(f"{topic}: PointCloud2 field {name} is of datatype {f.datatype} "
                             f"(count {f.count}); expected one FLOAT32 (7) or FLOAT64 (8)")
        code = _FIELD_TYPES[f.datatype][1]
        if f.offset + int(code[1]) > step:
            raise InputError(f"{topic}: PointCloud2 field {name} at offset {f.offset} does not "
                             f"fit in its point_step of {step} bytes")
        formats.append(order + code)
        offsets.append(int(f.offset))
    data = np.asarray(msg.data, dtype=np.uint8)
    if height > 0 and width > 0 and (row_step < width * step
                                     or data.size < (height - 1) * row_step + width * step):
        raise InputError(f"{topic}: the PointCloud2 holds {data.size} bytes, too few for "
                         f"{height} rows of {width} points of {step} bytes (row_step "
                         f"{row_step}); a damaged message?")
    dtype = np.dtype({"names": list("xyz"), "formats": formats, "offsets": offsets,
                      "itemsize": step})
    grid = np.ndarray((height, width), dtype=dtype, buffer=data.data if data.size else None,
                      strides=(row_step, step)) if height * width else np.empty((0, 0), dtype)
    xyz = np.stack([grid[n].astype(np.float64) for n in "xyz"], axis=-1)
    finite = np.isfinite(xyz).all(axis=-1)
    points = xyz[finite]
    if return_pixels:
        return points, np.argwhere(finite), (height, width)
    return points


def depth_from_image(msg, topic: str = "the Image") -> np.ndarray:
    """A depth ``sensor_msgs/Image`` in metres.

    REP 118 (Depth Images) fixes the encodings: ``16UC1`` in millimetres (``mono16`` too,
    as some OpenNI drivers label it), ``32FC1`` in metres; zero, negative and non-finite
    pixels are no return.  Rows are ``step`` bytes (padding allowed), in the byte order of
    ``is_bigendian``.

    Parameters
    ----------
    msg : sensor_msgs/Image
    topic : str
        How to name the message in errors.

    Returns
    -------
    (height, width) float64
        Metres; NaN where there is no return.

    Raises
    ------
    InputError
        An encoding that is not depth (a colour image, say), or data that does not fill the
        image.
    """
    enc = str(msg.encoding)
    if enc not in _DEPTH_ENCODINGS:
        raise InputError(f"{topic}: image encoding {enc!r} is not supported; expected a depth "
                         "image, 16UC1 or mono16 (millimetres) or 32FC1 (metres)")
    code, scale = _DEPTH_ENCODINGS[enc]
    dtype = np.dtype((">" if msg.is_bigendian else "<") + code)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < width * dtype.itemsize or data.size < height * step:
        raise InputError(f"{topic}: the {enc} image holds {data.size} bytes, too few for "
                         f"{height} rows of {width} pixels (step {step}); a damaged message?")
    rows = data[:height * step].reshape(height, step)[:, :width * dtype.itemsize]
    depth = np.ascontiguousarray(rows).view(dtype).astype(np.float64) * scale
    depth[~(depth > 0)] = np.nan      # also NaN for NaN: no return
    return depth


def intrinsics_from_camera_info(msg, topic: str = "the CameraInfo") -> Intrinsics:
    """The pinhole intrinsics of a ``sensor_msgs/CameraInfo`` (``K``, ``width``, ``height``).

    ROS 1 spells the camera matrix ``K``, ROS 2 ``k``; an all-zero ``K`` (an uncalibrated
    camera) is refused.

    Returns
    -------
    Intrinsics
    """
    K = getattr(msg, "k", None)
    if K is None:
        K = msg.K
    try:
        return Intrinsics.from_matrix(K, int(msg.width), int(msg.height))
    except InputError as exc:
        raise InputError(f"{topic}: {exc} (an uncalibrated camera?)") from None


def camera_info_topic(image_topic: str) -> str:
    """The CameraInfo topic beside an image topic, as ``image_transport`` names it.

    >>> camera_info_topic("/camera/depth/image_raw")
    '/camera/depth/camera_info'
    """
    namespace = image_topic.rsplit("/", 1)[0]
    return f"{namespace}/camera_info"


# ----------------------------------------------------------------------------- one moment

def _same_frame(what: str, frame: str, depth: Message) -> None:
    # an empty frame_id says nothing, so it matches any
    if frame and depth.frame_id and frame != depth.frame_id:
        raise InputError(f"{what} in frame {frame!r} but the depth on {depth.topic} is in "
                         f"{depth.frame_id!r}; both must be in the depth camera's frame")


def read_recording(path, topic: str, info_topic: Optional[str] = None,
                   touch_topic: Optional[str] = None,
                   time_s: Optional[float] = None) -> BagReading:
    """Read the depth (and touches) of a recording at one time.

    Parameters
    ----------
    path : str or Path
        The recording (see :func:`open_recording`).
    topic : str
        The depth: a ``sensor_msgs/PointCloud2`` or a depth ``sensor_msgs/Image``, read at
        the message nearest ``time_s``.
    info_topic : str, optional
        An Image's ``sensor_msgs/CameraInfo`` topic (default :func:`camera_info_topic`), read
        at the message nearest the image's.
    touch_topic : str, optional
        ``geometry_msgs/PointStamped`` (every message up to ``time_s``, or all without a
        time) or ``sensor_msgs/PointCloud2`` (the message nearest ``time_s``, or the depth's
        time).
    time_s : float, optional
        Seconds from the recording's start; None: the depth topic's first message.

    Returns
    -------
    BagReading

    Raises
    ------
    InputError
        See the module's description; also an image whose size is not its CameraInfo's.
    """
    path = Path(path)
    name = str(path)
    with open_recording(path) as reader:
        depth = message_near(reader, topic, time_s, (POINTCLOUD2, IMAGE), name)
        reading = {"path": name, "depth": depth, "time_s": time_s}
        if depth.msgtype == IMAGE:
            info_topic = info_topic or camera_info_topic(topic)
            if info_topic not in reader.topics:
                raise InputError(f"{name}: no CameraInfo topic {info_topic!r} for the image on "
                                 f"{topic} (give --info-topic); {_topic_list(reader)}")
            info = message_near(reader, info_topic, depth.time_s, (CAMERA_INFO,), name)
            _same_frame(f"the CameraInfo on {info_topic} is", info.frame_id, depth)
            image = depth_from_image(depth.data, topic)
            K = intrinsics_from_camera_info(info.data, info_topic)
            if (K.width, K.height) != (image.shape[1], image.shape[0]):
                raise InputError(f"the image on {topic} is {image.shape[1]} x {image.shape[0]} "
                                 f"pixels but its CameraInfo on {info_topic} is for {K.width} x "
                                 f"{K.height}")
            reading.update(image=image, intrinsics=K, info=info)
        else:
            if info_topic is not None:
                raise InputError(f"{topic} is a PointCloud2; a CameraInfo topic goes with a "
                                 "depth image")
            points, pixels, shape = points_from_pointcloud2(depth.data, True, topic)
            if not len(points):
                raise InputError(f"{topic}: the PointCloud2 at {depth.time_s:.3f} s has no "
                                 "finite point")
            organised = shape[0] > 1
            reading.update(points=points, pixels=pixels if organised else None,
                           image_shape=shape if organised else None)
        if touch_topic is not None:
            reading.update(_read_touches(reader, touch_topic, time_s, depth, name))
    return BagReading(**reading)


def _read_touches(reader, topic: str, time_s, depth: Message, path: str) -> dict:
    kinds = {c.msgtype for c in _connections(reader, topic, (POINT_STAMPED, POINTCLOUD2), path)}
    if kinds == {POINTCLOUD2}:
        msg = message_near(reader, topic, depth.time_s if time_s is None else time_s,
                           (POINTCLOUD2,), path)
        _same_frame(f"the touches on {topic} are", msg.frame_id, depth)
        return {"touches": points_from_pointcloud2(msg.data, topic=topic),
                "touch_messages": (msg,)}
    found = messages_until(reader, topic, time_s, (POINT_STAMPED,), path)
    frames = sorted({m.frame_id for m in found} - {""})
    if len(frames) > 1:
        raise InputError(f"the touches on {topic} are in several frames ({', '.join(frames)}); "
                         "expected all in the depth camera's frame")
    for m in found:
        _same_frame(f"the touches on {topic} are", m.frame_id, depth)
    points = np.array([[m.data.point.x, m.data.point.y, m.data.point.z] for m in found],
                      dtype=np.float64)
    return {"touches": points[np.isfinite(points).all(axis=1)], "touch_messages": tuple(found)}


# ----------------------------------------------------------------------------- bag info

def run_info_cli(args) -> int:
    """Run ``visuotactile bag info``: a recording's length and topics (type, messages)."""
    with open_recording(args.recording) as reader:
        listed = topics(reader)
        length = max(reader.end_time - reader.start_time - 1, 0) / 1e9 if listed else 0.0
        print(f"{args.recording}: {len(listed)} topics, {reader.message_count} messages, "
              f"{length:.3f} s")
        name_w = max((len(t.name) for t in listed), default=0)
        type_w = max((len(_short(t.msgtype)) for t in listed), default=0)
        for t in listed:
            print(f"  {t.name:<{name_w}}  {_short(t.msgtype):<{type_w}}  {t.count:>6}")
    return 0

