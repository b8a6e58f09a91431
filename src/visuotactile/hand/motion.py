"""Guarded motions of the hand: approach to contact and GraspIt!'s autoGrasp.

These are the two motions GraspIt! (Miller and Allen 2004) uses to turn a hand pose into a
grasp, and that Watkins-Valls et al. 2019 use both to plan on a completion and to execute
on the true object (docs/architecture.md, section 8):

* :func:`approach_to_contact` moves the palm along its approach axis (+z) in 10 mm steps
  until a link touches the object, then bisects the last step until the gap is below the
  0.2 mm contact threshold.
* :func:`auto_grasp` steps all finger joints together (0.01 rad a step) towards their upper
  limits, or towards given targets.  When a step collides, the step is bisected to the
  threshold and the touching link stops the joints from that link back to the palm: a
  distal contact stops the whole finger; a proximal contact stops the proximal joint while,
  with *breakaway*, the distal joint keeps closing until it touches or reaches its limit.
  Fingers also stop when they run into each other.

Both take GraspIt!'s fixed steps, but check for collision only where one could happen: a
lower bound on every moving link's distance to the object
(:meth:`~visuotactile.hand.collision.ObjectCollider.clearance`) and to the other fingers,
over an upper bound on how far a step moves any of its points, tells how many of the next
steps are free, and those are taken without a query.  The steps, and so the result, are
the same as checking every one (``tests/hand/test_motion.py``); the queries are fewer.

Both work on a :class:`~visuotactile.hand.collision.ObjectCollider`, built once per
object.
"""
from __future__ import annotations

import functools

import numpy as np

from ..errors import InputError
from ..plane import check_plane
from .clearance import hand_clearance
from .collision import ObjectCollider, segment_distances
from .kinematics import DISTAL_LINKS, PROXIMAL_LINKS, HandConfig

__all__ = ["approach_to_contact", "auto_grasp", "guarded_close", "slide_grasp", "can_slide",
           "clear_start", "START_STEP",
           "APPROACH_STEP", "JOINT_STEP", "SLIDE_STEP", "SLIDE_RISE", "SLIDE_MIN_DESCENT", "SLIDE_REACH"]

#: passes a link whose clearance bound came out 0 waits before it is bounded again (it is
#: queried meanwhile): a link resting on the object keeps its bound at 0, and bounding it
#: at every pass would cost more than it saves
_RETRY = 3

#: palm travel per approach step, metres (GraspIt!)
APPROACH_STEP = 0.010
#: how much nearer :func:`clear_start` puts a start each time it is found inside an
#: obstacle, metres
START_STEP = 0.010
#: proximal-joint travel per closing step, radians (GraspIt!)
JOINT_STEP = 0.01
#: the longest proximal-joint travel between two moves of the palm in :func:`slide_grasp`,
#: radians (shorter where the tips rise fast, :data:`SLIDE_RISE`)
SLIDE_STEP = 0.15
#: how far the fingertips may rise off the table between two descents of the palm in
#: :func:`slide_grasp`, metres: they meet an object at most this far above its base
SLIDE_RISE = 0.0015
_SLIDE_MIN_STEP = 0.005
#: how far :func:`slide_grasp` can move the palm along its approach, metres, either way: a
#: coupled fingertip's lead ahead of the palm face ranges from 36 mm (open) to 107 mm (near
#: 1 rad), so the palm that keeps it on the table travels at most 71 mm; a replay of a
#: sliding grasp starts and searches this much further
SLIDE_REACH = 0.08
#: the least rate, metres of height lost per metre of approach, at which :func:`slide_grasp`
#: follows a table down (an approach at most 60 degrees from straight down); a shallower
#: approach would drag the fingertips sideways along the table more than it lowers them
SLIDE_MIN_DESCENT = 0.5


def _check_step(step: float, unit: str) -> float:
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"the step must be a positive number of {unit}; got {step}")
    return float(step)


def _check_pose(pose) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise InputError(f"palm pose must be a finite 4x4 transform; got shape {pose.shape}")
    return pose


