"""Sphere covers of a robot's mesh shapes: computed once at registration, stored in ``spheres.json``, checked at load.

The fast checker tests spheres; for a mesh shape those are a cover of its convex hull
(service.robots.sphere_cover: every hull point, interior included, lies in a sphere; the cover overshoots the hull
by at most its ``overshoot_m``). ``spheres.json`` holds one entry per mesh shape, in the robot's shape order, in the
chain link's frame (m); it may be edited (move, grow or add spheres): loading refuses a cover that no longer
contains its hull's vertices, which (a ball being convex) is exactly the condition for containing the hull.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from service.errors import URDFError
from service.robots.geometry import LinkShape
from service.robots.sphere_cover import SphereCover, cover_contains, cover_convex_hull, cover_overshoot_m

DEFAULT_TARGET_OVERSHOOT_M = 0.01
DEFAULT_MAX_SPHERES = 48
FORMAT = "c2g-sphere-cover-1"


def shape_capsules(shapes: tuple[LinkShape, ...], covers: tuple[SphereCover | None, ...]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Capsules for the fast checks: per primitive its bounding capsule, per mesh one zero-length capsule per cover
    sphere -> link index (C,), end points (C, 3) twice in link frames, radii (C,) in m."""
    links, a, b, radii = [], [], [], []
    for shape, cover in zip(shapes, covers or (None,) * len(shapes), strict=True):
        if cover is not None:
            links.extend([shape.link_index] * len(cover.radii_m))
            a.extend(cover.centres_m)
            b.extend(cover.centres_m)
            radii.extend(cover.radii_m)
        else:
            start, end, radius = shape.bounding_capsule()
            links.append(shape.link_index)
            a.append(start)
            b.append(end)
            radii.append(radius)
    return (np.array(links, dtype=np.intp), np.array(a, dtype=float).reshape(-1, 3),
            np.array(b, dtype=float).reshape(-1, 3), np.array(radii, dtype=float))


def compute_covers(shapes: tuple[LinkShape, ...], target_overshoot_m: float = DEFAULT_TARGET_OVERSHOOT_M,
                   max_spheres: int = DEFAULT_MAX_SPHERES) -> tuple[SphereCover | None, ...]:
    """A cover (link frame) per mesh shape, None for primitives, aligned with ``shapes``."""
    return tuple(cover_convex_hull(shape.hull_in_link_frame(), target_overshoot_m, max_spheres)
                 if shape.kind == "mesh" else None for shape in shapes)


def covers_json(shapes: tuple[LinkShape, ...], covers: tuple[SphereCover | None, ...],
                target_overshoot_m: float = DEFAULT_TARGET_OVERSHOOT_M) -> dict:
    """What ``spheres.json`` holds for ``covers``."""
    entries = []
    for k, (shape, cover) in enumerate(zip(shapes, covers, strict=True)):
        if cover is None:
            continue
        entries.append({"shape": k, "link": shape.link_name, "source_link": shape.source_link or shape.link_name,
                        "mesh": Path(shape.mesh_file).name, "overshoot_m": round(float(cover.overshoot_m), 6),
                        "spheres": [{"center_m": [round(float(v), 6) for v in c], "radius_m": _rounded_up(r)}
                                    for c, r in zip(cover.centres_m, cover.radii_m, strict=True)]})
    return {"format": FORMAT, "target_overshoot_m": target_overshoot_m, "frame": "chain link frame (m)",
            "total_spheres": sum(len(e["spheres"]) for e in entries), "shapes": entries}


def _rounded_up(radius_m: float) -> float:
    """A radius written to the micrometre, grown by what rounding its centre to the micrometre can move it."""
    return math.ceil(float(radius_m) * 1e6 + 1.0) / 1e6


def write_covers(path: Path, shapes: tuple[LinkShape, ...], covers: tuple[SphereCover | None, ...],
                 target_overshoot_m: float = DEFAULT_TARGET_OVERSHOOT_M) -> None:
    path.write_text(json.dumps(covers_json(shapes, covers, target_overshoot_m), indent=1) + "\n")


def load_covers(path: Path, shapes: tuple[LinkShape, ...]) -> tuple[SphereCover | None, ...]:
    """Read ``path`` for ``shapes``; URDFError naming the shape and the fix when it does not fit or contain them."""
    try:
        raw = json.loads(Path(path).read_text())
        by_shape = {int(e["shape"]): e for e in raw["shapes"]}
        covers = []
        for k, shape in enumerate(shapes):
            if shape.kind != "mesh":
                covers.append(None)
                continue
            entry = by_shape.get(k)
            if entry is None or entry["link"] != shape.link_name:
                raise URDFError(f"{path}: no sphere cover for shape {k} (a mesh on link {shape.link_name!r}); "
                                f"delete {path.name} and register the robot again to recompute it")
            centres = np.array([s["center_m"] for s in entry["spheres"]], dtype=float).reshape(-1, 3)
            radii = np.array([s["radius_m"] for s in entry["spheres"]], dtype=float)
            covers.append(SphereCover(centres, radii, float(entry.get("overshoot_m", np.nan))))
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise URDFError(f"sphere cover file {path} is invalid ({error!r}); expected the format c2g writes "
                        f"({FORMAT}): delete it and register the robot again") from error
    for k, (shape, cover) in enumerate(zip(shapes, covers, strict=True)):
        if cover is None:
            continue
        vertices = shape.hull_in_link_frame()
        bad = ~cover_contains(cover.centres_m, cover.radii_m, vertices) if len(cover.radii_m) else np.ones(1, bool)
        if bad.any() or not np.isfinite(cover.radii_m).all() or (cover.radii_m <= 0).any():
            raise URDFError(f"{path}: the spheres of shape {k} (link {shape.link_name!r}, mesh "
                            f"{Path(shape.mesh_file).name!r}) leave {int(bad.sum())} of {len(vertices)} hull vertices "
                            "uncovered; every hull vertex must lie inside a sphere (grow or add spheres, or delete "
                            "the file and register again)")
        if not np.isfinite(cover.overshoot_m):
            covers[k] = SphereCover(cover.centres_m, cover.radii_m,
                                    cover_overshoot_m(cover.centres_m, cover.radii_m, vertices))
    return tuple(covers)
