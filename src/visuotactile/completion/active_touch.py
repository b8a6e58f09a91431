"""The active-touch loop in simulation: complete, choose a move, touch, complete again.

One simulated view (:mod:`visuotactile.simulation`) is explored move by move:

1. the depth cloud (and the contacts so far) are completed (:func:`visuotactile.completion.complete`);
2. a policy chooses the next guarded move (:mod:`visuotactile.sensing.active`):
   ``random`` takes the view's own next random move (the paper's protocol, exactly the
   moves of ``evaluate --protocol live --moves K``), ``candidates`` a uniformly random
   candidate (the fair baseline of ``uncertainty``: the same candidate moves, no score),
   ``uncertainty`` the candidate expected to test the most entropy of the completion,
   approaching and closing its fingers (:func:`visuotactile.sensing.active.score_moves`),
   ``oracle`` the
   candidate (of a seeded subsample, plus the random move) whose contacts raise the true
   40^3 Jaccard most (greedy; an upper bound for reports, never a default);
3. the move is executed on the true mesh (:func:`visuotactile.sensing.guarded_touch.execute_move`)
   and its contacts, displaced by the protocol's contact-localisation error, are added,
   with the volume the hand swept (:class:`visuotactile.sensing.free_space.HandSweep`),
   which ``free_space=True`` gives the completion too, as a robot that knows its own
   moves would (``complete(..., sweeps=)``).

``visuotactile explore`` runs it on one object and writes every step
(:mod:`visuotactile.experiments.explore`); ``visuotactile evaluate --touch-policy`` runs it
over a folder of meshes (:mod:`visuotactile.experiments.evaluate`) and ``visuotactile grasp
evaluate --touch-policy`` grasps what it completed (:mod:`visuotactile.grasping.evaluate`),
which is why it sits with the completions, below the grasping layer.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ..errors import InputError
from ..sensing.active import (N_CANDIDATES, candidate_moves, check_policy, choose_move)
from ..plane import plane_in_frame
from ..simulation import points_in_grid
from ..sensing.guarded_touch import GuardedMove, execute_move, table_obstacles

__all__ = ["TouchStep", "explore_view", "ORACLE_CANDIDATES", "check_moves"]

#: candidates the oracle re-completes per move (each costs a move on the truth and a completion)
ORACLE_CANDIDATES = 8
_POLICY_CODE = {"random": 0, "uncertainty": 1, "oracle": 2, "candidates": 3}


@dataclass
class TouchStep:
    """One step of the loop: the completion after ``moves`` guarded moves.

    Attributes
    ----------
    moves : int
        Moves made so far (0: depth only).
    completion : Completion
    tactile : (N, 3) float
        Every contact so far, camera frame.
    move : GuardedMove or None
        The move that led here, camera frame (None at step 0 and for the ``random``
        policy, whose moves come with the simulated view).
    contacts : (n, 3) float
        The contacts that move added.
    score : float or None
        The policy's score of the move (bits for ``uncertainty``, the true 40^3 Jaccard
        for ``oracle``).
    palm_pose : (4, 4) float or None
        Where the palm stopped, camera frame.
    config : HandConfig or None
        The closed fingers.
    choose_s : float
        Seconds spent choosing the move (candidates and scores; the oracle's re-completions).
    sweeps : tuple of HandSweep
        What every move so far swept, camera frame, in order (a move that never started
        clear of the object swept nothing and is left out).
    """

    moves: int
    completion: object
    tactile: np.ndarray
    move: Optional[GuardedMove] = None
    contacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    score: Optional[float] = None
    palm_pose: Optional[np.ndarray] = None
    config: object = None
    choose_s: float = 0.0
    sweeps: tuple = ()


def check_moves(k) -> int:
    """``k`` as a number of moves, or :class:`InputError` if it is not an integer >= 0."""
    try:
        k_int = int(k)
    except (TypeError, ValueError):
        k_int = -1
    if k_int < 0 or k_int != k:
        raise InputError(f"the number of guarded moves must be an integer >= 0; got {k!r}")
    return k_int


def _complete(view, tactile, method, options, sweeps=None):
    from ..completion import complete

    touches = points_in_grid(view.grid, tactile)
    return complete(view.observation.depth, touches if len(touches) else None, method=method,
                    sweeps=list(sweeps) if sweeps else None, **options)


def _obstacles(view, scene):
    """What the hand stops on in the object's frame: the object, and its table if it has one."""
    if view.table is None:
        return None
    T = np.asarray(view.observation.object_to_camera, dtype=np.float64)
    return table_obstacles(scene.collider, plane_in_frame(view.table, T))


def _execute(view, scene, move: GuardedMove, rng, contact_error: float, joint_step=None,
             obstacles=None):
    """Execute a camera-frame move on the true object: contacts, palm pose, closed
    joints and what it swept (None if it never started), all in the camera frame."""
    T = np.asarray(view.observation.object_to_camera, dtype=np.float64)
    inv = np.linalg.inv(T)
    kwargs = {} if joint_step is None else {"joint_step": joint_step}
    res = execute_move(scene.collider, move.transformed(inv), obstacles=obstacles, **kwargs)
    pts = res.points @ T[:3, :3].T + T[:3, 3]
    if contact_error > 0 and len(pts):
        pts = pts + rng.normal(0.0, contact_error, size=pts.shape)
    palm = None if res.palm_pose is None else T @ res.palm_pose
    sweep = res.sweep(move.spread)
    return pts, palm, res.config, None if sweep is None else sweep.transformed(T)


def _jaccard40(completion, view) -> float:
    from ..metrics import jaccard

    occ = completion.occupancy
    if occ is None:
        from ..voxelize import solid_occupancy
        occ = solid_occupancy(completion.mesh, view.grid)
    return float(jaccard(occ, view.truth))


def explore_view(view, scene, policy: str, n_moves: int, method: str = "cnn",
                 method_options: Optional[dict] = None, n_candidates: int = N_CANDIDATES,
                 seed=0, contact_error: float = 0.003,
                 oracle_candidates: int = ORACLE_CANDIDATES, first=None,
                 score_options: Optional[dict] = None, free_space: bool = False,
                 focus: Optional[Callable] = None) -> list:
    """Explore one simulated view with ``n_moves`` guarded moves chosen by a policy.

    Parameters
    ----------
    view : SimulatedView
        With the contacts of at least ``n_moves`` random moves if ``policy`` is
        ``"random"`` (or ``"oracle"``, which weighs the random move too), e.g. of
        :func:`visuotactile.simulation.simulate_views` with ``n_moves`` hand moves.
    scene : ObjectScene
        The view's object (its collider executes the moves).
    policy : {"random", "candidates", "uncertainty", "oracle"}
    n_moves : int
    method : str
        A completion method with occupancy probabilities (``cnn``) for ``uncertainty``.
    method_options : dict, optional
        Keyword options of :func:`visuotactile.completion.complete`.
    n_candidates : int
        Candidate moves drawn per touch (``candidates``, ``uncertainty``; the oracle
        subsamples them).
    seed : int
        Seeds the candidates (the same for every policy at a given move and view, so the
        policies' first moves are chosen from the same set) and the policy's own draws
        and contact-localisation error.
    contact_error : float
        Standard deviation per axis of the hand's contact-localisation error, metres.
    oracle_candidates : int
        Candidates the oracle re-completes per move.
    first : Completion, optional
        The depth-only completion, if already made.
    score_options : dict, optional
        Keywords of :func:`visuotactile.sensing.active.score_moves` for ``uncertainty``
        (``score_kind``, ``lookahead``, ``fingers``).
    free_space : bool
        Give every completion after the first the volumes the moves so far swept
        (``complete(..., sweeps=)``; a move that missed carves too).  Only for the methods
        that take them (:data:`visuotactile.completion.base.SWEEP_METHODS`).
    focus : callable, optional
        ``uncertainty``: called with the completion before each move, it returns the
        weights of its voxels' worth (:func:`visuotactile.sensing.active.score_moves`'s
        ``focus``), e.g. near the contacts of the grasps planned on it
        (:func:`visuotactile.grasping.touch_focus.grasp_focus`).

    Returns
    -------
    list of TouchStep
        ``n_moves + 1`` steps, the first the depth-only completion.
    """
    check_policy(policy)
    n_moves = check_moves(n_moves)
    if int(n_candidates) < 1:
        raise InputError(f"need at least one candidate move; got {n_candidates}")
    options = dict(method_options or {})
    from .base import SWEEP_METHODS

    carve = bool(free_space) and method in SWEEP_METHODS
    rng = np.random.default_rng([int(seed), int(view.view), _POLICY_CODE[policy], 0xAC7])
    completion = first if first is not None else _complete(view, np.zeros((0, 3)), method, options)
    tactile = np.zeros((0, 3))
    swept = ()
    steps = [TouchStep(0, completion, tactile)]
    obs = view.observation
    # on a table, candidates stay above it and the hand stops on it, as the view's own
    # random moves did (visuotactile.sensing.guarded_touch)
    table = view.table
    stops = _obstacles(view, scene) if policy != "random" and n_moves else None
    for k in range(n_moves):
        t0 = time.perf_counter()
        move, score, palm, config, sweep = None, None, None, None, None
        random_pts = obs.tactile[view.touch_moves == k]
        random_sweep = obs.sweeps[k] if k < len(obs.sweeps) else None
        cand_seed = np.random.default_rng([int(seed), int(view.view), 0xAC7, k])
        if policy == "random":
            new, sweep = random_pts, random_sweep
        elif policy in ("uncertainty", "candidates"):
            if policy == "uncertainty" and completion.probabilities is None:
                raise InputError(f"the uncertainty policy needs a method with occupancy "
                                 f"probabilities (cnn); {completion.method} has none")
            moves = candidate_moves(completion, n_candidates, seed=cand_seed, table=table)
            weights = focus(completion) if focus is not None and policy == "uncertainty" else None
            i, scores = choose_move(policy, moves, completion, seed=rng, touched=tactile,
                                    **{"table": table, "focus": weights, **(score_options or {})})
            move = moves[i]
            score = None if scores is None else float(scores.score[i])
            chosen_s = time.perf_counter() - t0
            new, palm, config, sweep = _execute(view, scene, move, rng, contact_error,
                                                obstacles=stops)
        else:
            moves = candidate_moves(completion, n_candidates, seed=cand_seed, table=table)
            pick = rng.choice(len(moves), size=min(int(oracle_candidates), len(moves)),
                              replace=False)
            options_k = [(moves[i],) + _execute(view, scene, moves[i], rng, contact_error,
                                                obstacles=stops)
                         for i in pick]
            # the random policy's own next move is a candidate too: the oracle is never
            # worse than random at the first move
            options_k.append((None, random_pts, None, None, random_sweep))
            best = None
            for cand, pts, p_pose, cfg, sw in options_k:
                adds = carve and sw is not None          # a miss carves too
                if len(pts) or adds:
                    c = _complete(view, np.vstack([tactile, pts]), method, options,
                                  swept + (sw,) if adds else swept if carve else None)
                else:
                    c = completion
                j = _jaccard40(c, view)
                if best is None or j > best[0]:
                    best = (j, cand, pts, p_pose, cfg, sw, c)
            score, move, new, palm, config, sweep, chosen = best
            chosen_s = time.perf_counter() - t0
        if policy == "random":
            chosen_s = 0.0
        tactile = np.vstack([tactile, new])
        carved = carve and sweep is not None
        if sweep is not None:
            swept = swept + (sweep,)
        if policy == "oracle":
            completion = chosen
        elif len(new) or carved:
            # a move that missed still tells a completion that takes sweeps where the
            # object is not
            completion = _complete(view, tactile, method, options, swept if carve else None)
        steps.append(TouchStep(k + 1, completion, tactile, move, np.asarray(new).reshape(-1, 3),
                               score, palm, config, chosen_s, swept))
    return steps
