"""The geometric-shapes set: objects whose back cannot be told from their front.

Watkins-Valls, Varley and Allen 2019 (Section IV, "Completion of Simulated Geometric
Shapes") first tested visuo-tactile completion on "a simulated dataset of geometric shapes
where the front and back were composed of two differing shapes": depth alone cannot say
what the occluded back is, touch can.  The paper does not list its shapes; this module
builds a set with that property.

Construction
------------
Every object is a *front half* and a *back half* joined at a seam.  Both halves grow out
of the same cross-section at the seam, a rectangle or an ellipse, and narrow (or keep
their width) away from it:

================  ==========================  ===================================
profile           rectangular section          elliptical section
================  ==========================  ===================================
straight          box                          cylinder
to a point        pyramid                      cone
to a smaller one  frustum                      truncated_cone
rounded           dome (rounded pyramid)       dome (half ellipsoid)
to a ridge        wedge                        wedge (chisel)
rounded ridge     vault (half cylinder)        vault
================  ==========================  ===================================

The front and back of one object are always different kinds with independent depths.
Since no half is wider than the seam section, seen from the front every object of a
section family has the same silhouette, and the visible front surface says nothing about
the back.

Frame (the canonical frame of every shape): the seam is the plane z = 0, the front half
lies at z < 0 and the back half at z > 0, and the section is centred on the z axis.  A
camera looking along +z at an object placed on its optical axis (the orientation
(0, 0, 0) of :func:`visuotactile.sensing.camera.object_pose`) sees the front.  Note that
the origin is on the seam, not at the bounding-box centre.

Meshes: each half is convex and its widest section is the seam, so the union of the two
halves is itself convex (a segment between the halves crosses the seam inside the
common section).  The mesh is therefore built as the convex hull of points sampled on
both halves: one closed, watertight surface with outward normals, no internal seam faces
and no boolean operation that could fail.

Two variants
------------
``"hypotheses"`` (the default of the experiment) is the paper's task as it describes it: the
network "decide[s] between multiple object geometry hypotheses".  Every object has the
same square or circular seam section, 15 cm across; each half is 3 or 5 cm deep; tapers are
0.5; where both halves have a ridge (wedge, vault) they are parallel or crossed.  That makes
256 distinct objects (:func:`hypothesis_shapes`), listed once each in a seeded order, so no
object is in two splits and a held-out object is an unseen *combination* of a front and a
back that training showed with other partners.

``"continuous"`` draws every size at random (section widths and the total depth in [5, 25]
cm, tapers in [0.3, 0.7], ridges either way): no two objects are alike, and the back must be
measured from the touches, not just recognised.  It is the harder set; the experiment runs
on it with ``--variant continuous``.
"""
from __future__ import annotations

import numpy as np
import trimesh

from ..errors import InputError

__all__ = [
    "VARIANTS",
    "check_variant",
    "HYPOTHESIS_WIDTH",
    "HYPOTHESIS_DEPTHS",
    "hypothesis_shapes",
    "SECTIONS",
    "PRIMITIVES",
    "SIZE_RANGE",
    "MAX_VIEW_TILT",
    "SHAPES_VIEW_ORIENTATIONS",
    "two_part_shape",
    "geometric_shape",
    "geometric_shapes",
    "shape_pairs",
    "shape_views",
]

#: the two sets (module docstring)
VARIANTS = ("hypotheses", "continuous")
#: seam width and the choice of half depths of the "hypotheses" variant, metres
HYPOTHESIS_WIDTH = 0.15
HYPOTHESIS_DEPTHS = (0.03, 0.05)

#: seam cross-sections
SECTIONS = ("rect", "round")
#: primitive names of each section, mapped to the profile they share
PRIMITIVES = {
    "rect": {"box": "straight", "pyramid": "point", "frustum": "taper", "dome": "rounded",
             "wedge": "ridge", "vault": "rounded_ridge"},
    "round": {"cylinder": "straight", "cone": "point", "truncated_cone": "taper",
              "dome": "rounded", "wedge": "ridge", "vault": "rounded_ridge"},
}
#: range of the section widths and of the total depth (front + back), metres
SIZE_RANGE = (0.05, 0.25)

