"""Read a serial-chain URDF (yourdfpy) into joints, links and collision primitives."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from service.errors import URDFError
from service.robots.geometry import LinkShape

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
    """A URDF reduced to what planning needs: links in chain order (root first), joints, shapes."""

    robot_name: str
    urdf_text: str
    sha256: str
    link_names: tuple[str, ...]
    joints: tuple[ChainJoint, ...]
    shapes: tuple[LinkShape, ...]

    @property
    def actuated_joints(self) -> tuple[ChainJoint, ...]:
        return tuple(j for j in self.joints if j.actuated_index is not None)


def load_urdf(path: Path) -> ParsedURDF:
    """Parse ``path``; raise URDFError naming the element when it is not a planning-ready serial chain."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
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
    link_names, chain = _serial_chain(urdf, path)
    link_index = {name: i for i, name in enumerate(link_names)}
    joints = []
    actuated = 0
    for joint in chain:
        joints.append(_chain_joint(joint, link_index, actuated, path))
        if joint.type != "fixed":
            actuated += 1
    if actuated == 0:
        raise URDFError(f"URDF {path} has no actuated joint; expected at least one revolute, continuous "
                        "or prismatic joint")
    shapes = []
    for name in link_names:
        shapes.extend(_link_shapes(urdf.link_map[name], link_index[name], path))
    return ParsedURDF(robot_name=urdf.robot.name, urdf_text=text,
                      sha256=hashlib.sha256(text.encode()).hexdigest(), link_names=tuple(link_names),
                      joints=tuple(joints), shapes=tuple(shapes))


def _serial_chain(urdf: yourdfpy.URDF, path: Path) -> tuple[list[str], list]:
    children_of: dict[str, list] = {name: [] for name in urdf.link_map}
    child_links = set()
    for joint in urdf.robot.joints:
        for end in (joint.parent, joint.child):
            if end not in urdf.link_map:
                raise URDFError(f"URDF {path}: joint {joint.name!r} refers to link {end!r}, which is not defined")
        children_of.setdefault(joint.parent, []).append(joint)
        child_links.add(joint.child)
    roots = [name for name in urdf.link_map if name not in child_links]
    if len(roots) != 1:
        raise URDFError(f"URDF {path} must be a single serial chain with one root link; found roots {roots}")
    link_names, chain = [roots[0]], []
    while children_of.get(link_names[-1]):
        joints = children_of[link_names[-1]]
        if len(joints) > 1:
            raise URDFError(f"URDF {path} is not a single serial chain: link {link_names[-1]!r} has "
                            f"{len(joints)} child joints ({', '.join(j.name for j in joints)}); expected one")
        chain.append(joints[0])
        link_names.append(joints[0].child)
    if len(link_names) != len(urdf.link_map):
        missing = sorted(set(urdf.link_map) - set(link_names))
        raise URDFError(f"URDF {path}: links {missing} are not on the chain from root {roots[0]!r}")
    return link_names, chain


def _chain_joint(joint, link_index: dict[str, int], actuated: int, path: Path) -> ChainJoint:
    if joint.type not in SUPPORTED_JOINT_TYPES:
        raise URDFError(f"URDF {path}: joint {joint.name!r} has type {joint.type!r}; expected one of "
                        f"{', '.join(SUPPORTED_JOINT_TYPES)}")
    if joint.mimic is not None:
        raise URDFError(f"URDF {path}: joint {joint.name!r} uses <mimic>, which is not supported")
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    if not np.isfinite(origin).all():
        raise URDFError(f"URDF {path}: joint {joint.name!r} has a non-finite <origin>")
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    lower = upper = velocity = None
    if joint.type != "fixed":
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise URDFError(f"URDF {path}: joint {joint.name!r} has a zero <axis>")
        axis = axis / norm
        limit = joint.limit
        if limit is None or limit.velocity is None or not (0 < limit.velocity < np.inf):
            raise URDFError(f"URDF {path}: joint {joint.name!r} lacks a <limit velocity=...> > 0 (rad/s or m/s)")
        velocity = float(limit.velocity)
        if joint.type in ("revolute", "prismatic"):
            if (limit.lower is None or limit.upper is None or not limit.lower < limit.upper
                    or not np.isfinite([limit.lower, limit.upper]).all()):
                raise URDFError(f"URDF {path}: joint {joint.name!r} ({joint.type}) lacks joint limits; "
                                "expected <limit lower=... upper=...>, finite, with lower < upper")
            lower, upper = float(limit.lower), float(limit.upper)
    return ChainJoint(name=joint.name, joint_type=joint.type, origin=origin, axis=axis,
                      parent_link_index=link_index[joint.parent], child_link_index=link_index[joint.child],
                      actuated_index=None if joint.type == "fixed" else actuated,
                      lower=lower, upper=upper, velocity_limit=velocity)


def _link_shapes(link, index: int, path: Path) -> list[LinkShape]:
    raw = []
    for k, collision in enumerate(link.collisions):
        geometry = collision.geometry
        origin = np.eye(4) if collision.origin is None else np.asarray(collision.origin, dtype=float)
        label = collision.name or f"#{k}"
        if geometry.mesh is not None:
            raise URDFError(
                f"URDF {path}: link {link.name!r} collision {label!r} is a mesh; c2g needs primitive "
                "collision geometry: approximate each mesh by boxes, spheres, cylinders or capsules "
                "(a capsule is a <cylinder> plus a <sphere> of the same radius at each end of its axis)")
        if geometry.sphere is not None:
            raw.append(LinkShape(index, link.name, "sphere", origin, radius_m=float(geometry.sphere.radius)))
        elif geometry.cylinder is not None:
            raw.append(LinkShape(index, link.name, "cylinder", origin, radius_m=float(geometry.cylinder.radius),
                                 length_m=float(geometry.cylinder.length)))
        elif geometry.box is not None:
            raw.append(LinkShape(index, link.name, "box", origin,
                                 size_m=tuple(float(v) for v in geometry.box.size)))
        else:
            raise URDFError(f"URDF {path}: link {link.name!r} collision {label!r} has no geometry")
    for shape in raw:
        sizes = [shape.radius_m] if shape.kind == "sphere" else (
            [shape.radius_m, shape.length_m] if shape.kind == "cylinder" else list(shape.size_m))
        if not (np.isfinite(shape.origin).all() and all(np.isfinite(v) and v > 0 for v in sizes)):
            raise URDFError(f"URDF {path}: link {link.name!r} has a {shape.kind} collision with a non-finite "
                            f"origin or a size that is not > 0 ({sizes})")
    return _merge_capsules(raw)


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
                                    radius_m=radius, length_m=cylinder.length_m))
    return merged + [shape for k, shape in enumerate(shapes) if k not in used]
