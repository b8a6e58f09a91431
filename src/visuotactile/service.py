"""The completion service: ``visuotactile serve``, shape completion over HTTP.

A robot's perception stack (ROS nodes, a notebook, another language) sends one view and gets
the completed mesh back, without loading a network per call or importing this package. The
app (:func:`create_app`, FastAPI) keeps one :class:`~visuotactile.completion.completer.Completer`
per method, its network loaded once, and answers:

``POST /complete?method=cnn&format=ply``
    The depth cloud as the body, its format chosen by ``Content-Type``
    (``application/x-ply``, ``application/x-pcd``, ``application/x-npy``, ``text/plain`` for
    XYZ; or ``application/octet-stream`` with ``?cloud_format=ply``); or
    ``multipart/form-data`` with a ``depth`` cloud file and an optional ``tactile`` one, or
    a ``depth_image`` (PNG, NPY, TIFF), its ``intrinsics`` (JSON or a ROS CameraInfo YAML)
    and an optional ``mask``. Query options: ``symmetric=true`` (network methods),
    ``depth_scale`` (a depth image's metres per unit), ``next_move=true`` (network methods;
    ``candidates=N``): the report's ``next_move`` is the guarded move to make next, as
    ``visuotactile complete --next-move`` writes it (camera frame). The answer is the mesh file (PLY,
    OBJ, STL, OFF or GLB by ``format``) with the report of ``visuotactile complete
    --report`` (grid, mesh, timings, warnings) as compact JSON in the ``X-Report`` header;
    its mesh's ``watertight`` and ``volume_m3`` are left out (null) unless
    ``report=full``, since checking them takes longer than all the service's own work.
``GET /health``
    ``{"status": "ok", ...}``: version, device, networks loaded, requests in flight.
``GET /methods``
    Every method, whether it runs a network, its options, and the shipped networks' model
    cards.

Bad input is a 4xx answer whose JSON body is ``{"error": "..."}``, the one-line message
``visuotactile complete`` prints for the same input: 400 for what cannot be read or
completed, 413 for a body over ``max_body_mb``, 415 for a content type it does not take,
422 for a view whose completion is empty, 503 while ``max_concurrent`` completions are in
progress (with ``Retry-After``). A failure never takes the server down: each request is its
own.

The clouds, images and meshes go through :mod:`visuotactile.io` and
:mod:`visuotactile.depth_image`, the readers the command line uses, from memory. Completion is
CPU-bound work, so it runs in a thread pool, leaving the event loop free to answer ``/health``
and to refuse what is too much. FastAPI, uvicorn and python-multipart are the ``serve`` extra
(``pip install visuotactile[serve]``); the rest of the package does not need them.
"""

import asyncio
import contextlib
import dataclasses
import json
import logging
import os
import threading
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from types import SimpleNamespace
from typing import Optional

import numpy as np

from . import __version__, io
from .errors import InputError, one_line

__all__ = ["create_app", "serve", "run_cli", "ServiceConfig", "parse_query", "read_view",
           "complete_openapi", "CLOUD_CONTENT_TYPES", "MESH_CONTENT_TYPES"]

log = logging.getLogger("visuotactile.service")

#: Content-Type of a request body -> the cloud format it holds
CLOUD_CONTENT_TYPES = {
    "application/x-ply": "ply", "application/ply": "ply", "model/ply": "ply",
    "application/x-pcd": "pcd", "application/pcd": "pcd",
    "application/x-npy": "npy", "application/npy": "npy",
    "text/plain": "xyz", "text/csv": "csv",
}
#: Content-Type of a multipart part (without a file name's extension) -> its format
PART_CONTENT_TYPES = {**CLOUD_CONTENT_TYPES, "image/png": "png", "image/tiff": "tiff",
                      "application/json": "json", "application/x-yaml": "yaml",
                      "application/yaml": "yaml", "text/yaml": "yaml"}
#: answer format -> its Content-Type
MESH_CONTENT_TYPES = {"ply": "application/x-ply", "obj": "model/obj", "stl": "model/stl",
                      "off": "application/x-off", "glb": "model/gltf-binary"}
#: the query parameters of ``POST /complete``
QUERY_PARAMETERS = ("method", "format", "cloud_format", "symmetric", "depth_scale", "report",
                    "next_move", "candidates")
#: most candidate moves ``?candidates=`` may ask to be weighed
MAX_CANDIDATES = 1024
#: ``?report=``: the report without (default) or with the mesh's watertight and volume checks
REPORTS = ("summary", "full")
#: the parts of a multipart ``POST /complete``
PARTS = ("depth", "tactile", "depth_image", "intrinsics", "mask")
#: an ``X-Report`` header longer than this (a view with very many warnings) keeps only
#: the count of its warnings; HTTP clients refuse headers of some tens of kilobytes
MAX_REPORT_HEADER = 8000


