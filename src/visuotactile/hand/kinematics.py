"""The Barrett BH8-280 hand: joints, limits, forward kinematics and collision primitives.

Watkins-Valls et al. 2019 plan and execute grasps with a Barrett hand in GraspIt! and report
the error over its "7 joints" (spread, three proximal and three distal flexions).  GraspIt! is
not a Python package, so the hand is rebuilt here from its published kinematics (the Barrett
BH8-280 manual and GraspIt!'s BH8-280 model, docs/architecture.md, section 8):

* Palm frame: origin at the centre of the palm face, +z the approach direction (out of the
  palm, towards the object), +y towards fingers 1 and 2 at spread 0, +x completing the
  right-handed frame.  The palm is a box behind the face (z <= 0).
* Fingers 1 and 2 turn about spread axes at (+-25, 0) mm; a 50 mm spread link carries each
  proximal joint, so at spread 0 both sit at y = +50 mm, side by side, opposite finger 3,
  whose proximal joint is fixed at (0, -50) mm.  At a spread of 90 degrees fingers 1 and 2
  face each other; at 180 degrees all three fingers lie side by side (the hook posture).
* Each finger flexes in the plane spanned by its outward direction and the palm's +z: a
  70 mm proximal link, then a 55 mm distal link (joint to fingertip) that rests 42.46
  degrees above the proximal link and is coupled to it: distal = proximal / 3.
* The finger joint axes sit 1 mm below the palm face, as in GraspIt!'s model.

Joint values follow the vendor's URDF convention: 0 is the open hand, the distal value is
its flexion *beyond* the fixed rest offset (limits: spread 0..pi, proximal 0..2.44 rad,
distal 0..0.84 rad).  The 7 joints are ordered ``JOINT_NAMES``.

Collision geometry is made of primitives sized to the published dimensions: a box palm
(89 x 110 x 90 mm), a box for each spread link, and capsules for the finger links.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import InputError

__all__ = [
    "JOINT_NAMES", "LINK_NAMES", "PALM", "KNUCKLES", "PROXIMAL_LINKS", "DISTAL_LINKS",
    "HandConfig", "BarrettHand", "LinkShape", "palm_pose_from_approach",
]

#: the 7 joints the paper reports, in the order of :meth:`HandConfig.to_array`
JOINT_NAMES = ("spread", "proximal_1", "proximal_2", "proximal_3",
               "distal_1", "distal_2", "distal_3")

#: collision links, in the order of :meth:`BarrettHand.link_poses`
LINK_NAMES = ("palm", "knuckle_1", "knuckle_2",
              "proximal_1", "proximal_2", "proximal_3",
              "distal_1", "distal_2", "distal_3")

#: indices into ``LINK_NAMES``
PALM = 0
KNUCKLES = (1, 2)
PROXIMAL_LINKS = (3, 4, 5)
DISTAL_LINKS = (6, 7, 8)


@dataclass(frozen=True, eq=False)
class HandConfig:
    """Joint values of the hand (radians).

    Parameters
    ----------
    spread : float
        Spread of fingers 1 and 2 (0: opposite finger 3; pi: beside it).
    proximal : (3,) float
        Proximal flexion of fingers 1, 2, 3.
    distal : (3,) float
        Distal flexion beyond the rest offset, fingers 1, 2, 3; ``proximal / 3`` while the
        coupling holds, more after breakaway.
    """

    spread: float = 0.0
    proximal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    distal: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        object.__setattr__(self, "spread", float(self.spread))
        for name in ("proximal", "distal"):
            v = np.array(getattr(self, name), dtype=np.float64).reshape(-1)
            if v.shape != (3,):
                raise InputError(f"{name} joint values must be 3 numbers (one per finger); "
                                 f"got shape {v.shape}")
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        if not np.all(np.isfinite(self.to_array())):
            raise InputError(f"joint values must be finite; got {self.to_array()}")

    def __eq__(self, other) -> bool:
        if not isinstance(other, HandConfig):
            return NotImplemented
        return bool(np.array_equal(self.to_array(), other.to_array()))

    __hash__ = None

    @classmethod
    def coupled(cls, spread: float = 0.0, proximal=(0.0, 0.0, 0.0)) -> "HandConfig":
        """A configuration whose distal joints follow the 1/3 coupling."""
        p = np.asarray(proximal, dtype=np.float64)
        return cls(spread, p, p * BarrettHand.coupling)

    @classmethod
    def from_array(cls, q) -> "HandConfig":
        """Inverse of :meth:`to_array`."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (7,):
            raise InputError(f"need the 7 joint values {JOINT_NAMES}; got {q.shape[0]} values")
        return cls(q[0], q[1:4], q[4:7])

    def to_array(self) -> np.ndarray:
        """The paper's 7 joints as one array, ordered like ``JOINT_NAMES``."""
        return np.concatenate([[self.spread], self.proximal, self.distal])


