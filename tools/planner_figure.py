"""The planner figure of docs/how-it-works.md, drawn from real planner calls (no made-up data).

    python tools/planner_figure.py [--seed 39] [--out docs/images/planner-planar2.png]
    python tools/planner_figure.py --survey 40    # which seeds' queries need the repair (prints, draws nothing)

planar2 in the seeded random scene ``seed`` (service.workspace.random_workspace) with the far-apart query the
service's ``POST /scenes/random`` draws for that seed (service.app.scenes.far_apart_query). Two plans with the
shipped model: ``smooth=False`` (the validated path as the stages produced it: descent edges, then RRT-Connect's
repair) and the default ``smooth=True`` (what /plan returns). The descent steps are recorded from inside the first
plan call (``Planner.descent.run`` wrapped, its outcome kept); the cost-to-go map is the model's f(q, goal) and the
dark cells are FCL collisions (``PlanningScene.exact``), on a grid over the joint limits. Prints what it drew.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from service.app.scenes import far_apart_query
from service.model import C2GRuntime
from service.planner import Planner, PlanningScene, PlanOptions
from service.robots import load_robot
from service.scenes import query_min_l1_rad, random_workspace

REPO_ROOT = Path(__file__).resolve().parents[1]
STAGE_COLOURS = {"c2g": "#2e9e44", "rrtconnect": "#f28e1c", "shortcut": "#8e44ad"}
GRID = 160


def wrap(q: np.ndarray) -> np.ndarray:
    """Angles (…, 2) rad into [-π, π)."""
    return np.mod(q + np.pi, 2 * np.pi) - np.pi


def densify(path: np.ndarray, samples: int = 20) -> np.ndarray:
    """Waypoints (T, dof) sampled along their straight joint-space edges: (1 + (T - 1) * (samples - 1), dof)."""
    t = np.linspace(0.0, 1.0, samples)[1:, None]
    return np.concatenate([path[:1], *(a + t * (b - a) for a, b in itertools.pairwise(path))])


def wrapped_segments(path: np.ndarray) -> list[np.ndarray]:
    """A joint-space polyline (T, 2), densely sampled along its straight edges and cut where it crosses the ±π
    seam, as pieces to draw inside [-π, π)²."""
    points = wrap(densify(path))
    cuts = np.flatnonzero(np.abs(np.diff(points, axis=0)).max(axis=1) > np.pi) + 1
    return [piece for piece in np.split(points, cuts) if len(piece) > 1]


def draw_cspace_path(ax, path: np.ndarray, colour: str, label: str | None = None, **style) -> None:
    for i, piece in enumerate(wrapped_segments(path)):
        ax.plot(piece[:, 0], piece[:, 1], color=colour, label=label if i == 0 else None, **style)


def draw_arm(ax, robot, q: np.ndarray, colour: str, label: str) -> None:
    joints = robot.forward_kinematics(q[None])[0][:, :2, 3]
    ax.plot(joints[:, 0], joints[:, 1], "-o", color=colour, lw=4, ms=4, alpha=0.8, label=label,
            solid_capstyle="round")


def survey(robot, runtime, seeds: int, timeout_ms: float) -> None:
    """Each seed's scene and query, planned with smooth=false: status, planner and edges per stage."""
    counts: dict[str, int] = {}
    for seed in range(seeds):
        scene = PlanningScene.build(robot, random_workspace("planar2", seed), runtime)
        start, goal = far_apart_query(scene, np.random.default_rng(seed), query_min_l1_rad("planar2"))
        result = Planner(scene, PlanOptions(timeout_ms=timeout_ms, smooth=False)).plan(start, goal)
        key = f"{result.status} {result.planner}"
        counts[key] = counts.get(key, 0) + 1
        edges = {stage: result.segment_planners.count(stage) for stage in ("c2g", "rrtconnect")}
        print(f"seed {seed}: {key}, edges {edges}, {result.timings_ms.total:.0f} ms {result.message}")
    print(f"{seeds} seeds: {counts}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=39, help="random scene seed (39: the descent stalls and "
                        "RRT-Connect repairs)")
    parser.add_argument("--timeout-ms", type=float, default=2000.0)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "images" / "planner-planar2.png")
    parser.add_argument("--survey", type=int, metavar="N", help="plan seeds 0..N-1 (smooth=false) and print each "
                        "outcome instead of drawing")
    args = parser.parse_args()

    robot = load_robot("planar2")
    runtime = C2GRuntime.load(REPO_ROOT / "model_store" / "planar2")
    if args.survey:
        survey(robot, runtime, args.survey, args.timeout_ms)
        return
    workspace = random_workspace("planar2", args.seed)
    scene = PlanningScene.build(robot, workspace, runtime)
    start, goal = far_apart_query(scene, np.random.default_rng(args.seed), query_min_l1_rad("planar2"))

    raw_planner = Planner(scene, PlanOptions(timeout_ms=args.timeout_ms, smooth=False))
    descents = []
    run_descent = raw_planner.descent.run

    def recorded_descent(*call_args, **call_kwargs):
        outcome = run_descent(*call_args, **call_kwargs)
        descents.append(outcome)
        return outcome

    raw_planner.descent.run = recorded_descent  # the plan's own descent, kept for drawing
    raw = raw_planner.plan(start, goal)
    final = Planner(scene, PlanOptions(timeout_ms=args.timeout_ms)).plan(start, goal)
    descent = descents[0]

    axis = np.linspace(-np.pi, np.pi, GRID, endpoint=False) + np.pi / GRID
    q1, q2 = np.meshgrid(axis, axis, indexing="xy")
    grid = np.stack([q1.ravel(), q2.ravel()], axis=1)
    cost = runtime.cost(scene.weights, grid, np.repeat(goal[None], len(grid), axis=0)).reshape(GRID, GRID)
    colliding = scene.exact.check(grid).reshape(GRID, GRID)

    fig, (ax_ws, ax_c) = plt.subplots(1, 2, figsize=(12.5, 7.0), gridspec_kw={"width_ratios": [1, 1.15]})

    points = workspace.points_m
    ax_ws.scatter(points[:, 0], points[:, 1], s=1.5, color="#555555", label="obstacle points (encoded, FCL-checked)")
    draw_arm(ax_ws, robot, start, "#1f5fd1", "start")
    draw_arm(ax_ws, robot, goal, "#2e9e44", "goal")
    for path, colour, style, label in ((raw.waypoints, "#f28e1c", "-", "tip: validated path (smooth=false)"),
                                       (final.waypoints, "#8e44ad", "--", "tip: returned path (smoothed)")):
        tips = robot.forward_kinematics(wrap(densify(path)))[:, -1, :2, 3]  # FK is 2π-periodic
        ax_ws.plot(tips[:, 0], tips[:, 1], style, color=colour, lw=1.5, label=label)
    ax_ws.set_aspect("equal")
    ax_ws.set_xlim(-1.25, 1.25)
    ax_ws.set_ylim(-1.25, 1.25)
    ax_ws.set_xlabel("x (m)")
    ax_ws.set_ylabel("y (m)")
    ax_ws.set_title(f"planar2, random scene seed {args.seed} (top view)")
    ax_ws.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=8)

    image = ax_c.imshow(cost, origin="lower", extent=(-np.pi, np.pi, -np.pi, np.pi), cmap="viridis")
    ax_c.imshow(np.where(colliding, 1.0, np.nan), origin="lower", extent=(-np.pi, np.pi, -np.pi, np.pi),
                cmap=ListedColormap(["#202020"]), alpha=0.85)
    fig.colorbar(image, ax=ax_c, label="learned cost-to-go f(q, goal) (rad)", fraction=0.046, pad=0.04)
    steps = wrap(descent.waypoints)
    ax_c.plot(steps[:, 0], steps[:, 1], "o", color="white", mec="black", mew=0.4, ms=3.5, zorder=3,
              label=f"descent steps ({descent.steps}; stopped: {descent.reason})")
    labels = raw.segment_planners
    for stage in ("c2g", "rrtconnect"):
        first = True
        for i, label in enumerate(labels):
            if label == stage:
                draw_cspace_path(ax_c, raw.waypoints[i:i + 2], STAGE_COLOURS[stage], lw=2.2,
                                 label=(f"FCL-validated {'descent' if stage == 'c2g' else 'RRT-Connect repair'}"
                                        if first else None))
                first = False
    draw_cspace_path(ax_c, final.waypoints, STAGE_COLOURS["shortcut"], lw=1.6, ls="--",
                     label=f"returned: shortcut ({final.planner}, {final.length_rad:.2f} rad)")
    ax_c.plot(*wrap(start), "o", color="#1f5fd1", ms=8, mec="white", label="start")
    ax_c.plot(*wrap(goal), "*", color="#2e9e44", ms=13, mec="white", label="goal")
    ax_c.set_xlim(-np.pi, np.pi)
    ax_c.set_ylim(-np.pi, np.pi)
    ax_c.set_xlabel("q1 (rad)")
    ax_c.set_ylabel("q2 (rad)")
    ax_c.set_title("C-space: f(q, goal), FCL collisions dark; paths wrap at ±π")
    ax_c.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)

    print(f"seed {args.seed}: start {np.round(start, 3).tolist()} goal {np.round(goal, 3).tolist()} rad")
    print(f"descent: {descent.steps} steps, reached={descent.reached}, stopped: {descent.reason}; "
          f"f(start, goal) = {descent.start_cost_rad:.2f} rad")
    print(f"smooth=false: {raw.status} {raw.planner}, {len(raw.waypoints)} waypoints, "
          f"edges {labels.count('c2g')} c2g + {labels.count('rrtconnect')} rrtconnect, {raw.length_rad:.2f} rad, "
          f"timings_ms {raw.timings_ms.as_dict()}")
    print(f"smooth=true: {final.status} {final.planner}, {len(final.waypoints)} waypoints, "
          f"{final.length_rad:.2f} rad (before shortcutting {final.unsmoothed_length_rad:.2f}), "
          f"timings_ms {final.timings_ms.as_dict()}")
    print(f"grid {GRID}x{GRID}: {int(colliding.sum())} cells in collision (FCL); wrote {args.out}")


if __name__ == "__main__":
    main()
