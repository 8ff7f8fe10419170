"""The per-family comparison of ``c2g-bench planner --scenes``: c2g pure descent against the greedy control and
RRT-Connect, with the issue's targets (pure descent at least 20 points of success above greedy, mean time
within 2x of greedy's).

Times are means over all queries in ms (failures at their elapsed time): c2g pure descent and greedy are both
descent + FCL validation of the same machinery; RRT-Connect is OMPL's solve. Lengths are means of the per-query
ratio to the reference row (A* for grid robots, else RRT-smooth) over the queries both solved.
"""

from __future__ import annotations

import numpy as np

TARGET_POINTS = 20.0
TARGET_TIME_RATIO = 2.0


def family_row(report: dict) -> dict:
    """The comparison figures of one family's planner report (its summary suffices)."""
    summary = report["summary"]
    reference = "astar" if "astar" in summary else "rrt-smooth"

    def success(name: str) -> float | None:
        return 100.0 * summary[name]["success_rate"] if name in summary else None

    def length(name: str) -> float | None:
        stats = summary.get(name, {}).get(f"length_vs_{reference}")
        return None if not stats else stats["mean"]

    greedy_ms = summary["greedy"]["pure_time_ms_mean"] if "greedy" in summary else None
    c2g_ms = summary["c2g-pure-descent"]["time_ms"]["mean"] if "c2g-pure-descent" in summary else None
    row = {"family": report["options"]["scenes"], "queries": summary["c2g"]["queries"] if "c2g" in summary else 0,
           "c2g_pure_descent_success_pct": success("c2g-pure-descent"), "greedy_success_pct": success("greedy"),
           "rrtconnect_success_pct": success("rrtconnect"), "c2g_with_repair_success_pct": success("c2g"),
           "c2g_pure_descent_time_ms": c2g_ms, "greedy_time_ms": greedy_ms,
           "rrtconnect_time_ms": summary["rrtconnect"]["time_ms"]["mean"] if "rrtconnect" in summary else None,
           "drm_success_pct": success("drm"),
           "drm_time_ms": summary["drm"]["time_ms"]["mean"] if "drm" in summary else None,
           "length_reference": reference, "c2g_pure_descent_length": length("c2g-pure-descent"),
           "greedy_length": length("greedy"), "rrtconnect_length": length("rrtconnect")}
    if row["c2g_pure_descent_success_pct"] is not None and row["greedy_success_pct"] is not None:
        row["points_over_greedy"] = row["c2g_pure_descent_success_pct"] - row["greedy_success_pct"]
        row["time_ratio_to_greedy"] = c2g_ms / greedy_ms if greedy_ms else None
        row["meets_targets"] = bool(row["points_over_greedy"] >= TARGET_POINTS and row["time_ratio_to_greedy"]
                                    is not None and row["time_ratio_to_greedy"] <= TARGET_TIME_RATIO)
    return row


