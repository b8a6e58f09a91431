"""Sliding pinches on a table: the palm follows the fingertips down (or up) as they close."""
import dataclasses

import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.grasping.execution import execute_grasp
from visuotactile.grasping.planner import TABLE_SLIDES, grasp_from_approach, plan_grasps
from visuotactile.grasping.table import hand_clearance, table_slab
from visuotactile.hand.collision import ObjectCollider

TABLE = np.array([0.0, 0.0, 1.0, 0.0])          # z = 0, up +z
UP = TABLE[:3]


def _on_table(mesh):
    return mesh, ObjectCollider(mesh), ObjectCollider(
        [mesh, table_slab(TABLE, mesh.bounds.mean(axis=0))])


@pytest.fixture(scope="module")
def marker():
    """A 19 mm marker lying along x on the table."""
    m = trimesh.creation.cylinder(radius=0.0095, height=0.127, sections=48)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    m.apply_translation([0.0, 0.0, 0.0095])
    return _on_table(m)


@pytest.fixture(scope="module")
def slab():
    """A 11.4 x 7.2 x 1.5 cm slab (a sponge) lying flat: wider than the pre-shaped hand."""
    m = trimesh.creation.box((0.114, 0.072, 0.015))
    m.apply_translation([0.0, 0.0, 0.0075])
    return _on_table(m)


def test_a_sliding_pinch_holds_a_marker_the_fixed_palm_pinches_above_its_middle(marker):
    mesh, col, scene = marker
    # from straight above, the fingers closing across the marker
    fixed = grasp_from_approach(col, UP, np.pi / 2, 0.0, obstacles=scene, preshape=1.2)
    slid = grasp_from_approach(col, UP, np.pi / 2, 0.0, obstacles=scene, preshape=1.2,
                               slide=TABLE)
    assert fixed.slide is None and fixed.epsilon < 0     # tips 4 mm above the middle
    assert slid.slide is not None and slid.epsilon > 0.02
    np.testing.assert_allclose(slid.contacts.points[:, 2], 0.0095, atol=0.0012)
    assert slid.pose[2, 3] < fixed.pose[2, 3] - 0.003      # the palm came down
    # the execution on the truth replays the slide: 20 cm back, approach, slide, close
    e = execute_grasp(slid, col, obstacles=scene)
    # (its steps run towards the planned joints, so the palm stops within a millimetre)
    assert e.pose_error_mm < 1.5 and e.joint_error_deg < 0.5 and e.quality.epsilon > 0.02
    # and without it the palm holds still and the pinch is the fixed palm's
    held_still = execute_grasp(dataclasses.replace(slid, slide=None), col, obstacles=scene)
    assert held_still.quality.epsilon < 0 and held_still.pose_error_mm > 3.0


def test_an_open_hand_slides_its_tips_onto_a_slab_under_a_rising_palm(slab):
    mesh, col, scene = slab
    # the open hand's tips land on the table; held still, closing drives them into it
    fixed = grasp_from_approach(col, UP, 0.0, np.pi / 4, obstacles=scene)
    slid = grasp_from_approach(col, UP, 0.0, np.pi / 4, obstacles=scene, slide=TABLE)
    assert len(fixed.contacts) == 0 or fixed.epsilon < 0
    assert slid.epsilon > 0 and set(slid.contacts.links.tolist()) == {6, 7, 8}
    assert slid.pose[2, 3] > fixed.pose[2, 3] + 0.05       # the palm rose 5 cm or more
    # the tips touch the slab's sides below its top, above the table
    assert np.all(slid.contacts.points[:, 2] < 0.015)
    assert hand_clearance(col.hand, slid.pose, slid.config, TABLE) > -1e-6
    e = execute_grasp(slid, col, obstacles=scene)
    assert e.pose_error_mm < 1.0 and e.quality.epsilon > 0


def test_the_planner_slides_only_on_a_table_and_from_above(slab):
    mesh, col, _ = slab
    few = dict(n_directions=8, spreads=(np.pi / 4,), collider=col, ranking="energy")
    grasps = plan_grasps(mesh, table=TABLE, **few)
    slides = [g for g in grasps if g.slide is not None]
    assert slides and grasps[0].slide is not None and grasps[0].epsilon > 0
    for g in slides:
        assert g.pose[:3, 2] @ -UP > np.cos(np.radians(15.0)) - 1e-9
        np.testing.assert_array_equal(g.slide, TABLE)
        assert g.approach_config.proximal[0] in TABLE_SLIDES
    assert not any(g.slide is not None for g in plan_grasps(mesh, table=TABLE, slides=(), **few))
    assert not any(g.slide is not None for g in plan_grasps(mesh, **few))


def test_a_sliding_grasp_lifts_the_marker(marker):
    pytest.importorskip("mujoco")
    from visuotactile.grasping.lift import lift_test

    mesh, col, scene = marker
    slid = grasp_from_approach(col, UP, np.pi / 2, 0.0, obstacles=scene, preshape=1.2,
                               slide=TABLE)
    e = execute_grasp(slid, col, obstacles=scene)
    held = lift_test([mesh], e.pose, e.config, table=TABLE, preshape=slid.preshape,
                     slide=True, mass=0.095, friction=0.45)
    assert held.success and held.touching == 3 and held.rise > 0.15
    with pytest.raises(InputError, match="table"):
        lift_test([mesh], e.pose, e.config, preshape=slid.preshape, slide=True)