def approach_to_contact(collider: ObjectCollider, pose, config: HandConfig,
                        max_distance: float, step: float = APPROACH_STEP):
    """Move the hand along its approach axis until it touches the object.

    Parameters
    ----------
    collider : ObjectCollider
        The object.
    pose : (4, 4) float
        Start palm pose (mesh frame); the hand moves along ``pose[:3, 2]``.
    config : HandConfig
        Joint values held during the approach.
    max_distance : float
        Longest travel, metres.
    step : float
        Travel per collision check before bisection, metres.

    Returns
    -------
    pose : (4, 4) float
        The final palm pose: within the contact threshold of the object if it touched,
        ``max_distance`` along the approach otherwise.
    touched : bool
        Whether a link touched the object (also true if the hand started in collision,
        in which case it does not move).
    """
    pose = _check_pose(pose)
    step = _check_step(step, "metres")
    if not (np.isfinite(max_distance) and max_distance >= 0):
        raise InputError(f"max_distance must be a non-negative number of metres; "
                         f"got {max_distance}")
    local = collider.hand.link_poses(config)
    start = pose @ local
    axis = pose[:3, 2].copy()
    # the links in the order they are asked: the last one that touched first, since it
    # most likely touches at the next bisection point too (the answer is the same)
    order = np.arange(len(local))

    def collides(s: float) -> bool:
        nonlocal order
        poses = start[order]
        poses[:, :3, 3] += s * axis
        hit = collider.links_collide(order, poses, first=True)
        if not hit.any():
            return False
        k = int(np.argmax(hit))
        order = np.concatenate([order[k:k + 1], order[:k], order[k + 1:]])
        return True

    def moved(s: float) -> np.ndarray:
        out = pose.copy()
        out[:3, 3] += s * axis
        return out

    if collides(0.0):
        return pose.copy(), True
    s = 0.0
    tol = 0.5 * collider.threshold
    links = np.arange(len(local))
    free = 0
    while s < max_distance:
        nxt = min(s + step, max_distance)
        if free == 0:
            # every link moves by exactly one step: the next steps shorter in all than
            # the links' clearance cannot reach the object
            poses = start.copy()
            poses[:, :3, 3] += s * axis
            free = _free_steps(float(collider.clearance(links, poses).min()), step)
        if free > 0:
            free -= 1
            s = nxt
            continue
        if collides(nxt):
            lo, hi = s, nxt
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if collides(mid):
                    hi = mid
                else:
                    lo = mid
            return moved(lo), True
        s = nxt
    return moved(max_distance), False


def clear_start(collider: ObjectCollider, pose, config: HandConfig, backoff: float,
                step: float = START_STEP):
    """Where an approach to ``pose`` starts: ``backoff`` behind it, or nearer where that is
    inside an obstacle.

    :func:`approach_to_contact` reports a touch where it starts in collision, so a replay
    of a grasp whose backed-off start lies inside the table top (an approach rising towards
    the object sinks into the table as it backs off) would close where it started, short of
    its plan and inside the table.  The start moves nearer in ``step`` steps until the hand
    is clear, as a robot shortens its pre-grasp standoff; the approach from there is the
    same straight line.

    Parameters
    ----------
    collider : ObjectCollider
        Everything the hand must start clear of (the object and its table).
    pose : (4, 4) float
        The palm pose the approach is to reach; the start lies back along ``pose[:3, 2]``.
    config : HandConfig
        The posture the hand approaches in.
    backoff : float
        The farthest start behind ``pose``, metres.
    step : float
        Metres nearer per try.

    Returns
    -------
    start : (4, 4) float
        The start pose (``pose`` itself if no start behind it is clear).
    backoff : float
        Its distance behind ``pose``, metres.

    Examples
    --------
    >>> import trimesh
    >>> plate = ObjectCollider(trimesh.creation.box((1.0, 1.0, 0.02)).apply_translation([0, 0, -0.2]))
    >>> start, back = clear_start(plate, np.eye(4), HandConfig(), 0.20)   # 20 cm back: in the plate
    >>> bool(back < 0.20), plate.any_collision(start @ plate.hand.link_poses(HandConfig()))
    (True, False)
    """
    pose = _check_pose(pose)
    step = _check_step(step, "metres")
    if not (np.isfinite(backoff) and backoff >= 0):
        raise InputError(f"backoff must be a non-negative number of metres; got {backoff}")
    local = collider.hand.link_poses(config)
    axis = pose[:3, 2]
    back = float(backoff)
    while True:
        start = pose.copy()
        start[:3, 3] -= back * axis
        if back <= 0.0 or not collider.any_collision(start @ local):
            return start, back
        back = max(back - step, 0.0)


