"""The compiled kernels against their numpy reference and the serving path: forward kinematics, exact distances,
the grid, and the vertex and edge passes on random inputs (same statuses, same evaluation counts)."""

from __future__ import annotations

import numpy as np
import pytest

from service.roadmap import kernels, reference
from service.roadmap.roadmap import RoadmapSpec, build_roadmap
from service.roadmap.validity import (
    DRMOptions,
    kernel_robot,
    obstacle_vertex_pass,
    primitive_arrays,
    workspace_obstacles,
)
from service.scenes import random_workspace
from service.workspace import Box, Cylinder, Sphere, Workspace, signed_distance_to_primitives


@pytest.fixture(scope="module")
def roadmap(gen3):
    return build_roadmap(gen3, RoadmapSpec(vertices=60, neighbours=6, seed=3))


def _mixed_workspace(seed: int) -> Workspace:
    rng = np.random.default_rng(seed)
    prims = []
    for _ in range(4):
        centre = tuple(rng.uniform([-0.6, -0.6, 0.05], [0.6, 0.6, 0.8]))
        kind = rng.integers(3)
        if kind == 0:
            prims.append(Box(centre, tuple(rng.uniform(0.05, 0.3, 3)), float(rng.uniform(-3, 3))))
        elif kind == 1:
            prims.append(Sphere(centre, float(rng.uniform(0.05, 0.2))))
        else:
            prims.append(Cylinder(centre, float(rng.uniform(0.05, 0.2)), float(rng.uniform(0.1, 0.5))))
    return Workspace.from_primitives(prims, n_points=256, seed=seed)


