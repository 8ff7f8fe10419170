"""Laws of the speed bounds behind adaptive motion checks: no point or gap moves faster than bounded."""

import numpy as np
import pytest

from service.collision.lever_bounds import pair_gap_levers, point_levers, segment_levers
from service.robots import load_robot
from service.robots.segments import segment_distances
from service.robots.spheres import LinkPointTransformer, robot_capsules, robot_spheres

NAMES = ["planar2", "arm3", "gen3"]


def _world(robot, link_index, local, q):
    rotations, positions = robot.chain.link_frames(q)
    return LinkPointTransformer(link_index, local)(rotations, positions)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("step", [1e-3, 0.05])
def test_points_move_no_faster_than_their_levers(name, step):
    robot = load_robot(name)
    spheres = robot_spheres(robot_capsules(robot), 0.002)
    levers = point_levers(robot, spheres.link_index, spheres.centres_local_m)
    rng = np.random.default_rng(0)
    q = robot.sample_configurations(rng, 400)
    dq = rng.uniform(-step, step, q.shape)
    moved = np.linalg.norm(_world(robot, spheres.link_index, spheres.centres_local_m, q + dq)
                           - _world(robot, spheres.link_index, spheres.centres_local_m, q), axis=-1)
    assert np.all(moved <= np.abs(dq) @ levers + 1e-12)


def test_points_on_a_joint_axis_do_not_move_with_that_joint():
    robot = load_robot("gen3")
    capsules = robot_capsules(robot)
    bracelet = capsules.link_index == robot.link_names.index("bracelet_link")
    levers = segment_levers(robot, capsules.link_index[bracelet], capsules.a_local_m[bracelet],
                            capsules.b_local_m[bracelet])
    np.testing.assert_allclose(levers[6], 0.0, atol=1e-12)  # the bracelet capsule lies on joint 7's axis
    assert levers[5, 0] > 0.05


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_self_collision_gaps_change_no_faster_than_their_levers(name):
    robot = load_robot(name)
    capsules = robot_capsules(robot)
    by_link = {}
    for k, link in enumerate(capsules.link_index):
        by_link.setdefault(int(link), []).append(k)
    pairs = np.array([(i, j) for a, b in robot.self_collision_pairs for i in by_link[a] for j in by_link[b]])
    levers = pair_gap_levers(robot, capsules.link_index, capsules.a_local_m, capsules.b_local_m, pairs)
    rng = np.random.default_rng(1)
    q = robot.sample_configurations(rng, 400)
    dq = rng.uniform(-0.02, 0.02, q.shape)

    def gaps(configurations):
        a = _world(robot, capsules.link_index, capsules.a_local_m, configurations)
        b = _world(robot, capsules.link_index, capsules.b_local_m, configurations)
        i, j = pairs[:, 0], pairs[:, 1]
        return segment_distances(a[:, i], b[:, i], a[:, j], b[:, j])

    change = np.abs(gaps(q + dq) - gaps(q))
    assert np.all(change <= np.abs(dq) @ levers + 1e-9)
    # the bounds are much tighter than the whole-arm lever for the wrist pairs
    assert levers.sum(axis=0).min() < 0.5 * robot.joint_lever_arms_m.sum()
