"""Laws of the URDF loader and the settings file: rejected URDFs, capsule merging, prismatic joints, registry."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from service.errors import C2GError, UnknownRobotError, URDFError
from service.robots import BUILTIN_ROBOT_NAMES, available_robot_names, build_robot_model, load_robot
from service.robots.registry import SHIPPED_MODEL_STORE as ROBOT_DATA_DIR
from service.robots.urdf_loader import SUPPORTED_JOINT_TYPES, load_urdf
from service.robots.urdf_tree import ChainSelection

LIMIT = '<limit lower="-1.5" upper="1.5" velocity="1.0" effort="1"/>'


def _link(name: str, collisions: str = "") -> str:
    return f'<link name="{name}">{collisions}</link>'


def _joint(name: str, parent: str, child: str, kind: str = "revolute", limit: str = LIMIT,
           axis: str = "0 0 1", origin: str = '<origin xyz="0 0 0.1" rpy="0 0 0"/>') -> str:
    axis_element = f'<axis xyz="{axis}"/>' if axis else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f"{origin}{axis_element}{limit}</joint>")


def _robot(*elements: str) -> str:
    return '<?xml version="1.0"?>\n<robot name="test_robot">\n' + "\n".join(elements) + "\n</robot>\n"


def _sphere(radius: float, xyz: str = "0 0 0", name: str = "") -> str:
    label = f' name="{name}"' if name else ""
    return (f'<collision{label}><origin xyz="{xyz}" rpy="0 0 0"/>'
            f'<geometry><sphere radius="{radius}"/></geometry></collision>')


def _cylinder(radius: float, length: float, xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    return (f'<collision><origin xyz="{xyz}" rpy="{rpy}"/>'
            f'<geometry><cylinder radius="{radius}" length="{length}"/></geometry></collision>')


def _box(size: str, xyz: str = "0 0 0") -> str:
    return f'<collision><origin xyz="{xyz}" rpy="0 0 0"/><geometry><box size="{size}"/></geometry></collision>'


def _write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _two_link(collisions: str) -> str:
    """A one-joint robot whose moving link carries ``collisions``."""
    return _robot(_link("base_link"), _joint("j1", "base_link", "arm"), _link("arm", collisions))


# ----- rejected URDFs ---------------------------------------------------------------------------------------


def test_side_links_of_a_tree_ride_on_their_chain_link_with_their_geometry(tmp_path):
    # base -> a -> b is the actuated chain; a carries a fixed camera, b a fixed tool frame and a two-finger gripper
    text = _robot(_link("base_link"), _link("a"), _link("b", _sphere(0.05)), _link("camera", _box("0.1 0.1 0.1")),
                  _link("tool"), _link("finger", _sphere(0.02, name="pad")), _link("finger2"),
                  _joint("j1", "base_link", "a"), _joint("j2", "a", "b"),
                  _joint("cam", "a", "camera", kind="fixed", limit="", axis="",
                         origin='<origin xyz="0.2 0 0" rpy="0 0 0"/>'),
                  _joint("tcp", "b", "tool", kind="fixed", limit="", axis=""),
                  _joint("grip", "b", "finger", kind="prismatic", axis="1 0 0",
                         limit='<limit lower="0.01" upper="0.04" velocity="0.1" effort="1"/>'),
                  _joint("grip2", "b", "finger2", kind="prismatic", axis="-1 0 0",
                         limit='<limit lower="0.01" upper="0.04" velocity="0.1" effort="1"/>').replace(
                      "</joint>", '<mimic joint="grip"/></joint>'))
    parsed = load_urdf(_write(tmp_path, text))
    assert parsed.link_names == ("base_link", "a", "b")  # the chain stops above the gripper
    assert [j.name for j in parsed.actuated_joints] == ["j1", "j2"]
    # 0 is outside [0.01, 0.04]: mid-range; the mimic finger follows
    assert dict(parsed.locked_joints) == {"grip": pytest.approx(0.025), "grip2": pytest.approx(0.025)}
    camera = next(s for s in parsed.shapes if s.source_link == "camera")
    assert camera.link_name == "a" and np.allclose(camera.origin[:3, 3], [0.2, 0.0, 0.0])
    pad = next(s for s in parsed.shapes if s.source_link == "finger")
    # the finger rides on b at the joint's origin (0, 0, 0.1) plus the locked travel along x
    assert pad.link_name == "b" and np.allclose(pad.origin[:3, 3], [0.025, 0.0, 0.1])
    assert dict(parsed.riders) == {"camera": "a", "tool": "b", "finger": "b", "finger2": "b"}


def test_base_tip_and_locks_choose_the_chain(tmp_path):
    text = _robot(_link("base_link"), _link("a"), _link("b"), _link("c", _sphere(0.05)),
                  _joint("j1", "base_link", "a"), _joint("j2", "a", "b"), _joint("j3", "b", "c"))
    path = _write(tmp_path, text)
    parsed = load_urdf(path, ChainSelection(base="a", tip="b"))
    assert parsed.link_names == ("a", "b") and dict(parsed.locked_joints) == {"j1": 0.0, "j3": 0.0}
    parsed = load_urdf(path, ChainSelection(tip="b", locks=(("j3", 1.0),)))
    c = next(s for s in parsed.shapes if s.source_link == "c")
    assert c.link_name == "b" and np.allclose(c.origin[:3, 3], [0.0, 0.0, 0.1])  # j3 turns about z: c stays put
    assert dict(parsed.locked_joints) == {"j3": 1.0}


def test_every_problem_is_reported_at_once_with_its_fix(tmp_path):
    text = _robot(_link("base_link"), _link("a", _sphere(-1.0)), _link("b"),
                  _joint("j1", "base_link", "a", limit='<limit effort="1"/>'), _joint("j2", "a", "b"))
    with pytest.raises(URDFError) as info:
        load_urdf(_write(tmp_path, text), ChainSelection(locks=(("nope", 1.0), ("j2", 0.5))))
    message = str(info.value)
    assert "5 problems" in message
    assert "'j1' lacks a <limit velocity" in message and "'j1' (revolute) lacks joint limits" in message
    assert "not > 0" in message
    assert "no joint 'nope'" in message and "'j2' is on the planned chain" in message


@pytest.mark.parametrize(("selection", "match"), [
    (ChainSelection(base="nowhere"), "--base 'nowhere' is not a link"),
    (ChainSelection(tip="nowhere"), "--tip 'nowhere' is not a link"),
    (ChainSelection(base="arm", tip="base_link"), "--tip 'base_link' is not below --base 'arm'"),
    (ChainSelection(tip="base_link"), "no actuated joint"),
], ids=["unknown-base", "unknown-tip", "tip-above-base", "empty-chain"])
def test_a_bad_chain_selection_is_named(tmp_path, selection, match):
    with pytest.raises(URDFError, match=match):
        load_urdf(_write(tmp_path, _two_link(_sphere(0.1))), selection)


def test_a_missing_mesh_names_the_link_the_file_and_the_fix(tmp_path):
    mesh = '<collision name="shell"><geometry><mesh filename="package://my_robot/meshes/arm.stl"/></geometry></collision>'
    with pytest.raises(URDFError) as info:
        load_urdf(_write(tmp_path, _two_link(mesh)))
    message = str(info.value)
    assert "link 'arm' collision 'shell'" in message and "package 'my_robot' not found" in message
    assert "--package-path" in message


def test_an_unreadable_mesh_names_its_file(tmp_path):
    (tmp_path / "arm.stl").write_text("solid broken\nfacet normal oops\n")
    mesh = '<collision name="shell"><geometry><mesh filename="arm.stl"/></geometry></collision>'
    with pytest.raises(URDFError, match=r"'arm\.stl'"):
        load_urdf(_write(tmp_path, _two_link(mesh)))


def test_a_mesh_is_kept_as_its_hull_at_its_scale(tmp_path):
    import trimesh

    trimesh.creation.box(extents=(1.0, 2.0, 3.0)).export(tmp_path / "block.stl")
    mesh = '<collision><geometry><mesh filename="block.stl" scale="0.1 0.1 0.1"/></geometry></collision>'
    shape = load_urdf(_write(tmp_path, _two_link(mesh))).shapes[0]
    assert shape.kind == "mesh" and shape.mesh_file.endswith("block.stl")
    assert np.allclose(np.ptp(shape.hull_vertices_m, axis=0), [0.1, 0.2, 0.3])
    a, b, radius = shape.bounding_capsule()  # contains every hull vertex
    from service.robots.segments import segment_distances

    distances = segment_distances(shape.hull_vertices_m, shape.hull_vertices_m, a, b)
    assert (distances <= radius).all()


@pytest.mark.parametrize("limit", ['<limit velocity="1.0" effort="1"/>', '<limit lower="-1" velocity="1" effort="1"/>',
                                   '<limit lower="1" upper="-1" velocity="1" effort="1"/>'],
                         ids=["no-bounds", "no-upper", "reversed"])
@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_a_bounded_joint_without_limits_is_named(tmp_path, kind, limit):
    text = _robot(_link("base_link"), _joint("shoulder", "base_link", "arm", kind=kind, limit=limit), _link("arm"))
    with pytest.raises(URDFError, match="lower < upper") as info:
        load_urdf(_write(tmp_path, text))
    assert "'shoulder'" in str(info.value) and kind in str(info.value)


@pytest.mark.parametrize("kind", ["revolute", "continuous", "prismatic"])
def test_an_actuated_joint_without_a_limit_element_is_named(tmp_path, kind):
    text = _robot(_link("base_link"), _joint("shoulder", "base_link", "arm", kind=kind, limit=""), _link("arm"))
    with pytest.raises(URDFError, match="velocity") as info:
        load_urdf(_write(tmp_path, text))
    assert "'shoulder'" in str(info.value)


@pytest.mark.parametrize("limit", ['<limit lower="-1" upper="1" effort="1"/>', '<limit effort="1"/>',
                                   '<limit lower="-1" upper="1" velocity="0" effort="1"/>',
                                   '<limit lower="-1" upper="1" velocity="-2" effort="1"/>'],
                         ids=["missing", "missing-continuous", "zero", "negative"])
def test_a_missing_or_non_positive_velocity_limit_is_named(tmp_path, limit):
    kind = "continuous" if "lower" not in limit else "revolute"
    text = _robot(_link("base_link"), _joint("elbow", "base_link", "arm", kind=kind, limit=limit), _link("arm"))
    with pytest.raises(URDFError, match=r"'elbow' lacks a <limit velocity=\.\.\.> > 0"):
        load_urdf(_write(tmp_path, text))


@pytest.mark.parametrize("kind", ["floating", "planar", "spherical"])
def test_unsupported_joint_types_list_the_supported_ones(tmp_path, kind):
    text = _robot(_link("base_link"), _joint("free", "base_link", "arm", kind=kind, limit=""), _link("arm"))
    with pytest.raises(URDFError) as info:
        load_urdf(_write(tmp_path, text))
    message = str(info.value)
    assert "'free'" in message and repr(kind) in message
    assert all(supported in message for supported in SUPPORTED_JOINT_TYPES)


def test_a_zero_axis_is_rejected(tmp_path):
    text = _robot(_link("base_link"), _joint("j1", "base_link", "arm", axis="0 0 0"), _link("arm"))
    with pytest.raises(URDFError, match="'j1' has a zero <axis>"):
        load_urdf(_write(tmp_path, text))


def test_a_mimic_of_a_chain_joint_is_rejected_and_an_off_chain_mimic_follows_its_leader(tmp_path):
    mimic = _joint("j2", "arm", "hand").replace("</joint>", '<mimic joint="j1"/></joint>')
    text = _robot(_link("base_link"), _joint("j1", "base_link", "arm"), _link("arm"), mimic, _link("hand"))
    with pytest.raises(URDFError, match=r"'j2' uses <mimic> of 'j1', which is on the planned chain"):
        load_urdf(_write(tmp_path, text))
    gripper = _robot(_link("base_link"), _link("arm"), _link("left"), _link("right"),
                     _joint("j1", "base_link", "arm"), _joint("fl", "arm", "left", kind="prismatic"),
                     _joint("fr", "arm", "right", kind="prismatic").replace(
                         "</joint>", '<mimic joint="fl" multiplier="-1" offset="0.1"/></joint>'))
    parsed = load_urdf(_write(tmp_path, gripper, "gripper.urdf"), ChainSelection(locks=(("fl", 0.2),)))
    assert parsed.tip_link == "arm" and dict(parsed.locked_joints) == {"fl": 0.2, "fr": pytest.approx(-0.1)}


@pytest.mark.parametrize("joints", ["", "fixed"], ids=["single-link", "fixed-only"])
def test_a_robot_without_an_actuated_joint_is_rejected(tmp_path, joints):
    elements = [_link("base_link", _sphere(0.1))]
    if joints:
        elements += [_joint("bolt", "base_link", "plate", kind="fixed", limit="", axis=""), _link("plate")]
    with pytest.raises(URDFError, match="no actuated joint"):
        load_urdf(_write(tmp_path, _robot(*elements)))


def test_disconnected_links_are_rejected_with_their_roots(tmp_path):
    text = _robot(_link("base_link"), _link("arm"), _link("stray"), _joint("j1", "base_link", "arm"))
    with pytest.raises(URDFError, match="one root link") as info:
        load_urdf(_write(tmp_path, text))
    assert "'base_link'" in str(info.value) and "'stray'" in str(info.value)


def test_a_cycle_is_rejected(tmp_path):
    text = _robot(_link("a"), _link("b"), _joint("ab", "a", "b"), _joint("ba", "b", "a"))
    with pytest.raises(URDFError, match="one root link"):
        load_urdf(_write(tmp_path, text))


@pytest.mark.parametrize("text", ["<robot name='x'><link name='a'><joint", "not xml at all", "",
                                  "<?xml version='1.0'?><foo/>", _two_link("").replace("<robot", "<robot><robot", 1)],
                         ids=["unclosed", "text", "empty", "not-a-robot", "nested-robot"])
def test_malformed_xml_raises_urdf_error(tmp_path, text):
    with pytest.raises(URDFError) as info:
        load_urdf(_write(tmp_path, text))
    assert str(tmp_path) in str(info.value)


def test_a_truncated_urdf_is_rejected_not_loaded_as_a_shorter_chain(tmp_path):
    full = (ROBOT_DATA_DIR / "arm3" / "robot.urdf").read_text()
    truncated = full[:full.index('<joint name="elbow_pitch"')]  # well-formed up to here, no </robot>
    with pytest.raises(URDFError):
        load_urdf(_write(tmp_path, truncated))


def test_a_missing_file_raises_urdf_error(tmp_path):
    with pytest.raises(URDFError, match="cannot read URDF"):
        load_urdf(tmp_path / "absent.urdf")


def test_urdf_errors_are_domain_value_errors(tmp_path):
    with pytest.raises(C2GError) as info:
        load_urdf(_write(tmp_path, "garbage"))
    assert isinstance(info.value, ValueError)


# ----- collision primitives and capsule merging -------------------------------------------------------------


def test_a_lone_cylinder_stays_a_cylinder(tmp_path):
    (shape,) = load_urdf(_write(tmp_path, _two_link(_cylinder(0.05, 0.3, xyz="0 0 0.15")))).shapes
    assert (shape.kind, shape.link_name, shape.link_index) == ("cylinder", "arm", 1)
    assert shape.radius_m == 0.05 and shape.length_m == 0.3
    np.testing.assert_allclose(shape.origin[:3, 3], [0.0, 0.0, 0.15])


def test_a_cylinder_with_two_matching_end_spheres_is_one_capsule(tmp_path):
    collisions = _cylinder(0.04, 0.4, xyz="0.2 0 0", rpy=f"0 {math.pi / 2} 0") + _sphere(0.04) \
        + _sphere(0.04, xyz="0.4 0 0")
    (capsule,) = load_urdf(_write(tmp_path, _two_link(collisions))).shapes
    assert capsule.kind == "capsule" and capsule.radius_m == 0.04 and capsule.length_m == 0.4
    a, b, radius = capsule.bounding_capsule()
    ends = sorted([a, b], key=lambda p: p[0])
    np.testing.assert_allclose(ends, [[0.0, 0.0, 0.0], [0.4, 0.0, 0.0]], atol=1e-12)
    assert radius == 0.04


def test_capsule_spheres_may_come_first(tmp_path):
    collisions = _sphere(0.03, xyz="0 0 0.5") + _sphere(0.03, xyz="0 0 0.1") + _cylinder(0.03, 0.4, xyz="0 0 0.3")
    assert [s.kind for s in load_urdf(_write(tmp_path, _two_link(collisions))).shapes] == ["capsule"]


def test_two_capsules_on_one_link_merge_separately(tmp_path):
    collisions = (_cylinder(0.03, 0.2, xyz="0 0 0.1") + _sphere(0.03) + _sphere(0.03, xyz="0 0 0.2")
                  + _cylinder(0.05, 0.2, xyz="0 0 0.3") + _sphere(0.05, xyz="0 0 0.2") + _sphere(0.05, xyz="0 0 0.4"))
    shapes = load_urdf(_write(tmp_path, _two_link(collisions))).shapes
    assert sorted((s.kind, s.radius_m) for s in shapes) == [("capsule", 0.03), ("capsule", 0.05)]


@pytest.mark.parametrize("spheres", [
    _sphere(0.04),                                              # one end only
    _sphere(0.04) + _sphere(0.05, xyz="0 0 0.4"),               # radius mismatch at one end
    _sphere(0.04, xyz="0 0 0.01") + _sphere(0.04, xyz="0 0 0.4"),  # an end sphere off the axis end
    _sphere(0.04) + _sphere(0.04),                              # both at the same end
], ids=["one-end", "radius-mismatch", "off-end", "same-end"])
def test_a_cylinder_without_two_matching_end_spheres_is_not_merged(tmp_path, spheres):
    shapes = load_urdf(_write(tmp_path, _two_link(_cylinder(0.04, 0.4, xyz="0 0 0.2") + spheres))).shapes
    kinds = sorted(s.kind for s in shapes)
    assert "capsule" not in kinds
    assert kinds.count("cylinder") == 1 and len(shapes) == 1 + spheres.count("<sphere")


def test_a_box_stays_a_box(tmp_path):
    (box,) = load_urdf(_write(tmp_path, _two_link(_box("0.1 0.2 0.3", xyz="0.05 0 0")))).shapes
    assert box.kind == "box" and box.size_m == (0.1, 0.2, 0.3)
    np.testing.assert_allclose(box.origin[:3, 3], [0.05, 0.0, 0.0])


def test_shapes_keep_their_link_and_a_link_without_collisions_has_none(tmp_path):
    text = _robot(_link("base_link", _sphere(0.1)), _joint("j1", "base_link", "arm"),
                  _link("arm", _box("0.1 0.1 0.1")), _joint("j2", "arm", "empty"), _link("empty"))
    parsed = load_urdf(_write(tmp_path, text))
    assert parsed.link_names == ("base_link", "arm", "empty")
    assert [(s.link_index, s.link_name, s.kind) for s in parsed.shapes] == [(0, "base_link", "sphere"),
                                                                           (1, "arm", "box")]


BUILTIN_SHAPES = {
    "planar2": [("base_link", "sphere", 0.05), ("link_1", "capsule", 0.03), ("link_2", "capsule", 0.03)],
    "arm3": [("base_link", "cylinder", 0.06), ("turntable_link", "sphere", 0.06), ("upper_arm_link", "capsule", 0.04),
             ("forearm_link", "capsule", 0.035)],
    "gen3": [("base_link", "cylinder", 0.055), ("shoulder_link", "capsule", 0.055),
             ("half_arm_1_link", "capsule", 0.055), ("half_arm_2_link", "capsule", 0.055),
             ("forearm_link", "capsule", 0.05), ("spherical_wrist_1_link", "capsule", 0.045),
             ("spherical_wrist_2_link", "capsule", 0.045), ("bracelet_link", "capsule", 0.045)],
}


@pytest.mark.parametrize("name", BUILTIN_ROBOT_NAMES)
def test_builtin_collision_shapes(name):
    model = load_robot(name)
    got = sorted((s.link_index, s.link_name, s.kind, s.radius_m) for s in model.shapes)
    expected = sorted((model.link_names.index(link), link, kind, radius) for link, kind, radius in BUILTIN_SHAPES[name])
    assert got == expected


@pytest.mark.parametrize("name", BUILTIN_ROBOT_NAMES)
def test_builtin_capsules_run_from_joint_to_joint(name):
    """Each capsule covers its link from the link's joint origin to the next joint origin (or the tool)."""
    model = load_robot(name)
    next_origin = {j.parent_link_index: j.origin[:3, 3] for j in model.parsed.joints}
    for shape in model.shapes:
        if shape.kind != "capsule":
            continue
        a, b, _ = shape.bounding_capsule()
        ends = sorted([a, b], key=np.linalg.norm)
        np.testing.assert_allclose(ends[0], 0.0, atol=1e-9)
        np.testing.assert_allclose(ends[1], next_origin[shape.link_index], atol=1e-6)


