"""The authors' imputer re-implemented: the closed form equals their program solved as written,
and it reproduces the weights logged in expt4 (vendored subset; the full data set if present)."""

import numpy as np
import pytest

from aimpc_drake.humans.authors import (EXPT3, EXPT4, MATCH_TOL, authors_impute,
                                        authors_program_qp, cross_check, summarise)
from aimpc_drake.humans.hil_log import find_logs, read_log
from tests.humans.test_hil_log import VENDORED, shared_hil


@pytest.mark.parametrize("variant", [EXPT3, EXPT4])
def test_closed_form_equals_the_program_solved_as_written(variant):
    rng = np.random.default_rng(3)
    for _ in range(6):
        nv = np.column_stack([rng.uniform(20, 40, 6), rng.uniform(3, 9, 6), rng.uniform(0, 2, 6)])
        ego = np.column_stack([nv[:, 0] + rng.uniform(-6, 6, 6), rng.uniform(3, 9, 6),
                               np.zeros(6), rng.uniform(1.0, 2.0, 6), np.zeros(6)])
        fit = authors_impute(nv, ego, variant)
        assert fit.unique
        assert np.allclose(fit.alpha, authors_program_qp(nv, ego, variant), atol=2e-3)
        if variant == EXPT3:  # the speed row is free: all weight on speed
            assert fit.alpha[0] == pytest.approx(100.0)


def test_no_unique_optimum_without_acceleration_and_nv_behind():
    nv = np.column_stack([np.linspace(10, 11, 6), np.full(6, 5.0), np.zeros(6)])
    ego = np.column_stack([nv[:, 0] + 3.0, np.full(6, 5.0), np.zeros(6), np.ones(6),
                           np.zeros(6)])
    fit = authors_impute(nv, ego)
    assert not fit.unique and np.allclose(fit.alpha, 50.0)


def test_reproduces_the_logged_expt4_weights_on_the_vendored_log():
    checks = cross_check(read_log(VENDORED / "expt4" / "ae1.txt"))
    s = summarise(checks)
    assert s["windows"] == 50 and s["unique"] >= 40
    assert s["matched_fraction"] >= 0.9
    assert s["unmatched"] == s["unmatched_explained"]
    with pytest.raises(ValueError, match="no logged alphas"):
        cross_check(read_log(VENDORED / "expt2" / "ae1.txt"))


def test_reproduces_the_logged_expt4_weights_on_every_shared_log():
    root = shared_hil()
    if root is None:
        pytest.skip("shared/data/hil not found beside the repository (set AIMPC_HIL_LOGS)")
    checks = [c for f in find_logs(root)["expt4"] for c in cross_check(read_log(f))]
    s = summarise(checks)
    assert s["matched_fraction"] >= 0.9
    assert s["unmatched_explained"] >= 0.95 * s["unmatched"]


@pytest.mark.slow
def test_benchmark_on_shared_expt4_people_model_beats_equal_weights():
    """Two shared expt4 runs through the whole benchmark (about a minute)."""
    from aimpc_drake.humans.benchmark import predict_run
    from aimpc_drake.humans.report import summarise as summarise_bench

    root = shared_hil()
    if root is None:
        pytest.skip("shared/data/hil not found beside the repository (set AIMPC_HIL_LOGS)")
    files = find_logs(root)["expt4"][:2]
    runs = {f.stem: predict_run(read_log(f)) for f in files}
    s = summarise_bench(runs)
    # on two runs only the longer horizons are decisive (all runs: docs/humans.md)
    for h in ("2.4", "4.8"):
        assert s["pooled"]["mpc_people"][h]["median"] < s["pooled"]["mpc_equal"][h]["median"]
    assert sum(s["status"]["window_status"][k]["count"]
               for k in s["status"]["window_status"]) == s["origins"]