class ServiceError(InputError):
    """Bad input with the HTTP status that says what kind (400 unless given)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class ServiceConfig:
    """How the service runs: what :func:`create_app` and ``visuotactile serve`` take.

    Attributes
    ----------
    device : str
        Where the networks run (``"auto"``, ``"cpu"``, ``"cuda"``).
    precision : str
        ``"fp32"`` or ``"bf16"`` (:mod:`visuotactile.models.precision`).
    max_body_mb : float
        Largest request body, megabytes (a 2-million-point binary PLY is 24 MB).
    max_concurrent : int
        Completions in progress at once; more are refused with 503.
    threads : int
        Completions computed at once (a thread pool); the others wait their turn.
    batch_window_ms : float
        0: every view runs its own forward pass. Above 0 (default 2): while the service is
        busy, views of a network method that arrive within this many milliseconds of each
        other share one forward pass
        (:meth:`~visuotactile.completion.completer.Completer.complete_batch`), up to
        ``max_batch``; a view that finds the service idle starts at once.
    max_batch : int
    preload : bool
        Load the networks when the app is made (else at their first request).
    """

    device: str = "auto"
    precision: str = "fp32"
    max_body_mb: float = 50.0
    max_concurrent: int = 32
    threads: int = 2
    batch_window_ms: float = 2.0
    max_batch: int = 8
    preload: bool = True

    def __post_init__(self):
        if not (self.max_body_mb > 0):
            raise InputError(f"--max-body-mb must be above 0; got {self.max_body_mb}")
        for name in ("max_concurrent", "threads", "max_batch"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"--{name.replace('_', '-')} must be at least 1; got "
                                 f"{getattr(self, name)}")
        if self.batch_window_ms < 0:
            raise InputError(f"--batch-window-ms must be 0 or more; got {self.batch_window_ms}")

    @property
    def max_body_bytes(self) -> int:
        return int(self.max_body_mb * 1024 * 1024)


# ----------------------------------------------------------------------------- requests

@dataclass
class View:
    """One request's view, read: the clouds and how the report names them."""

    depth: np.ndarray
    tactile: Optional[np.ndarray] = None
    depth_name: Optional[str] = None
    depth_image_name: Optional[str] = None
    tactile_name: Optional[str] = None
    read_s: float = 0.0


@dataclass(frozen=True)
class Query:
    """The checked query of ``POST /complete``."""

    method: str = "cnn"
    format: str = "ply"
    cloud_format: Optional[str] = None
    symmetric: bool = False
    depth_scale: Optional[float] = None
    report: str = "summary"
    options: dict = field(default_factory=dict)
    next_move: bool = False
    candidates: int = 64


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def _flag(params, name: str) -> bool:
    """A true-or-false query parameter (false when absent)."""
    text = params.get(name, "false").lower()
    if text not in _TRUE + _FALSE:
        raise ServiceError(f"{name} must be true or false; got {params[name]!r}")
    return text in _TRUE


