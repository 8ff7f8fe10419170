"""Laws of RobotModel: joints and limits, configuration validation, sampling, collision pairs, lever arms."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from service.errors import C2GError, InvalidConfigurationError
from service.robots import BUILTIN_ROBOT_NAMES, LinkShape, build_robot_model, load_robot
from service.robots.model import LIMIT_CLAMP_TOLERANCE_RAD
from service.robots.registry import SHIPPED_MODEL_STORE as ROBOT_DATA_DIR

ROBOTS = BUILTIN_ROBOT_NAMES
PI = math.pi

EXPECTED_JOINTS = {
    "planar2": (("joint_1", "joint_2"), ("continuous", "continuous")),
    "arm3": (("base_yaw", "base_pitch", "elbow_pitch"), ("continuous", "revolute", "revolute")),
    "gen3": (tuple(f"joint_{i}" for i in range(1, 8)),
             ("continuous", "revolute", "continuous", "revolute", "continuous", "revolute", "continuous")),
}
EXPECTED_LIMITS = {
    "planar2": [(-PI, PI), (-PI, PI)],
    "arm3": [(-PI, PI), (-2.0, 2.0), (-2.6, 2.6)],
    "gen3": [(-PI, PI), (-2.24, 2.24), (-PI, PI), (-2.57, 2.57), (-PI, PI), (-2.09, 2.09), (-PI, PI)],
}
EXPECTED_VELOCITY = {
    "planar2": [2.0, 2.0],
    "arm3": [2.0, 2.0, 2.0],
    "gen3": [1.3963] * 4 + [1.2218] * 3,
}


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


# ----- joints and limits ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_names_types_and_counts(name):
    model = load_robot(name)
    names, types = EXPECTED_JOINTS[name]
    assert model.joint_names == names
    assert model.joint_types == types
    assert model.dof == len(names) == model.joint_limits_rad.shape[0]
    np.testing.assert_array_equal(model.continuous_joints, [t == "continuous" for t in types])
    assert model.link_names[0] == "base_link"
    assert len(model.link_names) == len(model.parsed.joints) + 1


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_limits_and_velocity_limits(name):
    model = load_robot(name)
    assert model.joint_limits_rad.shape == (model.dof, 2)
    np.testing.assert_allclose(model.joint_limits_rad, EXPECTED_LIMITS[name], rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.velocity_limits_rad_s, EXPECTED_VELOCITY[name], rtol=0, atol=1e-12)
    assert np.all(model.joint_limits_rad[:, 0] < model.joint_limits_rad[:, 1])


def test_continuous_joints_use_the_settings_range(robot):
    for j in np.flatnonzero(robot.continuous_joints):
        assert tuple(robot.joint_limits_rad[j]) == robot.settings.continuous_joint_range_rad


def test_settings_fields_reach_the_model(robot):
    assert robot.acceleration_limits_rad_s2.shape == (robot.dof,)
    assert np.all(robot.acceleration_limits_rad_s2 > 0)
    assert robot.home_configuration_rad.shape == (robot.dof,)
    np.testing.assert_array_equal(robot.validate_configuration(robot.home_configuration_rad),
                                  robot.home_configuration_rad)
    assert robot.workspace_dim == (2 if robot.name == "planar2" else 3)
    assert len(robot.urdf_sha256) == 64


def test_load_robot_builds_each_model_once():
    assert load_robot("gen3") is load_robot("gen3")


def test_gen3_end_effector_is_the_last_link():
    assert load_robot("gen3").link_names[-1] == "end_effector_link"


# ----- validation -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [
    np.zeros(7),                 # one configuration, not a batch
    np.zeros((2, 6)),            # wrong dof
    np.zeros((2, 8)),
    np.zeros((1, 1, 7)),         # too many dimensions
    np.float64(0.0),             # a scalar
    [[0.0] * 7, [0.0] * 6],      # ragged
], ids=["1d", "dof6", "dof8", "3d", "scalar", "ragged"])
def test_wrong_shapes_are_rejected_with_the_expected_shape(bad):
    gen3 = load_robot("gen3")
    with pytest.raises(InvalidConfigurationError, match=r"\(B, 7\)"):
        gen3.validate_configurations(bad)


def test_shape_error_lists_the_joint_names():
    with pytest.raises(InvalidConfigurationError) as info:
        load_robot("arm3").validate_configurations(np.zeros((3, 2)))
    message = str(info.value)
    assert all(name in message for name in ("base_yaw", "base_pitch", "elbow_pitch"))
    assert "(3, 2)" in message and "arm3" in message


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_rejected(value):
    q = np.zeros((4, 3))
    q[2, 1] = value
    with pytest.raises(InvalidConfigurationError, match="finite") as info:
        load_robot("arm3").validate_configurations(q)
    assert "row 2" in str(info.value)


@pytest.mark.parametrize("bad", [[["a", "b"]], [[object(), 0.0]], [[1j, 0.0]], [[{}, []]]],
                         ids=["letters", "object", "complex", "containers"])
def test_non_numeric_values_are_rejected(bad):
    with pytest.raises(InvalidConfigurationError, match="numbers"):
        load_robot("planar2").validate_configurations(bad)


def test_validation_errors_are_domain_value_errors():
    with pytest.raises(InvalidConfigurationError) as info:
        load_robot("planar2").validate_configurations([[10.0, 0.0]])
    assert isinstance(info.value, C2GError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize(("joint", "value"), [(1, 2.5), (3, -2.6), (5, 3.0), (0, 3.2), (6, -4.0)])
def test_beyond_limits_names_the_joint_and_its_limits(joint, value):
    gen3 = load_robot("gen3")
    q = np.zeros((3, 7))
    q[1, joint] = value
    with pytest.raises(InvalidConfigurationError) as info:
        gen3.validate_configurations(q)
    message = str(info.value)
    lower, upper = gen3.joint_limits_rad[joint]
    assert f"'joint_{joint + 1}'" in message
    assert f"{lower:.6g}" in message and f"{upper:.6g}" in message
    assert "row 1" in message


@pytest.mark.parametrize("side", [0, 1])
def test_values_just_outside_a_limit_are_clamped_onto_it(robot, side):
    sign = 1.0 if side else -1.0
    for j in range(robot.dof):
        q = np.tile(robot.home_configuration_rad, (2, 1))
        limit = robot.joint_limits_rad[j, side]
        q[1, j] = limit + sign * 5e-7
        clamped = robot.validate_configurations(q)
        assert clamped[1, j] == limit
        np.testing.assert_array_equal(np.delete(clamped, j, axis=1), np.delete(q, j, axis=1))
        q[1, j] = limit + sign * 1e-5
        with pytest.raises(InvalidConfigurationError, match=robot.joint_names[j]):
            robot.validate_configurations(q)


def test_clamp_tolerance_is_one_microradian():
    assert LIMIT_CLAMP_TOLERANCE_RAD == 1e-6


def test_values_within_limits_pass_through_unchanged_as_a_float64_copy(robot):
    q = robot.sample_configurations(np.random.default_rng(1), 50)
    q[0] = robot.joint_limits_rad[:, 0]
    q[1] = robot.joint_limits_rad[:, 1]
    checked = robot.validate_configurations(q)
    np.testing.assert_array_equal(checked, q)
    assert checked.dtype == np.float64 and checked is not q
    checked[:] = 0.0
    assert np.any(q != 0.0)


def _reference_validation(robot, q: np.ndarray) -> np.ndarray | None:
    """What validate_configurations must answer for q (B, dof): None where it must refuse (a value that is not
    finite, or more than the tolerance outside a limit), else q clipped into the limits."""
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    if not np.isfinite(q).all():
        return None
    if ((q < lower - LIMIT_CLAMP_TOLERANCE_RAD) | (q > upper + LIMIT_CLAMP_TOLERANCE_RAD)).any():
        return None
    return np.clip(q, lower, upper)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(ROBOTS), st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_validation_matches_the_reference_on_mixed_inputs(name, seed, rows):
    """In-limit, within-tolerance, just-beyond and non-finite values mixed: the same answer as the checks spelled
    out (the common in-limit case takes a shortcut)."""
    robot = load_robot(name)
    rng = np.random.default_rng(seed)
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    q = robot.sample_configurations(rng, rows)
    offsets = np.array([0.0, 5e-7, -5e-7, 2e-6, -2e-6])
    for _ in range(int(rng.integers(0, 3))):
        r, j = int(rng.integers(rows)), int(rng.integers(robot.dof))
        q[r, j] = (lower[j], upper[j])[int(rng.integers(2))] + rng.choice(offsets)
    if rng.random() < 0.2:
        q[int(rng.integers(rows)), int(rng.integers(robot.dof))] = rng.choice([np.nan, np.inf, -np.inf])
    expected = _reference_validation(robot, q)
    if expected is None:
        with pytest.raises(InvalidConfigurationError):
            robot.validate_configurations(q)
        return
    np.testing.assert_array_equal(robot.validate_configurations(q), expected)
    np.testing.assert_array_equal(robot.validate_configuration(q[0]), expected[0])


def test_integer_and_list_inputs_are_accepted():
    checked = load_robot("arm3").validate_configurations([[0, 1, -2], [3, 0, 0]])
    assert checked.dtype == np.float64
    np.testing.assert_array_equal(checked, [[0.0, 1.0, -2.0], [3.0, 0.0, 0.0]])


def test_forward_kinematics_validates_its_input():
    gen3 = load_robot("gen3")
    with pytest.raises(InvalidConfigurationError, match="joint_2"):
        gen3.forward_kinematics(np.array([[0.0, 2.3, 0, 0, 0, 0, 0]]))
    clamped = gen3.forward_kinematics(np.array([[0.0, 2.24 + 5e-7, 0, 0, 0, 0, 0]]))
    np.testing.assert_array_equal(clamped, gen3.forward_kinematics(np.array([[0.0, 2.24, 0, 0, 0, 0, 0]])))


def test_validate_configuration_checks_one_configuration(robot):
    q = robot.sample_configurations(np.random.default_rng(2), 1)[0]
    checked = robot.validate_configuration(list(q))
    assert checked.shape == (robot.dof,)
    np.testing.assert_array_equal(checked, q)
    upper = robot.joint_limits_rad[:, 1]
    np.testing.assert_array_equal(robot.validate_configuration(upper + 5e-7), upper)


@pytest.mark.parametrize("bad", [np.zeros((1, 3)), np.zeros(2), np.zeros(4), 0.0, [[0.0, 0.0, 0.0]]],
                         ids=["batch", "short", "long", "scalar", "nested"])
def test_validate_configuration_rejects_other_shapes(bad):
    with pytest.raises(InvalidConfigurationError, match="list of 3"):
        load_robot("arm3").validate_configuration(bad)


@pytest.mark.parametrize("bad", [[math.nan, 0.0, 0.0], [0.0, 2.1, 0.0], ["x", 0.0, 0.0]])
def test_validate_configuration_rejects_bad_values(bad):
    with pytest.raises(InvalidConfigurationError):
        load_robot("arm3").validate_configuration(bad)


def test_what_names_the_argument_in_messages():
    with pytest.raises(InvalidConfigurationError, match=r"^goal"):
        load_robot("planar2").validate_configuration([9.0, 0.0], what="goal")
    with pytest.raises(InvalidConfigurationError, match=r"^starts"):
        load_robot("planar2").validate_configurations([[9.0, 0.0]], what="starts")


# ----- sampling ---------------------------------------------------------------------------------------------


def test_samples_lie_within_the_limits_and_pass_validation(robot):
    q = robot.sample_configurations(np.random.default_rng(3), 2000)
    assert q.shape == (2000, robot.dof)
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    assert np.all(q >= lower) and np.all(q <= upper)
    np.testing.assert_array_equal(robot.validate_configurations(q), q)
    # uniform: every joint's range is covered nearly end to end
    span = upper - lower
    assert np.all(q.min(axis=0) < lower + 0.01 * span) and np.all(q.max(axis=0) > upper - 0.01 * span)


def test_sampling_is_deterministic_by_seed(robot):
    first = robot.sample_configurations(np.random.default_rng(42), 10)
    again = robot.sample_configurations(np.random.default_rng(42), 10)
    other = robot.sample_configurations(np.random.default_rng(43), 10)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_sampling_zero_configurations(robot):
    assert robot.sample_configurations(np.random.default_rng(0), 0).shape == (0, robot.dof)


# ----- self-collision pairs and table links -----------------------------------------------------------------


def _shape_links(model) -> list[int]:
    return sorted({shape.link_index for shape in model.shapes})


def test_self_collision_pairs_are_ordered_unique_geometry_links(robot):
    pairs = robot.self_collision_pairs
    assert len(set(pairs)) == len(pairs)
    shape_links = set(_shape_links(robot))
    for a, b in pairs:
        assert a < b
        assert a in shape_links and b in shape_links


def test_self_collision_pairs_never_contain_adjacent_links(robot):
    joined = {frozenset((j.parent_link_index, j.child_link_index)) for j in robot.parsed.joints}
    shape_links = _shape_links(robot)
    # links joined through links without geometry count as adjacent too
    consecutive = {frozenset(p) for p in itertools.pairwise(shape_links)}
    for a, b in robot.self_collision_pairs:
        assert frozenset((a, b)) not in joined
        assert frozenset((a, b)) not in consecutive


def test_self_collision_pairs_exclude_the_skip_pairs_and_nothing_else(robot):
    index = {name: i for i, name in enumerate(robot.link_names)}
    skipped = {frozenset((index[a], index[b])) for a, b in (s.links for s in robot.settings.self_collision_skip_pairs)}
    pairs = {frozenset(p) for p in robot.self_collision_pairs}
    assert not pairs & skipped
    shape_links = _shape_links(robot)
    expected = {frozenset((a, b)) for k, a in enumerate(shape_links) for b in shape_links[k + 2:]} - skipped
    assert pairs == expected


def test_self_collision_pairs_of_the_builtin_robots():
    assert load_robot("planar2").self_collision_pairs == ()  # its only non-adjacent pair is skipped
    arm3 = load_robot("arm3")
    named = {(arm3.link_names[a], arm3.link_names[b]) for a, b in arm3.self_collision_pairs}
    assert named == {("base_link", "forearm_link"), ("turntable_link", "forearm_link")}
    gen3 = load_robot("gen3")
    assert len(gen3.self_collision_pairs) == 21  # 8 geometry links: C(8, 2) - 7 adjacent


def test_table_links_are_the_geometry_links_except_the_skipped_ones(robot):
    if robot.table is None:
        assert robot.table_link_indices == ()
        return
    assert robot.link_names.index("base_link") not in robot.table_link_indices
    expected = tuple(i for i in _shape_links(robot) if robot.link_names[i] not in robot.settings.table_skip_links)
    assert robot.table_link_indices == expected
    assert robot.table.top_z_m == pytest.approx(0.0)


def test_table_links_of_the_builtin_robots():
    assert load_robot("planar2").table is None
    assert load_robot("arm3").table_link_indices == (1, 2, 3)
    assert load_robot("gen3").table_link_indices == tuple(range(1, 8))


# ----- lever arms -------------------------------------------------------------------------------------------


def _capsule_points(shape: LinkShape, rng: np.random.Generator, count: int) -> np.ndarray:
    """Points on the surface of ``shape``'s bounding capsule, in the link frame -> (count, 3)."""
    a, b, radius = shape.bounding_capsule()
    axis = b - a
    t = rng.uniform(0.0, 1.0, count)
    directions = rng.normal(size=(count, 3))
    if np.linalg.norm(axis) > 0:
        unit = axis / np.linalg.norm(axis)
        # half the points on the side wall (directions perpendicular to the axis), half on the end caps
        side = np.arange(count) % 2 == 0
        directions[side] -= np.outer(directions[side] @ unit, unit)
        caps = ~side
        t[caps] = (t[caps] > 0.5).astype(float)
        outward = np.where(t[caps] > 0.5, 1.0, -1.0)
        along = directions[caps] @ unit
        directions[caps] += np.outer(np.abs(along) * outward - along, unit)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return a + t[:, None] * axis + radius * directions


