"""The free space a guarded move proves: the volume the hand swept before it touched.

A guarded move (:mod:`.guarded_touch`) reports where the hand touched, but it also proves
that nothing was where the hand went on the way: the palm and the open fingers moved from
the start to where the approach stopped, then every finger closed until it touched.  A
robot knows this from its own joint and arm trajectory, with no extra sensing.  Tactile
exploration for shape estimation uses such free space beside the contacts (Bierbaum, Rambow,
Asfour and Dillmann 2008, "A potential field approach to dexterous tactile exploration of
unknown objects"; Dragiev, Toussaint and Gienger 2011, "Gaussian process implicit surfaces
for shape estimation and grasping", which adds points known to be outside); the completion
networks take only the contacts, so :func:`visuotactile.completion.surface.carved_surface`
bounds their occupancy by this volume, as it bounds it by the space the camera saw through.

:class:`HandSweep` records one move; :func:`free_space_distance` gives the signed distance
from points to the union of the swept volumes.  The volume is built from the hand's
collision primitives (:meth:`visuotactile.hand.kinematics.BarrettHand.link_shapes`): the
approach translates them along the palm's axis, which turns the palm and knuckle boxes into
longer boxes and each finger capsule into a parallelogram grown by the capsule's radius
(both exact); the closing is the finger capsules at joint values interpolated from open to
closed (a slight under-estimate of the swept volume, never an over-estimate), by default
the closed hand alone.  Written by hand: no library gives the swept volume of a moving set
of primitives, and the distance to a parallelogram is a few lines of algebra.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..hand.collision import segment_distances
from ..hand.kinematics import DISTAL_LINKS, PROXIMAL_LINKS, BarrettHand, HandConfig

__all__ = ["HandSweep", "free_space_distance", "sweep_primitives", "read_sweeps"]

#: fingertip travel between two closing samples, as a fraction of the finger's radius:
#: consecutive capsules overlap, and their union covers a band at least 1.7 radii wide
_CLOSE_STEP = 1.0
#: (point, capsule) pairs measured at once
_PAIR_BLOCK = 1 << 18


@dataclass(frozen=True, eq=False)
class HandSweep:
    """What one guarded move of the hand swept.

    Attributes
    ----------
    start : (4, 4) float
        Palm-to-frame pose where the open hand started (after any back-off).
    stop : (4, 4) float
        Palm pose where the approach stopped: on a touch, or at the end of its travel.
    spread : float
        Finger spread during the move, radians.
    closed : (7,) float or None
        The joint values the fingers closed to (:meth:`HandConfig.to_array`), or None if the
        fingers did not close (the approach touched nothing).

    Examples
    --------
    >>> import numpy as np
    >>> start = np.eye(4); stop = np.eye(4); stop[2, 3] = 0.05   # 5 cm along the palm's axis
    >>> sweep = HandSweep(start, stop, spread=0.0)
    >>> d = free_space_distance([sweep], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]])
    >>> bool(d[0] < 0), bool(d[1] > 0.3)       # the palm passed the first point only
    (True, True)
    """

    start: np.ndarray
    stop: np.ndarray
    spread: float
    closed: np.ndarray | None = None

    def __post_init__(self):
        for name in ("start", "stop"):
            T = np.array(getattr(self, name), dtype=np.float64)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise InputError(f"a hand sweep's {name} must be a finite 4x4 pose; got "
                                 f"shape {T.shape}")
            object.__setattr__(self, name, T)
        object.__setattr__(self, "spread", float(self.spread))
        if self.closed is not None:
            object.__setattr__(self, "closed", HandConfig.from_array(self.closed).to_array())

    def transformed(self, T) -> "HandSweep":
        """The same sweep in another frame (``T`` maps this frame to it)."""
        T = np.asarray(T, dtype=np.float64)
        return HandSweep(T @ self.start, T @ self.stop, self.spread, self.closed)

    def to_dict(self) -> dict:
        """JSON-ready: the two poses as nested lists, the spread and the closed joints."""
        return {"start_pose": self.start.tolist(), "stop_pose": self.stop.tolist(),
                "spread_rad": self.spread,
                "closed_joints": None if self.closed is None else self.closed.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "HandSweep":
        """Inverse of :meth:`to_dict`; a clear error for anything else."""
        if not isinstance(d, dict) or not {"start_pose", "stop_pose"} <= set(d):
            raise InputError("a hand sweep needs 'start_pose' and 'stop_pose' (4x4 palm poses), "
                             "and may give 'spread_rad' and 'closed_joints' (7 values); got "
                             f"{sorted(d) if isinstance(d, dict) else type(d).__name__}")
        return cls(d["start_pose"], d["stop_pose"], d.get("spread_rad", 0.0),
                   d.get("closed_joints"))


def read_sweeps(path) -> list:
    """The hand sweeps of a JSON file: a list of :meth:`HandSweep.to_dict` objects (or an
    object holding it under ``"sweeps"``), e.g. what a robot logged of its guarded moves.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of HandSweep

    Raises
    ------
    InputError
        A missing or unreadable file, or entries that are not sweeps (which one, and why).
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"no sweeps file {p}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{p}: not a JSON file of hand sweeps ({e})") from None
    if isinstance(data, dict) and "sweeps" in data:
        data = data["sweeps"]
    if not isinstance(data, list):
        raise InputError(f"{p}: expected a list of hand sweeps (or {{\"sweeps\": [...]}}); got "
                         f"{type(data).__name__}")
    out = []
    for i, d in enumerate(data):
        try:
            out.append(HandSweep.from_dict(d))
        except InputError as e:
            raise InputError(f"{p}: sweep {i}: {e}") from None
    return out


