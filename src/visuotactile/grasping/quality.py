"""Grasp quality: the epsilon and volume metrics of the grasp wrench space.

Ferrari and Canny ("Planning optimal grasps", ICRA 1992) measure a grasp by the convex hull
of the wrenches its contacts can apply; GraspIt! (Miller and Allen 2004), which Watkins-Valls
et al. 2019 plan with, computes it as follows (docs/architecture.md, section 8):

* each point contact with Coulomb friction (coefficient 0.4) is a friction cone,
  linearised into 8 edges, each a unit normal force plus a tangential force of size mu;
* a force ``f`` at ``p`` gives the wrench ``(f, (p - c) x f / r)``, with ``c`` the object's
  centre of mass and ``r`` its largest radius from ``c``, so forces and torques share units;
* the hull of the union of all contacts' wrenches is taken with QHull;
* **epsilon** is the distance from the origin to the nearest hull facet (the smallest
  disturbance the grasp resists in every direction), -1 when the origin is outside the hull
  (no force closure); **volume** is the hull's volume.

The planner ranks grasps by GraspIt!'s energy ``-(30 volume + 100 epsilon)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import InputError

__all__ = ["FRICTION", "CONE_EDGES", "GraspQuality", "contact_wrenches", "grasp_quality",
           "object_frame", "grasp_energy"]

#: Coulomb friction coefficient GraspIt! uses between the hand and these objects
FRICTION = 0.4
#: edges of the linearised friction cone
CONE_EDGES = 8


@dataclass(frozen=True)
class GraspQuality:
    """Wrench-space quality of a grasp.

    Parameters
    ----------
    epsilon : float
        Radius of the largest origin-centred ball inside the wrench hull; -1 without force
        closure.
    volume : float
        Volume of the wrench hull (0 if it is degenerate).
    """

    epsilon: float
    volume: float

    @property
    def energy(self) -> float:
        """GraspIt!'s planner energy; lower is better."""
        return grasp_energy(self.epsilon, self.volume)

    @property
    def force_closure(self) -> bool:
        return self.epsilon > 0


def grasp_energy(epsilon: float, volume: float) -> float:
    """GraspIt!'s quality energy ``-(30 volume + 100 epsilon)``; lower is better."""
    return -(30.0 * volume + 100.0 * epsilon)


def object_frame(mesh):
    """Centre of mass and largest radius of an object, for scaling torques.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    center : (3,) float
        The centre of mass for a closed mesh; the area-weighted surface centroid otherwise
        (an open scan has no well-defined volume).
    radius : float
        Largest distance of a vertex from ``center``.
    """
    center = np.asarray(mesh.center_mass if mesh.is_volume else mesh.centroid, dtype=np.float64)
    radius = float(np.linalg.norm(mesh.vertices - center, axis=1).max())
    return center, radius


def _tangents(normals: np.ndarray):
    """Two unit tangents per normal, orthogonal to it and to each other."""
    seed = np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normals, seed)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def contact_wrenches(points, normals, center, radius: float, friction: float = FRICTION,
                     edges: int = CONE_EDGES) -> np.ndarray:
    """Wrenches of the friction-cone edges of point contacts.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions.
    normals : (n, 3) float
        Surface normals pointing out of the object; the contact pushes along ``-normal``.
    center : (3,) float
        Torque reference point (the object's centre of mass).
    radius : float
        Torque scale (the object's largest radius), metres.
    friction : float
        Coulomb coefficient.
    edges : int
        Cone edges per contact.

    Returns
    -------
    (n * edges, 6) float
        Force (3) and scaled torque (3) of each edge.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(points) != len(normals):
        raise InputError(f"need one normal per contact; got {len(points)} points and "
                         f"{len(normals)} normals")
    if not radius > 0:
        raise InputError(f"torque scale radius must be positive; got {radius}")
    if friction < 0 or edges < 3:
        raise InputError(f"need friction >= 0 and at least 3 cone edges; got {friction}, {edges}")
    if len(points) == 0:
        return np.zeros((0, 6))
    inward = -normals / np.linalg.norm(normals, axis=1, keepdims=True)
    t1, t2 = _tangents(inward)
    angle = 2.0 * np.pi * np.arange(edges) / edges
    forces = (inward[:, None, :]
              + friction * (np.cos(angle)[None, :, None] * t1[:, None, :]
                            + np.sin(angle)[None, :, None] * t2[:, None, :]))
    arms = np.broadcast_to((points - center)[:, None, :], forces.shape)
    torques = np.cross(arms, forces) / radius
    return np.concatenate([forces, torques], axis=2).reshape(-1, 6)


def grasp_quality(points, normals, center, radius: float, friction: float = FRICTION,
                  edges: int = CONE_EDGES) -> GraspQuality:
    """Epsilon and volume of a grasp's wrench space (Ferrari-Canny, as in GraspIt!).

    Parameters
    ----------
    points, normals, center, radius, friction, edges
        As in :func:`contact_wrenches`.

    Returns
    -------
    GraspQuality
        ``epsilon = -1`` and ``volume = 0`` when the wrenches do not span the 6-D wrench
        space (too few or degenerate contacts, e.g. two point contacts that cannot resist
        a torque about the line through them).

    Examples
    --------
    >>> import numpy as np
    >>> p = np.array([[1.0, 0, 0], [-1.0, 0, 0]])          # two opposite contacts on a sphere
    >>> grasp_quality(p, p, np.zeros(3), 1.0).epsilon
    -1.0
    """
    w = contact_wrenches(points, normals, center, radius, friction, edges)
    if len(w) < 7 or np.linalg.matrix_rank(w, tol=1e-9) < 6:
        return GraspQuality(-1.0, 0.0)
    try:
        # without pre-merging facets ("Q0") QHull is about twice as fast on these 6-D hulls;
        # contacts on flat, axis-aligned faces can make that fail on round-off, and then
        # joggling the input ("QJ", perturbations near 1e-11) always gives a hull
        hull = ConvexHull(w, qhull_options="Q0")
    except QhullError:
        try:
            hull = ConvexHull(w, qhull_options="QJ")
        except QhullError:
            return GraspQuality(-1.0, 0.0)
    # scipy's facet equations are n . x + b <= 0 inside, with unit n: -b is the origin's
    # distance to each facet, negative for facets the origin lies outside of
    distance = -hull.equations[:, -1]
    eps = float(distance.min())
    return GraspQuality(eps if eps > 0 else -1.0, float(hull.volume))