def complete_openapi(methods, network_methods) -> dict:
    """The OpenAPI description of ``POST /complete``, which FastAPI cannot infer.

    The handler reads the raw body (a cloud in one of several formats, or a multipart form),
    so its query parameters, bodies and answers are written out here from the same
    constants :func:`parse_query` and :func:`read_view` check against: ``/docs`` then shows
    a usable form, and a client generated from ``/openapi.json`` knows what to send.

    Parameters
    ----------
    methods : collection of str
        The methods served.
    network_methods : collection of str
        Those that run a network.

    Returns
    -------
    dict
        ``parameters``, ``requestBody`` and ``responses`` of the operation (FastAPI's
        ``openapi_extra``).
    """
    flag = {"type": "string", "enum": list(_TRUE + _FALSE), "default": "false"}
    networks = ", ".join(network_methods)
    parameters = [
        ("method", {"type": "string", "enum": sorted(methods), "default": "cnn"},
         "the completion method"),
        ("format", {"type": "string", "enum": list(MESH_CONTENT_TYPES), "default": "ply"},
         "the answer's mesh format"),
        ("cloud_format", {"type": "string", "enum": [e[1:] for e in io.CLOUD_FORMATS]},
         "the body's cloud format, for a body sent as application/octet-stream"),
        ("symmetric", flag, f"average the network over the grid's 8 mirror images ({networks})"),
        ("depth_scale", {"type": "number", "exclusiveMinimum": 0},
         "a depth image's metres per unit (default: 0.001 for integer pixels, 1 for float)"),
        ("report", {"type": "string", "enum": list(REPORTS), "default": "summary"},
         "full: the X-Report header also checks the mesh's watertightness and volume"),
        ("next_move", flag, f"the report's next_move is the guarded move to make next ({networks})"),
        ("candidates", {"type": "integer", "minimum": 1, "maximum": MAX_CANDIDATES,
                        "default": 64}, "candidate moves weighed, with next_move=true"),
    ]
    binary = {"type": "string", "format": "binary"}
    # an empty body is refused: the view is the body
    body = dict(binary, minLength=1)
    content = {ct: {"schema": body} for ct in CLOUD_CONTENT_TYPES}
    content["application/octet-stream"] = {"schema": body}
    from .depth_image import DEPTH_IMAGE_FORMATS

    def names(formats):
        return ", ".join(e[1:].upper() for e in formats)

    parts = {"depth": f"the depth cloud ({names(io.CLOUD_FORMATS)}; by file name or part type)",
             "tactile": "the touches, a cloud in the camera frame (optional)",
             "depth_image": f"a depth image ({names(DEPTH_IMAGE_FORMATS)}), instead of depth",
             "intrinsics": "the depth image's camera: JSON or a ROS CameraInfo YAML",
             "mask": "the object's pixels in the depth image (optional)"}
    content["multipart/form-data"] = {"schema": {
        "type": "object",
        "properties": {name: dict(binary, description=text) for name, text in parts.items()},
        # a cloud, or a depth image with its camera; never both
        "oneOf": [{"required": ["depth"], "not": {"required": ["depth_image"]}},
                  {"required": ["depth_image", "intrinsics"], "not": {"required": ["depth"]}}]}}
    error = {"application/json": {"schema": {
        "type": "object", "properties": {"error": {"type": "string"}}, "required": ["error"]}}}
    return {
        "parameters": [{"name": name, "in": "query", "required": False, "schema": schema,
                        "description": text} for name, schema, text in parameters],
        "requestBody": {"required": True, "content": content,
                        "description": "one view: a depth cloud as the body, or a multipart "
                                       "form with a cloud or a depth image and its intrinsics"},
        "responses": {
            "200": {"description": "the completed mesh; the report (grid, mesh, timings, "
                                   "warnings) is compact JSON in the X-Report header",
                    "headers": {"X-Report": {"schema": {"type": "string"}}},
                    "content": {ct: {"schema": binary} for ct in MESH_CONTENT_TYPES.values()}},
            "400": {"description": "the view cannot be read or completed", "content": error},
            "413": {"description": "the body is over the service's max_body_mb",
                    "content": error},
            "415": {"description": "a content type the service does not take",
                    "content": error},
            "422": {"description": "the completion is empty", "content": error},
            "503": {"description": "max_concurrent completions in progress; see Retry-After",
                    "headers": {"Retry-After": {"schema": {"type": "integer"}}},
                    "content": error},
        },
    }


def parse_query(params, methods, network_methods) -> Query:
    """Check the query parameters of ``POST /complete``.

    Parameters
    ----------
    params : mapping of str to str
        The request's query parameters (each at most once).
    methods : collection of str
        The methods served.
    network_methods : collection of str
        Those that run a network (and take ``symmetric``).

    Returns
    -------
    Query

    Raises
    ------
    ServiceError
        An unknown parameter, method or format, or a value of the wrong kind.
    """
    unknown = sorted(set(params) - set(QUERY_PARAMETERS))
    if unknown:
        raise ServiceError(f"unknown query parameter(s) {', '.join(unknown)}; expected some "
                           f"of {', '.join(QUERY_PARAMETERS)}")
    method = params.get("method", "cnn")
    if method not in methods:
        raise ServiceError(f"unknown completion method {method!r}; expected one of "
                           f"{', '.join(sorted(methods))}")
    fmt = params.get("format", "ply").lower().lstrip(".")
    if fmt not in MESH_CONTENT_TYPES:
        raise ServiceError(f"unknown mesh format {fmt!r}; expected one of "
                           f"{', '.join(MESH_CONTENT_TYPES)}")
    cloud_format = params.get("cloud_format")
    if cloud_format is not None:
        cloud_format = cloud_format.lower().lstrip(".")
        if "." + cloud_format not in io.CLOUD_FORMATS:
            raise ServiceError(f"unknown cloud_format {cloud_format!r}; expected one of "
                               f"{', '.join(e[1:] for e in io.CLOUD_FORMATS)}")
    symmetric = _flag(params, "symmetric")
    if symmetric and method not in network_methods:
        raise ServiceError(f"symmetric applies to the network methods "
                           f"({', '.join(network_methods)}); method {method!r} takes none")
    depth_scale = None
    if "depth_scale" in params:
        try:
            depth_scale = float(params["depth_scale"])
        except ValueError:
            raise ServiceError(f"depth_scale must be a number of metres per unit; got "
                               f"{params['depth_scale']!r}") from None
    report = params.get("report", "summary")
    if report not in REPORTS:
        raise ServiceError(f"unknown report {report!r}; expected one of {', '.join(REPORTS)}")
    next_move = _flag(params, "next_move")
    if next_move and method not in network_methods:
        raise ServiceError(f"next_move weighs a network's occupancy probabilities "
                           f"({', '.join(network_methods)}); method {method!r} has none")
    candidates = 64
    if "candidates" in params:
        if not next_move:
            raise ServiceError("candidates goes with next_move=true")
        try:
            candidates = int(params["candidates"])
        except ValueError:
            candidates = 0
        if not 1 <= candidates <= MAX_CANDIDATES:
            raise ServiceError(f"candidates must be a whole number from 1 to {MAX_CANDIDATES}; "
                               f"got {params['candidates']!r}")
    options = {"symmetric": True} if symmetric else {}
    return Query(method, fmt, cloud_format, symmetric, depth_scale, report, options,
                 next_move, candidates)


