"""The MuJoCo lift test and the cached convex decomposition."""
import numpy as np
import pytest
import trimesh

pytest.importorskip("mujoco")

from visuotactile.errors import InputError  # noqa: E402
from visuotactile.hand.collision import ObjectCollider  # noqa: E402
from visuotactile.grasping.execution import execute_grasp  # noqa: E402
from visuotactile.hand.kinematics import HandConfig, palm_pose_from_approach  # noqa: E402
from visuotactile.grasping.lift import convex_pieces, lift_test  # noqa: E402
from visuotactile.grasping.planner import grasp_from_approach, plan_grasps  # noqa: E402


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.06, 0.1))
    mesh.apply_translation([0.01, 0.02, 1.0])
    return mesh


def test_box_is_grasped_and_lifted(box):
    col = ObjectCollider(box)
    best = plan_grasps(box, n_directions=6, collider=col)[0]
    e = execute_grasp(best, col)
    pieces = convex_pieces(box, cache_dir=False)
    assert len(pieces) == 1                         # convex: no decomposition needed
    r = lift_test(pieces, e.pose, e.config)
    assert r.success and r.in_contact
    assert r.slip < 0.01
    assert r.rise == pytest.approx(0.20, abs=0.02)  # it went up with the hand


def test_a_grip_that_builds_up_holds_the_box_and_differs_from_a_stepped_one(box):
    col = ObjectCollider(box)
    g = grasp_from_approach(col, [1.0, 0.0, 0.0], 0.0, 0.0)
    stepped = lift_test([box], g.pose, g.config, gravity=(0, 0, 9.81), squeeze_rate=None)
    ramped = lift_test([box], g.pose, g.config, gravity=(0, 0, 9.81))   # the default
    assert ramped.success and ramped.in_contact
    assert ramped.rise == pytest.approx(0.20, abs=0.02)
    # the servos' aim moves over 0.3 s instead of at once, so the simulation is another one
    assert ramped != stepped


def test_lift_is_deterministic(box):
    col = ObjectCollider(box)
    g = grasp_from_approach(col, [1.0, 0.0, 0.0], 0.0, 0.0)
    a = lift_test([box], g.pose, g.config, gravity=(0, 0, 9.81))
    b = lift_test([box], g.pose, g.config, gravity=(0, 0, 9.81))
    assert a == b


def test_a_shape_edited_in_place_is_not_lifted_as_it_was(box):
    # the lift test keeps what it derives from a shape's pieces (the collider the fingers
    # re-close on) across the lift check's grasps; a piece moved in place between two lifts
    # must be lifted as a fresh copy of it is, not as it was
    col = ObjectCollider(box)
    g = grasp_from_approach(col, [1.0, 0.0, 0.0], 0.0, 0.0)
    piece = box.copy()
    first = lift_test([piece], g.pose, g.config, gravity=(0, 0, 9.81))
    assert first == lift_test([piece], g.pose, g.config, gravity=(0, 0, 9.81))
    piece.apply_translation([0.0, 0.006, 0.0])          # the fingers now meet it elsewhere
    moved = lift_test([piece], g.pose, g.config, gravity=(0, 0, 9.81))
    assert moved == lift_test([piece.copy()], g.pose, g.config, gravity=(0, 0, 9.81))
    assert moved != first


def test_a_plate_touched_from_one_side_falls():
    # the hand comes from below a wide plate: its fingertips touch the plate's underside
    # and nothing reaches round it, so lifting it against gravity pulls it out of the hand
    plate = trimesh.creation.box((0.3, 0.3, 0.02))
    plate.apply_translation([0, 0, 1.0])
    col = ObjectCollider(plate)
    g = grasp_from_approach(col, [0.0, 0.0, -1.0], 0.0, 0.0)
    assert g.epsilon == -1.0
    r = lift_test([plate], g.pose, g.config, gravity=(0, 0, 9.81))
    assert not r.success and not r.in_contact and r.slip > 0.1


