// 3-D view (arm3, gen3, registered arms): table, obstacles (primitives or points), the robot's collision geometry
// (meshes as their hulls, or with ?spheres=1 the spheres covering them) at a configuration, a translucent goal
// pose and the tip's path coloured by planner stage. Orbit/zoom with the mouse.
import * as THREE from "three";
import { OrbitControls } from "three";
import { coverSpheres, matrixFrom, PRIMITIVE_LISTS, reachAt, shapeLocalMatrix } from "./geometry.js";

const BACKGROUND = 0xf3f4f6;
const TRACE_RADIUS_M = 0.007;

function shapeGeometry(shape) {
  switch (shape.kind) {
    case "capsule":
      return new THREE.CapsuleGeometry(shape.radius_m, shape.length_m, 6, 18);
    case "cylinder":
      return new THREE.CylinderGeometry(shape.radius_m, shape.radius_m, shape.length_m, 24);
    case "sphere":
      return new THREE.SphereGeometry(shape.radius_m, 20, 14);
    case "mesh": {
      const mesh = new THREE.BufferGeometry();
      mesh.setAttribute("position", new THREE.Float32BufferAttribute(shape.vertices_m.flat(), 3));
      mesh.setIndex(shape.faces.flat());
      mesh.computeVertexNormals();
      return mesh;
    }
    default:
      return new THREE.BoxGeometry(...shape.size_m);
  }
}

// The mesh of one item of each primitive list of a workspace body (PRIMITIVE_LISTS), in the API's form.
export const OBSTACLE_MESHES = {
  boxes: (box, material) => {
    const mesh = new THREE.Mesh(new THREE.BoxGeometry(...box.size), material);
    mesh.position.set(...box.center);
    mesh.rotation.z = box.yaw || 0;
    return mesh;
  },
  spheres: (sphere, material) => {
    const mesh = new THREE.Mesh(new THREE.SphereGeometry(sphere.radius, 24, 16), material);
    mesh.position.set(...sphere.center);
    return mesh;
  },
  cylinders: (cylinder, material) => {
    // three's cylinders run along y, ours along z.
    const mesh = new THREE.Mesh(new THREE.CylinderGeometry(cylinder.radius, cylinder.radius, cylinder.height, 32),
      material);
    mesh.position.set(...cylinder.center);
    mesh.rotation.x = Math.PI / 2;
    return mesh;
  },
};

function disposeGroup(group) {
  for (const child of [...group.children]) {
    child.traverse((node) => {
      if (node.geometry) node.geometry.dispose();
    });
    group.remove(child);
  }
}

class RobotMeshes {
  // With showSpheres, meshes are drawn as the spheres that cover them (what the fast checker tests).
  constructor(geometry, material, showSpheres = false) {
    this.group = new THREE.Group();
    const shapes = showSpheres
      ? [...geometry.shapes.filter((s) => s.kind !== "mesh"), ...coverSpheres(geometry)] : geometry.shapes;
    this.parts = shapes.map((shape) => {
      const mesh = new THREE.Mesh(shapeGeometry(shape), material);
      mesh.matrixAutoUpdate = false;
      this.group.add(mesh);
      return { mesh, link: shape.link_index, local: shapeLocalMatrix(shape) };
    });
  }

  setPose(linkPoses) {
    for (const part of this.parts) {
      part.mesh.matrix.multiplyMatrices(matrixFrom(linkPoses[part.link]), part.local);
      part.mesh.matrixWorldNeedsUpdate = true;
    }
  }
}

