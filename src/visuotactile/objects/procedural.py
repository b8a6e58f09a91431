"""Procedural household-like objects, for training beyond a fixed mesh set.

The paper trained on 608 meshes of the Grasp and YCB sets (Watkins-Valls et al. 2019,
Section V); this generator makes an unlimited supply of objects of the same kinds and
sizes (3 to 30 cm along their longest side, like YCB): boxes, cans, balls, cones, tori,
superquadrics, and revolved profiles -- bottles, cups, mugs (a cup with a handle), bowls
and vases.  Cups, mugs, bowls and vases are open and hollow like real ones.

Every mesh is one closed, watertight surface with outward normals, so that generalised
winding numbers (and any inside test) see a solid: hollow objects are solids of revolution
of the *wall's* cross-section (a closed profile from the axis under the base, out along
the outside, over the rim and back down the inside to the axis), not open single
surfaces; a mug's handle is a swept tube fused to the cup by a boolean union (manifold3d).
Meshes stay light (at most about 10,000 triangles): the dataset builder ray-casts and
voxelises thousands of views of each.

Frame: objects stand upright (axis of revolution along +z, openings facing +z) with their
bounding-box centre at the origin, in metres.

Examples
--------
>>> name, mesh = procedural_object(7)
>>> name.startswith("procedural_0007_"), mesh.is_watertight
(True, True)
"""
from __future__ import annotations

import numpy as np
import trimesh

from ..errors import InputError

__all__ = ["CATEGORIES", "SIZE_RANGES", "check_categories", "procedural_object",
           "procedural_objects"]

#: longest side (metres) of each category, within the YCB range of 3 to 30 cm
SIZE_RANGES = {
    "box": (0.03, 0.30),
    "can": (0.05, 0.25),
    "ball": (0.03, 0.15),
    "cone": (0.05, 0.25),
    "torus": (0.05, 0.25),
    "superquadric": (0.04, 0.25),
    "bottle": (0.12, 0.30),
    "cup": (0.06, 0.15),
    "mug": (0.08, 0.15),
    "bowl": (0.10, 0.28),
    "vase": (0.10, 0.30),
}
#: the object categories, in the order they are cycled through
CATEGORIES = tuple(SIZE_RANGES)

_SECTIONS = 64  # segments around an axis of revolution


# ------------------------------------------------------------------------ building blocks

def _revolve(profile) -> trimesh.Trimesh:
    """Solid of revolution about z of a closed (r, z) profile running from axis to axis."""
    mesh = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=_SECTIONS)
    if mesh.volume < 0:  # a clockwise profile revolves to inward normals
        mesh.invert()
    return mesh


