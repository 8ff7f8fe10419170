// HTTP and WebSocket calls to the c2g service that serves this page (same origin).
// Errors carry the service's `detail` (what was expected), never a bare status code.

const KEY_STORAGE = "c2g.apiKey";

export function apiKey() {
  return window.localStorage.getItem(KEY_STORAGE) || "";
}

export function setApiKey(key) {
  if (key) window.localStorage.setItem(KEY_STORAGE, key);
  else window.localStorage.removeItem(KEY_STORAGE);
}

export class ApiError extends Error {
  constructor(status, detail) {
    super(`${status}: ${detail}`);
    this.status = status;
    this.detail = detail;
  }
}

async function request(method, path, body, signal) {
  const headers = {};
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const key = apiKey();
  if (key) headers.Authorization = `Bearer ${key}`;
  let response;
  try {
    response = await fetch(path, {
      method, headers, signal, body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (error) {
    if (error.name === "AbortError") throw error;
    throw new ApiError(0, `the service did not answer (${error.message})`);
  }
  const text = await response.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!response.ok) {
    const detail = data && data.detail ? data.detail : text || response.statusText;
    throw new ApiError(response.status, detail);
  }
  return data;
}

export const api = {
  robots: () => request("GET", "/robots"),
  robot: (name) => request("GET", `/robots/${encodeURIComponent(name)}`),
  geometry: (name) => request("GET", `/robots/${encodeURIComponent(name)}/geometry`),
  forwardKinematics: (name, configurations) =>
    request("POST", `/robots/${encodeURIComponent(name)}/fk`, { configurations }),
  randomScene: (robot, seed) => request("POST", "/scenes/random", { robot, seed }),
  workspacePoints: (id, maxPoints = 4096) =>
    request("GET", `/workspaces/${encodeURIComponent(id)}/points?max_points=${maxPoints}`),
  plan: (body, signal) => request("POST", "/plan", body, signal),
  cost: (robot, workspace, starts, goals) => request("POST", "/cost", { robot, workspace, starts, goals }),
  check: (robot, workspace, configurations) => request("POST", "/check", { robot, workspace, configurations }),
};

// One plan over the /plan/stream WebSocket. Handlers: onWaypoint(q), onResult(result), onError(ApiError),
// onCancelled(message). Returns { cancel() }.
export function streamPlan(body, handlers) {
  const url = `${window.location.protocol === "https:" ? "wss" : "ws"}://${window.location.host}/plan/stream`;
  const key = apiKey();
  // browsers cannot set headers on a WebSocket: the key travels as the subprotocol c2g.bearer.<key>
  const socket = key ? new WebSocket(url, [`c2g.bearer.${key}`]) : new WebSocket(url);
  const requestId = `viewer-${Date.now()}`;
  let finished = false;
  const finish = () => {
    finished = true;
    socket.close();
  };
  socket.onopen = () => socket.send(JSON.stringify({ ...body, type: "plan", request_id: requestId }));
  socket.onmessage = (event) => {
    const message = JSON.parse(event.data);
    if (message.request_id !== requestId && message.type !== "error") return;
    if (message.type === "waypoint") handlers.onWaypoint(message.q);
    else if (message.type === "result") {
      finish();
      handlers.onResult(message);
    } else if (message.type === "cancelled") {
      finish();
      handlers.onCancelled(message);
    } else if (message.type === "error") {
      finish();
      handlers.onError(new ApiError(message.status_code, message.detail));
    }
  };
  socket.onclose = (event) => {
    if (finished) return;
    finished = true;
    const reason = event.code === 1008 ? "missing or wrong API key" : `connection closed (code ${event.code})`;
    handlers.onError(new ApiError(event.code === 1008 ? 401 : 0, reason));
  };
  return {
    cancel() {
      if (!finished && socket.readyState === WebSocket.OPEN) {
        socket.send(JSON.stringify({ type: "cancel", request_id: requestId }));
      }
    },
  };
}
