"""Laws of the seeded scene generators: determinism, keep-out, extents, boxes on the table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.errors import InvalidWorkspaceError, UnknownRobotError
from service.scenes import (
    CirclesSceneOptions,
    TableCuboidsOptions,
    random_circles,
    random_table_cuboids,
    random_workspace,
    scene_options_for,
)
from service.workspace import Box, Circle, signed_distance_to_primitives

ROBOTS = ("planar2", "arm3", "gen3")
SEEDS = range(150)


@pytest.mark.parametrize("robot", ROBOTS)
def test_same_seed_same_workspace_different_seeds_differ(robot):
    a, b = random_workspace(robot, 42), random_workspace(robot, 42)
    np.testing.assert_array_equal(a.points_m, b.points_m)
    assert a.primitives == b.primitives and a.fingerprint == b.fingerprint
    prints = {random_workspace(robot, s).fingerprint for s in range(20)}
    assert len(prints) == 20


@pytest.mark.parametrize("robot", ROBOTS)
def test_n_points_and_dim(robot):
    ws = random_workspace(robot, 1)
    opts = scene_options_for(robot)
    assert ws.n_points == opts.n_points == 2048
    assert ws.dim == (2 if robot == "planar2" else 3)
    # Every point lies on some obstacle's surface (obstacles may overlap, so use min |d|, not |min d|).
    on_surface = np.min(np.abs([p.signed_distance(ws.points_m) for p in ws.primitives]), axis=0)
    assert np.max(on_surface) < 1e-9


def test_circles_respect_counts_radii_extent_and_keepout():
    opts = CirclesSceneOptions()
    counts = set()
    for seed in SEEDS:
        ws = random_circles(seed, opts)
        counts.add(len(ws.primitives))
        assert all(isinstance(c, Circle) for c in ws.primitives)
        centres = np.array([c.center_m for c in ws.primitives])
        radii = np.array([c.radius_m for c in ws.primitives])
        assert np.all(np.abs(centres) <= opts.extent_m)
        assert np.all((radii >= opts.radius_min_m) & (radii <= opts.radius_max_m))
        assert np.all(np.linalg.norm(centres, axis=1) - radii >= opts.keepout_radius_m)
        # The base (origin) is at least keepout from every obstacle, and so is every sampled point.
        assert signed_distance_to_primitives(ws.primitives, [[0.0, 0.0]])[0] >= opts.keepout_radius_m
        assert np.min(np.linalg.norm(ws.points_m, axis=1)) >= opts.keepout_radius_m - 1e-9
    assert min(counts) >= opts.n_circles_min and max(counts) <= opts.n_circles_max
    assert {opts.n_circles_min, opts.n_circles_max} <= counts  # both ends of the range occur


@pytest.mark.parametrize("robot", ["arm3", "gen3"])
def test_table_cuboids_rest_on_the_table_outside_the_keepout(robot):
    opts = scene_options_for(robot)
    assert isinstance(opts, TableCuboidsOptions)
    axis = np.stack([np.zeros(50), np.zeros(50), np.linspace(0.0, opts.height_max_m, 50)], axis=1)
    counts = set()
    for seed in SEEDS:
        ws = random_table_cuboids(seed, opts)
        counts.add(len(ws.primitives))
        boxes = ws.primitives
        assert all(isinstance(b, Box) for b in boxes)
        centres = np.array([b.center_m for b in boxes])
        sizes = np.array([b.size_m for b in boxes])
        yaws = np.array([b.yaw_rad for b in boxes])
        assert np.all(np.abs(centres[:, 2] - 0.5 * sizes[:, 2]) < 1e-12)  # bottom face at z = 0
        assert np.min(ws.points_m[:, 2]) >= -1e-9
        assert np.min(ws.points_m[:, 2]) < 1e-9  # the bottom faces are sampled too
        r = np.hypot(centres[:, 0], centres[:, 1])
        assert np.all((r >= opts.r_min_m - 1e-12) & (r <= opts.r_max_m + 1e-12))
        assert np.all((sizes[:, :2] >= opts.size_min_m) & (sizes[:, :2] <= opts.size_max_m))
        assert np.all((sizes[:, 2] >= opts.height_min_m) & (sizes[:, 2] <= opts.height_max_m))
        assert np.all((yaws >= 0.0) & (yaws < math.pi / 2))
        assert np.min(signed_distance_to_primitives(boxes, axis)) >= opts.keepout_radius_m - 1e-12
        assert np.min(np.hypot(ws.points_m[:, 0], ws.points_m[:, 1])) >= opts.keepout_radius_m - 1e-9
    assert min(counts) >= opts.n_boxes_min and max(counts) <= opts.n_boxes_max


def test_random_yaw_off_gives_axis_aligned_boxes():
    ws = random_table_cuboids(3, TableCuboidsOptions(random_yaw=False))
    assert all(b.yaw_rad == 0.0 for b in ws.primitives)


def test_scene_options_per_robot():
    assert scene_options_for("planar2") == CirclesSceneOptions()
    arm3 = scene_options_for("arm3")
    assert (arm3.n_boxes_min, arm3.n_boxes_max, arm3.size_min_m, arm3.size_max_m) == (3, 6, 0.08, 0.3)
    assert (arm3.height_min_m, arm3.height_max_m, arm3.r_min_m, arm3.r_max_m) == (0.08, 0.5, 0.25, 0.75)
    assert arm3.keepout_radius_m == 0.15
    gen3 = scene_options_for("gen3")
    assert (gen3.n_boxes_min, gen3.n_boxes_max, gen3.size_min_m, gen3.size_max_m) == (4, 8, 0.1, 0.4)
    assert (gen3.height_min_m, gen3.height_max_m, gen3.r_min_m, gen3.r_max_m) == (0.1, 0.7, 0.3, 0.85)
    assert gen3.keepout_radius_m == 0.2


def test_unknown_robot_lists_the_valid_names():
    with pytest.raises(UnknownRobotError, match="unknown robot 'ur5'; expected one of: planar2, arm3, gen3"):
        random_workspace("ur5", 0)
    with pytest.raises(KeyError):
        scene_options_for("ur5")


def test_options_validation():
    with pytest.raises(InvalidWorkspaceError, match="n_circles_min must be <= n_circles_max"):
        CirclesSceneOptions(n_circles_min=5, n_circles_max=2)
    with pytest.raises(InvalidWorkspaceError, match="radius_min_m must be finite and > 0"):
        CirclesSceneOptions(radius_min_m=0.0)
    with pytest.raises(InvalidWorkspaceError, match=r"expected keepout_radius_m <= extent_m \* sqrt\(2\)"):
        CirclesSceneOptions(extent_m=0.1, keepout_radius_m=0.5)
    with pytest.raises(InvalidWorkspaceError, match="n_points must be between"):
        CirclesSceneOptions(n_points=4)
    with pytest.raises(InvalidWorkspaceError, match="size_min_m must be <= size_max_m"):
        TableCuboidsOptions(size_min_m=0.5, size_max_m=0.1)
    with pytest.raises(InvalidWorkspaceError, match="height_max_m must be finite"):
        TableCuboidsOptions(height_max_m=math.nan)
    with pytest.raises(InvalidWorkspaceError, match="expected r_max_m >= keepout_radius_m"):
        TableCuboidsOptions(r_min_m=0.1, r_max_m=0.2, keepout_radius_m=0.3)
    with pytest.raises(InvalidWorkspaceError, match="seed must be a non-negative integer"):
        random_circles(-1)


def test_rejection_sampling_is_bounded():
    # Feasible in principle (a sliver in the corners / at r_max) but practically never hit.
    tight_circles = CirclesSceneOptions(
        radius_min_m=1e-4, radius_max_m=1e-4, extent_m=1.0, keepout_radius_m=1.414
    )
    with pytest.raises(InvalidWorkspaceError, match="after 1000 tries"):
        random_circles(0, tight_circles)
    tight_boxes = TableCuboidsOptions(
        size_min_m=1e-3,
        size_max_m=1e-3,
        r_min_m=0.0,
        r_max_m=100.0,
        keepout_radius_m=100.0 - 1e-3 / math.sqrt(2),
    )  # needs r within ~2e-4 of r_max: about 2e-6 of the draws
    with pytest.raises(InvalidWorkspaceError, match=r"could not place box 0 .* after 1000 tries"):
        random_table_cuboids(0, tight_boxes)