def _media_type(content_type: Optional[str]) -> str:
    return (content_type or "").split(";", 1)[0].strip().lower()


def _part_format(part, name: str, allowed) -> str:
    """A multipart part's format: its file name's extension, else its Content-Type."""
    filename = getattr(part, "filename", None) or ""
    ext = Path(filename).suffix.lower().lstrip(".")
    if not ext:
        ext = PART_CONTENT_TYPES.get(_media_type(getattr(part, "content_type", None)), "")
    if ext not in allowed:
        got = f"file name {filename!r}" if filename else \
            f"Content-Type {getattr(part, 'content_type', None)!r}"
        raise ServiceError(f"part {name!r} ({got}): expected a file named with one of the "
                           f"extensions {', '.join('.' + a for a in allowed)}", 415)
    return ext


def read_view(content_type: Optional[str], body: bytes, query: Query,
              form=None) -> View:
    """The view a ``POST /complete`` request carries.

    Parameters
    ----------
    content_type : str or None
        The request's ``Content-Type``.
    body : bytes
        Its body (ignored when ``form`` is given).
    query : Query
    form : mapping of part name to upload or str, optional
        The parsed parts of a ``multipart/form-data`` request: each an object with
        ``filename``, ``content_type`` and ``file`` (Starlette's ``UploadFile``) or a plain
        string (a form field, e.g. the intrinsics' JSON).

    Returns
    -------
    View

    Raises
    ------
    ServiceError
        A content type it does not take (415), or parts that are missing, unknown or of
        an unknown format.
    InputError
        What the readers say of a cloud, image or intrinsics that do not parse.
    """
    t0 = time.perf_counter()
    kind = _media_type(content_type)
    if form is not None:
        view = _read_form(form, query)
    elif kind in CLOUD_CONTENT_TYPES or kind == "application/octet-stream":
        fmt = CLOUD_CONTENT_TYPES.get(kind) if kind != "application/octet-stream" else None
        if query.cloud_format is not None:
            fmt = query.cloud_format
        if fmt is None:
            raise ServiceError("an application/octet-stream body needs ?cloud_format= (one "
                               f"of {', '.join(e[1:] for e in io.CLOUD_FORMATS)})", 415)
        if not body:
            raise ServiceError("the request body is empty; expected the depth cloud")
        view = View(io.read_cloud(body, format=fmt, name=f"the {fmt.upper()} body"),
                    depth_name=f"request body ({fmt})")
    else:
        raise ServiceError(f"unsupported Content-Type {content_type!r}; send the depth cloud "
                           "as application/x-ply, application/x-pcd, application/x-npy or "
                           "text/plain (XYZ), as application/octet-stream with ?cloud_format=, "
                           "or as multipart/form-data (depth [tactile], or depth_image "
                           "intrinsics [mask])", 415)
    view.read_s = time.perf_counter() - t0
    return view


def _part_bytes(part) -> bytes:
    if isinstance(part, str):
        return part.encode()
    f = getattr(part, "file", part)
    f.seek(0)
    return f.read()


