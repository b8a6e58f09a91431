"""Executing a planned grasp on the true object, and how far the outcome is from the plan.

Watkins-Valls et al. 2019 (section "Grasp Comparison in Simulation") plan on a completion,
then remove it, insert the ground-truth mesh in its place and execute:

1. the hand is placed 20 cm back from the planned pose along the approach direction (on a
   table, nearer where that start would put the hand inside the table top: an approach
   that rises towards the object, backed off, sinks into the table; the hand then starts
   as far back as it is clear, :func:`visuotactile.hand.motion.clear_start`, as a robot
   shortens its pre-grasp standoff);
2. the planned spread is set (fingers open; on a table, the fingers take the grasp's
   pre-shape, :attr:`visuotactile.grasping.planner.Grasp.preshape`, as the planner did);
3. the hand moves along the approach until contact or a maximum approach distance;
4. the fingers close from there to the planned joint values (stopping at contact);
5. each finger keeps closing until contact or its joint limit.

They report the L2 distance between planned and realised palm and fingertip positions
(Table III, mm) and the mean error over the hand's 7 joints (Table IV, degrees).

On a table (the table-top benchmark of issue 19) the table is an obstacle of the execution:
the hand's approach and its fingers stop on it as they stop on the object
(``obstacles``, a collider of the object and the table top together), while the grasp's
contacts and quality are those with the object alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..hand.motion import SLIDE_REACH, approach_to_contact, auto_grasp, clear_start, slide_grasp
from ..hand.collision import Contacts, ObjectCollider
from ..hand.kinematics import BarrettHand, HandConfig
from .planner import Grasp
from .quality import GraspQuality, grasp_quality, object_frame

__all__ = ["Execution", "execute_grasp", "grasp_errors", "BACKOFF", "OVERSHOOT"]

#: how far back along the approach the hand starts (the paper's 20 cm), metres
BACKOFF = 0.20
#: how far past the planned palm position the approach may go before giving up, metres
OVERSHOOT = 0.05


@dataclass(frozen=True)
class Execution:
    """The outcome of executing a planned grasp.

    Parameters
    ----------
    planned : Grasp
        The grasp as planned (on a completion).
    pose : (4, 4) float
        Realised palm pose.
    config : HandConfig
        Realised joint values.
    touched : bool
        Whether the approach ended on a contact (False: it ran to the maximum distance).
    contacts : Contacts
        Contacts with the true object.
    quality : GraspQuality
        Epsilon and volume on the true object.
    pose_error : float
        Mean L2 distance over the palm and the three fingertips, planned vs realised (m).
    joint_error : float
        Mean absolute difference over the 7 joints (rad).
    """

    planned: Grasp
    pose: np.ndarray
    config: HandConfig
    touched: bool
    contacts: Contacts
    quality: GraspQuality
    pose_error: float
    joint_error: float

    @property
    def pose_error_mm(self) -> float:
        return 1000.0 * self.pose_error

    @property
    def joint_error_deg(self) -> float:
        return float(np.rad2deg(self.joint_error))


def grasp_errors(hand: BarrettHand, planned_pose, planned: HandConfig, pose, realised: HandConfig):
    """The paper's pose and joint errors between a planned and a realised grasp.

    Parameters
    ----------
    hand : BarrettHand
    planned_pose, pose : (4, 4) float
        Planned and realised palm poses.
    planned, realised : HandConfig
        Planned and realised joint values.

    Returns
    -------
    pose_error : float
        Mean over the palm centre and the three fingertips of the L2 distance (metres).
    joint_error : float
        Mean over the 7 joints of the absolute difference (radians).
    """
    a = hand.keypoints(planned, planned_pose)
    b = hand.keypoints(realised, pose)
    pose_error = float(np.linalg.norm(a - b, axis=1).mean())
    joint_error = float(np.abs(planned.to_array() - realised.to_array()).mean())
    return pose_error, joint_error


def execute_grasp(grasp: Grasp, collider: ObjectCollider, backoff: float = BACKOFF,
                  overshoot: float = OVERSHOOT, center=None,
                  radius: float | None = None,
                  obstacles: ObjectCollider | None = None) -> Execution:
    """Execute a planned grasp on an object with the paper's protocol.

    Parameters
    ----------
    grasp : Grasp
        Planned grasp, in the same frame as ``collider``'s mesh.
    collider : ObjectCollider
        The true object.
    backoff : float
        Start distance behind the planned palm position along the approach (metres).
    overshoot : float
        The approach gives up this far past the planned palm position (metres).
    center, radius : optional
        The true object's centre of mass and largest radius for the quality (computed if
        omitted).
    obstacles : ObjectCollider, optional
        Everything the moving hand stops on (the object and its table,
        :func:`visuotactile.grasping.table.table_slab`); the object alone if omitted.

    Returns
    -------
    Execution
    """
    if not (backoff >= 0 and overshoot >= 0):
        raise InputError(f"backoff and overshoot must be non-negative metres; "
                         f"got {backoff}, {overshoot}")
    hand = collider.hand
    moving = collider if obstacles is None else obstacles
    # the posture the planner approached with: the open hand, or the grasp's pre-shape
    open_hand = grasp.approach_config
    start, backoff = clear_start(moving, grasp.pose, open_hand, backoff)
    # a sliding grasp's palm ended up to SLIDE_REACH from where its approach landed
    reach = 0.0 if grasp.slide is None else SLIDE_REACH
    pose, touched = approach_to_contact(moving, start, open_hand,
                                        max_distance=backoff + overshoot + reach)
    # close to the planned joints, stopping at contact, then on to contact or the limits;
    # a sliding grasp's palm follows the fingertips down to the table it was planned with
    if grasp.slide is None:
        config = auto_grasp(moving, pose, open_hand, target=grasp.config)
    else:
        pose, config = slide_grasp(moving, pose, open_hand, grasp.slide, target=grasp.config)
    config = auto_grasp(moving, pose, config)
    contacts = collider.contacts(hand.link_poses(config, pose))
    if center is None or radius is None:
        center, radius = object_frame(collider.mesh)
    quality = grasp_quality(contacts.points, contacts.normals, center, radius)
    pose_error, joint_error = grasp_errors(hand, grasp.pose, grasp.config, pose, config)
    return Execution(grasp, pose, config, touched, contacts, quality, pose_error, joint_error)