def test_parsed_urdf_records_the_file_text_and_its_hash(tmp_path):
    text = _two_link(_sphere(0.1))
    parsed = load_urdf(_write(tmp_path, text))
    assert parsed.robot_name == "test_robot"
    assert parsed.urdf_text == text
    assert parsed.sha256 == hashlib.sha256(text.encode()).hexdigest()


def test_a_joint_without_an_axis_turns_about_x(tmp_path):
    text = _robot(_link("base_link"), _joint("j1", "base_link", "arm", axis=""), _link("arm"))
    (joint,) = load_urdf(_write(tmp_path, text)).joints
    np.testing.assert_array_equal(joint.axis, [1.0, 0.0, 0.0])


def test_axes_are_normalised(tmp_path):
    text = _robot(_link("base_link"), _joint("j1", "base_link", "arm", axis="0 3 4"), _link("arm"))
    (joint,) = load_urdf(_write(tmp_path, text)).joints
    np.testing.assert_allclose(joint.axis, [0.0, 0.6, 0.8])


# ----- prismatic joints -------------------------------------------------------------------------------------

SLIDER = _robot(
    _link("base_link", _box("0.2 0.2 0.1", xyz="0 0 0.05")),
    # the rail runs along the base y axis: the joint frame is yawed by +90 degrees, the axis is its local x
    _joint("rail", "base_link", "carriage", kind="prismatic", axis="1 0 0",
           origin=f'<origin xyz="0 0 0.1" rpy="0 0 {math.pi / 2}"/>',
           limit='<limit lower="-0.2" upper="0.6" velocity="0.25" effort="10"/>'),
    _link("carriage", _box("0.1 0.1 0.05")),
    _joint("wrist", "carriage", "arm", kind="revolute", axis="0 0 1", origin='<origin xyz="0.1 0 0" rpy="0 0 0"/>'),
    _link("arm", _cylinder(0.02, 0.3, xyz="0.15 0 0", rpy=f"0 {math.pi / 2} 0")),
    _joint("tip", "arm", "tool", kind="fixed", limit="", axis="", origin='<origin xyz="0.3 0 0" rpy="0 0 0"/>'),
    _link("tool"),
)