def auto_grasp(collider: ObjectCollider, pose, config: HandConfig, target: HandConfig | None = None,
               breakaway: bool = True, step: float = JOINT_STEP) -> HandConfig:
    """Close the fingers until they touch the object or reach their limits (GraspIt! autoGrasp).

    Parameters
    ----------
    collider : ObjectCollider
        The object.
    pose : (4, 4) float
        Palm pose (mesh frame), held fixed.
    config : HandConfig
        Start joint values; the spread is kept.
    target : HandConfig, optional
        Close towards these joint values instead of the upper limits: each finger moves
        along the straight line in joint space from its start to its target (joints already
        past their target stay where they are).
    breakaway : bool
        Let the distal joint keep closing after its proximal link is stopped by a contact.
        Without it a finger stops at its first contact, as in the paper's guarded moves.
    step : float
        Proximal-joint travel per collision check before bisection, radians.

    Returns
    -------
    HandConfig
        The closed configuration; every link that stopped on a contact lies within the
        collider's contact threshold of the object.
    """
    pose = _check_pose(pose)
    step = _check_step(step, "radians")
    hand = collider.hand
    config = hand.clip(config)
    spread = config.spread
    p = config.proximal.copy()
    d = config.distal.copy()
    if target is None:
        p_end = np.full(3, hand.proximal_limits[1])
        d_end = np.full(3, hand.distal_limits[1])
        vp = np.full(3, step)
        vd = vp * hand.coupling
    else:
        target = hand.clip(target)
        p_end = np.maximum(target.proximal, p)
        d_end = np.maximum(target.distal, d)
        dp, dd = p_end - p, d_end - d
        # steps so that neither joint moves more than its closing rate per step
        n = np.maximum(np.ceil(np.maximum(dp / step, dd / (step * hand.coupling))), 1.0)
        vp, vd = dp / n, dd / n
    p_on = p_end - p > 1e-12
    d_on = d_end - d > 1e-12
    # in autoGrasp a finger's motor stops when the proximal joint reaches its limit
    distal_follows = target is None

    reach_p, reach_d = hand.proximal_reach(), hand.distal_reach()
    reach_link = hand.proximal_link + hand.proximal_radius
    link_ids = np.array([PROXIMAL_LINKS, DISTAL_LINKS]).T          # (finger, proximal/distal)
    tol = 0.5 * collider.threshold
    r_links = np.array([hand.proximal_radius, hand.distal_radius])
    pairs = _finger_pairs(hand, spread)
    bases = [hand.finger_base(f, spread) for f in range(3)]
    joints0 = np.array([b[0] for b in bases])
    outward = np.array([b[1] for b in bases])

    def joints_at(tau: float):
        # a proximal joint stops at its end within the step; a coupled distal joint stops
        # with it, so the coupling holds exactly at the limit
        tau_p = np.where(p_on, np.minimum(tau, (p_end - p) / np.where(p_on, vp, 1.0)), 0.0)
        tau_d = np.where(p_on & distal_follows, tau_p, tau)
        pp = np.where(p_on, np.minimum(p + tau_p * vp, p_end), p)
        dd = np.where(d_on, np.minimum(d + tau_d * vd, d_end), d)
        return pp, dd

    last = {}

    def finger_links(pp, dd):
        """Palm-frame poses (3, 2, 4, 4) and axis segments (3, 2, 2, 3) of the fingers' links."""
        key = (pp.tobytes(), dd.tobytes())
        if last.get("key") != key:
            # kept for one state: a free step's links are the next state's
            local = hand.fingers_link_poses(spread, pp, dd, bases)
            last.update(key=key, links=(local, _capsule_segments(hand, local)))
        return last["links"]

    def colliding(tau: float, which: np.ndarray, fingers: bool):
        """Links (finger, 0 proximal / 1 distal) that collide after moving by ``tau`` steps,
        of the links ``which`` (3, 2) and, where ``fingers``, between the fingers."""
        local, segments = finger_links(*joints_at(tau))
        touching = collider.links_collide(link_ids[which], (pose @ local)[which])
        hits = {(int(f), int(k)) for f, k in np.argwhere(which)[touching]}
        if fingers:
            hits |= _finger_contacts(segments, r_links, pairs, p_on | d_on, joints0, outward)
        return hits

    def link_travel() -> np.ndarray:
        """How far one full step moves any point of each link (3, 2), at most: the proximal
        link's points lie within its length and radius of the proximal joint, the distal
        link's move with both joints."""
        step_p, step_d = np.where(p_on, vp, 0.0), np.where(d_on, vd, 0.0)
        return np.stack([step_p * reach_link, step_p * reach_p + step_d * reach_d], axis=1)

    def link_steps(stale: np.ndarray, travel: np.ndarray) -> np.ndarray:
        """Passes that surely keep each of the ``stale`` links (3, 2) off the object, from
        ``p``, ``d``, the links moving at most ``travel`` (3, 2) a pass."""
        local, _ = finger_links(p, d)
        gaps = collider.clearance(link_ids[stale], (pose @ local)[stale])
        return _free_steps(gaps, travel[stale])

    def finger_steps(travel: float) -> int:
        """Passes that surely keep the fingers off each other, from ``p``, ``d``."""
        _, segments = finger_links(p, d)
        # two fingers close on each other by at most twice one finger's travel
        return _free_steps(0.5 * _finger_clearance(segments, r_links, pairs, p_on | d_on), travel)

    # passes known to keep each link (finger, proximal / distal) off the object, and the
    # fingers off each other: only the links not known free are queried, so a finger that
    # touched in the approach does not hold up the others; a link whose bound came out 0
    # (it touches, or nearly) has it computed again only after RETRY passes
    free = np.zeros((3, 2), dtype=int)
    retry = np.zeros((3, 2), dtype=int)
    free_fingers = 0 if pairs else 1 << 30
    for n_pass in range(100000):     # a safety net: every pass advances or stops a joint
        moving = p_on | d_on
        if not moving.any():
            break
        # the farthest any finger point (a distal link's) moves in one full step bounds the
        # bisection
        per_link = link_travel()
        travel = float(np.max(per_link[:, 1]))
        checked = np.stack([p_on, moving], axis=1)               # the links that move
        stale = checked & (free == 0) & (retry <= n_pass)
        if stale.any():
            free[stale] = link_steps(stale, per_link)
            retry[stale & (free == 0)] = n_pass + _RETRY
        if free_fingers == 0:
            free_fingers = finger_steps(travel)
        unsure = checked & (free == 0)
        fingers = free_fingers == 0
        if not (unsure.any() or fingers):
            # the next passes are all free: take them at once, in plain floats (the same
            # arithmetic as joints_at, step by step, so the joints come out the same)
            k = int(min(free[checked].min(), free_fingers))
            p, d, p_on, d_on = _free_passes(k, p, d, p_on, d_on, vp, vd, p_end, d_end,
                                            distal_follows)
            np.maximum(free - k, 0, out=free)
            free_fingers = max(free_fingers - k, 0)
            continue
        hits = colliding(1.0, unsure, fingers)
        # every pass moves no point further than its travel, a bisected one too, and joints
        # that stop (on a contact, at their ends) only shorten it: the counts stay valid
        np.maximum(free - 1, 0, out=free)
        free_fingers = max(free_fingers - 1, 0)
        if not hits:
            p, d = joints_at(1.0)
            reached_p = p_on & (p >= p_end - 1e-12)
            p_on &= ~reached_p
            if distal_follows:
                d_on &= ~reached_p
            d_on &= ~(d >= d_end - 1e-12)
            continue
        lo, hi = 0.0, 1.0
        while (hi - lo) * travel > tol:
            mid = 0.5 * (lo + hi)
            h = colliding(mid, unsure, fingers)
            if h:
                hi, hits = mid, h
            else:
                lo = mid
        p, d = joints_at(lo)
        for f, link in hits:
            p_on[f] = False
            if link == 1 or not breakaway:
                d_on[f] = False
    return HandConfig(spread, p, d)


