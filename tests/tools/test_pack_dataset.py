"""tools/pack_dataset.py: a triplet file recompressed, every array and attribute kept."""
import importlib.util
from pathlib import Path

import h5py
import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "tools" / "pack_dataset.py"
_spec = importlib.util.spec_from_file_location("pack_dataset", _PATH)
pack_dataset = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pack_dataset)


def test_packed_copy_holds_the_same_views(small_triplet_file, tmp_path, monkeypatch):
    # the box-and-ball file's arrays are small: compress every one of them here
    monkeypatch.setattr(pack_dataset, "SMALL", 0)
    out = pack_dataset.pack(small_triplet_file, tmp_path / "packed.h5")
    with h5py.File(small_triplet_file, "r") as a, h5py.File(out, "r") as b:
        assert pack_dataset._same(a, b)
        assert b["views/truth"].compression == "gzip" and b["views/truth"].shuffle
        assert dict(a.attrs)["config"] == dict(b.attrs)["config"]
        assert np.array_equal(a["views/depth_offsets"][()], b["views/depth_offsets"][()],
                              equal_nan=True)
    from visuotactile.dataset.format import open_dataset
    with open_dataset(out) as f:
        assert len(f["views/split"]) > 0


def test_a_differing_copy_is_told(small_triplet_file, tmp_path):
    out = tmp_path / "copy.h5"
    with h5py.File(small_triplet_file, "r") as a, h5py.File(out, "w") as b:
        pack_dataset._copy(a, b, 1)
        b["views/truth"][0, 0] ^= 1
        assert not pack_dataset._same(a, b)


def test_the_input_is_never_overwritten(small_triplet_file):
    before = Path(small_triplet_file).read_bytes()
    with pytest.raises(SystemExit, match="is the input"):
        pack_dataset.pack(small_triplet_file, small_triplet_file)
    assert Path(small_triplet_file).read_bytes() == before
