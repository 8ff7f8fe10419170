// The robot's collision geometry (GET /robots/{name}/geometry) and link poses (POST /robots/{name}/fk) as
// three.js matrices. Poses from the service are row-major (4, 4) nested lists, in metres.
import * as THREE from "three";

// The primitive lists of a workspace body (the service's OBSTACLE_SPECS, service/app/requests.py), each drawn by
// its entry of view3d.js's OBSTACLE_MESHES; tests/service/app/test_viewer_api.py holds the three equal.
export const PRIMITIVE_LISTS = ["boxes", "spheres", "cylinders"];

export function matrixFrom(nested) {
  const m = new THREE.Matrix4();
  const r = nested;
  m.set(r[0][0], r[0][1], r[0][2], r[0][3], r[1][0], r[1][1], r[1][2], r[1][3],
    r[2][0], r[2][1], r[2][2], r[2][3], r[3][0], r[3][1], r[3][2], r[3][3]);
  return m;
}

// Candidate points of a shape in its link frame: axis ends for capsules and cylinders, a mesh's hull vertices,
// else the centre.
function shapePoints(shape) {
  const origin = matrixFrom(shape.origin);
  if (shape.kind === "mesh") return shape.vertices_m.map((v) => new THREE.Vector3(...v).applyMatrix4(origin));
  if (shape.kind === "capsule" || shape.kind === "cylinder") {
    const half = shape.length_m / 2 + (shape.kind === "capsule" ? shape.radius_m : 0);
    return [new THREE.Vector3(0, 0, half), new THREE.Vector3(0, 0, -half)].map((p) => p.applyMatrix4(origin));
  }
  return [new THREE.Vector3().setFromMatrixPosition(origin)];
}

// The arm's tip: on the last link with geometry, the shape point farthest from that link's frame origin.
export function tipOf(geometry) {
  const last = Math.max(...geometry.shapes.map((s) => s.link_index));
  let best = null;
  for (const shape of geometry.shapes.filter((s) => s.link_index === last)) {
    for (const p of shapePoints(shape)) if (best === null || p.length() > best.length()) best = p;
  }
  return { linkIndex: last, point: best };
}

// The tip's position in the base frame for one configuration's link poses (L, 4, 4).
export function tipPosition(tip, linkPoses) {
  return tip.point.clone().applyMatrix4(matrixFrom(linkPoses[tip.linkIndex]));
}

// The shape's pose in its link frame as three.js draws it: three's capsules and cylinders run along y, ours
// along z.
export function shapeLocalMatrix(shape) {
  const origin = matrixFrom(shape.origin);
  if (shape.kind === "capsule" || shape.kind === "cylinder") {
    origin.multiply(new THREE.Matrix4().makeRotationX(Math.PI / 2));
  }
  return origin;
}

// Reach of the arm from its base (m): an upper bound from the shapes at the given link poses.
export function reachAt(geometry, linkPoses) {
  let reach = 0;
  for (const shape of geometry.shapes) {
    const pose = matrixFrom(linkPoses[shape.link_index]);
    for (const p of shapePoints(shape)) reach = Math.max(reach, p.applyMatrix4(pose).length() + shape.radius_m);
  }
  return reach;
}

// The spheres that cover mesh shapes (the fast checker's model), as sphere shapes in their link frames.
export function coverSpheres(geometry) {
  const spheres = [];
  for (const shape of geometry.shapes) {
    for (const sphere of shape.spheres || []) {
      const [x, y, z] = sphere.center_m;
      spheres.push({ kind: "sphere", link_index: shape.link_index, radius_m: sphere.radius_m,
        origin: [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]] });
    }
  }
  return spheres;
}
