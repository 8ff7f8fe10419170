"""Compiled (numba: nopython, nogil, cached) descent: the model-only rollout (``rollout``) and the whole loop of
``Descent.run`` (``descend``: rollout, motion checks by the compiled adaptive march, candidate ranking) for the
learned model or the greedy joint distance. The readable references are ``Descent._rollout_reference`` and the
Python loop of ``Descent.run``; ``tests/service/planner/test_descent_kernels.py`` holds them equal (float32 tolerance
of the model's shared layers)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from service.collision.check_kernels import (
    _buffers,
    _evaluate,
    _march,
    _min_step,
    gap_buffer,
    gaps_at,
    march_rated,
    set_rates,
    step_from_gaps,
)
from service.model.rbf_kernels import (
    cost_and_gradient_row_into,
    cost_rows_into,
    row_scratch,
    rows_scratch,
)


@njit(cache=True, nogil=True)
def _wrapped(delta, continuous_joint):
    """A joint difference (rad) taken the short way round on a continuous joint (in [-π, π))."""
    return (delta + math.pi) % (2 * math.pi) - math.pi if continuous_joint else delta


@njit(cache=True, nogil=True)
def _cost_row(q, goal, continuous, learned, terms, gradient, scratch):
    """f(q, g) for q (dof,) and ∂f/∂q into gradient (dof,): the learned model folded into ``terms`` (``learned``;
    ``scratch`` from ``row_scratch``), else the wrapped joint distance ‖g - q‖ (the greedy control; ``terms`` and
    ``scratch`` unused)."""
    if learned:
        return cost_and_gradient_row_into(q, terms, gradient, scratch)
    total = 0.0
    for d in range(q.shape[0]):
        gradient[d] = _wrapped(goal[d] - q[d], continuous[d])
        total += gradient[d] * gradient[d]
    norm = math.sqrt(total)
    for d in range(q.shape[0]):
        gradient[d] = -gradient[d] / max(norm, 1e-12)
    return norm


@njit(cache=True, nogil=True)
def _joint_distance(q, goal, continuous):
    """The greedy control's cost: the wrapped joint distance ‖g - q‖ (rad) for q (dof,), as ``_cost_row`` gives it."""
    total = 0.0
    for d in range(q.shape[0]):
        delta = _wrapped(goal[d] - q[d], continuous[d])
        total += delta * delta
    return math.sqrt(total)


@njit(cache=True, nogil=True)
def _propose(current, gradient, step_rad, lower, upper, proposal):
    """proposal (dof,) = current - step_rad · gradient / ‖gradient‖, clipped to [lower, upper]; False (proposal
    untouched) when the gradient vanishes."""
    norm = math.sqrt(np.sum(gradient * gradient))
    if norm <= 1e-12:
        return False
    for d in range(current.shape[0]):
        proposal[d] = min(max(current[d] - step_rad * gradient[d] / norm, lower[d]), upper[d])
    return True


@njit(cache=True, nogil=True)
def _within(q, goal, continuous, radius):
    """Whether q (dof,) lies within ``radius`` (rad, wrapped joint distance) of goal (dof,)."""
    distance = 0.0
    for d in range(q.shape[0]):
        delta = _wrapped(goal[d] - q[d], continuous[d])
        distance += delta * delta
    return math.sqrt(distance) <= radius


@njit(cache=True, nogil=True)
def _rollout_step(current, gradient, current_cost, step_rad, lower, upper, goal, continuous, progress_eps, learned,
                  terms, scratch, proposal, ahead):
    """One model step of a rollout from current (dof,), whose ∂f/∂q is in gradient: the step into proposal, its
    ∂f/∂q into ahead, and its cost; +inf when the gradient vanishes or the step does not lower the cost below
    current_cost by more than progress_eps (the rollout ends there)."""
    if not _propose(current, gradient, step_rad, lower, upper, proposal):
        return math.inf
    proposal_cost = _cost_row(proposal, goal, continuous, learned, terms, ahead, scratch)
    if proposal_cost >= current_cost - progress_eps:
        return math.inf
    return proposal_cost