def _offset_inward(curve: np.ndarray, thickness: float) -> np.ndarray:
    """Offset an (r, z) polyline by ``thickness`` to its left, with mitred corners.

    The left of a curve running from the axis under the base up to the rim is the inside
    of the vessel, so this is the inner surface of a wall of constant thickness.  The
    mitre (offsetting each vertex along the bisector by thickness / cos(half the turn))
    keeps the thickness exact on both segments of a corner.  Hand-written: the polygon
    offsetting of shapely is not a dependency of the project.
    """
    seg = np.diff(curve, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    normals = np.stack([-seg[:, 1], seg[:, 0]], axis=1)  # left normal of each segment
    n_prev = np.vstack([normals[:1], normals])  # per vertex: segment before and after
    n_next = np.vstack([normals, normals[-1:]])
    bisector = n_prev + n_next
    bisector /= np.linalg.norm(bisector, axis=1, keepdims=True)
    miter = thickness / np.sum(bisector * n_next, axis=1)
    inner = curve + bisector * miter[:, None]
    inner[:, 0] = np.maximum(inner[:, 0], 0.0)
    return inner


def _hollow(outer: np.ndarray, wall: float) -> trimesh.Trimesh:
    """An open vessel: the solid of revolution of a wall of thickness ``wall``.

    ``outer`` runs from the axis under the base, (0, 0), to the rim.
    """
    inner = _offset_inward(outer, wall)
    return _revolve(np.vstack([outer, inner[::-1]]))


def _tube(path: np.ndarray, radius: float, sections: int = 16) -> trimesh.Trimesh:
    """A closed tube of circular section swept along a path in the x-z plane.

    Hand-written rather than ``trimesh.creation.sweep_polygon``, which needs shapely;
    for a planar path the frame is simply (normal in the plane, y).
    """
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    binormal = np.array([0.0, 1.0, 0.0])
    normal = np.cross(binormal, tangent)
    phi = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    rings = (path[:, None, :]
             + radius * (np.cos(phi)[None, :, None] * normal[:, None, :]
                         + np.sin(phi)[None, :, None] * binormal[None, None, :]))
    n = len(path)
    vertices = np.vstack([rings.reshape(-1, 3), path[0], path[-1]])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(sections), indexing="ij")
    a = i * sections + j
    b = i * sections + (j + 1) % sections
    faces = [np.stack([a, b, b + sections], -1).reshape(-1, 3),
             np.stack([a, b + sections, a + sections], -1).reshape(-1, 3)]
    start, end, ring = n * sections, n * sections + 1, np.arange(sections)
    faces.append(np.stack([np.full(sections, start), (ring + 1) % sections, ring], -1))
    last = (n - 1) * sections
    faces.append(np.stack([np.full(sections, end), last + ring, last + (ring + 1) % sections], -1))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _radius_at(outer: np.ndarray, z: float) -> float:
    """Outer radius of a vessel's profile at height z (on its side wall)."""
    side = outer[outer[:, 0] > 0.5 * outer[:, 0].max()]  # the wall, not the base
    return float(np.interp(z, side[:, 1], side[:, 0]))


def _handle(outer: np.ndarray, wall: float, height: float, rng) -> trimesh.Trimesh:
    """A D-shaped handle for a vessel of profile ``outer``, its ends buried in the wall.

    The path runs straight out of the wall at the top attachment, round a half circle and
    straight back in at the bottom one.  Its ends stop inside the wall (short of the inner
    surface by more than the tube's slope allowance), so the end caps never show inside
    the vessel once the union removes the buried parts.
    """
    z_top, z_bot = height * rng.uniform(0.72, 0.85), height * rng.uniform(0.15, 0.3)
    tube_radius = min(rng.uniform(0.004, 0.007), 0.22 * (z_top - z_bot))
    rho = (z_top - z_bot) / 2
    r_top, r_bot = _radius_at(outer, z_top), _radius_at(outer, z_bot)
    x_out = max(r_top, r_bot) + rng.uniform(0.2, 0.5) * rho
    phi = np.linspace(np.pi / 2, -np.pi / 2, 25)
    arc = np.stack([x_out + rho * np.cos(phi), np.zeros_like(phi),
                    (z_top + z_bot) / 2 + rho * np.sin(phi)], axis=1)
    stub_top = np.linspace([r_top - 0.4 * wall, 0, z_top], [x_out, 0, z_top], 5)[:-1]
    stub_bot = np.linspace([x_out, 0, z_bot], [r_bot - 0.4 * wall, 0, z_bot], 5)[1:]
    return _tube(np.vstack([stub_top, arc, stub_bot]), tube_radius)


def _wall(rng, size: float) -> float:
    """Wall thickness of a vessel of longest side ``size``: 2.5 to 8 mm."""
    return float(np.clip(rng.uniform(0.025, 0.04) * size, 0.0025, 0.008))


# ------------------------------------------------------------------------ categories

def _box(rng, size):
    sides = size * np.array([1.0, *rng.uniform(0.2, 1.0, size=2)])
    return trimesh.creation.box(extents=rng.permutation(np.maximum(sides, 0.005)))


def _can(rng, size):
    aspect = rng.uniform(0.3, 2.5)  # height / diameter
    radius, height = (size / 2, size * aspect) if aspect < 1 else (size / (2 * aspect), size)
    bevel = 0.04 * radius
    return _revolve([[0, 0], [radius - bevel, 0], [radius, bevel], [radius, height - bevel],
                     [radius - bevel, height], [0, height]])


def _ball(rng, size):
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale(size / 2 * np.array([1.0, *rng.uniform(0.8, 1.0, size=2)]))
    return mesh


