"""The CNN methods with stand-in networks: inputs, surfaces, model resolution and caching."""
import numpy as np
import pytest
import torch

from conftest import DilateBehind
from visuotactile import metrics
from visuotactile.completion import cnn, complete
from visuotactile.errors import InputError
from visuotactile.models.precision import bf16_supported


def test_cnn_feeds_depth_and_touch_merged(sphere_view):
    v = sphere_view
    net = DilateBehind()
    c = complete(v.depth, v.tactile, method="cnn", model=net)
    (x,) = net.inputs
    assert x.shape == (1, 1, 40, 40, 40) and x.dtype == np.float32
    expected = v.grid.voxelize(v.depth) | v.grid.voxelize(v.tactile)
    np.testing.assert_array_equal(x[0, 0] > 0.5, expected)
    assert c.probabilities.shape == (40, 40, 40) and c.probabilities.dtype == np.float32
    np.testing.assert_array_equal(c.occupancy, c.probabilities >= 0.5)
    assert {"voxelize", "load_model", "network", "surface", "total"} <= set(c.timings)


def test_separate_channels_keep_touch_apart(sphere_view):
    v = sphere_view
    net = DilateBehind(channels="separate")
    complete(v.depth, v.tactile, method="cnn", model=net)
    (x,) = net.inputs
    assert x.shape == (1, 2, 40, 40, 40)
    np.testing.assert_array_equal(x[0, 0] > 0.5, v.grid.voxelize(v.depth))
    np.testing.assert_array_equal(x[0, 1] > 0.5, v.grid.voxelize(v.tactile))


def test_offsets_channels_carry_the_depth_clouds_sub_voxel_positions(sphere_view):
    from visuotactile.models.symmetry import SYMMETRIES, apply_symmetry_to_input
    v = sphere_view
    net = DilateBehind(channels="offsets")
    complete(v.depth, v.tactile, method="cnn", model=net)
    (x,) = net.inputs
    assert x.shape == (1, 4, 40, 40, 40)
    depth = v.grid.voxelize(v.depth)
    np.testing.assert_array_equal(x[0, 0] > 0.5, depth | v.grid.voxelize(v.tactile))
    np.testing.assert_allclose(x[0, 1:], v.grid.point_offsets(v.depth))
    assert np.abs(x[0, 1:, depth]).mean() > 0.05       # a sphere is not on voxel centres
    # mirror-averaged, the eight images map the offsets as vectors
    net = DilateBehind(channels="offsets")
    complete(v.depth, v.tactile, method="cnn", model=net, symmetric=True)
    (x8,) = net.inputs
    for k, s in enumerate(SYMMETRIES):
        np.testing.assert_array_equal(x8[k], apply_symmetry_to_input(x, s, "offsets")[0])


def test_symmetric_runs_the_network_once_on_the_eight_mirror_images(sphere_view):
    v = sphere_view
    net = DilateBehind()
    c = complete(v.depth, v.tactile, method="cnn", model=net, symmetric=True)
    (x,) = net.inputs                                   # one batched call
    assert x.shape == (8, 1, 40, 40, 40)
    expected = v.grid.voxelize(v.depth) | v.grid.voxelize(v.tactile)
    np.testing.assert_array_equal(x[0, 0] > 0.5, expected)       # the identity first
    np.testing.assert_array_equal(x[1, 0] > 0.5, expected[:, ::-1])  # then flip y
    # a network that commutes with the mirrors (DilateBehind only acts along z) gives the
    # same completion either way
    once = complete(v.depth, v.tactile, method="cnn", model=DilateBehind())
    np.testing.assert_allclose(c.probabilities, once.probabilities, atol=1e-6)


@pytest.mark.skipif(not bf16_supported(torch.device("cpu")),
                    reason="this CPU has no AVX512-BF16/AMX")
def test_bf16_completion_matches_float32_with_the_shipped_network(sphere_view):
    v = sphere_view
    fp32 = complete(v.depth, v.tactile, method="cnn")
    bf16 = complete(v.depth, v.tactile, method="cnn", precision="bf16")
    assert np.abs(bf16.probabilities - fp32.probabilities).max() < 0.02
    assert (bf16.occupancy != fp32.occupancy).sum() <= 10          # of 64,000 voxels
    both = complete(v.depth, v.tactile, method="cnn", precision="bf16", symmetric=True)
    assert (both.occupancy != fp32.occupancy).mean() < 0.01


def test_bf16_is_refused_for_a_network_that_runs_in_float32_only(sphere_view):
    v = sphere_view
    with pytest.raises(InputError, match="runs in float32 only"):
        complete(v.depth, v.tactile, method="cnn", model=DilateBehind(), precision="bf16")
    with pytest.raises(InputError, match="unknown precision 'half'"):
        complete(v.depth, v.tactile, method="cnn", precision="half")


def test_depth_cnn_never_sees_the_touches(sphere_view):
    v = sphere_view
    net = DilateBehind(input_mode="depth")
    with_touch = complete(v.depth, v.tactile, method="depth-cnn", model=net)
    without = complete(v.depth, None, method="depth-cnn", model=net)
    np.testing.assert_array_equal(net.inputs[0], net.inputs[1])
    np.testing.assert_allclose(with_touch.mesh.vertices, without.mesh.vertices)


