"""The 3D page: clouds and meshes side by side in one offline HTML file.

A page holds one 3D scene per :class:`Panel` (the depth cloud and its touches, each method's
completion, the truth), all in one frame, on the same axis ranges, seen by one camera: a small
script keeps the scenes' cameras linked, so dragging one turns them all. Plotly draws it, with
plotly.js embedded in the file, so the page opens in any browser without a network (a robot's
compute box, a laptop on a plane) and can be mailed as one file.

Why one scene per panel rather than one scene with the meshes set side by side: each panel
turns about its own object, keeps its own title, and no mesh hides another; a scene's camera
changes are reported as ``plotly_relayout`` events, which is what the linking script listens
to. Browsers allow about 16 WebGL contexts per page, one per scene, so a page is meant for
one object-view (at most :data:`MAX_PANELS` panels).

The page stays small: meshes are decimated to :data:`MAX_FACES` faces (quadric decimation,
fast-simplification through trimesh), clouds subsampled to :data:`MAX_POINTS` points, and
the arrays are stored as float32 (plotly writes numpy arrays as base64 typed arrays, 5.3
characters per coordinate, less than decimal text rounded to 0.1 mm); plotly.js itself is
most of the file (about 4.8 MB).

Colours follow the static figures of :mod:`visuotactile.experiments.figures`: depth red,
touches blue, completions orange, truth green.
"""
from __future__ import annotations

import html
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np
import trimesh

from .errors import InputError
from .io import write_text_atomic

__all__ = ["Layer", "Panel", "COLORS", "MAX_FACES", "MAX_POINTS", "MAX_PANELS", "DIV_ID",
           "cloud_layer", "mesh_layer", "comparison_panels", "figure", "page_html",
           "check_page_path", "write_html"]

#: matplotlib's tab10 colours of the static figures, by role
COLORS = {"depth": "#d62728", "touch": "#1f77b4", "completion": "#ff7f0e", "truth": "#2ca02c"}
#: the most faces drawn of one mesh; more are decimated away (the shape stays)
MAX_FACES = 5000
#: the most points drawn of one cloud; more are subsampled evenly
MAX_POINTS = 5000
#: the most panels of one page (one WebGL context each; browsers allow about 16)
MAX_PANELS = 12
#: the id of the plot's ``<div>`` in the page
DIV_ID = "visuotactile-viewer"

#: how the scenes are first seen, by frame: from behind the camera, above and to the side,
#: so that the depth side faces the viewer (camera frame: +y is down); or z up (a world frame)
VIEWS = {"camera": {"eye": {"x": 1.1, "y": -0.9, "z": -1.4}, "up": {"x": 0, "y": -1, "z": 0}},
         "world": {"eye": {"x": 1.25, "y": 1.25, "z": 1.0}, "up": {"x": 0, "y": 0, "z": 1}}}

# Plotly reports a scene's new camera as ``{"sceneN.camera": {...}}`` while it is dragged
# (plotly_relayouting) and when it is let go (plotly_relayout); the script hands it to the
# other scenes. Events that carry several cameras are its own updates, and are not passed on.
_LINK_CAMERAS = """
(function () {
  var gd = document.getElementById('{plot_id}');
  var scenes = Object.keys(gd._fullLayout).filter(function (k) { return /^scene\\d*$/.test(k); });
  var busy = false;
  function follow(event) {
    var keys = Object.keys(event || {}).filter(function (k) { return /^scene\\d*\\.camera$/.test(k); });
    if (busy || keys.length !== 1) { return; }
    var from = keys[0].split('.')[0], update = {};
    scenes.forEach(function (s) { if (s !== from) { update[s + '.camera'] = event[keys[0]]; } });
    busy = true;
    Plotly.relayout(gd, update).then(function () { busy = false; }, function () { busy = false; });
  }
  gd.on('plotly_relayouting', follow);
  gd.on('plotly_relayout', follow);
})();
"""


