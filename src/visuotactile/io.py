"""Point clouds and meshes in and out.

Point clouds are plain ``(N, 3)`` float64 arrays of x, y, z in metres; meshes are
:class:`trimesh.Trimesh`.  The formats are the ones a robotics pipeline produces:

============  =====================================================================
extension     format
============  =====================================================================
``.ply``      PLY, read and written by trimesh (vertices of a mesh PLY are read too)
``.pcd``      PCL's PCD, read and written by pypcd4 (ascii, binary, binary_compressed)
``.xyz``      text, one point per line, whitespace or comma separated, extra
``.txt``      columns ignored, ``#`` comments and a one-line header allowed
``.csv``
``.npy``      NumPy array of shape (N, 3), (N, >3) (first three columns) or a
              structured array with fields x, y, z
============  =====================================================================

Meshes are read and written as ``.ply``, ``.obj``, ``.stl`` and ``.off`` by trimesh
(:func:`encode_mesh` also makes binary glTF, ``.glb``). Two common cases skip trimesh for
speed, with the same results: a binary PLY's vertices are read with ``np.frombuffer``, and a
triangle mesh without colours or normals is written as binary PLY with numpy. Clouds are read from memory too
(``read_cloud(data, format="ply")``), through the same parsers, for uploads.

Precision: ``.npy`` and the text formats keep float64 exactly; PLY and PCD files store
4-byte floats (trimesh's PLY writer always does, and PCL expects ``FLOAT 4`` for x, y, z),
which is about 0.1 micrometre at 1 m.

Non-finite points are kept: :func:`read_cloud` returns every row of the file, NaN rows
(e.g. the invalid pixels of an organised PCD) included, and leaves it to the caller to
drop them (``points[np.isfinite(points).all(axis=1)]``), because whether NaN means "no
return" or "corrupt" depends on the caller.

Every write is atomic (see :func:`atomic_write`): a failure or an interrupt never leaves
a partial file under the requested name.
"""
from __future__ import annotations

import contextlib
import io as _io
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator, Optional

import numpy as np
import trimesh

from .errors import InputError, one_line

__all__ = [
    "cloud_from_depth_image",
    "read_depth_image",
    "read_intrinsics",
    "Intrinsics",
    "write_json_atomic",
    "read_json",
    "check_outputs",
    "write_text_atomic",
    "CLOUD_FORMATS",
    "MESH_FORMATS",
    "MAX_COORDINATE",
    "MESH_ENCODINGS",
    "encode_mesh",
    "read_cloud",
    "write_cloud",
    "read_mesh",
    "write_mesh",
    "atomic_write",
]

#: file extensions :func:`read_cloud` and :func:`write_cloud` understand
CLOUD_FORMATS = (".ply", ".pcd", ".xyz", ".txt", ".csv", ".npy")
#: file extensions :func:`read_mesh` and :func:`write_mesh` understand
MESH_FORMATS = (".ply", ".obj", ".stl", ".off")
#: the formats :func:`encode_mesh` makes: those of :func:`write_mesh` and GLB (binary glTF)
MESH_ENCODINGS = MESH_FORMATS + (".glb",)

_TEXT_FORMATS = (".xyz", ".txt", ".csv")


def _extension(path: Path, formats, what: str) -> str:
    ext = path.suffix.lower()
    if ext not in formats:
        raise InputError(f"{path}: unknown {what} file extension {path.suffix!r}; "
                         f"expected one of {', '.join(formats)}")
    return ext