def _cone(rng, size):
    radius, height = size / 2 * rng.uniform(0.4, 1.0), size * rng.uniform(0.5, 1.0)
    top = radius * rng.uniform(0.2, 0.6) if rng.uniform() < 0.5 else 0.0
    return _revolve([[0, 0], [radius, 0], [top, height], [0, height]])


def _torus(rng, size):
    ratio = rng.uniform(0.15, 0.6)  # tube radius / ring radius
    major = size / (2 * (1 + ratio))
    return trimesh.creation.torus(major_radius=major, minor_radius=ratio * major,
                                  major_sections=48, minor_sections=20)


def _superquadric(rng, size):
    """Barr's superquadric (Barr 1981, "Superquadrics and angle-preserving transformations").

    The surface F(x) = ((|x|/a)^(2/e2) + (|y|/b)^(2/e2))^(e2/e1) + (|z|/c)^(2/e1) = 1 is
    star-shaped and F is homogeneous of degree 2/e1, so each vertex u of a unit sphere maps
    to the surface at u * F(u)^(-e1/2): the sphere's closed, outward triangulation carries
    over unchanged.
    """
    a, b, c = size / 2 * np.array([1.0, *rng.uniform(0.4, 1.0, size=2)])
    e1, e2 = rng.uniform(0.25, 1.6, size=2)
    sphere = trimesh.creation.icosphere(subdivisions=4)
    x, y, z = np.abs(sphere.vertices).T
    f = ((x / a) ** (2 / e2) + (y / b) ** (2 / e2)) ** (e2 / e1) + (z / c) ** (2 / e1)
    return trimesh.Trimesh(sphere.vertices * (f ** (-e1 / 2))[:, None], sphere.faces,
                           process=False)


def _bottle(rng, size):
    height = size
    radius = height * rng.uniform(0.12, 0.25)
    neck = radius * rng.uniform(0.25, 0.45)
    body, shoulder = height * rng.uniform(0.45, 0.62), height * rng.uniform(0.1, 0.2)
    cap_height, cap = height * rng.uniform(0.04, 0.08), neck * 1.15
    s = np.linspace(0.0, 1.0, 12)
    shoulder_curve = np.stack([radius - (radius - neck) * (1 - np.cos(np.pi * s)) / 2,
                               body + shoulder * s], axis=1)
    bevel = 0.05 * radius
    profile = np.vstack([[[0, 0], [radius - bevel, 0], [radius, bevel]], shoulder_curve,
                         [[neck, height - cap_height], [cap, height - cap_height],
                          [cap, height], [0, height]]])
    return _revolve(profile)


def _cup_profile(rng, height, radius, taper=(0.7, 1.0)):
    """Outer (r, z) profile of a cup: a flat base, a rounded foot edge, a straight side."""
    bottom = radius * rng.uniform(*taper)
    foot = min(0.1 * bottom, 0.004)  # a rounded foot edge
    return np.array([[0, 0], [bottom - foot, 0], [bottom, foot], [radius, height]])


def _cup(rng, size):
    aspect = rng.uniform(0.7, 1.6)  # height / rim diameter
    radius, height = (size / 2, size * aspect) if aspect < 1 else (size / (2 * aspect), size)
    return _hollow(_cup_profile(rng, height, radius), _wall(rng, size))


def _mug(rng, size):
    # the body takes about three quarters of the longest side, the handle the rest
    height = size * rng.uniform(0.65, 0.8)
    radius = height / 2 * rng.uniform(0.75, 1.0)
    outer = _cup_profile(rng, height, radius, taper=(0.9, 1.0))  # mugs are nearly straight
    wall = max(_wall(rng, size), 0.004)
    body = _hollow(outer, wall)
    return trimesh.boolean.union([body, _handle(outer, wall, height, rng)], engine="manifold")


def _bowl(rng, size):
    radius = size / 2
    depth = radius * rng.uniform(0.35, 0.8)
    exponent = rng.uniform(0.6, 1.0)  # < 1 flattens the bottom
    theta = np.linspace(0.0, np.pi / 2, 24)
    outer = np.stack([radius * np.sin(theta) ** exponent, depth * (1 - np.cos(theta))], axis=1)
    return _hollow(outer, _wall(rng, size))