def _slider_model(tmp_path: Path):
    urdf = _write(tmp_path, SLIDER, "slider.urdf")
    settings = json.loads((ROBOT_DATA_DIR / "planar2" / "robot.json").read_text())
    settings["self_collision_skip_pairs"] = []
    return build_robot_model("slider", urdf, _write(tmp_path, json.dumps(settings), "slider.json"))


def test_prismatic_joint_limits_and_velocity(tmp_path):
    model = _slider_model(tmp_path)
    assert model.joint_names == ("rail", "wrist") and model.joint_types == ("prismatic", "revolute")
    np.testing.assert_array_equal(model.joint_limits_rad, [[-0.2, 0.6], [-1.5, 1.5]])
    np.testing.assert_array_equal(model.velocity_limits_rad_s, [0.25, 1.0])
    assert not model.continuous_joints.any()


def test_prismatic_forward_kinematics_by_hand(tmp_path):
    model = _slider_model(tmp_path)
    rng = np.random.default_rng(4)
    q = model.sample_configurations(rng, 25)
    poses = model.forward_kinematics(q)
    slide, turn = q[:, 0], q[:, 1]
    # carriage: 0.1 m up, moved `slide` along the base y axis, yawed by 90 degrees
    np.testing.assert_allclose(poses[:, 1, :3, 3], np.column_stack([0 * slide, slide, 0.1 + 0 * slide]),
                               atol=1e-12)
    # arm: 0.1 m further along the carriage's x (= base y); tool: 0.3 m along the arm's x, turned by `turn`
    heading = math.pi / 2 + turn
    np.testing.assert_allclose(poses[:, 2, :3, 3], np.column_stack([0 * slide, slide + 0.1, 0.1 + 0 * slide]),
                               atol=1e-12)
    expected_tool = np.column_stack([0.3 * np.cos(heading), slide + 0.1 + 0.3 * np.sin(heading), 0.1 + 0 * slide])
    np.testing.assert_allclose(poses[:, 3, :3, 3], expected_tool, atol=1e-12)
    np.testing.assert_allclose(poses[:, 3, :3, 0], np.column_stack([np.cos(heading), np.sin(heading), 0 * turn]),
                               atol=1e-12)
    # sliding never rotates anything
    np.testing.assert_allclose(poses[:, 1, :3, :3], np.broadcast_to(poses[0, 1, :3, :3], (25, 3, 3)), atol=1e-15)


