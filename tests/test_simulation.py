"""One simulated view: touch models, working distance, the view filter."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.sensing.camera import view_orientations
from visuotactile.simulation import (ObjectScene, SensingConfig, parse_range, protocol_sensing,
                                     simulate_view, simulate_views, with_moves)

HAND = SensingConfig(touch_model="hand", moves=(6, 6))


def _cup():
    # a concave object: an open cup (an annulus swept up, with a floor)
    outer = trimesh.creation.cylinder(radius=0.045, height=0.10, sections=48)
    inner = trimesh.creation.cylinder(radius=0.037, height=0.10, sections=48)
    inner.apply_translation([0, 0, 0.008])
    return outer.difference(inner)


OBJECTS = {
    "ball": trimesh.creation.icosphere(3, radius=0.05),                      # convex
    "cup": _cup(),                                                           # concave
    "crate": trimesh.creation.box((0.40, 0.30, 0.25)),                       # large
    "rod": trimesh.creation.cylinder(radius=0.012, height=0.30, sections=24),  # long and thin
}


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_guarded_move_contacts_lie_on_the_true_surface(name):
    scene = ObjectScene(name, OBJECTS[name])
    n_contacts = 0
    for k, vi in enumerate((3, 77, 200, 401, 650)):
        v = simulate_view(scene, view_orientations()[vi], HAND, render_seed=k, touch_seed=k,
                          min_depth_voxels=20, min_inside_fraction=0.5)
        if v is None:
            continue
        pts = v.observation.tactile
        n_contacts += len(pts)
        if len(pts):
            gap = np.abs(trimesh.proximity.signed_distance(v.truth_mesh, pts))
            assert gap.max() < 1e-3, f"{name}: a contact {gap.max() * 1e3:.2f} mm off the surface"
        # each contact's move is recorded, moves in drawing order
        assert len(v.touch_moves) == len(pts) and np.all(np.diff(v.touch_moves) >= 0)
        assert v.touch_moves.max(initial=0) < 6
    assert n_contacts > 10


def test_the_contact_error_moves_contacts_by_about_its_size():
    scene = ObjectScene("ball", OBJECTS["ball"])
    exact = simulate_view(scene, (0.1, 0.2, 0.3), HAND, touch_seed=5)
    noisy = simulate_view(scene, (0.1, 0.2, 0.3),
                          SensingConfig(touch_model="hand", moves=(6, 6), contact_error=0.003),
                          touch_seed=5)
    d = noisy.observation.tactile - exact.observation.tactile
    # 3 mm per axis: the mean displacement is 3 * sqrt(3) * sqrt(2/pi) ~ 4.1 mm
    assert 0.0025 < np.linalg.norm(d, axis=1).mean() < 0.0060


def test_the_first_k_moves_are_a_view_simulated_with_k_moves():
    scene = ObjectScene("crate", OBJECTS["crate"])
    six = simulate_view(scene, (0.3, -0.2, 0.5), HAND, touch_seed=11)
    for k in (0, 2, 4):
        alone = simulate_view(scene, (0.3, -0.2, 0.5), HAND, touch_seed=11, n_moves=k)
        np.testing.assert_allclose(with_moves(six, k).observation.tactile,
                                   alone.observation.tactile)
    assert len(with_moves(six, 0).observation.tactile) == 0


def test_hand_views_record_what_each_move_swept_in_the_camera_frame():
    from visuotactile.sensing.free_space import free_space_distance

    scene = ObjectScene("crate", OBJECTS["crate"])
    view = simulate_view(scene, (0.3, -0.2, 0.5), HAND, touch_seed=11)
    obs = view.observation
    assert len(obs.sweeps) == 6 and len(obs.free_space()) == 6
    # the contacts (no localisation error here) lie on the swept volume's surface, and the
    # truth is never inside it
    assert np.abs(free_space_distance(obs.free_space(), obs.tactile)).max() < 1e-3
    inside = trimesh.sample.volume_mesh(view.truth_mesh, 5000)
    assert free_space_distance(obs.free_space(), inside).min() > -3e-4
    assert [len(with_moves(view, k).observation.sweeps) for k in (0, 2, 6)] == [0, 2, 6]
    probes = simulate_view(scene, (0.3, -0.2, 0.5), SensingConfig(), touch_seed=11)
    assert probes.observation.sweeps == ()


def test_distance_range_and_mixed_models_are_drawn_per_view():
    scene = ObjectScene("ball", OBJECTS["ball"])
    s = SensingConfig(noise="mixed", touch_model="mixed", distance=(0.5, 1.5), moves=(1, 3))
    views = [simulate_view(scene, (0.0, 0.0, 0.0), s, render_seed=i, touch_seed=i,
                           choice_seed=i) for i in range(24)]
    # far, noisy views of a small ball may fail the paper's filter, as they would live
    views = [v for v in views if v is not None]
    assert len(views) >= 12
    z = np.array([v.observation.object_to_camera[2, 3] for v in views])
    assert 0.5 <= z.min() and z.max() <= 1.5 and np.ptp(z) > 0.4
    assert {v.touch_model for v in views} == {"algorithm1", "hand"}
    assert {v.noise for v in views} == {"none", "kinect"}
    # the grid follows the partial view whatever the distance: it always holds the object
    for v in views:
        assert v.truth.sum() > 1000
        assert np.linalg.norm(v.grid.center - v.observation.object_to_camera[:3, 3]) < 0.06
    with pytest.raises(InputError, match="choice_seed"):
        simulate_view(scene, (0.0, 0.0, 0.0), s)


def test_bad_sensing_values_are_refused():
    for bad in ({"noise": "loud"}, {"touch_model": "foot"}, {"moves": (5, 2)},
                {"distance": (0.1, 1.0)}, {"contact_error": -1.0}, {"touches": -3}):
        with pytest.raises(InputError):
            SensingConfig(**bad)
    assert parse_range("0.5:1.5") == (0.5, 1.5) and parse_range("4", int) == (4, 4)
    with pytest.raises(InputError):
        parse_range("a:b")
    with pytest.raises(InputError, match="protocol"):
        protocol_sensing("underwater")


def test_views_are_the_same_whatever_the_touch_model():
    ball = OBJECTS["ball"]
    a = simulate_views("ball", ball, 3, seed=4)
    h = simulate_views("ball", ball, 3, seed=4, sensing=protocol_sensing("hand", moves=2))
    assert [v.view for v in a] == [v.view for v in h]
    for va, vh in zip(a, h):
        np.testing.assert_array_equal(va.observation.depth, vh.observation.depth)
        assert va.touch_model == "algorithm1" and vh.touch_model == "hand"


def test_grid_touches_keep_what_the_grid_holds():
    from dataclasses import replace

    from visuotactile.completion import complete
    from visuotactile.sensing.observation import Observation
    from visuotactile.simulation import grid_touches

    view = simulate_view(ObjectScene("ball", OBJECTS["ball"]), (0.3, -0.2, 0.5), HAND,
                         touch_seed=3)
    inside = grid_touches(view)
    # the grid is set by the visible half: some of the back's contacts lie beyond it
    assert inside is not None and 0 < len(inside) <= len(view.observation.tactile)
    lo, hi = view.grid.bounds
    assert np.all((inside >= lo) & (inside <= hi))
    far = view.grid.bounds[1] + 0.05                      # a contact the grid cannot hold
    obs = view.observation
    moved = replace(view, observation=Observation(obs.depth, np.vstack([obs.tactile, far]),
                                                  obs.object_to_camera, obs.meta))
    np.testing.assert_array_equal(grid_touches(moved), inside)
    alone = replace(view, observation=Observation(obs.depth, far[None], obs.object_to_camera,
                                                  obs.meta))
    assert grid_touches(alone) is None
    # complete() refuses touches that all lie off the grid; the benchmarks pass none instead
    with pytest.raises(InputError, match="outside the depth cloud's grid"):
        complete(obs.depth, far[None], method="convex-hull")
    assert len(complete(obs.depth, grid_touches(alone), method="convex-hull").mesh.faces)
