"""Collision and contact between the hand's primitives and an object mesh (python-fcl).

GraspIt! decides when a moving link stops and where a grasp touches the object from
collision queries against the object's triangles; here python-fcl does the same against a
bounding-volume hierarchy (OBB/RSS tree) built **once per object** by
:class:`ObjectCollider`.  The hand's collision objects are built once too and only their
transforms change between queries, which keeps one query near 10 microseconds.

A link is *in contact* when it lies within the contact threshold (0.2 mm, GraspIt!'s
value) of the object; contacts are found by colliding copies of the primitives grown by the
threshold.  Each contact's normal is the link's surface normal there (reversed, so it points
out of the object): for a convex link touching a surface that is the common normal, it stays
right at the object's edges and corners and on scans with flipped or missing triangles, and
fcl's own contact normals between a primitive and a triangle soup are not reliable.

:meth:`ObjectCollider.clearance` gives a cheap lower bound on a link's distance to the object
(separating axes against the support of each body along a fixed set of directions), so
that the guarded motions of :mod:`visuotactile.hand.motion` can pass over steps that cannot
touch anything without querying fcl at each.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from ..errors import InputError
from .kinematics import BarrettHand

__all__ = ["CONTACT_THRESHOLD", "Contacts", "ObjectCollider", "segment_distances"]

#: distance below which a link touches the object (GraspIt!'s contact threshold), metres
CONTACT_THRESHOLD = 2e-4

#: contact points of one link closer than this stand for one point contact (metres): a patch
#: of touching triangles is one contact, as in GraspIt!, and the wrench hull stays small
#: enough for QHull to be quick.  (The grown primitive cuts a patch a few millimetres wide
#: even from a curved surface it merely touches: 2 sqrt(2 R t) for radius R, depth t.)
_MIN_SEPARATION = 0.01
#: most point contacts kept per link: the corners of a box's flat patch, the two ends of a
#: capsule's line of contact
_PATCH_POINTS = {"box": 4, "capsule": 2}
#: subdivisions of the icosphere whose vertices are the separating directions of
#: :meth:`ObjectCollider.clearance` (2: 162 directions, none more than about 9 degrees from
#: any unit vector); each body adds its own principal axes, which make a box's bound exact
_CLEARANCE_SUBDIVISIONS = 2
#: vertices per block when a body's support is computed (about 90 MB of products at a time)
_SUPPORT_BLOCK = 1 << 16
#: margin taken off every clearance bound, metres: fcl may call primitives this close (far
#: below the contact threshold) colliding
_CLEARANCE_MARGIN = 1e-6
#: links left by the bounding spheres from which a separating-axis bound is worth computing
#: before the exact queries (the queries of planning on a pear: 15 % less time in
#: links_collide from any value of 1 to 6, within 5 % of each other)
_PREFILTER = 3


@dataclass(frozen=True)
class Contacts:
    """Point contacts between the hand and an object.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions on the object surface (metres, the mesh's frame).
    normals : (n, 3) float
        Unit surface normals at the contacts, pointing out of the object (towards the hand).
    links : (n,) int
        Index into ``hand.LINK_NAMES`` of the link that makes each contact.
    """

    points: np.ndarray
    normals: np.ndarray
    links: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    @classmethod
    def empty(cls) -> "Contacts":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=int))


def _fcl_geometry(shape) -> fcl.CollisionGeometry:
    if shape.kind == "box":
        return fcl.Box(*shape.size)
    if shape.kind == "capsule":
        return fcl.Capsule(*shape.size)
    raise InputError(f"unknown primitive kind {shape.kind!r}; expected 'box' or 'capsule'")


def _bounding_radius(shape) -> float:
    if shape.kind == "box":
        return 0.5 * float(np.linalg.norm(shape.size))
    return shape.size[0] + 0.5 * shape.size[1]


def _as_mesh(mesh) -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"object must be a trimesh.Trimesh or a sequence of them; "
                         f"got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError("object mesh has 0 faces; need a surface to collide with")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError("object mesh has non-finite vertices")
    return mesh


def _as_bodies(mesh) -> list:
    if isinstance(mesh, trimesh.Trimesh):
        return [_as_mesh(mesh)]
    if isinstance(mesh, (list, tuple)) and len(mesh) > 0:
        return [_as_mesh(m) for m in mesh]
    raise InputError(f"object must be a trimesh.Trimesh or a non-empty sequence of them; "
                     f"got {type(mesh).__name__}")


@functools.lru_cache(maxsize=1)
def _directions() -> np.ndarray:
    """The shared separating directions of :meth:`ObjectCollider.clearance` (unit vectors),
    made once: a grasp benchmark builds colliders by the hundred."""
    directions = trimesh.creation.icosphere(subdivisions=_CLEARANCE_SUBDIVISIONS).vertices
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    directions.flags.writeable = False
    return directions


def _support(vertices: np.ndarray, directions: np.ndarray):
    """Separating directions of one body: the shared ones plus its principal axes, each with
    the body's support (largest extent) along it."""
    centred = vertices - vertices.mean(axis=0)
    # principal axes: for a box (a table slab) its face normals, which make its bound exact
    _, axes = np.linalg.eigh(centred.T @ centred)
    dirs = np.vstack([directions, axes.T, -axes.T])
    # in blocks, so a scan of millions of vertices needs no (V, K) array at once
    support = np.full(len(dirs), -np.inf)
    for start in range(0, len(vertices), _SUPPORT_BLOCK):
        block = vertices[start:start + _SUPPORT_BLOCK] @ dirs.T
        np.maximum(support, block.max(axis=0), out=support)
    return dirs, support


class ObjectCollider:
    """An object mesh ready for collision queries against the hand's links.

    Parameters
    ----------
    mesh : trimesh.Trimesh or sequence of trimesh.Trimesh
        The object, in the frame the hand poses are given in (need not be watertight); or
        several bodies the hand stops on alike (an object and its table), collided as one
        mesh.  Giving the bodies apart, not concatenated, keeps :meth:`clearance` tight.
    hand : BarrettHand, optional
        The hand whose primitives are queried; the default BH8-280 if omitted.
    threshold : float
        Contact threshold in metres.

    Notes
    -----
    A bounding-sphere test rejects links far from the object before fcl is called; in a
    typical grasp most queries end there.
    """

    def __init__(self, mesh, hand: BarrettHand | None = None,
                 threshold: float = CONTACT_THRESHOLD):
        bodies = _as_bodies(mesh)
        self.mesh = bodies[0] if len(bodies) == 1 else trimesh.util.concatenate(bodies)
        self.hand = hand if hand is not None else BarrettHand()
        self.threshold = float(threshold)
        vertices = np.ascontiguousarray(self.mesh.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(self.mesh.faces, dtype=np.int32)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(vertices), len(faces))
        bvh.addSubModel(vertices, faces)
        bvh.endModel()
        self._object = fcl.CollisionObject(bvh, fcl.Transform())
        lo, hi = self.mesh.bounds
        #: centre and radius of a sphere enclosing the object (broad phase)
        self.center = 0.5 * (lo + hi)
        self.radius = float(np.linalg.norm(vertices - self.center, axis=1).max())

        shapes = self.hand.link_shapes()
        grown = self.hand.link_shapes(inflate=self.threshold)
        self._links = [fcl.CollisionObject(_fcl_geometry(s), fcl.Transform()) for s in shapes]
        # the links' support functions for clearance(): half extents along the link's own
        # axes plus a radius (a box: its half sizes and 0; a capsule: half its segment
        # along z and its radius)
        self._link_half = np.array([0.5 * np.asarray(s.size) if s.kind == "box"
                                    else (0.0, 0.0, 0.5 * s.size[1]) for s in shapes])
        self._link_round = np.array([0.0 if s.kind == "box" else s.size[0] for s in shapes])
        supports = [_support(np.asarray(b.vertices, dtype=np.float64), _directions())
                    for b in bodies]
        # all bodies' directions stacked, each body's rows starting at _body_rows
        self._dirs = np.vstack([d for d, _ in supports])
        self._body_support = np.concatenate([h for _, h in supports])
        self._body_rows = np.cumsum([0] + [len(h) for _, h in supports[:-1]])
        self._grown = [fcl.CollisionObject(_fcl_geometry(s), fcl.Transform()) for s in grown]
        self._link_radius = np.array([_bounding_radius(s) for s in grown])
        self._request = fcl.CollisionRequest()
        self._contact_request = fcl.CollisionRequest(num_max_contacts=256, enable_contact=True)
        #: number of narrow-phase (fcl) queries made, for profiling
        self.n_queries = 0
        self._aabb = None

    # ------------------------------------------------------------------ queries
    def surface_distance(self, points) -> np.ndarray:
        """Distance from each point to the object's surface (unsigned, exact), metres.

        libigl's AABB tree of the triangles is built on first use and kept (some 30 ms
        on a 16k-face scan); a query of a move's few contacts then takes about 0.1 ms,
        against some 7 ms for trimesh's ``closest_point``, which searches its candidate
        triangles afresh every call.

        Parameters
        ----------
        points : (P, 3) float
            In the object's frame.

        Returns
        -------
        (P,) float
        """
        import igl  # imported here: a collider without this query does not need libigl

        q = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        if len(q) == 0:
            return np.zeros(0)
        if self._aabb is None:
            V = np.ascontiguousarray(self.mesh.vertices, dtype=np.float64)
            F = np.ascontiguousarray(self.mesh.faces, dtype=np.int64)
            tree = igl.AABB()
            tree.init(V, F)
            self._aabb = (tree, V, F)
        tree, V, F = self._aabb
        squared, _, _ = tree.squared_distance(V, F, q)
        return np.sqrt(np.maximum(np.asarray(squared), 0.0))

    def near(self, link: int, pose: np.ndarray) -> bool:
        """Whether a link's bounding sphere reaches the object's (cheap broad phase)."""
        d = pose[:3, 3] - self.center
        r = self.radius + self._link_radius[link]
        return float(d @ d) <= r * r

    def clearance(self, links, poses: np.ndarray) -> np.ndarray:
        """Lower bounds on the distances from links to the object, metres.

        Each bound is a separating-axis bound: along a unit direction n, the link lies at
        least ``min(n . link) - max(n . body)`` from a body, for the best of the shared
        directions and the body's principal axes, and the nearest body counts.  It is 0
        wherever no direction separates the link from a body's convex hull (a finger inside
        a handle), and nearly the true distance to a convex body.  Some 20 microseconds for
        a hand's links, against some 300 for one of fcl's exact distance queries.

        Parameters
        ----------
        links : sequence of int
            Indices into ``hand.LINK_NAMES``.
        poses : (len(links), 4, 4) float
            Their poses, in the mesh frame.

        Returns
        -------
        (len(links),) float
            Never more than the true distance, never negative.
        """
        links = np.asarray(links, dtype=int)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        centres, rotations = poses[:, :3, 3], poses[:, :3, :3]
        # a link's support along n: the sum over its axes of half extent * |n . axis|
        along = np.abs(self._dirs @ rotations)                       # (L, K, 3)
        reach = (along @ self._link_half[links][:, :, None])[..., 0]
        lower = centres @ self._dirs.T - reach - self._link_round[links][:, None]
        lower -= self._body_support
        # the best direction for each body, the nearest body
        gap = np.maximum.reduceat(lower, self._body_rows, axis=1).min(axis=1)
        return np.maximum(gap - _CLEARANCE_MARGIN, 0.0)

    def link_collides(self, link: int, pose: np.ndarray) -> bool:
        """Whether one link, at ``pose`` (4x4, mesh frame), intersects the object."""
        if not self.near(link, pose):
            return False
        return self._narrow(link, pose)

    def links_collide(self, links, poses: np.ndarray, first: bool = False) -> np.ndarray:
        """Which of several links intersect the object (the broad phase for all at once).

        Parameters
        ----------
        links : sequence of int
        poses : (len(links), 4, 4) float
            In the mesh frame.
        first : bool
            Stop at the first link that collides (the rest come back False).

        Returns
        -------
        (len(links),) bool
        """
        links = np.asarray(links, dtype=int)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        d = poses[:, :3, 3] - self.center
        reach = self.radius + self._link_radius[links]
        out = np.zeros(len(links), dtype=bool)
        near = np.flatnonzero(np.einsum("ij,ij->i", d, d) <= reach * reach)
        if len(near) >= _PREFILTER:
            # a link that a separating axis keeps off the object cannot collide: one
            # vectorised bound for all of them spares most of fcl's exact queries
            near = near[self.clearance(links[near], poses[near]) <= 0.0]
        for k in near:
            out[k] = self._narrow(int(links[k]), poses[k])
            if first and out[k]:
                break
        return out

    def _narrow(self, link: int, pose: np.ndarray) -> bool:
        obj = self._links[link]
        obj.setRotation(pose[:3, :3])
        obj.setTranslation(pose[:3, 3])
        self.n_queries += 1
        return fcl.collide(obj, self._object, self._request, fcl.CollisionResult()) > 0

    def collisions(self, poses: np.ndarray, links=None) -> np.ndarray:
        """Which links intersect the object.

        Parameters
        ----------
        poses : (9, 4, 4) float
            Link poses from :meth:`BarrettHand.link_poses`, in the mesh frame.
        links : sequence of int, optional
            Links to test (all if omitted).

        Returns
        -------
        (len(links),) bool
        """
        links = np.arange(len(self._links)) if links is None else np.asarray(links, dtype=int)
        return self.links_collide(links, np.asarray(poses)[links])

    def any_collision(self, poses: np.ndarray, links=None) -> bool:
        """Whether any of ``links`` intersects the object (stops at the first hit)."""
        links = np.arange(len(self._links)) if links is None else np.asarray(links, dtype=int)
        return bool(self.links_collide(links, np.asarray(poses)[links], first=True).any())

    def contacts(self, poses: np.ndarray, links=None) -> Contacts:
        """Point contacts of the links lying within the contact threshold of the object.

        Parameters
        ----------
        poses : (9, 4, 4) float
            Link poses in the mesh frame.
        links : sequence of int, optional
            Links to test (all if omitted).

        Returns
        -------
        Contacts
            A link's patch of contact is represented by its centroid if it is smaller
            than 1 cm, otherwise by up to 4 (box) or 2 (capsule) extreme points.
        """
        links = np.arange(len(self._grown)) if links is None else np.asarray(links, dtype=int)
        poses = np.asarray(poses, dtype=np.float64)
        near = [int(i) for i in links if self.near(int(i), poses[i])]
        if len(near) >= _PREFILTER:
            # a link the separating-axis bound keeps farther than the threshold has no
            # contact: fcl's contact queries, the dearest of all, only for the others
            near = [i for i, gap in zip(near, self.clearance(near, poses[near]))
                    if gap <= self.threshold]
        shapes = self.hand.link_shapes(inflate=self.threshold)
        pts, nrm, idx = [], [], []
        for i in near:
            pose = poses[i]
            obj = self._grown[i]
            obj.setRotation(pose[:3, :3])
            obj.setTranslation(pose[:3, 3])
            result = fcl.CollisionResult()
            self.n_queries += 1
            if fcl.collide(obj, self._object, self._contact_request, result) == 0:
                continue
            p = np.array([c.pos for c in result.contacts])
            p = _patch_corners(p, _PATCH_POINTS[shapes[i].kind])
            pts.append(p)
            nrm.append(-_link_normals(shapes[i], pose, p))
            idx.append(np.full(len(p), i))
        if not pts:
            return Contacts.empty()
        return Contacts(np.vstack(pts), np.vstack(nrm), np.concatenate(idx))


def _link_normals(shape, pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Outward unit normals of a link's surface at (or next to) ``points``.

    Where a convex link touches an object, the link's normal is the contact normal, also at
    an object's edge or corner, where the triangles' normals are no guide.
    """
    centre, R = pose[:3, 3], pose[:3, :3]
    local = (points - centre) @ R
    if shape.kind == "box":
        half = 0.5 * np.asarray(shape.size)
        # the face the point is nearest to, relative to the box's half extents
        k = np.argmax(np.abs(local) / half, axis=1)
        n_local = np.zeros_like(local)
        n_local[np.arange(len(local)), k] = np.sign(local[np.arange(len(local)), k])
    else:
        half = 0.5 * shape.size[1]
        axis_point = np.zeros_like(local)
        axis_point[:, 2] = np.clip(local[:, 2], -half, half)
        n_local = local - axis_point
    n = n_local @ R.T
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _patch_corners(points: np.ndarray, k: int) -> np.ndarray:
    """A few point contacts standing for one link's patch of contact.

    A patch narrower than ``_MIN_SEPARATION`` (1 cm) is one contact at its centroid; of a wider one,
    up to ``k`` points at least that far apart are kept by farthest-point sampling.  Over a
    flat patch a contact's wrench is affine in its position, so the patch's extreme points
    span the wrenches of all of it: this keeps the wrench hull small without shrinking it.
    """
    centroid = points.mean(axis=0)
    first = int(np.argmax(np.linalg.norm(points - centroid, axis=1)))
    dist = np.linalg.norm(points - points[first], axis=1)
    if dist.max() < _MIN_SEPARATION:
        return centroid[None]
    chosen = [first]
    while len(chosen) < k:
        nxt = int(np.argmax(dist))
        if dist[nxt] < _MIN_SEPARATION:
            break
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return points[chosen]


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Shortest distances between pairs of line segments ``p0-p1`` and ``q0-q1``.

    Hand-written (Ericson, "Real-Time Collision Detection", 2005, section 5.1.9) because the
    finger-against-finger test needs a dozen capsule pairs per closing step and one
    vectorised call is far cheaper than a dozen fcl calls.

    Parameters
    ----------
    p0, p1, q0, q1 : (n, 3) float
        Segment end points.

    Returns
    -------
    (n,) float
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    eps = 1e-15
    # closest parameter on the first segment's line, clamped; parallel segments take s = 0
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.maximum(denom, eps), 0.0, 1.0), 0.0)
    t = (b * s + f) / np.maximum(e, eps)
    # re-clamp t, then recompute s for the clamped t
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_clamped, np.clip((b * t_clamped - c) / np.maximum(a, eps), 0.0, 1.0), s)
    t = t_clamped
    diff = (p0 + s[:, None] * d1) - (q0 + t[:, None] * d2)
    return np.linalg.norm(diff, axis=1)
