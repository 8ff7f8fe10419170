// Planned paths for drawing: waypoints (T, dof) rad -> dense samples along the straight joint-space edges the
// planner validated, each tagged with the stage that produced its edge.

export const SAMPLE_STEP_RAD = 0.04; // joint-space distance between drawn samples
export const PLANNER_COLORS = {
  c2g: "#1a9850", // learned descent
  roadmap: "#35978f", // roadmap repair
  rrtconnect: "#e66101", // classical repair
  shortcut: "#7b3294", // a shortcut spanning edges of several stages
  greedy: "#8c6d31", // the no-learning control (benchmarks)
  pending: "#3b6fd8", // streamed, stage not yet known
};
export const PLANNER_LABELS = {
  c2g: "c2g descent", roadmap: "roadmap repair", rrtconnect: "RRT-Connect repair", shortcut: "shortcut across stages", greedy: "greedy descent",
  pending: "streaming",
};

// Continuous joints: any value, periodic; wrap into [-π, π) where the service expects joint limits.
export function wrapConfiguration(q, continuous) {
  return q.map((v, i) => (continuous[i] ? ((((v + Math.PI) % (2 * Math.PI)) + 2 * Math.PI) % (2 * Math.PI)) - Math.PI : v));
}

function distance(a, b) {
  let sum = 0;
  for (let i = 0; i < a.length; i += 1) sum += (a[i] - b[i]) ** 2;
  return Math.sqrt(sum);
}

// Samples of edge a -> b, excluding a: [{q, edge}] with `edge` the edge index.
export function sampleEdge(a, b, edge) {
  const n = Math.max(1, Math.ceil(distance(a, b) / SAMPLE_STEP_RAD));
  const samples = [];
  for (let k = 1; k <= n; k += 1) {
    const t = k / n;
    samples.push({ q: a.map((v, i) => v + t * (b[i] - v)), edge });
  }
  return samples;
}

// A growing path: waypoints, per-edge planners (null until known), and samples.
export class PathSamples {
  constructor() {
    this.waypoints = [];
    this.planners = [];
    this.samples = [];
  }

  // Append one waypoint (dof,); returns the new samples.
  push(q) {
    let added;
    if (this.waypoints.length === 0) added = [{ q: q.slice(), edge: -1 }];
    else added = sampleEdge(this.waypoints[this.waypoints.length - 1], q, this.waypoints.length - 1);
    this.waypoints.push(q.slice());
    this.samples.push(...added);
    return added;
  }

  setPlanners(segmentPlanners) {
    this.planners = segmentPlanners.slice();
  }

  // The stage of the edge sample `i` lies on ("pending" while unknown).
  plannerOf(i) {
    const edge = Math.max(0, this.samples[i].edge);
    return this.planners[edge] || "pending";
  }

  get length() {
    return this.samples.length;
  }
}
