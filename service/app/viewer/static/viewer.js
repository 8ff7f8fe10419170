// The viewer page: pick a robot and a scene, plan through the service (POST /plan or the /plan/stream
// WebSocket), and watch the path: the robot animated along it, the tip's trace coloured by planner stage, and for
// planar arms the learned cost-to-go map with the path on it. Kinematics come from the service (POST
// /robots/{name}/fk), so the drawing is the planner's own model of the arm.
import { api, ApiError, apiKey, setApiKey, streamPlan } from "./api.js";
import { CostMapView } from "./costmap.js";
import { PRIMITIVE_LISTS, tipOf, tipPosition } from "./geometry.js";
import { PathSamples, PLANNER_COLORS, PLANNER_LABELS, SAMPLE_STEP_RAD, wrapConfiguration } from "./path.js";
import { SceneView2D } from "./view2d.js";

const PLAYBACK_RAD_S = 1.2; // joint-space speed of the animation
const FK_BATCH = 2000;
const $ = (id) => document.getElementById(id);

const state = {
  robot: null, // GET /robots/{name}
  geometry: null,
  continuous: [],
  view: null, // SceneView3D or SceneView2D
  costMap: null,
  workspaceId: null,
  obstacles: null, // {boxes, spheres, cylinders} drawn as primitives, else null
  path: new PathSamples(),
  poses: [], // link poses per sample, filled as FK answers arrive
  frame: 0,
  playing: false,
  active: null, // {cancel()} of the running plan
  fkQueue: Promise.resolve(),
};

function setStatus(status, detail = "") {
  $("status").textContent = status;
  $("status").dataset.status = status;
  document.body.dataset.status = status;
  $("error").textContent = detail;
}

function showError(error) {
  const detail = error instanceof ApiError ? error.detail : String(error && error.message ? error.message : error);
  setStatus("error", detail);
}

function parseJSONField(id, what) {
  const text = $(id).value.trim();
  if (!text) throw new Error(`${what} is empty; expected JSON`);
  try {
    return JSON.parse(text);
  } catch (error) {
    throw new Error(`${what} is not valid JSON (${error.message})`);
  }
}

async function linkPoses(configurations) {
  const poses = [];
  for (let i = 0; i < configurations.length; i += FK_BATCH) {
    const batch = configurations.slice(i, i + FK_BATCH).map((q) => wrapConfiguration(q, state.continuous));
    poses.push(...(await api.forwardKinematics(state.robot.name, batch)).poses);
  }
  return poses;
}

async function createView(dim) {
  $("scene-3d").hidden = dim !== 3;
  $("scene-2d").hidden = dim === 3;
  if (dim === 3) {
    if (!state.view3d) {
      try {
        const { SceneView3D } = await import("./view3d.js");
        state.view3d = new SceneView3D($("scene-3d"));
      } catch (error) {
        throw new Error(`the 3-D view needs WebGL, which this browser did not provide (${error.message})`);
      }
    }
    return state.view3d;
  }
  if (!state.view2d) state.view2d = new SceneView2D($("scene-2d"));
  return state.view2d;
}

function neutralConfiguration(robot) {
  return robot.joint_limits_rad.map(([lo, hi]) => Math.min(hi, Math.max(lo, 0)));
}

async function selectRobot(name) {
  stopPlayback();
  state.robot = await api.robot(name);
  state.geometry = await api.geometry(name);
  state.continuous = state.robot.joint_types.map((t) => t === "continuous");
  state.tip = tipOf(state.geometry);
  state.view = await createView(state.robot.workspace_dim);
  const [home] = await linkPoses([neutralConfiguration(state.robot)]);
  state.view.setRobot(state.geometry, home);
  state.view.setObstacles(null, null);
  state.view.setPose(home);
  state.view.setGhosts(null, null);
  state.view.setTrace([]);
  const costMapShown = state.robot.dof === 2 && state.robot.model_version !== null;
  $("cost-view").hidden = !costMapShown;
  state.costMap = costMapShown ? state.costMap || new CostMapView($("cost-canvas")) : null;
  if (state.costMap) state.costMap.clear();
  state.workspaceId = null;
  state.obstacles = null;
  state.costMapKey = null;
  clearPath();
  $("start").value = JSON.stringify(neutralConfiguration(state.robot));
  $("goal").value = "";
  $("workspace-json").value = "";
  $("scene-info").textContent = `${state.robot.description} · ${state.robot.dof} joints · model `
    + `${state.robot.model_version || "none (RRT-Connect only)"}`;
  showResult(null);
  setStatus("idle");
}

