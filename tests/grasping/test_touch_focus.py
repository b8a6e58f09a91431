"""The grasp focus of active touch: voxels near the planned grasps' contacts count most."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.completion import complete
from visuotactile.errors import InputError
from visuotactile.grasping.planner import plan_grasps
from visuotactile.grasping.touch_focus import FOCUS_FLOOR, grasp_focus


@pytest.fixture(scope="module")
def box_completion():
    box = trimesh.creation.box([0.05, 0.05, 0.08]).apply_translation([0.0, 0.0, 0.7])
    return complete(box.sample(3000, seed=0), method="convex-hull")


def test_weights_peak_at_the_best_grasps_contacts_and_floor_far_from_them(box_completion):
    c = box_completion
    w = grasp_focus(c, n_grasps=2, n_directions=4, radius=0.01)
    assert w.shape == tuple(c.grid.shape) and w.dtype == np.float32
    assert np.isclose(w.min(), FOCUS_FLOOR) and w.max() <= 1.0
    # the same planning as the focus's: its two best grasps' contacts
    best = plan_grasps(c, n_directions=4, ranking="energy")[:2]
    contacts = np.vstack([g.contacts.points for g in best])
    centers = c.grid.centers().reshape(-1, 3)
    d = np.linalg.norm(centers[:, None, :] - contacts[None], axis=2).min(axis=1)
    flat = w.ravel()
    # a voxel centre within 2 mm of a contact weighs at least exp(-0.02); 4 radii away, the floor
    assert (d < 0.002).any() and flat[d < 0.002].min() > 0.97
    assert np.allclose(flat[d > 0.04], FOCUS_FLOOR)
    # and the weight falls with the distance: Gaussian of the radius
    k = np.flatnonzero((d > 0.012) & (d < 0.013))[0]
    assert flat[k] == pytest.approx(np.exp(-0.5 * (d[k] / 0.01) ** 2), rel=1e-4)


def test_bad_arguments_are_refused(box_completion):
    with pytest.raises(InputError, match="radius"):
        grasp_focus(box_completion, radius=0.0)
    with pytest.raises(InputError, match="floor"):
        grasp_focus(box_completion, floor=1.5)
    with pytest.raises(InputError, match="at least one grasp"):
        grasp_focus(box_completion, n_grasps=0)
    with pytest.raises(InputError, match="mesh and a grid"):
        grasp_focus(object())


def test_grasp_evaluate_runs_focused_touches_and_records_them(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.07, 0.05, 0.06)).export(meshes / "box.stl")
    out = tmp_path / "focus.json"
    argv = ["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods", "cnn",
            "--directions", "2", "--grasps", "1", "--no-lift", "--protocol", "live",
            "--moves", "1", "--touch-policy", "uncertainty"]
    assert main(argv + ["--touch-focus", "grasps", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["config"]["touch_focus"] == "grasps"
    assert result["cases"][0]["touch_policy"] == "uncertainty"
    assert np.isfinite(result["cases"][0]["pose_error_mm"])
    # the focus weighs the uncertainty policy's scores, and nothing else's
    bad = tmp_path / "bad.json"
    rc = main(argv[:-2] + ["--touch-focus", "grasps", "--out", str(bad)])
    assert rc == 2 and "--touch-policy uncertainty" in capsys.readouterr().err
    assert not bad.exists()
