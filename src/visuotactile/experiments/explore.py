"""``visuotactile explore``: active touch on one object, every step written.

One live-protocol view of the mesh (:func:`visuotactile.simulation.simulate_views`) is
explored with ``--moves`` guarded moves chosen by ``--policy``
(:func:`visuotactile.completion.active_touch.explore_view`).  The folder gets the
completion after each move (``completion_KK.ply``), the hand where each move stopped
(``hand_KK.ply``, its collision primitives), ``explore.json`` (per step: the move as a
robot would execute it, its contacts, the policy's score, the paper's measures against the
truth), ``explore.png`` (Jaccard against moves, the contacts of each move) and
``explore.html`` (the 3D page of :mod:`visuotactile.viewer`).  Everything is in the camera's
optical frame, metres.

``--setup tabletop`` stands the object on a table in a stable pose and looks down at it as
the table-top grasp benchmark does (:func:`visuotactile.grasping.evaluate.tabletop_views`):
the moves then stay above the table and stop on it, and the network's surface is bounded by
it; the record gives the table's plane and the page shows it.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..sensing.active import N_CANDIDATES, check_policy
from ..completion.active_touch import check_moves, explore_view

__all__ = ["explore_paths", "run_cli"]


def _hand_mesh(palm_pose, config):
    """The hand's collision primitives at a pose, as one mesh (for the pages)."""
    import trimesh

    from ..hand.kinematics import BarrettHand

    hand = BarrettHand()
    poses = hand.link_poses(config, palm_pose)
    parts = []
    for shape, pose in zip(hand.link_shapes(), poses):
        if shape.kind == "box":
            parts.append(trimesh.creation.box(extents=shape.size, transform=pose))
        else:
            radius, length = shape.size
            parts.append(trimesh.creation.capsule(height=length, radius=radius, count=[8, 8])
                         .apply_transform(pose))
    return trimesh.util.concatenate(parts)


def explore_paths(out) -> dict:
    """The files of ``explore --out DIR`` that are not per step (for the output guard)."""
    out = Path(out)
    return {"its record": out / "explore.json", "its figure": out / "explore.png",
            "its page": out / "explore.html"}


def _figure(steps, rows, truth_mesh, path):
    from .figures import _pyplot, save_figure, scatter3d, _cube_limits

    plt = _pyplot()
    fig = plt.figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 2, 1)
    ks = [r["moves"] for r in rows]
    ax.plot(ks, [r["jaccard_80"] for r in rows], marker="o", label="Jaccard 80^3")
    ax.plot(ks, [r["jaccard_40"] for r in rows], marker="s", label="Jaccard 40^3")
    ax.set_xlabel("guarded moves")
    ax.set_ylabel("Jaccard")
    ax.set_xticks(ks)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    truth_pts = truth_mesh.sample(1500, seed=0) if hasattr(truth_mesh, "sample") else np.zeros((0, 3))
    lim = _cube_limits([truth_pts, steps[-1].tactile])
    scatter3d(ax3, truth_pts, "0.75", size=0.5, label="truth", limits=lim)
    cmap = plt.get_cmap("viridis")
    for s in steps[1:]:
        if len(s.contacts):
            scatter3d(ax3, s.contacts, [cmap(s.moves / max(1, len(steps) - 1))], size=12,
                      label=f"move {s.moves}", limits=lim)
    ax3.legend(fontsize=6, loc="upper left")
    ax3.set_title("contacts of each move")
    return save_figure(fig, path)


