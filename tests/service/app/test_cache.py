"""WorkspaceCache: LRU order, build once under concurrency, content-hash ids, errors that list no other ids."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from service.app.cache import UnknownWorkspaceError, WorkspaceCache, workspace_id
from service.planner import PlanningScene
from service.robots import load_robot
from service.workspace import Circle, Workspace


@pytest.fixture(scope="module")
def scene() -> PlanningScene:
    return PlanningScene.build(load_robot("planar2"), Workspace.from_primitives([Circle((0.5, 0.5), 0.1)]))


def test_ids_depend_on_robot_and_content() -> None:
    a = Workspace.from_points([[0.1, 0.2], [0.3, 0.4]], dim=2)
    b = Workspace.from_points([[0.3, 0.4], [0.1, 0.2]], dim=2)
    c = Workspace.from_points([[0.3, 0.4], [0.1, 0.2001]], dim=2)
    assert workspace_id("planar2", a.fingerprint) == workspace_id("planar2", b.fingerprint)
    assert workspace_id("planar2", a.fingerprint) != workspace_id("planar2", c.fingerprint)
    assert workspace_id("planar2", a.fingerprint) != workspace_id("arm3", a.fingerprint)
    assert len(workspace_id("planar2", a.fingerprint)) == 24


def test_least_recently_used_is_evicted(scene: PlanningScene) -> None:
    hits, misses = [], []
    cache = WorkspaceCache(2, lambda: hits.append(1), lambda: misses.append(1))
    for key in ("a", "b"):
        assert cache.get_or_build(key, "planar2", lambda: scene)[1] is False
    cache.get("a")  # now b is the least recently used
    cache.get_or_build("c", "planar2", lambda: scene)
    assert set(cache.ids()) == {"a", "c"}
    with pytest.raises(UnknownWorkspaceError, match=r"unknown workspace 'b'; expected an id returned by POST "
                                                    r"/workspaces that is still cached \(2 cached now") as info:
        cache.get("b")
    assert "'a'" not in str(info.value) and "'c'" not in str(info.value)  # other clients' ids stay private
    assert (len(hits), len(misses)) == (1, 4)


def test_concurrent_requests_build_once(scene: PlanningScene) -> None:
    cache = WorkspaceCache(4)
    builds = []

    def build() -> PlanningScene:
        builds.append(1)
        time.sleep(0.1)
        return scene

    results = []
    threads = [threading.Thread(target=lambda: results.append(cache.get_or_build("k", "planar2", build)))
               for _ in range(5)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(builds) == 1
    assert sorted(cached for _, cached in results) == [False, True, True, True, True]
    assert len({id(entry) for entry, _ in results}) == 1


def test_a_failed_build_caches_nothing(scene: PlanningScene) -> None:
    cache = WorkspaceCache(4)

    def broken() -> PlanningScene:
        raise ValueError("no")

    with pytest.raises(ValueError, match="no"):
        cache.get_or_build("k", "planar2", broken)
    assert cache.ids() == ()
    assert cache.get_or_build("k", "planar2", lambda: scene)[1] is False


def test_delete(scene: PlanningScene) -> None:
    cache = WorkspaceCache(4)
    cache.get_or_build("k", "planar2", lambda: scene)
    cache.delete("k")
    assert len(cache) == 0
    with pytest.raises(UnknownWorkspaceError, match=r"\(0 cached now.*create it again"):
        cache.delete("k")


def test_the_point_budget_evicts_but_keeps_the_newest(scene: PlanningScene) -> None:
    points = scene.workspace.n_points
    cache = WorkspaceCache(10, max_points=2 * points)
    for key in ("a", "b", "c"):
        cache.get_or_build(key, "planar2", lambda: scene)
    assert cache.ids() == ("b", "c") and cache.total_points == 2 * points
    tiny = WorkspaceCache(10, max_points=1)
    tiny.get_or_build("big", "planar2", lambda: scene)
    assert tiny.ids() == ("big",)  # larger than the budget alone, but the newest stays


def test_concurrent_plans_borrow_separate_fcl_checkers(scene: PlanningScene) -> None:
    cache = WorkspaceCache(4, copies_per_workspace=2)
    entry, _ = cache.get_or_build("k", "planar2", lambda: scene)
    with entry.borrow() as first, entry.borrow() as second:
        assert first is scene and second is not scene
        assert second.exact is not scene.exact and second.fast is scene.fast and second.workspace is scene.workspace
        waited = []

        def third() -> None:
            with entry.borrow() as again:
                waited.append(again)

        thread = threading.Thread(target=third)
        thread.start()
        time.sleep(0.1)
        assert waited == []  # both copies are out: the third plan waits
    thread.join(timeout=5)
    assert len(waited) == 1 and waited[0] in (first, second)
    with entry.borrow() as reused:
        assert reused in (first, second)  # no third copy was made


def test_large_clouds_plan_one_at_a_time(scene: PlanningScene) -> None:
    from service.app.cache import REPLICA_MAX_POINTS, CachedWorkspace

    big = Workspace.from_points(np.random.default_rng(0).uniform(0.6, 0.9, (REPLICA_MAX_POINTS + 1, 2)), dim=2)
    entry = CachedWorkspace("big", "planar2", PlanningScene.build(load_robot("planar2"), big), max_copies=4)
    done = threading.Event()

    def second_plan() -> None:
        with entry.borrow():
            done.set()

    with entry.borrow():
        thread = threading.Thread(target=second_plan)
        thread.start()
        assert not done.wait(0.2)  # waits for the one copy
    thread.join(timeout=5)
    assert done.is_set()
