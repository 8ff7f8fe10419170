"""What a dataset is: robot, sizes, labeller parameters and seed; and the seeds of each workspace."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields

import numpy as np

from service.robots import available_robot_names

DEFAULT_GRID_CELLS = {2: 128, 3: 64}
"""Grid cells per joint by joint count: robots with at most 3 joints are labelled on a grid (planar2, arm3)."""
DEFAULT_PRM_VERTICES = 5000
"""Roadmap size for robots with more joints (gen3, and any arm of 4 or more joints)."""
ROADMAP_LABELLERS = ("drm", "prm")
"""Labellers of roadmap robots: "drm" (a cached roadmap per robot invalidated per workspace, the default) and "prm"
(a roadmap sampled and checked from scratch per workspace, the original)."""
FORMAT_VERSION = 1


class DatasetSpecError(ValueError):
    """Dataset arguments that cannot be used; the message says what was expected."""


@dataclass(frozen=True)
class DatasetSpec:
    """Everything that determines a dataset's contents (same spec -> identical labels).

    grid_cells: cells per joint (robots of 2-3 joints: planar2, arm3); prm_vertices: roadmap size (4 or more
        joints: gen3, your own arms); the other is None.
    shard_size: workspaces per shard file; the last shard may hold fewer.
    scenes: comma-separated scene families (``service.scenes.families``); workspace i is of family
        ``scene_families[i % len(scene_families)]`` ("random": the paper's random scenes).
    region_goals: share of each workspace's goals drawn where its family's queries end (tool point in a goal
        region: ``training.dataset.goals``); workspaces of families without regions draw every goal at random.
    labeller: roadmap robots only (None for grid robots): "drm" or "prm" (``ROADMAP_LABELLERS``).
    roadmaps, roadmap_seed: "drm" only: workspace i is labelled on cached roadmap ``i % roadmaps`` of seed
        ``roadmap_seed`` (several roadmaps: more distinct configurations across the dataset).
    """

    robot: str
    workspaces: int
    goals: int
    seed: int = 0
    shard_size: int = 16
    grid_cells: int | None = None
    prm_vertices: int | None = None
    scenes: str = "random"
    region_goals: float = 0.0
    labeller: str | None = None
    roadmaps: int = 1
    roadmap_seed: int = 0
    format_version: int = FORMAT_VERSION

    @classmethod
    def create(cls, robot: str, workspaces: int, goals: int, seed: int = 0, shard_size: int = 16,
               grid_cells: int | None = None, prm_vertices: int | None = None, scenes: str = "random",
               region_goals: float = 0.0, labeller: str | None = None, roadmaps: int = 1,
               roadmap_seed: int = 0) -> DatasetSpec:
        """A validated spec with per-robot defaults filled in; DatasetSpecError on bad arguments."""
        if robot not in available_robot_names():
            raise DatasetSpecError(f"unknown robot {robot!r}; expected one of: {', '.join(available_robot_names())}")
        for name, value in (("workspaces", workspaces), ("goals", goals), ("shard_size", shard_size)):
            if int(value) < 1:
                raise DatasetSpecError(f"--{name.replace('_', '-')} must be at least 1; got {value}")
        if seed < 0:
            raise DatasetSpecError(f"--seed must be >= 0; got {seed}")
        dof = _dof(robot)
        if dof in DEFAULT_GRID_CELLS:
            if prm_vertices is not None:
                raise DatasetSpecError(f"--prm-vertices applies to roadmap robots (4 or more joints); {robot} has "
                                       f"{dof} and is labelled on a grid (use --grid)")
            grid_cells = DEFAULT_GRID_CELLS[dof] if grid_cells is None else int(grid_cells)
            if grid_cells < 4:
                raise DatasetSpecError(f"--grid must be at least 4 cells per joint; got {grid_cells}")
            if labeller is not None or roadmaps != 1 or roadmap_seed != 0:
                raise DatasetSpecError(f"--labeller, --roadmaps and --roadmap-seed apply to roadmap robots (4 or more "
                                       f"joints); {robot} has {dof} and is labelled on a grid")
        else:
            if grid_cells is not None:
                raise DatasetSpecError(f"--grid applies to grid robots (2 or 3 joints); {robot} has {dof} and is "
                                       "labelled on a roadmap (use --prm-vertices)")
            prm_vertices = DEFAULT_PRM_VERTICES if prm_vertices is None else int(prm_vertices)
            if prm_vertices < 2:
                raise DatasetSpecError(f"--prm-vertices must be at least 2; got {prm_vertices}")
            labeller = "drm" if labeller is None else labeller
            if labeller not in ROADMAP_LABELLERS:
                raise DatasetSpecError(f"--labeller must be one of {', '.join(ROADMAP_LABELLERS)}; got {labeller!r}")
            if int(roadmaps) < 1 or int(roadmap_seed) < 0:
                raise DatasetSpecError(f"--roadmaps must be >= 1 and --roadmap-seed >= 0; got {roadmaps}, "
                                       f"{roadmap_seed}")
            if labeller == "prm" and (roadmaps != 1 or roadmap_seed != 0):
                raise DatasetSpecError("--roadmaps and --roadmap-seed apply to --labeller drm (cached roadmaps)")
        from service.scenes import UnknownSceneFamilyError, parse_families

        try:
            families = parse_families(scenes, robot)
        except UnknownSceneFamilyError as error:
            raise DatasetSpecError(f"--scenes: {error}") from None
        region_goals = float(region_goals)
        if not 0.0 <= region_goals <= 1.0:
            raise DatasetSpecError(f"--region-goals must be a share in [0, 1]; got {region_goals}")
        if region_goals > 0 and set(families) == {"random"}:
            raise DatasetSpecError("--region-goals needs a scene family with goal regions (--scenes bookshelf,...); "
                                   "the random scenes have none")
        configurations = grid_cells ** dof if grid_cells else prm_vertices
        if goals > configurations:
            raise DatasetSpecError(f"--goals ({goals}) cannot exceed the labelled configurations ({configurations})")
        return cls(robot=robot, workspaces=int(workspaces), goals=int(goals), seed=int(seed),
                   shard_size=int(shard_size), grid_cells=grid_cells, prm_vertices=prm_vertices,
                   scenes=",".join(families), region_goals=region_goals, labeller=labeller, roadmaps=int(roadmaps),
                   roadmap_seed=int(roadmap_seed))

    @property
    def scene_families(self) -> tuple[str, ...]:
        return tuple(self.scenes.split(","))

    def scene_family(self, index: int) -> str:
        """The scene family of workspace ``index`` (round robin over ``scene_families``)."""
        families = self.scene_families
        return families[index % len(families)]

    @property
    def shard_count(self) -> int:
        return -(-self.workspaces // self.shard_size)

    def shard_workspace_indices(self, shard: int) -> range:
        """Workspace indices (0-based, dataset-wide) held by shard ``shard``."""
        return range(shard * self.shard_size, min((shard + 1) * self.shard_size, self.workspaces))

    def roadmap_spec(self, index: int):
        """The cached roadmap (``service.roadmap.roadmap.RoadmapSpec``) of workspace ``index`` ("drm" only)."""
        from service.roadmap.roadmap import RoadmapSpec

        return RoadmapSpec(vertices=self.prm_vertices, seed=self.roadmap_seed, index=index % self.roadmaps)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DatasetSpec:
        raw = json.loads(text)
        known = {f.name for f in fields(cls)}
        if raw.get("prm_vertices") is not None and "labeller" not in raw:
            raw["labeller"] = "prm"  # written before the dynamic-roadmap labeller existed
        return cls(**{k: v for k, v in raw.items() if k in known})

    def differences(self, other: DatasetSpec) -> list[str]:
        """Human-readable 'field: mine vs theirs' for every field that differs."""
        return [f"{f.name}: {getattr(self, f.name)!r} vs {getattr(other, f.name)!r}"
                for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]


def _dof(robot: str) -> int:
    from service.robots import load_robot

    return load_robot(robot).dof


def workspace_seeds(spec: DatasetSpec, index: int) -> tuple[int, np.random.Generator]:
    """(scene seed, labelling generator) of workspace ``index``; independent of shards and workers."""
    sequence = np.random.SeedSequence(entropy=spec.seed, spawn_key=(index,))
    scene_seed = int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    label_rng = np.random.default_rng(np.random.SeedSequence(entropy=spec.seed, spawn_key=(index, 1)))
    return scene_seed, label_rng
