"""The GraspIt!-style planner on analytic shapes."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.hand.collision import ObjectCollider
from visuotactile.grasping.planner import fibonacci_sphere, grasp_from_approach, plan_grasps

R = 0.045


@pytest.fixture(scope="module")
def ball():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=R)
    mesh.apply_translation([0.02, -0.01, 0.9])
    return mesh


@pytest.fixture(scope="module")
def ball_grasps(ball):
    return plan_grasps(ball, n_directions=6, spreads=(0.0, np.pi / 3), rolls=(0.0,))


def test_fibonacci_sphere_is_uniform():
    d = fibonacci_sphere(200)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.linalg.norm(d.mean(axis=0)) < 0.01
    # nearest-neighbour spacing is even: no clusters, no holes
    dist = np.linalg.norm(d[:, None] - d[None], axis=2) + 10 * np.eye(200)
    nn = dist.min(axis=1)
    assert nn.max() / nn.min() < 1.6
    with pytest.raises(InputError):
        fibonacci_sphere(0)


def test_sphere_grasps_touch_its_surface(ball, ball_grasps):
    assert len(ball_grasps) == 12                 # every approach meets a ball
    centre = np.array([0.02, -0.01, 0.9])
    for g in ball_grasps:
        r = np.linalg.norm(g.contacts.points - centre, axis=1)
        np.testing.assert_allclose(r, R, atol=6e-4)      # the icosphere's facets + threshold
        radial = (g.contacts.points - centre) / r[:, None]
        # contact normals point out of the ball, along its radius
        assert np.all(np.einsum("ij,ij->i", radial, g.contacts.normals) > 0.99)


def test_grasps_are_ranked_by_energy(ball_grasps):
    energy = [g.energy for g in ball_grasps]
    assert energy == sorted(energy)
    best = ball_grasps[0]
    assert best.epsilon > 0.05 and best.volume > 0
    assert best.energy == pytest.approx(-(30 * best.volume + 100 * best.epsilon))


def test_approach_points_at_the_centre(ball):
    col = ObjectCollider(ball)
    g = grasp_from_approach(col, [0.0, 0.0, 1.0], 0.0, 0.0)
    np.testing.assert_allclose(g.approach, [0.0, 0.0, -1.0], atol=1e-12)
    # the palm stopped on top of the ball, off-centre only by the lattice of the icosphere
    assert g.pose[2, 3] == pytest.approx(0.9 + R, abs=1e-3)
    np.testing.assert_allclose(g.pose[:2, 3], [0.02, -0.01], atol=1e-9)


def test_bad_spread(ball):
    with pytest.raises(InputError, match="spread"):
        plan_grasps(ball, n_directions=2, spreads=(4.0,))