def _read_form(form, query: Query) -> View:
    from .depth_image import DEPTH_IMAGE_FORMATS

    names = list(form.keys())
    unknown = sorted(set(names) - set(PARTS))
    if unknown:
        raise ServiceError(f"unknown part(s) {', '.join(map(repr, unknown))}; expected depth "
                           "[and tactile], or depth_image and intrinsics [and mask]")
    repeated = sorted({n for n in names if len(form.getlist(n)) > 1}) \
        if hasattr(form, "getlist") else []
    if repeated:
        raise ServiceError(f"part(s) {', '.join(map(repr, repeated))} given more than once")
    clouds = tuple(e[1:] for e in io.CLOUD_FORMATS)
    images = tuple(e[1:] for e in DEPTH_IMAGE_FORMATS)
    has_cloud, has_image = "depth" in form, "depth_image" in form
    if has_cloud == has_image:
        raise ServiceError("a multipart request needs one of the parts 'depth' (a cloud) or "
                           "'depth_image' (with 'intrinsics')"
                           + ("; it has both" if has_cloud else ""))
    tactile = tactile_name = None
    if "tactile" in form:
        part = form["tactile"]
        fmt = _part_format(part, "tactile", clouds)
        tactile = io.read_cloud(_part_bytes(part), format=fmt, name="part 'tactile'")
        tactile_name = getattr(part, "filename", None) or "part tactile"
    if has_cloud:
        for extra in ("intrinsics", "mask"):
            if extra in form:
                raise ServiceError(f"part {extra!r} goes with 'depth_image', not 'depth'")
        part = form["depth"]
        fmt = _part_format(part, "depth", clouds)
        depth = io.read_cloud(_part_bytes(part), format=fmt, name="part 'depth'")
        return View(depth, tactile, depth_name=getattr(part, "filename", None) or "part depth",
                    tactile_name=tactile_name)
    if "intrinsics" not in form:
        raise ServiceError("part 'depth_image' needs part 'intrinsics' (JSON or a ROS "
                           "CameraInfo YAML)")
    part = form["depth_image"]
    fmt = _part_format(part, "depth_image", images)
    image = io.read_depth_image(_part_bytes(part), query.depth_scale, format=fmt)
    intr = form["intrinsics"]
    if isinstance(intr, str) or not (getattr(intr, "filename", None) or
                                     _media_type(getattr(intr, "content_type", None))
                                     in PART_CONTENT_TYPES):
        text = _part_bytes(intr)
        ifmt = "json" if text.lstrip().startswith(b"{") else "yaml"
    else:
        ifmt = _part_format(intr, "intrinsics", ("json", "yaml", "yml"))
    intrinsics = io.read_intrinsics(_part_bytes(intr), format=ifmt)
    mask = None
    if "mask" in form:
        from .depth_image import read_mask

        mpart = form["mask"]
        mask = read_mask(_part_bytes(mpart), image.shape,
                         format=_part_format(mpart, "mask", images))
    depth = io.cloud_from_depth_image(image, intrinsics, mask=mask)
    if not len(depth):
        raise ServiceError("the depth image has no pixel with a depth" +
                           (" inside the mask" if mask is not None else ""))
    return View(depth, tactile, depth_image_name=getattr(part, "filename", None) or
                "part depth_image", tactile_name=tactile_name)


# ----------------------------------------------------------------------------- answers

def make_report(result, view: View, query: Query, precision: str, served: dict) -> dict:
    """The report of ``visuotactile complete --report`` for a served completion, plus how
    the service spent its time (``served``: reading, waiting, encoding, batch size).

    ``precision`` is the network's (``"fp32"`` for a method without one)."""
    from .completion.command import report

    args = SimpleNamespace(depth=view.depth_name, depth_image=view.depth_image_name,
                           tactile=view.tactile_name, model=None, symmetric=query.symmetric,
                           precision=precision, out=None)
    rep = report(result, args, mesh_checks=query.report == "full")
    rep.pop("out", None)
    if query.next_move:
        # the guarded move to make next (visuotactile complete --next-move), camera frame
        from .completion.command import next_move_report
        rep["next_move"] = next_move_report(result, view.tactile, SimpleNamespace(
            move_policy="uncertainty", candidates=query.candidates, seed=0, frame="camera"))
    rep["served"] = dict(served)
    return rep


def report_header(rep: dict) -> str:
    """``rep`` as compact JSON for the ``X-Report`` header (ASCII, bounded in length)."""
    text = json.dumps(rep, separators=(",", ":"), allow_nan=False, default=str)
    if len(text) > MAX_REPORT_HEADER:
        rep = dict(rep, warnings=[f"{len(rep.get('warnings', []))} warnings (too many for "
                                  "the header)"])
        text = json.dumps(rep, separators=(",", ":"), allow_nan=False, default=str)
    return text


def method_cards() -> dict:
    """Method name -> what ``GET /methods`` says of it: its docstring's first paragraph, its
    options (of the service's query, and of :func:`visuotactile.completion.complete`), and the
    model card of a shipped network (``models/weights/NAME.md``)."""
    import inspect

    from .completion import METHODS
    from .completion.cnn import USES_TOUCH
    from .models.checkpoint import WEIGHTS_DIR

    out = {}
    for name in sorted(METHODS):
        func = METHODS[name]
        doc = (inspect.getdoc(func) or "").split("\n\n", 1)[0]
        options = [p.name for p in inspect.signature(func).parameters.values()
                   if p.kind is p.KEYWORD_ONLY]
        card = WEIGHTS_DIR / f"{name}.md"
        out[name] = {"name": name, "network": name in USES_TOUCH,
                     "reads_touch": USES_TOUCH.get(name, True),
                     "summary": " ".join(doc.split()),
                     # what ?query takes for it, and what complete() takes in Python
                     "options": ["symmetric"] if name in USES_TOUCH else [],
                     "python_options": options,
                     "model_card": card.read_text() if name in USES_TOUCH and card.is_file()
                     else None}
    return out


# ----------------------------------------------------------------------------- the app

