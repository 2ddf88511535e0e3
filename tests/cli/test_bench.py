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


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_drake_bnb_off_the_optimum_is_not_proven():
    """Scenario B's first instance at N = 10: Drake's branch-and-bound stops 0.24 above the
    optimum (within its own 1e-2 relative gap): bench does not count it as proven."""
    res = benchmark(horizons=(10,), backends=("bnb", "drake-bnb"), scenarios=("B",), steps=1,
                    aimpc_step=False, drake_bnb_instances=1)
    rows = {r["backend"]: r for r in res["table"]}
    assert rows["bnb"]["n_proven"] == 1 and rows["bnb"]["max_cost_diff"] == 0.0
    assert rows["drake-bnb"]["max_cost_diff"] > 1e-3
    assert rows["drake-bnb"]["n_proven"] == 0 and rows["drake-bnb"]["n_optimal"] == 0
    assert " 0/1 " in format_table(res).splitlines()[3]


@pytest.mark.skipif("drake-bnb" not in available_backends(), reason="no Clarabel")
def test_claimed_optimum_off_the_best_cost_is_not_proven(monkeypatch):
    """A backend that claims a proof (gap 0) at a cost above the best by more than the gap
    tolerance is caught by the cross-check."""
    import aimpc_drake.cli.bench as bench

    def claims_proof(prog, backend, **kw):
        r = real(prog, backend=backend, **kw)
        if backend == "drake-bnb":
            r.mip_gap = 0.0
        return r

    real = bench.solve
    monkeypatch.setattr(bench, "solve", claims_proof)
    res = benchmark(horizons=(10,), backends=("bnb", "drake-bnb"), scenarios=("B",), steps=1,
                    aimpc_step=False, drake_bnb_instances=1)
    row = {r["backend"]: r for r in res["table"]}["drake-bnb"]
    assert row["n_optimal_off"] == 1 and row["n_proven"] == 0
    assert "not counted as proven" in row["note"]