def test_prismatic_forward_kinematics_equals_yourdfpy(tmp_path):
    model = _slider_model(tmp_path)
    reference = yourdfpy.URDF.load(str(model.urdf_path), build_scene_graph=True, load_meshes=False)
    q = model.sample_configurations(np.random.default_rng(5), 20)
    poses = model.forward_kinematics(q)
    for b in range(len(q)):
        reference.update_cfg(dict(zip(model.joint_names, q[b], strict=True)))
        for k, link in enumerate(model.link_names):
            np.testing.assert_allclose(poses[b, k], reference.get_transform(frame_to=link, frame_from="base_link"),
                                       atol=1e-12)


# ----- registry ---------------------------------------------------------------------------------------------


def test_unknown_robot_lists_the_builtin_robots():
    with pytest.raises(UnknownRobotError) as info:
        load_robot("nope")
    message = str(info.value)
    assert "'nope'" in message
    assert all(name in message for name in ("planar2", "arm3", "gen3"))
    assert info.value.name == "nope" and info.value.valid_names == ("planar2", "arm3", "gen3")
    assert not message.startswith('"')  # not quoted the way KeyError quotes its message


def test_unknown_robot_is_a_key_error_and_a_domain_error():
    with pytest.raises(KeyError):
        load_robot("nope")
    with pytest.raises(C2GError):
        load_robot("Gen3")