def _vase(rng, size):
    height = size
    radius = height * rng.uniform(0.15, 0.3)
    z = np.linspace(0.0, height, 28)
    bulge, turns, phase = rng.uniform(0.15, 0.35), rng.uniform(0.5, 1.25), rng.uniform(0, np.pi)
    r = radius * (1 + bulge * np.sin(2 * np.pi * turns * z / height + phase))
    outer = np.vstack([[0, 0], np.stack([r, z], axis=1)])
    return _hollow(outer, min(_wall(rng, size), 0.12 * r.min()))


_BUILDERS = {"box": _box, "can": _can, "ball": _ball, "cone": _cone, "torus": _torus,
             "superquadric": _superquadric, "bottle": _bottle, "cup": _cup, "mug": _mug,
             "bowl": _bowl, "vase": _vase}


# ------------------------------------------------------------------------ public

def check_categories(categories) -> tuple:
    """The procedural categories asked for, checked, in :data:`CATEGORIES` order.

    Parameters
    ----------
    categories : str or sequence of str or None
        Category names (a comma-separated string is split), or None for all of them.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> check_categories("can,box")
    ('box', 'can')
    """
    if categories is None:
        return CATEGORIES
    names = categories.split(",") if isinstance(categories, str) else list(categories)
    names = {str(n).strip() for n in names if str(n).strip()}
    unknown = sorted(names - set(CATEGORIES))
    if unknown or not names:
        raise InputError(f"unknown procedural categories {unknown or '(none given)'}; expected "
                         f"some of {', '.join(CATEGORIES)}")
    return tuple(c for c in CATEGORIES if c in names)


def procedural_object(index: int, seed: int = 0, categories=None) -> tuple[str, trimesh.Trimesh]:
    """Object ``index`` of the procedural set drawn with ``seed``.

    Each run of ``len(categories)`` consecutive indices holds one object of every
    category, in an order shuffled by the seed; the object's longest side is drawn
    uniformly in its category's :data:`SIZE_RANGES` and its shape parameters at random.

    Parameters
    ----------
    index : int
        Position in the set (>= 0).
    seed : int
        Seed of the set; the same (index, seed) always gives the same mesh.
    categories : sequence of str, optional
        Draw from these categories only (:func:`check_categories`); all of
        :data:`CATEGORIES` by default. A set of fewer categories is a different set: its
        object ``index`` is drawn anew.

    Returns
    -------
    name : str
        ``"procedural_0007_mug"``: index and category.
    mesh : trimesh.Trimesh
        Watertight, outward normals, finite, upright along +z, bounding-box centre at
        the origin, metres.
    """
    index = int(index)
    if index < 0:
        raise InputError(f"procedural object index must be >= 0; got {index}")
    names = check_categories(categories)
    cycle, position = divmod(index, len(names))
    order = np.random.default_rng([seed, cycle, 0]).permutation(len(names))
    category = names[order[position]]
    # the full set keeps the draws it always had; a subset draws its own
    extra = [] if names == CATEGORIES else [CATEGORIES.index(c) + 2 for c in names]
    rng = np.random.default_rng([seed, index, 1, *extra])
    size = rng.uniform(*SIZE_RANGES[category])
    mesh = _BUILDERS[category](rng, size)
    # the parts of a category only roughly add up to the drawn size; make it exact
    mesh.apply_scale(size / mesh.extents.max())
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    name = f"procedural_{index:04d}_{category}"
    mesh.metadata.update(name=name, category=category)
    return name, mesh


def procedural_objects(n: int, seed: int = 0, categories=None) -> list[tuple[str, trimesh.Trimesh]]:
    """The first ``n`` objects of the procedural set.

    Parameters
    ----------
    n : int
        Number of objects.
    seed : int
    categories : sequence of str, optional
        As for :func:`procedural_object`.

    Returns
    -------
    list of (name, trimesh.Trimesh)
        ``procedural_objects(n, seed)[i] == procedural_object(i, seed)``.
    """
    if n < 1:
        raise InputError(f"number of procedural objects must be at least 1; got {n}")
    names = check_categories(categories)
    return [procedural_object(i, seed, names) for i in range(n)]
