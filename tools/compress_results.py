"""Keep the result files under docs/results small: gzip every JSON file over a size limit.

The evaluations write plain JSON (every case of a run: often 0.5 to 1.3 MB); the 191 such
files made up 49 of the checkout's 62 MiB, which a GPU machine must receive whole before it can
train anything.  Compressed, they take about a sixth of that.  This script replaces each
tracked or untracked ``docs/results/**/*.json`` larger than ``--limit`` bytes with
``NAME.json.gz`` (gzip level 9, no time stamp, so the same JSON gives the same bytes),
and rewrites every Markdown link to it in README.md and docs/.  Nothing is lost: the
compressed file holds the same bytes, and :func:`visuotactile.io.read_json` reads either
form::

    python tools/compress_results.py            # compress and relink
    python tools/compress_results.py --check    # list what would change; exit 1 if anything

``tests/tools/test_compress_results.py`` fails while a result file over the limit is left
uncompressed.
"""
from __future__ import annotations

import argparse
import gzip
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
#: result files larger than this (bytes) are kept gzip-compressed
LIMIT = 200_000
LINK = re.compile(r"(\]\()([^)#\s]+)((?:#[^)]*)?\))")


def oversized(limit: int = LIMIT) -> list:
    """The plain JSON files under docs/results larger than ``limit`` bytes, sorted."""
    return sorted(p for p in RESULTS.rglob("*.json") if p.stat().st_size > limit)


def compress(path: Path) -> Path:
    """Write ``path`` + ``.gz`` (deterministic bytes), check it, and remove ``path``."""
    raw = path.read_bytes()
    out = path.with_name(path.name + ".gz")
    out.write_bytes(gzip.compress(raw, compresslevel=9, mtime=0))
    if gzip.decompress(out.read_bytes()) != raw:     # never lose what was written
        out.unlink()
        raise RuntimeError(f"{out}: the compressed copy does not read back; {path} kept")
    path.unlink()
    return out


def pages():
    yield ROOT / "README.md"
    yield from (ROOT / "docs").rglob("*.md")


def relink(page: Path, moved: set) -> int:
    """Point the page's links to moved files at their ``.gz``; the number rewritten."""
    text = page.read_text()
    count = 0

    def fix(m):
        nonlocal count
        target = m.group(2)
        if "://" in target or not target.endswith(".json"):
            return m.group(0)
        if (page.parent / target).resolve() in moved:
            count += 1
            return m.group(1) + target + ".gz" + m.group(3)
        return m.group(0)

    new = LINK.sub(fix, text)
    if count:
        page.write_text(new)
    return count


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=LIMIT, help="bytes (default %(default)s)")
    ap.add_argument("--check", action="store_true", help="only list the files over the limit")
    args = ap.parse_args(argv)
    big = oversized(args.limit)
    if args.check:
        for p in big:
            print(f"{p.relative_to(ROOT)}: {p.stat().st_size} bytes")
        return 1 if big else 0
    before = sum(p.stat().st_size for p in big)
    moved = {p.resolve() for p in big}
    after = sum(compress(p).stat().st_size for p in big)
    links = sum(relink(page, moved) for page in pages())
    print(f"{len(big)} files: {before / 2**20:.1f} MiB -> {after / 2**20:.1f} MiB; {links} links rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
