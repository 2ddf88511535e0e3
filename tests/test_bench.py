"""`aimpc_drake.cli.bench.benchmark`: structure of the result (no timing assertions)."""

import json

from aimpc_drake.cli.bench import benchmark, format_table

ROW_KEYS = {"backend", "N", "n_instances", "median_ms", "p95_ms", "max_ms", "median_nodes",
            "n_optimal", "n_infeasible", "n_proven", "max_cost_diff", "note", "times_ms"}


def test_benchmark_bnb_n6():
    res = benchmark(horizons=(6,), backends=("bnb",), scenarios=("A",), steps=4,
                    aimpc_step=False)
    assert set(res) >= {"settings", "instances", "table", "speedups", "aimpc_step", "targets"}
    assert res["instances"] == {"A": 4}
    (row,) = res["table"]
    assert ROW_KEYS <= set(row)
    assert row["backend"] == "bnb" and row["N"] == 6 and row["n_instances"] == 4
    assert row["n_proven"] == row["n_instances"]  # every instance a proven optimum
    assert row["n_optimal"] + row["n_infeasible"] == 4
    assert row["median_ms"] <= row["p95_ms"] <= row["max_ms"]
    assert row["max_cost_diff"] == 0.0  # the only backend is the best one
    assert len(row["times_ms"]) == 4
    json.dumps(res)  # serialisable
    assert "bnb" in format_table(res)
