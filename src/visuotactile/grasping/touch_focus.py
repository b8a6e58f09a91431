"""Where a touch is worth most to a grasp: near the contacts of the grasps to be made.

Active touch (:mod:`visuotactile.sensing.active`) sends the next guarded move where the
completion is least sure.  A robot that touches in order to grasp cares about one part of
that uncertainty: the surface its fingers will close on.  A wrong surface there is what
makes a planned grasp miss or tip the object on the true one
(docs/results/grasping/failure_analysis.md), while a wrong surface elsewhere changes little
of the grasp.  This is the idea of grasp-driven exploration: Dragiev, Toussaint and
Gienger ("Uncertainty aware grasping and tactile exploration", ICRA 2013) alternate between
touching where a Gaussian-process shape is uncertain and grasping once it is sure enough.

:func:`grasp_focus` plans grasps on the current completion, as the robot will, and weights
every voxel of its grid by its nearness to the best grasps' contacts: a Gaussian of
:data:`FOCUS_RADIUS`, over a floor of :data:`FOCUS_FLOOR` that keeps the rest of the shape
worth something.  :func:`~visuotactile.sensing.active.score_moves` multiplies the entropy a
move tests by these weights (its ``focus``); ``visuotactile grasp evaluate --touch-policy
uncertainty --touch-focus grasps`` runs it.  Measured on the YCB holdout meshes it brings
the grasps' pose error after 3 moves down to that after 6 random ones, without more lifts
held (docs/results/completion/active_touch.md, "Grasping after chosen moves"): an option,
not the default.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["grasp_focus", "FOCUS_RADIUS", "FOCUS_FLOOR", "FOCUS_GRASPS", "FOCUS_DIRECTIONS"]

#: the Gaussian's standard deviation about each contact, metres: about a fingertip's
#: width and the completion's surface errors where it is unsure (a centimetre or two)
FOCUS_RADIUS = 0.02
#: the weight of a voxel far from every contact: the rest of the shape still counts a little
FOCUS_FLOOR = 0.1
#: the best-ranked grasps whose contacts are focused on (the benchmark executes 5)
FOCUS_GRASPS = 5
#: approach directions of the planning for the focus (fewer than the benchmark's 24: the
#: focus needs where the fingers land, not the single best grasp)
FOCUS_DIRECTIONS = 12


def grasp_focus(completion, table=None, n_grasps: int = FOCUS_GRASPS,
                radius: float = FOCUS_RADIUS, floor: float = FOCUS_FLOOR,
                n_directions: int = FOCUS_DIRECTIONS, ranking: str = "energy") -> np.ndarray:
    """Weights of a completion's voxels by their nearness to its best grasps' contacts.

    Parameters
    ----------
    completion : visuotactile.completion.Completion
        With a ``grid`` (a network method's, or any method that voxelised its input).
    table : (4,) float, optional
        The table plane in the completion's frame (``n . p + d = 0``, unit ``n`` up); the
        grasps are planned on it as the benchmark plans them.
    n_grasps : int
        Best-ranked grasps whose contacts count.
    radius : float
        Standard deviation of the Gaussian about each contact, metres.
    floor : float
        The least weight, in [0, 1].
    n_directions : int
        Approach directions of the planning (:func:`visuotactile.grasping.planner.plan_grasps`).
    ranking : str
        Its ranking (:mod:`visuotactile.grasping.ranking`); GraspIt!'s ``energy`` by
        default, which needs no simulated lift.

    Returns
    -------
    (D, D, D) float32
        In ``[floor, 1]``, the completion's grid shape; ``floor`` everywhere if no grasp
        touched the shape (nothing to focus on).

    Examples
    --------
    >>> import trimesh
    >>> from visuotactile.completion import complete
    >>> box = trimesh.creation.box([0.05, 0.05, 0.08]).apply_translation([0.0, 0.0, 0.7])
    >>> c = complete(box.sample(3000, seed=0), method="convex-hull")
    >>> w = grasp_focus(c, n_directions=4)
    >>> w.shape == tuple(c.grid.shape), float(w.min()) >= 0.1, float(w.max()) > 0.9
    (True, True, True)
    """
    from scipy.spatial import cKDTree

    from .planner import plan_grasps

    grid = getattr(completion, "grid", None)
    if grid is None or getattr(completion, "mesh", None) is None:
        raise InputError("the grasp focus needs a completion with a mesh and a grid")
    if not (np.isfinite(radius) and radius > 0):
        raise InputError(f"the focus radius must be a positive number of metres; got {radius}")
    if not 0.0 <= floor <= 1.0:
        raise InputError(f"the focus floor must lie in [0, 1]; got {floor}")
    if int(n_grasps) < 1:
        raise InputError(f"need at least one grasp to focus on; got {n_grasps}")
    weights = np.full(tuple(grid.shape), float(floor), dtype=np.float32)
    grasps = plan_grasps(completion, n_directions=int(n_directions), ranking=ranking,
                         table=table)[:int(n_grasps)]
    points = [g.contacts.points for g in grasps if len(g.contacts)]
    if not points:
        return weights
    contacts = np.vstack(points)
    centers = grid.centers().reshape(-1, 3)
    d, _ = cKDTree(contacts).query(centers, k=1)
    near = np.exp(-0.5 * (d / radius) ** 2).reshape(weights.shape)
    return np.maximum(weights, near.astype(np.float32))
