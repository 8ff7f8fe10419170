"""C2GClient against a real server: workspaces, plans, costs, streaming, and errors carrying the server's detail."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from c2g_client import C2GAPIError, C2GClient, PlanResult, RandomScene, Waypoint, WorkspaceInfo

from tests.service.app.conftest import BLOCKED, BLOCKED_GOAL, BLOCKED_START, OPEN, OPEN_GOAL, OPEN_START

KEY = "client-key"


@pytest.fixture
def client(client_server):
    with C2GClient(client_server.base_url, api_key=KEY) as c2g:
        yield c2g


def test_workspace_plan_and_cost(client: C2GClient) -> None:
    assert client.robots() == ["planar2", "arm3", "gen3"]
    assert client.robot("gen3").dof == 7
    workspace = client.create_workspace("planar2", spheres=OPEN["spheres"])
    assert isinstance(workspace, WorkspaceInfo) and workspace.has_model and workspace.n_primitives == 1
    assert client.get_workspace(workspace.id) == workspace.__class__(**{**workspace.__dict__, "cached": True,
                                                                        "encode_ms": workspace.encode_ms})
    result = client.plan("planar2", workspace, OPEN_START, OPEN_GOAL, timeout_ms=2000, time_parameterize=True)
    assert isinstance(result, PlanResult) and result.success and result.workspace_id == workspace.id
    np.testing.assert_allclose(result.waypoints[-1], OPEN_GOAL)
    assert result.times is not None and result.times.duration_s > 0
    assert result.failed_stage is None and result.timing_ms.total >= result.timing_ms.descent > 0
    costs = client.cost("planar2", workspace.id, [OPEN_START], [OPEN_GOAL, [1.0, 1.0]])
    assert len(costs) == 2 and costs[0] == pytest.approx(result.predicted_cost)
    inline = client.plan("planar2", OPEN, OPEN_START, OPEN_GOAL)
    assert inline.workspace_id == workspace.id
    client.delete_workspace(workspace.id)
    with pytest.raises(C2GAPIError) as missing:
        client.get_workspace(workspace.id)
    assert missing.value.status_code == 404 and "unknown workspace" in missing.value.detail


def test_a_cylinder_workspace_and_a_plan_around_it(client: C2GClient) -> None:
    cylinder = {"center": [0.45, 0.0, 0.3], "radius": 0.06, "height": 0.6}
    workspace = client.create_workspace("arm3", cylinders=[cylinder])
    assert workspace.n_primitives == 1 and workspace.n_points == 2048
    assert client.check("arm3", workspace, [[-1.0, 1.0, 0.8], [0.0, 1.0, 0.8]]) == [False, True]
    result = client.plan("arm3", {"cylinders": [cylinder]}, [-1.0, 1.0, 0.8], [1.0, 1.0, 0.8], timeout_ms=4000)
    assert result.success and result.workspace_id == workspace.id


def test_random_scene_check_geometry_kinematics_and_points(client: C2GClient) -> None:
    scene = client.random_scene("gen3", seed=2)
    assert isinstance(scene, RandomScene) and scene.workspace.has_model and scene.seed == 2
    assert client.check("gen3", scene.workspace, [scene.start, scene.goal]) == [False, False]
    assert client.plan("gen3", scene.workspace, scene.start, scene.goal).status in ("success", "no_path")
    geometry = client.geometry("gen3")
    poses = np.asarray(client.forward_kinematics("gen3", [scene.start]))
    assert poses.shape == (1, len(geometry["link_names"]), 4, 4)
    np.testing.assert_allclose(poses[0, :, 3], [[0.0, 0.0, 0.0, 1.0]] * len(geometry["link_names"]))
    points = client.workspace_points(scene.workspace, max_points=50)
    assert len(points) == 50 and all(len(p) == 3 for p in points)
    with pytest.raises(C2GAPIError) as bad_seed:
        client.random_scene("gen3", seed=-3)
    assert bad_seed.value.status_code == 422 and "seed" in bad_seed.value.detail


def test_errors_carry_the_servers_detail(client: C2GClient, client_server) -> None:
    with pytest.raises(C2GAPIError) as wrong_dof:
        client.plan("planar2", OPEN, [0.0, 0.0, 0.0], OPEN_GOAL)
    assert wrong_dof.value.status_code == 422
    assert "start must be a list of 2 joint values for robot 'planar2'" in wrong_dof.value.detail
    with pytest.raises(C2GAPIError, match="404: unknown robot 'ur5'; expected one of: planar2, arm3, gen3"):
        client.robot("ur5")
    with C2GClient(client_server.base_url) as keyless, pytest.raises(C2GAPIError) as unauthorised:
        keyless.robots()
    assert unauthorised.value.status_code == 401


def test_stream_yields_validated_waypoints_then_the_result(client: C2GClient) -> None:
    async def collect():
        return [event async for event in client.stream("planar2", OPEN, OPEN_START, OPEN_GOAL, timeout_ms=2000)]

    events = asyncio.run(collect())
    *waypoints, result = events
    assert all(isinstance(w, Waypoint) for w in waypoints) and isinstance(result, PlanResult)
    assert [w.seq for w in waypoints] == list(range(len(waypoints)))
    assert result.success and result.waypoints == [w.q for w in waypoints]
    again = client.plan("planar2", OPEN, OPEN_START, OPEN_GOAL, timeout_ms=2000)
    assert again.success and again.waypoints[0] == result.waypoints[0] and again.waypoints[-1] == result.waypoints[-1]
    if result.planner == again.planner == "c2g":  # the descent is deterministic; a repair on a busy machine is not
        assert again.waypoints == result.waypoints


def test_stream_errors_raise_and_leaving_early_cancels(client: C2GClient) -> None:
    async def bad():
        async for _ in client.stream("planar2", OPEN, [0.0], OPEN_GOAL):
            pass

    with pytest.raises(C2GAPIError, match="422: start must be a list of 2 joint values"):
        asyncio.run(bad())

    async def leave_early():
        stream = client.stream("planar2", BLOCKED, BLOCKED_START, BLOCKED_GOAL, timeout_ms=3000)
        try:
            return await asyncio.wait_for(anext(stream), 0.5)
        except TimeoutError:
            return None
        finally:
            await stream.aclose()

    assert asyncio.run(leave_early()) is None  # no path: nothing streamed before we left
    assert client.ready()["status"] == "ready"