@njit(cache=True, nogil=True)
def _rollout_into(q, best, steps, step_rad, lower, upper, goal, continuous, connect_radius, progress_eps, learned,
                  terms, scratch, points, costs):
    """``rollout`` into points (≥ steps, dof) and costs (≥ steps,) (``scratch`` from ``row_scratch(terms)``); the
    number of steps taken."""
    dof = q.shape[0]
    current, gradient, proposal, ahead = q.copy(), np.empty(dof), np.empty(dof), np.empty(dof)
    _cost_row(current, goal, continuous, learned, terms, gradient, scratch)
    count = 0
    while count < steps:
        cost = _rollout_step(current, gradient, best if count == 0 else costs[count - 1], step_rad, lower, upper,
                             goal, continuous, progress_eps, learned, terms, scratch, proposal, ahead)
        if cost == math.inf:
            break
        points[count], costs[count] = proposal, cost
        count += 1
        current[:], gradient[:] = proposal, ahead
        if _within(current, goal, continuous, connect_radius):
            break
    return count


@njit(cache=True, nogil=True)
def _checked_rollout_into(q, best, steps, step_rad, lower, upper, goal, continuous, connect_radius, progress_eps,
                          learned, terms, scratch, points, costs, motion, robot, world, levers, motion_scratch,
                          counter):
    """``_rollout_into`` with each step's motion checked (``_collides_end_first``) as soon as it is rolled out: (steps
    accepted, steps rolled out), the second one more than the first when the last step rolled out collides (it stays
    in points: its direction guides the candidates). The same steps and checks as rolling every step out first and
    checking their motions in order after, without the model's steps past a collision."""
    current, gradient, ahead = q.copy(), np.empty(q.shape[0]), np.empty(q.shape[0])
    _cost_row(current, goal, continuous, learned, terms, gradient, scratch)
    for count in range(steps):
        cost = _rollout_step(current, gradient, best if count == 0 else costs[count - 1], step_rad, lower, upper,
                             goal, continuous, progress_eps, learned, terms, scratch, points[count], ahead)
        if cost == math.inf:
            return count, count
        costs[count] = cost
        if _collides_end_first(current, points[count], motion, robot, world, levers, motion_scratch, counter):
            return count, count + 1
        current[:], gradient[:] = points[count], ahead
        if _within(current, goal, continuous, connect_radius):
            return count + 1, count + 1
    return steps, steps


@njit(cache=True, nogil=True)
def rollout(q, best, steps, step_rad, lower, upper, goal, continuous, connect_radius, progress_eps, terms):
    """Up to ``steps`` gradient steps of ``step_rad`` (rad, joint-space norm) from q (dof,) along -∂f/∂q, clipped to
    [lower, upper] (dof,), each lowering the predicted cost below the last (by more than ``progress_eps``, from
    ``best``); stops early within ``connect_radius`` (rad) of ``goal`` (dof,; continuous (dof,) joints wrapped).
    Configurations (R, dof) and their costs (R,)."""
    points, costs = np.empty((steps, q.shape[0])), np.empty(steps)
    learned = np.bool_(True)  # a bool, not the literal True: descend's specialisation of _rollout_into, not a second
    count = _rollout_into(q, best, steps, step_rad, lower, upper, goal, continuous, connect_radius, progress_eps,
                          learned, terms, row_scratch(terms), points, costs)
    return points[:count].copy(), costs[:count].copy()


@njit(cache=True, nogil=True)
def _motion_scratch(dof, robot, levers):
    """The ``scratch`` of ``_collides`` for configurations of ``dof`` joints."""
    work, rates = _buffers(robot, levers)
    return np.empty(dof), np.empty(dof), np.empty(dof), work, rates, gap_buffer(robot)


@njit(cache=True, nogil=True)
def _collides(q_from, q_to, motion, robot, world, levers, scratch, counter):
    """Whether the motion q_from -> q_to (both (dof,)) collides by the compiled adaptive march; adds the evaluated
    configurations to counter[0]."""
    delta, speed, q, work, rates, _ = scratch
    for d in range(q_from.shape[0]):
        delta[d] = q_to[d] - q_from[d]
    hit, _, evaluated = _march(q_from, delta, 0.0, _min_step(q_from, q_to, motion), speed, q, rates, robot, world,
                               levers, work)
    counter[0] += evaluated
    return hit


@njit(cache=True, nogil=True)
def _end_collides(q_to, scratch, robot, world, counter):
    """Whether the configuration q_to (dof,) collides (one evaluation, added to counter[0])."""
    _, _, _, work, rates, _ = scratch
    counter[0] += 1
    return _evaluate(q_to, rates[0], rates[1], rates[2], robot, world, work)[0]


