"""Property-based fuzzing of every boundary a user's data crosses (Hypothesis).

The property, everywhere: a clear :class:`InputError` (exit status 2 on the command line) or
a valid result; no other exception, no input file changed, no partial output left behind.

Two profiles: ``fast`` (the default, part of ``make test``) and ``long`` (``make test-all``,
or ``VISUOTACTILE_FUZZ=long``), the same properties with many more examples.
"""
import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visuotactile.cli import main
from visuotactile.completion import complete
from visuotactile.errors import InputError
from visuotactile.io import read_cloud, read_mesh, write_cloud

settings.register_profile("fast", max_examples=12, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                 HealthCheck.too_slow])
settings.register_profile("long", max_examples=300, deadline=None,
                          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                 HealthCheck.too_slow])
settings.load_profile(os.environ.get("VISUOTACTILE_FUZZ", "fast"))

RNG = np.random.default_rng(0)
CLOUD = RNG.normal([0.0, 0.0, 1.0], 0.03, size=(300, 3))


def mutate(data: bytes, draw) -> bytes:
    """Flip, overwrite, truncate or extend some bytes of a valid file."""
    data = bytearray(data)
    how = draw(st.sampled_from(["flip", "truncate", "garbage", "header"]))
    if how == "truncate":
        return bytes(data[:draw(st.integers(0, len(data)))])
    if how == "garbage":
        return bytes(data) + draw(st.binary(min_size=1, max_size=64))
    if how == "header":
        n = draw(st.integers(1, min(64, len(data))))
        data[:n] = draw(st.binary(min_size=n, max_size=n))
        return bytes(data)
    for _ in range(draw(st.integers(1, 16))):
        i = draw(st.integers(0, len(data) - 1))
        data[i] = draw(st.integers(0, 255))
    return bytes(data)


@pytest.fixture(scope="module")
def valid_clouds(tmp_path_factory):
    d = tmp_path_factory.mktemp("clouds")
    out = {}
    for ext in (".ply", ".pcd", ".xyz", ".npy"):
        p = write_cloud(d / f"c{ext}", CLOUD)
        out[ext] = p.read_bytes()
    return out


@given(data=st.data(), ext=st.sampled_from([".ply", ".pcd", ".xyz", ".npy"]))
def test_cloud_readers_on_mutated_bytes(valid_clouds, tmp_path, data, ext):
    path = tmp_path / f"m{ext}"   # overwritten by every example
    path.write_bytes(mutate(valid_clouds[ext], data.draw))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            pts = read_cloud(path)
        except InputError as exc:
            assert "\n" not in str(exc).strip() or ext == ".pcd"
            pts = None
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    if pts is not None:
        assert isinstance(pts, np.ndarray) and pts.ndim == 2 and pts.shape[1] == 3


@given(data=st.data(), ext=st.sampled_from([".stl", ".ply", ".obj"]))
def test_mesh_readers_on_mutated_bytes(tmp_path, data, ext):
    good = tmp_path / f"good{ext}"
    trimesh.creation.icosphere(1, radius=0.05).export(good)
    path = tmp_path / f"m{ext}"
    path.write_bytes(mutate(good.read_bytes(), data.draw))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            mesh = read_mesh(path)
        except InputError:
            mesh = None
    # a damaged file gets one clear error, not numpy's warnings before it
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    if mesh is not None:
        assert len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all()


finite = st.floats(-3, 3, allow_nan=False, width=32)
anything = st.one_of(finite, st.just(np.nan), st.just(np.inf), st.floats(-1e9, 1e9))


@given(n=st.integers(0, 60), k=st.sampled_from([1, 2, 3, 4]), data=st.data(),
       method=st.sampled_from(["partial", "convex-hull", "cnn"]))
