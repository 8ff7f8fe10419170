"""Choose the planned serial chain in a URDF's kinematic tree, and what rides on it.

The chain runs from ``base`` (default: the root link) down to ``tip`` (default: the end of the longest
actuated chain below the base, stopping above a gripper, where two or more branches hold actuated joints, and
continued through a single line of fixed joints, such as a flange and a tool frame).
Every other link rides rigidly on its nearest chain link: fixed frames (tool0, flanges, cameras) as they are,
links behind actuated joints off the chain (gripper fingers, mimic joints) with those joints locked at a value
(``locks``; default: 0 when within the limits, else mid-range; a mimic joint follows its leader).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class ChainSelection:
    """Which chain to plan: link names (None: the defaults above) and locked joint values (rad or m)."""

    base: str | None = None
    tip: str | None = None
    locks: tuple[tuple[str, float], ...] = ()

    def as_json(self) -> dict:
        return {"base": self.base, "tip": self.tip, "locks": {name: value for name, value in self.locks}}


@dataclass
class TreeChain:
    """The outcome: chain links (base first), chain joints (URDF joint objects), locked joint values, each
    link's anchor (the chain link it rides on; chain links anchor themselves) with its pose there (4, 4), and the
    problems found (each with its fix)."""

    links: list[str] = field(default_factory=list)
    joints: list = field(default_factory=list)
    locked: dict[str, float] = field(default_factory=dict)
    followers: set[str] = field(default_factory=set)  # locked mimic joints, whose value follows their leader
    anchors: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


def _motion(joint, value: float) -> np.ndarray:
    """The joint's transform (4, 4) at ``value`` (rad or m), origin included."""
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    if joint.type not in ACTUATED_TYPES or value == 0.0:
        return origin
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if not norm > 0:
        return origin
    axis = axis / norm
    motion = np.eye(4)
    if joint.type == "prismatic":
        motion[:3, 3] = axis * value
    else:
        from service.robots.kinematics import axis_angle_rotations  # kinematics imports the loader, which imports us

        motion[:3, :3] = axis_angle_rotations(axis, np.array([value]))[0]
    return origin @ motion


def _default_lock(joint) -> float:
    limit = joint.limit
    if joint.type == "continuous" or limit is None or limit.lower is None or limit.upper is None:
        return 0.0
    return 0.0 if limit.lower <= 0.0 <= limit.upper else (float(limit.lower) + float(limit.upper)) / 2


def _actuated_below(link: str, children: dict[str, list]) -> bool:
    return any(j.type in ACTUATED_TYPES or _actuated_below(j.child, children) for j in children.get(link, []))


def _default_tip(base: str, children: dict[str, list]) -> tuple[str | None, int]:
    """The child link of the last actuated joint on the path below ``base`` with the most actuated, non-mimic
    joints (stopping at a gripper: a link with two or more branches holding actuated joints) -> (link, count)."""
    best: tuple[int, str | None] = (0, None)
    stack = [(base, 0, None)]
    while stack:
        link, count, last = stack.pop()
        branches = [j for j in children.get(link, [])
                    if j.type in ACTUATED_TYPES or _actuated_below(j.child, children)]
        if count > best[0]:
            best = (count, last)
        if len(branches) >= 2:
            continue
        for joint in reversed(children.get(link, [])):
            counts = joint.type in ACTUATED_TYPES and joint.mimic is None
            stack.append((joint.child, count + counts, joint.child if counts else last))
    return best[1], best[0]


def _extend_through_fixed(tip: str | None, children: dict[str, list]) -> str | None:
    """Follow ``tip`` down while it has exactly one child joint and that joint is fixed (a flange, a tool frame)."""
    while tip is not None and len(children.get(tip, [])) == 1 and children[tip][0].type == "fixed":
        tip = children[tip][0].child
    return tip


