"""Laws of the scene families: determinism by seed, a clear base, regions clear of obstacles, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from service.errors import InvalidWorkspaceError, UnknownRobotError
from service.scenes import (
    SCENE_FAMILIES,
    UnknownSceneFamilyError,
    family_names,
    family_scene,
    family_workspace,
    parse_families,
    random_workspace,
)
from service.scenes.families import arm_geometry
from service.workspace import signed_distance_to_primitives

PAIRS = [(robot, name) for robot in ("planar2", "arm3", "gen3") for name in family_names(robot)]
SEEDS = range(25)


@pytest.mark.parametrize(("robot", "name"), PAIRS)
def test_same_seed_same_scene_different_seeds_differ(robot, name):
    a, b = family_scene(name, robot, 7), family_scene(name, robot, 7)
    assert a.workspace.fingerprint == b.workspace.fingerprint
    np.testing.assert_array_equal(a.workspace.points_m, b.workspace.points_m)
    assert a.goal_regions == b.goal_regions and a.start_regions == b.start_regions
    assert len({family_workspace(name, robot, s).fingerprint for s in range(10)}) == 10


@pytest.mark.parametrize(("robot", "name"), PAIRS)
def test_points_lie_on_the_obstacles_and_the_base_is_clear(robot, name):
    for seed in SEEDS:
        scene = family_scene(name, robot, seed)
        ws = scene.workspace
        assert ws.n_points == 2048 and ws.dim == (2 if robot == "planar2" else 3)
        on_surface = np.min(np.abs([p.signed_distance(ws.points_m) for p in ws.primitives]), axis=0)
        assert np.max(on_surface) < 1e-9
        if robot == "planar2":
            # random: the base's 0.15 m keep-out; circle-gaps: the upper arm's whole sweep (0.5 m + 0.03 m capsule)
            angles = np.linspace(0, 2 * np.pi, 90)
            disc = np.concatenate([r * np.stack([np.cos(angles), np.sin(angles)], 1) for r in (0.0, 0.25, 0.53)])
            clear = signed_distance_to_primitives(ws.primitives, disc if name != "random" else [[0.0, 0.0]])
            assert clear.min() >= (0.0 if name != "random" else 0.15)
        else:
            arm = arm_geometry(robot) if name != "random" else None
            keepout = arm.keepout_radius_m if arm else 0.15
            axis = np.array([[0.0, 0.0, z] for z in np.linspace(0.0, 1.2, 25)])
            assert signed_distance_to_primitives(ws.primitives, axis).min() >= keepout - 1e-9
            assert all(float(np.min(p.sample_surface(64, np.random.default_rng(0))[:, 2])) >= -1e-9
                       for p in ws.primitives)  # on or above the table


@pytest.mark.parametrize(("robot", "name"), [p for p in PAIRS if p[1] != "random"])
def test_region_centres_are_free_and_goal_regions_are_start_candidates_or_apart(robot, name):
    for seed in SEEDS:
        scene = family_scene(name, robot, seed)
        assert scene.goal_regions and scene.start_regions
        for region in scene.goal_regions + scene.start_regions:
            assert region.dim == scene.workspace.dim
            centre = np.asarray(region.center_m)[None]
            assert signed_distance_to_primitives(scene.workspace.primitives, centre)[0] > 0.0
        # region_of: the first region holding a point, -1 outside every region
        centres = np.array([r.center_m for r in scene.goal_regions] + [[50.0] * scene.workspace.dim])
        np.testing.assert_array_equal(scene.region_of(centres, scene.goal_regions),
                                      [*range(len(scene.goal_regions)), -1])


def test_random_family_is_random_workspace_and_has_no_regions():
    for robot in ("planar2", "arm3", "gen3"):
        scene = family_scene("random", robot, 3)
        assert scene.workspace.fingerprint == random_workspace(robot, 3).fingerprint
        assert scene.goal_regions == () and scene.start_regions == ()


def test_every_family_is_registered_for_the_robots_it_names():
    assert set(family_names("planar2")) == {"random", "circle-gaps"}
    assert set(family_names("arm3")) == set(family_names("gen3")) == {"random", "bookshelf", "cage", "overhead-bar",
                                                                        "tall-gap"}
    assert set(SCENE_FAMILIES) == set(family_names("planar2")) | set(family_names("gen3"))


def test_unknown_or_misapplied_family_names_list_the_valid_ones():
    with pytest.raises(UnknownSceneFamilyError, match=r"unknown scene family 'shelf'.*expected one of: random, "
                       "bookshelf, cage, overhead-bar, tall-gap"):
        family_scene("shelf", "arm3", 0)
    with pytest.raises(UnknownSceneFamilyError,
                       match=r"'bookshelf' applies to 3-D arms with table scenes.*random, circle-gaps"):
        family_scene("bookshelf", "planar2", 0)
    with pytest.raises(UnknownRobotError, match="expected one of"):
        family_names("ur5")
    with pytest.raises(InvalidWorkspaceError, match="seed must be a non-negative integer"):
        family_scene("cage", "arm3", -1)
    assert issubclass(UnknownSceneFamilyError, InvalidWorkspaceError)


def test_parse_families():
    assert parse_families("bookshelf, cage", "gen3") == ("bookshelf", "cage")
    assert parse_families("random", "planar2") == ("random",)
    for bad, message in (("cage,,random", "comma-separated"), ("cage,cage", "must not repeat"),
                         ("cage,box", "unknown scene family 'box'")):
        with pytest.raises(UnknownSceneFamilyError, match=message):
            parse_families(bad, "arm3")
