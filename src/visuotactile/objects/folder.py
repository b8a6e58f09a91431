"""Meshes from a folder: flat folders of mesh files, and the YCB layout.

Two layouts are recognised, and may be mixed:

* flat files ``NAME.stl``, ``NAME.ply``, ``NAME.obj`` or ``NAME.off``, named after the
  file's stem (``025_mug.stl`` -> ``"025_mug"``);
* the YCB Object and Model Set as unpacked (Calli et al. 2015,
  ``OBJECT/google_16k/nontextured.stl``), named after the object folder
  (``025_mug/google_16k/nontextured.stl`` -> ``"025_mug"``).  The other files of such an
  object folder (``textured.obj``, the ``poisson/`` and ``tsdf/`` reconstructions, ...)
  are alternatives of the same object and are skipped.

Listing is separate from loading: :func:`list_meshes` returns light :class:`MeshSource`
records (a name and a path) that a dataset builder can hand to worker processes, each of
which calls :func:`load_mesh` on its share.

Every loaded mesh is in metres and centred: the centre of its axis-aligned bounding box
is moved to the origin (rather than the centroid, which depends on how densely each part
was scanned and is undefined for open meshes); the offset removed is kept in
``mesh.metadata["center_offset"]``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Union

import numpy as np
import trimesh

from ..errors import InputError
from ..io import read_mesh

__all__ = [
    "MESH_EXTENSIONS",
    "MAX_EXTENT",
    "MeshSource",
    "list_meshes",
    "iter_meshes",
    "load_mesh",
    "load_mesh_folder",
]

#: mesh file extensions found in a folder
MESH_EXTENSIONS = (".stl", ".ply", ".obj", ".off")
#: largest bounding-box side (metres) accepted; anything larger is taken to be in
#: millimetres (no hand-held object is 2 m long, most mesh files in mm are)
MAX_EXTENT = 2.0
#: smallest bounding-box side (metres) for a mesh to enclose a volume
MIN_EXTENT = 1e-6
#: where the YCB layout keeps the mesh of one object, relative to its folder
YCB_MESH = Path("google_16k") / "nontextured.stl"


@dataclass(frozen=True)
class MeshSource:
    """A mesh file and the name its object goes by.

    Parameters
    ----------
    name : str
        Object name, unique within a listing (e.g. ``"025_mug"``).
    path : Path
        The mesh file.
    """

    name: str
    path: Path


def list_meshes(path, recursive: bool = True) -> list[MeshSource]:
    """List the meshes in a folder without loading them.

    Parameters
    ----------
    path : str or Path
        A folder (flat files and/or the YCB layout), or a single mesh file.
    recursive : bool
        Also look in sub-folders (needed for the YCB layout).

    Returns
    -------
    list of MeshSource
        Sorted by name.

    Raises
    ------
    InputError
        If ``path`` does not exist, or holds no mesh file.
    """
    root = Path(path).resolve()
    if root.is_file():
        if root.suffix.lower() not in MESH_EXTENSIONS:
            raise InputError(f"{root}: not a mesh file; expected one of "
                             f"{', '.join(MESH_EXTENSIONS)}")
        return [MeshSource(_ycb_name(root) or root.stem, root)]
    if not root.is_dir():
        raise InputError(f"{root}: no such folder")

    files = sorted(p for p in (root.rglob("*") if recursive else root.iterdir())
                   if p.is_file() and p.suffix.lower() in MESH_EXTENSIONS
                   and not any(part.startswith(".") for part in p.relative_to(root).parts))
    # a YCB object folder contributes exactly its google_16k/nontextured.stl; its other
    # files are alternative versions of the same object.  The object folder may be the
    # root itself, or even above it (a listing of OBJECT/google_16k/).
    ycb_objects = {p.parents[1]: p for p in files if _ycb_name(p)}
    sources = []
    for p in files:
        owner = next((d for d in p.parents if d in ycb_objects), None)
        if owner is None:
            sources.append(MeshSource(p.stem, p))
        elif ycb_objects[owner] == p:
            sources.append(MeshSource(owner.name, p))
    if not sources:
        where = "or its sub-folders " if recursive else ""
        raise InputError(f"{root}: no mesh files ({', '.join(MESH_EXTENSIONS)}) found in "
                         f"the folder {where}; expected flat mesh files or the YCB layout "
                         f"OBJECT/{YCB_MESH.as_posix()}")
    return _unique_names(sources, root)


def _ycb_name(path: Path):
    """The object name of a YCB-layout mesh file, or None for any other file."""
    if path.parts[-2:] == YCB_MESH.parts and len(path.parts) > 2:
        return path.parts[-3]
    return None


def _unique_names(sources: list[MeshSource], root: Path) -> list[MeshSource]:
    """Disambiguate equal names (``a/model.obj``, ``b/model.obj``) by their folders."""
    counts: dict[str, int] = {}
    for s in sources:
        counts[s.name] = counts.get(s.name, 0) + 1
    renamed = []
    for s in sources:
        if counts[s.name] > 1:
            parts = s.path.relative_to(root).with_suffix("").parts
            s = MeshSource("_".join(parts), s.path)
        renamed.append(s)
    names = [s.name for s in renamed]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{root}: several meshes would be named {', '.join(dup)} (e.g. "
                         "mug.stl and mug.obj side by side); expected one file per object")
    return sorted(renamed, key=lambda s: s.name)


def load_mesh(source: Union[MeshSource, str, Path], scale: float = 1.0) -> trimesh.Trimesh:
    """Load one mesh, check that it is a usable solid object, and centre it.

    Parameters
    ----------
    source : MeshSource, str or Path
        The mesh to load; a bare path is named as :func:`list_meshes` would name it.
    scale : float
        Factor applied to the file's coordinates to get metres (0.001 for files in
        millimetres).

    Returns
    -------
    trimesh.Trimesh
        In metres, its bounding-box centre at the origin; ``metadata`` holds ``name``,
        ``source`` (the file) and ``center_offset`` (the translation removed, metres).

    Raises
    ------
    InputError
        If the file cannot be read, is empty, has fewer than 4 triangles, non-finite
        vertices or no extent along some axis (a flat or degenerate mesh), or is larger
        than :data:`MAX_EXTENT` (likely millimetres).
    """
    if not isinstance(source, MeshSource):
        path = Path(source)
        source = MeshSource(_ycb_name(path.resolve()) or path.stem, path)
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"scale must be a positive number; got {scale}")
    mesh = read_mesh(source.path)  # raises for unreadable, empty, non-finite
    if scale != 1.0:
        mesh.apply_scale(scale)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) < 4:
        raise InputError(f"{source.path}: mesh has {len(mesh.faces)} triangles; a closed "
                         "object needs at least 4")
    extents = mesh.extents
    if extents.min() < MIN_EXTENT:
        raise InputError(f"{source.path}: mesh is degenerate: its bounding box is "
                         f"{_mm(extents)} mm, flat along axis {'xyz'[int(extents.argmin())]}; "
                         "expected a solid object")
    if extents.max() > MAX_EXTENT:
        raise InputError(
            f"{source.path}: mesh bounding box is {extents.round(3).tolist()} units, larger "
            f"than {MAX_EXTENT} m; the file is probably in millimetres: load it with "
            f"scale=0.001 (or rescale the file to metres)")
    offset = mesh.bounds.mean(axis=0)
    mesh.apply_translation(-offset)
    mesh.metadata.update(name=source.name, source=str(source.path), center_offset=offset)
    return mesh


def _mm(extents) -> str:
    return " x ".join(f"{1000 * e:.3g}" for e in extents)


def iter_meshes(path, recursive: bool = True, scale: float = 1.0,
                skip_invalid: bool = False) -> Iterator[tuple[str, trimesh.Trimesh]]:
    """Load the meshes of a folder one at a time, in name order.

    Parameters
    ----------
    path : str or Path
        Folder (or single mesh file), as for :func:`list_meshes`.
    recursive : bool
        Also look in sub-folders.
    scale : float
        Passed to :func:`load_mesh`.
    skip_invalid : bool
        Skip meshes :func:`load_mesh` rejects, with a warning naming each and why,
        instead of raising.

    Yields
    ------
    (name, trimesh.Trimesh)
        Each mesh centred and in metres.
    """
    for source in list_meshes(path, recursive=recursive):
        try:
            mesh = load_mesh(source, scale=scale)
        except InputError as exc:
            if not skip_invalid:
                raise
            warnings.warn(f"skipping mesh {source.name!r}: {exc}", stacklevel=2)
            continue
        yield source.name, mesh


def load_mesh_folder(path, recursive: bool = True, scale: float = 1.0,
                     skip_invalid: bool = False) -> list[tuple[str, trimesh.Trimesh]]:
    """Load every mesh of a folder.

    Parameters
    ----------
    path : str or Path
        Folder of flat mesh files and/or the YCB layout, or a single mesh file.
    recursive : bool
        Also look in sub-folders.
    scale : float
        Factor to metres, for folders in other units (0.001 for millimetres).
    skip_invalid : bool
        Skip unusable meshes with a warning instead of raising.

    Returns
    -------
    list of (name, trimesh.Trimesh)
        Sorted by name; each mesh centred on its bounding box, in metres.

    Raises
    ------
    InputError
        If the folder holds no mesh, if every mesh was skipped, or (unless
        ``skip_invalid``) if one mesh cannot be used.

    Examples
    --------
    >>> meshes = load_mesh_folder("../shared/ycb")  # doctest: +SKIP
    >>> meshes[0][0]  # doctest: +SKIP
    '002_master_chef_can'
    """
    meshes = list(iter_meshes(path, recursive=recursive, scale=scale,
                              skip_invalid=skip_invalid))
    if not meshes:
        raise InputError(f"{path}: none of the mesh files could be used")
    return meshes