def _cell(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def families_table(robot: str, reports: dict[str, dict]) -> str:
    """Markdown table, one line per family: success (%), mean time (ms) and length ratio per row, and targets."""
    lines = [f"**{robot}** per scene family (success %, mean ms; length = mean ratio to the reference row):", "",
             "| scenes | queries | c2g pure descent | greedy | RRT-Connect | c2g + repair | DRM (ms) | "
             "c2g - greedy (pts) | time c2g / greedy / RRT-C ms | length c2g / greedy / RRT-C | targets met |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for report in reports.values():
        row = family_row(report)
        if not row["queries"]:
            lines.append(f"| {row['family']} | 0 | - | - | - | - | - | - | - | - | - |")
            continue
        times = " / ".join(_cell(row[k], ".1f") for k in ("c2g_pure_descent_time_ms", "greedy_time_ms",
                                                            "rrtconnect_time_ms"))
        lengths = " / ".join(_cell(row[k], ".3f") for k in ("c2g_pure_descent_length", "greedy_length",
                                                              "rrtconnect_length"))
        met = "yes" if row.get("meets_targets") else "no"
        reference = row["length_reference"]
        lines.append(f"| {row['family']} | {row['queries']} | {_cell(row['c2g_pure_descent_success_pct'], '.1f')} | "
                     f"{_cell(row['greedy_success_pct'], '.1f')} | {_cell(row['rrtconnect_success_pct'], '.1f')} | "
                     f"{_cell(row['c2g_with_repair_success_pct'], '.1f')} | "
                     f"{_cell(row['drm_success_pct'], '.1f')} ({_cell(row['drm_time_ms'], '.1f')}) | "
                     f"{_cell(row.get('points_over_greedy'), '+.1f')} | {times} | {lengths} (/{reference}) "
                     f"| {met} |")
    return "\n".join(lines) + "\n"


def compare_models(base: dict, new: dict) -> dict:
    """Two ``planner --scenes`` reports (several families each) on the same problems: per family, c2g pure
    descent success and mean time of each model and greedy's, over the workspaces of ``new`` (a prefix of
    ``base``'s when run with the same seed): both need the per-query records (``planner --records``).
    ValueError when they are summaries only or the problems differ."""
    rows = {}
    for label, run in (("base", base), ("new", new)):
        if not isinstance(run.get("families"), dict):
            raise ValueError(f"{label}: expected a planner report of several --scenes families")
        if any("records" not in report for report in run["families"].values()):
            raise ValueError(f"{label}: a summary without per-query records; pass the file written by "
                             "c2g-bench planner --scenes ... --records PATH")
    for family, report in new["families"].items():
        seeds = set(report["workspace_seeds"])
        old = {name: [r for r in records if r["workspace_seed"] in seeds]
               for name, records in base["families"][family]["records"].items()}
        ours = report["records"]
        if [(r["start"], r["goal"]) for r in old["c2g"]] != [(r["start"], r["goal"]) for r in ours["c2g"]]:
            raise ValueError(f"{family}: the two reports hold different problems; run both with the same --seed")

        def rate(records: list[dict]) -> float:
            return 100.0 * float(np.mean([r["success"] for r in records]))

        def mean(records: list[dict], key: str) -> float:
            return float(np.mean([r[key] for r in records]))

        greedy_ms = mean(ours["greedy"], "pure_time_ms")
        new_pct, new_ms = rate(ours["c2g-pure-descent"]), mean(ours["c2g-pure-descent"], "time_ms")
        rows[family] = {"queries": len(ours["c2g"]), "base_c2g_pct": rate(old["c2g-pure-descent"]),
                        "new_c2g_pct": new_pct, "greedy_pct": rate(ours["greedy"]),
                        "base_c2g_ms": mean(old["c2g-pure-descent"], "time_ms"), "new_c2g_ms": new_ms,
                        "greedy_ms": greedy_ms,
                        "new_meets_targets": bool(new_pct - rate(ours["greedy"]) >= TARGET_POINTS
                                                  and new_ms <= TARGET_TIME_RATIO * greedy_ms)}
    return rows


def comparison_table(rows: dict) -> str:
    lines = ["| scenes | queries | c2g pure descent: base / new (%) | greedy (%) | new - greedy (pts) | "
             "time base / new / greedy (ms) | new meets targets |", "|---|---|---|---|---|---|---|"]
    for family, r in rows.items():
        lines.append(f"| {family} | {r['queries']} | {r['base_c2g_pct']:.1f} / {r['new_c2g_pct']:.1f} | "
                     f"{r['greedy_pct']:.1f} | {r['new_c2g_pct'] - r['greedy_pct']:+.1f} | {r['base_c2g_ms']:.1f} / "
                     f"{r['new_c2g_ms']:.1f} / {r['greedy_ms']:.1f} | {'yes' if r['new_meets_targets'] else 'no'} |")
    return "\n".join(lines) + "\n"
