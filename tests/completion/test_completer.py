"""Completer: one network loaded once; a batch of views through one forward pass."""
import numpy as np
import pytest
import torch

from conftest import DilateBehind
from visuotactile.completion import Completer, complete
from visuotactile.errors import InputError
from visuotactile.models import load_model
from visuotactile.models.device import resolve_device


class Counting:
    """The shipped network behind a proxy that records the shape of every call."""

    def __init__(self, net):
        self.net, self.calls = net, []
        self.input_mode, self.channels = net.input_mode, net.channels

    def predict_proba(self, x, batch_size: int = 32, precision: str = "fp32"):
        self.calls.append(np.shape(x))
        return self.net.predict_proba(x, batch_size=batch_size, precision=precision)


def test_a_batch_runs_the_network_once_and_equals_one_view_at_a_time(sphere_view, box_view):
    net = Counting(load_model("cnn", device="cpu"))
    completer = Completer(net)
    assert completer.method == "cnn"
    items = [(sphere_view.depth, sphere_view.tactile), (box_view.depth, None),
             (box_view.depth, box_view.tactile)]
    batch = completer.complete_batch(items)
    assert net.calls == [(3, 5, 40, 40, 40)]              # one forward pass for three views
    for (depth, touch), got in zip(items, batch):
        alone = complete(depth, touch, method="cnn", model=net.net)     # one view at a time
        assert got.method == "cnn"
        np.testing.assert_allclose(got.probabilities, alone.probabilities, atol=1e-4)
        assert (got.occupancy != alone.occupancy).sum() <= 2
        assert abs(len(got.mesh.faces) - len(alone.mesh.faces)) <= 0.01 * len(alone.mesh.faces)
        assert got.warnings == alone.warnings
        assert {"validate", "voxelize", "network", "surface", "total"} <= set(got.timings)
    # the touches made a difference, so the views were not mixed up in the batch
    assert (batch[1].occupancy != batch[2].occupancy).any()


def test_a_batch_keeps_options_and_the_mirror_average(sphere_view, box_view):
    completer = Completer(DilateBehind(), method="cnn")
    items = [(sphere_view.depth, sphere_view.tactile), (box_view.depth, box_view.tactile)]
    batch = completer.complete_batch(items, symmetric=True, surface="marching-cubes")
    for (depth, touch), got in zip(items, batch):
        alone = complete(depth, touch, method="cnn", model=DilateBehind(), symmetric=True,
                         surface="marching-cubes")
        np.testing.assert_allclose(got.probabilities, alone.probabilities, atol=1e-6)
        np.testing.assert_allclose(got.mirror_spread, alone.mirror_spread, atol=1e-6)
        np.testing.assert_allclose(got.mesh.vertices, alone.mesh.vertices, atol=1e-9)
        assert "carve" not in got.timings                 # the surface option was used


def test_a_bad_view_fails_alone_with_return_errors(sphere_view):
    completer = Completer(DilateBehind(), method="cnn")
    items = [(sphere_view.depth, None), (np.zeros((3, 3)) + 1.0, None),
             (sphere_view.depth * 1000.0, None)]
    out = completer.complete_batch(items, return_errors=True)
    assert out[0].method == "cnn" and len(out[0].mesh.faces)
    assert isinstance(out[1], InputError) and "3 finite points" in str(out[1])
    assert isinstance(out[2], InputError) and "millimetres" in str(out[2])
    with pytest.raises(InputError, match="3 finite points"):
        completer.complete_batch(items)
    with pytest.raises(InputError, match=r"item 0 of the batch must be a \(depth, tactile\)"):
        completer.complete_batch([sphere_view.depth])


def test_methods_without_a_network_complete_one_view_at_a_time(sphere_view):
    completer = Completer("partial")
    assert completer.network is None
    (got,) = completer.complete_batch([(sphere_view.depth, sphere_view.tactile)])
    alone = complete(sphere_view.depth, sphere_view.tactile, method="partial")
    np.testing.assert_allclose(got.mesh.vertices, alone.mesh.vertices)
    with pytest.raises(InputError, match="precision applies to the network methods"):
        Completer("partial", precision="bf16")


def test_the_network_and_precision_are_fixed_when_it_is_made(sphere_view):
    completer = Completer(DilateBehind(), method="cnn")
    with pytest.raises(InputError, match="model are set when it is made"):
        completer.complete(sphere_view.depth, model="cnn")
    with pytest.raises(InputError, match="has no option 'n'"):
        completer.complete_batch([(sphere_view.depth, None)], n=3)
    with pytest.raises(InputError, match="runs in float32 only"):
        Completer(DilateBehind(), precision="bf16")
    with pytest.raises(InputError, match="a network serves the network methods"):
        Completer(DilateBehind(), method="partial")
    with pytest.raises(InputError, match="model must be a method name"):
        Completer(3)
    assert Completer(DilateBehind(input_mode="depth")).method == "depth-cnn"


def test_cuda_asked_for_without_cuda_is_a_clear_input_error(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(InputError, match="torch sees no CUDA device.*use device 'cpu' or 'auto'"):
        Completer("cnn", device="cuda")
    with pytest.raises(InputError, match="no CUDA device"):
        load_model("cnn", device="cuda")
    assert resolve_device("auto").type == "cpu"
    assert Completer("cnn", device="auto").device.type == "cpu"
    with pytest.raises(InputError, match="unknown device 'gpu'"):
        resolve_device("gpu")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_auto_runs_the_network_on_the_gpu(sphere_view):
    completer = Completer("cnn", device="auto")
    assert next(completer.network.parameters()).device.type == "cuda"
    got = completer.complete(sphere_view.depth, sphere_view.tactile)
    cpu = Completer("cnn", device="cpu").complete(sphere_view.depth, sphere_view.tactile)
    np.testing.assert_allclose(got.probabilities, cpu.probabilities, atol=1e-3)