def guarded_close(collider: ObjectCollider, pose, config: HandConfig,
                  step: float = JOINT_STEP) -> HandConfig:
    """Close every finger until it first touches: :func:`auto_grasp` without breakaway,
    each finger's travel swept in one batch.

    The paper's guarded moves close each finger until it stops on the object (Watkins-Valls
    et al. 2019, Section V), which is autoGrasp with the breakaway off.  :func:`auto_grasp`
    takes that closing pass by pass, all fingers together, and pays numpy's overhead on
    tiny arrays at every pass.  Here each finger's whole travel is laid out at once: its
    links' poses at every step end, one vectorised clearance bound
    (:meth:`~visuotactile.hand.collision.ObjectCollider.clearance`) for all of them, and
    fcl's exact query only at the step ends the bound cannot clear, in order, up to the
    first that collides, which is bisected to the contact threshold as :func:`auto_grasp`
    bisects.  The fingers meeting each other are then found along the same time line, each
    finger held where it stopped.  The result is :func:`auto_grasp`'s (``breakaway=False``)
    to within the bisection's tolerance (on 220 guarded touches of 22 YCB meshes no hand
    keypoint lay more than 0.11 mm from where :func:`auto_grasp` put it,
    ``benchmarks/bench_guarded_touch.py``); only the step ends after a first stop differ,
    since :func:`auto_grasp`'s later passes start where that bisection ended
    (``tests/hand/test_motion.py`` compares the two).  So a feature thinner than one step,
    which both can pass over, may be caught by one and not the other: in 1 of 256
    closings of pre-shaped hands on 32 YCB meshes and their table, a distal link that
    touches a Lego brick only between 1.81 and 1.84 rad, caught here and passed over by
    :func:`auto_grasp`.  It serves the guarded touches of
    :mod:`visuotactile.sensing.guarded_touch`, at 2.5 times less time a closing.

    Parameters
    ----------
    collider : ObjectCollider
        The object (and whatever else the fingers stop on).
    pose : (4, 4) float
        Palm pose (mesh frame), held fixed.
    config : HandConfig
        Start joint values; the spread is kept.
    step : float
        Proximal-joint travel per collision check before bisection, radians.

    Returns
    -------
    HandConfig
        Every finger stopped by a contact lies within the collider's contact threshold of
        what stopped it; the others are at their limits.
    """
    pose = _check_pose(pose)
    step = _check_step(step, "radians")
    hand = collider.hand
    config = hand.clip(config)
    sweep = _Sweep(hand, config, step)
    tol = 0.5 * collider.threshold
    link_ids = np.array([PROXIMAL_LINKS, DISTAL_LINKS]).T          # (finger, proximal/distal)
    for f in range(3):
        if sweep.span[f] <= 0.0:
            continue
        # the proximal link moves only with its joint; the distal link whenever the finger does
        moves = np.flatnonzero([sweep.p_on[f], True])
        ids = link_ids[f, moves]
        times = np.minimum(np.arange(1.0, np.ceil(sweep.span[f] - 1e-12) + 1.0),
                           sweep.span[f])
        sweep.grid[f] = sweep.poses(f, times)
        world = (pose @ sweep.grid[f])[:, moves]                        # (N, links, 4, 4)
        gaps = collider.clearance(np.tile(ids, len(times)),
                                  world.reshape(-1, 4, 4)).reshape(len(times), -1)
        # a step end the bound clears touches nothing; the others are asked of fcl in order
        unsure = gaps <= 0.0
        for k in np.flatnonzero(unsure.any(axis=1)):
            hit = collider.links_collide(ids[unsure[k]], world[k, unsure[k]], first=True)
            if not hit.any():
                continue
            before = gaps[k - 1] if k else np.zeros(len(ids))
            sweep.stop[f] = _first_touch(collider, pose, sweep, f, moves, ids,
                                         (times[k - 1] if k else 0.0, times[k]),
                                         (before, gaps[k]),
                                         int(np.flatnonzero(unsure[k])[hit][0]), tol)
            break
    pairs = _finger_pairs(hand, spread=config.spread)
    if pairs:
        _close_on_each_other(sweep, pairs, tol)
    return sweep.config()


