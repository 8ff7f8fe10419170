// 2-D top view (planar2): circles or points, the arm's capsules at a configuration, translucent start and goal
// poses and the tip's path coloured by planner stage. x right, y up, metres.
import * as THREE from "three";
import { matrixFrom, reachAt } from "./geometry.js";

const BACKGROUND = "#f3f4f6";

function axisEnds(shape, linkPose) {
  const pose = matrixFrom(linkPose).multiply(matrixFrom(shape.origin));
  const half = shape.kind === "capsule" || shape.kind === "cylinder" ? shape.length_m / 2 : 0;
  return [new THREE.Vector3(0, 0, half), new THREE.Vector3(0, 0, -half)].map((p) => p.applyMatrix4(pose));
}

export class SceneView2D {
  constructor(canvas) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.extent = 1;
    this.obstacles = null;
    this.points = null;
    this.pose = null;
    this.ghosts = [null, null];
    this.runs = [];
    new ResizeObserver(() => this.draw()).observe(canvas.parentElement);
  }

  setRobot(geometry, homePoses) {
    this.geometry = geometry;
    this.reach = reachAt(geometry, homePoses);
    this.extent = 1.15 * this.reach;
  }

  // The view spans the arm's reach and every obstacle.
  setObstacles(obstacles, points) {
    this.obstacles = obstacles;
    this.points = points;
    let far = this.reach || 1;
    for (const c of (obstacles && obstacles.spheres) || []) far = Math.max(far, Math.hypot(c.center[0], c.center[1]) + c.radius);
    for (const p of points || []) far = Math.max(far, Math.hypot(p[0], p[1]));
    this.extent = 1.08 * far;
    this.draw();
  }

  setPose(linkPoses) {
    this.pose = linkPoses;
    this.draw();
  }

  setGhosts(startPoses, goalPoses) {
    this.ghosts = [startPoses, goalPoses];
    this.draw();
  }

  setTrace(runs) {
    this.runs = runs;
    this.draw();
  }

  toPixels(x, y) {
    const { width, height } = this.canvas;
    const scale = Math.min(width, height) / (2 * this.extent);
    return [width / 2 + x * scale, height / 2 - y * scale, scale];
  }

  drawRobot(poses, fill, stroke) {
    const ctx = this.context;
    for (const shape of this.geometry.shapes) {
      const [a, b] = axisEnds(shape, poses[shape.link_index]);
      const [ax, ay, scale] = this.toPixels(a.x, a.y);
      const [bx, by] = this.toPixels(b.x, b.y);
      const width = 2 * (shape.kind === "box" ? Math.min(...shape.size_m.slice(0, 2)) / 2 : shape.radius_m) * scale;
      ctx.lineCap = "round";
      ctx.strokeStyle = stroke;
      ctx.lineWidth = width + 2;
      ctx.beginPath();
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx + 0.01, by);
      ctx.stroke();
      ctx.strokeStyle = fill;
      ctx.lineWidth = width;
      ctx.stroke();
    }
  }

  draw() {
    const parent = this.canvas.parentElement;
    const size = Math.max(50, Math.min(parent.clientWidth, parent.clientHeight));
    if (this.canvas.width !== size) {
      this.canvas.width = size;
      this.canvas.height = size;
    }
    const ctx = this.context;
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.geometry) return;
    const [ox, oy, scale] = this.toPixels(0, 0);
    ctx.strokeStyle = "#d5d8dd";
    ctx.lineWidth = 1;
    for (let r = 0.25; r <= this.extent; r += 0.25) {
      ctx.beginPath();
      ctx.arc(ox, oy, r * scale, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.fillStyle = "#b0413e";
    for (const circle of (this.obstacles && this.obstacles.spheres) || []) {
      const [cx, cy] = this.toPixels(circle.center[0], circle.center[1]);
      ctx.beginPath();
      ctx.arc(cx, cy, circle.radius * scale, 0, 2 * Math.PI);
      ctx.fill();
    }
    for (const p of this.points || []) {
      const [px, py] = this.toPixels(p[0], p[1]);
      ctx.fillRect(px - 1.5, py - 1.5, 3, 3);
    }
    const [start, goal] = this.ghosts;
    if (start) this.drawRobot(start, "rgba(59,111,216,0.25)", "rgba(59,111,216,0.35)");
    if (goal) this.drawRobot(goal, "rgba(26,152,80,0.25)", "rgba(26,152,80,0.4)");
    ctx.lineWidth = 3;
    ctx.lineCap = "round";
    for (const run of this.runs) {
      ctx.strokeStyle = run.color;
      ctx.beginPath();
      run.points.forEach((p, i) => {
        const [px, py] = this.toPixels(p.x, p.y);
        if (i === 0) ctx.moveTo(px, py);
        else ctx.lineTo(px, py);
      });
      ctx.stroke();
    }
    if (this.pose) this.drawRobot(this.pose, "#4b5563", "#1f2937");
    ctx.fillStyle = "#111827";
    ctx.beginPath();
    ctx.arc(ox, oy, 4, 0, 2 * Math.PI);
    ctx.fill();
  }
}