@njit(cache=True, nogil=True)
def _collides_end_first(q_from, q_to, motion, robot, world, levers, scratch, counter):
    """``_collides`` with q_to evaluated first: a step into an obstacle usually ends inside it, and then that one
    evaluation settles the motion; a free end is not evaluated again by the march. The same answer."""
    if _end_collides(q_to, scratch, robot, world, counter):
        return True
    delta, speed, q, work, rates, _ = scratch
    for d in range(q_from.shape[0]):
        delta[d] = q_to[d] - q_from[d]
    set_rates(delta, speed, rates, levers)
    hit, _, evaluated = march_rated(q_from, delta, 0.0, _min_step(q_from, q_to, motion), q, rates, robot, world,
                                    work, True)
    counter[0] += evaluated
    return hit


RUNNING, REACHED, BLOCKED, STALL, MAX_STEPS = 0, 1, 2, 3, 4
"""Codes ``descend`` returns (RUNNING: its iterations were spent; call it again)."""


@njit(cache=True, nogil=True)
def descend(path, state, goal, iterations, options, lower, upper, continuous, perturbations, learned, terms, motion,
            robot, world, levers):
    """``iterations`` iterations of ``Descent.run``'s loop, decision for decision, on the compiled fast checker.

    path (max_steps + 2, dof) holds the waypoints so far; state (6,) float64 = (waypoints in path, best cost, steps
    without progress, steps, path length at the last connect try, configurations evaluated), updated in place;
    options = (step_rad, connect_radius_rad, stall_steps, revisit_penalty, max_steps, rollout_steps, progress_eps,
    stall_progress, revisit_window). Returns a code (RUNNING, REACHED, BLOCKED, STALL, MAX_STEPS)."""
    (step, connect_radius, stall_steps, revisit_penalty, max_steps, rollout_steps, progress_eps, stall_progress,
     revisit_window) = options
    dof = goal.shape[0]
    scratch = _motion_scratch(dof, robot, levers)
    counter = np.zeros(1, dtype=np.int64)
    count, best, since_best, steps, tried_at = int(state[0]), state[1], int(state[2]), int(state[3]), int(state[4])
    q, to_goal, end, direction, toward_goal = (np.empty(dof), np.empty(dof), np.empty(dof), np.empty(dof),
                                               np.empty(dof))
    ahead, ahead_costs = np.empty((int(rollout_steps), dof)), np.empty(int(rollout_steps))
    kinds = 2 + 2 * perturbations.shape[0]
    candidates, candidate_costs, scores = np.empty((kinds, dof)), np.empty(kinds), np.empty(kinds)
    rows = row_scratch(terms)  # the model's scratch, shared by every row this call evaluates
    ranked = rows_scratch(terms, kinds)  # and for the candidates' costs, evaluated together
    code = RUNNING
    for _ in range(iterations):
        if steps >= max_steps:
            code = MAX_STEPS
            break
        q[:] = path[count - 1]
        distance = 0.0
        for d in range(dof):
            to_goal[d] = _wrapped(goal[d] - q[d], continuous[d])
            distance += to_goal[d] * to_goal[d]
        distance = math.sqrt(distance)
        if distance <= max(connect_radius, step) and tried_at != count:
            tried_at = count
            for d in range(dof):  # goal_lift(q + to_goal, goal, continuous)
                end[d] = goal[d]
                if continuous[d]:
                    end[d] += 2 * math.pi * np.rint((q[d] + to_goal[d] - goal[d]) / (2 * math.pi))
            if not _collides(q, end, motion, robot, world, levers, scratch, counter):
                path[count] = end
                count += 1
                code = REACHED
                break
        accepted, taken = _checked_rollout_into(q, best, min(int(rollout_steps), int(max_steps) - steps), step, lower,
                                                upper, goal, continuous, connect_radius, progress_eps, learned, terms,
                                                rows, ahead, ahead_costs, motion, robot, world, levers, scratch,
                                                counter)
        if accepted:
            for k in range(accepted):
                path[count + k] = ahead[k]
            count += accepted
            best, since_best = ahead_costs[accepted - 1], 0
            steps += accepted
            continue
        steps += 1
        for d in range(dof):
            toward_goal[d] = to_goal[d] / max(distance, 1e-12)
            direction[d] = toward_goal[d]
        if taken:
            length = 0.0
            for d in range(dof):
                length += (ahead[0, d] - q[d]) ** 2
            length = max(math.sqrt(length), 1e-12)
            for d in range(dof):
                direction[d] = (ahead[0, d] - q[d]) / length
        picked = _best_candidate(q, direction, toward_goal, goal, path, count, step, revisit_penalty, revisit_window,
                                 lower, upper, continuous, perturbations, learned, terms, candidates, candidate_costs,
                                 scores, ranked, motion, robot, world, levers, scratch, counter)
        if picked < 0:
            code = BLOCKED
            break
        path[count] = candidates[picked]
        count += 1
        chosen = candidate_costs[picked]
        if chosen < best - stall_progress * step:
            best, since_best = chosen, 0
        else:
            best = min(best, chosen)
            since_best += 1
            if since_best >= stall_steps:
                code = STALL
                break
    state[0], state[1], state[2], state[3], state[4] = count, best, since_best, steps, tried_at
    state[5] += counter[0]
    return code


