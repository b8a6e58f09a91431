"""Depth images and camera intrinsics: what a robot's depth camera gives, as a cloud.

A depth camera delivers an image whose pixel ``(u, v)`` (column, row) holds the depth ``z``
of what it sees, and the pinhole intrinsics ``fx, fy, cx, cy`` that place the pixel's ray.
Back-projection is the pinhole model inverted (Hartley and Zisserman, *Multiple View
Geometry*, section 6.1), in the camera's optical frame the rest of the package uses (+z
forward, +x right, +y down)::

    x = (u - cx) z / fx,    y = (v - cy) z / fy

Images are read as they come from ROS drivers and datasets:

=============  ==========================================================================
extension      depth
=============  ==========================================================================
``.png``       16-bit unsigned integers in millimetres (the ROS ``16UC1`` convention)
``.npy``       float32 or float64 in metres (an integer array is read as millimetres)
``.tif(f)``    the same as ``.npy``
=============  ==========================================================================

``--depth-scale`` overrides the unit (metres per stored unit).  Zero, negative and
non-finite depths mean "no return" and give no point.  Intrinsics are a JSON object
``{"fx", "fy", "cx", "cy", "width", "height"}`` (or with ``"K"``, the 3 x 3 matrix, in place
of the four numbers), or a ROS ``sensor_msgs/CameraInfo`` as YAML (``K`` or ``k``, or the
``camera_matrix`` of ROS's camera calibration files).
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .errors import InputError, one_line

__all__ = ["Intrinsics", "read_intrinsics", "read_depth_image", "read_mask",
           "cloud_from_depth_image", "DEPTH_IMAGE_FORMATS"]

DEPTH_IMAGE_FORMATS = (".png", ".npy", ".tif", ".tiff")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth camera, in pixels.

    Parameters
    ----------
    fx, fy : float
        Focal lengths.
    cx, cy : float
        Principal point (column, row).
    width, height : int
        Image size the intrinsics belong to.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise InputError(f"intrinsics need finite fx, fy > 0 and finite cx, cy; got "
                             f"fx={self.fx}, fy={self.fy}, cx={self.cx}, cy={self.cy}")
        if self.width < 1 or self.height < 1:
            raise InputError(f"intrinsics need a positive width and height; got "
                             f"{self.width} x {self.height}")

    @classmethod
    def from_matrix(cls, K, width: int, height: int) -> "Intrinsics":
        """From a 3 x 3 camera matrix (or its 9 numbers in row order)."""
        try:
            K = np.asarray(K, dtype=np.float64).reshape(3, 3)
        except (TypeError, ValueError):
            raise InputError(f"a camera matrix K must be 9 numbers (3 x 3); got {K!r}") from None
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                   int(width), int(height))


def _number(d: dict, key: str, path) -> float:
    if key not in d:
        raise InputError(f"{path}: the intrinsics lack {key!r}; expected fx, fy, cx, cy, "
                         "width and height (or K, width and height)")
    try:
        return float(d[key])
    except (TypeError, ValueError):
        raise InputError(f"{path}: {key} must be a number; got {d[key]!r}") from None


def _in_memory(source) -> bool:
    return isinstance(source, (bytes, bytearray, memoryview)) or hasattr(source, "read")


def _bytes_and_label(source, format, what: str):
    """(bytes, extension, how to name it) of in-memory data given with its format."""
    ext = "." + str(format or "").lower().lstrip(".")
    data = source.read() if hasattr(source, "read") else bytes(source)
    return data, ext, f"the {what}"


def read_intrinsics(path, format: Optional[str] = None) -> Intrinsics:
    """Read camera intrinsics from JSON or a ROS ``CameraInfo`` YAML file.

    Parameters
    ----------
    path : str, Path, bytes or binary file object
        ``.json`` (``fx fy cx cy width height``, or ``K width height``) or ``.yaml`` /
        ``.yml`` (``sensor_msgs/CameraInfo``: ``K`` or ``k``, ``width``, ``height``; or a
        camera calibration file: ``camera_matrix.data``, ``image_width``, ``image_height``);
        or such a file's bytes, with ``format``.
    format : str, optional
        With bytes: ``"json"`` or ``"yaml"`` (with or without a dot).

    Returns
    -------
    Intrinsics

    Raises
    ------
    InputError
        A missing or unreadable file, or one without the numbers.
    """
    if _in_memory(path):
        data, suffix, path = _bytes_and_label(path, format, "intrinsics")
        text = data.decode(errors="replace")
    else:
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such intrinsics file")
        text = path.read_text(errors="replace")
        suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise InputError(f"{path}: not JSON ({exc})") from None
    elif suffix in (".yaml", ".yml"):
        import yaml

        try:
            d = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InputError(f"{path}: not YAML ({one_line(exc)})") from None
    else:
        raise InputError(f"{path}: unknown intrinsics format {suffix!r}; expected .json, "
                         ".yaml or .yml")
    if not isinstance(d, dict):
        raise InputError(f"{path}: expected a mapping of the intrinsics; got {type(d).__name__}")
    if "camera_matrix" in d:          # ROS camera_calibration output
        cm = d["camera_matrix"]
        data = cm.get("data") if isinstance(cm, dict) else cm
        return Intrinsics.from_matrix(data, _number(d, "image_width", path),
                                      _number(d, "image_height", path))
    K = d.get("K", d.get("k"))
    if K is not None:
        return Intrinsics.from_matrix(K, _number(d, "width", path), _number(d, "height", path))
    return Intrinsics(*(_number(d, k, path) for k in ("fx", "fy", "cx", "cy")),
                      int(_number(d, "width", path)), int(_number(d, "height", path)))


def _image_source(path, format, what: str):
    """(source to decode, extension, how to name it) of a path, or of bytes with a format."""
    if _in_memory(path):
        data, ext, label = _bytes_and_label(path, format, what)
        return io.BytesIO(data), ext, label
    path = Path(path)
    return path, path.suffix.lower(), str(path)


def _read_image(source, ext: str, label: str) -> np.ndarray:
    if ext not in DEPTH_IMAGE_FORMATS:
        raise InputError(f"{label}: unknown depth image format {ext!r}; expected one of "
                         f"{', '.join(DEPTH_IMAGE_FORMATS)}")
    if isinstance(source, Path) and not source.is_file():
        raise InputError(f"{label}: no such file")
    try:
        if ext == ".npy":
            img = np.load(source, allow_pickle=False)
        elif ext == ".png":
            import imageio.v3 as iio

            # pillow, the PNG plugin, alone: a damaged file is not offered to every other
            # plugin imageio has (DICOM and the like)
            img = iio.imread(source, plugin="pillow", extension=".png")
        else:
            import tifffile

            img = tifffile.imread(source)
    except Exception as exc:   # decoders raise assorted errors on a damaged file
        detail = one_line(exc, 160)
        raise InputError(f"{label}: cannot read as a {ext[1:].upper()} image "
                         f"({type(exc).__name__}: {detail})") from None
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim != 2 or img.dtype.kind not in "uif":
        raise InputError(f"{label}: expected a single-channel image of numbers; got shape "
                         f"{img.shape} and dtype {img.dtype}")
    return img


def read_depth_image(path, depth_scale: Optional[float] = None,
                     format: Optional[str] = None) -> np.ndarray:
    """A depth image in metres.

    Parameters
    ----------
    path : str, Path, bytes or binary file object
        ``.png`` (16-bit millimetres), ``.npy`` or ``.tif`` (float metres, or integer
        millimetres); or such a file's bytes, with ``format``.
    depth_scale : float, optional
        Metres per stored unit, overriding the format's (e.g. ``0.0001`` for a 0.1 mm
        sensor).
    format : str, optional
        With bytes: ``"png"``, ``"npy"``, ``"tif"`` or ``"tiff"`` (with or without a dot).

    Returns
    -------
    (height, width) float64
        Metres; NaN where there is no return.
    """
    source, ext, label = _image_source(path, format, "depth image")
    img = _read_image(source, ext, label)
    if depth_scale is None:
        depth_scale = 0.001 if img.dtype.kind in "ui" else 1.0
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"the depth scale must be a positive number of metres per unit; "
                         f"got {depth_scale}")
    if ext == ".png" and img.dtype != np.uint16:
        raise InputError(f"{label}: a PNG depth image must be 16-bit (millimetres); got "
                         f"{img.dtype}, an ordinary picture?")
    depth = img.astype(np.float64) * float(depth_scale)
    depth[~(depth > 0)] = np.nan
    return depth


def read_mask(path, shape: Optional[tuple] = None, format: Optional[str] = None) -> np.ndarray:
    """A mask image (non-zero: the object) as bool, checked against an image shape.

    ``path`` may be bytes, with ``format`` (as for :func:`read_depth_image`).
    """
    source, ext, label = _image_source(path, format, "mask")
    if ext not in DEPTH_IMAGE_FORMATS:
        raise InputError(f"{label}: unknown mask format {ext!r}; expected one of "
                         f"{', '.join(DEPTH_IMAGE_FORMATS)}")
    mask = _read_image(source, ext, label) != 0
    if shape is not None and mask.shape != tuple(shape):
        raise InputError(f"{label}: the mask is {mask.shape[1]} x {mask.shape[0]} pixels but "
                         f"the depth image is {shape[1]} x {shape[0]}")
    return mask


def cloud_from_depth_image(depth, intrinsics: Intrinsics, mask=None,
                           depth_scale: float = 1.0, return_pixels: bool = False):
    """Back-project a depth image into a cloud in the camera's optical frame.

    Parameters
    ----------
    depth : (height, width) array or path
        Depths (times ``depth_scale`` gives metres); zero, negative and non-finite pixels
        give no point.  A path is read with :func:`read_depth_image` (its own unit).
    intrinsics : Intrinsics or path
    mask : (height, width) bool array or path, optional
        Only pixels where it is true (non-zero) become points.
    depth_scale : float
        Metres per unit of an array ``depth`` (ignored for a path, whose format says).
    return_pixels : bool
        Also return the (row, column) pixel of every point.

    Returns
    -------
    (N, 3) float64
        One point per valid pixel, row by row.
    pixels : (N, 2) int, optional

    Examples
    --------
    >>> K = Intrinsics(fx=500.0, fy=500.0, cx=1.5, cy=1.0, width=4, height=3)
    >>> img = np.full((3, 4), 1.0)                  # a wall 1 m away
    >>> pts = cloud_from_depth_image(img, K)
    >>> pts.shape, pts[0].tolist()                  # pixel (0, 0): up and to the left
    ((12, 3), [-0.003, -0.002, 1.0])
    """
    if isinstance(intrinsics, (str, Path)):
        intrinsics = read_intrinsics(intrinsics)
    if not isinstance(intrinsics, Intrinsics):
        raise InputError(f"intrinsics must be an Intrinsics or a file; got "
                         f"{type(intrinsics).__name__}")
    if isinstance(depth, (str, Path)):
        z = read_depth_image(depth)
    else:
        try:
            z = np.asarray(depth, dtype=np.float64) * float(depth_scale)
        except (TypeError, ValueError):
            raise InputError("depth must be a 2-D array of numbers or an image file") from None
    if z.ndim != 2:
        raise InputError(f"a depth image must be 2-D (height, width); got shape {z.shape}")
    h, w = z.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise InputError(f"the depth image is {w} x {h} pixels but the intrinsics are for "
                         f"{intrinsics.width} x {intrinsics.height}")
    with np.errstate(invalid="ignore"):
        valid = (z > 0) & (z < np.inf)               # NaN compares False
    if mask is not None:
        m = read_mask(mask, z.shape) if isinstance(mask, (str, Path)) else np.asarray(mask)
        if m.shape != z.shape:
            raise InputError(f"the mask is {m.shape[1]} x {m.shape[0]} pixels but the depth "
                             f"image is {w} x {h}")
        valid &= m.astype(bool)
    v, u = np.nonzero(valid)
    zz = z[valid]                                    # row by row, as nonzero
    # each column's and row's ray slope once, then one product per point (a camera's
    # 300,000 pixels in 6 ms instead of 8)
    points = np.empty((len(zz), 3))
    points[:, 0] = ((np.arange(w) - intrinsics.cx) / intrinsics.fx)[u] * zz
    points[:, 1] = ((np.arange(h) - intrinsics.cy) / intrinsics.fy)[v] * zz
    points[:, 2] = zz
    if return_pixels:
        return points, np.stack([v, u], axis=1)
    return points
