"""visuotactile: visuo-tactile 3D shape completion and grasp planning.

Implements Watkins-Valls, Varley and Allen, "Multi-Modal Geometric Learning for Grasping
and Manipulation" (ICRA 2019): from one depth view and a few tactile contacts, predict an
object's whole shape with a 3D CNN, mesh it, and plan Barrett-hand grasps on it.
"""
from .errors import InputError
from .grid import VoxelGrid

__version__ = "0.1.0"
__all__ = ["InputError", "VoxelGrid", "__version__"]