def _surface_points_world(model, poses: np.ndarray, local: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """(B, P, 3) world positions of link-frame points ``local`` = [(link index, (n, 3))...]."""
    parts = [np.einsum("bij,nj->bni", poses[:, link, :3, :3], pts) + poses[:, link, None, :3, 3]
             for link, pts in local]
    return np.concatenate(parts, axis=1)


def _check_lever_law(model, seed: int, max_step: float) -> None:
    rng = np.random.default_rng(seed)
    local = [(s.link_index, _capsule_points(s, rng, 64)) for s in model.shapes]
    q = model.sample_configurations(rng, 64)
    dq = rng.uniform(-max_step, max_step, size=q.shape) * (rng.uniform(size=q.shape) < 0.7)
    before = _surface_points_world(model, model.chain.link_poses(q), local)
    after = _surface_points_world(model, model.chain.link_poses(q + dq), local)
    moved = np.linalg.norm(after - before, axis=2).max(axis=1)
    bound = np.abs(dq) @ model.joint_lever_arms_m
    assert np.all(moved <= bound + 1e-9), (moved - bound).max()


def test_lever_arms_bound_surface_motion_for_small_steps(robot):
    _check_lever_law(robot, seed=11, max_step=0.02)


def test_lever_arms_bound_surface_motion_for_large_steps(robot):
    _check_lever_law(robot, seed=12, max_step=1.0)


def test_lever_arms_are_positive_and_shrink_toward_the_tip(robot):
    levers = robot.joint_lever_arms_m
    assert levers.shape == (robot.dof,)
    assert np.all(levers > 0)
    assert np.all(np.diff(levers) <= 1e-12)


def test_planar2_lever_arms_are_the_reach_plus_the_capsule_radius():
    # joint_1 turns both links (1.0 m + 0.03 m radius); joint_2 turns link_2 (0.5 m + 0.03 m)
    np.testing.assert_allclose(load_robot("planar2").joint_lever_arms_m, [1.03, 0.53], atol=1e-12)


def test_planar2_lever_arm_is_attained_when_stretched():
    planar2 = load_robot("planar2")
    tip = np.array([0.5 + 0.03, 0.0, 0.0])  # outermost point of link_2's capsule, link frame
    dq = 1e-6
    p0 = planar2.forward_kinematics(np.zeros((1, 2)))[0, 2]
    p1 = planar2.forward_kinematics(np.array([[dq, 0.0]]))[0, 2]
    moved = np.linalg.norm((p1[:3, :3] @ tip + p1[:3, 3]) - (p0[:3, :3] @ tip + p0[:3, 3]))
    assert moved == pytest.approx(planar2.joint_lever_arms_m[0] * dq, rel=1e-6)


PRISMATIC_ROBOT = """<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="base_link"/>
  <joint name="turn" type="revolute">
    <parent link="base_link"/><child link="carriage"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/>
  </joint>
  <link name="carriage">
    <collision><origin xyz="0.1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.1 0.05"/></geometry></collision>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="carriage"/><child link="rod"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.3" velocity="0.5" effort="1"/>
  </joint>
  <link name="rod">
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.02" length="0.1"/></geometry>
    </collision>
  </link>
</robot>
"""


def test_lever_arms_bound_surface_motion_with_a_prismatic_joint(tmp_path: Path):
    urdf = tmp_path / "slider_arm.urdf"
    urdf.write_text(PRISMATIC_ROBOT)
    settings = json.loads((ROBOT_DATA_DIR / "arm3" / "robot.json").read_text())
    settings.update(acceleration_limits_rad_s2=[4.0, 1.0], home_configuration_rad=[0.0, 0.0],
                    self_collision_skip_pairs=[])
    settings_path = tmp_path / "slider_arm.json"
    settings_path.write_text(json.dumps(settings))
    model = build_robot_model("slider_arm", urdf, settings_path)
    assert model.joint_types == ("revolute", "prismatic")
    # turn: the rod's far end reaches 0.2 + 0.3 (travel) + |(0, 0, 0.1)| + 0.02; slide: 1 m per m
    np.testing.assert_allclose(model.joint_lever_arms_m, [0.2 + 0.3 + math.hypot(0.0, 0.1) + 0.02, 1.0])
    _check_lever_law(model, seed=13, max_step=0.05)
    _check_lever_law(model, seed=14, max_step=0.4)


# ----- bounding capsules ------------------------------------------------------------------------------------


def _distance_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    axis = b - a
    length_sq = float(axis @ axis)
    t = np.zeros(len(points)) if length_sq == 0 else np.clip((points - a) @ axis / length_sq, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * axis), axis=1)