def test_available_robot_names():
    assert available_robot_names() == BUILTIN_ROBOT_NAMES == ("planar2", "arm3", "gen3")
    for name in available_robot_names():
        assert load_robot(name).name == name


# ----- settings files ---------------------------------------------------------------------------------------


def _edited_settings(tmp_path: Path, robot: str, edit) -> Path:
    settings = json.loads((ROBOT_DATA_DIR / robot / "robot.json").read_text())
    edit(settings)
    return _write(tmp_path, json.dumps(settings), f"{robot}.json")


def _build(robot: str, settings_path: Path):
    return build_robot_model(robot, ROBOT_DATA_DIR / robot / "robot.urdf", settings_path)


def test_an_unedited_copy_of_the_settings_builds_the_same_model(tmp_path):
    model = _build("arm3", _edited_settings(tmp_path, "arm3", lambda s: None))
    builtin = load_robot("arm3")
    assert model.self_collision_pairs == builtin.self_collision_pairs
    assert model.table_link_indices == builtin.table_link_indices
    np.testing.assert_array_equal(model.joint_limits_rad, builtin.joint_limits_rad)


def test_an_unknown_table_skip_link_is_named(tmp_path):
    path = _edited_settings(tmp_path, "gen3", lambda s: s.update(table_skip_links=["base_link", "gripper_link"]))
    with pytest.raises(URDFError, match="unknown link 'gripper_link'") as info:
        _build("gen3", path)
    assert "end_effector_link" in str(info.value)  # lists the valid link names


