"""The offline 3D page: self-contained, holds every trace, small, and draws in a browser."""
import json
import os
import re
import signal
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from visuotactile import viewer
from visuotactile.errors import InputError
from visuotactile.viewer import (COLORS, MAX_FACES, MAX_POINTS, Panel, cloud_layer,
                                 comparison_panels, figure, mesh_layer, write_html)

CENTRE = np.array([0.01, -0.02, 1.0])


def _sphere_points(n, front=True, radius=0.05):
    # a Fibonacci lattice on the half of a sphere that faces the camera (or the back half)
    i = np.arange(2 * n) + 0.5
    z = 1 - 2 * i / (2 * n)
    r, phi = np.sqrt(1 - z * z), np.pi * (1 + 5 ** 0.5) * i
    p = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    p = p[p[:, 2] < 0] if front else p[p[:, 2] > 0.3]
    return p * radius + CENTRE


def _ball(subdivisions=5):
    return trimesh.creation.icosphere(subdivisions, radius=0.05).apply_translation(CENTRE)


def test_the_page_is_self_contained_and_holds_every_trace(tmp_path, read_page):
    depth, touch = _sphere_points(8000), _sphere_points(30, front=False)
    box = trimesh.creation.box((0.08, 0.08, 0.08)).apply_translation(CENTRE)
    panels = comparison_panels(depth, touch, {"cnn": _ball(), "convex-hull": box, "gpis": None},
                               truth=_ball(3), scores={"cnn": 0.6881, "convex-hull": 0.59})
    path = write_html(tmp_path / "page.html", panels, title="ball, view 0")
    text = path.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["page.html"]       # no temporary left
    # nothing is fetched: no script from anywhere, plotly.js itself inside
    assert not re.search(r"<script[^>]*\bsrc\s*=", text)
    assert "* plotly.js v" in text and len(text) > 3_000_000
    assert "<title>ball, view 0</title>" in text
    assert "plotly_relayouting" in text                                 # the cameras' link
    traces, layout = read_page(path)
    kinds = [(t["type"], t.get("marker", {}).get("color", t.get("color"))) for t in traces]
    assert kinds == [("scatter3d", COLORS["depth"]), ("scatter3d", COLORS["touch"]),
                     ("mesh3d", COLORS["completion"]), ("mesh3d", COLORS["completion"]),
                     ("mesh3d", COLORS["truth"]), ("scatter3d", None)]   # None: "nothing to draw"
    assert traces[5]["text"] == ["nothing to draw"] and traces[5]["scene"] == "scene4"
    # the big cloud is subsampled, the small one kept whole, the points where they were
    assert len(traces[0]["x"]) == MAX_POINTS and len(traces[1]["x"]) == len(touch)
    np.testing.assert_allclose(np.stack([traces[1][a] for a in "xyz"], 1), touch,
                               atol=1e-6)
    # the 20,480-face ball is decimated and keeps its shape; the 12-face box is kept whole
    ball = np.stack([traces[2][a] for a in "xyz"], 1)
    faces = len(traces[2]["i"])
    assert MAX_FACES // 2 < faces <= MAX_FACES * 1.05 < len(_ball().faces)
    assert np.abs(np.linalg.norm(ball - CENTRE, axis=1) - 0.05).max() < 1e-3
    assert len(traces[3]["i"]) == 12
    titles = [a["text"] for a in layout["annotations"]]
    assert titles == ["depth + touch", "cnn (Jaccard 0.688)", "convex-hull (Jaccard 0.590)",
                      "gpis (empty)", "truth"]


def test_every_scene_shows_the_same_cube_from_the_same_camera():
    depth = _sphere_points(500)
    far = _ball(2).apply_translation([0.2, 0.0, 0.0])      # a completion far off to the side
    fig = figure(comparison_panels(depth, None, {"a": far}, truth=_ball(2)), columns=2)
    scenes = [fig.layout[k] for k in ("scene", "scene2", "scene3")]
    ranges = {tuple(tuple(s[a].range) for a in ("xaxis", "yaxis", "zaxis")) for s in scenes}
    assert len(ranges) == 1                                   # one cube for every panel
    (cube,) = ranges
    everything = np.vstack([depth, far.vertices, _ball(2).vertices])
    for i, (lo, hi) in enumerate(cube):
        assert lo < everything[:, i].min() and everything[:, i].max() < hi
    assert len({s.camera.to_plotly_json().__repr__() for s in scenes}) == 1
    assert scenes[0].camera.up.y == -1                        # the camera frame's +y is down
    assert fig.layout.height == 2 * 420 + 80                  # 3 panels in 2 columns: 2 rows


def test_bad_panels_and_names_are_refused_and_nothing_written(tmp_path):
    with pytest.raises(InputError, match="1 to 12 panels"):
        write_html(tmp_path / "p.html", [])
    with pytest.raises(InputError, match="1 to 12 panels"):
        write_html(tmp_path / "p.html", [Panel("x")] * 13)
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        cloud_layer("depth cloud", np.zeros((3, 40)), "red")
    with pytest.raises(InputError, match="ending in .html"):
        write_html(tmp_path / "p.png", [Panel("x")])
    with pytest.raises(InputError, match="unknown frame"):
        figure([Panel("x")], frame="robot")
    assert list(tmp_path.iterdir()) == []
    # non-finite points are dropped, not drawn at NaN; a mesh without faces draws nothing
    layer = cloud_layer("d", np.array([[0, 0, 1], [np.nan, 0, 1], [0, np.inf, 1.0]]), "red")
    assert layer.points.shape == (1, 3)
    assert mesh_layer("m", trimesh.Trimesh(), "red").points.shape == (0, 3)