def test_cnn_mesh_completes_behind_the_view(sphere_view):
    v = sphere_view
    c = complete(v.depth, v.tactile, method="cnn", model=DilateBehind(depth=30))
    partial = complete(v.depth, v.tactile, method="partial")
    assert c.mesh.is_watertight
    assert metrics.mesh_jaccard(c.mesh, v.mesh) > 0.6 > metrics.mesh_jaccard(partial.mesh, v.mesh)


def test_surface_extractor_is_selectable(sphere_view):
    v = sphere_view
    a = complete(v.depth, v.tactile, method="cnn", model=DilateBehind(), surface="marching-cubes")
    b = complete(v.depth, v.tactile, method="cnn", model=DilateBehind(),
                 surface="carved", surface_options={"upsample": 3})
    assert len(b.mesh.faces) > len(a.mesh.faces)
    assert {"upsample", "carve", "marching_cubes"} <= set(b.timings)
    with pytest.raises(InputError, match="unknown surface extractor"):
        complete(v.depth, method="cnn", model=DilateBehind(), surface="nope")


def test_a_network_with_the_wrong_output_shape_is_reported(sphere_view):
    class Broken(DilateBehind):
        def predict_proba(self, x):
            return np.zeros((1, 32, 32, 32), np.float32)

    with pytest.raises(InputError, match="shape"):
        complete(sphere_view.depth, method="cnn", model=Broken())


def test_models_by_name_or_path_are_loaded_once(monkeypatch, tmp_path, sphere_view):
    loads = []

    def fake_load(name_or_path):
        loads.append(name_or_path)
        return DilateBehind()

    monkeypatch.setattr("visuotactile.models.load_model", fake_load)
    cnn._load.cache_clear()
    path = tmp_path / "net.pt"
    path.write_bytes(b"weights")
    a = cnn.resolve_model(str(path), "cnn")
    assert cnn.resolve_model(path, "cnn") is a
    assert cnn.resolve_model(None, "depth-cnn") is cnn.resolve_model("depth-cnn", "cnn")
    assert loads == [str(path.resolve()), "depth-cnn"]
    path.write_bytes(b"retrained weights")           # a new file is loaded again
    import os
    os.utime(path, ns=(1, 1))
    assert cnn.resolve_model(path, "cnn") is not a
    cnn._load.cache_clear()


def test_a_missing_model_file_is_an_input_error(tmp_path, sphere_view):
    cnn._load.cache_clear()
    with pytest.raises(InputError, match="does not exist"):
        complete(sphere_view.depth, method="cnn", model=tmp_path / "missing.pt")
    with pytest.raises(InputError, match="shipped name"):
        cnn.resolve_model(3.5, "cnn")


def test_the_completion_says_how_unsure_the_network_is(sphere_view):
    from visuotactile.completion import complete
    from visuotactile.metrics import binary_entropy

    v = sphere_view
    once = complete(v.depth, v.tactile, method="cnn")
    np.testing.assert_allclose(once.uncertainty, binary_entropy(once.probabilities))
    assert once.mirror_spread is None
    # most of the grid is certainly empty; the unsure voxels lie at the object's boundary
    assert (once.uncertainty < 0.1).mean() > 0.9
    unsure = once.uncertainty > 0.5
    assert unsure.any()
    from scipy import ndimage
    boundary = ndimage.binary_dilation(once.occupancy, iterations=2) & ~ndimage.binary_erosion(
        once.occupancy, iterations=2)
    assert (unsure & boundary).sum() > 0.8 * unsure.sum()
    sym = complete(v.depth, v.tactile, method="cnn", symmetric=True)
    assert sym.mirror_spread.shape == (40, 40, 40) and sym.mirror_spread.max() > 0
    assert sym.mirror_spread[unsure].mean() > sym.mirror_spread[~unsure].mean()


def test_the_shipped_touch_and_depth_networks_run_as_one_weighted_ensemble(sphere_view):
    v = sphere_view
    cnn._load.cache_clear()
    touch = complete(v.depth, v.tactile, method="cnn")
    depth = complete(v.depth, v.tactile, method="depth-cnn")
    mixed = complete(v.depth, v.tactile, method="cnn", model=[("cnn", 0.7), ("depth-cnn", 0.3)])
    np.testing.assert_allclose(mixed.probabilities,
                               0.7 * touch.probabilities + 0.3 * depth.probabilities,
                               atol=1e-5)
    assert 0 < np.abs(touch.probabilities - depth.probabilities).max()
    equal = cnn.resolve_model(["cnn", "depth-cnn"], "cnn")
    assert equal.weights.tolist() == [0.5, 0.5] and equal.channels == "separate+offsets"
    with pytest.raises(InputError, match="non-negative"):
        cnn.resolve_model([("cnn", -1.0), ("depth-cnn", 1.0)], "cnn")
    with pytest.raises(InputError, match="at least two networks"):
        cnn.resolve_model(["cnn"], "cnn")
