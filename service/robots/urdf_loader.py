"""Read a URDF (yourdfpy) into the planned serial chain: joints, links and collision shapes (primitives, mesh hulls)."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from service.errors import URDFError
from service.robots.geometry import LinkShape
from service.robots.meshes import MeshProblem, load_hull, resolve_mesh, search_paths
from service.robots.urdf_tree import ChainSelection, select_chain

SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
_CAPSULE_TOLERANCE_M = 1e-6


@dataclass(frozen=True, eq=False)
class ChainJoint:
    """One joint of the serial chain, in order from the root.

    ``origin`` (4, 4) is the child frame in the parent frame at q = 0; ``axis`` (3,) a unit vector in
    the child frame. ``actuated_index`` is the joint's column in a configuration, None when fixed.
    ``lower``/``upper`` are None for continuous and fixed joints.
    """

    name: str
    joint_type: str
    origin: np.ndarray
    axis: np.ndarray
    parent_link_index: int
    child_link_index: int
    actuated_index: int | None
    lower: float | None
    upper: float | None
    velocity_limit: float | None


@dataclass(frozen=True, eq=False)
class ParsedURDF:
    """A URDF reduced to what planning needs: the planned chain's links (base first), joints and shapes.

    Geometry of links off the chain rides on its chain link (``LinkShape.source_link`` names the URDF link);
    ``locked_joints`` are the off-chain actuated joints and the values (rad or m) they are held at, and
    ``riders`` maps each off-chain link to the chain link it rides on.
    """

    robot_name: str
    urdf_text: str
    sha256: str
    link_names: tuple[str, ...]
    joints: tuple[ChainJoint, ...]
    shapes: tuple[LinkShape, ...]
    locked_joints: tuple[tuple[str, float], ...] = ()
    riders: tuple[tuple[str, str], ...] = ()
    mimic_followers: tuple[str, ...] = ()

    @property
    def actuated_joints(self) -> tuple[ChainJoint, ...]:
        return tuple(j for j in self.joints if j.actuated_index is not None)

    @property
    def base_link(self) -> str:
        return self.link_names[0]

    @property
    def tip_link(self) -> str:
        return self.link_names[-1]

    def summary(self) -> str:
        """One line: the chain, its joints, what rides on it and what is locked."""
        joints = ", ".join(j.name for j in self.actuated_joints)
        locked = ", ".join(f"{name}={value:g}" for name, value in self.locked_joints) or "none"
        return (f"chain {self.base_link} -> {self.tip_link} ({len(self.actuated_joints)} actuated joints: {joints}); "
                f"{len(self.riders)} links ride on it; locked: {locked}")


def load_urdf(path: Path, selection: ChainSelection | None = None,
              package_paths: Sequence[str | os.PathLike] = ()) -> ParsedURDF:
    """Parse ``path`` and pick its planned chain (``selection``; see service.robots.urdf_tree); meshes are found
    through ``package_paths`` (see service.robots.meshes). Raise URDFError listing every problem, each with its
    fix, when the URDF is not planning-ready."""
    path = Path(path)
    selection = selection or ChainSelection()
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise URDFError(f"cannot read URDF {path}: {error}") from error
    try:  # yourdfpy silently "recovers" broken XML (a truncated file loads as a shorter robot)
        etree.fromstring(text.encode())
    except etree.XMLSyntaxError as error:
        raise URDFError(f"URDF {path} is not well-formed XML: {error}") from error
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as error:  # yourdfpy raises ValueError, lxml errors, ...
        raise URDFError(f"cannot parse URDF {path}: {error}") from error
    tree = select_chain(urdf, selection)
    problems = list(tree.problems)
    link_index = {name: i for i, name in enumerate(tree.links)}
    joints = []
    for joint in tree.joints:
        chain_joint, joint_problems = _chain_joint(joint, link_index, sum(j.actuated_index is not None for j in joints))
        problems.extend(joint_problems)
        joints.append(chain_joint)
    shapes = []
    searched = search_paths(package_paths)
    for name, (anchor, pose) in tree.anchors.items():
        link_shapes, link_problems = _link_shapes(urdf.link_map[name], link_index[anchor], anchor, pose, path,
                                                  searched)
        shapes.extend(link_shapes)
        problems.extend(link_problems)
    if problems:
        listed = "\n".join(f"  {k}. {problem}" for k, problem in enumerate(problems, 1))
        raise URDFError(f"URDF {path} cannot be planned for ({len(problems)} problem"
                        f"{'s' if len(problems) > 1 else ''}):\n{listed}")
    order = {name: k for k, name in enumerate(tree.links)}
    shapes.sort(key=lambda shape: order[shape.link_name])
    return ParsedURDF(robot_name=urdf.robot.name, urdf_text=text,
                      sha256=hashlib.sha256(text.encode()).hexdigest(), link_names=tuple(tree.links),
                      joints=tuple(joints), shapes=tuple(shapes),
                      locked_joints=tuple(sorted(tree.locked.items())),
                      riders=tuple((link, anchor) for link, (anchor, _) in tree.anchors.items() if link != anchor),
                      mimic_followers=tuple(sorted(tree.followers)))


def _chain_joint(joint, link_index: dict[str, int], actuated: int) -> tuple[ChainJoint, list[str]]:
    """The chain joint, and the problems with it (each with its fix)."""
    problems = []
    if joint.type not in SUPPORTED_JOINT_TYPES:
        problems.append(f"joint {joint.name!r} has type {joint.type!r}; expected one of "
                        f"{', '.join(SUPPORTED_JOINT_TYPES)}")
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    if not np.isfinite(origin).all():
        problems.append(f"joint {joint.name!r} has a non-finite <origin>; give finite xyz and rpy")
        origin = np.eye(4)
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    lower = upper = velocity = None
    actuated_type = joint.type in ("revolute", "continuous", "prismatic")
    if actuated_type:
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            problems.append(f"joint {joint.name!r} has a zero <axis>; give a non-zero xyz")
        else:
            axis = axis / norm
        limit = joint.limit
        if limit is None or limit.velocity is None or not (0 < limit.velocity < np.inf):
            problems.append(f"joint {joint.name!r} lacks a <limit velocity=...> > 0 (rad/s or m/s); add one")
        else:
            velocity = float(limit.velocity)
        if joint.type in ("revolute", "prismatic"):
            if (limit is None or limit.lower is None or limit.upper is None or not limit.lower < limit.upper
                    or not np.isfinite([limit.lower, limit.upper]).all()):
                problems.append(f"joint {joint.name!r} ({joint.type}) lacks joint limits; expected <limit lower=... "
                                "upper=...>, finite, with lower < upper")
            else:
                lower, upper = float(limit.lower), float(limit.upper)
    chain_joint = ChainJoint(name=joint.name, joint_type=joint.type, origin=origin, axis=axis,
                             parent_link_index=link_index[joint.parent], child_link_index=link_index[joint.child],
                             actuated_index=actuated if actuated_type else None,
                             lower=lower, upper=upper, velocity_limit=velocity)
    return chain_joint, problems


def _link_shapes(link, index: int, anchor: str, pose: np.ndarray, path: Path,
                 searched: tuple[Path, ...]) -> tuple[list[LinkShape], list[str]]:
    """Shapes of URDF ``link`` riding at ``pose`` (4, 4) on chain link ``anchor`` (index ``index``), and problems."""
    raw, problems = [], []
    rider = None if link.name == anchor else link.name
    for k, collision in enumerate(link.collisions):
        geometry = collision.geometry
        origin = pose @ (np.eye(4) if collision.origin is None else np.asarray(collision.origin, dtype=float))
        label = collision.name or f"#{k}"
        where = f"link {link.name!r} collision {label!r}"
        common = dict(link_index=index, link_name=anchor, origin=origin, source_link=rider)
        if geometry.mesh is not None:
            try:
                file = resolve_mesh(geometry.mesh.filename, path, searched)
                hull = load_hull(file, None if geometry.mesh.scale is None else np.asarray(geometry.mesh.scale))
            except MeshProblem as problem:
                problems.append(f"{where}: {problem}")
                continue
            raw.append(LinkShape(kind="mesh", hull_vertices_m=hull.vertices_m, hull_faces=hull.faces,
                                 mesh_file=str(file), **common))
        elif geometry.sphere is not None:
            raw.append(LinkShape(kind="sphere", radius_m=float(geometry.sphere.radius), **common))
        elif geometry.cylinder is not None:
            raw.append(LinkShape(kind="cylinder", radius_m=float(geometry.cylinder.radius),
                                 length_m=float(geometry.cylinder.length), **common))
        elif geometry.box is not None:
            raw.append(LinkShape(kind="box", size_m=tuple(float(v) for v in geometry.box.size), **common))
        else:
            problems.append(f"{where} has no geometry; give a box, sphere, cylinder or mesh")
    for shape in raw:
        sizes = {"sphere": [shape.radius_m], "cylinder": [shape.radius_m, shape.length_m], "mesh": [1.0]}.get(
            shape.kind, list(shape.size_m))
        if not (np.isfinite(shape.origin).all() and all(np.isfinite(v) and v > 0 for v in sizes)):
            problems.append(f"link {link.name!r} has a {shape.kind} collision with a non-finite origin or a size "
                            f"that is not > 0 ({sizes}); fix its <origin> or size")
    return _merge_capsules(raw), problems


def _merge_capsules(shapes: list[LinkShape]) -> list[LinkShape]:
    """Replace each cylinder with a same-radius sphere at each axis end by one capsule."""
    used: set[int] = set()
    merged = []
    for i, cylinder in enumerate(shapes):
        if cylinder.kind != "cylinder":
            continue
        a, b, radius = cylinder.bounding_capsule()
        ends = []
        for end in (a, b):
            for j, sphere in enumerate(shapes):
                if (j not in used and j not in ends and sphere.kind == "sphere"
                        and abs(sphere.radius_m - radius) < _CAPSULE_TOLERANCE_M
                        and np.linalg.norm(sphere.origin[:3, 3] - end) < _CAPSULE_TOLERANCE_M):
                    ends.append(j)
                    break
        if len(ends) == 2:
            used.update([i, *ends])
            merged.append(LinkShape(cylinder.link_index, cylinder.link_name, "capsule", cylinder.origin,
                                    radius_m=radius, length_m=cylinder.length_m, source_link=cylinder.source_link))
    return merged + [shape for k, shape in enumerate(shapes) if k not in used]