def sweep_primitives(sweeps, hand: BarrettHand | None = None,
                     closing_steps: int | None = 1) -> dict:
    """The primitives whose union is the volume the sweeps passed through.

    Parameters
    ----------
    sweeps : sequence of HandSweep
    hand : BarrettHand, optional
    closing_steps : int or None
        Finger poses that stand for the closing, evenly spaced from open to closed and
        ending closed; None: enough that consecutive capsules overlap (module docstring).
        The default, 1, is the closed hand alone: on the live views of the design set's
        training meshes the poses in between carved no more of the ``cnn``'s surfaces
        (mesh Jaccard the same to 0.0001) at 2.4 times the time
        (docs/results/completion/live_grade.md).

    Returns
    -------
    dict
        ``"boxes"``: ``(centre (n, 3), rotation (n, 3, 3), half extents (n, 3))``;
        ``"quads"``: parallelograms grown by a radius, ``(corner (n, 3), edge u (n, 3),
        edge v (n, 3), radius (n,))``; ``"capsules"``: ``(end a (n, 3), end b (n, 3),
        radius (n,))``.
    """
    hand = hand if hand is not None else BarrettHand()
    shapes = hand.link_shapes()
    boxes, quads, capsules = [], [], []
    for s in sweeps:
        if not isinstance(s, HandSweep):
            raise InputError(f"expected HandSweep objects; got {type(s).__name__}")
        open_hand = HandConfig(spread=s.spread)
        travel = s.stop[:3, 3] - s.start[:3, 3]
        for shape, T in zip(shapes, hand.link_poses(open_hand, s.start)):
            R = T[:3, :3]
            if shape.kind == "box":
                half = np.asarray(shape.size, dtype=np.float64) / 2.0
                w = R.T @ travel
                if np.linalg.norm(w[:2]) <= 1e-9 + 1e-6 * np.linalg.norm(travel):
                    # the approach runs along the box's own z axis: one longer box
                    boxes.append((T[:3, 3] + travel / 2.0, R, half + [0.0, 0.0, abs(w[2]) / 2.0]))
                else:  # not a hand of ours, but stay right: the box at both ends only
                    boxes.append((T[:3, 3], R, half))
                    boxes.append((T[:3, 3] + travel, R, half))
            else:
                r, length = shape.size
                a = T[:3, 3] - R[:, 2] * length / 2.0
                quads.append((a, R[:, 2] * length, travel, r))
        if s.closed is None:
            continue
        q0, q1 = open_hand.to_array(), s.closed
        reach = hand.proximal_link + hand.distal_link
        radius = min(hand.proximal_radius, hand.distal_radius)
        n = (max(int(np.ceil(np.abs(q1 - q0).max() * reach / (_CLOSE_STEP * radius))), 1)
             if closing_steps is None else int(closing_steps))
        if n < 1:
            raise InputError(f"closing_steps must be a positive integer or None; "
                             f"got {closing_steps}")
        for t in np.linspace(0.0, 1.0, n + 1)[1:]:
            poses = hand.link_poses(HandConfig.from_array(q0 + t * (q1 - q0)), s.stop)
            for link in PROXIMAL_LINKS + DISTAL_LINKS:
                r, length = shapes[link].size
                T = poses[link]
                capsules.append((T[:3, 3] - T[:3, 2] * length / 2.0,
                                 T[:3, 3] + T[:3, 2] * length / 2.0, r))

    return {"boxes": _stack(boxes, [(3,), (3, 3), (3,)]),
            "quads": _stack(quads, [(3,), (3,), (3,), ()]),
            "capsules": _stack(capsules, [(3,), (3,), ()])}


def _stack(rows, shapes) -> tuple:
    # rows of tuples -> one array per field, empty arrays of the right shape for no rows
    return tuple(np.array([row[i] for row in rows], dtype=np.float64) if rows
                 else np.zeros((0,) + s) for i, s in enumerate(shapes))