def test_decomposition_is_cached(tmp_path, monkeypatch):
    a = trimesh.creation.box((0.1, 0.02, 0.02))
    b = trimesh.creation.box((0.02, 0.08, 0.02))
    b.apply_translation([0.04, 0.03, 0.0])
    ell = a.union(b)                                 # an L: not convex
    pieces = convex_pieces(ell, cache_dir=tmp_path)
    assert len(pieces) >= 2
    assert all(p.is_convex for p in pieces)
    assert sum(p.volume for p in pieces) == pytest.approx(ell.volume, rel=0.05)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    import coacd

    def fail(*args, **kwargs):
        raise AssertionError("CoACD ran although the pieces were cached")

    monkeypatch.setattr(coacd, "run_coacd", fail)
    again = convex_pieces(ell, cache_dir=tmp_path)
    assert len(again) == len(pieces)
    for p, q in zip(pieces, again):
        np.testing.assert_array_equal(p.vertices, q.vertices)


def test_bad_input(box):
    with pytest.raises(InputError):
        lift_test([], np.eye(4), HandConfig())
    with pytest.raises(InputError, match="gravity"):
        lift_test([box], palm_pose_from_approach([0, 0, 0.9], [0, 0, 1]), HandConfig(),
                  gravity=(0, 0, 0))


def test_stiff_contacts_keep_a_squeezed_light_object_from_sinking_into_the_fingers():
    # a 50 g sphere squeezed by three fingertips: with MuJoCo's default 0.02 s soft contact
    # the tips sink millimetres into it; the lift test's stiff contacts keep that under 1 mm
    import mujoco

    from visuotactile.grasping.lift import CONTACT_SOLIMP, CONTACT_SOLREF, hand_object_spec
    from visuotactile.hand.kinematics import BarrettHand

    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    hand = BarrettHand()
    col = ObjectCollider(ball, hand)
    g = grasp_from_approach(col, [1.0, 0.0, 0.0], 0.0, 0.0)

    def deepest(solref, solimp):
        spec = hand_object_spec(hand, [ball], g.pose, g.config, mass=0.05)
        for geom in spec.geoms:
            geom.solref, geom.solimp = list(solref), list(solimp)
        model = spec.compile()
        data = mujoco.MjData(model)
        for f in range(3):
            data.joint(f"proximal{f}").qpos[0] = g.config.proximal[f]
            data.joint(f"distal{f}").qpos[0] = g.config.distal[f]
        data.ctrl[0::2] = g.config.proximal + 0.3
        data.ctrl[1::2] = g.config.distal + 0.1
        for _ in range(250):                # 0.5 s: the squeeze has settled
            mujoco.mj_step(model, data)
        return max(-data.contact[i].dist for i in range(data.ncon))

    stiff = deepest(CONTACT_SOLREF, CONTACT_SOLIMP)
    soft = deepest((0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0))       # MuJoCo's defaults
    assert stiff < 0.001 and soft > 0.005


def test_a_flat_sliver_among_the_pieces_is_dropped_and_the_model_compiles():
    # a convex split can leave a piece with no volume, which MuJoCo refuses to compile
    from visuotactile.grasping.lift import hand_object_spec, solid_pieces
    from visuotactile.hand.kinematics import BarrettHand

    box = trimesh.creation.box((0.04, 0.06, 0.10))
    sliver = trimesh.Trimesh([[0, 0, 0.05], [0.01, 0, 0.05], [0, 0.01, 0.05], [0.01, 0.01, 0.05]],
                             [[0, 1, 2], [1, 3, 2]], process=False)
    assert len(solid_pieces([box, sliver])) == 1
    spec = hand_object_spec(BarrettHand(), [box, sliver], np.eye(4), HandConfig())
    spec.compile()
    with pytest.raises(InputError, match="no volume"):
        solid_pieces([sliver])