def test_an_unknown_self_collision_skip_link_is_named(tmp_path):
    def edit(settings):
        settings["self_collision_skip_pairs"] = [{"links": ["link_1", "elbow"], "reason": "typo"}]
    with pytest.raises(URDFError, match="unknown link 'elbow'"):
        _build("planar2", _edited_settings(tmp_path, "planar2", edit))


@pytest.mark.parametrize("field", ["home_configuration_rad", "acceleration_limits_rad_s2"])
@pytest.mark.parametrize("values", [[1.0] * 6, [1.0] * 8], ids=["short", "long"])
def test_a_per_joint_list_of_the_wrong_length_is_named(tmp_path, field, values):
    path = _edited_settings(tmp_path, "gen3", lambda s: s.update({field: values}))
    with pytest.raises(URDFError, match=f"{field} must have 7 values"):
        _build("gen3", path)


def test_skip_pairs_and_table_links_follow_the_settings(tmp_path):
    def edit(settings):
        settings["table_skip_links"] = ["base_link", "turntable_link"]
        settings["self_collision_skip_pairs"].append({"links": ["forearm_link", "base_link"], "reason": "test"})
    model = _build("arm3", _edited_settings(tmp_path, "arm3", edit))
    assert model.table_link_indices == (2, 3)
    assert model.self_collision_pairs == ((1, 3),)


