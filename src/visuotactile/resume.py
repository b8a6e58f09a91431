"""Resuming long evaluations: finished cases are kept in a hidden file beside the output.

``visuotactile evaluate`` and ``visuotactile grasp evaluate`` save every finished case to
``.OUT.partial`` (atomically); a re-run with the same configuration reuses them and only
computes the rest, and the file is removed once the results are written.
"""
from __future__ import annotations

import json
from pathlib import Path

from .io import write_json_atomic

__all__ = ["partial_path", "load_done", "CaseLog"]


def partial_path(out) -> Path:
    """The resume file of an output file."""
    out = Path(out)
    return out.with_name(f".{out.name}.partial")


def load_done(out, config: dict) -> dict:
    """Finished cases of an interrupted run with the same ``config``.

    Returns
    -------
    dict
        ``(mesh, view, method, moves) -> case`` (``moves`` None outside a touch curve); empty if there is no resume file, it is damaged,
        or it belongs to another configuration.
    """
    p = partial_path(out)
    if not p.exists():
        return {}
    try:
        saved = json.loads(p.read_text())
        if saved.get("config") != config:
            return {}
        return {(c["mesh"], c["view"], c["method"], c.get("moves")): c for c in saved["cases"]}
    except (ValueError, KeyError, TypeError):
        return {}


class CaseLog:
    """Callable that saves the cases so far to the resume file of ``out``."""

    def __init__(self, out, config: dict):
        self.path, self.config = partial_path(out), config

    def __call__(self, cases) -> None:
        write_json_atomic(self.path, {"config": self.config, "cases": list(cases)})

    def finish(self) -> None:
        """Remove the resume file (call once the results are written)."""
        self.path.unlink(missing_ok=True)
