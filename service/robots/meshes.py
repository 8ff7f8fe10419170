"""Find and read the mesh files a URDF's collision elements name, and reduce each to its convex hull.

A filename may be ``package://PKG/REST`` (resolved against ``--package-path`` folders, then ``ROS_PACKAGE_PATH``,
then the URDF's own ancestors: a folder named PKG, or holding PKG), ``file://PATH``, an absolute path, or a path
relative to the URDF's folder. STL, OBJ, PLY and DAE (Collada) load with trimesh; a file holding several meshes
counts as their union. Only the hull is kept: the exact checker tests the solid hull (FCL ``Convex``), which
contains the mesh, so a mesh that is not watertight or manifold is still checked conservatively.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np

PACKAGE_PATH_ENV = "ROS_PACKAGE_PATH"
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".dae", ".off", ".glb", ".gltf")


class MeshProblem(Exception):
    """A mesh that cannot be used; the message names the file and the fix (the loader adds the link)."""


@dataclass(frozen=True, eq=False)
class MeshHull:
    """The convex hull of a mesh file at a scale: vertices (V, 3) in m and triangles (F, 3), in the mesh frame.
    ``solid`` is False for a flat mesh, whose own triangles are kept instead (a hull needs volume)."""

    path: Path
    vertices_m: np.ndarray
    faces: np.ndarray
    source_faces: int
    solid: bool = True


def search_paths(package_paths: Sequence[str | os.PathLike] = ()) -> tuple[Path, ...]:
    """``package_paths``, then the folders of ``$ROS_PACKAGE_PATH``, in that order."""
    env = [p for p in os.environ.get(PACKAGE_PATH_ENV, "").split(os.pathsep) if p]
    return tuple(Path(p).expanduser() for p in (*package_paths, *env))


def resolve_mesh(filename: str, urdf_path: Path, package_paths: Sequence[Path]) -> Path:
    """The file ``filename`` names (see the module docstring); MeshProblem saying where it looked otherwise."""
    if filename.startswith("package://"):
        package, _, rest = filename.removeprefix("package://").partition("/")
        tried = []
        for folder in (*package_paths, *Path(urdf_path).resolve().parents):
            for candidate in ((folder / rest) if folder.name == package else None, folder / package / rest):
                if candidate is not None:
                    tried.append(candidate)
                    if candidate.is_file():
                        return candidate
        raise MeshProblem(f"mesh {filename!r}: package {package!r} not found in --package-path folders, "
                          f"${PACKAGE_PATH_ENV} or the URDF's parent folders ({len(tried)} places tried); pass "
                          f"--package-path DIR with DIR/{package}/{rest} present (or set {PACKAGE_PATH_ENV})")
    path = Path(unquote(urlparse(filename).path)) if filename.startswith("file://") else Path(filename)
    if not path.is_absolute():
        path = Path(urdf_path).parent / path
    if not path.is_file():
        raise MeshProblem(f"mesh file {filename!r} not found (looked at {path}); fix the filename or copy the mesh "
                          "there")
    return path


def load_hull(path: Path, scale: np.ndarray | None = None) -> MeshHull:
    """The convex hull of the mesh file ``path`` scaled by ``scale`` (3,) -> MeshHull; MeshProblem if unusable."""
    import trimesh
    from scipy.spatial import ConvexHull, QhullError

    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshProblem(f"mesh file {path.name!r} has an unsupported format; expected one of "
                          f"{', '.join(MESH_SUFFIXES)} (convert it, e.g. with trimesh or meshlab)")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as error:  # trimesh raises ValueError, KeyError, its own errors, XML errors for DAE, ...
        raise MeshProblem(f"mesh file {path.name!r} cannot be read ({type(error).__name__}: {error}); expected a "
                          "valid mesh file") from error
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0 or len(vertices) < 3:
        raise MeshProblem(f"mesh file {path.name!r} holds no triangles; expected a surface mesh")
    if not np.isfinite(vertices).all():
        raise MeshProblem(f"mesh file {path.name!r} has non-finite vertex coordinates; fix or re-export the mesh")
    if scale is not None:
        vertices = vertices * np.asarray(scale, dtype=float)
    used = vertices[np.unique(faces)]
    try:
        hull = ConvexHull(used)
        hull_vertices = used[hull.vertices]
        index = {int(v): k for k, v in enumerate(hull.vertices)}
        hull_faces = np.vectorize(index.__getitem__)(hull.simplices).astype(np.int64)
        solid = True
    except QhullError:  # flat (a plate, a single triangle): keep the surface itself, checked as a triangle mesh
        hull_vertices, hull_faces, solid = vertices, faces, False
    extent = float(np.ptp(hull_vertices, axis=0).max())
    if not extent > 0:
        raise MeshProblem(f"mesh file {path.name!r} has zero extent at scale {scale}; expected a mesh of size > 0")
    return MeshHull(path=path, vertices_m=hull_vertices, faces=hull_faces, source_faces=len(faces), solid=solid)
