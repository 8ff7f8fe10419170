// The learned cost-to-go over a planar arm's C-space for one goal (the paper's cost-map figure, live):
// f(q, goal) from POST /cost on an n × n grid over the joint limits, FCL collisions from POST /check drawn dark,
// the planned path, start, goal and the animated configuration on top.
import { api } from "./api.js";
import { PLANNER_COLORS, wrapConfiguration } from "./path.js";

export const GRID_CELLS = 96;
const MARGIN = { left: 46, right: 12, top: 12, bottom: 64 };
const COLLISION = [43, 43, 48];
// viridis at 9 stops (matplotlib's colormap data, sampled), interpolated linearly
const VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141], [39, 173, 129],
  [92, 200, 99], [170, 220, 50], [253, 231, 37]];

export function viridis(t) {
  const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const f = x - i;
  return VIRIDIS[i].map((c, k) => Math.round(c + f * (VIRIDIS[i + 1][k] - c)));
}

export class CostMapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.map = null; // {costs, colliding, lo, hi, limits}
    this.path = [];
    this.markers = {};
  }

  // Grid configurations (n², 2), q1 varying fastest, rows from the upper limit of q2 down (image order).
  static grid(limits, n = GRID_CELLS) {
    const [[lo1, hi1], [lo2, hi2]] = limits;
    const configurations = [];
    for (let row = 0; row < n; row += 1) {
      const q2 = hi2 - ((row + 0.5) / n) * (hi2 - lo2);
      for (let col = 0; col < n; col += 1) {
        const q1 = lo1 + ((col + 0.5) / n) * (hi1 - lo1);
        configurations.push([Number(q1.toFixed(5)), Number(q2.toFixed(5))]);
      }
    }
    return configurations;
  }

  // Ask the service for f(q, goal) and collisions on the grid; resolves once drawn. Returns the timing (ms).
  async compute(robot, workspaceId, goal, limits, continuous) {
    const began = performance.now();
    const grid = CostMapView.grid(limits);
    const workspace = { id: workspaceId };
    const wrappedGoal = wrapConfiguration(goal, continuous);
    const [cost, check] = await Promise.all([
      api.cost(robot, workspace, grid, [wrappedGoal]),
      api.check(robot, workspace, grid),
    ]);
    const free = cost.costs.filter((_, i) => !check.in_collision[i]);
    const lo = free.length ? Math.min(...free) : 0;
    const hi = free.length ? Math.max(...free) : 1;
    this.map = { costs: cost.costs, colliding: check.in_collision, lo, hi, limits, continuous };
    this.markers.goal = wrappedGoal;
    this.draw();
    return performance.now() - began;
  }

  clear() {
    this.map = null;
    this.path = [];
    this.markers = {};
    this.draw();
  }

  // path: [{q, planner}] samples (continuous joints may run past ±π; they are wrapped here)
  setPath(samples) {
    this.path = samples;
    this.draw();
  }

  setMarkers(markers) {
    Object.assign(this.markers, markers);
    this.draw();
  }

  toPixels(q) {
    const [[lo1, hi1], [lo2, hi2]] = this.map.limits;
    const size = this.size();
    return [MARGIN.left + ((q[0] - lo1) / (hi1 - lo1)) * size, MARGIN.top + ((hi2 - q[1]) / (hi2 - lo2)) * size];
  }

  // The configuration (rad) under canvas pixel (x, y), in CSS pixels of the element; null outside the map.
  configurationAt(x, y) {
    if (!this.map) return null;
    const scale = this.canvas.width / this.canvas.getBoundingClientRect().width;
    const [[lo1, hi1], [lo2, hi2]] = this.map.limits;
    const size = this.size();
    const u = (x * scale - MARGIN.left) / size;
    const v = (y * scale - MARGIN.top) / size;
    if (u < 0 || u > 1 || v < 0 || v > 1) return null;
    return [lo1 + u * (hi1 - lo1), hi2 - v * (hi2 - lo2)].map((q) => Number(q.toFixed(4)));
  }

  size() {
    return Math.min(this.canvas.width - MARGIN.left - MARGIN.right, this.canvas.height - MARGIN.top - MARGIN.bottom);
  }

  draw() {
    const ctx = this.context;
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.map) return;
    const n = GRID_CELLS;
    const image = ctx.createImageData(n, n);
    const span = Math.max(1e-9, this.map.hi - this.map.lo);
    for (let i = 0; i < n * n; i += 1) {
      const rgb = this.map.colliding[i] ? COLLISION : viridis((this.map.costs[i] - this.map.lo) / span);
      image.data.set([...rgb, 255], 4 * i);
    }
    const cells = document.createElement("canvas");
    cells.width = cells.height = n;
    cells.getContext("2d").putImageData(image, 0, 0);
    const size = this.size();
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(cells, MARGIN.left, MARGIN.top, size, size);
    this.drawAxes(size);
    this.drawPath();
    this.drawMarker(this.markers.start, "#3b6fd8", "circle");
    this.drawMarker(this.markers.goal, "#ffffff", "cross");
    this.drawMarker(this.markers.current, "#ffffff", "dot");
    this.drawScale(size);
  }

  drawAxes(size) {
    const ctx = this.context;
    const [[lo1, hi1], [lo2, hi2]] = this.map.limits;
    ctx.fillStyle = "#374151";
    ctx.font = "12px sans-serif";
    ctx.textAlign = "center";
    const ticks = (lo, hi) => [lo, (lo + hi) / 2, hi];
    const label = (v) => (Math.abs(Math.abs(v) - Math.PI) < 1e-3 ? `${v < 0 ? "−" : ""}π` : v.toFixed(2));
    for (const v of ticks(lo1, hi1)) {
      const [x] = this.toPixels([v, lo2]);
      ctx.fillText(label(v), x, MARGIN.top + size + 14);
    }
    ctx.fillText("q1 (rad)", MARGIN.left + size / 2, MARGIN.top + size + 28);
    ctx.textAlign = "right";
    for (const v of ticks(lo2, hi2)) {
      const [, y] = this.toPixels([lo1, v]);
      ctx.fillText(label(v), MARGIN.left - 6, y + 4);
    }
    ctx.save();
    ctx.translate(12, MARGIN.top + size / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText("q2 (rad)", 0, 0);
    ctx.restore();
  }

  drawPath() {
    const ctx = this.context;
    const limits = this.map.limits;
    ctx.lineWidth = 3;
    ctx.lineCap = "round";
    let previous = null;
    for (const sample of this.path) {
      const q = wrapConfiguration(sample.q, this.map.continuous);
      if (previous) {
        const jump = Math.abs(q[0] - previous[0]) > (limits[0][1] - limits[0][0]) / 2
          || Math.abs(q[1] - previous[1]) > (limits[1][1] - limits[1][0]) / 2;
        if (!jump) { // a seam crossing leaves the map on one side and enters on the other: no line across
          const [ax, ay] = this.toPixels(previous);
          const [bx, by] = this.toPixels(q);
          ctx.strokeStyle = PLANNER_COLORS[sample.planner] || PLANNER_COLORS.pending;
          ctx.beginPath();
          ctx.moveTo(ax, ay);
          ctx.lineTo(bx, by);
          ctx.stroke();
        }
      }
      previous = q;
    }
  }

  drawMarker(q, color, kind) {
    if (!q) return;
    const ctx = this.context;
    const [x, y] = this.toPixels(wrapConfiguration(q, this.map.continuous));
    ctx.lineWidth = 2;
    ctx.strokeStyle = "#111827";
    ctx.fillStyle = color;
    ctx.beginPath();
    if (kind === "cross") {
      ctx.lineWidth = 4;
      ctx.strokeStyle = color;
      ctx.moveTo(x - 7, y - 7);
      ctx.lineTo(x + 7, y + 7);
      ctx.moveTo(x + 7, y - 7);
      ctx.lineTo(x - 7, y + 7);
      ctx.stroke();
      return;
    }
    ctx.arc(x, y, kind === "dot" ? 4 : 6, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
  }

  drawScale(size) {
    const ctx = this.context;
    const top = MARGIN.top + size + 38;
    for (let i = 0; i < size; i += 1) {
      ctx.fillStyle = `rgb(${viridis(i / (size - 1)).join(",")})`;
      ctx.fillRect(MARGIN.left + i, top, 1, 10);
    }
    ctx.fillStyle = "#374151";
    ctx.font = "12px sans-serif";
    ctx.textAlign = "left";
    ctx.fillText(`${this.map.lo.toFixed(2)} rad`, MARGIN.left, top + 24);
    ctx.textAlign = "right";
    ctx.fillText(`${this.map.hi.toFixed(2)} rad  (dark: collision)`, MARGIN.left + size, top + 24);
  }
}