def _first_touch(collider, pose, sweep, f: int, moves, ids, span, gaps, hit: int,
                 tol: float) -> float:
    """When finger ``f`` of :func:`guarded_close` first touches within one step, to ``tol``.

    ``ids`` are the moving links (``moves`` of the finger's two);
    ``span`` = (t0, t1): the step's ends, t0 free and link ``ids[hit]`` touching at t1;
    ``gaps`` = the moving links' clearance bounds at t0 and t1.  Halving as
    :func:`auto_grasp` does, with three savings that leave the answer as it is: no link can
    touch before it has moved as far as its bound at t0 (the halving starts there), a link
    whose bound at either end keeps it off the object at a midpoint is not asked there, and
    the link that touched last is asked first.  The halving stops once the link touching
    at its upper end moves less than ``tol`` across it.
    """
    travel = sweep.link_travel[f, moves]
    (t0, t1), (g0, g1) = span, gaps
    lo, hi = min(t0 + max(float(np.min(g0 / travel)), 0.0), t1), t1
    while (hi - lo) * travel[hit] > tol:
        mid = 0.5 * (lo + hi)
        at = pose @ sweep.pose(f, mid)
        touched = None
        for i in sorted(range(len(ids)), key=lambda i: i != hit):
            if g0[i] - (mid - t0) * travel[i] > 0.0 or g1[i] - (t1 - mid) * travel[i] > 0.0:
                continue
            if collider.link_collides(int(ids[i]), at[moves[i]]):
                touched = i
                break
        if touched is None:
            lo = mid
        else:
            hi, hit = mid, touched
    return lo


class _Sweep:
    """The closing of :func:`guarded_close` as a function of time (in steps): each finger's
    joints, its links' poses, and where it stops (``stop``, filled in as contacts are found)."""

    def __init__(self, hand, config: HandConfig, step: float):
        self.hand, self.spread = hand, config.spread
        self.p0, self.d0 = config.proximal.astype(np.float64), config.distal.astype(np.float64)
        self.p_end, self.d_end = float(hand.proximal_limits[1]), float(hand.distal_limits[1])
        self.vp, self.vd = step, step * hand.coupling
        self.p_on, self.d_on = self.p_end - self.p0 > 1e-12, self.d_end - self.d0 > 1e-12
        # how long each finger closes: the motor stops when the proximal joint reaches its
        # limit, the coupled distal joint with it; a finger whose proximal joint starts at
        # its limit closes its distal joint alone
        self.span = np.where(self.p_on, (self.p_end - self.p0) / self.vp,
                             np.where(self.d_on, (self.d_end - self.d0) / self.vd, 0.0))
        # how far one full step moves any point of each finger, at most (auto_grasp's bound)
        self.travel = (np.where(self.p_on, self.vp, 0.0) * hand.proximal_reach()
                       + np.where(self.d_on, self.vd, 0.0) * hand.distal_reach())
        # the same for each link (finger, proximal / distal): the proximal link's points
        # lie within its length and radius of the proximal joint
        self.link_travel = np.stack([np.where(self.p_on, self.vp, 0.0)
                                     * (hand.proximal_link + hand.proximal_radius),
                                     self.travel], axis=1)
        self.bases = [hand.finger_base(f, self.spread) for f in range(3)]
        self.stop = self.span.copy()
        #: each finger's link poses at the step ends 1, 2, ... before it stopped, as swept
        self.grid = [None, None, None]

    def joints(self, f: int, t):
        """Finger ``f``'s proximal and distal values after ``t`` steps (arrays or floats)."""
        t = np.minimum(t, self.stop[f])
        p = np.minimum(self.p0[f] + t * self.vp, self.p_end) if self.p_on[f] else self.p0[f] + 0 * t
        d = np.minimum(self.d0[f] + t * self.vd, self.d_end) if self.d_on[f] else self.d0[f] + 0 * t
        return p, d

    def poses(self, f: int, times: np.ndarray) -> np.ndarray:
        """Palm-frame poses (N, 2, 4, 4) of finger ``f``'s links after ``times`` steps."""
        return self.hand.finger_sweep_poses(f, self.spread, *self.joints(f, times), self.bases[f])

    def pose(self, f: int, t: float) -> np.ndarray:
        """The same at one time (2, 4, 4), in plain floats (a halving's one query): the
        arithmetic of :meth:`joints`, without numpy's cost on single numbers."""
        t = min(float(t), float(self.stop[f]))
        p, d = float(self.p0[f]), float(self.d0[f])
        if self.p_on[f]:
            p = min(p + t * self.vp, self.p_end)
        if self.d_on[f]:
            d = min(d + t * self.vd, self.d_end)
        return self.hand.finger_link_poses(f, self.spread, p, d, self.bases[f])

    def on_grid(self, f: int, times: np.ndarray) -> np.ndarray:
        """:meth:`poses` at ``times`` = 1, 2, ... (the last one maybe short), from the
        sweep's poses where the finger still moved and its stopped pose after."""
        out = np.empty((len(times), 2, 4, 4))
        moved = int(np.count_nonzero(times < self.stop[f]))
        if moved:
            out[:moved] = self.grid[f][:moved]
        out[moved:] = self.pose(f, float(self.stop[f]))
        return out

    def config(self) -> HandConfig:
        p, d = zip(*(self.joints(f, self.stop[f]) for f in range(3)))
        return HandConfig(self.spread, np.array(p, dtype=np.float64),
                          np.array(d, dtype=np.float64))


