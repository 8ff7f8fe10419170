"""Goal selection: uniform by default (unchanged draws), a share among preferred configurations on request."""

import numpy as np
import pytest

from training.dataset.goals import draw_goal_indices


def test_without_a_preference_the_draw_is_the_old_uniform_one():
    candidates = np.arange(100, 200)
    chosen, preferred = draw_goal_indices(candidates, 10, np.random.default_rng(3))
    expected = np.random.default_rng(3).choice(candidates, size=10, replace=False)
    np.testing.assert_array_equal(chosen, expected)
    assert preferred == 0 and chosen.dtype == np.int64
    flags = np.zeros(100, dtype=bool)
    flags[:5] = True
    same, none = draw_goal_indices(candidates, 10, np.random.default_rng(3), flags, share=0.0)
    np.testing.assert_array_equal(same, expected)
    assert none == 0


def test_the_share_is_drawn_among_the_preferred_and_the_rest_elsewhere():
    candidates = np.arange(1000)
    flags = candidates % 10 == 0  # 100 preferred
    chosen, preferred = draw_goal_indices(candidates, 20, np.random.default_rng(0), flags, share=0.75)
    assert preferred == 15 and len(set(chosen.tolist())) == 20
    assert (chosen % 10 == 0).sum() == 15  # the other 5 come from the unflagged candidates


def test_fewer_preferred_than_asked_takes_them_all_and_fills_up():
    candidates = np.arange(50)
    flags = np.zeros(50, dtype=bool)
    flags[[3, 7]] = True
    chosen, preferred = draw_goal_indices(candidates, 10, np.random.default_rng(1), flags, share=1.0)
    assert preferred == 2 and {3, 7} <= set(chosen.tolist()) and len(set(chosen.tolist())) == 10
    # too few unflagged ones: more preferred goals than the share, still distinct
    chosen, preferred = draw_goal_indices(np.arange(10), 9, np.random.default_rng(1), np.arange(10) < 8, share=0.1)
    assert preferred == 7 and len(set(chosen.tolist())) == 9  # 7 of the 8 preferred + both others


@pytest.mark.parametrize(("count", "flags", "share", "message"), [
    (5, None, 1.5, "share must be in"),
    (11, None, 0.5, "expected goals <= candidates"),
    (5, np.ones(3, dtype=bool), 0.5, "preferred flags of shape"),
])
def test_bad_requests_say_what_was_expected(count, flags, share, message):
    with pytest.raises(ValueError, match=message):
        draw_goal_indices(np.arange(10), count, np.random.default_rng(0), flags, share)