def test_no_table_means_no_table_links(tmp_path):
    model = _build("arm3", _edited_settings(tmp_path, "arm3", lambda s: s.update(table=None)))
    assert model.table is None and model.table_link_indices == ()


def test_a_custom_continuous_range_sets_the_continuous_limits(tmp_path):
    path = _edited_settings(tmp_path, "planar2", lambda s: s.update(continuous_joint_range_rad=[0.0, 2 * math.pi]))
    np.testing.assert_allclose(_build("planar2", path).joint_limits_rad, [[0.0, 2 * math.pi]] * 2)


@pytest.mark.parametrize(("edit", "match"), [
    (lambda s: s.update(workspace_dim=4), "workspace_dim must be 2 or 3"),
    (lambda s: s.update(continuous_joint_range_rad=[1.0, -1.0]), "lower < upper"),
    (lambda s: s.pop("workspace_dim"), "workspace_dim"),
    (lambda s: s.update(home_configuration_rad="zeros"), "invalid"),
    (lambda s: s.update(self_collision_skip_pairs=[{"links": ["link_1"], "reason": "half a pair"}]), "invalid"),
    (lambda s: s.update(table={"center_m": [0, 0, 0]}), "size_m"),
], ids=["workspace-dim", "reversed-range", "missing-key", "not-a-list", "half-pair", "table-without-size"])
def test_invalid_settings_raise_urdf_error(tmp_path, edit, match):
    with pytest.raises(URDFError, match=match):
        _build("planar2", _edited_settings(tmp_path, "planar2", edit))


