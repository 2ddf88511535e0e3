"""`aimpc_drake.cli.bench.benchmark`: the result's structure and its statistics against the
per-instance times (no timing assertions)."""

import json

import numpy as np
import pytest

from aimpc_drake.cli.bench import benchmark, format_table
from aimpc_drake.solvers import available_backends

ROW_KEYS = {"backend", "N", "n_instances", "median_ms", "p95_ms", "max_ms", "median_nodes",
            "n_optimal", "n_infeasible", "n_proven", "max_cost_diff", "note", "times_ms"}


def _check_row(row, backend):
    assert ROW_KEYS <= set(row)
    assert row["backend"] == backend and row["N"] == 6 and row["n_instances"] == 4
    assert row["n_proven"] == row["n_instances"]  # every instance a proven optimum
    assert row["n_optimal"] + row["n_infeasible"] == 4
    t = np.asarray(row["times_ms"])
    assert t.shape == (4,) and np.all(t > 0)
    assert row["median_ms"] == pytest.approx(np.median(t))
    assert row["p95_ms"] == pytest.approx(np.percentile(t, 95))
    assert row["max_ms"] == pytest.approx(t.max())


def test_benchmark_bnb_n6():
    res = benchmark(horizons=(6,), backends=("bnb",), scenarios=("A",), steps=4,
                    aimpc_step=False)
    assert set(res) >= {"settings", "instances", "table", "speedups", "aimpc_step", "targets"}
    assert res["instances"] == {"A": 4}
    (row,) = res["table"]
    _check_row(row, "bnb")
    json.dumps(res)  # serialisable
    assert "bnb" in format_table(res)


@pytest.mark.skipif("scip" not in available_backends(), reason="pyscipopt is not installed")
def test_two_exact_backends_agree_and_speedup_is_the_ratio_of_medians():
    res = benchmark(horizons=(6,), backends=("bnb", "scip"), scenarios=("A",), steps=4,
                    aimpc_step=False)
    rows = {r["backend"]: r for r in res["table"]}
    for b in ("bnb", "scip"):
        _check_row(rows[b], b)
        # Both prove optimality on the same instances: neither is worse than the other.
        assert 0.0 <= rows[b]["max_cost_diff"] <= 1e-4
    (sp,) = res["speedups"]
    assert sp["backend"] == "scip" and sp["n_instances"] == 4
    assert sp["ratio_of_medians"] == pytest.approx(
        np.median(rows["scip"]["times_ms"]) / np.median(rows["bnb"]["times_ms"]))