def test_forward_kinematics_matches_the_serving_chain(gen3):
    shape = kernel_robot(gen3)
    q = gen3.sample_configurations(np.random.default_rng(0), 20)
    fk = reference.SphereFK(gen3, shape.sphere_link, shape.sphere_local, planar=False)
    rotations, positions = np.empty((shape.n_links, 3, 3)), np.empty((shape.n_links, 3))
    centres = np.empty((len(shape.radii), 3))
    for row in q:
        kernels.link_frames(row, *shape.chain, rotations, positions)
        kernels.sphere_centres(rotations, positions, shape.sphere_link, shape.sphere_local, False, centres)
        np.testing.assert_allclose(centres, fk(row), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_exact_clearance_and_grid_match_the_primitives(seed):
    workspace = _mixed_workspace(seed)
    prims = primitive_arrays(workspace.primitives)
    points = np.random.default_rng(seed).uniform(-1.0, 1.0, (500, 3))
    compiled = np.array([kernels.primitive_clearance(*p, *prims) for p in points])
    np.testing.assert_allclose(compiled, signed_distance_to_primitives(workspace.primitives, points), atol=1e-12)
    origin = np.array([-0.5, -0.5, 0.0])
    values = kernels.grid_values(np.array([5, 6, 7]), origin, 0.1, np.inf, *prims)
    centres = origin + np.stack(np.meshgrid(*[np.arange(n) for n in (5, 6, 7)], indexing="ij"), -1) * 0.1
    np.testing.assert_allclose(values, signed_distance_to_primitives(workspace.primitives, centres.reshape(-1, 3))
                               .reshape(5, 6, 7), atol=1e-12)
    # bounds hold around every query point, and the compiled bounds equal the reference's
    lower, upper = reference.grid_bounds(points, values, origin, 0.1, np.inf)
    exact = signed_distance_to_primitives(workspace.primitives, points)
    assert np.all(lower <= exact + 1e-12) and np.all(exact <= upper + 1e-12)
    compiled_bounds = np.array([kernels.grid_bounds(*p, values, origin, 0.1, np.inf) for p in points])
    np.testing.assert_allclose(compiled_bounds[:, 0], lower, atol=1e-12)


def _passes(robot, roadmap, workspace, options):
    shape = kernel_robot(robot)
    obstacles = workspace_obstacles(robot, workspace, options)
    need = shape.radii + 1e-9 + options.margin_m
    bounds, free = obstacle_vertex_pass(roadmap.vertex_centres, robot, obstacles, options)
    ref_bounds, ref_free = reference.vertex_pass(roadmap.vertex_centres, need, options.exact_band, obstacles.grid,
                                                 obstacles.source)
    np.testing.assert_array_equal(free, ref_free)
    np.testing.assert_allclose(bounds[free], ref_bounds[free], atol=1e-12)
    edges = roadmap.edges
    q_from = np.ascontiguousarray(roadmap.vertices[edges[:, 0]])
    status, evaluated = kernels.edge_pass(
        edges, q_from, roadmap.delta, roadmap.speeds, bounds, free, *shape.chain, shape.n_links, shape.sphere_link,
        shape.sphere_local, need, shape.planar, options.exact_band, options.floor_m, options.max_points,
        *obstacles.grid, obstacles.has_exact, *obstacles.primitives)
    fk = reference.SphereFK(robot, shape.sphere_link, shape.sphere_local, shape.planar)
    ref_status, ref_evaluated = reference.edge_pass(edges, q_from, roadmap.delta, roadmap.speeds, bounds, free, fk,
                                                    need, options.exact_band, options.floor_m, options.max_points,
                                                    obstacles.grid, obstacles.source)
    return status, evaluated, ref_status, ref_evaluated


@pytest.mark.parametrize("seed", range(4))
def test_edge_pass_equals_its_reference_on_random_workspaces(gen3, roadmap, seed):
    workspace = _mixed_workspace(seed) if seed % 2 else random_workspace("gen3", seed)
    options = DRMOptions(grid_resolution_m=[0.04, 0.05, 0.03, 0.06][seed], max_points=[256, 8, 64, 256][seed],
                         floor_m=[1e-3, 1e-3, 5e-3, 2e-2][seed])
    status, evaluated, ref_status, ref_evaluated = _passes(gen3, roadmap, workspace, options)
    np.testing.assert_array_equal(status, ref_status)
    np.testing.assert_array_equal(evaluated, ref_evaluated)
    assert set(np.unique(status)) <= {kernels.FREE, kernels.BLOCKED_ENDPOINT, kernels.BLOCKED_HIT,
                                      kernels.BLOCKED_GRAZE, kernels.BLOCKED_BUDGET}


def test_point_cloud_workspace_uses_clamped_bounds_and_never_exact(gen3, roadmap):
    cloud = Workspace.from_points(random_workspace("gen3", 5).points_m)
    status, evaluated, ref_status, ref_evaluated = _passes(gen3, roadmap, cloud, DRMOptions())
    np.testing.assert_array_equal(status, ref_status)
    np.testing.assert_array_equal(evaluated, ref_evaluated)


def test_segment_distance_matches_the_service_formula():
    from service.collision.geometry_kernels import _segment_distance
    from service.robots.segments import segment_distances

    rng = np.random.default_rng(5)
    a, b = rng.uniform(-0.5, 0.5, (40, 3)), rng.uniform(-0.5, 0.5, (40, 3))
    b[:4] = a[:4]  # points
    b[4:8] = a[4:8] + 1e-12
    b[10] = a[10] + 2.0 * (b[11] - a[11])  # parallel to segment 11
    a[12], b[12] = a[13] + 0.1, b[13] + 0.1  # parallel, offset
    pairs = [(i, j) for i in range(40) for j in range(40) if i != j]
    mine = np.array([_segment_distance(a, b, i, j) for i, j in pairs])
    i, j = np.array(pairs).T
    np.testing.assert_allclose(mine, segment_distances(a[i], b[i], a[j], b[j]), rtol=0, atol=1e-15)


def test_self_table_motion_pass_evaluates_what_todays_check_does(gen3):
    """Same flags and, edge by edge, as many evaluated configurations as ``check_motions_validated`` makes with the
    obstacle-free checker (the same march)."""
    from service.collision import MotionResolution, check_motions_validated
    from service.roadmap.roadmap import obstacle_free_checker, self_table_motion_free

    checker = obstacle_free_checker(gen3)
    rng = np.random.default_rng(9)
    q_from = gen3.sample_configurations(rng, 60)
    q_to = q_from + rng.uniform(-0.6, 0.6, q_from.shape)
    q_to[:20] = gen3.sample_configurations(rng, 20)  # long ones: some hit the table or the robot
    spy = {}
    original = kernels.self_table_motion_pass

    def recording(*args):
        spy["out"] = original(*args)
        return spy["out"]

    kernels.self_table_motion_pass = recording
    try:
        free = self_table_motion_free(checker, q_from, q_to)
    finally:
        kernels.self_table_motion_pass = original
    counts = []
    for k in range(len(q_from)):
        checker.checks = 0
        assert free[k] == (not check_motions_validated(checker, q_from[k:k + 1], q_to[k:k + 1], MotionResolution())[0])
        counts.append(checker.checks)
    np.testing.assert_array_equal(spy["out"][1], counts)
    assert 0 < free.sum() < len(free)