def _existing_file(path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    return path


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb") -> Iterator[IO]:
    """Open a file for writing that appears under ``path`` only once it is complete.

    The data goes to a temporary file in the same folder (so the final rename stays on
    one file system), which is then renamed over ``path`` with :func:`os.replace`; if the
    block raises, the temporary file is removed and ``path`` is left as it was.  Missing
    parent folders are created.

    Parameters
    ----------
    path : str or Path
        Final file name.
    mode : str
        ``"wb"`` (default) or ``"w"``.

    Yields
    ------
    file
        The open temporary file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        # mkstemp creates the file private (0600); give it the permissions a plain
        # open() would have given it
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _same_file(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: dict, inputs: Optional[dict] = None) -> None:
    """Refuse, before any work, output paths that would fail or destroy something.

    The one guard every command calls on its outputs: an output must not be one of the
    inputs (the same path, or another name of the same file), nor another of the outputs,
    nor an existing folder, nor lie under an existing file.  An input that is a folder
    (``--meshes DIR``) may not hold an output either, so that a build never reads its own
    result back as a mesh.

    Parameters
    ----------
    outputs : dict
        Flag or description -> path (None entries are ignored), e.g.
        ``{"--out": "mesh.ply", "--report": "r.json"}``; include the files a command writes
        beside its main output (a training run's resume file, an evaluation's tables).
    inputs : dict, optional
        Flag -> path (or a list of paths) of what the command reads.

    Raises
    ------
    InputError
        Naming the flag and the conflict.

    Examples
    --------
    >>> check_outputs({"--out": "cloud.ply"}, {"--depth": "cloud.ply"})
    Traceback (most recent call last):
    ...
    visuotactile.errors.InputError: --out cloud.ply is also the input --depth; choose another output name
    """
    seen = {}
    ins = []
    for flag, value in (inputs or {}).items():
        for v in (value if isinstance(value, (list, tuple)) else [value]):
            if v is not None:
                ins.append((flag, Path(v)))
    for flag, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        if path.is_dir():
            raise InputError(f"{flag} {path} is a folder; expected a file name")
        parent = path.parent
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{flag} {path} lies under {parent}, which is a file, not a folder")
        for in_flag, src in ins:
            if _same_file(path, src):
                raise InputError(f"{flag} {path} is also the input {in_flag}; choose another "
                                 "output name")
            if src.is_dir() and src.resolve() in path.resolve().parents:
                raise InputError(f"{flag} {path} lies inside the input folder {in_flag} {src}; "
                                 "write it elsewhere")
        key = path.resolve()
        if key in seen:
            raise InputError(f"{flag} {path} is also {seen[key]}; give each output its own name")
        seen[key] = flag


def write_json_atomic(path, data, indent: int = 1) -> Path:
    """Write ``data`` as JSON through :func:`atomic_write` (NaN written as ``NaN``).

    Returns
    -------
    Path
    """
    import json

    with atomic_write(path, "w") as f:
        json.dump(data, f, indent=indent, allow_nan=True)
    return Path(path)


def read_json(path):
    """Read a results file written by :func:`write_json_atomic`, plain or gzip-compressed.

    The project keeps its large result files under ``docs/results`` gzip-compressed
    (``.json.gz``); the gzip header is recognised by its magic bytes, whatever the name.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    object
        The parsed JSON (``NaN`` read as ``float("nan")``).

    Raises
    ------
    InputError
        If the file is missing or is not JSON.

    Examples
    --------
    >>> import gzip, json, tempfile
    >>> d = tempfile.mkdtemp()
    >>> p = Path(d) / "r.json.gz"
    >>> _ = p.write_bytes(gzip.compress(json.dumps({"n": 3}).encode()))
    >>> read_json(p)
    {'n': 3}
    """
    import gzip
    import json

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    data = path.read_bytes()
    try:
        if data[:2] == b"\x1f\x8b":
            data = gzip.decompress(data)
        return json.loads(data.decode("utf-8"))
    except (OSError, EOFError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"{path}: not a JSON file, plain or gzip-compressed ({e})") from None


def write_text_atomic(path, text: str) -> Path:
    """Write text through :func:`atomic_write`.

    Returns
    -------
    Path
    """
    with atomic_write(path, "w") as f:
        f.write(text)
    return Path(path)


# ---------------------------------------------------------------------------- clouds

def read_cloud(source, format: Optional[str] = None, name: Optional[str] = None) -> np.ndarray:
    """Read a point cloud, from a file or from memory.

    Parameters
    ----------
    source : str, Path, bytes or binary file object
        A ``.ply``, ``.pcd``, ``.xyz``, ``.txt``, ``.csv`` or ``.npy`` file (see the module
        docstring for what each may hold), or such a file's bytes (an upload, a request's
        body) with ``format`` saying which.
    format : str, optional
        The format of in-memory data: an extension, with or without its dot (``"ply"``,
        ``".npy"``); for a path, its extension.
    name : str, optional
        How messages name in-memory data (default ``"the PLY data"``, etc.); for a path,
        the path.

    Returns
    -------
    points : (N, 3) float64
        Every point of the file, in file order; non-finite rows are kept.

    Raises
    ------
    InputError
        If the file is missing, has an unknown extension, cannot be parsed, or does not
        hold three coordinates per point.
    """
    if isinstance(source, (bytes, bytearray, memoryview)) or hasattr(source, "read"):
        ext = "." + str(format or "").lower().lstrip(".")
        label = name or f"the {ext[1:].upper() or 'cloud'} data"
        if ext not in CLOUD_FORMATS:
            raise InputError(f"{label}: unknown point cloud format {format!r}; expected one of "
                             f"{', '.join(e[1:] for e in CLOUD_FORMATS)}")
        data = source.read() if hasattr(source, "read") else bytes(source)
        return _parse_cloud(data, ext, label)
    path = _existing_file(source)
    ext = _extension(path, CLOUD_FORMATS, "point cloud")
    return _parse_cloud(path.read_bytes(), ext, str(path))


def _parse_cloud(data: bytes, ext: str, label: str) -> np.ndarray:
    # one parser per format, whether the bytes came from a file or over the network
    if ext in _TEXT_FORMATS:
        points = _read_text(data, label)
    elif ext == ".npy":
        points = _read_npy(data, label)
    else:
        try:
            points = _read_pcd(data, label) if ext == ".pcd" else _read_ply(data)
        except InputError:
            raise
        # the parsers raise whatever their internals hit on a corrupt file (KeyError,
        # struct.error, UnicodeDecodeError, ...); all of them mean "not a readable cloud"
        except Exception as exc:
            # one line, however long the parser's own report (pydantic's is 16 lines)
            detail = one_line(exc, 160)
            raise InputError(f"{label}: cannot read as a {ext[1:].upper()} point cloud "
                             f"({type(exc).__name__}: {detail})") from exc
    # a signalling NaN (a damaged float32) raises numpy's "invalid" flag as it widens; it
    # stays NaN, and complete() drops non-finite points with its own warning
    with np.errstate(invalid="ignore"):
        return np.ascontiguousarray(points, dtype=np.float64)


#: PLY's scalar property types -> numpy's (the PLY specification, Turk 1994)
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4",
              "double": "f8", "float64": "f8"}


def _binary_ply_vertices(data: bytes) -> Optional[np.ndarray]:
    """The x, y, z of a binary PLY whose first element is its vertices, read in place.

    A point cloud from a robot (and the body of a service request) is most often this:
    binary vertices with scalar properties, perhaps followed by faces. numpy reads them
    straight from the bytes (``np.frombuffer``), some 50 times faster than trimesh's
    loader (0.6 ms against 32 ms for 300,000 points). Anything else -- ASCII, list
    properties among the vertices, a header that does not parse, a file shorter than its
    header says -- returns None, and trimesh reads it (and words its errors).
    """
    end = data.find(b"end_header", 0, 65536)
    if not data.startswith(b"ply") or end < 0:
        return None
    stop = data.find(b"\n", end)
    if stop < 0:
        return None
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        return None
    order = None
    count, fields = None, []
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(words[1])
            if order is None:
                return None               # ASCII
        elif words[0] == "element":
            if count is not None:         # the vertices' properties are all read
                break
            if len(words) != 3 or words[1] != "vertex" or not words[2].isdigit():
                return None
            count = int(words[2])
        elif words[0] == "property" and count is not None and order is not None:
            if len(words) != 3 or words[1] not in _PLY_TYPES:
                return None               # a list property, or one of unknown type
            fields.append((words[2], order + _PLY_TYPES[words[1]]))
        else:
            return None
    if order is None or count is None:
        return None
    names = [n for n, _ in fields]
    if len(set(names)) != len(names) or not {"x", "y", "z"} <= set(names):
        return None
    dtype = np.dtype(fields)
    if len(data) - (stop + 1) < count * dtype.itemsize:
        return None
    rows = np.frombuffer(data, dtype=dtype, count=count, offset=stop + 1)
    points = np.empty((count, 3))
    for i, axis in enumerate("xyz"):
        points[:, i] = rows[axis]
    return points


def _read_ply(data: bytes) -> np.ndarray:
    points = _binary_ply_vertices(data)
    if points is not None:
        return points
    geometry = trimesh.load(_io.BytesIO(data), file_type="ply", process=False)
    if isinstance(geometry, trimesh.Scene):  # what trimesh makes of a PLY with 0 vertices
        parts = [g.vertices for g in geometry.geometry.values() if hasattr(g, "vertices")]
        return np.concatenate(parts) if parts else np.empty((0, 3))
    return np.asarray(geometry.vertices, dtype=np.float64).reshape(-1, 3)


def _read_pcd(data: bytes, label: str) -> np.ndarray:
    from pypcd4 import PointCloud  # imported here: only PCD users pay for it

    cloud = PointCloud.from_fileobj(_io.BytesIO(data))
    missing = [f for f in ("x", "y", "z") if f not in cloud.fields]
    if missing:
        raise InputError(f"{label}: PCD file has fields {list(cloud.fields)}; "
                         f"expected x, y and z (missing {', '.join(missing)})")
    return cloud.numpy(("x", "y", "z"))


def _is_number_row(tokens) -> bool:
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return True


def _read_text(data: bytes, label: str) -> np.ndarray:
    try:
        text = data.decode()
    except UnicodeDecodeError as exc:
        raise InputError(f"{label}: not a text point cloud ({exc})") from exc
    rows = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].replace(",", " ").replace(";", " ").strip()
        if line:
            rows.append(line)
    # tolerate one header line ("x y z", "X,Y,Z,intensity") as spreadsheet exports have
    if rows and not _is_number_row(rows[0].split()):
        rows = rows[1:]
    if not rows:
        return np.empty((0, 3))
    try:
        data = np.loadtxt(rows, ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{label}: expected rows of at least 3 numbers (x y z ...) with the "
                         f"same number of columns; {exc}") from exc
    if data.shape[1] < 3:
        raise InputError(f"{label}: expected at least 3 columns (x y z); "
                         f"found {data.shape[1]}")
    return data[:, :3]


def _read_npy(data: bytes, label: str) -> np.ndarray:
    try:
        array = np.load(_io.BytesIO(data), allow_pickle=False)
    # a damaged header makes numpy's parser raise what it hits (ValueError, EOFError, and
    # tokenize.TokenError or SyntaxError from reading the header's dict)
    except Exception as exc:
        raise InputError(f"{label}: cannot read as a .npy array ({type(exc).__name__}: "
                         f"{one_line(exc, 160)})") from exc
    if not isinstance(array, np.ndarray):      # an .npz archive
        raise InputError(f"{label}: cannot read as a .npy array (it is an .npz archive); "
                         "expected one array saved by numpy.save")
    if array.dtype.names is not None:
        if not {"x", "y", "z"} <= set(array.dtype.names):
            raise InputError(f"{label}: structured array has fields {array.dtype.names}; "
                             "expected x, y and z")
        return np.stack([array[f].ravel() for f in ("x", "y", "z")], axis=1)
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise InputError(f"{label}: array has dtype {array.dtype}; expected real numbers")
    if array.ndim != 2 or array.shape[1] < 3:
        raise InputError(f"{label}: array has shape {array.shape}; expected (N, 3) "
                         "or (N, >3) with x, y, z in the first three columns")
    return array[:, :3]


def _as_cloud(points) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"points must be an (N, 3) array of numbers; {exc}") from exc
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of x, y, z; got shape {pts.shape}")
    return pts


def write_cloud(path, points) -> Path:
    """Write a point cloud, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its extension picks the format (``.ply`` binary, ``.pcd`` binary,
        ``.xyz``/``.txt`` space separated, ``.csv`` comma separated, ``.npy``).
    points : (N, 3) array_like
        x, y, z in metres.  Non-finite values are written as they are.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = _extension(path, CLOUD_FORMATS, "point cloud")
    pts = _as_cloud(points)
    with atomic_write(path) as f:
        if ext == ".ply":
            if len(pts) == 0:
                # trimesh cannot export an empty cloud; an empty PLY is still valid
                f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
                        b"property float x\nproperty float y\nproperty float z\nend_header\n")
            else:
                trimesh.PointCloud(pts).export(file_obj=f, file_type="ply")
        elif ext == ".pcd":
            from pypcd4 import PointCloud

            PointCloud.from_points(pts.astype(np.float32), ("x", "y", "z"),
                                   (np.float32,) * 3).save(f)
        elif ext == ".npy":
            np.save(f, pts)
        else:
            # %.17g round-trips every float64 exactly
            np.savetxt(f, pts, fmt="%.17g", delimiter="," if ext == ".csv" else " ")
    return path


