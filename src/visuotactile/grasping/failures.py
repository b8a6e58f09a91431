"""Why a lift failed: one failure class per lift trial, the grasp's type, and their counts.

Issue 19 asks why grasps planned on a more accurate completion held less often than those
planned on the convex hull.  Every lift trial of ``grasp evaluate`` records what its
simulation saw (:class:`visuotactile.grasping.lift.LiftResult`) and what the executed
grasp looked like on the truth; a failed trial gets the first class of
:data:`FAILURE_CLASSES` that fits:

``no_grasp``
    the planner found no grasp of this rank on the completion (nothing to lift);
``table_collision``
    the executed hand came to rest on the table top (palm or a finger within a millimetre
    of it) where the plan had it clear of the table: the table stopped a link the plan
    meant to close on the object (a finger the plan itself rests on the table is a grasp
    the planner chose, and so is a sliding pinch, whose tips rest on the table by design
    (:func:`visuotactile.hand.motion.slide_grasp`): their failures are classed by what
    happened next);
``no_contact``
    fewer than two of the palm and the three fingers touched the object when the lift
    began;
``tipped``
    the closing hand pushed the object more than 1 cm or turned it more than 10 degrees
    before the lift;
``dropped``
    the object left the hand during the lift or the hold;
``slip``
    still touching the hand at the end but it did not come up with it (its centre rose
    less than half the lift: it slid out of the grip or was dragged along).

Beside the class, each trial says whether a planned contact lay on *phantom* surface:
completion surface more than 5 mm outside the true object (the finger meant to close on it
closes on air), and the grasp's type: *power* when the palm is within 1 cm of the object
at the executed grasp (the object is wrapped against the palm), *fingertip* otherwise
(Cutkosky 1989, "On grasp choice, grasp models, and the design of hands for manufacturing
tasks", IEEE T-RA 5(3): power grasps hold with the palm, precision grasps with the
fingertips).
"""
from __future__ import annotations

import numpy as np
import trimesh

from ..hand.kinematics import PALM, BarrettHand

__all__ = ["FAILURE_CLASSES", "GRASP_TYPES", "SHIFT_LIMIT", "TILT_LIMIT", "PHANTOM_DISTANCE",
           "POWER_PALM_DISTANCE", "TABLE_CONTACT", "grasp_geometry", "failure_class",
           "failure_counts", "discordant_failures", "failure_markdown"]

FAILURE_CLASSES = ("no_grasp", "table_collision", "no_contact", "tipped", "dropped", "slip")
GRASP_TYPES = ("fingertip", "power")
#: displacement of the object before the lift that counts as pushed, metres
SHIFT_LIMIT = 0.01
#: rotation of the object before the lift that counts as tipped, radians
TILT_LIMIT = np.radians(10.0)
#: a planned contact this far outside the true object lies on phantom surface, metres
PHANTOM_DISTANCE = 0.005
#: a palm this close to the object makes a power grasp, metres
POWER_PALM_DISTANCE = 0.01
#: a hand this close to the table top rests on it, metres
TABLE_CONTACT = 0.001


def _palm_face(hand: BarrettHand, pose, config) -> np.ndarray:
    """Five points of the palm's face (its centre and four inset corners), world frame."""
    T = hand.link_poses(config, np.asarray(pose, dtype=np.float64))[PALM]
    px, py, pz = hand.link_shapes()[PALM].size
    local = np.array([[0, 0], [0.4, 0.4], [0.4, -0.4], [-0.4, 0.4], [-0.4, -0.4]])
    pts = np.column_stack([local[:, 0] * px, local[:, 1] * py, np.full(5, 0.5 * pz)])
    return pts @ T[:3, :3].T + T[:3, 3]


def grasp_geometry(execution, truth: trimesh.Trimesh, hand: BarrettHand | None = None) -> dict:
    """The grasp type and the phantom-surface distance of an executed grasp.

    Parameters
    ----------
    execution : visuotactile.grasping.execution.Execution
    truth : trimesh.Trimesh
        The true object, in the grasp's frame.
    hand : BarrettHand, optional

    Returns
    -------
    dict
        ``palm_distance_mm`` (palm face to the object), ``grasp_type`` (``"power"`` or
        ``"fingertip"``), ``phantom_mm`` (the largest distance of a planned contact outside
        the true object; 0 if none lies outside) and ``phantom`` (it exceeds
        :data:`PHANTOM_DISTANCE`).
    """
    hand = hand if hand is not None else BarrettHand()
    palm = _palm_face(hand, execution.pose, execution.config)
    planned = np.asarray(execution.planned.contacts.points, dtype=np.float64).reshape(-1, 3)
    query = np.vstack([palm, planned])
    _, dist, _ = trimesh.proximity.closest_point(truth, query)
    palm_d = float(dist[:len(palm)].min())
    phantom = 0.0
    if len(planned):
        d = dist[len(palm):]
        far = d > PHANTOM_DISTANCE
        if far.any():
            # a far contact inside the truth is surface the completion lacks, not phantom
            outside = ~truth.contains(planned[far])
            if outside.any():
                phantom = float(d[far][outside].max())
    return {"palm_distance_mm": 1000.0 * palm_d,
            "grasp_type": "power" if palm_d < POWER_PALM_DISTANCE else "fingertip",
            "phantom_mm": 1000.0 * phantom, "phantom": bool(phantom > PHANTOM_DISTANCE)}