@pytest.mark.parametrize("text", ["{", "", "not json"], ids=["truncated", "empty", "text"])
def test_settings_that_are_not_json_raise_urdf_error(tmp_path, text):
    with pytest.raises(URDFError, match="invalid"):
        _build("planar2", _write(tmp_path, text, "bad.json"))


def test_a_missing_settings_file_raises_urdf_error(tmp_path):
    with pytest.raises(URDFError, match="invalid"):
        _build("planar2", tmp_path / "absent.json")


PLANAR2_SETTINGS = json.loads((ROBOT_DATA_DIR / "planar2" / "robot.json").read_text())


@pytest.mark.parametrize("text", [
    json.dumps({**PLANAR2_SETTINGS, "continuous_joint_range_rad": [-3, 0, 3]}),
    json.dumps({**PLANAR2_SETTINGS, "continuous_joint_range_rad": [3.0]}),
    "[1, 2]",
], ids=["range-of-three", "range-of-one", "top-level-list"])
def test_malformed_settings_shapes_raise_urdf_error(tmp_path, text):
    with pytest.raises(URDFError):
        _build("planar2", _write(tmp_path, text, "bad.json"))


@pytest.mark.parametrize("home", [[4.0, 0.0], [0.0, -3.5]], ids=["beyond-upper", "beyond-lower"])
def test_a_home_configuration_outside_the_joint_limits_is_rejected(tmp_path, home):
    with pytest.raises(URDFError, match="home_configuration_rad"):
        _build("planar2", _edited_settings(tmp_path, "planar2", lambda s: s.update(home_configuration_rad=home)))


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('lower="-2.0" upper="2.0"', 'lower="-inf" upper="inf"'), "finite"),
    (lambda t: t.replace('<origin xyz="0 0 0.4" rpy="0 0 0"/>\n    <axis',
                         '<origin xyz="0 nan 0.4" rpy="0 0 0"/>\n    <axis'), "non-finite <origin>"),
    (lambda t: t.replace('<sphere radius="0.06"/>', '<sphere radius="-0.06"/>'), "not > 0"),
    (lambda t: t.replace('<child link="forearm_link"/>', '<child link="fore_arm_typo"/>'), "not defined"),
], ids=["infinite-limits", "nan-origin", "negative-radius", "undefined-child-link"])
def test_non_finite_or_dangling_urdf_values_are_rejected(tmp_path, edit, message):
    text = edit((ROBOT_DATA_DIR / "arm3" / "robot.urdf").read_text())
    with pytest.raises(URDFError, match=message):
        load_urdf(_write(tmp_path, text))


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.update(table={"center_m": [0.0, 0.0], "size_m": [1.0, 1.0, 0.1]}), "table"),
    (lambda s: s.update(acceleration_limits_rad_s2=[4.0, 0.0, 4.0]), "acceleration_limits_rad_s2"),
], ids=["table-centre-2d", "zero-acceleration"])
def test_inconsistent_settings_values_are_rejected(tmp_path, edit, message):
    with pytest.raises(URDFError, match=message):
        _build("arm3", _edited_settings(tmp_path, "arm3", edit))
