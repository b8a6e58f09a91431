"""Where meshes come from.

* :mod:`~visuotactile.objects.folder`: folders of mesh files, flat or in the YCB layout,
  listed as light :class:`MeshSource` records and loaded centred, in metres;
* :mod:`~visuotactile.objects.shapes`: the paper's geometric-shapes set, objects whose
  front and back halves differ (Watkins-Valls et al. 2019, Section IV);
* :mod:`~visuotactile.objects.procedural`: an unlimited supply of household-like objects
  (boxes, cans, bottles, cups, mugs, bowls, vases, ...).

Every source gives ``(name, trimesh.Trimesh)`` pairs.
"""
from .folder import MeshSource, iter_meshes, list_meshes, load_mesh, load_mesh_folder
from .procedural import procedural_object, procedural_objects
from .shapes import (SHAPES_VIEW_ORIENTATIONS, geometric_shape, geometric_shapes, shape_views,
                     two_part_shape)

__all__ = [
    "MeshSource",
    "list_meshes",
    "iter_meshes",
    "load_mesh",
    "load_mesh_folder",
    "geometric_shape",
    "geometric_shapes",
    "two_part_shape",
    "shape_views",
    "SHAPES_VIEW_ORIENTATIONS",
    "procedural_object",
    "procedural_objects",
]