// Draw the workspace: primitives as given, else the points the service holds for it.
async function drawWorkspace(workspaceId, obstacles) {
  state.workspaceId = workspaceId;
  state.obstacles = obstacles && PRIMITIVE_LISTS.some((key) => obstacles[key]) ? obstacles : null;
  const points = state.obstacles ? null : (await api.workspacePoints(workspaceId)).points;
  state.view.setObstacles(state.obstacles, points);
}

function clearPath() {
  stopPlayback();
  state.path = new PathSamples();
  state.poses = [];
  state.fkQueue = Promise.resolve();
  state.view.setTrace([]);
  if (state.costMap) state.costMap.setPath([]);
  updateLegend();
  updatePlayer();
}

function goalsOf(goal) {
  return Array.isArray(goal[0]) ? goal : [goal];
}

// Start and goal (goal_index of a goal set) as translucent poses; the robot at the start.
async function showEnds(start, goal) {
  const [startPoses, goalPoses] = await linkPoses([start, goal]);
  state.view.setGhosts(startPoses, goalPoses);
  state.view.setPose(startPoses);
  if (state.costMap) state.costMap.setMarkers({ start, goal, current: null });
}

// f(q, goal) over the grid, recomputed only when the workspace or the goal changed.
async function refreshCostMap(start, goal) {
  const key = `${state.workspaceId} ${JSON.stringify(goal)}`;
  if (state.costMapKey !== key) {
    $("cost-info").textContent = "computing f(q, goal) on the grid…";
    const ms = await state.costMap.compute(state.robot.name, state.workspaceId, goal,
      state.robot.joint_limits_rad, state.continuous);
    state.costMapKey = key;
    $("cost-info").textContent = `${state.costMap.map.costs.length} cells from POST /cost and POST /check in `
      + `${ms.toFixed(0)} ms; goal ✕, start ●.`;
  }
  state.costMap.setMarkers({ start, goal });
  state.costMap.setPath(costMapSamples());
}

async function randomScene() {
  const seed = Number.parseInt($("seed").value, 10) || 0;
  setStatus("loading scene");
  const scene = await api.randomScene(state.robot.name, seed);
  $("workspace-json").value = JSON.stringify(scene.obstacles, null, 1);
  $("start").value = JSON.stringify(scene.start.map((v) => Number(v.toFixed(4))));
  $("goal").value = JSON.stringify(scene.goal.map((v) => Number(v.toFixed(4))));
  $("scene-info").textContent = `seed ${seed}: ${scene.workspace.n_primitives} obstacles, workspace `
    + `${scene.workspace.id} (encoded in ${scene.workspace.encode_ms.toFixed(1)} ms)`;
  $("seed").value = String(seed + 1);
  clearPath();
  showResult(null);
  await drawWorkspace(scene.workspace.id, scene.obstacles);
  const start = parseJSONField("start", "start");
  const goal = parseJSONField("goal", "goal");
  await showEnds(start, goal);
  if (state.costMap) await refreshCostMap(start, goal);
  setStatus("ready");
}

// Click on the cost map: the goal moves there (shift-click: the start), and the map follows the new goal.
async function moveEndOnCostMap(event) {
  const q = state.costMap.configurationAt(event.offsetX, event.offsetY);
  if (!q || !state.workspaceId) return;
  $(event.shiftKey ? "start" : "goal").value = JSON.stringify(q);
  clearPath();
  showResult(null);
  const start = parseJSONField("start", "start");
  const goal = goalsOf(parseJSONField("goal", "goal"))[0];
  await showEnds(start, goal);
  await refreshCostMap(start, goal);
  setStatus("ready");
}