def select_chain(urdf, selection: ChainSelection) -> TreeChain:
    """Apply ``selection`` to the yourdfpy URDF ``urdf`` -> TreeChain (problems listed, never raised)."""
    out = TreeChain()
    children: dict[str, list] = {name: [] for name in urdf.link_map}
    parent_joint: dict[str, object] = {}
    for joint in urdf.robot.joints:
        missing = [end for end in (joint.parent, joint.child) if end not in urdf.link_map]
        if missing:
            out.problems.append(f"joint {joint.name!r} refers to link {missing[0]!r}, which is not defined; define "
                                "it or fix the joint's <parent>/<child>")
            continue
        if joint.child in parent_joint:
            out.problems.append(f"link {joint.child!r} is the child of two joints ({parent_joint[joint.child].name!r}, "
                                f"{joint.name!r}); a URDF is a tree: remove one")
            continue
        children[joint.parent].append(joint)
        parent_joint[joint.child] = joint
    roots = [name for name in urdf.link_map if name not in parent_joint]
    if len(roots) != 1:
        out.problems.append(f"the URDF must be one tree with one root link; found roots {roots} (a cycle leaves "
                            "none, unconnected links add more): connect every link by a joint")
        return out
    names = ", ".join(urdf.link_map)
    base = selection.base or roots[0]
    if base not in urdf.link_map:
        out.problems.append(f"--base {base!r} is not a link of this URDF; expected one of: {names}")
        return out
    tip = selection.tip or _extend_through_fixed(_default_tip(base, children)[0], children)
    if tip is None:
        out.problems.append(f"no actuated joint below base link {base!r}; expected at least one revolute, "
                            "continuous or prismatic joint (choose another --base)")
    elif tip not in urdf.link_map:
        out.problems.append(f"--tip {tip!r} is not a link of this URDF; expected one of: {names}")
        tip = None
    path, link = [], tip
    while tip is not None and link != base:
        if link not in parent_joint:
            out.problems.append(f"--tip {tip!r} is not below --base {base!r}; choose a tip among the links "
                                f"below the base, or a base above the tip")
            path = []
            break
        path.append(parent_joint[link])
        link = parent_joint[link].parent
    out.joints = path[::-1]
    out.links = [base] + [j.child for j in out.joints]
    if tip is not None and not any(j.type in ACTUATED_TYPES for j in out.joints):
        out.problems.append(f"the chain {base!r} -> {tip!r} has no actuated joint; choose a --tip further down")
    for joint in out.joints:
        if joint.mimic is not None:
            out.problems.append(f"joint {joint.name!r} on the planned chain uses <mimic> (of {joint.mimic.joint!r}); "
                                "c2g plans independent joints only: choose a --tip above it, or remove the <mimic>")
    _lock_off_chain(urdf, selection, out)
    _anchor_links(urdf, parent_joint, children, out, roots[0])
    return out


def _lock_off_chain(urdf, selection: ChainSelection, out: TreeChain) -> None:
    on_chain = {j.name for j in out.joints}
    joints = {j.name: j for j in urdf.robot.joints}
    for name, value in selection.locks:
        joint = joints.get(name)
        if joint is None:
            out.problems.append(f"--lock {name}={value}: no joint {name!r} in this URDF")
        elif name in on_chain:
            out.problems.append(f"--lock {name}={value}: joint {name!r} is on the planned chain; only joints off the "
                                "chain are locked (choose a --tip above it to lock it)")
        elif joint.type not in ACTUATED_TYPES:
            out.problems.append(f"--lock {name}={value}: joint {name!r} is {joint.type}; only revolute, continuous "
                                "and prismatic joints are locked")
        else:
            limit = joint.limit
            if (joint.type != "continuous" and limit is not None and limit.lower is not None
                    and limit.upper is not None and not limit.lower <= value <= limit.upper):
                out.problems.append(f"--lock {name}={value} is outside the joint's limits [{limit.lower}, "
                                    f"{limit.upper}]; choose a value within them")
            out.locked[name] = float(value)
    for joint in urdf.robot.joints:
        if joint.name in on_chain or joint.name in out.locked:
            continue
        if joint.type in ACTUATED_TYPES:
            if joint.mimic is None:
                out.locked[joint.name] = _default_lock(joint)
        elif joint.type != "fixed":
            out.problems.append(f"joint {joint.name!r} has type {joint.type!r}; expected one of fixed, revolute, "
                                "continuous, prismatic (make it fixed, or one of those)")
    for joint in urdf.robot.joints:  # mimic joints follow their leader (itself locked: leaders on the chain refused)
        if joint.mimic is None or joint.name in on_chain or joint.name in out.locked:
            continue
        leader = joint.mimic.joint
        if leader in on_chain:
            out.problems.append(f"joint {joint.name!r} uses <mimic> of {leader!r}, which is on the planned chain; c2g "
                                f"plans independent joints only: remove the <mimic>, make {joint.name!r} fixed, or "
                                f"choose a --tip above {leader!r} (both are then locked)")
            continue
        multiplier = 1.0 if joint.mimic.multiplier is None else float(joint.mimic.multiplier)
        offset = 0.0 if joint.mimic.offset is None else float(joint.mimic.offset)
        out.locked[joint.name] = multiplier * out.locked.get(leader, 0.0) + offset
        out.followers.add(joint.name)


def _anchor_links(urdf, parent_joint: dict, children: dict, out: TreeChain, root: str) -> None:
    """Each link's pose at the locked values (chain joints at 0), then its anchor and pose in the anchor frame."""
    poses = {root: np.eye(4)}
    stack = [root]
    while stack:
        link = stack.pop()
        for joint in children.get(link, []):
            poses[joint.child] = poses[link] @ _motion(joint, out.locked.get(joint.name, 0.0))
            stack.append(joint.child)
    chain = set(out.links)
    for link in urdf.link_map:
        if link not in poses:
            continue
        anchor = link
        while anchor not in chain and anchor in parent_joint:
            anchor = parent_joint[anchor].parent
        if anchor not in chain:  # above the base, or on a branch above it: rides on the base
            anchor = out.links[0]
        out.anchors[link] = (anchor, np.linalg.inv(poses[anchor]) @ poses[link])