class _Batcher:
    """Gathers the views of one network method that arrive close together into batches.

    While another batch computes, the first view of a batch waits at most ``window``
    seconds for others (up to ``size``); on an idle service it starts at once. At most
    ``slots`` batches compute at once (the service's threads); while they do, the views that
    arrive queue up and form the next batch, so under load batches fill by themselves and a
    lone client never waits.
    """

    def __init__(self, completer, window: float, size: int, slots: int, run):
        self.completer, self.window, self.size, self.slots = completer, window, size, slots
        self.run = run
        self.loop = None
        self.computing: set = set()

    def _bind(self):
        loop = asyncio.get_running_loop()
        if self.loop is not loop:            # a new event loop (tests make one per client)
            self.loop, self.queue = loop, asyncio.Queue()
            self.free = asyncio.Semaphore(self.slots)
            self.task = loop.create_task(self._collect())
        return loop

    def idle(self) -> bool:
        """Whether nothing computes and no view waits: a view now would be a batch of one."""
        self._bind()
        return not self.computing and self.queue.empty()

    @contextlib.asynccontextmanager
    async def alone(self):
        """Hold a slot for a view computed on its own, outside any batch (an idle service's
        view, read, completed and encoded in one call to a thread): the views that arrive
        meanwhile see the service busy and gather into the next batch."""
        self._bind()
        await self.free.acquire()
        marker = object()
        self.computing.add(marker)
        try:
            yield
        finally:
            self.computing.discard(marker)
            self.free.release()

    async def submit(self, view: View, options: dict):
        """(the view's Completion, the size of its batch), once its batch is done."""
        loop = self._bind()
        fut = loop.create_future()
        await self.queue.put((view, options, fut))
        return await fut

    async def _collect(self):
        loop = asyncio.get_running_loop()
        while True:
            await self.free.acquire()
            batch = [await self.queue.get()]
            # an idle service starts a lone view at once; a busy one (another batch
            # computing) gives the others that are arriving a moment to join it
            deadline = loop.time() + (self.window if self.computing else 0.0)
            while len(batch) < self.size:
                wait = deadline - loop.time()
                if wait <= 0:
                    break
                try:
                    batch.append(await asyncio.wait_for(self.queue.get(), wait))
                except asyncio.TimeoutError:
                    break
            task = loop.create_task(self._compute(batch))
            self.computing.add(task)          # held: the loop keeps only weak references
            task.add_done_callback(self.computing.discard)

    async def _compute(self, batch):
        try:
            groups: dict = {}
            for item in batch:          # views asking for other options: another batch
                groups.setdefault(json.dumps(item[1], sort_keys=True), []).append(item)
            for items in groups.values():
                try:
                    results = await self.run(partial(
                        self.completer.complete_batch,
                        [(v.depth, v.tactile) for v, _, _ in items], return_errors=True,
                        **items[0][1]))
                except Exception as exc:      # noqa: BLE001 - answered, not raised here
                    results = [exc] * len(items)
                for (_, _, fut), result in zip(items, results):
                    if fut.done():            # the client went away
                        continue
                    if isinstance(result, BaseException):
                        fut.set_exception(result)
                    else:
                        fut.set_result((result, len(items)))
        finally:
            self.free.release()


class _Service:
    """The state behind the app: the Completers, the pools, the counters."""

    def __init__(self, config: ServiceConfig):
        import anyio

        from .completion import METHODS
        from .completion.cnn import USES_TOUCH
        from .models.device import resolve_device
        from .models.precision import check_precision

        self.config = config
        self.methods = tuple(sorted(METHODS))
        self.network_methods = tuple(m for m in USES_TOUCH if m in METHODS)
        self.completers: dict = {}
        self.unavailable: dict = {}
        self.lock = threading.Lock()
        self.limiter = anyio.CapacityLimiter(config.threads)
        self.batchers: dict = {}
        self.in_flight = 0
        self.counts = {"served": 0, "refused": 0, "failed": 0}
        self.started = time.time()
        # a missing CUDA, or bf16 where the device lacks it: refused at the start
        device = resolve_device(config.device)
        check_precision(config.precision, device)
        self.device = str(device)
        if config.preload:
            for m in self.network_methods:
                self.completer(m, quiet=True)

    def completer(self, method: str, quiet: bool = False):
        from .completion.completer import Completer

        with self.lock:
            if method not in self.completers and (method not in self.unavailable or not quiet):
                try:
                    self.completers[method] = Completer(method, device=self.config.device,
                                                        precision=self.config.precision)
                    self.unavailable.pop(method, None)
                except InputError as exc:
                    # missing weights, a precision the device lacks: the server's setup,
                    # not the request; the other methods still serve
                    self.unavailable[method] = one_line(exc)
                    if not quiet:
                        raise ServiceError(f"method {method!r} is unavailable on this server: "
                                           f"{one_line(exc)}", 503) from None
            return self.completers.get(method)

    async def run(self, func):
        import anyio

        return await anyio.to_thread.run_sync(func, limiter=self.limiter)

    async def answer(self, content_type, body: bytes, query: Query, form, t_start: float):
        """The mesh file and the ``X-Report`` header of one request.

        A view of a network method, when batching is on and the service busy, is read in
        one thread, joins its batch and is encoded in another; any other view (an idle
        service's included) is read, completed and encoded in one call to the pool, the
        fewest hand-overs between threads.
        """
        completer = self.completers.get(query.method) or \
            await self.run(partial(self.completer, query.method))
        precision = self.config.precision if query.method in self.network_methods else "fp32"
        read = partial(read_view, content_type, body, query, form)
        batcher = None
        if query.method in self.network_methods and self.config.batch_window_ms > 0:
            batcher = self.batchers.get(query.method)
            if batcher is None:
                batcher = self.batchers[query.method] = _Batcher(
                    completer, self.config.batch_window_ms / 1e3, self.config.max_batch,
                    self.config.threads, self.run)
        if batcher is not None and not batcher.idle():
            view = await self.run(read)
            t0 = time.perf_counter()
            result, size = await batcher.submit(view, query.options)
            served = {"read_s": view.read_s, "batch_size": size,
                      "wait_s": max(0.0, time.perf_counter() - t0 - result.timings["total"])}
            return await self.run(partial(_encode, result, view, query, precision, served,
                                          t_start))
        t_queued = time.perf_counter()

        def work():
            served = {"wait_s": time.perf_counter() - t_queued, "batch_size": 1}
            view = read()
            served["read_s"] = view.read_s
            result = completer.complete(view.depth, view.tactile, **query.options)
            return _encode(result, view, query, precision, served, t_start)

        if batcher is None:
            return await self.run(work)
        async with batcher.alone():
            return await self.run(work)


