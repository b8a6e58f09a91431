"""What made a result: the command, the code's commit, the networks' weights.

Every table the experiments write is stamped with it, so that a figure in ``docs/results``
can be traced to the exact command, the commit of the code and the weights (by hash) that
produced it.
"""
from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path
from typing import Optional

__all__ = ["provenance", "stamp", "file_hash"]


def file_hash(path) -> str:
    """The first 12 hex digits of a file's SHA-256."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:12]


def _commit() -> Optional[str]:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def provenance(command: Optional[str], methods=(), models: Optional[dict] = None) -> dict:
    """The command line, the commit and the hash of each network a result used.

    Parameters
    ----------
    command : str, optional
        The command line that made the result.
    methods : sequence of str
        Its completion methods; the network ones (``cnn``, ``depth-cnn``) are hashed.
    models : dict, optional
        Method -> checkpoint used instead of the shipped weights, or a list of
        ``[checkpoint, weight]`` pairs for an ensemble (each member is hashed, and the
        record is a list of theirs, each with its ``weight``).
    """
    from .models.checkpoint import shipped_weights

    def record(path) -> dict:
        path = Path(path)
        return {"path": str(path), "sha256": file_hash(path) if path.is_file() else None}

    weights = {}
    for m in methods:
        if m not in ("cnn", "depth-cnn"):
            continue
        given = (models or {}).get(m)
        if isinstance(given, (list, tuple)):
            weights[m] = [dict(record(path), weight=float(w)) for path, w in given]
        else:
            weights[m] = record(given or shipped_weights(m))
    return {"command": command, "commit": _commit(), "weights": weights}


def stamp(prov: dict) -> str:
    """One Markdown paragraph of a :func:`provenance` record."""
    parts = []
    if prov.get("command"):
        parts.append(f"Made by `{prov['command']}`")
    if prov.get("commit"):
        parts.append(f"at commit {prov['commit']}")
    def one(v) -> str:
        return f"`{v['path'].split('/')[-1]}` sha256 {v['sha256']}"

    w = ", ".join(f"{m} " + (" + ".join(f"{v['weight']:g} x {one(v)}" for v in given)
                            if isinstance(given, list) else one(given))
                  for m, given in prov.get("weights", {}).items())
    if w:
        parts.append(f"with the weights {w}")
    return (" ".join(parts) + ".\n") if parts else ""