# ------------------------------------------------------------------------- in a browser

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)

# turn the first scene once the page is drawn, then record every scene's camera in the page
PROBE = """<script>
window.addEventListener('load', function () {
  var gd = document.getElementById('%s');
  setTimeout(function () {
    Plotly.relayout(gd, {'scene.camera': {eye: {x: 0.2, y: -0.3, z: -2.1},
                                          up: {x: 0, y: -1, z: 0}, center: {x: 0, y: 0, z: 0}}})
      .then(function () { setTimeout(function () {
        var eyes = {};
        Object.keys(gd.layout).filter(function (k) { return /^scene\\d*$/.test(k); })
          .forEach(function (k) { eyes[k] = gd.layout[k].camera.eye; });
        var pre = document.createElement('pre');
        pre.id = 'probe';
        pre.textContent = JSON.stringify(eyes);
        document.body.appendChild(pre);
      }, 300); });
  }, 300);
});
</script></body>""" % viewer.DIV_ID

# hue windows of the four colours in matplotlib's HSV (0..1); shading changes value, not hue
HUES = {"depth": [(0.97, 1.0), (0.0, 0.03)], "completion": [(0.05, 0.12)],
        "truth": [(0.28, 0.42)], "touch": [(0.53, 0.62)]}


def _colour_counts(rgb):
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(rgb[..., :3] / 255.0)
    # plotly's dark slate text (#2a3f5f) has a saturation of 0.56; the shaded colours 0.7 up
    vivid = (hsv[..., 1] > 0.65) & (hsv[..., 2] > 0.25)
    counts = {name: int(sum((vivid & (hsv[..., 0] >= lo) & (hsv[..., 0] <= hi)).sum()
                            for lo, hi in windows)) for name, windows in HUES.items()}
    counts["any"] = int(vivid.sum())
    return counts


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium to open the page in (the browser "
                                              "test needs chromium on the PATH)")
def test_a_browser_draws_every_mesh_in_its_panel_and_turns_the_cameras_together(tmp_path):
    import imageio.v3 as iio

    panels = [Panel("depth + touch", (cloud_layer("depth cloud", _sphere_points(1500),
                                                  COLORS["depth"], 3),
                                      cloud_layer("touches", _sphere_points(25, front=False),
                                                  COLORS["touch"], 6))),
              Panel("completion", (mesh_layer("completion", _ball(2), COLORS["completion"]),)),
              Panel("truth", (mesh_layer("truth", _ball(2), COLORS["truth"]),)),
              Panel("empty", ())]
    page = tmp_path / "page.html"
    page.write_text(viewer.page_html(panels, "browser test", columns=4, panel_height=300)
                    .replace("</body>", PROBE, 1))
    shot = tmp_path / "shot.png"
    # WebGL without a GPU: SwiftShader, which Chromium now enables only when asked to
    argv = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
            "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
            "--no-first-run", "--disable-extensions", "--window-size=800,400",
            f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=4000",
            "--dump-dom", f"--screenshot={shot}", page.as_uri()]
    # its own process group, so that a browser that hangs goes with all its helpers
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("Chromium did not finish the page within 60 s")
    run = subprocess.CompletedProcess(argv, proc.returncode, stdout, stderr)
    found = re.search(r'<pre id="probe">(.*?)</pre>', run.stdout)
    assert found, f"the page did not run its scripts: {run.stderr[-2000:]}"
    eyes = json.loads(found.group(1))
    # turning the first scene turned the other three (the linking script), not just itself
    assert sorted(eyes) == ["scene", "scene2", "scene3", "scene4"]
    assert all(e == {"x": 0.2, "y": -0.3, "z": -2.1} for e in eyes.values()), eyes
    rgb = iio.imread(shot)
    assert rgb.shape[:2] == (400, 800)
    body = rgb[90:]                  # below the title, the legend's swatches and panel titles
    quarters = [_colour_counts(body[:, i * 200:(i + 1) * 200]) for i in range(4)]
    cloud, completion, truth, empty = quarters
    # each panel draws its own colours and none of another's; the empty one nothing at all
    assert cloud["depth"] > 500 and cloud["touch"] > 50, quarters
    assert completion["completion"] > 5000 and truth["truth"] > 5000, quarters
    assert cloud["completion"] + cloud["truth"] < 50, quarters
    assert completion["truth"] + completion["depth"] + completion["touch"] < 50, quarters
    assert truth["completion"] + truth["depth"] + truth["touch"] < 50, quarters
    assert empty["any"] < 20, quarters


def test_a_mesh_the_decimator_refuses_is_still_drawn_smaller(monkeypatch):
    def refuse(self, **kwargs):
        raise ValueError("cannot simplify")

    monkeypatch.setattr(trimesh.Trimesh, "simplify_quadric_decimation", refuse)
    ball = _ball()
    (trace,) = figure([Panel("m", (mesh_layer("m", ball, "red"),))], max_faces=1000).data
    faces = np.stack([trace.i, trace.j, trace.k], 1)
    assert len(faces) == 1000
    # an even subset of the ball's own faces, not something else
    assert {tuple(f) for f in faces} <= {tuple(f) for f in ball.faces}


def test_the_legend_has_one_entry_per_kind_of_layer_even_after_an_empty_one():
    panels = comparison_panels(_sphere_points(200), _sphere_points(10, front=False),
                               {"gpis": None, "cnn": _ball(2), "partial": _ball(1)},
                               truth=_ball(2))
    fig = figure(panels)
    shown = [t.name for t in fig.data if t.showlegend is not False and t.name]
    assert shown == ["depth cloud", "touches", "completion", "truth"]
    with pytest.raises(InputError, match="a mesh or points"):
        viewer.Layer("x", "red")
