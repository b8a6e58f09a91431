import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.models.inputs import in_channels, make_input


def _grids():
    depth = np.zeros((40, 40, 40), bool)
    touch = np.zeros((40, 40, 40), bool)
    depth[10, 11, 12] = True
    touch[30, 31, 32] = True
    touch[10, 11, 12] = True  # a touch where the camera also saw the surface
    return depth, touch


def test_merged_is_the_union_of_the_grids_in_use():
    depth, touch = _grids()
    x = make_input(depth, touch, "depth+tactile", "merged")
    assert x.shape == (1, 40, 40, 40) and x.dtype == np.float32
    assert x.sum() == 2 and x[0, 10, 11, 12] == 1 and x[0, 30, 31, 32] == 1
    assert make_input(depth, touch, "depth", "merged").sum() == 1
    t = make_input(None, touch, "tactile", "merged")
    assert t.sum() == 2 and t[0, 30, 31, 32] == 1


def test_separate_keeps_depth_then_touch_and_zeroes_the_unused_one():
    depth, touch = _grids()
    x = make_input(depth, touch, "depth+tactile", "separate")
    assert x.shape == (2, 40, 40, 40)
    np.testing.assert_array_equal(x[0], depth)
    np.testing.assert_array_equal(x[1], touch)
    d = make_input(depth, None, "depth", "separate")
    np.testing.assert_array_equal(d[0], depth)
    assert d[1].sum() == 0
    assert in_channels("merged") == 1 and in_channels("separate") == 2


def test_bad_inputs_are_refused():
    depth, touch = _grids()
    with pytest.raises(InputError, match="shape"):
        make_input(depth[:20], touch, "depth+tactile")
    with pytest.raises(InputError, match="needs a tactile"):
        make_input(depth, None, "depth+tactile")
    with pytest.raises(InputError, match="input mode"):
        make_input(depth, touch, "touch")
    with pytest.raises(InputError, match="channel layout"):
        make_input(depth, touch, "depth", "stacked")


def test_offsets_layout_is_the_merged_grid_and_the_depth_offsets():
    import doctest

    from visuotactile.models import inputs
    assert doctest.testmod(inputs).failed == 0
    depth, touch = _grids()
    off = np.random.default_rng(0).uniform(-0.5, 0.5, (3, 40, 40, 40)).astype(np.float32)
    x = make_input(depth, touch, "depth+tactile", "offsets", depth_offsets=off)
    assert x.shape == (4, 40, 40, 40) and in_channels("offsets") == 4
    np.testing.assert_array_equal(x[0], make_input(depth, touch, "depth+tactile")[0])
    # offsets only where a depth point is; the touch-only voxel (30, 31, 32) has none
    np.testing.assert_array_equal(x[1:, 10, 11, 12], off[:, 10, 11, 12])
    assert np.count_nonzero(x[1:]) == 3
    t = make_input(None, touch, "tactile", "offsets")     # no depth: no offsets needed
    assert t[1:].sum() == 0 and t[0].sum() == 2
    with pytest.raises(InputError, match="needs the depth points' offsets"):
        make_input(depth, touch, "depth+tactile", "offsets")
    with pytest.raises(InputError, match="offsets must have shape"):
        make_input(depth, touch, "depth+tactile", "offsets", depth_offsets=off[:2])


LAYOUTS = [(m, c) for m in ("depth", "tactile", "depth+tactile")
           for c in ("merged", "separate", "offsets", "separate+offsets")]


def test_the_richest_layout_converts_to_every_other_exactly():
    from visuotactile.models.inputs import convert_input

    depth, touch = _grids()
    off = np.random.default_rng(1).uniform(-0.5, 0.5, (3, 40, 40, 40)).astype(np.float32)
    rich = ("depth+tactile", "separate+offsets")
    x = make_input(depth, touch, *rich, depth_offsets=off)[None]
    for mode, channels in LAYOUTS:
        want = make_input(depth if mode != "tactile" else None,
                          touch if mode != "depth" else None, mode, channels, off)
        got = convert_input(x, rich, (mode, channels))
        assert got.shape == (1,) + want.shape
        np.testing.assert_array_equal(got[0], want, err_msg=f"{mode} {channels}")
    assert convert_input(x, rich, rich) is x


def test_a_conversion_that_needs_what_the_source_lacks_is_refused():
    from visuotactile.models.inputs import convert_input

    depth, touch = _grids()
    merged = make_input(depth, touch, "depth+tactile", "merged")[None]
    with pytest.raises(InputError, match="do not carry the depth"):
        convert_input(merged, ("depth+tactile", "merged"), ("depth", "merged"))
    with pytest.raises(InputError, match="depth offsets"):
        convert_input(merged, ("depth+tactile", "merged"), ("depth+tactile", "offsets"))
    alone = make_input(depth, None, "depth", "separate")[None]
    with pytest.raises(InputError, match="do not carry the touch"):
        # a depth-only input's touch channel is zeros, not touches
        convert_input(alone, ("depth", "separate"), ("depth+tactile", "separate"))
    with pytest.raises(InputError, match="shape"):
        convert_input(merged[..., :20], ("depth+tactile", "merged"), ("depth+tactile", "separate"))
