"""OMPL sampling-based planners (RRT, RRT-Connect) on the same checkers as the descent.

OMPL's PRM is left out: its roadmap thread calls the Python collision callbacks while solve() holds the
interpreter, and the call never returns once a solution exists (seen with ompl 2.0.1 here).

States live in the joint-limit box, with continuous joints over [-2π, 2π] (this binding's SO(2) compound spaces
are unusable): the goal is given as every lift g + 2πk inside the box, so a path may cross the ±π seam, and the
returned waypoints continue past ±π where it does (they end at a lift of the goal). A state is valid when FCL calls
it free (``PlanningScene.collides``: the compiled fast checker first). A motion is valid when FCL would call it free
at the motion resolution: where the fast checker is compiled, it is marched as validation marches a path
(``service.planner.validation``); elsewhere the fast checker checks every configuration of the resolution in one batch.
Either way FCL settles only the configurations the fast checker flags (service.collision.settled), so the fast
checker's false collisions (sphere covers reaching beyond a mesh) cost no free space.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from service.collision.motion import MotionResolution, interpolate_motions, motion_step_counts
from service.collision.settled import SettledChecker
from service.planner.scene import PlanningScene
from service.planner.validation import motion_free

ou.setLogLevel(ou.LogLevel.LOG_WARN)

PLANNERS = ("rrt", "rrtconnect")
ou.RNG.setSeed(1)  # OMPL's generator is process-wide and can only be seeded before first use
RANGE_RAD = 1.0  # longest tree edge: shorter than OMPL's default (20% of the box's extent) so fewer long motions fail


def _state_array(state, dof: int) -> np.ndarray:
    return np.array([state[i] for i in range(dof)], dtype=np.float64)


class _Validity:
    """Shared state and motion validity for one scene, with call counts."""

    def __init__(self, scene: PlanningScene, resolution: MotionResolution) -> None:
        self.scene, self.dof = scene, scene.robot.dof
        self.settled = SettledChecker(scene.fast, scene.exact)
        # one batched call per motion: cheaper than adaptive stepping's call per step for tree-length edges
        self.resolution = MotionResolution(resolution.max_link_displacement_m, resolution.max_joint_step_rad,
                                           adaptive=False)

    def state_free(self, q: np.ndarray) -> bool:
        """FCL's answer (``PlanningScene.collides``: the compiled fast checker first, FCL where it flags)."""
        return not self.scene.collides(q)

    def motion_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Free under FCL at the resolution (see the module docstring); FCL is asked in order along the motion, and
        the first collision it confirms ends the check."""
        if self.scene.fast.compiled:
            return motion_free(self.scene, a, b, self.resolution)
        counts = motion_step_counts(self.scene.robot, a[None], b[None], self.resolution)
        configurations, _ = interpolate_motions(a[None], b[None], counts)
        return not self.settled.any_colliding_validated(configurations)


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
                 simplify: bool = False) -> None:
        if planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}; got {planner!r}")
        self.scene, self.planner_name, self.simplify = scene, planner, simplify
        robot = scene.robot
        self.dof = robot.dof
        self.validity = _Validity(scene, resolution or MotionResolution())
        space = ob.RealVectorStateSpace(self.dof)
        bounds = ob.RealVectorBounds(self.dof)
        self.continuous = np.asarray(robot.continuous_joints, dtype=bool)
        for j, (low, high) in enumerate(robot.joint_limits_rad):
            bounds.setLow(j, -2 * np.pi if self.continuous[j] else float(low))
            bounds.setHigh(j, 2 * np.pi if self.continuous[j] else float(high))
        space.setBounds(bounds)
        self.space = space
        self.setup = og.SimpleSetup(space)
        self.setup.setStateValidityChecker(lambda s: self.validity.state_free(_state_array(s, self.dof)))
        information = self.setup.getSpaceInformation()
        self._motion_validator = _MotionValidator(information, self.validity)
        information.setMotionValidator(self._motion_validator)
        self.planner = {"rrt": og.RRT, "rrtconnect": og.RRTConnect}[planner](information)
        self.planner.setRange(RANGE_RAD)
        self.setup.setPlanner(self.planner)


    def _state(self, q: np.ndarray):
        state = self.space.allocState()
        for i, v in enumerate(q):
            state[i] = float(v)
        return state

    def goal_lifts(self, goal: np.ndarray) -> np.ndarray:
        """Every g + 2πk (continuous joints) inside the state box: (L, dof), the goal itself first."""
        options = [[goal[j]] + ([goal[j] + 2 * np.pi] if goal[j] <= 0 else [goal[j] - 2 * np.pi])
                   if self.continuous[j] else [goal[j]] for j in range(self.dof)]
        return np.array(list(itertools.product(*options)), dtype=np.float64)

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float,
              stop: Callable[[], bool] | None = None) -> np.ndarray | None:
        """An exact solution's waypoints (T, dof) from start (within the joint limits) to the goal or one of its
        lifts (see the module docstring), or None by ``seconds`` or once ``stop()`` turns true (OMPL looks at its
        termination condition once per tree extension)."""
        found = self.solve_from_any(np.asarray(start, dtype=np.float64)[None], goal, seconds, stop)
        return None if found is None else found[1]

    def solve_from_any(self, starts: np.ndarray, goal: np.ndarray, seconds: float,
                       stop: Callable[[], bool] | None = None) -> tuple[int, np.ndarray] | None:
        """As ``solve``, with every row of ``starts`` (k, dof) a root of RRT-Connect's start tree (OMPL grows
        one tree from all start states): (index of the start the path begins at, waypoints (T, dof)), or None."""
        self.setup.clear()
        self.setup.clearStartStates()
        for start in starts:
            self.setup.addStartState(self._state(start))
        lifts = self.goal_lifts(np.asarray(goal, dtype=np.float64))
        goals = ob.GoalStates(self.setup.getSpaceInformation())
        for lift in lifts:
            goals.addState(self._state(lift))
        self.setup.setGoal(goals)
        deadline = time.perf_counter() + max(seconds, 1e-3)
        seconds = max(seconds, 1e-3)
        if stop is None:
            solved = self.setup.solve(seconds)
        else:
            solved = self.setup.solve(ob.plannerOrTerminationCondition(
                ob.timedPlannerTerminationCondition(seconds), ob.PlannerTerminationCondition(lambda: bool(stop()))))
        if stop is not None and stop():
            return None
        if not solved or not self.setup.haveExactSolutionPath():
            return None
        if self.simplify:
            self.setup.simplifySolution(max(deadline - time.perf_counter(), 1e-3))
        path = self.setup.getSolutionPath()
        waypoints = np.array([_state_array(path.getState(i), self.dof) for i in range(path.getStateCount())])
        root = int(np.argmin(np.linalg.norm(starts - waypoints[0], axis=1)))
        waypoints[0] = starts[root]
        waypoints[-1] = lifts[int(np.argmin(np.linalg.norm(lifts - waypoints[-1], axis=1)))]
        return root, waypoints
