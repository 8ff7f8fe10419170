"""Compile (or load numba's cache of) the collision kernels (fast checker, FCL shape poses) before the first
request."""

from __future__ import annotations

import time

import numpy as np

from service.collision.fast_checker import FastCollisionChecker
from service.collision.fcl_checker import FCLCollisionChecker
from service.collision.motion import MotionResolution, check_motions_validated
from service.robots import RobotModel
from service.workspace import Workspace


def warm_up_checker_kernels(robot: RobotModel) -> float:
    """Check a configuration and a motion of ``robot`` in a one-point workspace out of its reach, which runs every
    kernel of ``check_kernels`` and the FCL checker's ``fcl_pose_kernels`` once; seconds taken (seconds on a cold
    numba cache, milliseconds on a warm one)."""
    began = time.perf_counter()
    far = np.full((1, robot.workspace_dim), 50.0)
    checker = FastCollisionChecker(robot, Workspace.from_points(far, dim=robot.workspace_dim))
    q = robot.joint_limits_rad.mean(axis=1)[None]
    checker.check_with_free_steps_validated(q, np.ones_like(q))
    check_motions_validated(checker, q, q + 1e-3)
    FCLCollisionChecker(robot, Workspace.from_points(far, dim=robot.workspace_dim)).check_validated(q)
    if checker.compiled:
        checker.march_path_validated(np.concatenate([q, q + 1e-3]), np.ones(1), 0, 0.0, 16)
        checker.march_motion_validated(q[0], q[0] + 1e-3, 0.0, MotionResolution())
    return time.perf_counter() - began