def run_cli(args) -> int:
    """``visuotactile explore``."""
    from ..io import check_outputs, read_mesh, write_json_atomic, write_mesh
    from ..simulation import ObjectScene, protocol_sensing, simulate_views
    from ..viewer import COLORS, Panel, cloud_layer, mesh_layer, write_html
    from .evaluate import score_completion

    policy = check_policy(args.policy)
    k = check_moves(args.moves)
    if args.candidates is None:
        args.candidates = N_CANDIDATES
    if args.candidates < 1:
        raise InputError(f"--candidates must be at least 1; got {args.candidates}")
    if args.method not in ("cnn",) and policy == "uncertainty" and not args.model:
        raise InputError(f"--method {args.method} gives no use of touch to explore with; "
                         "use cnn")
    mesh_path = Path(args.mesh)
    out = Path(args.out)
    step_files = {f"completion after {i} moves": out / f"completion_{i:02d}.ply"
                  for i in range(k + 1)}
    step_files.update({f"hand of move {i}": out / f"hand_{i:02d}.ply" for i in range(1, k + 1)})
    check_outputs({**explore_paths(out), **step_files}, {"--mesh": mesh_path})
    mesh = read_mesh(mesh_path)
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.bounding_box.centroid)
    name = mesh_path.stem
    sensing = protocol_sensing(args.protocol, moves=k, contact_error=args.contact_error)
    if sensing.touch_model != "hand":
        raise InputError(f"explore makes guarded moves of the hand: use --protocol hand or live; "
                         f"got {args.protocol}")
    scene = ObjectScene(name, mesh)
    setup = getattr(args, "setup", "floating")
    if setup == "tabletop":
        from ..grasping.evaluate import tabletop_views
        views = [v for v, _ in tabletop_views(name, mesh, 1, seed=[args.seed, 0],
                                              sensing=sensing, scene=scene)]
    else:
        views = simulate_views(name, mesh, 1, seed=[args.seed, 0], sensing=sensing, scene=scene)
    if not views:
        raise InputError(f"no view of {mesh_path} passed the paper's filter (>= 100 depth voxels, "
                         ">= 80 % inside the truth); is it in metres?")
    view = views[0]
    from ..completion.command import table_options

    # the network's surface knows the table, as on a robot that knows its table
    options = {"model": args.model} if args.model else {}
    options.update(table_options(args.method, view.table))
    t0 = time.perf_counter()
    steps = explore_view(view, scene, policy, k, method=args.method, method_options=options,
                         n_candidates=args.candidates,
                         seed=args.seed, contact_error=args.contact_error,
                         free_space=bool(getattr(args, "free_space", False)))
    rows = []
    out.mkdir(parents=True, exist_ok=True)
    panels = [Panel("depth", (cloud_layer("depth cloud", view.observation.depth, COLORS["depth"]),))]
    for s in steps:
        score = score_completion(s.completion, view, seed=args.seed)
        row = {"moves": s.moves, "contacts": int(len(s.tactile)),
               "new_contacts": int(len(s.contacts)),
               "jaccard_40": score["jaccard_40"], "jaccard_80": score["jaccard_80"],
               "hausdorff_mm": score["hausdorff_mm"], "chamfer_mm": score["chamfer_mm"],
               "policy_score": s.score, "choose_s": s.choose_s,
               "move": None if s.move is None else s.move.to_dict(),
               "mesh": str(step_files[f"completion after {s.moves} moves"])}
        hand = None
        if s.palm_pose is not None:
            row["final_palm_pose"] = s.palm_pose.tolist()
            row["final_joints"] = s.config.to_array().tolist()
            hand = _hand_mesh(s.palm_pose, s.config)
            row["hand_mesh"] = str(step_files[f"hand of move {s.moves}"])
            write_mesh(row["hand_mesh"], hand)
        rows.append(row)
        write_mesh(row["mesh"], s.completion.mesh)
        layers = [mesh_layer("completion", s.completion.mesh, COLORS["completion"])]
        if len(s.tactile):
            layers.append(cloud_layer("touches", s.tactile, COLORS["touch"], 5.0))
        if hand is not None:
            layers.append(mesh_layer("hand", hand, "#888888"))
        panels.append(Panel(f"{s.moves} moves", tuple(layers), score=row["jaccard_80"],
                            score_name="Jaccard@80"))
    truth_layers = [mesh_layer("truth", view.truth_mesh, COLORS["truth"])]
    if view.table is not None:
        from ..plane import table_slab
        truth_layers.append(mesh_layer("table", table_slab(view.table, view.truth_mesh.centroid,
                                                           size=0.3), "#c8b89a"))
    panels.append(Panel("truth", tuple(truth_layers)))
    paths = explore_paths(out)
    record = {"config": {"mesh": str(mesh_path), "policy": policy, "moves": k,
                         "method": args.method, "model": args.model, "protocol": args.protocol,
                         "candidates": args.candidates, "contact_error": args.contact_error,
                         "free_space": bool(getattr(args, "free_space", False)),
                         "seed": args.seed, "view": view.view, "setup": setup,
                         "table": None if view.table is None else view.table.tolist(),
                         "wall_s": time.perf_counter() - t0},
              "frame": "camera optical frame (+z away from the camera), metres",
              "steps": rows}
    write_json_atomic(paths["its record"], record)
    _figure(steps, rows, view.truth_mesh, paths["its figure"])
    write_html(paths["its page"], panels, f"{name}, view {view.view}: {policy} touches")
    for r in rows:
        print(f"moves {r['moves']}: {r['contacts']} contacts, Jaccard 80^3 {r['jaccard_80']:.3f}")
    hands = sum("hand_mesh" in r for r in rows)
    print("wrote " + ", ".join(str(p) for p in paths.values())
          + f" and {len(rows)} completions and {hands} hand meshes in {out}")
    return 0
