"""The table-top lift benchmark: gravity from the camera, the table, masses, friction draws."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.grasping.evaluate import FRICTION_RANGE, tabletop_views, trial_friction
from visuotactile.grasping.failures import failure_class
from visuotactile.grasping.mass import DENSITY, YCB_MASSES, object_mass
from visuotactile.grasping.table import (gravity_from_plane, plane_from_camera_pose,
                                           plane_height, table_slab)
from visuotactile.tabletop import camera_looking_at


@pytest.mark.parametrize("elevation", [30.0, 45.0])
def test_gravity_is_world_down_in_the_camera_frame(elevation):
    e = np.radians(elevation)
    for azimuth in (0.0, 1.3, 4.0):
        cam = camera_looking_at([0.1, -0.2, 0.05], 0.8, e, azimuth)
        g = gravity_from_plane(plane_from_camera_pose(cam))
        # a camera looking down at e sees world down along (0, cos e, sin e): mostly its +y
        np.testing.assert_allclose(g, 9.81 * np.array([0.0, np.cos(e), np.sin(e)]), atol=1e-9)
        # and it is the world's -z, brought into the camera frame
        np.testing.assert_allclose(cam[:3, :3] @ g, [0.0, 0.0, -9.81], atol=1e-9)


def test_table_plane_measures_world_height():
    cam = camera_looking_at([0.0, 0.0, 0.0], 1.0, np.radians(40.0), 0.5)
    plane = plane_from_camera_pose(cam)
    world = np.array([[0.1, 0.2, 0.0], [0.0, 0.0, 0.3], [-0.2, 0.1, -0.05]])
    in_camera = (world - cam[:3, 3]) @ cam[:3, :3]
    np.testing.assert_allclose(plane_height(plane, in_camera), world[:, 2], atol=1e-12)
    with pytest.raises(InputError):
        plane_from_camera_pose(np.eye(3))


def _box_on_table():
    # a tall box standing on its small face (a stable pose: its centre of mass 8 cm up over
    # a 5 x 6 cm footprint), seen by a camera 0.8 m away looking down at 35 degrees
    box = trimesh.creation.box((0.06, 0.05, 0.16))
    T = trimesh.transformations.rotation_matrix(0.4, [0, 0, 1])
    T[2, 3] = 0.08
    cam = camera_looking_at([0.0, 0.0, 0.08], 0.8, np.radians(35.0), 0.7)
    to_cam = np.linalg.inv(cam) @ T
    return box.copy().apply_transform(to_cam), plane_from_camera_pose(cam)


def test_object_standing_on_the_table_stays_put():
    pytest.importorskip("mujoco")
    from visuotactile.grasping.lift import rest_on_table

    mesh, plane = _box_on_table()
    assert plane_height(plane, mesh.vertices).min() == pytest.approx(0.0, abs=1e-9)
    moved = rest_on_table([mesh], plane, mass=0.3, friction=0.3, seconds=0.5)
    assert moved < 0.001


def test_a_grasp_from_below_the_table_is_infeasible():
    from visuotactile.grasping.planner import grasp_from_approach, plan_grasps
    from visuotactile.grasping.table import table_feasible
    from visuotactile.hand.collision import ObjectCollider

    mesh, plane = _box_on_table()
    col = ObjectCollider(mesh)
    below = grasp_from_approach(col, -plane[:3], 0.0, 0.0)      # from under the table
    assert below is not None                                     # fine without the table
    assert not table_feasible(col.hand, below.pose, below.config, plane, tolerance=0.0)
    grasps = plan_grasps(mesh, n_directions=6, spreads=(0.0,), rolls=(0.0, np.pi / 2),
                         collider=col, table=plane)
    assert grasps
    from visuotactile.grasping.table import TABLE_TOLERANCE, hand_clearance
    for g in grasps:
        # no grasp comes up from under the table, and none reaches into it
        assert g.approach @ plane[:3] < 0.5
        assert hand_clearance(col.hand, g.pose, g.config, plane) >= -TABLE_TOLERANCE


def test_a_10_cm_cube_without_a_published_mass_weighs_half_a_kilo():
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    mass, source = object_mass("my_cube", cube)
    assert mass == pytest.approx(0.5, rel=1e-9)
    assert DENSITY == 500.0 and "mesh" in source
    # an open scan has no inside: its convex hull is weighed
    open_cube = cube.copy()
    open_cube.update_faces(np.arange(len(cube.faces)) > 1)
    assert not open_cube.is_watertight
    mass, source = object_mass("my_cube", open_cube)
    assert mass == pytest.approx(0.5, rel=1e-6) and "convex hull" in source


def test_a_ycb_name_gets_its_published_mass():
    can = trimesh.creation.cylinder(radius=0.033, height=0.101)
    mass, source = object_mass("005_tomato_soup_can", can)
    assert mass == YCB_MASSES["tomato_soup_can"] == 0.349
    assert "Calli" in source
    assert object_mass("tomato_soup_can.stl", can)[0] == 0.349


def test_friction_is_drawn_per_trial_in_range_and_shared_by_methods():
    f = trial_friction([0, 3], view=17, n_trials=200)
    assert f.min() >= FRICTION_RANGE[0] and f.max() <= FRICTION_RANGE[1]
    assert f.std() > 0.05                                        # drawn, not constant
    np.testing.assert_array_equal(f, trial_friction([0, 3], view=17, n_trials=200))
    assert not np.array_equal(f[:3], trial_friction([0, 3], view=18, n_trials=3))


@pytest.mark.slow            # plans 48 candidates and lifts twice: about 3 s
def test_friction_is_recorded_with_every_lift():
    pytest.importorskip("mujoco")
    from visuotactile.grasping.evaluate import grasp_case
    from visuotactile.hand.collision import ObjectCollider

    mesh, plane = _box_on_table()
    truth = ObjectCollider(mesh)
    obstacles = ObjectCollider(trimesh.util.concatenate(
        [mesh, table_slab(plane, mesh.bounds.mean(axis=0))]))
    row = grasp_case(mesh, truth, n_execute=2, n_directions=6, pieces=[mesh],
                     lift_options={"mass": 0.2, "table": plane}, n_lifts=2, table=plane,
                     obstacles=obstacles, frictions=[0.31, 0.58])
    trials = row["lift_trials"]
    assert all("touching" in t for t in trials)                 # both ranks were lifted
    assert [t["friction"] for t in trials] == [0.31, 0.58]
    for t in trials:
        assert t["failure"] == failure_class(t)
        assert t["grasp_type"] in ("fingertip", "power")
        assert t["table_clearance_mm"] >= 0.0
    assert row["lifts"] == [t["success"] for t in trials]


def test_failure_classes():
    ok = {"success": True}
    assert failure_class(ok) is None
    assert failure_class({"success": False}) == "no_grasp"
    base = {"success": False, "touching": 3, "shift_mm": 1.0, "tilt_deg": 1.0,
            "in_contact": True, "table_clearance_mm": 20.0}
    assert failure_class(base) == "slip"
    assert failure_class({**base, "in_contact": False}) == "dropped"
    assert failure_class({**base, "tilt_deg": 30.0}) == "tipped"
    assert failure_class({**base, "shift_mm": 15.0}) == "tipped"
    assert failure_class({**base, "touching": 1}) == "no_contact"
    assert failure_class({**base, "table_clearance_mm": 0.2}) == "table_collision"
    # a finger the plan itself put on the table: classed by what happened next
    assert failure_class({**base, "table_clearance_mm": 0.2,
                          "planned_table_clearance_mm": 0.1}) == "slip"
    # and so is a sliding pinch, whose tips rest on the table by design
    assert failure_class({**base, "table_clearance_mm": 0.2, "slide": True}) == "slip"


def test_tabletop_views_stand_the_object_on_the_table():
    box = trimesh.creation.box((0.05, 0.07, 0.11))
    views = tabletop_views("box", box, 2, seed=[4, 0])
    assert len(views) == 2
    for v, cam in views:
        plane = plane_from_camera_pose(cam)
        h = plane_height(plane, v.truth_mesh.vertices)
        assert h.min() == pytest.approx(0.0, abs=1e-6)            # resting on the table
        forward = cam[:3, 2]
        elevation = np.degrees(np.arcsin(-forward[2]))
        assert 30.0 - 1e-6 <= elevation <= 45.0 + 1e-6
        world = v.truth_mesh.vertices @ cam[:3, :3].T + cam[:3, 3]
        target = 0.5 * (world.min(axis=0) + world.max(axis=0))
        assert 0.5 - 1e-6 <= np.linalg.norm(target - cam[:3, 3]) <= 1.2 + 1e-6
        np.testing.assert_allclose(np.cross(target - cam[:3, 3], forward), 0.0, atol=1e-9)
        # the depth is the object alone, in the camera frame, in front of the camera
        assert v.observation.depth[:, 2].min() > 0.3
        assert np.abs(plane_height(plane, v.observation.depth)).max() < 0.2


def test_tabletop_guarded_moves_stay_above_the_table():
    from visuotactile.simulation import protocol_sensing

    box = trimesh.creation.box((0.05, 0.07, 0.11))
    views = tabletop_views("box", box, 2, seed=[4, 0], sensing=protocol_sensing("live"))
    assert len(views) == 2
    for v, cam in views:
        plane = plane_from_camera_pose(cam)
        np.testing.assert_allclose(v.table, plane)            # the view knows its table
        touched = v.observation.tactile
        assert len(touched) >= 3
        # every contact is on the box above the table (3 mm localisation error aside)
        assert plane_height(plane, touched).min() > -0.012

