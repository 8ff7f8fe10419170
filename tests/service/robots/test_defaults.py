"""Settings derived from a URDF alone: they reproduce the hand-written settings of the shipped arms where those
follow the same rules, and read back through robot.json unchanged."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from service.errors import URDFError
from service.robots import build_robot_model, load_robot
from service.robots.defaults import default_settings, reach_m, settings_json
from service.robots.settings import load_robot_settings

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_derived_settings_find_the_shipped_arms_floor_contacts_and_skips(name: str) -> None:
    robot = load_robot(name)
    derived = default_settings(robot.parsed)
    assert derived.workspace_dim == 3 and derived.table is not None and derived.table.top_z_m == pytest.approx(0.0)
    assert derived.table_skip_links == robot.settings.table_skip_links
    shipped_skips = {s.links for s in robot.settings.self_collision_skip_pairs}
    derived_skips = {s.links: s.reason for s in derived.self_collision_skip_pairs}
    assert shipped_skips <= set(derived_skips)  # the shipped pairs in contact are always in collision
    for links, reason in derived_skips.items():
        assert reason.startswith(("always in collision", "never in collision")), (links, reason)
    assert derived.acceleration_limits_rad_s2 == tuple(2 * v for v in robot.velocity_limits_rad_s)


def test_a_planar_arm_is_recognised_and_has_no_table() -> None:
    derived = default_settings(load_robot("planar2").parsed)
    assert derived.workspace_dim == 2 and derived.table is None
    assert derived.continuous_joint_range_rad == (-math.pi, math.pi)


def test_reach_covers_the_links() -> None:
    # arm4: 0.12 m column, links 0.35 + 0.3 + 0.15 m and a 0.025 m hand radius: at most 0.945 m from the base
    reach = reach_m(build_robot_model("arm4", ARM4).parsed)
    assert 0.85 < reach <= 0.12 + 0.35 + 0.3 + 0.15 + 0.025 + 1e-9


def test_derived_settings_round_trip_through_robot_json(tmp_path: Path) -> None:
    parsed = build_robot_model("arm4", ARM4).parsed
    derived = default_settings(parsed)
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(settings_json(derived)))
    assert load_robot_settings(path) == derived
    robot = build_robot_model("arm4", ARM4, path)
    assert robot.home_configuration_rad.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert robot.table_link_indices and 0 not in robot.table_link_indices  # the column rests on the floor


def test_robot_json_may_lower_the_urdfs_velocity_limits(tmp_path: Path) -> None:
    parsed = build_robot_model("arm4", ARM4).parsed
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({**settings_json(default_settings(parsed)), "velocity_limits_rad_s": [1, 1, 1, 0.5]}))
    assert build_robot_model("arm4", ARM4, path).velocity_limits_rad_s.tolist() == [1, 1, 1, 0.5]
    path.write_text(json.dumps({**settings_json(default_settings(parsed)), "velocity_limits_rad_s": [1, 1, 1]}))
    with pytest.raises(URDFError, match="velocity_limits_rad_s must have 4 values"):
        build_robot_model("arm4", ARM4, path)
    path.write_text(json.dumps({**settings_json(default_settings(parsed)), "velocity_limits_rad_s": [1, 1, 1, 0]}))
    with pytest.raises(URDFError, match="must be finite and > 0"):
        build_robot_model("arm4", ARM4, path)