def _close_on_each_other(sweep: _Sweep, pairs, tol: float) -> None:
    """Stop fingers of :func:`guarded_close` (``sweep.stop``, in place) where they meet
    another finger first: the earliest meeting first, each finger held once it stopped."""
    hand = sweep.hand
    idx = np.array(_link_pairs((i, j) for i, j, _ in pairs))
    radii = np.array([hand.proximal_radius, hand.distal_radius])
    reach = radii[idx[:, 1]] + radii[idx[:, 3]]

    def overlapping(links: np.ndarray) -> np.ndarray:
        """Whether each row's two capsules overlap, for links (N, 3, 2, 4, 4): (N, rows)."""
        ends = _capsule_segments(hand, links)
        a, b = ends[:, idx[:, 0], idx[:, 1]], ends[:, idx[:, 2], idx[:, 3]]
        dist = segment_distances(a[..., 0, :].reshape(-1, 3), a[..., 1, :].reshape(-1, 3),
                                 b[..., 0, :].reshape(-1, 3), b[..., 1, :].reshape(-1, 3))
        return dist.reshape(len(links), -1) < reach

    def at(t: float) -> np.ndarray:
        return np.array([sweep.pose(f, t) for f in range(3)])[None]

    t = 0.0
    while True:
        moving = sweep.stop > t + 1e-12
        live = moving[idx[:, 0]] | moving[idx[:, 2]]
        if not live.any():
            return
        end = float(sweep.stop[moving].max())
        times = np.minimum(t + np.arange(1.0, np.ceil(end - t - 1e-12) + 1.0), end)
        # the first pass starts at 0, on the step ends the object sweep already posed
        links = np.stack([sweep.on_grid(f, times) if t == 0.0 else sweep.poses(f, times)
                          for f in range(3)], axis=1)
        hit = np.flatnonzero((overlapping(links) & live).any(axis=1))
        if not len(hit):
            return
        k = int(hit[0])
        lo, hi = (float(times[k - 1]) if k else t), float(times[k])
        step_travel = float(sweep.travel[moving].max())
        while (hi - lo) * step_travel > tol:
            mid = 0.5 * (lo + hi)
            if (overlapping(at(mid))[0] & live).any():
                hi = mid
            else:
                lo = mid
        for i, _, j, _ in idx[overlapping(at(hi))[0] & live]:
            sweep.stop[i] = min(sweep.stop[i], lo)
            sweep.stop[j] = min(sweep.stop[j], lo)
        t = lo


def can_slide(collider: ObjectCollider, pose, config: HandConfig, plane) -> bool:
    """Whether :func:`slide_grasp` would move the palm: the hand rests on the table (within
    two contact thresholds of it) and approaches it steeply enough
    (:data:`SLIDE_MIN_DESCENT`)."""
    return _slide_start(collider, _check_pose(pose), collider.hand.clip(config),
                        check_plane(plane)) is not None


def _slide_start(collider, pose, config, plane):
    """``(rate, height)`` of a hand that can slide (:func:`can_slide`): metres of height lost
    per metre of approach, and the hand's height above the table; None where it cannot."""
    rate = -float(plane[:3] @ pose[:3, 2])
    if rate < SLIDE_MIN_DESCENT:
        return None
    height = hand_clearance(collider.hand, pose, config, plane)
    return (rate, height) if height <= 2.0 * collider.threshold else None


