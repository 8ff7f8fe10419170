"""Stage 1: follow a cost-to-go downhill from the start to the goal with collision-free steps.

Each step moves ``step_rad`` (joint-space norm) along -∂f/∂q, within joint limits. Up to ROLLOUT_STEPS
such steps, each lowering the predicted cost, are rolled out with the model alone and their motions checked
in one batch (fast checker); the free prefix is kept. When the first of them collides, a set of
candidate directions (the gradient's neighbourhood, the straight direction to the goal and every joint's
± axis) is scored by predicted cost plus a penalty for revisiting earlier waypoints, and the lowest free
one is taken. Within ``connect_radius_rad`` of the goal the straight motion to it is tried, and with
``direct_first`` (the default) once at the start whatever the distance, so an open scene needs no step. The descent
stops when it reaches the goal, when every candidate collides ("blocked"), when the best cost has not
fallen for ``stall_steps`` steps ("stall"), at ``max_steps`` ("max_steps"), at the deadline ("deadline") or
when the caller's stop signal fires ("stopped").
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.collision.motion import MotionResolution, first_colliding_motion, first_free_motion
from service.model.runtime import C2GRuntime
from service.planner import descent_kernels
from service.planner.cost_functions import CostToGo, JointDistanceCost, LearnedCost, goal_lift, wrapped_difference
from service.planner.scene import PlanningScene
from service.planner.stages import InvalidPlanOptionsError
from service.robots import RobotModel
from service.workspace import Workspace

_REVISIT_WINDOW = 400  # most recent waypoints compared against for the revisit penalty
_PROGRESS_EPS_RAD = 1e-6
STALL_PROGRESS = 0.01  # a candidate step counts as progress when it lowers the best cost by 1% of a step
ROLLOUT_STEPS = 12  # model-only gradient steps whose motions are then checked in one batch
CANDIDATE_BATCHES = ((0, 6), (6, 18), (18, None))  # candidate ranks checked per batch, in order
COMPILED_ITERATIONS = 4  # loop iterations per call of the compiled descent (the deadline is looked at between calls)
_REASONS = {descent_kernels.REACHED: "reached", descent_kernels.BLOCKED: "blocked", descent_kernels.STALL: "stall",
            descent_kernels.MAX_STEPS: "max_steps"}


@dataclass(frozen=True)
class DescentOptions:
    """The learned descent (and the greedy control, which uses the same stepping).

    step_rad: joint-space length (Euclidean norm, rad) of one descent step, in (0, 1].
    candidates: directions tried when the gradient step collides or makes no progress (the gradient's
        neighbourhood plus each joint's ± axis); the free one with the lowest predicted cost wins.
    revisit_penalty: cost (as a fraction of step_rad) added per earlier waypoint within step_rad of a
        candidate; pushes the descent out of loops.
    stall_steps: stop when the best predicted cost has not fallen for this many steps.
    connect_radius_rad: within this joint-space distance of the goal, try the straight motion to it.
    direct_first: before the first step, try the straight motion to the goal at any distance (the connect rule
        without its radius): in open scenes most queries need no step at all.
    max_steps: upper bound on descent steps (None: 4 x the straight-line distance / step_rad + 50).
    seed: the candidate directions' random part.
    """

    step_rad: float = 0.1
    candidates: int = 24
    revisit_penalty: float = 0.5
    stall_steps: int = 25
    connect_radius_rad: float = 1.0
    direct_first: bool = True
    max_steps: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.step_rad <= 1.0:
            raise InvalidPlanOptionsError(f"descent step_rad must be in (0, 1] rad; got {self.step_rad!r}")
        if self.candidates < 1 or self.stall_steps < 1:
            raise InvalidPlanOptionsError(f"descent candidates and stall_steps must be >= 1; got {self.candidates}, "
                                          f"{self.stall_steps}")
        if self.max_steps is not None and self.max_steps < 1:
            raise InvalidPlanOptionsError(f"descent max_steps must be >= 1 or None; got {self.max_steps}")
        if self.revisit_penalty < 0 or self.connect_radius_rad < 0:
            raise InvalidPlanOptionsError("descent revisit_penalty and connect_radius_rad must be >= 0")


@dataclass(frozen=True)
class DescentOutcome:
    """waypoints (T, dof) rad from the start, each edge free by the fast checker; ``reached``: the last one is
    the goal (unwrapped next to its predecessor on continuous joints); ``reason`` why it stopped."""

    waypoints: np.ndarray
    reached: bool
    reason: str
    steps: int
    start_cost_rad: float


@functools.lru_cache(maxsize=64)
def _candidate_directions(dof: int, count: int, seed: int) -> np.ndarray:
    """Fixed perturbations (count, dof): ± each joint axis, then random unit vectors (from ``seed``); read-only,
    computed once and shared by every descent with these options."""
    axes = np.concatenate([np.eye(dof), -np.eye(dof)])
    extra = max(count - len(axes), 0)
    random = np.random.default_rng(seed).standard_normal((extra, dof))
    random /= np.linalg.norm(random, axis=1, keepdims=True)
    directions = np.ascontiguousarray(np.concatenate([axes, random])[:max(count, 1)])
    directions.flags.writeable = False
    return directions


def _interruption(deadline: float, stop: Callable[[], bool] | None) -> str | None:
    """Why a descent must stop now: "deadline" once ``deadline`` (perf_counter s) has passed, "stopped" once
    ``stop()`` is true, else None."""
    if time.perf_counter() > deadline:
        return "deadline"
    if stop is not None and stop():
        return "stopped"
    return None


def _frozen(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An empty read-only array."""
    array = np.empty(shape, dtype=dtype)
    array.flags.writeable = False
    return array


class Descent:
    """Descent of one cost function in one scene; reuse it for many queries."""

    def __init__(self, scene: PlanningScene, cost: CostToGo, options: DescentOptions,
                 resolution: MotionResolution | None = None) -> None:
        robot = scene.robot
        self.scene, self.cost, self.options = scene, cost, options
        self.resolution = resolution or MotionResolution()
        self.continuous = np.asarray(robot.continuous_joints, dtype=bool)
        limits = robot.joint_limits_rad
        self.lower = np.where(self.continuous, -np.inf, limits[:, 0])
        self.upper = np.where(self.continuous, np.inf, limits[:, 1])
        self.perturbations = _candidate_directions(robot.dof, options.candidates, options.seed)

    def _first_free(self, q_from: np.ndarray, q_to: np.ndarray) -> int | None:
        """Index of the first free motion q_from (dof,) -> q_to[k] (B, dof), in order, or None."""
        return first_free_motion(self.scene.fast, np.broadcast_to(q_from, q_to.shape).copy(), q_to, self.resolution)

    def _rollout(self, q: np.ndarray, goal: np.ndarray, best: float) -> tuple[np.ndarray, np.ndarray]:
        """Up to ROLLOUT_STEPS gradient steps from q with the model alone, each lowering the predicted cost
        below the last: configurations (R, dof) and their costs (R,). Compiled (``descent_kernels.rollout``) where
        the cost offers ``compiled_terms`` (the learned model), else ``_rollout_reference``."""
        terms = self.cost.compiled_terms(goal) if hasattr(self.cost, "compiled_terms") else None
        if terms is None:
            return self._rollout_reference(q, goal, best)
        opts = self.options
        return descent_kernels.rollout(np.ascontiguousarray(q, dtype=float), float(best), ROLLOUT_STEPS,
                                       float(opts.step_rad), self.lower, self.upper,
                                       np.ascontiguousarray(goal, dtype=float), self.continuous,
                                       float(opts.connect_radius_rad), _PROGRESS_EPS_RAD, terms)

    def _rollout_reference(self, q: np.ndarray, goal: np.ndarray, best: float) -> tuple[np.ndarray, np.ndarray]:
        """Numpy reference of ``descent_kernels.rollout``."""
        step = self.options.step_rad
        points, costs = [], []
        current, current_cost = q, best
        for _ in range(ROLLOUT_STEPS):
            _, gradient = self.cost.cost_and_gradient(current[None], goal)
            direction = -gradient[0]
            norm = float(np.linalg.norm(direction))
            if norm <= 1e-12:
                break
            proposal = np.clip(current + step * direction / norm, self.lower, self.upper)
            proposal_cost = float(self.cost.cost(proposal[None], goal)[0])
            if proposal_cost >= current_cost - _PROGRESS_EPS_RAD:
                break
            points.append(proposal)
            costs.append(proposal_cost)
            current, current_cost = proposal, proposal_cost
            if np.linalg.norm(wrapped_difference(current, goal, self.continuous)) <= self.options.connect_radius_rad:
                break
        return np.array(points).reshape(-1, len(q)), np.array(costs)

    @property
    def compiled(self) -> bool:
        """Whether ``run`` uses the compiled loop (``descent_kernels.descend``): the fast checker is compiled, motion
        checks are adaptive and the cost is the learned model or the greedy joint distance."""
        return (self.scene.fast.compiled and self.resolution.adaptive
                and (hasattr(self.cost, "compiled_terms") or isinstance(self.cost, JointDistanceCost)))

    def run(self, start: np.ndarray, goal: np.ndarray, deadline: float,
            stop: Callable[[], bool] | None = None) -> DescentOutcome:
        """Descend from ``start`` to ``goal`` (both (dof,) rad, within limits) until ``deadline`` (perf_counter s)
        or until ``stop()`` turns true (looked at where the deadline is)."""
        direct = self._direct(start, goal) if self.options.direct_first else None
        if direct is not None:
            return direct
        if self.compiled:
            return self._run_compiled(start, goal, deadline, stop)
        return self.run_reference(start, goal, deadline, stop)

    def _direct(self, start: np.ndarray, goal: np.ndarray) -> DescentOutcome | None:
        """The straight motion from ``start`` to ``goal`` (the wrapped way round on continuous joints) as a
        descent that took no step, when the fast checker certifies it free; else None."""
        q = np.array(start, dtype=np.float64)
        end = goal_lift(q + wrapped_difference(q, goal, self.continuous), goal, self.continuous)
        if self._first_free(q, end[None]) is None:
            return None
        return DescentOutcome(np.stack([q, end]), True, "reached", 0, self.cost.cost_at(q, goal))

    def _run_compiled(self, start: np.ndarray, goal: np.ndarray, deadline: float,
                      stop: Callable[[], bool] | None) -> DescentOutcome:
        """``run`` by ``descent_kernels.descend``, COMPILED_ITERATIONS loop iterations per call (the deadline and
        ``stop`` are looked at between calls)."""
        opts, step = self.options, self.options.step_rad
        q = np.array(start, dtype=np.float64)
        goal = np.ascontiguousarray(goal, dtype=np.float64)
        learned = hasattr(self.cost, "compiled_terms")
        terms = self.cost.compiled_terms(goal) if learned else self._dummy_terms()
        start_cost = self.cost.cost_at(q, goal)
        max_steps = self._max_steps(q, goal)
        path = np.empty((max_steps + 2, len(q)))
        path[0] = q
        state = np.array([1.0, start_cost, 0.0, 0.0, -1.0, 0.0])
        options = (float(step), float(opts.connect_radius_rad), float(opts.stall_steps), float(opts.revisit_penalty),
                   float(max_steps), float(ROLLOUT_STEPS), _PROGRESS_EPS_RAD, STALL_PROGRESS, float(_REVISIT_WINDOW))
        resolution = self.resolution
        motion = (self.scene.robot.joint_lever_arms_m.astype(float), float(resolution.max_link_displacement_m),
                  float(resolution.max_joint_step_rad or 0.0))
        code = descent_kernels.RUNNING
        reason = "max_steps"
        try:
            while True:
                if state[3] >= max_steps:
                    break
                interrupted = _interruption(deadline, stop)
                if interrupted:
                    reason = interrupted
                    break
                code = descent_kernels.descend(path, state, goal, COMPILED_ITERATIONS, options, self.lower, self.upper,
                                               self.continuous, self.perturbations, learned, terms, motion,
                                               *self.scene.fast._kernel_inputs)
                if code != descent_kernels.RUNNING:
                    break
        finally:
            self.scene.fast.checks += int(state[5])
        if code != descent_kernels.RUNNING:
            reason = _REASONS[code]
        return DescentOutcome(path[:int(state[0])].copy(), code == descent_kernels.REACHED, reason, int(state[3]),
                              start_cost)

    def _max_steps(self, start: np.ndarray, goal: np.ndarray) -> int:
        """The step budget: ``max_steps``, else 4 x the wrapped start-goal distance / step_rad + 50."""
        distance = float(np.linalg.norm(wrapped_difference(start, goal, self.continuous)))
        return self.options.max_steps or int(4 * distance / self.options.step_rad) + 50

    def _dummy_terms(self) -> tuple:
        """A ``terms`` tuple of the learned model's types (its weight arrays read-only, as a workspace's are) and no
        content: the greedy cost's stand-in, so numba compiles one ``descend`` for both costs."""
        dof = self.scene.robot.dof
        f64, f32 = _frozen((0, 0), np.float64), _frozen((0, 0), np.float32)
        f32_1d = _frozen((0,), np.float32)
        return (np.empty((dof, 0)), np.empty(0), np.empty(0, dtype=bool), np.empty((0, dof)), f64, np.empty(0), f64,
                f32, f32_1d, f32, f32_1d, f32_1d, f32, f32, 0.0, 0.0)

    def run_reference(self, start: np.ndarray, goal: np.ndarray, deadline: float,
                      stop: Callable[[], bool] | None = None) -> DescentOutcome:
        """The readable loop of ``run`` (numpy, one checker call per motion batch): the reference of the compiled
        loop, and what runs where that does not apply."""
        opts = self.options
        step = opts.step_rad
        q = np.array(start, dtype=np.float64)
        path = [q.copy()]
        start_cost = self.cost.cost_at(q, goal)
        best, since_best = start_cost, 0
        max_steps = self._max_steps(q, goal)
        reason, reached, steps, tried_connect_at = "max_steps", False, 0, -1
        while steps < max_steps:
            interrupted = _interruption(deadline, stop)
            if interrupted:
                reason = interrupted
                break
            to_goal = wrapped_difference(q, goal, self.continuous)
            distance = float(np.linalg.norm(to_goal))
            if distance <= max(opts.connect_radius_rad, step) and tried_connect_at != len(path):
                tried_connect_at = len(path)
                end = goal_lift(q + to_goal, goal, self.continuous)  # q + to_goal, without its rounding
                if self._first_free(q, end[None]) is not None:
                    path.append(end)
                    reached, reason = True, "reached"
                    break
            ahead, ahead_costs = self._rollout(q, goal, best)
            ahead, ahead_costs = ahead[:max_steps - steps], ahead_costs[:max_steps - steps]
            if len(ahead):
                origins = np.concatenate([q[None], ahead[:-1]])
                blocked = first_colliding_motion(self.scene.fast, origins, ahead, self.resolution)
                accepted = len(ahead) if blocked is None else blocked
                if accepted:
                    path.extend(ahead[:accepted])
                    q, best, since_best = ahead[accepted - 1].copy(), float(ahead_costs[accepted - 1]), 0
                    steps += accepted
                    continue
            steps += 1
            direction = to_goal / max(distance, 1e-12)
            if len(ahead):
                direction = (ahead[0] - q) / max(float(np.linalg.norm(ahead[0] - q)), 1e-12)
            picked = self._best_candidate(q, direction, to_goal / max(distance, 1e-12), goal, path)
            if picked is None:
                reason = "blocked"
                break
            q, chosen_cost = picked
            path.append(q.copy())
            if chosen_cost < best - STALL_PROGRESS * step:
                best, since_best = chosen_cost, 0
            else:
                best = min(best, chosen_cost)
                since_best += 1
                if since_best >= opts.stall_steps:
                    reason = "stall"
                    break
        return DescentOutcome(np.array(path), reached, reason, steps, start_cost)

    def _best_candidate(self, q, direction, toward_goal, goal, path) -> tuple[np.ndarray, float] | None:
        """The free candidate with the lowest predicted cost plus revisit penalty, or None if all collide."""
        opts = self.options
        step = opts.step_rad
        mixed = direction + 0.8 * self.perturbations
        directions = np.concatenate([direction[None], toward_goal[None], mixed / np.linalg.norm(
            mixed, axis=1, keepdims=True).clip(1e-12), self.perturbations])
        candidates = np.clip(q + step * directions, self.lower, self.upper)
        moved = np.linalg.norm(candidates - q, axis=1) > 0.25 * step  # drop steps flattened by joint limits
        candidates = candidates[moved]
        if not len(candidates):
            return None
        costs = self.cost.cost(candidates, goal)
        recent = np.asarray(path[-_REVISIT_WINDOW:])
        near = np.linalg.norm(candidates[:, None, :] - recent[None], axis=2) < 0.75 * step
        scores = costs + opts.revisit_penalty * step * near.sum(axis=1)
        order = np.argsort(scores, kind="stable")
        for low, high in CANDIDATE_BATCHES:  # best-scored first: usually one of the first few is free
            chunk = order[low:high]
            if not len(chunk):
                break
            free = self._first_free(q, candidates[chunk])
            if free is not None:
                first = chunk[free]
                return candidates[first], float(costs[first])
        return None


def warm_up_descent(robot: RobotModel, runtime: C2GRuntime | None) -> float:
    """Run the descent of ``runtime``'s model (when given) and the greedy one once for ``robot`` in a one-point
    workspace out of its reach, so that numba compiles (or loads its cache of) every descent kernel before the first
    plan; seconds taken (about a minute per robot on a cold cache, milliseconds on a warm one)."""
    began = time.perf_counter()
    far = np.full((1, robot.workspace_dim), 50.0)
    scene = PlanningScene.build(robot, Workspace.from_points(far, dim=robot.workspace_dim), runtime, roadmap=False)
    limits = robot.joint_limits_rad
    start, goal = limits.mean(axis=1), limits.mean(axis=1) + 0.05 * (limits[:, 1] - limits[:, 0])
    costs = [JointDistanceCost(robot.continuous_joints)] + ([LearnedCost(runtime, scene.weights)] if runtime else [])
    for cost in costs:  # the direct try would settle this open query before the loop: off, then on
        for direct_first in (False, True):
            descent = Descent(scene, cost, DescentOptions(max_steps=3, direct_first=direct_first))
            descent.run(start, goal, time.perf_counter() + 600.0)
        if cost.name == "c2g":
            descent._rollout(start, goal, np.inf)
    return time.perf_counter() - began