function planRequest() {
  const goal = parseJSONField("goal", "goal");
  const body = {
    robot: state.robot.name,
    workspace: parseJSONField("workspace-json", "workspace"),
    start: parseJSONField("start", "start"),
    options: {
      smooth: $("opt-smooth").checked,
      use_model: $("opt-model").checked,
      timeout_ms: Number($("opt-timeout").value) || 1000,
    },
  };
  if (Array.isArray(goal[0])) body.goals = goal;
  else body.goal = goal;
  return body;
}

// ---- the path: samples, their link poses (FK, in order) and the trace -------------------------------------

function appendWaypoint(q) {
  const added = state.path.push(q);
  const offset = state.path.length - added.length;
  state.fkQueue = state.fkQueue.then(async () => {
    const poses = await linkPoses(added.map((s) => s.q));
    poses.forEach((p, i) => { state.poses[offset + i] = p; });
    redrawTrace();
    if (!state.playing) setFrame(state.poses.length - 1);
  });
  return state.fkQueue;
}

function traceRuns() {
  const runs = [];
  for (let i = 0; i < state.poses.length; i += 1) {
    const planner = state.path.plannerOf(i);
    const point = tipPosition(state.tip, state.poses[i]);
    const last = runs[runs.length - 1];
    if (!last || last.planner !== planner) {
      const run = { planner, color: PLANNER_COLORS[planner] || PLANNER_COLORS.pending, points: [] };
      if (last) run.points.push(last.points[last.points.length - 1]);
      runs.push(run);
    }
    runs[runs.length - 1].points.push(point);
  }
  return runs;
}

function costMapSamples() {
  return state.path.samples.map((s, i) => ({ q: s.q, planner: state.path.plannerOf(i) }));
}

function redrawTrace() {
  state.view.setTrace(traceRuns());
  if (state.costMap && state.costMap.map) state.costMap.setPath(costMapSamples());
  updateLegend();
  updatePlayer();
}

function updateLegend() {
  const used = new Set(state.path.samples.map((_, i) => state.path.plannerOf(i)));
  $("legend").innerHTML = "";
  for (const planner of Object.keys(PLANNER_COLORS)) {
    if (!used.has(planner)) continue;
    const item = document.createElement("li");
    item.innerHTML = `<span style="background:${PLANNER_COLORS[planner]}"></span>${PLANNER_LABELS[planner]}`;
    $("legend").append(item);
  }
}

// ---- playback --------------------------------------------------------------------------------------------

function setFrame(index) {
  if (!state.poses.length) return;
  state.frame = Math.max(0, Math.min(state.poses.length - 1, index));
  state.view.setPose(state.poses[state.frame]);
  if (state.costMap && state.costMap.map) state.costMap.setMarkers({ current: state.path.samples[state.frame].q });
  $("scrub").value = String(state.frame);
  $("frame").textContent = `sample ${state.frame + 1} / ${state.poses.length} · `
    + `${(state.frame * SAMPLE_STEP_RAD).toFixed(2)} rad along the path (≈)`;
}

function updatePlayer() {
  const n = state.poses.length;
  $("scrub").max = String(Math.max(0, n - 1));
  $("scrub").disabled = $("play").disabled = n < 2;
}

function stopPlayback() {
  state.playing = false;
  $("play").textContent = "Play";
}

function play() {
  if (state.playing) {
    stopPlayback();
    return;
  }
  if (state.frame >= state.poses.length - 1) setFrame(0);
  state.playing = true;
  $("play").textContent = "Pause";
  const began = performance.now();
  const from = state.frame;
  const step = (now) => {
    if (!state.playing) return;
    const index = from + Math.floor(((now - began) / 1000) * (PLAYBACK_RAD_S / SAMPLE_STEP_RAD));
    setFrame(index);
    if (index >= state.poses.length - 1) stopPlayback();
    else requestAnimationFrame(step);
  };
  requestAnimationFrame(step);
}

// ---- planning --------------------------------------------------------------------------------------------

function showResult(result) {
  const body = $("result").querySelector("tbody");
  body.innerHTML = "";
  $("message").textContent = result && result.message ? result.message : "";
  if (!result) return;
  const rows = [
    ["planner", result.planner],
    ["length", `${result.length.toFixed(3)} rad`],
    ["waypoints", String(result.segment_planners.length + (result.status === "success" ? 1 : 0))],
    ["predicted cost", result.predicted_cost === null ? "—" : `${result.predicted_cost.toFixed(3)} rad`],
    ...Object.entries(result.timing_ms).map(([stage, ms]) => [`${stage} time`, `${ms.toFixed(2)} ms`]),
  ];
  for (const [name, value] of rows) {
    const row = body.insertRow();
    row.insertCell().textContent = name;
    row.insertCell().textContent = value;
  }
}