# ---------------------------------------------------------------------------- meshes

#: the largest vertex coordinate :func:`read_mesh` accepts (1 km in millimetres)
MAX_COORDINATE = 1e6


def read_mesh(path) -> trimesh.Trimesh:
    """Read a triangle mesh, as it is in the file (no centring or scaling).

    Multi-part files (OBJ groups, scenes) are concatenated into one mesh in the file's
    frame; duplicate vertices are merged; textures and materials are dropped, since only
    the geometry is used.

    Parameters
    ----------
    path : str or Path
        A ``.ply``, ``.obj``, ``.stl`` or ``.off`` file.

    Returns
    -------
    trimesh.Trimesh

    Raises
    ------
    InputError
        If the file is missing, has an unknown extension, cannot be parsed, has no
        triangles, or has non-finite vertex coordinates or ones beyond
        :data:`MAX_COORDINATE`.
    """
    path = _existing_file(path)
    ext = _extension(path, MESH_FORMATS, "mesh")
    try:
        # process=False keeps non-finite vertices so that they can be reported below
        # instead of being dropped silently by trimesh's processing; numpy's warnings about
        # them (the STL reader casts a NaN while it groups vertices) would only precede
        # that report
        with np.errstate(invalid="ignore", over="ignore"):
            loaded = trimesh.load_mesh(path, file_type=ext[1:], process=False)
    except Exception as exc:  # parsers raise assorted errors on corrupt input
        detail = one_line(exc, 160)
        raise InputError(f"{path}: cannot read as a {ext[1:].upper()} mesh "
                         f"({type(exc).__name__}: {detail})") from exc
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry()
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))))
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    if len(faces) == 0:
        raise InputError(f"{path}: file holds no triangles (empty, corrupt, or a point "
                         "cloud); expected a triangle mesh")
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise InputError(f"{path}: {bad} of {len(vertices)} vertices have non-finite "
                         "coordinates; expected finite x, y, z")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 \
            or faces.max() >= len(vertices):
        raise InputError(f"{path}: its faces refer to vertices it does not have (damaged "
                         f"file; {len(vertices)} vertices, face indices up to {faces.max()})")
    largest = float(np.abs(vertices).max())
    if largest > MAX_COORDINATE:
        # a flipped bit in a float makes such a value; trimesh's vertex merging would
        # overflow on it and join vertices that have nothing in common
        raise InputError(f"{path}: a vertex coordinate is {largest:.3g}, beyond "
                         f"{MAX_COORDINATE:.0e}; expected an object's size in metres or "
                         "millimetres (a damaged file?)")
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=True)