def _origin(rotvec, translation) -> np.ndarray:
    origin = np.eye(4)
    origin[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    origin[:3, 3] = translation
    return origin


coords = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)
rotvecs = st.tuples(coords, coords, coords).map(lambda v: np.asarray(v) * PI)
translations = st.tuples(coords, coords, coords).map(np.asarray)
sizes = st.floats(min_value=1e-3, max_value=1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=80, deadline=None)
@given(size=st.tuples(sizes, sizes, sizes), rotvec=rotvecs, translation=translations, seed=st.integers(0, 2**32 - 1))
def test_bounding_capsule_contains_the_box(size, rotvec, translation, seed):
    origin = _origin(rotvec, translation)
    shape = LinkShape(0, "link", "box", origin, size_m=size)
    rng = np.random.default_rng(seed)
    local = rng.uniform(-0.5, 0.5, size=(200, 3)) * np.asarray(size)
    corners = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5])).reshape(3, -1).T * np.asarray(size)
    local = np.vstack([local, corners])
    points = local @ origin[:3, :3].T + origin[:3, 3]
    a, b, radius = shape.bounding_capsule()
    distance = _distance_to_segment(points, a, b)
    assert np.all(distance <= radius + 1e-12)
    # the corners touch the capsule: the bound is tight
    assert distance[-8:].max() == pytest.approx(radius, rel=1e-9)