def _box_distance(p, centre, R, half):
    q = np.abs((p - centre) @ R) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _quad_distance(p, a, u, v):
    """Distance from points to the parallelogram ``a + s u + t v``, ``0 <= s, t <= 1``."""
    n = np.cross(u, v)
    area = np.linalg.norm(n)
    d = p - a
    edges = [(a, a + u), (a + v, a + u + v), (a, a + v), (a + u, a + u + v)]
    ends = [(np.broadcast_to(e0, p.shape), np.broadcast_to(e1, p.shape)) for e0, e1 in edges]
    edge = np.min([segment_distances(p, p, e0, e1) for e0, e1 in ends], axis=0)
    if area <= 1e-12 * max(np.dot(u, u) + np.dot(v, v), 1e-30):
        return edge    # u and v parallel: the parallelogram is a segment its edges cover
    uu, uv, vv = np.dot(u, u), np.dot(u, v), np.dot(v, v)
    du, dv = d @ u, d @ v
    det = uu * vv - uv * uv
    s = (vv * du - uv * dv) / det
    t = (uu * dv - uv * du) / det
    inside = (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    return np.where(inside, np.abs(d @ (n / area)), edge)


def free_space_distance(sweeps, points, hand: BarrettHand | None = None, margin: float = 0.0,
                        within: float = np.inf, closing_steps: int | None = 1) -> np.ndarray:
    """Signed distance from points to the volume the hand swept (negative inside).

    Parameters
    ----------
    sweeps : sequence of HandSweep
        In the frame of ``points``.
    points : (M, 3) float
    hand : BarrettHand, optional
    margin : float
        Metres by which the swept volume is shrunk first (the distance grows by it): how far
        the hand's pose may be off in the frame of the points (calibration), so that only
        space the hand surely swept counts as free.
    within : float
        Only distances below this need be exact; points farther from every primitive may get
        ``inf`` (which saves the work for them).
    closing_steps : int or None
        As for :func:`sweep_primitives`.

    Returns
    -------
    (M,) float
        ``inf`` where no sweep comes near (or no sweeps were given).
    """
    p_all = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out_all = np.full(len(p_all), np.inf)
    if margin < 0 or not np.isfinite(margin):
        raise InputError(f"the free-space margin must be a distance >= 0; got {margin}")
    prims = sweep_primitives(list(sweeps), hand, closing_steps)
    centre, R, half = prims["boxes"]
    qa, qu, qv, qr = prims["quads"]
    ca, cb, cr = prims["capsules"]
    spheres = (  # (centre, radius) of a ball around each primitive
        (centre, np.linalg.norm(half, axis=1)),
        (qa + (qu + qv) / 2.0,
         np.maximum(np.linalg.norm(qu + qv, axis=1), np.linalg.norm(qu - qv, axis=1)) / 2.0 + qr),
        ((ca + cb) / 2.0, np.linalg.norm(cb - ca, axis=1) / 2.0 + cr))
    if not len(p_all) or all(len(c) == 0 for c, _ in spheres):
        return out_all
    # only the points near some primitive are worth a look: their box first (cheap), then
    # a k-d tree for each primitive's ball
    keep = np.arange(len(p_all))
    if np.isfinite(within):
        lo = np.min([(c - r[:, None]).min(axis=0) for c, r in spheres if len(c)], axis=0) - within
        hi = np.max([(c + r[:, None]).max(axis=0) for c, r in spheres if len(c)], axis=0) + within
        keep = np.nonzero(np.all((p_all >= lo) & (p_all <= hi), axis=1))[0]
        if not len(keep):
            return out_all
    p = p_all[keep]
    tree = cKDTree(p)

    def pairs(c, r):
        # (point, primitive) pairs within reach, as two index arrays
        if not len(c):
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        lists = tree.query_ball_point(c, r + within) if np.isfinite(within) else [range(len(p))] * len(c)
        which = np.repeat(np.arange(len(c)), [len(i) for i in lists])
        return np.concatenate([np.asarray(i, dtype=np.int64) for i in lists]), which

    found_idx, found_d = [], []
    idx, which = pairs(*spheres[0])
    for k in np.unique(which):
        sel = idx[which == k]
        found_idx.append(sel)
        found_d.append(_box_distance(p[sel], centre[k], R[k], half[k]))
    idx, which = pairs(*spheres[1])
    for k in np.unique(which):
        sel = idx[which == k]
        found_idx.append(sel)
        found_d.append(_quad_distance(p[sel], qa[k], qu[k], qv[k]) - qr[k])
    idx, which = pairs(*spheres[2])
    # the closing's many small capsules in blocks, so that the pairs stay few in memory
    for j in range(0, len(idx), _PAIR_BLOCK):
        i, w = idx[j:j + _PAIR_BLOCK], which[j:j + _PAIR_BLOCK]
        q = p[i]
        found_idx.append(i)
        found_d.append(segment_distances(q, q, ca[w], cb[w]) - cr[w])
    if found_idx:
        i, d = np.concatenate(found_idx), np.concatenate(found_d)
        # the least distance per point: sort by point, reduce each run (much faster than
        # np.minimum.at)
        order = np.argsort(i, kind="stable")
        i, d = i[order], d[order]
        starts = np.flatnonzero(np.r_[True, i[1:] != i[:-1]])
        out_all[keep[i[starts]]] = np.minimum.reduceat(d, starts)
    return out_all + margin
