"""Shared fixtures: where the YCB meshes are, small posed meshes."""
from pathlib import Path

import pytest

#: ../shared/ycb relative to the repository root, as CI lays it out
YCB_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "ycb"


@pytest.fixture(scope="session")
def ycb_dir():
    if not YCB_DIR.is_dir():
        pytest.skip(f"YCB meshes not found at {YCB_DIR}")
    return YCB_DIR


def box_and_ball_file(folder: Path, **config) -> Path:
    """A small triplet file of a box and a ball (3 views each unless ``views_per_mesh``)."""
    import trimesh

    from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs

    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.08, 0.1, 0.06)).export(meshes / "box.stl")
    trimesh.creation.icosphere(3, radius=0.05).export(meshes / "ball.stl")
    out = folder / "t.h5"
    settings = dict(source="box and ball", views_per_mesh=3, holdout_meshes=0.5, seed=1)
    build_dataset(mesh_specs(meshes=str(meshes)), out, BuildConfig(**{**settings, **config}),
                  workers=1)
    return out


@pytest.fixture(scope="session")
def make_box_and_ball():
    """:func:`box_and_ball_file` itself, for tests that build one with their own settings."""
    return box_and_ball_file


@pytest.fixture(scope="session")
def small_triplet_file(tmp_path_factory):
    """:func:`box_and_ball_file` with Algorithm 1 touches, built once for the whole run."""
    return box_and_ball_file(tmp_path_factory.mktemp("box_and_ball"))


@pytest.fixture(scope="session")
def read_page():
    """``read_page(path) -> (traces, layout)``: what a 3D page (visuotactile.viewer) hands to
    ``Plotly.newPlot``, with plotly's base64 arrays decoded to numpy."""
    import base64
    import json

    import numpy as np

    def decode(value):
        if isinstance(value, dict) and "bdata" in value:
            return np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        if isinstance(value, dict):
            return {k: decode(v) for k, v in value.items()}
        return value

    def read(path):
        text = Path(path).read_text()
        dec, at = json.JSONDecoder(), text.index("Plotly.newPlot(") + len("Plotly.newPlot(")
        values = []
        for _ in range(3):                   # the div id, the traces, the layout
            while text[at] in " \n\t,":
                at += 1
            value, at = dec.raw_decode(text, at)
            values.append(value)
        return [decode(t) for t in values[1]], values[2]

    return read