def slide_grasp(collider: ObjectCollider, pose, config: HandConfig, plane,
                target: HandConfig | None = None, step: float = SLIDE_STEP):
    """Close the fingers while the palm follows the fingertips down to the table.

    A Barrett hand pre-shaped past the posture whose fingertips close parallel to the palm
    (:func:`visuotactile.grasping.planner.fingertip_closing_rise`) lifts its tips off a
    table as it closes, so tips that landed on the table meet a low object above its middle,
    where they push it down and out of the hand instead of holding it.  A robot arm keeps
    them on the table: it lowers the hand as the fingers close (a guarded, compliant
    descent), and the tips sweep in along the table top and meet the object at its base.
    This is that motion: after every ``step`` of closing the hand moves along its approach
    until it rests on the table (or the object) again, and before a step that would drive a
    tip into the table (a hand pre-shaped short of the parallel posture, whose tips close
    downwards) it rises by as much; once any finger is stopped (by the
    object, the table or another finger) the palm holds still and the fingers finish
    closing as :func:`auto_grasp` closes them.  Where the hand does not rest on the table
    when the closing starts, or approaches it too obliquely (:data:`SLIDE_MIN_DESCENT`), it
    is :func:`auto_grasp` with the palm held.

    Parameters
    ----------
    collider : ObjectCollider
        The object and its table (the hand stops on both).
    pose : (4, 4) float
        Palm pose where the approach ended.
    config : HandConfig
        Start joint values (the pre-shape); the spread is kept.
    plane : (4,) float
        The table ``n . p + d = 0``, ``n`` up, in the collider's frame.
    target : HandConfig, optional
        Close towards these joint values (as :func:`auto_grasp`) instead of the limits.
    step : float
        The longest proximal travel between two moves of the palm, radians (shorter where
        the tips would rise more than :data:`SLIDE_RISE` off the table within it).

    Returns
    -------
    pose : (4, 4) float
        The palm pose where the hand stopped descending.
    config : HandConfig
        The closed configuration.
    """
    pose = _check_pose(pose)
    step = _check_step(step, "radians")
    plane = check_plane(plane)
    hand = collider.hand
    config = hand.clip(config)
    start = _slide_start(collider, pose, config, plane)
    if start is None:
        return pose, auto_grasp(collider, pose, config, target=target)
    rate, height = start
    if target is None:
        p_end = np.full(3, hand.proximal_limits[1])
        d_end = np.full(3, hand.distal_limits[1])
        dp, dd = np.ones(3), np.full(3, hand.coupling)      # per radian of proximal travel
    else:
        target = hand.clip(target)
        p_end = np.maximum(target.proximal, config.proximal)
        d_end = np.maximum(target.distal, config.distal)
        # the straight line in joint space, per radian of its longest (coupled) travel
        dp, dd = p_end - config.proximal, d_end - config.distal
        longest = max(float(dp.max()), float(dd.max()) / hand.coupling, 1e-12)
        dp, dd = dp / longest, dd / longest
    s = step
    while True:
        p = np.minimum(config.proximal + s * dp, p_end)
        d = np.minimum(config.distal + s * dd, d_end)
        wanted = p - config.proximal
        if not np.any(wanted > 1e-12) and not np.any(d - config.distal > 1e-12):
            break
        ahead = hand_clearance(hand, pose, HandConfig(config.spread, p, d), plane)
        if ahead - height > SLIDE_RISE and s > _SLIDE_MIN_STEP:
            # the tips would rise off the table by more than SLIDE_RISE within the step,
            # and meet an object that much above its base: a shorter step
            s = max(_SLIDE_MIN_STEP, s * SLIDE_RISE / (ahead - height))
            continue
        if ahead < 0.5 * collider.threshold:
            # the step would drive a fingertip down into the table (a hand pre-shaped short
            # of the parallel posture): the hand first rises by as much, and the tips slide
            # in along the table top as they close instead of being stopped by it
            pose = pose.copy()
            pose[:3, 3] -= (0.5 * collider.threshold - ahead) / rate * pose[:3, 2]
        moved = auto_grasp(collider, pose, config, target=HandConfig(config.spread, p, d))
        stopped = bool(np.any(moved.proximal - config.proximal < wanted - 1e-9))
        config = moved
        if stopped:
            break
        rise = hand_clearance(hand, pose, config, plane)
        if rise > collider.threshold:
            lowered, _ = approach_to_contact(collider, pose, config, max_distance=rise / rate)
            if np.allclose(lowered[:3, 3], pose[:3, 3]):
                break                                   # resting on the object: hold here
            pose = lowered
            rise = hand_clearance(hand, pose, config, plane)
        height = rise
        s = min(step, 2.0 * s)
    return pose, auto_grasp(collider, pose, config, target=target)


def _free_passes(k: int, p, d, p_on, d_on, vp, vd, p_end, d_end, distal_follows: bool):
    """``k`` closing steps known to touch nothing: :func:`auto_grasp`'s ``joints_at(1.0)``
    and its end-of-travel checks, ``k`` times, in Python floats (IEEE doubles, as numpy's
    float64: the same values, bit for bit, at a fraction of numpy's cost per tiny array)."""
    p, d = p.tolist(), d.tolist()
    p_on, d_on = p_on.tolist(), d_on.tolist()
    vp, vd, p_end, d_end = vp.tolist(), vd.tolist(), p_end.tolist(), d_end.tolist()
    for _ in range(k):
        if not any(p_on) and not any(d_on):
            break
        for f in range(3):
            tau_p = min(1.0, (p_end[f] - p[f]) / vp[f]) if p_on[f] else 0.0
            tau_d = tau_p if p_on[f] and distal_follows else 1.0
            if p_on[f]:
                p[f] = min(p[f] + tau_p * vp[f], p_end[f])
            if d_on[f]:
                d[f] = min(d[f] + tau_d * vd[f], d_end[f])
            if p_on[f] and p[f] >= p_end[f] - 1e-12:
                p_on[f] = False
                if distal_follows:
                    d_on[f] = False
            if d_on[f] and d[f] >= d_end[f] - 1e-12:
                d_on[f] = False
    return np.array(p), np.array(d), np.array(p_on), np.array(d_on)


