"""Self-collision pairs to skip, found by sampling configurations, as MoveIt's setup assistant does.

Over ``samples`` uniform configurations (and the home configuration), each pair of non-adjacent links with
geometry (adjacent links, joined by a joint or through links without geometry, are never checked) gets its
smallest gap per sample, from the fast checker's conservative geometry (mesh sphere covers, bounding capsules).
A pair is skipped when it is
- always in collision: colliding in every sample (geometry that overlaps by construction, e.g. covers at a joint;
  checking it would leave no free configuration);
- never in collision: its gap stays above ``never_margin_m`` in every sample (the joint limits keep the links apart).
Every other pair is checked, including pairs in contact at the home configuration (MoveIt's "default" pairs are
not skipped: a home in collision is replaced instead, see service.robots.defaults). The counts behind each
decision go into robot.json (``derivation``).
"""

from __future__ import annotations

import numpy as np

from service.robots.covers import shape_capsules
from service.robots.kinematics import KinematicChain
from service.robots.settings import SelfCollisionSkip
from service.robots.spheres import RobotCapsules, robot_spheres
from service.robots.urdf_loader import ParsedURDF

SAMPLES = 10_000
NEVER_MARGIN_M = 0.02
SPHERE_OVERSHOOT_M = 0.002
_CHUNK = 256


def candidate_pairs(parsed: ParsedURDF) -> list[tuple[int, int]]:
    """Non-adjacent link pairs (index, index) among the links with geometry (adjacent: consecutive among them)."""
    links = sorted({s.link_index for s in parsed.shapes})
    return [(a, b) for k, a in enumerate(links) for b in links[k + 2:]]


def pair_gaps(parsed: ParsedURDF, covers: tuple, q: np.ndarray, pairs: list[tuple[int, int]]) -> np.ndarray:
    """Smallest gap (m; < 0: overlapping) between each pair's geometry at configurations q (B, dof) -> (B, P).

    The geometry is the fast checker's sphere cover (capsules as spheres at most 2 mm larger), which contains the
    exact shapes: a gap here is never larger than the exact one."""
    spheres = robot_spheres(RobotCapsules(*shape_capsules(parsed.shapes, covers)), SPHERE_OVERSHOOT_M)
    link, centres, radii = spheres.link_index, spheres.centres_local_m, spheres.radii_m
    chain = KinematicChain(parsed.joints, len(parsed.link_names), len(parsed.actuated_joints))
    members = {k: np.flatnonzero(link == k) for k in set(link.tolist())}
    out = np.empty((len(q), len(pairs)))
    for start in range(0, len(q), _CHUNK):
        rotations, positions = chain.link_frames(q[start:start + _CHUNK])
        world = np.einsum("bcij,cj->bci", rotations[:, link], centres) + positions[:, link]
        for p, (first, second) in enumerate(pairs):
            i, j = members[first], members[second]
            distances = np.linalg.norm(world[:, i, None] - world[:, None, j], axis=-1)
            gaps = distances - radii[i][:, None] - radii[j][None, :]
            out[start:start + _CHUNK, p] = gaps.reshape(len(gaps), -1).min(axis=1)
    return out


def derive_skip_pairs(parsed: ParsedURDF, covers: tuple, limits: np.ndarray,
                      samples: int = SAMPLES, seed: int = 0, never_margin_m: float = NEVER_MARGIN_M
                      ) -> tuple[tuple[SelfCollisionSkip, ...], dict]:
    """Skip pairs (see the module docstring) for joint ``limits`` (dof, 2), and the statistics behind them (for
    robot.json's ``derivation``)."""
    pairs = candidate_pairs(parsed)
    q = np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], (samples, len(limits)))
    gaps = pair_gaps(parsed, covers, q, pairs) if pairs else np.zeros((samples, 0))
    names = parsed.link_names
    skips, stats = [], {}
    for p, (first, second) in enumerate(pairs):
        colliding = int((gaps[:, p] <= 0).sum())
        smallest = float(gaps[:, p].min())
        if colliding == samples:
            reason = f"always in collision ({colliding} of {samples} samples)"
        elif smallest > never_margin_m:
            reason = f"never in collision (smallest gap {smallest:.3f} m > {never_margin_m} m in {samples} samples)"
        else:
            reason = None
        key = f"{names[first]} | {names[second]}"
        stats[key] = {"colliding_samples": colliding, "smallest_gap_m": round(smallest, 4),
                      "decision": "checked" if reason is None else "skipped"}
        if reason is not None:
            skips.append(SelfCollisionSkip((names[first], names[second]), reason + " (derived)"))
    summary = {"self_collision_samples": samples, "seed": seed, "never_margin_m": never_margin_m,
               "pairs_considered": len(pairs), "pairs_skipped": len(skips), "pairs": stats}
    return tuple(skips), summary