def _error(status: int, message: str, headers: Optional[dict] = None):
    from fastapi.responses import JSONResponse

    return JSONResponse({"error": message}, status_code=status, headers=headers)


def create_app(config: Optional[ServiceConfig] = None, **settings):
    """The FastAPI app of the completion service.

    Parameters
    ----------
    config : ServiceConfig, optional
    **settings
        Fields of :class:`ServiceConfig` (``max_body_mb=...``), instead of ``config``.

    Returns
    -------
    fastapi.FastAPI
        Serve it with uvicorn (:func:`serve`), or test it with ``fastapi.testclient``.

    Raises
    ------
    InputError
        FastAPI is not installed (``pip install visuotactile[serve]``), or a setting is bad.
    """
    _require_serve_extra()
    from fastapi import FastAPI, Request
    from fastapi.responses import Response
    from starlette.exceptions import HTTPException as StarletteHTTPException
    from starlette.requests import Request as RawRequest

    if config is None:
        config = ServiceConfig(**settings)
    elif settings:
        raise InputError("give create_app a ServiceConfig or settings, not both")
    state = _Service(config)
    app = FastAPI(title="visuotactile", version=__version__,
                  summary="Visuo-tactile shape completion (Watkins-Valls et al., ICRA 2019)")
    app.state.service = state

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request, exc):        # 404, 405: the same JSON as ours
        # with the exception's headers: a 405 says in Allow what the path takes (RFC 9110)
        return _error(exc.status_code, one_line(exc.detail), getattr(exc, "headers", None))

    @app.get("/health")
    async def health():
        """Whether the service answers, and what it holds."""
        return {"status": "ok", "version": __version__, "device": state.device,
                "precision": config.precision, "networks_loaded": sorted(state.completers),
                "unavailable": dict(state.unavailable), "in_flight": state.in_flight,
                "max_concurrent": config.max_concurrent,
                "uptime_s": round(time.time() - state.started, 3), **state.counts}

    # the cards are read once: the methods and their model cards do not change while serving
    cards = method_cards()

    @app.get("/methods")
    async def methods():
        """Every completion method, with the shipped networks' model cards."""
        return {"methods": [dict(cards[m], available=m not in state.unavailable)
                            for m in state.methods]}

    # response_class: the answer is a mesh file, not FastAPI's default JSON
    @app.post("/complete", response_class=Response,
              openapi_extra=complete_openapi(state.methods, state.network_methods))
    async def complete(request: Request):
        """Complete the view in the body (see the module docstring); the mesh comes back."""
        if state.in_flight >= config.max_concurrent:
            state.counts["refused"] += 1
            return _error(503, f"the service is busy: {state.in_flight} completions in "
                               f"progress (at most {config.max_concurrent}); retry shortly",
                          {"Retry-After": "1"})
        state.in_flight += 1
        try:
            return await _complete(request)
        except ServiceError as exc:
            state.counts["failed"] += 1
            return _error(exc.status, one_line(exc))
        except InputError as exc:
            state.counts["failed"] += 1
            return _error(400, one_line(exc))
        except Exception as exc:  # noqa: BLE001 - a bug of ours, answered; the server lives on
            state.counts["failed"] += 1
            log.exception("POST /complete failed")
            return _error(500, f"internal error: {type(exc).__name__}: {one_line(exc, 300)}")
        finally:
            state.in_flight -= 1

    async def _complete(request):
        t_start = time.perf_counter()
        params = request.query_params
        repeated = sorted({k for k in params.keys() if len(params.getlist(k)) > 1})
        if repeated:
            raise ServiceError(f"query parameter(s) {', '.join(repeated)} given more than once")
        query = parse_query(dict(params), state.methods, state.network_methods)
        body = await _read_body(request, config.max_body_mb)
        form = None
        if _media_type(request.headers.get("content-type")) == "multipart/form-data":
            async def replay():
                return {"type": "http.request", "body": body, "more_body": False}
            try:
                form = await RawRequest(request.scope, replay).form(
                    max_files=len(PARTS), max_fields=len(PARTS),
                    max_part_size=config.max_body_bytes)
            except StarletteHTTPException as exc:
                raise ServiceError(f"cannot read the multipart body: {one_line(exc.detail)}",
                                   exc.status_code if exc.status_code < 500 else 400) from None
            except Exception as exc:  # noqa: BLE001 - the parser's own errors on garbage
                raise ServiceError(f"cannot read the multipart body ({type(exc).__name__}: "
                                   f"{one_line(exc, 160)})") from None
        try:
            payload, header = await state.answer(request.headers.get("content-type"), body,
                                                 query, form, t_start)
        finally:
            if form is not None:
                await form.close()
        state.counts["served"] += 1
        return Response(payload, media_type=MESH_CONTENT_TYPES[query.format],
                        headers={"X-Report": header})

    return app


