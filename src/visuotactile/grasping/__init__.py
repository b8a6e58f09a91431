"""Grasp planning and execution with a simulated Barrett hand (GraspIt!'s procedure, rebuilt).

Watkins-Valls et al. 2019 plan Barrett-hand grasps on each completed mesh with GraspIt!,
execute them on the true mesh, and lift the object with the real hand.  The hand itself
(kinematics, collision, approach to contact and autoGrasp) is :mod:`visuotactile.hand`,
which sensing uses too; the grasping stages, one module each:

* :mod:`.quality` - the epsilon and volume wrench-space metrics;
* :mod:`.planner` - sampled approaches, ranked by GraspIt!'s energy or by :mod:`.ranking`;
* :mod:`.ranking` - robust ranking levers: the network's confidence at the contacts, quality
  under palm-pose errors (``plan_grasps(..., ranking="...")``);
* :mod:`.table` - the table's plane, gravity and box, and which hand poses it leaves feasible;
* :mod:`.execution` - the paper's execution protocol and its pose and joint errors;
* :mod:`.lift` - a MuJoCo lift test on a CoACD decomposition (physics imported lazily);
* :mod:`.statistics` - Wilson intervals of lift success and McNemar's paired test;
* :mod:`.touch_focus` - where a guarded touch is worth most to a grasp (near the planned
  grasps' contacts), which weighs active touch's scores;
* :mod:`.evaluate` - ``visuotactile grasp evaluate`` (Tables III, IV and V);
* :mod:`.plan` - grasps for a user's data: ranked grasps on a completion, in the user's
  frame, with the network's confidence (``visuotactile grasp plan``).

>>> import trimesh
>>> from visuotactile.grasping import plan_grasps
>>> ball = trimesh.creation.icosphere(3, radius=0.04)
>>> best = plan_grasps(ball, n_directions=2)[0]
>>> bool(best.epsilon > 0)
True
"""
from ..hand import (CONTACT_THRESHOLD, JOINT_NAMES, LINK_NAMES, BarrettHand, Contacts,
                    HandConfig, ObjectCollider, approach_to_contact, auto_grasp,
                    palm_pose_from_approach)
from .execution import Execution, execute_grasp, grasp_errors
from .plan import PlannedGrasp, plan_grasps_for
from .planner import Grasp, fibonacci_sphere, plan_grasps
from .quality import GraspQuality, grasp_quality
from .ranking import DEFAULT_RANKING, RANKINGS, default_ranking, parse_ranking, rank_grasps

__all__ = ["BarrettHand", "HandConfig", "JOINT_NAMES", "LINK_NAMES", "palm_pose_from_approach",
           "ObjectCollider", "Contacts", "CONTACT_THRESHOLD", "approach_to_contact", "auto_grasp",
           "GraspQuality", "grasp_quality", "Grasp", "plan_grasps", "fibonacci_sphere",
           "Execution", "execute_grasp", "grasp_errors", "PlannedGrasp", "plan_grasps_for",
           "RANKINGS", "DEFAULT_RANKING", "default_ranking", "parse_ranking", "rank_grasps"]