def test_complete_on_generated_arrays(n, k, data, method):
    arr = np.array(data.draw(st.lists(anything, min_size=n * k, max_size=n * k)),
                   dtype=np.float64).reshape(n, k)
    if data.draw(st.booleans()):   # a plausible cloud with a few generated rows mixed in
        arr = np.vstack([CLOUD[:, :k], arr]) if k == 3 else arr
    touches = data.draw(st.sampled_from([None, CLOUD[:5] + [0, 0, 0.05], np.zeros((0, 3)),
                                         np.full((2, 3), np.nan), "text"]))
    options = {}
    if method == "cnn":
        options["symmetric"] = data.draw(st.sampled_from([False, True, "no", 1, None]))
    pose = data.draw(st.sampled_from([None, np.eye(4), np.zeros((4, 4)), np.eye(3),
                                      np.diag([1.0, 1.0, 1.0, 2.0])]))
    try:
        c = complete(arr, touches, method=method, camera_pose=pose, **options)
    except InputError:
        return
    assert len(c.mesh.faces) >= 0 and c.timings["total"] > 0


@pytest.fixture(scope="module")
def triplet_file(small_triplet_file):
    return small_triplet_file


def _mutate_triplet(path, draw):
    how = draw(st.sampled_from(["delete", "config", "version", "bytes", "rows"]))
    if how == "bytes":
        path.write_bytes(mutate(path.read_bytes(), draw))
        return
    with h5py.File(path, "a") as f:
        if how == "delete":
            names = []
            f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
            del f[draw(st.sampled_from(sorted(names)))]
        elif how == "config":
            f.attrs["config"] = draw(st.sampled_from(["", "{", "[]", "null", json.dumps({"x": 1})]))
        elif how == "version":
            f.attrs["format_version"] = draw(st.sampled_from([0, 2, -1, "one"]))
        else:
            del f["views/split"]
            f["views/split"] = np.full(3, 7, np.uint8)


@given(data=st.data(), reader=st.sampled_from(["info", "train", "merge", "score"]))
def test_damaged_triplet_files_are_named_as_such(triplet_file, data, reader, capsys):
    with tempfile.TemporaryDirectory() as d:
        _damaged_triplet_case(triplet_file, Path(d), data, reader, capsys)


def _damaged_triplet_case(triplet_file, tmp_path, data, reader, capsys):
    path = tmp_path / "t.h5"
    shutil.copy(triplet_file, path)
    _mutate_triplet(path, data.draw)
    before = path.read_bytes()
    argv = {"info": ["dataset", "info", str(path)],
            "train": ["train", "--data", str(path), "--out", str(tmp_path / "n.pt"), "--steps",
                      "1", "--width", "0.25", "--threads", "1", "--eval-every", "1"],
            "merge": ["dataset", "merge", str(path), str(triplet_file), "--out",
                      str(tmp_path / "m.h5")],
            "score": ["score", "--model", "cnn", "--data", str(path), "--max-views", "2"]}[reader]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc in (0, 2), err
    if rc == 2:
        assert err.count("\n") == 1 and "error:" in err
        assert not (tmp_path / "m.h5").exists() and not (tmp_path / "n.pt").exists()
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith((".tmp", ".part"))]


@given(data=st.data())
def test_output_guards_protect_inputs(data, capsys):
    with tempfile.TemporaryDirectory() as d:
        _output_guard_case(Path(d), data, capsys)


def _output_guard_case(tmp_path, data, capsys):
    cloud = tmp_path / "cloud.npy"
    np.save(cloud, CLOUD)
    before = cloud.read_bytes()
    (tmp_path / "folder").mkdir(exist_ok=True)
    bad = data.draw(st.sampled_from([cloud, tmp_path / "folder", cloud / "mesh.ply",
                                     tmp_path / "cloud.npy"]))
    flag = data.draw(st.sampled_from(["--out", "--report"]))
    argv = ["complete", "--depth", str(cloud), "--method", "convex-hull",
            "--out", str(tmp_path / "ok.ply")]
    if flag == "--out":
        argv[-1] = str(bad)
    else:
        argv += ["--report", str(bad)]
    assert main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert cloud.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy", "folder"]