def _free_steps(gap, travel):
    """Steps of at most ``travel`` (> 0) each that surely stay short of ``gap`` (strictly),
    elementwise over arrays (an int array), or for one gap and travel (an int)."""
    n = np.ceil(np.asarray(gap, dtype=np.float64) / travel) - 1.0
    n = np.where(n > 0.0, np.minimum(n, float(1 << 30)), 0.0).astype(int)
    return int(n) if n.ndim == 0 else n


@functools.lru_cache(maxsize=64)
def _finger_pairs(hand, spread: float):
    """Finger pairs whose links can meet at this spread, with where they can meet.

    Fingers flex in vertical planes.  Two parallel planes further apart than two capsule
    radii never meet (fingers 1 and 2 pass either side of finger 3 at spread 0); two
    crossing planes meet only near their common vertical line, so a pair's capsules can
    touch only while both fingers reach into a band around it.

    Returns
    -------
    list of (i, j, bands)
        ``bands[k]`` = (centre, half width) of the band along finger ``(i, j)[k]``'s outward
        direction, measured from its proximal joint (kept per hand and spread: a planner
        closes hundreds of grasps at a few spreads; the list is not to be changed).
    """
    out = []
    z = np.array([0.0, 0.0, 1.0])
    r = 2.0 * max(hand.proximal_radius, hand.distal_radius)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        pi_, ui = hand.finger_base(i, spread)
        pj, uj = hand.finger_base(j, spread)
        ni, nj = np.cross(ui, z), np.cross(uj, z)
        sin = abs(float(ui @ nj))
        if sin < 1e-9:
            if abs(float(ni @ (pj - pi_))) > r:
                continue
            out.append((i, j, None))          # coplanar fingers: no band to test
            continue
        # where each finger's outward line crosses the other finger's plane
        ti = float((pj - pi_) @ nj) / float(ui @ nj)
        tj = float((pi_ - pj) @ ni) / float(uj @ ni)
        # a point within r/2 of both planes lies within r / sin of the crossing line
        half = r / sin + r
        out.append((i, j, ((ti, half), (tj, half))))
    return out


def _capsule_segments(hand, links: np.ndarray) -> np.ndarray:
    """The axis segments (..., 2, 3) of finger capsules posed by ``links`` (..., 2, 4, 4),
    the proximal link's and the distal link's last: its two ends on the second-last axis."""
    cap_half = np.array([0.5 * hand.proximal_link,
                         0.5 * (hand.distal_link - hand.distal_radius)])[:, None]
    centre, axis = links[..., :3, 3], links[..., :3, 2]
    return np.stack([centre - cap_half * axis, centre + cap_half * axis], axis=-2)


def _link_pairs(pairs) -> list:
    """Rows ``(i, a, j, b)``: link ``a`` of finger ``i`` against link ``b`` of finger ``j``."""
    return [(i, a, j, b) for i, j in pairs for a in (0, 1) for b in (0, 1)]


def _capsule_distances(segments: np.ndarray, rows: list):
    """The rows as an index array, and the distances between their links' axis segments."""
    idx = np.array(rows)
    s1 = segments[idx[:, 0], idx[:, 1]]
    s2 = segments[idx[:, 2], idx[:, 3]]
    return idx, segment_distances(s1[:, 0], s1[:, 1], s2[:, 0], s2[:, 1])


def _finger_clearance(segments: np.ndarray, radii: np.ndarray, pairs, moving: np.ndarray) -> float:
    """Least gap between the capsules of two fingers that can meet, one of them moving."""
    rows = _link_pairs((i, j) for i, j, _ in pairs if moving[i] or moving[j])
    if not rows:
        return np.inf
    idx, dist = _capsule_distances(segments, rows)
    return float(np.min(dist - radii[idx[:, 1]] - radii[idx[:, 3]])) - 1e-9


def _finger_contacts(segments: np.ndarray, radii: np.ndarray, pairs, moving: np.ndarray,
                     bases: np.ndarray, outward: np.ndarray) -> set:
    """Links of moving fingers whose capsules overlap another finger's capsules."""
    # extent of each finger along its own outward direction, from its proximal joint
    along = np.einsum("fabk,fk->fab", segments - bases[:, None, None, :], outward)
    lo, hi = along.min(axis=(1, 2)), along.max(axis=(1, 2))
    near = []
    for i, j, bands in pairs:
        if not (moving[i] or moving[j]):
            continue
        if bands is not None:
            (ci, wi), (cj, wj) = bands
            if hi[i] < ci - wi or lo[i] > ci + wi or hi[j] < cj - wj or lo[j] > cj + wj:
                continue
        near.append((i, j))
    if not near:
        return set()
    idx, dist = _capsule_distances(segments, _link_pairs(near))
    touching = dist < radii[idx[:, 1]] + radii[idx[:, 3]]
    hits = set()
    for i, a, j, b in idx[touching]:
        hits.add((int(i), int(a)))
        hits.add((int(j), int(b)))
    return hits