class LinkShape(NamedTuple):
    """A collision primitive attached to a link frame.

    ``kind`` is ``"box"`` (``size`` = full extents x, y, z) or ``"capsule"`` (``size`` =
    radius, length of the axis segment); a capsule's axis is its frame's z axis, a box is
    centred on its frame's origin.
    """

    name: str
    kind: str
    size: tuple


def palm_pose_from_approach(position, approach, roll: float = 0.0) -> np.ndarray:
    """A palm pose with its +z along ``approach``, rolled by ``roll`` about it.

    Parameters
    ----------
    position : (3,) float
        Palm-face centre, metres.
    approach : (3,) float
        Approach direction (need not be unit length).
    roll : float
        Rotation about the approach axis, radians.

    Returns
    -------
    (4, 4) float
        Palm-to-world transform.
    """
    z = np.asarray(approach, dtype=np.float64)
    n = np.linalg.norm(z)
    if not np.isfinite(n) or n == 0:
        raise InputError(f"approach direction must be a non-zero vector; got {approach}")
    z = z / n
    # any vector not parallel to z seeds the perpendicular basis; roll then turns it
    seed = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _cross(seed, z)
    x /= np.linalg.norm(x)
    y = _cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    T = np.eye(4)
    T[:3, 0] = c * x + s * y
    T[:3, 1] = -s * x + c * y
    T[:3, 2] = z
    T[:3, 3] = position
    return T


