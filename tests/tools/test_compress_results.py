"""tools/compress_results.py: large result files kept gzip-compressed, links kept working."""
import gzip
import importlib.util
import json
from pathlib import Path

from visuotactile.io import read_json

_PATH = Path(__file__).resolve().parents[2] / "tools" / "compress_results.py"
_spec = importlib.util.spec_from_file_location("compress_results", _PATH)
compress_results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compress_results)


def test_no_large_result_file_is_left_uncompressed():
    # the checkout stays small enough to send whole to a training machine
    big = [str(p.relative_to(compress_results.ROOT)) for p in compress_results.oversized()]
    assert big == [], "run: python tools/compress_results.py"


def test_compress_keeps_the_bytes_and_relinks_the_page(tmp_path):
    data = {"cases": [{"mesh": "box", "jaccard_80": 0.5 + i / 1000} for i in range(500)]}
    path = tmp_path / "run.json"
    path.write_text(json.dumps(data, indent=1))
    raw = path.read_bytes()
    page = tmp_path / "page.md"
    page.write_text("the [cases](run.json), [a section](#run), [kept](other.json)\n")
    out = compress_results.compress(path)
    assert out.name == "run.json.gz" and not path.exists()
    assert gzip.decompress(out.read_bytes()) == raw
    assert read_json(out) == data
    # the same JSON always gives the same bytes (no time stamp in the header)
    again = tmp_path / "again.json"
    again.write_bytes(raw)
    assert compress_results.compress(again).read_bytes() == out.read_bytes()
    assert compress_results.relink(page, {path.resolve()}) == 1
    assert page.read_text() == "the [cases](run.json.gz), [a section](#run), [kept](other.json)\n"
