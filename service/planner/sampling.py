"""OMPL sampling-based planners (RRT, RRT-Connect, PRM) on the same checkers as the descent.

States live in the joint-limit box (continuous joints: ±π, no wrapping). A state is valid when the fast
checker calls it free, or, when it does not, FCL does (the fast checker is conservative). A motion is valid
when the fast checker's adaptive motion check calls it free at the motion resolution; when it does not and
an end is a state only FCL calls free, the FCL motion check decides.
"""

from __future__ import annotations

import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner.scene import PlanningScene

ou.setLogLevel(ou.LogLevel.LOG_WARN)

PLANNERS = ("rrt", "rrtconnect", "prm")


def _state_array(state, dof: int) -> np.ndarray:
    return np.array([state[i] for i in range(dof)], dtype=np.float64)


class _Validity:
    """Shared state and motion validity for one scene, with call counts."""

    def __init__(self, scene: PlanningScene, resolution: MotionResolution) -> None:
        self.scene, self.resolution, self.dof = scene, resolution, scene.robot.dof

    def fast_free(self, q: np.ndarray) -> bool:
        return not self.scene.fast.check_validated(q[None])[0]

    def state_free(self, q: np.ndarray) -> bool:
        return self.fast_free(q) or not self.scene.exact.check_validated(q[None])[0]

    def motion_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        if not check_motions_validated(self.scene.fast, a[None], b[None], self.resolution)[0]:
            return True
        if self.fast_free(a) and self.fast_free(b):
            return False
        exact = MotionResolution(self.resolution.max_link_displacement_m, self.resolution.max_joint_step_rad,
                                 adaptive=False)
        return not check_motions_validated(self.scene.exact, a[None], b[None], exact)[0]


class _MotionValidator(ob.MotionValidator):
    def __init__(self, information, validity: _Validity) -> None:
        super().__init__(information)
        self.validity = validity

    def checkMotion(self, s1, s2, *last_valid):
        dof = self.validity.dof
        return self.validity.motion_free(_state_array(s1, dof), _state_array(s2, dof))


class SamplingPlanner:
    """One OMPL planner in one scene: ``solve(start, goal, seconds)`` -> waypoints (T, dof) or None."""

    def __init__(self, scene: PlanningScene, planner: str = "rrtconnect", resolution: MotionResolution | None = None,
                 prm_vertices: int = 8000, simplify: bool = False, seed: int | None = None) -> None:
        if planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}; got {planner!r}")
        self.scene, self.planner_name, self.prm_vertices, self.simplify = scene, planner, prm_vertices, simplify
        robot = scene.robot
        self.dof = robot.dof
        self.validity = _Validity(scene, resolution or MotionResolution())
        space = ob.RealVectorStateSpace(self.dof)
        bounds = ob.RealVectorBounds(self.dof)
        for j, (low, high) in enumerate(robot.joint_limits_rad):
            bounds.setLow(j, float(low))
            bounds.setHigh(j, float(high))
        space.setBounds(bounds)
        self.space = space
        self.setup = og.SimpleSetup(space)
        self.setup.setStateValidityChecker(lambda s: self.validity.state_free(_state_array(s, self.dof)))
        information = self.setup.getSpaceInformation()
        self._motion_validator = _MotionValidator(information, self.validity)
        information.setMotionValidator(self._motion_validator)
        self.planner = {"rrt": og.RRT, "rrtconnect": og.RRTConnect, "prm": og.PRM}[planner](information)
        self.setup.setPlanner(self.planner)
        if seed is not None:
            ou.RNG.setSeed(int(seed) + 1)  # OMPL refuses seed 0

    def _state(self, q: np.ndarray):
        state = self.space.allocState()
        for i, v in enumerate(q):
            state[i] = float(v)
        return state

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        """An exact solution's waypoints (T, dof) from start to goal (both within the box), or None by ``seconds``."""
        self.setup.clear()
        self.setup.setStartAndGoalStates(self._state(start), self._state(goal))
        deadline = time.perf_counter() + max(seconds, 1e-3)
        if self.planner_name == "prm":
            condition = ob.PlannerTerminationCondition(
                lambda: time.perf_counter() > deadline or (
                    self.planner.milestoneCount() >= self.prm_vertices and self.setup.haveExactSolutionPath()))
            solved = self.setup.solve(condition)
        else:
            solved = self.setup.solve(max(seconds, 1e-3))
        if not solved or not self.setup.haveExactSolutionPath():
            return None
        if self.simplify:
            self.setup.simplifySolution(max(deadline - time.perf_counter(), 1e-3))
        path = self.setup.getSolutionPath()
        waypoints = np.array([_state_array(path.getState(i), self.dof) for i in range(path.getStateCount())])
        waypoints[0], waypoints[-1] = start, goal
        return waypoints