def failure_class(lift: dict):
    """The failure class of one lift trial (module docstring), None if it held.

    Parameters
    ----------
    lift : dict
        A trial's record: ``success``, and where measured ``table_clearance_mm`` and
        ``planned_table_clearance_mm`` (executed and planned hand above the table),
        ``touching``, ``shift_mm``, ``tilt_deg``, ``in_contact``, ``slide`` (a sliding
        pinch); a trial without a grasp has only ``success`` (False).
    """
    if lift.get("success"):
        return None
    if "touching" not in lift:
        return "no_grasp"
    clearance = lift.get("table_clearance_mm")
    planned = lift.get("planned_table_clearance_mm", np.inf)
    if (clearance is not None and clearance < 1000.0 * TABLE_CONTACT
            and planned >= 1000.0 * TABLE_CONTACT and not lift.get("slide")):
        return "table_collision"
    if lift["touching"] < 2:
        return "no_contact"
    if (lift["shift_mm"] > 1000.0 * SHIFT_LIMIT
            or lift["tilt_deg"] > np.degrees(TILT_LIMIT)):
        return "tipped"
    if not lift["in_contact"]:
        return "dropped"
    return "slip"


def _trials(case) -> list:
    return list(case.get("lift_trials") or [])


def failure_counts(cases, methods) -> dict:
    """Per method: lifts, failures per class, phantom contacts, and grasp types.

    Returns
    -------
    dict
        ``method -> {"lifts", "held", "classes": {class: n}, "phantom_failed",
        "phantom_held", "types": {type: [held, lifts]}}``.
    """
    out = {}
    for m in methods:
        trials = [t for c in cases if c["method"] == m for t in _trials(c)]
        if not trials:
            continue
        classes = {k: 0 for k in FAILURE_CLASSES}
        types = {k: [0, 0] for k in GRASP_TYPES}
        for t in trials:
            k = t.get("failure")
            if k is not None:
                classes[k] += 1
            if t.get("grasp_type") in types:
                types[t["grasp_type"]][0] += int(bool(t["success"]))
                types[t["grasp_type"]][1] += 1
        out[m] = {"lifts": len(trials), "held": int(sum(bool(t["success"]) for t in trials)),
                  "classes": classes,
                  "phantom_failed": int(sum(bool(t.get("phantom")) and not t["success"]
                                            for t in trials)),
                  "phantom_held": int(sum(bool(t.get("phantom")) and bool(t["success"])
                                          for t in trials)),
                  "types": types}
    return out


def discordant_failures(cases, method: str, other: str) -> dict:
    """The trials (object, view, rank) where ``method`` failed and ``other`` held.

    Returns
    -------
    dict
        ``trials`` (a list of ``{"mesh", "view", "rank", "failure", "phantom",
        "grasp_type", "other_grasp_type"}``) and ``classes`` (their counts).
    """
    def by_trial(m):
        return {(c["mesh"], c["view"], t["rank"]): t for c in cases if c["method"] == m
                for t in _trials(c)}

    a, b = by_trial(method), by_trial(other)
    rows = []
    for key in sorted(set(a) & set(b), key=str):
        ta, tb = a[key], b[key]
        if not ta["success"] and tb["success"]:
            rows.append({"mesh": key[0], "view": key[1], "rank": key[2],
                         "failure": ta.get("failure"), "phantom": bool(ta.get("phantom")),
                         "grasp_type": ta.get("grasp_type"),
                         "other_grasp_type": tb.get("grasp_type")})
    classes = {k: 0 for k in FAILURE_CLASSES}
    for r in rows:
        if r["failure"] in classes:
            classes[r["failure"]] += 1
    return {"trials": rows, "classes": classes}


def failure_markdown(cases, methods, pairs=()) -> str:
    """Failure counts per method and, for each pair ``(a, b)``, the classes of the trials
    ``a`` failed and ``b`` held, and the reverse."""
    counts = failure_counts(cases, methods)
    if not counts:
        return ""
    lines = ["| method | lifts | held | " + " | ".join(FAILURE_CLASSES)
             + " | failed with a phantom contact | held with one | fingertip held/lifts | "
             "power held/lifts |", "|---" * (len(FAILURE_CLASSES) + 7) + "|"]
    for m, c in counts.items():
        t = c["types"]
        lines.append(f"| {m} | {c['lifts']} | {c['held']} | "
                     + " | ".join(str(c["classes"][k]) for k in FAILURE_CLASSES)
                     + f" | {c['phantom_failed']} | {c['phantom_held']} | "
                     f"{t['fingertip'][0]}/{t['fingertip'][1]} | {t['power'][0]}/{t['power'][1]} |")
    for a, b in pairs:
        if a not in counts or b not in counts:
            continue
        lines += ["", f"Trials (same object, view and rank) that {a} failed and {b} held, and "
                  "the reverse, by the failing method's failure class:", "",
                  "| failed | held | trials | " + " | ".join(FAILURE_CLASSES)
                  + " | with a phantom contact |", "|---" * (len(FAILURE_CLASSES) + 4) + "|"]
        for x, y in ((a, b), (b, a)):
            d = discordant_failures(cases, x, y)
            lines.append(f"| {x} | {y} | {len(d['trials'])} | "
                         + " | ".join(str(d["classes"][k]) for k in FAILURE_CLASSES)
                         + f" | {sum(r['phantom'] for r in d['trials'])} |")
    return "\n".join(lines) + "\n"
