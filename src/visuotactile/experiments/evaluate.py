"""The paper's completion comparison: Tables I (Jaccard), II (Hausdorff) and V (time).

Watkins-Valls et al. 2019, Section VI: every method completes the same simulated views
(:mod:`visuotactile.simulation`: a depth cloud, clean or with Kinect noise, plus Algorithm 1
touches or the contacts of guarded moves of the simulated hand; ``--protocol live`` is the
paper's *Holdout (Live)* column), and
each completion is scored against the true mesh: the 40^3 Jaccard of the occupancy, the
Jaccard of both meshes voxelised on one 80^3 grid, the Meshlab-style mean symmetric
Hausdorff distance, and the wall time from clouds to mesh.  ``visuotactile evaluate`` runs
this over any folder of meshes; ``visuotactile demo`` over built-in procedural objects.
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from ..engine import check_engine, map_objects
from ..errors import InputError
from ..io import check_outputs, write_json_atomic, write_text_atomic
from ..simulation import (PROTOCOLS, SimulatedView, grid_touches, protocol_sensing, simulate_views,
                          with_moves)

__all__ = ["SimulatedView", "simulate_views", "score_completion", "evaluate_objects",
           "summarize", "markdown_table", "touch_curve_table", "touch_policy_table",
           "policy_tests", "write_json",
           "parse_moves", "run_cli", "ALL_METHODS"]

ALL_METHODS = ("cnn", "depth-cnn", "partial", "convex-hull", "gpis")
METRICS = ("jaccard_40", "jaccard_80", "hausdorff_mm", "chamfer_mm")


def score_completion(completion, view: SimulatedView, seed=0) -> dict:
    """The paper's measures of one completion against its view's truth.

    Returns
    -------
    dict
        ``jaccard_40`` (the method's 40^3 occupancy, or its mesh voxelised on the view's
        grid, against the 40^3 truth), ``jaccard_80`` (both meshes on one 80^3 grid),
        ``hausdorff_mm`` (mean symmetric, Meshlab-style), ``hausdorff_max_mm``,
        ``chamfer_mm``, ``time_s``.
    """
    from ..metrics import hausdorff, jaccard, mesh_jaccard
    from ..voxelize import solid_occupancy

    mesh = completion.mesh
    empty = mesh is None or len(mesh.faces) == 0
    occ = completion.occupancy
    if occ is None:
        occ = (np.zeros(view.grid.shape, bool) if empty
               else solid_occupancy(mesh, view.grid))
    row = {"jaccard_40": float(jaccard(occ, view.truth)), "time_s": completion.timings["total"]}
    if empty:
        row.update(jaccard_80=0.0, hausdorff_mm=float("nan"), hausdorff_max_mm=float("nan"),
                   chamfer_mm=float("nan"))
        return row
    d = hausdorff(mesh, view.truth_mesh, seed=seed)
    row.update(jaccard_80=float(mesh_jaccard(mesh, view.truth_mesh)),
               hausdorff_mm=1000 * d.mean, hausdorff_max_mm=1000 * d.max,
               chamfer_mm=1000 * (d.a_to_b + d.b_to_a) / 2)
    return row


def _split_of(name: str, split_lookup: dict) -> str:
    return split_lookup.get(name, "unseen_mesh")


def evaluate_objects(objects, views: int = 3, seed: int = 0, methods=ALL_METHODS,
                     noise: str = "none", touch: str = "algorithm1", split_lookup=None,
                     progress: Optional[bool] = None, keep_completions: bool = False,
                     method_options: Optional[dict] = None, done=None, on_case=None,
                     protocol: Optional[str] = None, moves=None,
                     contact_error: float = 0.003, engine: str = "local",
                     workers: Optional[int] = None, address: Optional[str] = None,
                     touch_policies=None, free_space: bool = False) -> dict:
    """Complete simulated views of objects with every method and score them.

    Parameters
    ----------
    objects : iterable of (name, trimesh.Trimesh)
        Centred meshes in their own frames.
    views : int
        Views per object.
    seed : int
    methods : sequence of str
    noise, touch : str
        Depth noise (``"none"``, ``"kinect"``) and touch model (``"algorithm1"``, ``"hand"``).
    protocol : {"clean", "noisy", "hand", "live"}, optional
        Sets ``noise`` and ``touch`` together (:data:`visuotactile.simulation.PROTOCOLS`).
    moves : int or sequence of int, optional
        Guarded moves per view of the hand (default 6, the paper's).  Several values give a
        touch curve: each view is simulated once with the most moves and completed with the
        contacts of its first ``k`` moves for every ``k``; every case records its ``moves``.
    contact_error : float
        The hand's contact-localisation error, metres.
    split_lookup : dict, optional
        Mesh name -> split label (e.g. the shipped model's ``train_mesh`` and
        ``holdout_mesh``); others are labelled ``unseen_mesh``.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    keep_completions : bool
        Also return the views and completions (for figures and writing meshes).
    method_options : dict, optional
        Method name -> keyword options for :func:`visuotactile.completion.complete`.
    done : dict, optional
        ``(mesh, view, method, moves) -> case`` already computed (an interrupted run's, see
        :mod:`visuotactile.resume`); they are reused, not recomputed (nor kept for the figures).
    on_case : callable, optional
        Called with the list of cases after every view (after every object where the
        objects run in other processes), e.g. to save them for resuming.
    engine, workers, address
        Where the objects run, one task each (:func:`visuotactile.engine.map_tasks`; default
        here, one after another); the cases are the same on every engine.
    touch_policies : sequence of str, optional
        Compare how the guarded moves are chosen (:mod:`.active_touch`): ``random`` (the
        view's own random moves, the plain touch curve), ``uncertainty``, ``oracle``.
        Every case then records its ``touch_policy``; the non-random policies run for the
        methods that take touches and give probabilities (``cnn``), the others get
        ``random`` only.  Adds ``touch_policies`` (policy -> moves -> per-method summary)
        and ``touch_policy_tests`` (each policy against ``random``, paired per view).
    free_space : bool
        Hand touches: carve the ``cnn``'s surface where each guarded move's hand swept
        before it touched (``complete(..., sweeps=)``), as a robot that knows its own
        hand's path can.

    Returns
    -------
    dict
        ``config``, ``methods`` (per-method summary), ``cases`` (one row per view and
        method) and, if ``keep_completions``, ``views`` and ``completions``.
    """
    from ..completion import METHODS

    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(METHODS))}")
    split_lookup = split_lookup or {}
    method_options = method_options or {}
    done = dict(done or {})
    objects = list(objects)
    if protocol is not None:
        if protocol not in PROTOCOLS:
            raise InputError(f"unknown protocol {protocol!r}; expected one of "
                             f"{', '.join(PROTOCOLS)}")
        noise, touch = PROTOCOLS[protocol]
    # one number is the moves of every view; a list is a touch curve
    several = moves is not None and np.ndim(moves) > 0
    curve = sorted({int(k) for k in np.atleast_1d(moves)}) if several else None
    if moves is not None and not several and int(moves) < 0:
        raise InputError(f"moves must be a non-negative integer; got {moves}")
    if curve is not None and (not curve or curve[0] < 0):
        raise InputError(f"moves must be non-negative integers; got {moves}")
    if curve is not None and touch != "hand":
        raise InputError("moves count guarded moves of the hand: use them with --protocol "
                         "hand or live (or --touch hand)")
    policies = _check_policies(touch_policies, touch)
    if policies and curve is None:
        # a policy is compared move by move: one value is a curve of one point
        curve = [int(moves) if moves is not None else 6]
    n_moves = curve[-1] if curve else (int(moves) if moves is not None else 6)
    sensing = protocol_sensing(None, noise, touch, moves=n_moves, contact_error=contact_error)
    levels = curve if curve is not None else [None]
    if progress is None:
        progress = sys.stderr.isatty()
    check_engine(engine, workers, address)
    # one task per object; the cases come back in object order whatever engine ran them
    tasks = [dict(oi=oi, name=name, mesh=mesh, views=views, seed=seed, sensing=sensing,
                  levels=levels, methods=methods, method_options=method_options,
                  done={k: c for k, c in done.items() if k[0] == name},
                  split=_split_of(name, split_lookup), keep=keep_completions,
                  policies=policies, free_space=free_space)
             for oi, (name, mesh) in enumerate(objects)]
    per_object = map_objects(_object_task, tasks, lambda r: r[0], engine, workers, address,
                             on_case=on_case, progress=progress, desc="evaluate")
    cases = [c for r in per_object for c in r[0]]
    kept_views = [v for r in per_object for v in r[1]]
    kept = {k: c for r in per_object for k, c in r[2].items()}
    config = {"views": views, "seed": seed, "methods": methods, "noise": noise,
              "touch": touch, "n_objects": len(objects)}
    if protocol is not None:
        config["protocol"] = protocol
    if touch == "hand":
        config.update(moves=curve if curve is not None else n_moves, contact_error=contact_error)
        if free_space:
            config["free_space"] = True
    all_cases = cases
    if policies:
        config["touch_policies"] = policies
        # the plain summaries are of one policy: random's (today's moves) if it ran
        base = "random" if "random" in policies else policies[0]
        cases = [c for c in cases if c.get("touch_policy") == base]
    top = [c for c in cases if c.get("moves") == levels[-1]] if curve is not None else cases
    result = {"config": config, "methods": summarize(top, methods), "cases": all_cases}
    if policies:
        result["touch_policies"] = {
            p: {str(k): summarize([c for c in all_cases if c.get("touch_policy") == p
                                   and c.get("moves") == k], methods) for k in curve}
            for p in policies}
        result["touch_policy_tests"] = policy_tests(all_cases, policies, methods, curve)
    if curve is not None:
        result["touch_curve"] = {str(k): summarize([c for c in cases if c.get("moves") == k],
                                                   methods) for k in curve}
        cases_top = top
    else:
        cases_top = cases
    splits = sorted({c["split"] for c in cases_top})
    result["by_split"] = {s: summarize([c for c in cases_top if c["split"] == s], methods)
                          for s in splits}
    if keep_completions:
        result["views"], result["completions"] = kept_views, kept
    return result


def _object_task(task: dict) -> tuple:
    return _evaluate_object(**task)


def _evaluate_object(oi, name, mesh, views, seed, sensing, levels, methods, method_options,
                     done, split, keep, on_view=None, policies=None,
                     free_space: bool = False) -> tuple:
    """Every view, touch level and method of one object: ``(cases, views, completions)``.

    One task of :func:`evaluate_objects` (see there for the arguments); ``on_view`` is
    called with the object's cases after each view.
    """
    from ..completion import complete
    from ..completion.base import SWEEP_METHODS
    from ..simulation import ObjectScene

    policies = list(policies or [])
    scene = ObjectScene(name, mesh)
    cases, kept_views, kept = [], [], {}
    for full in simulate_views(name, mesh, views, seed=[seed, oi], sensing=sensing, scene=scene):
        first = {}        # method -> its depth-only completion (shared by the policies)
        for k in levels:
            view = full if k is None else with_moves(full, k)
            if keep and k == levels[-1]:
                kept_views.append(view)
            obs = view.observation
            for method in methods:
                key = (name, view.view, method, k) + (("random",) if policies else ())
                if key in done:
                    cases.append(done[key])
                    continue
                touches = None if method == "depth-cnn" else grid_touches(view)
                sweeps = obs.free_space() if free_space and method in SWEEP_METHODS else None
                c = complete(obs.depth, touches, method=method, sweeps=sweeps,
                             **method_options.get(method, {}))
                if k == 0:
                    first[method] = c
                row = {"mesh": name, "view": view.view, "method": method, "split": split}
                if k is not None:
                    row["moves"] = k
                if policies:
                    row["touch_policy"] = "random"
                    row["contacts"] = int(len(obs.tactile)) if method != "depth-cnn" else 0
                row.update(score_completion(c, view, seed=seed))
                cases.append(row)
                if keep and k == levels[-1]:
                    kept[key[:3]] = c
        for policy in policies:
            if policy == "random":
                continue
            cases.extend(_policy_cases(full, scene, policy, levels, methods, method_options,
                                       done, split, seed, sensing, first, free_space))
        if on_view is not None:
            on_view(cases)
    if "random" not in policies and policies:
        cases = [c for c in cases if c.get("touch_policy") != "random"]
    return cases, kept_views, kept


def _check_policies(policies, touch: str) -> list:
    """The touch policies of ``--touch-policy a,b``, checked (empty list if none)."""
    from ..sensing.active import check_policy

    if policies is None:
        return []
    if isinstance(policies, str):
        policies = [p.strip() for p in policies.split(",") if p.strip()]
    policies = list(dict.fromkeys(policies))
    if not policies:
        raise InputError("--touch-policy is empty; expected random, candidates, uncertainty "
                         "or oracle "
                         "(comma-separated for several)")
    for p in policies:
        check_policy(p)
    if touch != "hand":
        raise InputError("a touch policy chooses guarded moves of the hand: use it with "
                         "--protocol hand or live (or --touch hand)")
    return policies


def _policy_cases(full, scene, policy, levels, methods, method_options, done, split, seed,
                  sensing, first, free_space: bool = False) -> list:
    """The cases of one view explored move by move by a non-random policy (with
    ``free_space``, each completion also gets what the moves so far swept, as the random
    policy's cases do)."""
    from ..completion.active_touch import explore_view

    rows = []
    for method in methods:
        if method == "depth-cnn":
            continue   # a policy needs a method that takes touches ...
        if method not in first:
            from ..completion import complete
            first[method] = complete(full.observation.depth, None, method=method,
                                     **method_options.get(method, {}))
        if first[method].probabilities is None:
            continue   # ... and gives probabilities
        keys = {k: (full.name, full.view, method, k, policy) for k in levels}
        if all(key in done for key in keys.values()):
            rows.extend(done[key] for key in keys.values())
            continue
        steps = explore_view(full, scene, policy, max(levels), method=method,
                             method_options=method_options.get(method, {}), seed=seed,
                             contact_error=sensing.contact_error, first=first[method],
                             free_space=free_space)
        for k in levels:
            s = steps[k]
            row = {"mesh": full.name, "view": full.view, "method": method, "split": split,
                   "moves": k, "touch_policy": policy, "contacts": int(len(s.tactile)),
                   "choose_s": float(s.choose_s)}
            row.update(score_completion(s.completion, full, seed=seed))
            rows.append(row)
    return rows


def policy_tests(cases, policies, methods, curve) -> dict:
    """Each policy against ``random`` at every move count, paired per view (and
    ``uncertainty`` against ``candidates``, the random choice among the same candidates).

    Returns
    -------
    dict
        ``"POLICY_vs_BASE" -> method -> str(moves) -> {"n", "mean_diff_jaccard_80",
        "wins", "losses", "wilcoxon_p"}``: the mean of the paired differences of the mesh
        Jaccard@80 (policy minus base), how many views it is higher or lower, and the
        two-sided Wilcoxon signed-rank p-value (Wilcoxon 1945; None where every
        difference is 0 or fewer than 2 views pair up).
    """
    from scipy.stats import wilcoxon

    out = {}
    pairs = [(p, "random") for p in policies if p != "random" and "random" in policies]
    if "uncertainty" in policies and "candidates" in policies:
        pairs.append(("uncertainty", "candidates"))
    index = {(c["mesh"], c["view"], c["method"], c.get("moves"), c.get("touch_policy")): c
             for c in cases}
    for p, base in pairs:
        per_method = {}
        for m in methods:
            per_k = {}
            for k in curve:
                diffs = []
                for (mesh, view, method, moves, pol), c in index.items():
                    if pol != p or method != m or moves != k:
                        continue
                    r = index.get((mesh, view, method, moves, base))
                    if r is not None and np.isfinite(c["jaccard_80"]) and np.isfinite(r["jaccard_80"]):
                        diffs.append(c["jaccard_80"] - r["jaccard_80"])
                if not diffs:
                    continue
                d = np.asarray(diffs)
                pval = None
                if len(d) >= 2 and np.any(d != 0):
                    pval = float(wilcoxon(d).pvalue)
                per_k[str(k)] = {"n": int(len(d)), "mean_diff_jaccard_80": float(d.mean()),
                                 "wins": int((d > 0).sum()), "losses": int((d < 0).sum()),
                                 "wilcoxon_p": pval}
            if per_k:
                per_method[m] = per_k
        out[f"{p}_vs_{base}"] = per_method
    return out


def _mean(values):
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def summarize(cases, methods) -> dict:
    """Per-method means of the measures, and the median time."""
    out = {}
    for m in methods:
        rows = [c for c in cases if c["method"] == m]
        if not rows:
            continue
        entry = {"n": len(rows)}
        for k in METRICS:
            entry[k] = _mean(c[k] for c in rows)
        entry["hausdorff_max_mm"] = _mean(c.get("hausdorff_max_mm") for c in rows)
        entry["time_s_median"] = float(statistics.median(c["time_s"] for c in rows))
        out[m] = entry
    return out


def markdown_table(summary: dict, title: str = "") -> str:
    """The Tables I, II and V (time) of a summary, as Markdown."""
    lines = [f"### {title}", ""] if title else []
    lines += ["| method | n | Jaccard 40^3 | Jaccard 80^3 (Table I) | Hausdorff mm (Table II) | "
              "Chamfer mm | time s (Table V) |", "|---|---|---|---|---|---|---|"]
    for m, e in summary.items():
        lines.append(f"| {m} | {e['n']} | {e['jaccard_40']:.3f} | {e['jaccard_80']:.3f} | "
                     f"{e['hausdorff_mm']:.1f} | {e['chamfer_mm']:.1f} | {e['time_s_median']:.3f} |")
    return "\n".join(lines) + "\n"


def _json_ready(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("views", "completions")}


def write_json(path, result: dict) -> Path:
    """Write a results dict as JSON atomically (without the kept views and completions)."""
    return write_json_atomic(path, _json_ready(result))


def report_paths(out_json) -> dict:
    """Every file :func:`report` may write for ``out_json`` (for the output guard)."""
    out = Path(out_json)
    return {"--out": out, "its table": out.with_suffix(".md"),
            "its bar chart": out.with_name(out.stem + "_jaccard.png"),
            "its completions figure": out.with_name(out.stem + "_completions.png"),
            "its touch curve": out.with_name(out.stem + "_touch_curve.png"),
            "its touch-policy curve": out.with_name(out.stem + "_touch_policy.png"),
            "its resume file": out.with_name(f".{out.name}.partial")}


def report(result: dict, out_json, figures: bool = True, title: str = "") -> dict:
    """Write the JSON, the Markdown tables and the figures of an evaluation beside each other."""
    from .figures import completion_grid, jaccard_bars

    out_json = Path(out_json)
    write_json(out_json, result)
    from ..provenance import stamp

    md = markdown_table(result["methods"], title or "all views")
    if result.get("provenance"):
        md += "\n" + stamp(result["provenance"])
    for split, summary in result.get("by_split", {}).items():
        if len(result.get("by_split", {})) > 1:
            md += "\n" + markdown_table(summary, split)
    if result.get("touch_curve"):
        md += "\n" + touch_curve_table(result)
    if result.get("touch_policies"):
        md += "\n" + touch_policy_table(result)
    paths = {"json": out_json, "markdown": write_text_atomic(out_json.with_suffix(".md"), md)}
    if figures and result.get("touch_curve"):
        from .figures import touch_curve
        paths["curve"] = touch_curve(result, out_json.with_name(out_json.stem + "_touch_curve.png"))
    if figures and result.get("touch_policies"):
        from .figures import policy_curve
        paths["policies"] = policy_curve(result,
                                         out_json.with_name(out_json.stem + "_touch_policy.png"))
    if figures and result["cases"]:
        paths["bars"] = jaccard_bars(result, out_json.with_name(out_json.stem + "_jaccard.png"))
        if "views" in result:
            paths["grid"] = completion_grid(result, out_json.with_name(out_json.stem + "_completions.png"))
    return {"markdown": md, "paths": paths}


def parse_moves(text) -> Optional[list]:
    """The move counts of a ``--moves 0,1,2,4`` option (None if not given)."""
    if text is None:
        return None
    try:
        moves = [int(m) for m in str(text).split(",") if m.strip()]
    except ValueError:
        moves = []
    if not moves or min(moves) < 0:
        raise InputError(f"--moves must be one or more non-negative integers such as 0,1,2,4,6; "
                         f"got {text!r}")
    return moves


def touch_curve_table(result: dict) -> str:
    """Mesh Jaccard@80 against guarded moves, one column per method, as Markdown."""
    curve = result.get("touch_curve") or {}
    methods = result["config"]["methods"]
    lines = ["### Jaccard 80^3 against guarded moves", "",
             "| moves | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for k, summary in curve.items():
        cells = [f"{summary[m]['jaccard_80']:.3f}" if m in summary else "-" for m in methods]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def touch_policy_table(result: dict) -> str:
    """Mesh Jaccard@80 against guarded moves, one column per touch policy, per method, with
    the paired difference to ``random`` and its Wilcoxon p-value, as Markdown."""
    policies = result["config"]["touch_policies"]
    tests = result.get("touch_policy_tests", {})
    lines = []
    for m in result["config"]["methods"]:
        ran = [p for p in policies
               if any(m in s for s in result["touch_policies"][p].values())]
        if ran == ["random"] or not ran:
            continue
        others = [f"{p}_vs_random" for p in ran if p != "random" and f"{p}_vs_random" in tests]
        if "uncertainty_vs_candidates" in tests and {"uncertainty", "candidates"} <= set(ran):
            others.append("uncertainty_vs_candidates")
        head = ["moves"] + ran + [t.replace("_vs_", " - ") + " (p)" for t in others]
        lines += [f"### Jaccard 80^3 against guarded moves per touch policy ({m})", "",
                  "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for k in result["touch_policies"][ran[0]]:
            cells = []
            for p in ran:
                e = result["touch_policies"][p][k].get(m)
                cells.append(f"{e['jaccard_80']:.3f}" if e else "-")
            for name in others:
                t = tests[name].get(m, {}).get(k)
                if t is None:
                    cells.append("-")
                else:
                    pv = "-" if t["wilcoxon_p"] is None else f"{t['wilcoxon_p']:.3f}"
                    cells.append(f"{t['mean_diff_jaccard_80']:+.3f} ({pv})")
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def run_cli(args) -> int:
    """``visuotactile evaluate``."""
    from ..completion import parse_methods
    from ..completion.command import network_config, network_options
    from ..models.checkpoint import model_split_lookup
    from ..objects.folder import load_mesh_folder
    from ..resume import CaseLog, load_done

    methods = parse_methods(args.methods)
    if args.views < 1:
        raise InputError(f"--views must be at least 1; got {args.views}")
    check_outputs(report_paths(args.out), {"--meshes": args.meshes})
    engine, workers, address = (getattr(args, "engine", "local"), getattr(args, "workers", None),
                                getattr(args, "address", None))
    check_engine(engine, workers, address)
    protocol = getattr(args, "protocol", None)
    noise, touch = PROTOCOLS[protocol] if protocol else (args.noise, args.touch)
    moves = parse_moves(getattr(args, "moves", None))
    policies = _check_policies(getattr(args, "touch_policy", None), touch)
    if moves is not None and touch != "hand":
        raise InputError("--moves counts guarded moves of the hand: use it with --protocol "
                         "hand or live (or --touch hand)")
    # the contact error is checked with the other sensing values, before any view
    contact_error = float(getattr(args, "contact_error", 0.003))
    method_options = network_options(getattr(args, "model", None) or [],
                                     bool(getattr(args, "symmetric", False)), methods)
    objects = load_mesh_folder(args.meshes, skip_invalid=True)
    lookup = model_split_lookup()
    split = getattr(args, "split", "all") or "all"
    if split != "all":
        objects = [(n, m) for n, m in objects if _split_of(n, lookup) == split]
        if not objects:
            raise InputError(f"no mesh of {args.meshes} is in the shipped cnn's {split} split")
    html = getattr(args, "html", None)
    if html is not None:  # the pages are named after the meshes
        from .pages import page_paths
        check_outputs({**report_paths(args.out), **page_paths(html, [n for n, _ in objects])},
                      {"--meshes": args.meshes})
    # resume: cases of an interrupted run with the same configuration are reused
    config = {"views": args.views, "seed": args.seed, "methods": methods, "noise": noise,
              "touch": touch, "meshes": str(args.meshes)}
    if split != "all":
        config["split"] = split
    config.update(network_config(method_options))
    free_space = bool(getattr(args, "free_space", False))
    if free_space and touch != "hand":
        raise InputError("--free-space carves where the hand swept: use it with --protocol "
                         "hand or live (or --touch hand)")
    if touch == "hand":
        config.update(moves=moves, contact_error=contact_error)
        if free_space:
            config["free_space"] = True
    if policies:
        config["touch_policies"] = policies
    save = CaseLog(args.out, config)
    t0 = time.perf_counter()
    result = evaluate_objects(objects, views=args.views, seed=args.seed, methods=methods,
                              noise=noise, touch=touch, protocol=protocol,
                              moves=moves if moves is None or len(moves) > 1 else moves[0],
                              contact_error=contact_error,
                              split_lookup=lookup, keep_completions=True,
                              method_options=method_options,
                              done=load_done(args.out, config), on_case=save,
                              engine=engine, workers=workers, address=address,
                              touch_policies=policies or None, free_space=free_space)
    if not result["cases"]:
        save.finish()
        raise InputError(f"no view of the {len(objects)} meshes in {args.meshes} passed the "
                         "paper's filter (>= 100 depth voxels, >= 80 % inside the truth); "
                         "nothing was written")
    result["config"]["meshes"] = str(args.meshes)
    result["config"].update({k: v for k, v in config.items() if k in ("split", "models", "symmetric")})
    result["config"]["wall_s"] = time.perf_counter() - t0
    from ..provenance import provenance
    result["provenance"] = provenance(getattr(args, "command_line", None), methods,
                                      config.get("models"))
    r = report(result, args.out)
    if html is not None:
        from .pages import write_pages
        r["paths"].update({f"page {i}": p for i, p in enumerate(write_pages(result, html))})
    save.finish()
    print(r["markdown"])
    print("wrote " + ", ".join(str(p) for p in r["paths"].values()))
    return 0
