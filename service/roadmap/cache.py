"""The roadmap cache: one ``.npz`` per robot URDF (sha256) and roadmap spec, built once, read by every workspace.

Layout: ``<cache_dir>/roadmaps/<robot>-<urdf sha256[:16]>-<spec hash[:16]>.npz`` holding ``vertices`` (V, dof)
float64, ``edges`` (E, 2) int32, ``costs`` (E,) float64, ``vertex_centres`` (V, S, 3) float32, and ``meta`` (JSON:
robot, full URDF sha256, spec, build stats). Writes are atomic (temporary file, then rename), so workers racing to
build the same roadmap are harmless. Library code takes the folder as an argument; ``default_cache_dir`` is for
command-line edges, which read ``$C2G_CACHE_DIR`` (default ``~/.cache/c2g``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from service.roadmap.roadmap import (
    ROADMAP_FORMAT,
    Roadmap,
    RoadmapSpec,
    build_roadmap,
    edge_motion,
    obstacle_free_checker,
    sphere_levers,
)
from service.robots import RobotModel

CACHE_ENV = "C2G_CACHE_DIR"


def default_cache_dir(environ: Mapping[str, str]) -> Path:
    """``$C2G_CACHE_DIR`` from ``environ`` (a command line passes ``os.environ``), else ``~/.cache/c2g``."""
    value = environ.get(CACHE_ENV)
    return Path(value).expanduser() if value else Path("~/.cache/c2g").expanduser()


def roadmap_path(cache_dir: Path, robot: RobotModel, spec: RoadmapSpec) -> Path:
    """Where the roadmap of ``spec`` for ``robot`` lives (keyed by the URDF's sha256 and the spec)."""
    spec_hash = hashlib.sha256(spec.to_json().encode()).hexdigest()
    return Path(cache_dir) / "roadmaps" / f"{robot.name}-{robot.urdf_sha256[:16]}-{spec_hash[:16]}.npz"


def save_roadmap(roadmap: Roadmap, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"robot": roadmap.robot_name, "urdf_sha256": roadmap.urdf_sha256, "spec": json.loads(roadmap.spec.to_json()),
            "stats": roadmap.stats}
    temporary = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    with open(temporary, "wb") as handle:
        np.savez(handle, vertices=roadmap.vertices, edges=roadmap.edges, costs=roadmap.costs,
                 vertex_centres=roadmap.vertex_centres, meta=np.array(json.dumps(meta)))
    os.replace(temporary, path)


def load_roadmap_file(robot: RobotModel, path: Path) -> Roadmap:
    """The roadmap stored at ``path`` (a robot folder's ``roadmap.npz``), whatever its spec; ValueError when it was
    built for another URDF or in another format (rebuild it with ``c2g-train roadmap``)."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    if meta.get("urdf_sha256") != robot.urdf_sha256:
        raise ValueError(f"{path} was built for another URDF of {meta.get('robot')!r} than {robot.name}'s: rebuild "
                         f"it with `c2g-train roadmap --robot {robot.name}`")
    spec_fields = dict(meta.get("spec", {}))
    if spec_fields.pop("format", None) != ROADMAP_FORMAT:
        raise ValueError(f"{path} holds a roadmap in another format; expected format {ROADMAP_FORMAT}: rebuild it "
                         "with `c2g-train roadmap`")
    return _read(robot, RoadmapSpec(**spec_fields), path)


def _read(robot: RobotModel, spec: RoadmapSpec, path: Path) -> Roadmap:
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if meta["urdf_sha256"] != robot.urdf_sha256 or meta["spec"] != json.loads(spec.to_json()):
            raise ValueError(f"{path} holds another roadmap (robot {meta['robot']!r}, spec {meta['spec']}); "
                             "expected the one its name says: remove the file")
        vertices, edges, costs = data["vertices"], data["edges"], data["costs"]
        centres = data["vertex_centres"]
    delta, speeds = edge_motion(robot, vertices, edges, sphere_levers(obstacle_free_checker(robot)))
    return Roadmap(robot_name=robot.name, urdf_sha256=robot.urdf_sha256, spec=spec, vertices=vertices, edges=edges,
                   costs=costs, vertex_centres=centres, stats=meta["stats"], delta=delta, speeds=speeds)


@functools.lru_cache(maxsize=4)
def _load_cached(robot: RobotModel, spec: RoadmapSpec, path: Path, mtime_ns: int) -> Roadmap:
    return _read(robot, spec, path)


def load_or_build_roadmap(robot: RobotModel, spec: RoadmapSpec, cache_dir: Path) -> tuple[Roadmap, dict]:
    """The cached roadmap (built and stored first when missing) and how it was obtained.

    Returns (roadmap, info) with info ``{"path", "built": bool, "seconds", "bytes"}``. Loaded roadmaps are kept
    in memory per process (a few), so the workspaces of a shard read the file once.
    """
    path = roadmap_path(cache_dir, robot, spec)
    start = time.perf_counter()
    built = not path.exists()
    if built:
        save_roadmap(build_roadmap(robot, spec), path)
    roadmap = _load_cached(robot, spec, path, path.stat().st_mtime_ns)
    return roadmap, {"path": str(path), "built": built, "seconds": time.perf_counter() - start,
                     "bytes": path.stat().st_size}
