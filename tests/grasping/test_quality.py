"""Epsilon and volume of analytic grasps."""
import numpy as np
import pytest
from scipy.optimize import minimize

from visuotactile.errors import InputError
from visuotactile.grasping.quality import (contact_wrenches, grasp_energy, grasp_quality,
                                           object_frame)


def ring(n, radius=1.0, phase=0.0):
    """n contacts evenly spaced on the equator of a sphere, normals radial (outwards)."""
    a = phase + 2 * np.pi * np.arange(n) / n
    p = radius * np.column_stack([np.cos(a), np.sin(a), np.zeros(n)])
    return p, p / radius


def support_minimum(w, starts=100, seed=0):
    """min over unit directions u of max_i u . w_i: the wrench hull's inradius about 0.

    An independent route to epsilon, without a convex hull: the epigraph problem
    min s subject to s >= u . w_i, |u| = 1, solved by SLSQP from many random starts.
    """
    rng = np.random.default_rng(seed)
    ones = np.ones((len(w), 1))
    cons = [{"type": "ineq", "fun": lambda x: x[6] - w @ x[:6],
             "jac": lambda x: np.hstack([-w, ones])},
            {"type": "eq", "fun": lambda x: x[:6] @ x[:6] - 1.0,
             "jac": lambda x: np.hstack([2 * x[:6], 0.0])}]
    best = np.inf
    for _ in range(starts):
        u = rng.normal(size=6)
        u /= np.linalg.norm(u)
        x0 = np.hstack([u, np.max(w @ u)])
        r = minimize(lambda x: x[6], x0, jac=lambda x: np.eye(7)[6], constraints=cons,
                     method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
        u = r.x[:6] / np.linalg.norm(r.x[:6])
        best = min(best, float(np.max(w @ u)))
    return best


def test_wrench_of_a_cone_edge():
    p = np.array([[0.0, 0.0, 2.0]])
    n = np.array([[0.0, 0.0, 1.0]])          # contact on top, pushing down
    w = contact_wrenches(p, n, np.zeros(3), radius=2.0, friction=0.5, edges=4)
    assert w.shape == (4, 6)
    np.testing.assert_allclose(w[:, 2], -1.0)                          # unit normal force
    np.testing.assert_allclose(np.linalg.norm(w[:, :2], axis=1), 0.5)   # mu tangential
    # torque = (p x f) / r, with p = 2 z: only the tangential part makes torque
    np.testing.assert_allclose(w[:, 3:], np.cross(p, w[:, :3]) / 2.0, atol=1e-12)


def test_two_opposite_contacts_have_no_force_closure():
    # point contacts cannot resist a torque about the line through them
    p, n = ring(2)
    q = grasp_quality(p, n, np.zeros(3), 1.0)
    assert q.epsilon == -1.0 and not q.force_closure


def test_frictionless_sphere_grasp_has_no_force_closure():
    # normals through the centre make no torque at all without friction
    p, n = ring(3)
    assert grasp_quality(p, n, np.zeros(3), 1.0, friction=0.0).epsilon == -1.0
    assert grasp_quality(p, n, np.zeros(3), 1.0, friction=0.4).epsilon > 0


def test_all_contacts_on_one_side():
    p = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 0.99], [0.0, 0.1, 0.99], [-0.1, -0.1, 0.98]])
    assert grasp_quality(p, p, np.zeros(3), 1.0).epsilon == -1.0


def test_symmetric_grasp_epsilon_matches_support_function():
    # a symmetric 6-contact grasp (octahedron on the unit sphere)
    p = np.vstack([np.eye(3), -np.eye(3)])
    q = grasp_quality(p, p, np.zeros(3), 1.0)
    w = contact_wrenches(p, p, np.zeros(3), 1.0)
    assert q.epsilon > 0
    assert q.epsilon == pytest.approx(support_minimum(w), rel=1e-3)
    # the pure-force direction +x is resisted by exactly the unit normal at -x, so the
    # inradius is at most 1; the pure torques are resisted by friction, at most mu
    assert q.epsilon <= 0.4 + 1e-12


def test_three_finger_ring_epsilon_matches_support_function():
    p, n = ring(3, phase=0.3)
    p = np.vstack([p, [[0.0, 0.0, -1.0]]])       # and a palm contact below
    n = np.vstack([n, [[0.0, 0.0, -1.0]]])
    q = grasp_quality(p, n, np.zeros(3), 1.0)
    w = contact_wrenches(p, n, np.zeros(3), 1.0)
    assert q.epsilon == pytest.approx(support_minimum(w), rel=1e-3)
    assert q.volume > 0


def test_torque_scaling_makes_quality_scale_free():
    p = np.vstack([np.eye(3), -np.eye(3)])
    a = grasp_quality(p, p, np.zeros(3), 1.0)
    b = grasp_quality(0.05 * p + [0.1, 0.2, 1.0], p, np.array([0.1, 0.2, 1.0]), 0.05)
    assert b.epsilon == pytest.approx(a.epsilon, rel=1e-9)
    assert b.volume == pytest.approx(a.volume, rel=1e-9)


def test_energy_ranks_better_grasps_lower():
    assert grasp_energy(0.2, 0.1) == pytest.approx(-23.0)
    good = grasp_quality(*ring(3), np.zeros(3), 1.0)
    bad = grasp_quality(*ring(2), np.zeros(3), 1.0)
    assert good.energy < bad.energy


def test_object_frame_of_a_box():
    import trimesh

    box = trimesh.creation.box((0.2, 0.1, 0.05))
    box.apply_translation([1.0, 2.0, 3.0])
    c, r = object_frame(box)
    np.testing.assert_allclose(c, [1.0, 2.0, 3.0], atol=1e-12)
    assert r == pytest.approx(0.5 * np.linalg.norm([0.2, 0.1, 0.05]))


def test_bad_input():
    with pytest.raises(InputError, match="one normal per contact"):
        contact_wrenches(np.zeros((2, 3)), np.ones((3, 3)), np.zeros(3), 1.0)
    with pytest.raises(InputError, match="positive"):
        contact_wrenches(np.zeros((2, 3)), np.ones((2, 3)), np.zeros(3), 0.0)
