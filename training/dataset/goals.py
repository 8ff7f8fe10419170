"""Which labelled configurations become a workspace's goals (Dijkstra sources).

By default goals are drawn uniformly among the free configurations. A dataset may ask for a share of them
where the scene family's queries end (``--region-goals``): configurations whose tool point lies in one of the
family's goal regions (inside a compartment, behind a gap), so the cost-to-go is learned for the goals that the
hard-family benchmarks ask for rather than for random free configurations only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

GoalPreference = Callable[[np.ndarray], np.ndarray]
"""Configurations (n, dof) rad -> (n,) bool: a preferred goal (e.g. the tool point lies in a goal region)."""


def draw_goal_indices(candidates: np.ndarray, count: int, rng: np.random.Generator,
                      preferred: np.ndarray | None = None, share: float = 0.0) -> tuple[np.ndarray, int]:
    """``count`` distinct goal indices (int64) out of ``candidates`` (n,) int and how many are preferred.

    ``preferred``: (n,) bool flags of the candidates; up to ``round(share * count)`` goals are drawn among the
    flagged ones (fewer when fewer are flagged), the rest uniformly among the others. Without a preference (or
    share 0) this is exactly ``rng.choice(candidates, count, replace=False)``, so older datasets keep their goals.
    """
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"preferred goal share must be in [0, 1]; got {share!r}")
    if count > len(candidates):
        raise ValueError(f"{count} goals requested from {len(candidates)} candidates; expected goals <= candidates")
    if preferred is None or share == 0.0:
        return rng.choice(candidates, size=count, replace=False).astype(np.int64), 0
    preferred = np.asarray(preferred, dtype=bool)
    if preferred.shape != candidates.shape:
        raise ValueError(f"preferred flags of shape {preferred.shape} for {candidates.shape} candidates")
    flagged, others = candidates[preferred], candidates[~preferred]
    wanted = min(round(share * count), len(flagged))
    wanted = max(wanted, count - len(others))  # too few others: take more preferred ones
    chosen = np.concatenate([rng.choice(flagged, size=wanted, replace=False),
                             rng.choice(others, size=count - wanted, replace=False)])
    return chosen.astype(np.int64), int(wanted)