@dataclass(frozen=True)
class Layer:
    """One thing drawn in a panel, in one colour: a mesh or a point cloud.

    Parameters
    ----------
    name : str
        Shown in the legend and on hover; layers of one name form one legend entry, so
        clicking it hides that kind of layer in every panel.
    color : str
        A CSS colour.
    mesh : trimesh.Trimesh, optional
    points : (N, 3) array, optional
        Exactly one of ``mesh`` and ``points``.
    size : float
        Marker size of points, in pixels.
    """

    name: str
    color: str
    mesh: Optional[trimesh.Trimesh] = None
    points: Optional[np.ndarray] = None
    size: float = 2.0

    def __post_init__(self):
        if (self.mesh is None) == (self.points is None):
            raise InputError(f"layer {self.name!r}: give a mesh or points, not both or neither")


@dataclass(frozen=True)
class Panel:
    """One scene of the page: a title (with a score, if known) and what it draws.

    An empty ``layers`` draws an empty scene (e.g. a method that produced no mesh).
    """

    title: str
    layers: tuple = ()
    score: Optional[float] = None
    score_name: str = "Jaccard"


def cloud_layer(name: str, points, color: str, size: float = 2.0) -> Layer:
    """A point-cloud :class:`Layer`; non-finite rows are dropped (a plot cannot place them).

    Raises
    ------
    InputError
        If ``points`` is not an (N, 3) array of numbers.
    """
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: points must be an (N, 3) array of numbers; {exc}") from exc
    if p.size == 0:
        p = p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{name}: points must be an (N, 3) array of x, y, z; got shape {p.shape}")
    return Layer(name, color, points=p[np.isfinite(p).all(axis=1)], size=size)


def mesh_layer(name: str, mesh, color: str) -> Layer:
    """A mesh :class:`Layer` (``None`` or a mesh without faces gives an empty cloud layer)."""
    if mesh is None or len(getattr(mesh, "faces", ())) == 0:
        return Layer(name, color, points=np.zeros((0, 3)))
    return Layer(name, color, mesh=mesh)


def comparison_panels(depth, tactile=None, completions: Mapping[str, object] = (),
                      truth=None, scores: Optional[Mapping[str, float]] = None,
                      score_name: str = "Jaccard") -> list:
    """The usual page of one view: depth and touches, each completion, the truth.

    Parameters
    ----------
    depth : (N, 3) array
        The depth cloud.
    tactile : (K, 3) array, optional
        The touches.
    completions : mapping of str to trimesh.Trimesh or None
        Method name -> its mesh (None or empty: the method made nothing), in page order.
    truth : trimesh.Trimesh, optional
        The true mesh, drawn last.
    scores : mapping of str to float, optional
        Method name -> a score shown in its title (e.g. the mesh Jaccard at 80^3,
        Watkins-Valls et al. 2019, Table I).
    score_name : str

    Returns
    -------
    list of Panel
    """
    scores = dict(scores or {})
    first = [cloud_layer("depth cloud", depth, COLORS["depth"], 2.0)]
    title = "depth"
    if tactile is not None and len(tactile):
        first.append(cloud_layer("touches", tactile, COLORS["touch"], 5.0))
        title = "depth + touch"
    panels = [Panel(title, tuple(first))]
    for method, mesh in dict(completions).items():
        empty = mesh is None or len(getattr(mesh, "faces", ())) == 0
        panels.append(Panel(method + (" (empty)" if empty else ""),
                            (mesh_layer("completion", mesh, COLORS["completion"]),),
                            score=scores.get(method), score_name=score_name))
    if truth is not None:
        panels.append(Panel("truth", (mesh_layer("truth", truth, COLORS["truth"]),)))
    return panels