export class SceneView3D {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(BACKGROUND);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 50);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(1.7, -1.5, 1.3);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.set(0.25, 0, 0.35);
    this.controls.update();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f98, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -1, 3);
    this.scene.add(sun);
    this.scene.add(new THREE.AxesHelper(0.2));
    this.world = new THREE.Group(); // table and obstacles
    this.traceGroup = new THREE.Group();
    this.robotGroup = new THREE.Group();
    this.scene.add(this.world, this.traceGroup, this.robotGroup);
    this.materials = {
      robot: new THREE.MeshStandardMaterial({ color: 0x4b5563, metalness: 0.2, roughness: 0.55 }),
      goal: new THREE.MeshStandardMaterial({ color: 0x1a9850, transparent: true, opacity: 0.22, depthWrite: false }),
      start: new THREE.MeshStandardMaterial({ color: 0x3b6fd8, transparent: true, opacity: 0.15, depthWrite: false }),
      obstacle: new THREE.MeshStandardMaterial({ color: 0xb0413e, roughness: 0.8 }),
      table: new THREE.MeshStandardMaterial({ color: 0xc8b79c, roughness: 0.9 }),
    };
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    this.resize();
    this.renderer.setAnimationLoop(() => this.renderer.render(this.scene, this.camera));
  }

  resize() {
    const { clientWidth: w, clientHeight: h } = this.canvas.parentElement;
    if (w === 0 || h === 0) return;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
  }

  // geometry from GET /robots/{name}/geometry; homePoses (L, 4, 4) frame the camera on the arm's reach.
  setRobot(geometry, homePoses) {
    const reach = Math.max(0.3, reachAt(geometry, homePoses));
    this.camera.position.set(1.4 * reach, -1.25 * reach, 1.1 * reach);
    this.controls.target.set(0.2 * reach, 0, 0.3 * reach);
    this.controls.update();
    disposeGroup(this.robotGroup);
    const showSpheres = new URLSearchParams(window.location.search).get("spheres") === "1";
    this.robot = new RobotMeshes(geometry, this.materials.robot, showSpheres);
    this.goal = new RobotMeshes(geometry, this.materials.goal);
    this.start = new RobotMeshes(geometry, this.materials.start);
    this.goal.group.visible = this.start.group.visible = false;
    this.robotGroup.add(this.robot.group, this.goal.group, this.start.group);
    this.table = geometry.table;
  }

  // obstacles: {boxes, spheres, cylinders} in the API's form, or null; points: (N, 3) m, or null.
  setObstacles(obstacles, points) {
    disposeGroup(this.world);
    if (this.table) {
      const table = new THREE.Mesh(new THREE.BoxGeometry(...this.table.size_m), this.materials.table);
      table.position.set(...this.table.center_m);
      this.world.add(table);
    }
    for (const key of PRIMITIVE_LISTS) {
      for (const item of (obstacles && obstacles[key]) || []) {
        this.world.add(OBSTACLE_MESHES[key](item, this.materials.obstacle));
      }
    }
    if (points && points.length) {
      const cloud = new THREE.BufferGeometry();
      cloud.setAttribute("position", new THREE.Float32BufferAttribute(points.flat(), 3));
      this.world.add(new THREE.Points(cloud, new THREE.PointsMaterial({ color: 0xb0413e, size: 0.012 })));
    }
  }

  setPose(linkPoses) {
    this.robot.setPose(linkPoses);
  }

  setGhosts(startPoses, goalPoses) {
    for (const [ghost, poses] of [[this.start, startPoses], [this.goal, goalPoses]]) {
      ghost.group.visible = Boolean(poses);
      if (poses) ghost.setPose(poses);
    }
  }

  // runs: [{color, points: [THREE.Vector3]}] of the tip's path.
  setTrace(runs) {
    disposeGroup(this.traceGroup);
    for (const run of runs) {
      if (run.points.length < 2) continue;
      const curve = new THREE.CurvePath();
      for (let i = 1; i < run.points.length; i += 1) curve.add(new THREE.LineCurve3(run.points[i - 1], run.points[i]));
      const tube = new THREE.TubeGeometry(curve, Math.max(2, run.points.length), TRACE_RADIUS_M, 8, false);
      this.traceGroup.add(new THREE.Mesh(tube, new THREE.MeshBasicMaterial({ color: run.color })));
    }
  }
}