@settings(max_examples=80, deadline=None)
@given(radius=sizes, length=sizes, rotvec=rotvecs, translation=translations, seed=st.integers(0, 2**32 - 1),
       kind=st.sampled_from(["cylinder", "capsule"]))
def test_bounding_capsule_contains_cylinders_and_capsules(radius, length, rotvec, translation, seed, kind):
    origin = _origin(rotvec, translation)
    shape = LinkShape(0, "link", kind, origin, radius_m=radius, length_m=length)
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(size=300))
    phi = rng.uniform(0.0, 2 * PI, size=300)
    local = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-length / 2, length / 2, 300)])
    points = local @ origin[:3, :3].T + origin[:3, 3]
    a, b, bound = shape.bounding_capsule()
    assert bound == radius
    assert np.linalg.norm(b - a) == pytest.approx(length, rel=1e-12)
    np.testing.assert_allclose((a + b) / 2, origin[:3, 3], atol=1e-12)
    np.testing.assert_allclose((b - a) / length, origin[:3, 2], atol=1e-9)
    assert np.all(_distance_to_segment(points, a, b) <= radius + 1e-12)


@settings(max_examples=40, deadline=None)
@given(radius=sizes, translation=translations, seed=st.integers(0, 2**32 - 1))
def test_bounding_capsule_of_a_sphere_is_the_sphere(radius, translation, seed):
    shape = LinkShape(0, "link", "sphere", _origin(np.zeros(3), translation), radius_m=radius)
    a, b, bound = shape.bounding_capsule()
    np.testing.assert_array_equal(a, translation)
    np.testing.assert_array_equal(b, translation)
    assert bound == radius
    rng = np.random.default_rng(seed)
    inside = rng.normal(size=(100, 3))
    inside *= radius * rng.uniform(size=(100, 1)) / np.linalg.norm(inside, axis=1, keepdims=True)
    assert np.all(_distance_to_segment(inside + translation, a, b) <= radius + 1e-12)


def test_bounding_capsule_returns_copies():
    origin = _origin(np.zeros(3), np.array([0.1, 0.2, 0.3]))
    shape = LinkShape(0, "link", "sphere", origin, radius_m=0.1)
    a, b, _ = shape.bounding_capsule()
    a[:] = 9.0
    np.testing.assert_array_equal(shape.origin[:3, 3], [0.1, 0.2, 0.3])
    assert np.all(b != 9.0)