def write_mesh(path, mesh: trimesh.Trimesh) -> Path:
    """Write a triangle mesh, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its extension picks the format (``.ply`` and ``.stl`` binary,
        ``.obj`` and ``.off`` text).
    mesh : trimesh.Trimesh

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    ext = _extension(path, MESH_FORMATS, "mesh")
    data = encode_mesh(mesh, ext, name=str(path))
    with atomic_write(path) as f:
        f.write(data)
    return path


def encode_mesh(mesh: trimesh.Trimesh, format: str, name: str = "the mesh") -> bytes:
    """A triangle mesh as the bytes of a file (what :func:`write_mesh` writes, or an answer
    sent over the network).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    format : str
        One of :data:`MESH_ENCODINGS`, with or without its dot (``"ply"``, ``".glb"``):
        PLY and STL binary, OBJ and OFF text, GLB (binary glTF 2.0, which web viewers and
        game engines read).
    name : str
        How messages name the mesh.

    Returns
    -------
    bytes
    """
    ext = "." + str(format).lower().lstrip(".")
    if ext not in MESH_ENCODINGS:
        raise InputError(f"{name}: unknown mesh format {format!r}; expected one of "
                         f"{', '.join(e[1:] for e in MESH_ENCODINGS)}")
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{name}: expected a trimesh.Trimesh to write; got "
                         f"{type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError(f"{name}: refusing to write a mesh with no triangles")
    if ext == ".ply" and _plain_mesh(mesh):
        return _binary_ply(mesh.vertices, mesh.faces)
    data = mesh.export(file_type=ext[1:])
    return data.encode() if isinstance(data, str) else bytes(data)


#: the header trimesh's PLY exporter writes for a mesh of vertices and triangles alone
_PLY_HEADER = ("ply\nformat binary_little_endian 1.0\ncomment https://github.com/mikedh/trimesh\n"
               "element vertex {v}\nproperty float x\nproperty float y\nproperty float z\n"
               "element face {f}\nproperty list uchar int vertex_indices\nend_header\n")
_PLY_FACE = np.dtype([("count", "<u1"), ("index", "<i4", (3,))])


def _plain_mesh(mesh: trimesh.Trimesh) -> bool:
    # what trimesh's exporter would write beside the vertices and faces: cached vertex
    # normals, colours, texture coordinates, per-vertex or per-face attributes
    return (mesh.faces.shape[1] == 3 and "vertex_normals" not in mesh._cache.cache
            and mesh.visual.kind is None and not getattr(mesh, "vertex_attributes", None)
            and not getattr(mesh, "face_attributes", None))


def _binary_ply(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """A triangle mesh as binary little-endian PLY, the bytes trimesh's exporter writes.

    Written with numpy directly: trimesh's exporter first verifies the mesh's cache (hashing
    its arrays) and fills its structured arrays field by field, about 1 ms of a served
    completion's answer on a 23,000-face mesh, against about 0.1 ms here. The same bytes
    (tests/test_io.py compares them), 4-byte floats as trimesh writes them.
    """
    packed = np.empty(len(faces), dtype=_PLY_FACE)
    packed["count"] = 3
    packed["index"] = faces
    header = _PLY_HEADER.format(v=len(vertices), f=len(faces)).encode()
    return b"".join((header, np.asarray(vertices, dtype="<f4").tobytes(), packed.tobytes()))


# A depth camera's image is read where the camera's model lives; its cloud is offered here
# too, beside the other ways a cloud comes in.
from .depth_image import (Intrinsics, cloud_from_depth_image, read_depth_image,  # noqa: E402
                          read_intrinsics)
