"""tools/error_map.py: where a completion's wrong voxels lie."""
import importlib.util
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[2] / "tools" / "error_map.py"
_spec = importlib.util.spec_from_file_location("error_map", _PATH)
error_map = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(error_map)


def _slab(z0, z1):
    g = np.zeros((40, 40, 40), bool)
    g[10:30, 10:30, z0:z1] = True
    return g


def test_a_back_one_voxel_too_deep_is_counted_on_the_back():
    truth = _slab(10, 20)                 # 400 columns, back at z = 19
    prob = _slab(10, 21).astype(float)    # every column one voxel too deep
    touch = np.zeros_like(truth)
    touch[15, 15, 19] = True
    r = error_map.column_errors(prob, truth, touch)
    assert (r["fp"], r["fn"]) == (400, 0)
    assert (r["front"], r["back"], r["outside"]) == (0, 400, 0)
    assert r["behind_back"][1] == 400 and sum(r["behind_back"].values()) == 400
    # every column the slab reaches is in one distance bin; the touched one at distance 0
    columns = [c for c, _ in r["by_distance"]]
    assert sum(columns) == 400 and columns[0] == 1
    assert sum(e for _, e in r["by_distance"]) == 400


def test_missing_front_and_stray_voxels_outside():
    truth = _slab(10, 20)
    prob = _slab(11, 20).astype(float)    # the first layer missing: on the front half
    prob[0, 0, 0] = 1.0                   # a stray voxel in a column the object misses
    r = error_map.column_errors(prob, truth, np.zeros_like(truth))
    assert (r["fp"], r["fn"]) == (1, 400)
    assert (r["front"], r["back"], r["outside"]) == (400, 0, 1)
    # no touch at all: every column is far from one
    assert [c for c, _ in r["by_distance"]][-1] == 400
