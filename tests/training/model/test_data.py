"""Training batches: goal tuples (g, g, 0) replace the last tuples of each workspace; bad counts are refused."""

import numpy as np
import pytest

from training.model.data import TuplePool, sample_batch
from training.model.errors import TrainingError


def _pool(workspaces=3, tuples=50, dof=2, seed=0):
    rng = np.random.default_rng(seed)
    return TuplePool(points=rng.random((workspaces, 10, 2), dtype=np.float32),
                     q=rng.random((workspaces, tuples, dof), dtype=np.float32),
                     g=rng.random((workspaces, tuples, dof), dtype=np.float32),
                     cost=rng.random((workspaces, tuples), dtype=np.float32) + 0.5,
                     workspace_indices=np.arange(workspaces))


def test_goal_tuples_are_goal_to_itself_at_zero_cost_and_leave_the_pool_alone():
    pool = _pool()
    before = pool.q.copy(), pool.cost.copy()
    _, q, g, cost = sample_batch(pool, 2, 20, np.random.default_rng(1), goal_tuples=5)
    assert q.shape == g.shape == (2, 20, 2) and cost.shape == (2, 20)
    np.testing.assert_array_equal(q[:, 15:], g[:, 15:])
    np.testing.assert_array_equal(cost[:, 15:], 0.0)
    assert np.all(cost[:, :15] >= 0.5) and not np.any(np.all(q[:, :15] == g[:, :15], axis=-1))
    np.testing.assert_array_equal(pool.q, before[0])  # the pool keeps its labels for later draws
    np.testing.assert_array_equal(pool.cost, before[1])


def test_without_goal_tuples_the_batch_is_the_same_draw():
    pool = _pool()
    points, q, g, cost = sample_batch(pool, 2, 20, np.random.default_rng(1))
    points2, q2, g2, cost2 = sample_batch(pool, 2, 20, np.random.default_rng(1), goal_tuples=5)
    np.testing.assert_array_equal(points, points2)
    np.testing.assert_array_equal(g, g2)
    np.testing.assert_array_equal(q[:, :15], q2[:, :15])
    np.testing.assert_array_equal(cost[:, :15], cost2[:, :15])


@pytest.mark.parametrize("count", [-1, 21])
def test_goal_tuple_count_outside_the_batch_is_refused(count):
    with pytest.raises(TrainingError, match="goal tuples per workspace must be in"):
        sample_batch(_pool(), 2, 20, np.random.default_rng(1), goal_tuples=count)