def _decimated(mesh, max_faces: int):
    if len(mesh.faces) <= max_faces:
        return mesh
    # quadric decimation keeps the shape with far fewer faces (fast-simplification may miss
    # the target by a few faces, which does not matter for a page)
    try:
        small = mesh.simplify_quadric_decimation(face_count=max_faces)
        if len(small.faces):
            return small
    except Exception:  # the decimator may refuse odd meshes; a page must not fail on them
        pass
    # otherwise an even subset of the faces: coarser, but the page is still written
    keep = np.linspace(0, len(mesh.faces) - 1, max_faces).round().astype(np.int64)
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


def _subsampled(points: np.ndarray, max_points: int) -> np.ndarray:
    if len(points) <= max_points:
        return points
    # evenly spaced rows: deterministic, and a depth image's rows stay spread over the view
    return points[np.linspace(0, len(points) - 1, max_points).round().astype(np.int64)]


def _title(panel: Panel) -> str:
    text = html.escape(panel.title)
    if panel.score is not None and math.isfinite(panel.score):
        text += f" ({html.escape(panel.score_name)} {panel.score:.3f})"
    return text


def _trace(layer: Layer, max_faces: int, max_points: int):
    import plotly.graph_objects as go

    common = dict(name=layer.name, legendgroup=layer.name, hoverinfo="name")
    if layer.mesh is not None:
        mesh = _decimated(layer.mesh, max_faces)
        v = np.asarray(mesh.vertices, dtype=np.float32)
        f = np.asarray(mesh.faces)
        f = f.astype(np.uint16 if len(v) <= np.iinfo(np.uint16).max else np.uint32)
        return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                         color=layer.color, flatshading=False, **common)
    p = _subsampled(np.asarray(layer.points, dtype=np.float64).reshape(-1, 3),
                    max_points).astype(np.float32)
    return go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers",
                        marker=dict(size=layer.size, color=layer.color, line=dict(width=0)),
                        **common)


def _bounds(traces) -> Optional[tuple]:
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for t in traces:
        xyz = np.stack([np.asarray(t.x), np.asarray(t.y), np.asarray(t.z)], axis=1)
        lo, hi = np.minimum(lo, xyz.min(0)), np.maximum(hi, xyz.max(0))
    return None if not np.isfinite(lo).all() else (lo, hi)