@njit(cache=True, nogil=True)
def _best_candidate(q, direction, toward_goal, goal, path, count, step, revisit_penalty, revisit_window, lower, upper,
                    continuous, perturbations, learned, terms, candidates, costs, scores, ranked, motion, robot, world,
                    levers, scratch, counter):
    """``Descent._best_candidate``: index into ``candidates`` of the free candidate with the lowest predicted cost plus
    revisit penalty (its cost in costs; the learned costs all at once, ``cost_rows_into`` with ``ranked`` from
    ``rows_scratch(terms, len(candidates))``), or -1 when every one collides. Every candidate's motion starts at q,
    so q is evaluated once (``check_kernels.gaps_at``) and each march takes its first step from q's gaps (the same
    steps as evaluating q again; one evaluation counted); a candidate's end is evaluated before its march (one that
    collides settles the candidate, one that is free is not evaluated again)."""
    dof, kinds = q.shape[0], perturbations.shape[0]
    kept = 0
    for c in range(2 + 2 * kinds):
        for d in range(dof):
            if c == 0:
                value = direction[d]
            elif c == 1:
                value = toward_goal[d]
            elif c < 2 + kinds:
                value = direction[d] + 0.8 * perturbations[c - 2, d]
            else:
                value = perturbations[c - 2 - kinds, d]
            candidates[kept, d] = value
        if 2 <= c < 2 + kinds:  # the mixed directions are normalised
            norm = max(math.sqrt(np.sum(candidates[kept] * candidates[kept])), 1e-12)
            for d in range(dof):
                candidates[kept, d] /= norm
        moved = 0.0
        for d in range(dof):
            candidates[kept, d] = min(max(q[d] + step * candidates[kept, d], lower[d]), upper[d])
            moved += (candidates[kept, d] - q[d]) ** 2
        if math.sqrt(moved) > 0.25 * step:  # drop steps flattened by joint limits
            kept += 1
    if kept == 0:
        return -1
    first_recent = max(count - int(revisit_window), 0)
    if learned:
        cost_rows_into(candidates, kept, terms, ranked, costs)
    else:
        for c in range(kept):
            costs[c] = _joint_distance(candidates[c], goal, continuous)
    for c in range(kept):
        near = 0
        for r in range(first_recent, count):
            squared = 0.0
            for d in range(dof):
                squared += (candidates[c, d] - path[r, d]) ** 2
            if math.sqrt(squared) < 0.75 * step:
                near += 1
        scores[c] = costs[c] + revisit_penalty * step * near
    # every candidate's march starts at q: evaluate it once (its gaps), then each march's first step is its gaps over
    # the candidate's rates (the same steps, to the bit, as evaluating q again per candidate)
    delta, speed, moving, work, rates, at_q = scratch
    counter[0] += 1
    if gaps_at(q, rates, robot, world, work, at_q):
        return -1  # every march would stop at q
    for c in np.argsort(scores[:kept], kind="mergesort"):  # best-scored first: usually one of the first is free
        if _end_collides(candidates[c], scratch, robot, world, counter):  # most candidates that collide end inside
            continue
        for d in range(dof):
            delta[d] = candidates[c, d] - q[d]
        set_rates(delta, speed, rates, levers)
        min_step = _min_step(q, candidates[c], motion)
        t = min(max(step_from_gaps(at_q, rates), min_step), 1.0)
        hit, _, evaluated = march_rated(q, delta, t, min_step, moving, rates, robot, world, work, True)
        counter[0] += evaluated
        if not hit:
            return c
    return -1