async function finishPlan(result, body) {
  state.path.setPlanners(result.segment_planners);
  await state.fkQueue;
  if (result.workspace_id !== state.workspaceId) await drawWorkspace(result.workspace_id, body.workspace);
  const goal = goalsOf(body.goals || body.goal)[result.goal_index ?? 0];
  await showEnds(body.start, goal);
  if (state.costMap) await refreshCostMap(body.start, goal);
  redrawTrace();
  showResult(result);
  setStatus(result.status, result.status === "success" ? "" : result.message);
  if (state.poses.length > 1) {
    setFrame(0);
    play();
  }
}

function beginPlan() {
  clearPath();
  showResult(null);
  $("plan").disabled = true;
  $("stop").disabled = false;
  setStatus("planning");
}

function endPlan() {
  state.active = null;
  $("plan").disabled = false;
  $("stop").disabled = true;
}

async function planOverHttp(body) {
  const controller = new AbortController();
  state.active = { cancel: () => controller.abort() };
  try {
    const result = await api.plan(body, controller.signal);
    for (const q of result.waypoints) appendWaypoint(q);
    await finishPlan(result, body);
  } catch (error) {
    if (error.name === "AbortError") setStatus("cancelled", "the request was abandoned");
    else throw error;
  }
}

function planOverWebSocket(body) {
  return new Promise((resolve, reject) => {
    let streamed = 0;
    state.active = streamPlan(body, {
      onWaypoint: (q) => {
        streamed += 1;
        appendWaypoint(q);
        setStatus("streaming");
      },
      onResult: (result) => {
        const expected = result.status === "success" ? result.segment_planners.length + 1 : streamed;
        finishPlan(result, body).then(() => {
          if (streamed !== expected) $("message").textContent += ` (${streamed} of ${expected} waypoints streamed)`;
          resolve();
        }, reject);
      },
      onCancelled: (message) => {
        setStatus("cancelled", `cancelled after ${message.waypoints_sent} streamed waypoints`);
        resolve();
      },
      onError: reject,
    });
  });
}

async function plan() {
  let body;
  try {
    body = planRequest();
  } catch (error) {
    showError(error);
    return;
  }
  beginPlan();
  try {
    if ($("opt-stream").checked) await planOverWebSocket(body);
    else await planOverHttp(body);
  } catch (error) {
    showError(error);
  } finally {
    endPlan();
  }
}

// ---- wiring ----------------------------------------------------------------------------------------------

function guarded(action) {
  return async (...args) => {
    try {
      await action(...args);
    } catch (error) {
      showError(error);
    }
  };
}

async function main() {
  $("api-key").value = apiKey();
  $("api-key").addEventListener("change", guarded(async () => {
    setApiKey($("api-key").value.trim());
    await loadRobots();
  }));
  $("robot").addEventListener("change", guarded(() => selectRobot($("robot").value)));
  $("random-scene").addEventListener("click", guarded(randomScene));
  $("plan").addEventListener("click", plan);
  $("stop").addEventListener("click", () => state.active && state.active.cancel());
  $("play").addEventListener("click", play);
  $("cost-canvas").addEventListener("click", guarded(moveEndOnCostMap));
  $("scrub").addEventListener("input", () => {
    stopPlayback();
    setFrame(Number($("scrub").value));
  });
  await loadRobots();
}

async function loadRobots() {
  const params = new URLSearchParams(window.location.search);
  const { robots } = await api.robots();
  $("robot").innerHTML = robots.map((r) => `<option value="${r}">${r}</option>`).join("");
  const wanted = params.get("robot");
  $("robot").value = robots.includes(wanted) ? wanted : robots.includes("gen3") ? "gen3" : robots[0];
  if (params.get("seed")) $("seed").value = params.get("seed");
  await selectRobot($("robot").value);
  document.body.dataset.ready = "true";
}

guarded(main)();