#: largest tilt (radians) of the shape's z axis away from the optical axis in the shape
#: views.  A side of the back half parallel to z (a box or cylinder back) turns towards a
#: camera at distance D once the tilt exceeds asin(half_width / D); for the smallest
#: shapes (half width 2.5 cm at D = 1 m) that is 0.025 rad, so views keep below it and
#: the depth image shows the front half only.
MAX_VIEW_TILT = 0.02

_RING_SAMPLES = 12  # sections sampled along a rounded half
_SECTION_SAMPLES = 48  # vertices of an elliptical section


def _profile(kind: str, taper: float):
    """Scale factors (u, sx, sy) of the section at fractional depth u of a half."""
    if kind == "straight":
        return np.array([[0.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    if kind == "point":
        return np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    if kind == "taper":
        return np.array([[0.0, 1.0, 1.0], [1.0, taper, taper]])
    if kind == "ridge":
        return np.array([[0.0, 1.0, 1.0], [1.0, 1.0, 0.0]])
    theta = np.linspace(0.0, np.pi / 2, _RING_SAMPLES)
    u, s = np.sin(theta), np.cos(theta)
    if kind == "rounded":
        return np.stack([u, s, s], axis=1)
    if kind == "rounded_ridge":
        return np.stack([u, np.ones_like(s), s], axis=1)
    raise AssertionError(kind)


def _section(section: str) -> np.ndarray:
    if section == "rect":
        return np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    t = np.linspace(0.0, 2 * np.pi, _SECTION_SAMPLES, endpoint=False)
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def _half_points(section, primitive, half_widths, depth, sign, taper, ridge_along_y):
    profile = _profile(PRIMITIVES[section][primitive], taper)
    if ridge_along_y:
        profile = profile[:, [0, 2, 1]]
    unit = _section(section) * np.asarray(half_widths)
    rings = [np.column_stack([unit[:, 0] * sx, unit[:, 1] * sy,
                              np.full(len(unit), sign * u * depth)])
             for u, sx, sy in profile]
    return np.concatenate(rings)


def two_part_shape(section: str, front: str, back: str, width: float, height: float,
                   front_depth: float, back_depth: float, taper: float = 0.5,
                   front_ridge_along_y: bool = False,
                   back_ridge_along_y: bool = False) -> trimesh.Trimesh:
    """One object of the geometric-shapes set, from explicit parameters.

    Parameters
    ----------
    section : {"rect", "round"}
        Cross-section at the seam.
    front, back : str
        Primitives of the two halves, from ``PRIMITIVES[section]`` (e.g. ``"box"`` and
        ``"pyramid"`` for ``"rect"``, ``"cylinder"`` and ``"cone"`` for ``"round"``).
    width, height : float
        Size of the seam section along x and y, metres (full widths, not half).
    front_depth, back_depth : float
        How far each half reaches from the seam along -z (front) and +z (back), metres.
    taper : float
        Scale of the far section of a frustum or truncated cone, in (0, 1).
    front_ridge_along_y, back_ridge_along_y : bool
        Turn the ridge of a wedge or vault from the x axis to the y axis.

    Returns
    -------
    trimesh.Trimesh
        Watertight and convex, in the canonical frame (seam at z = 0, front at z < 0).
    """
    if section not in PRIMITIVES:
        raise InputError(f"unknown section {section!r}; expected one of {', '.join(SECTIONS)}")
    for role, name in (("front", front), ("back", back)):
        if name not in PRIMITIVES[section]:
            raise InputError(f"unknown {role} primitive {name!r} for a {section} section; "
                             f"expected one of {', '.join(PRIMITIVES[section])}")
    sizes = np.array([width, height, front_depth, back_depth], dtype=np.float64)
    if not (np.isfinite(sizes).all() and (sizes > 0).all()):
        raise InputError(f"shape sizes must be positive; got width={width}, height={height}, "
                         f"front_depth={front_depth}, back_depth={back_depth}")
    if not 0.0 < taper < 1.0:
        raise InputError(f"taper must lie in (0, 1); got {taper}")
    half = (width / 2.0, height / 2.0)
    points = np.concatenate([
        _half_points(section, front, half, front_depth, -1.0, taper, front_ridge_along_y),
        _half_points(section, back, half, back_depth, +1.0, taper, back_ridge_along_y),
    ])
    mesh = trimesh.convex.convex_hull(points)
    mesh.metadata.update(section=section, front=front, back=back)
    return mesh


def shape_pairs() -> list[tuple[str, str, str]]:
    """Every (section, front, back) combination of the set, front and back different.

    Returns
    -------
    list of (section, front, back)
        60 combinations, in a fixed order.
    """
    return [(s, f, b) for s in SECTIONS for f in PRIMITIVES[s] for b in PRIMITIVES[s] if f != b]


def check_variant(variant: str) -> str:
    """Return ``variant`` if it names a set of :data:`VARIANTS`, else raise InputError."""
    if variant not in VARIANTS:
        raise InputError(f"unknown shapes variant {variant!r}; expected one of "
                         f"{', '.join(VARIANTS)}")
    return variant


def hypothesis_shapes() -> list[dict]:
    """Every object of the ``"hypotheses"`` variant, as keyword arguments of
    :func:`two_part_shape`, in a fixed order.

    Sections are square or circular and views turn the object about the optical axis, so
    only the *relative* direction of two ridges tells objects apart; one ridge alone is kept
    along x.

    Returns
    -------
    list of dict
        256 parameter sets.
    """
    ridged = {"ridge", "rounded_ridge"}
    out = []
    for section, front, back in shape_pairs():
        both = (PRIMITIVES[section][front] in ridged and PRIMITIVES[section][back] in ridged)
        for front_depth in HYPOTHESIS_DEPTHS:
            for back_depth in HYPOTHESIS_DEPTHS:
                for crossed in ((False, True) if both else (False,)):
                    out.append(dict(section=section, front=front, back=back,
                                    width=HYPOTHESIS_WIDTH, height=HYPOTHESIS_WIDTH,
                                    front_depth=front_depth, back_depth=back_depth,
                                    taper=0.5, back_ridge_along_y=crossed))
    return out


def geometric_shape(index: int, seed: int = 0,
                    variant: str = "continuous") -> tuple[str, trimesh.Trimesh]:
    """Object ``index`` of the geometric-shapes set drawn with ``seed``.

    ``variant="hypotheses"``: object ``index`` of :func:`hypothesis_shapes` in an order
    shuffled by the seed; ``index`` must be below 256.

    ``variant="continuous"``: each run of 60 consecutive indices covers every (section,
    front, back) combination of :func:`shape_pairs` once, in an order shuffled by the seed;
    the sizes are drawn at random: widths and the total depth in :data:`SIZE_RANGE`.

    Parameters
    ----------
    index : int
        Position in the set (>= 0).
    seed : int
        Seed of the set; the same (index, seed) always gives the same object.
    variant : {"continuous", "hypotheses"}
        Which set (module docstring).

    Returns
    -------
    name : str
        ``"shape_0007_round_cylinder_cone"``: index, section, front, back.
    mesh : trimesh.Trimesh
        In the canonical frame (seam at z = 0, front half at z < 0).
    """
    index = int(index)
    if index < 0:
        raise InputError(f"shape index must be >= 0; got {index}")
    if check_variant(variant) == "hypotheses":
        table = hypothesis_shapes()
        if index >= len(table):
            raise InputError(f"the hypotheses set has {len(table)} objects; got index {index}")
        params = table[np.random.default_rng([seed, 0x4859]).permutation(len(table))[index]]
        mesh = two_part_shape(**params)
        name = f"shape_{index:04d}_{params['section']}_{params['front']}_{params['back']}"
        mesh.metadata.update(name=name, variant=variant)
        return name, mesh
    pairs = shape_pairs()
    cycle, position = divmod(index, len(pairs))
    order = np.random.default_rng([seed, cycle, 0]).permutation(len(pairs))
    section, front, back = pairs[order[position]]

    rng = np.random.default_rng([seed, index, 1])
    lo, hi = SIZE_RANGE
    width, height = rng.uniform(lo, hi, size=2)
    front_depth, back_depth = rng.uniform(lo / 2, hi / 2, size=2)
    mesh = two_part_shape(section, front, back, width, height, front_depth, back_depth,
                          taper=rng.uniform(0.3, 0.7),
                          front_ridge_along_y=bool(rng.integers(2)),
                          back_ridge_along_y=bool(rng.integers(2)))
    name = f"shape_{index:04d}_{section}_{front}_{back}"
    mesh.metadata["name"] = name
    return name, mesh


def geometric_shapes(n: int, seed: int = 0,
                     variant: str = "continuous") -> list[tuple[str, trimesh.Trimesh]]:
    """The first ``n`` objects of the geometric-shapes set.

    Parameters
    ----------
    n : int
        Number of objects.
    seed : int
    variant : {"continuous", "hypotheses"}

    Returns
    -------
    list of (name, trimesh.Trimesh)
        ``geometric_shapes(n, seed, v)[i] == geometric_shape(i, seed, v)``.
    """
    if n < 1:
        raise InputError(f"number of shapes must be at least 1; got {n}")
    return [geometric_shape(i, seed, variant) for i in range(n)]


def _tilt_grid() -> np.ndarray:
    tilts = (-MAX_VIEW_TILT, 0.0, MAX_VIEW_TILT)
    yaws = np.arange(0.0, 2 * np.pi, 0.6)  # the paper's yaw steps
    R, P, Y = np.meshgrid(tilts, tilts, yaws, indexing="ij")
    rpy = np.stack([R.ravel(), P.ravel(), Y.ravel()], axis=1)
    # keep the corners of the roll-pitch square inside the tilt bound too
    return rpy[np.hypot(rpy[:, 0], rpy[:, 1]) <= MAX_VIEW_TILT + 1e-12]


#: (55, 3) roll, pitch, yaw of the views of the shapes set: the paper's 11 yaw steps (a
#: turn about the optical axis keeps the front facing the camera) times no tilt and four
#: tilts of :data:`MAX_VIEW_TILT` in roll or pitch.  Same convention as
#: :func:`visuotactile.sensing.camera.view_orientations` (extrinsic x, y, z).
SHAPES_VIEW_ORIENTATIONS = _tilt_grid()


def shape_views(n: int, seed=0, max_tilt: float = MAX_VIEW_TILT) -> np.ndarray:
    """Random orientations in which the camera sees a shape's front half.

    Yaw (the turn about the optical axis) is uniform in [0, 2 pi); roll and pitch are
    drawn uniformly in the disc of radius ``max_tilt``, which bounds the tilt of the
    shape's z axis away from the optical axis (``arccos(cos(roll) cos(pitch))``).

    Parameters
    ----------
    n : int
        Number of orientations.
    seed : int or numpy.random.Generator
    max_tilt : float
        Largest tilt, radians; above :data:`MAX_VIEW_TILT` the sides of a box or
        cylinder back can show in the depth image of small shapes.

    Returns
    -------
    (n, 3) float
        Roll, pitch, yaw in radians, for :func:`visuotactile.sensing.camera.object_pose`.
    """
    if n < 1:
        raise InputError(f"number of views must be at least 1; got {n}")
    if not 0.0 <= max_tilt < np.pi / 2:
        raise InputError(f"max_tilt must lie in [0, pi/2) radians; got {max_tilt}")
    rng = np.random.default_rng(seed)
    radius = max_tilt * np.sqrt(rng.uniform(size=n))
    direction = rng.uniform(0.0, 2 * np.pi, size=n)
    yaw = rng.uniform(0.0, 2 * np.pi, size=n)
    return np.stack([radius * np.cos(direction), radius * np.sin(direction), yaw], axis=1)
