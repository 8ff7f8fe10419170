"""family_row: the comparison figures and the targets are computed from the summaries, not assumed;
compare_models: from the per-query records of both runs."""

from benchmarks.family_report import families_table, family_row


def _report(c2g_ok, greedy_ok, c2g_ms, greedy_ms):
    def records(oks, ms):
        return [{"success": ok, "time_ms": ms, "pure_time_ms": ms, "length_rad": 1.0 if ok else None} for ok in oks]

    def summary(oks, ms):
        return {"queries": len(oks), "success_rate": sum(oks) / len(oks), "time_ms": {"mean": ms},
                "length_vs_astar": {"mean": 1.0}, "pure_time_ms_mean": ms}

    rows = {"c2g-pure-descent": (c2g_ok, c2g_ms), "greedy": (greedy_ok, greedy_ms), "c2g": (c2g_ok, c2g_ms),
            "rrtconnect": ([True] * len(c2g_ok), 5.0), "astar": ([True] * len(c2g_ok), 5.0)}
    return {"options": {"scenes": "cage"}, "summary": {k: summary(*v) for k, v in rows.items()},
            "records": {k: records(*v) for k, v in rows.items()}}


def test_targets_need_twenty_points_and_at_most_twice_the_time():
    met = family_row(_report([True] * 9 + [False], [True] * 6 + [False] * 4, 20.0, 10.0))
    assert round(met["points_over_greedy"], 6) == 30.0 and met["time_ratio_to_greedy"] == 2.0 and met["meets_targets"]
    slow = family_row(_report([True] * 9 + [False], [True] * 6 + [False] * 4, 21.0, 10.0))
    assert not slow["meets_targets"]
    close = family_row(_report([True] * 8 + [False] * 2, [True] * 7 + [False] * 3, 5.0, 10.0))
    assert round(close["points_over_greedy"], 6) == 10.0 and not close["meets_targets"]
    table = families_table("arm3", {"cage": _report([True, False], [False, False], 1.0, 1.0)})
    assert "| cage | 2 | 50.0 | 0.0 | 100.0 | 50.0 | - (-) | +50.0 |" in table


def test_compare_models_uses_the_same_problems_and_refuses_others():
    import pytest

    from benchmarks.family_report import compare_models

    def run(c2g_ok, seeds, starts):
        report = _report(c2g_ok, [True] + [False] * (len(c2g_ok) - 1), 10.0, 10.0)
        for records in report["records"].values():
            for record, seed, start in zip(records, seeds, starts, strict=True):
                record.update(workspace_seed=seed, start=start, goal=[0.0])
        report["workspace_seeds"] = sorted(set(seeds))
        return {"families": {"cage": report}}

    base = run([False, False, True, True], [1, 1, 2, 2], [[0.1], [0.2], [0.3], [0.4]])
    new = run([True, True], [1, 1], [[0.1], [0.2]])
    row = compare_models(base, new)["cage"]
    assert (row["queries"], row["base_c2g_pct"], row["new_c2g_pct"], row["greedy_pct"]) == (2, 0.0, 100.0, 50.0)
    assert row["new_meets_targets"]
    with pytest.raises(ValueError, match="different problems"):
        compare_models(base, run([True, True], [1, 1], [[0.1], [0.9]]))
    summary_only = {"families": {"cage": {k: v for k, v in base["families"]["cage"].items() if k != "records"}}}
    with pytest.raises(ValueError, match=r"base: a summary without per-query records; pass the file written by "
                       r"c2g-bench planner --scenes \.\.\. --records PATH"):
        compare_models(summary_only, new)
    with pytest.raises(ValueError, match="new: expected a planner report of several --scenes families"):
        compare_models(base, base["families"]["cage"])