def _encode(result, view, query, precision, served, t_start):
    if len(result.mesh.faces) == 0:
        raise ServiceError(f"the {query.method} completion is empty; no mesh", 422)
    t0 = time.perf_counter()
    payload = io.encode_mesh(result.mesh, query.format)
    served["encode_s"] = time.perf_counter() - t0
    served["request_s"] = time.perf_counter() - t_start
    return payload, report_header(make_report(result, view, query, precision, served))


async def _read_body(request, limit_mb: float) -> bytes:
    """The request's body, refused with 413 past ``limit_mb`` megabytes (before reading it
    where the client says its length)."""
    limit = int(limit_mb * 2**20)
    length = request.headers.get("content-length")
    if length is not None:
        try:
            n = int(length)
        except ValueError:
            raise ServiceError(f"Content-Length {length!r} is not a number") from None
        if n > limit:
            raise ServiceError(f"the request body is {n / 2**20:.3g} MB; this server takes at "
                               f"most {limit_mb:g} MB (--max-body-mb)", 413)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ServiceError(f"the request body is over {limit_mb:g} MB, the most this "
                               "server takes (--max-body-mb)", 413)
        chunks.append(chunk)
    return b"".join(chunks)


# ----------------------------------------------------------------------------- running

#: the environment variable that hands the settings to each worker process
CONFIG_ENV = "VISUOTACTILE_SERVE_CONFIG"


def _require_serve_extra() -> None:
    try:
        import fastapi  # noqa: F401
        import uvicorn  # noqa: F401
        # python-multipart, for multipart/form-data: its module's name since 0.0.13, or before
        try:
            import python_multipart  # noqa: F401
        except ImportError:
            import multipart  # noqa: F401
    except ImportError as exc:
        raise InputError(f"the completion service needs FastAPI, uvicorn and python-multipart "
                         f"({exc.name} is missing): pip install visuotactile[serve]") from None


def app_from_environment():
    """The app of a uvicorn worker process (``--workers N``): settings from the environment."""
    return create_app(ServiceConfig(**json.loads(os.environ.get(CONFIG_ENV, "{}"))))


def serve(config: ServiceConfig, host: str = "127.0.0.1", port: int = 8000,
          workers: int = 1, log_level: str = "info") -> None:
    """Run the service with uvicorn until interrupted.

    Parameters
    ----------
    config : ServiceConfig
    host, port : str, int
        Where to listen (default localhost only: the service has no authentication).
    workers : int
        Processes; each loads its own networks and takes ``config.max_concurrent``.
    log_level : str
    """
    _require_serve_extra()
    import uvicorn

    if workers < 1:
        raise InputError(f"--workers must be at least 1; got {workers}")
    if workers == 1:
        uvicorn.run(create_app(config), host=host, port=port, log_level=log_level)
        return
    os.environ[CONFIG_ENV] = json.dumps(dataclasses.asdict(config))
    uvicorn.run("visuotactile.service:app_from_environment", factory=True, host=host,
                port=port, workers=workers, log_level=log_level)


def run_cli(args) -> int:
    """Run ``visuotactile serve`` (flags: see :mod:`visuotactile.cli`)."""
    _require_serve_extra()
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be 0 to 65535; got {args.port}")
    config = ServiceConfig(device=args.device, precision=args.precision,
                           max_body_mb=args.max_body_mb, max_concurrent=args.max_concurrent,
                           threads=args.threads, batch_window_ms=args.batch_window_ms)
    serve(config, host=args.host, port=args.port, workers=args.workers)
    return 0
