"""``c2g-bench scenes``: one figure of every scene family of a robot (obstacles grey, goal regions green, start
regions blue), the same seed for each; planar2 from above, the table robots in 3-D (metres)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from service.robots import load_robot
from service.scenes import family_names, family_scene
from service.workspace import Box, Circle

_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def _box_faces(box: Box) -> list[np.ndarray]:
    """The six faces (4, 3) of ``box`` in the workspace frame (m)."""
    half = 0.5 * np.asarray(box.size_m)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    c, s = np.cos(box.yaw_rad), np.sin(box.yaw_rad)
    world = corners @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + np.asarray(box.center_m)
    return [world[list(face)] for face in _FACES]


def write_scene_plots(robot: str, png: Path, seed: int = 0) -> Path:
    """Draw family scene ``seed`` of every family of ``robot`` side by side into ``png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle as CirclePatch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    names = family_names(robot)
    planar = load_robot(robot).workspace_dim == 2
    figure = plt.figure(figsize=(3.3 * len(names), 3.4), dpi=90)
    for index, name in enumerate(names):
        scene = family_scene(name, robot, seed)
        layers = ((scene.workspace.primitives, "0.55", 0.8), (scene.goal_regions, "tab:green", 0.35),
                  (scene.start_regions, "tab:blue", 0.2))
        if planar:
            axes = figure.add_subplot(1, len(names), index + 1)
            for primitives, colour, alpha in layers:
                for p in primitives:
                    if isinstance(p, Circle):
                        axes.add_patch(CirclePatch(p.center_m, p.radius_m, color=colour, alpha=alpha, lw=0))
            axes.add_patch(CirclePatch((0, 0), 1.0, fill=False, ls=":", color="k", lw=0.8))  # the reach
            axes.plot([0, 0.5, 1.0], [0, 0, 0], "k-", lw=2)  # the arm at q = 0
            axes.set_xlim(-1.2, 1.2)
            axes.set_ylim(-1.2, 1.2)
            axes.set_aspect("equal")
        else:
            axes = figure.add_subplot(1, len(names), index + 1, projection="3d")
            for primitives, colour, alpha in layers:
                faces = [f for p in primitives if isinstance(p, Box) for f in _box_faces(p)]
                if faces:
                    axes.add_collection3d(Poly3DCollection(faces, facecolor=colour, alpha=alpha, edgecolor="0.3",
                                                           lw=0.2))
            axes.plot([0, 0], [0, 0], [0, 0.3], "k-", lw=3)  # the base
            axes.set_xlim(-1, 1)
            axes.set_ylim(-1, 1)
            axes.set_zlim(0, 1.2)
            axes.tick_params(labelsize=6)
        axes.set_title(f"{name} (seed {seed})", fontsize=9)
    figure.suptitle(f"{robot} scene families: obstacles grey, goal regions green, start regions blue", fontsize=9)
    figure.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(png)
    plt.close(figure)
    return png
