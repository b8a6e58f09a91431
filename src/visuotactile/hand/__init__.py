"""The simulated Barrett hand: kinematics, collision, and its two guarded motions.

The hand is used twice along the data flow: to *sense* (guarded moves behind an object give
the tactile contacts of the paper's live protocol, :mod:`visuotactile.sensing.guarded_touch`)
and to *grasp* (:mod:`visuotactile.grasping`).  It therefore lives below both, so that a
sensor never imports the grasp planner.

* :mod:`.kinematics` - the BH8-280: joints, limits, forward kinematics, collision primitives;
* :mod:`.collision` - python-fcl queries and contacts against an object, built once;
* :mod:`.motion` - approach to contact and GraspIt!'s autoGrasp (with breakaway).
"""
from .collision import CONTACT_THRESHOLD, Contacts, ObjectCollider
from .kinematics import JOINT_NAMES, LINK_NAMES, BarrettHand, HandConfig, palm_pose_from_approach
from .motion import approach_to_contact, auto_grasp

__all__ = ["BarrettHand", "HandConfig", "JOINT_NAMES", "LINK_NAMES", "palm_pose_from_approach",
           "ObjectCollider", "Contacts", "CONTACT_THRESHOLD", "approach_to_contact", "auto_grasp"]
