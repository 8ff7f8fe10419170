"""``c2g-train register`` (and ``dataset --urdf``): register a vendor's URDF as a robot of a model store, and say
what was planned, derived and measured."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

FREE_SHARE_SAMPLES = 2000


def add_urdf_arguments(parser: argparse.ArgumentParser, urdf_required: bool) -> None:
    """The options shared by ``register`` and ``dataset --urdf``."""
    if urdf_required:
        parser.add_argument("--urdf", type=Path, required=True, help="the robot's URDF, as its vendor publishes it")
        parser.add_argument("--name", required=True, help="the new robot's name (a folder and API name)")
    else:
        parser.add_argument("--name", help="with --urdf: the new robot's name (a folder and API name)")
    parser.add_argument("--base", default=None, metavar="LINK", help="with --urdf: the planned chain's first link "
                        "(default: the URDF's root)")
    parser.add_argument("--tip", default=None, metavar="LINK", help="with --urdf: the planned chain's last link "
                        "(default: the end of the longest actuated chain below the base, above any gripper)")
    parser.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE",
                        help="with --urdf: hold an actuated joint off the chain at VALUE (rad or m); repeatable "
                        "(default: 0 when within its limits, else mid-range; mimic joints follow their leader)")
    parser.add_argument("--package-path", action="append", default=[], type=Path, metavar="DIR",
                        help="with --urdf: a folder holding the packages that package:// mesh names refer to; "
                        "repeatable (then $ROS_PACKAGE_PATH, then the URDF's own parent folders)")
    parser.add_argument("--robot-settings", type=Path, default=None,
                        help="with --urdf: planning settings JSON (robot.json format; default: derived)")
    parser.add_argument("--scene-config", type=Path, default=None,
                        help="with --urdf: scene parameters JSON (scenes.json format; default: scaled to the reach)")
    parser.add_argument("--store", type=Path, default=None, help="with --urdf: the model store to register "
                        "into (default: the first of $C2G_MODEL_STORE, else the shipped model_store/)")
    parser.add_argument("--cover-overshoot", type=float, default=None, metavar="M",
                        help="with --urdf: how far a mesh's sphere cover may reach beyond its hull (default 0.01 m; "
                        "smaller: more spheres, fewer false collisions)")
    parser.add_argument("--self-collision-samples", type=int, default=None, metavar="N",
                        help="with --urdf: configurations sampled to find self-collision pairs to skip (default "
                        "10000)")


def register_parser(commands) -> None:
    parser = commands.add_parser(
        "register", help="register a robot from its URDF (meshes, grippers and side frames as published)",
        description="Register a URDF unedited: choose the planned chain (--base, --tip, --lock), copy its collision "
        "meshes, fit sphere covers for the fast checker, derive planning settings (floor, self-collision pairs "
        "sampled over many configurations) and write them all to <store>/NAME/. Every problem is reported at once, "
        "each with its fix; nothing is written unless all is well.")
    add_urdf_arguments(parser, urdf_required=True)


def parse_locks(items: list[str]) -> tuple[tuple[str, float], ...]:
    """``["JOINT=VALUE", ...]`` -> ((joint, value), ...); DatasetSpecError on a malformed item."""
    from training.dataset.spec import DatasetSpecError

    locks = []
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or not name or number is None:
            raise DatasetSpecError(f"--lock {item!r}: expected JOINT=VALUE with VALUE a number (rad or m)")
        locks.append((name, number))
    return tuple(sorted(locks))


def register_from_args(args) -> str:
    """Register --urdf as --name (printing what was planned and where); make its store visible to this process and
    its workers -> the robot's name."""
    from service.robots import default_stores
    from service.robots.register import CoverFitting
    from service.robots.registry import STORE_ENV
    from service.robots.urdf_tree import ChainSelection
    from service.scenes.register import register_robot_with_scenes
    from training.dataset.spec import DatasetSpecError

    if not args.name:
        raise DatasetSpecError("--urdf needs --name (the new robot's name)")
    stores = default_stores()
    store = (args.store or stores[0]).expanduser().resolve()
    selection = ChainSelection(base=args.base, tip=args.tip, locks=parse_locks(args.lock))
    defaults = CoverFitting()
    fitting = CoverFitting(overshoot_m=args.cover_overshoot or defaults.overshoot_m,
                           self_collision_samples=args.self_collision_samples or defaults.self_collision_samples)
    if not (0 < fitting.overshoot_m < 1 and fitting.self_collision_samples > 0):
        raise DatasetSpecError("--cover-overshoot must be in (0, 1) m and --self-collision-samples > 0")
    robot = register_robot_with_scenes(args.urdf, args.name, store, args.robot_settings, args.scene_config,
                                       selection=selection, package_paths=args.package_path, fitting=fitting)
    if store not in stores:
        os.environ[STORE_ENV] = os.pathsep.join(str(p) for p in (store, *stores))
        print(f"note: {store} is not in {STORE_ENV}; later commands need {STORE_ENV}={os.environ[STORE_ENV]}")
    print(f"registered robot {robot.name!r} ({robot.dof} joints) in {store / robot.name}")
    print(f"  {robot.parsed.summary()}")
    return robot.name


def describe(robot) -> list[str]:
    """Lines on the registered robot: meshes and covers, collision settings, the free share of its C-space."""
    import numpy as np

    from service.collision.fast_checker import FastCollisionChecker
    from service.collision.fcl_checker import FCLCollisionChecker
    from service.workspace import Workspace

    covers = [c for c in robot.sphere_covers if c is not None]
    lines = []
    if covers:
        lines.append(f"  meshes: {len(covers)}, covered by {sum(len(c.radii_m) for c in covers)} spheres "
                     f"(overshoot at most {max(c.overshoot_m for c in covers) * 1000:.1f} mm)")
    derivation = robot.settings.derivation or {}
    if derivation:
        lines.append(f"  self-collision: {derivation['pairs_considered']} link pairs, {derivation['pairs_skipped']} "
                     f"skipped after {derivation['self_collision_samples']} samples (reasons in robot.json)")
    lines.append(f"  floor: {'none (planar)' if robot.table is None else 'the half-space below z = 0'}; resting on "
                 f"it: {', '.join(robot.settings.table_skip_links) or 'none'}")
    far = np.full((1, robot.workspace_dim), 100.0)
    empty = Workspace.from_points(far, dim=robot.workspace_dim)
    q = robot.sample_configurations(np.random.default_rng(0), FREE_SHARE_SAMPLES)
    fast = 1.0 - FastCollisionChecker(robot, empty).check(q).mean()
    exact = 1.0 - FCLCollisionChecker(robot, empty).check(q).mean()
    lines.append(f"  free share of C-space with no obstacles ({FREE_SHARE_SAMPLES} samples): fast checker "
                 f"{fast:.1%}, FCL {exact:.1%}")
    return lines


def run_register(args) -> int:
    from service.robots import load_robot

    name = register_from_args(args)
    for line in describe(load_robot(name)):
        print(line)
    sys.stdout.flush()
    return 0