@dataclass(frozen=True)
class BarrettHand:
    """Kinematics and collision primitives of the Barrett BH8-280 (metres, radians).

    The defaults are the published dimensions (docs/architecture.md, section 8); all lengths may be
    changed to model a variant.

    Examples
    --------
    >>> hand = BarrettHand()
    >>> tips = hand.fingertips(HandConfig())          # open hand, palm at the origin
    >>> np.round(tips[2] * 1000, 1).tolist()          # finger 3 points along -y
    [0.0, -160.6, 36.1]
    """

    spread_offset: float = 0.025       # spread axes of fingers 1, 2 at (+-25, 0) mm
    finger3_offset: float = 0.050      # finger 3's proximal joint at (0, -50) mm
    joint_height: float = -0.001       # finger joints 1 mm below the palm face
    spread_link: float = 0.050
    proximal_link: float = 0.070
    distal_link: float = 0.055         # distal joint to fingertip
    distal_rest: float = np.deg2rad(42.46)
    proximal_radius: float = 0.010
    distal_radius: float = 0.009
    palm_size: tuple = (0.089, 0.110, 0.090)
    knuckle_size: tuple = (0.025, 0.020)   # width, height of the spread-link boxes

    #: distal flexion per unit of proximal flexion while the coupling holds (GraspIt!)
    coupling = 1.0 / 3.0
    spread_limits = (0.0, np.pi)
    proximal_limits = (0.0, np.deg2rad(140.0))
    distal_limits = (0.0, 0.84)

    # ------------------------------------------------------------------ joints
    def lower_limits(self) -> np.ndarray:
        """Lower limits of the 7 joints (``JOINT_NAMES`` order)."""
        return np.array([self.spread_limits[0]] + [self.proximal_limits[0]] * 3
                        + [self.distal_limits[0]] * 3)

    def upper_limits(self) -> np.ndarray:
        """Upper limits of the 7 joints (``JOINT_NAMES`` order)."""
        return np.array([self.spread_limits[1]] + [self.proximal_limits[1]] * 3
                        + [self.distal_limits[1]] * 3)

    def clip(self, config: HandConfig) -> HandConfig:
        """The configuration with every joint clipped into its limits."""
        return HandConfig.from_array(np.clip(config.to_array(), self.lower_limits(),
                                             self.upper_limits()))

    def check(self, config: HandConfig) -> None:
        """Raise :class:`InputError` if a joint is outside its limits."""
        q = config.to_array()
        lo, hi = self.lower_limits(), self.upper_limits()
        bad = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
        if bad.size:
            i = bad[0]
            raise InputError(f"joint {JOINT_NAMES[i]} = {q[i]:.4f} rad is outside its limits "
                             f"[{lo[i]:.4f}, {hi[i]:.4f}]")

    # ------------------------------------------------------------------ kinematics (palm frame)
    def finger_base(self, finger: int, spread: float):
        """Proximal-joint position and outward direction of one finger in the palm frame.

        Returns
        -------
        joint : (3,) float
            Position of the proximal joint axis.
        outward : (3,) float
            Unit vector in the palm plane along which the open finger extends.
        """
        s, c = np.sin(spread), np.cos(spread)
        if finger == 0:
            u = np.array([s, c, 0.0])
            base = np.array([self.spread_offset, 0.0, self.joint_height])
        elif finger == 1:
            u = np.array([-s, c, 0.0])
            base = np.array([-self.spread_offset, 0.0, self.joint_height])
        elif finger == 2:
            u = np.array([0.0, -1.0, 0.0])
            return np.array([0.0, -self.finger3_offset, self.joint_height]), u
        else:
            raise InputError(f"finger index must be 0, 1 or 2; got {finger}")
        return base + self.spread_link * u, u

    def finger_points(self, finger: int, spread: float, proximal: float, distal: float):
        """Proximal joint, distal joint and fingertip of one finger in the palm frame.

        Returns
        -------
        (3, 3) float
            Rows: proximal joint, distal joint, fingertip.
        outward : (3,) float
            The finger's outward direction (its flexion plane is spanned by it and +z).
        """
        p, u = self.finger_base(finger, spread)
        z = np.array([0.0, 0.0, 1.0])
        a = proximal
        q = p + self.proximal_link * (np.cos(a) * u + np.sin(a) * z)
        b = proximal + distal + self.distal_rest
        tip = q + self.distal_link * (np.cos(b) * u + np.sin(b) * z)
        return np.stack([p, q, tip]), u

    def fingertips(self, config: HandConfig, palm_pose=None) -> np.ndarray:
        """Fingertip positions of the three fingers.

        Parameters
        ----------
        config : HandConfig
        palm_pose : (4, 4) float, optional
            Palm-to-world transform; identity (palm frame) if omitted.

        Returns
        -------
        (3, 3) float
            One row per finger.
        """
        tips = np.stack([self.finger_points(i, config.spread, config.proximal[i],
                                            config.distal[i])[0][2] for i in range(3)])
        return _apply(palm_pose, tips)

    def keypoints(self, config: HandConfig, palm_pose=None) -> np.ndarray:
        """The palm centre and the three fingertips: the points the paper's pose error uses.

        Returns
        -------
        (4, 3) float
            Palm, fingertip 1, 2, 3.
        """
        pts = np.vstack([np.zeros((1, 3)),
                         self.fingertips(config)])
        return _apply(palm_pose, pts)

    # ------------------------------------------------------------------ collision geometry
    def link_shapes(self, inflate: float = 0.0) -> tuple:
        """The collision primitive of each link (``LINK_NAMES`` order).

        Parameters
        ----------
        inflate : float
            Grow every primitive by this margin (metres) on all sides; used to find the links
            within the contact threshold of an object.
        """
        px, py, pz = self.palm_size
        kw, kh = self.knuckle_size
        e = 2.0 * inflate
        knuckle = ("box", (kw + e, self.spread_link + e, kh + e))
        shapes = [LinkShape("palm", "box", (px + e, py + e, pz + e)),
                  LinkShape("knuckle_1", *knuckle), LinkShape("knuckle_2", *knuckle)]
        for i in range(3):
            shapes.append(LinkShape(f"proximal_{i + 1}", "capsule",
                                    (self.proximal_radius + inflate, self.proximal_link)))
        for i in range(3):
            # the distal capsule's far cap ends exactly at the fingertip
            shapes.append(LinkShape(f"distal_{i + 1}", "capsule",
                                    (self.distal_radius + inflate,
                                     self.distal_link - self.distal_radius)))
        return tuple(shapes)

    def palm_link_poses(self, spread: float) -> np.ndarray:
        """Poses (palm frame) of the palm box and the two spread-link boxes.

        Returns
        -------
        (3, 4, 4) float
        """
        out = np.tile(np.eye(4), (3, 1, 1))
        out[0, 2, 3] = -self.palm_size[2] / 2.0
        kh = self.knuckle_size[1]
        z = np.array([0.0, 0.0, 1.0])
        for k, finger in enumerate((0, 1)):
            joint, u = self.finger_base(finger, spread)
            # box y axis along the spread link, its top level with the finger joints, just
            # under the palm face: only the part reaching past the palm's outline can touch
            out[k + 1, :3, :3] = np.column_stack([_cross(u, z), u, z])
            out[k + 1, :3, 3] = joint - 0.5 * self.spread_link * u
            out[k + 1, 2, 3] = self.joint_height - kh / 2.0
        return out

    def finger_link_poses(self, finger: int, spread: float, proximal: float,
                          distal: float, base=None) -> np.ndarray:
        """Poses (palm frame) of one finger's proximal and distal capsules.

        Each capsule's frame has its z axis along the link, its x axis along the joint axis
        and its origin at the middle of the capsule's axis segment.

        Parameters
        ----------
        finger : int
        spread, proximal, distal : float
            Joint values, radians.
        base : tuple, optional
            ``finger_base(finger, spread)``, if already known.

        Returns
        -------
        (2, 4, 4) float
        """
        return np.array(self._finger_rows(finger, spread, proximal, distal, base))

    def fingers_link_poses(self, spread: float, proximal, distal, bases=None) -> np.ndarray:
        """:meth:`finger_link_poses` of the three fingers at once.

        Parameters
        ----------
        spread : float
        proximal, distal : (3,) float
            Each finger's joint values, radians.
        bases : sequence of 3 tuples, optional
            ``finger_base(f, spread)`` of each finger, if already known (a closing keeps
            the spread).

        Returns
        -------
        (3, 2, 4, 4) float
        """
        return np.array([self._finger_rows(f, spread, proximal[f], distal[f],
                                           None if bases is None else bases[f])
                         for f in range(3)])

    def finger_sweep_poses(self, finger: int, spread: float, proximal, distal,
                           base=None) -> np.ndarray:
        """:meth:`finger_link_poses` of one finger at many joint values at once.

        A guarded closing (:func:`visuotactile.hand.motion.guarded_close`) bounds and
        queries a finger's whole travel in one batch; this is its kinematics, the same
        matrices as :meth:`finger_link_poses` row for row.

        Parameters
        ----------
        finger : int
        spread : float
        proximal, distal : (N,) float
            Joint values, radians.
        base : tuple, optional
            ``finger_base(finger, spread)``, if already known.

        Returns
        -------
        (N, 2, 4, 4) float
        """
        (px, py, pz), (ux, uy, _) = self.finger_base(finger, spread) if base is None else base
        proximal = np.asarray(proximal, dtype=np.float64).reshape(-1)
        distal = np.asarray(distal, dtype=np.float64).reshape(-1)
        if proximal.shape != distal.shape:
            raise InputError(f"proximal and distal need the same length; got "
                             f"{len(proximal)} and {len(distal)}")
        n = len(proximal)
        out = np.zeros((n, 2, 4, 4))
        out[:, :, 3, 3] = 1.0
        half = (0.5 * self.proximal_link, 0.5 * (self.distal_link - self.distal_radius))
        angles = (proximal, proximal + distal + self.distal_rest)
        origin = np.broadcast_to(np.array([px, py, pz], dtype=np.float64), (n, 3))
        for k in range(2):
            c, s = np.cos(angles[k]), np.sin(angles[k])
            direction = np.stack([c * ux, c * uy, s], axis=1)
            out[:, k, :3, 0] = (uy, -ux, 0.0)
            out[:, k, :3, 1] = np.stack([s * ux, s * uy, -c], axis=1)
            out[:, k, :3, 2] = direction
            out[:, k, :3, 3] = origin + half[k] * direction
            # the distal joint, where the second link starts
            origin = origin + self.proximal_link * direction
        return out

    def _finger_rows(self, finger: int, spread: float, proximal, distal, base) -> list:
        # written out in plain floats, the matrices as nested lists for one np.array call:
        # this runs at every closing step, where numpy's small-array overhead (np.cross,
        # item assignment) would dominate the collision queries
        (px, py, pz), (ux, uy, _) = self.finger_base(finger, spread) if base is None else base
        ux, uy = float(ux), float(uy)
        ox, oy, oz = float(px), float(py), float(pz)
        half = (0.5 * self.proximal_link, 0.5 * (self.distal_link - self.distal_radius))
        angles = (proximal, proximal + distal + self.distal_rest)
        rows = []
        for k in range(2):
            c, s = float(np.cos(angles[k])), float(np.sin(angles[k]))
            h = half[k]
            # columns: joint axis u x z, then d x axis, then the link direction d, then the
            # middle of the capsule's axis
            rows.append(((uy, s * ux, c * ux, ox + h * c * ux),
                         (-ux, s * uy, c * uy, oy + h * c * uy),
                         (0.0, -c, s, oz + h * s),
                         (0.0, 0.0, 0.0, 1.0)))
            # the distal joint, where the second link starts
            ox, oy, oz = (ox + self.proximal_link * c * ux, oy + self.proximal_link * c * uy,
                          oz + self.proximal_link * s)
        return rows

    def link_poses(self, config: HandConfig, palm_pose=None) -> np.ndarray:
        """Poses of all links' collision primitives (``LINK_NAMES`` order).

        Parameters
        ----------
        config : HandConfig
        palm_pose : (4, 4) float, optional
            Palm-to-world transform; identity if omitted.

        Returns
        -------
        (9, 4, 4) float
        """
        out = np.empty((9, 4, 4))
        out[:3] = self.palm_link_poses(config.spread)
        fingers = self.fingers_link_poses(config.spread, config.proximal, config.distal)
        out[list(PROXIMAL_LINKS)] = fingers[:, 0]
        out[list(DISTAL_LINKS)] = fingers[:, 1]
        if palm_pose is not None:
            out = np.asarray(palm_pose, dtype=np.float64) @ out
        return out

    # ------------------------------------------------------------------ motion bounds
    def proximal_reach(self) -> float:
        """Largest distance of any finger surface point from its proximal joint axis.

        A proximal rotation by ``d`` radians moves no finger point further than
        ``d * proximal_reach()``; the grasp search uses it to bound a step's travel.
        """
        return self.proximal_link + self.distal_link + self.proximal_radius

    def distal_reach(self) -> float:
        """Largest distance of a distal-link surface point from the distal joint axis."""
        return self.distal_link + self.distal_radius


def _cross(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products and differences in plain floats.

    The palm's frames are built some hundred thousand times in a grasp evaluation, where
    ``np.cross``'s handling of general arrays costs more than the arithmetic; the results
    are bit for bit those of ``np.cross``.
    """
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _apply(T, pts: np.ndarray) -> np.ndarray:
    if T is None:
        return pts
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"palm pose must be a 4x4 transform; got shape {T.shape}")
    return pts @ T[:3, :3].T + T[:3, 3]
