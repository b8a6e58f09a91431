"""Copy a triplet file with stronger compression, so it travels to a training machine.

The builder writes its large arrays with LZF, fast to write and read. A GPU machine that
receives the working tree whole (64 MiB, code included) needs the data smaller: gzip
(level 4) after HDF5's byte shuffle takes the live-grade fine-tune data (``data/ft.h5``,
5,691 views) from 54 MB to about 40 MB. Every array, attribute and value is kept as it is,
and the copy is checked against the original before it is kept (the same views, and
every array equal), so training on either gives the same run::

    python tools/pack_dataset.py data/ft.h5 gpu/ft.h5

The GPU training plan that uses it is in docs/gpu_training.md.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

from visuotactile.dataset.format import open_dataset
from visuotactile.io import atomic_write

#: arrays smaller than this (bytes) are copied as they are
SMALL = 1 << 20


def _copy(src: h5py.Group, dst: h5py.Group, level: int) -> None:
    for key, value in src.attrs.items():
        dst.attrs[key] = value
    for name, item in src.items():
        if isinstance(item, h5py.Group):
            _copy(item, dst.create_group(name), level)
            continue
        data = item[()]
        kw = {}
        if item.nbytes > SMALL and item.ndim >= 1 and item.dtype.kind in "uif":
            kw = dict(compression="gzip", compression_opts=level, shuffle=True,
                      chunks=(max(1, min(64, item.shape[0])),) + item.shape[1:])
        ds = dst.create_dataset(name, data=data, dtype=item.dtype, **kw)
        for key, value in item.attrs.items():
            ds.attrs[key] = value


def _same(a: h5py.Group, b: h5py.Group) -> bool:
    if set(a.keys()) != set(b.keys()) or dict(a.attrs).keys() != dict(b.attrs).keys():
        return False
    for key in a.attrs:
        if not np.array_equal(np.asarray(a.attrs[key]), np.asarray(b.attrs[key])):
            return False
    for name, item in a.items():
        if isinstance(item, h5py.Group):
            if not _same(item, b[name]):
                return False
            continue
        x, y = item[()], b[name][()]
        if x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def pack(src, dst, level: int = 4) -> Path:
    """Write ``src`` (a triplet file) to ``dst`` with gzip + shuffle; check it; return ``dst``."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise SystemExit(f"{dst} is the input; choose another output name")
    with open_dataset(src) as f:
        with atomic_write(dst, "w+b") as raw:   # h5py reads back what it writes
            with h5py.File(raw, "w") as g:
                _copy(f, g, level)
                g.flush()
                if not _same(f, g):
                    raise SystemExit(f"the copy of {src} differs from it; nothing written")
    return dst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", help="a triplet file (dataset build's output)")
    ap.add_argument("dst", help="the packed copy")
    ap.add_argument("--level", type=int, default=4, help="gzip level 1-9 (default 4)")
    args = ap.parse_args(argv)
    out = pack(args.src, args.dst, args.level)
    a, b = Path(args.src).stat().st_size, out.stat().st_size
    print(f"{out}: {b / 1e6:.1f} MB (from {a / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