def figure(panels: Sequence[Panel], title: str = "", columns: int = 4,
           frame: str = "camera", max_faces: int = MAX_FACES, max_points: int = MAX_POINTS,
           panel_height: int = 420):
    """The panels as one plotly figure: a 3D scene each, same ranges, same first camera.

    Parameters
    ----------
    panels : sequence of Panel
        At most :data:`MAX_PANELS`.
    title : str
    columns : int
        Scenes per row.
    frame : {"camera", "world"}
        The frame of the data, which sets the first camera (:data:`VIEWS`): the camera's
        optical frame (+y down, docs/architecture.md, "Conventions") or a z-up world.
    max_faces, max_points : int
        Decimate meshes and subsample clouds to these sizes.
    panel_height : int
        Pixels per row of scenes.

    Returns
    -------
    plotly.graph_objects.Figure

    Raises
    ------
    InputError
        No panel, too many, or an unknown frame.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    panels = list(panels)
    if not panels or len(panels) > MAX_PANELS:
        raise InputError(f"a 3D page holds 1 to {MAX_PANELS} panels (one WebGL scene each); "
                         f"got {len(panels)}")
    if frame not in VIEWS:
        raise InputError(f"unknown frame {frame!r}; expected one of {', '.join(VIEWS)}")
    cols = max(1, min(int(columns), len(panels)))
    rows = math.ceil(len(panels) / cols)
    specs = [[{"type": "scene"} if r * cols + c < len(panels) else None for c in range(cols)]
             for r in range(rows)]
    fig = make_subplots(rows=rows, cols=cols, specs=specs,
                        subplot_titles=[_title(p) for p in panels],
                        horizontal_spacing=0.01, vertical_spacing=0.06 / rows)
    seen, traces, empty = set(), [], []
    for n, panel in enumerate(panels):
        drawn = [t for t in (_trace(layer, max_faces, max_points) for layer in panel.layers)
                 if len(t.x)]
        if not drawn:
            empty.append(n)
        for trace in drawn:
            # one legend entry per kind of layer, from the first panel that draws one
            trace.showlegend = trace.name not in seen
            seen.add(trace.name)
            traces.append(trace)
            fig.add_trace(trace, row=n // cols + 1, col=n % cols + 1)
    axes = {}
    bounds = _bounds(traces)
    centre = np.zeros(3)
    if bounds is not None:
        # one cube for every scene: the panels show the same place at the same scale, so
        # linked cameras show them alike
        centre, half = (bounds[0] + bounds[1]) / 2, max((bounds[1] - bounds[0]).max(), 1e-3) * 0.55
        axes = {a: dict(range=[float(centre[i] - half), float(centre[i] + half)])
                for i, a in enumerate(("xaxis", "yaxis", "zaxis"))}
    for n in empty:
        # plotly leaves a scene without data blank, axes and all: say so in its middle
        fig.add_trace(go.Scatter3d(x=[centre[0]], y=[centre[1]], z=[centre[2]], mode="text",
                                   text=["nothing to draw"], textfont=dict(color="#888888"),
                                   hoverinfo="skip", showlegend=False),
                      row=n // cols + 1, col=n % cols + 1)
    labels = {"xaxis": "x", "yaxis": "y", "zaxis": "z"}
    if frame == "camera":
        labels.update(yaxis="y (down)", zaxis="z (depth)")
    for n in range(len(panels)):
        key = "scene" if n == 0 else f"scene{n + 1}"
        scene = {a: dict(title=dict(text=labels[a]), showspikes=False, **axes.get(a, {}))
                 for a in labels}
        fig.layout[key].update(aspectmode="cube", camera=VIEWS[frame], **scene)
    # the page title and the legend share the top band, above the panels' titles
    fig.update_layout(template="plotly_white", height=panel_height * rows + 80,
                      margin=dict(l=0, r=0, t=80, b=0), autosize=True,
                      title=dict(text=html.escape(title), x=0.01, y=0.995, yref="container",
                                 yanchor="top"),
                      legend=dict(orientation="h", x=0.5, xanchor="center", y=0.995,
                                  yref="container", yanchor="top"))
    return fig


def page_html(panels: Sequence[Panel], title: str = "", **options) -> str:
    """The page as one HTML text, plotly.js embedded, the cameras linked.

    Parameters
    ----------
    panels : sequence of Panel
    title : str
        The page's title (the browser tab and the heading).
    **options
        Of :func:`figure`.

    Returns
    -------
    str
    """
    fig = figure(panels, title, **options)
    text = fig.to_html(include_plotlyjs=True, full_html=True, post_script=_LINK_CAMERAS,
                       div_id=DIV_ID, default_height=f"{fig.layout.height}px",
                       config={"displaylogo": False, "responsive": True})
    return text.replace("<head>", f"<head><title>{html.escape(title or 'visuotactile')}</title>", 1)


def write_html(path, panels: Sequence[Panel], title: str = "", **options) -> Path:
    """Write the page atomically (see :func:`visuotactile.io.atomic_write`).

    Parameters
    ----------
    path : str or Path
        The page, ``.html`` or ``.htm``.
    panels : sequence of Panel
    title : str
    **options
        Of :func:`figure`.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``path`` does not end in ``.html`` or ``.htm``, or the panels are refused by
        :func:`figure`.
    """
    path = Path(path)
    check_page_path(path)
    return write_text_atomic(path, page_html(panels, title, **options))


def check_page_path(path, flag: str = "--html") -> Path:
    """Refuse a page name that is not ``.html`` or ``.htm`` (before any work is done).

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{flag} {path}: expected a page name ending in .html")
    return path
