"""Module-level caches are pure caches: keyed by immutable values, no history.  A result is
the same computed first, after other inputs filled the caches, and after the caches were
emptied (docs/architecture.md, "Composing your own diagram")."""

import numpy as np
import pytest

from aimpc_drake import simulate
from aimpc_drake.formulations import imputation
from aimpc_drake.params import load_scenario
from aimpc_drake.stopping import stop_rows
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.solvers import backends

from tests.helpers import TEST_BACKEND

A = load_scenario("A")
C = load_scenario("C")


@pytest.fixture(scope="module")
def windows():
    """Identifiable windows (from t = 1.2 s) of two scenarios with other NV weights (A, C)."""
    out = []
    for sc in (A, C):
        run = run_closed_loop(sc, "aimpc", backend=TEST_BACKEND, time_limit_s=10.0,
                              duration_s=4.0, hindrance=False)
        idx = [int(np.argmin(np.abs(run.t - (3 + k) * sc.dt_s)))
               for k in range(sc.estimator.r + 1)]
        out.append((sc, run.nv[0][idx], run.t[idx], run.ego[idx]))
    return out


def _fit(sc, nv, t, ego):
    dt = sc.dt_s
    s_ref0 = float(nv[0, 0] - sc.nvs[0].v_ref * t[0])
    return imputation.impute_weights(nv, t, sc.vehicle, dt, sc.nvs[0].v_ref, s_ref0, ego,
                                     keepout=(sc.nv_mpc.ellipse_a_m, sc.nv_mpc.ellipse_b_lanes),
                                     nv_lane=sc.road.nv_lane)


def _empty_imputation_caches(monkeypatch):
    for name in ("_CONDENSED", "_MODELS", "_PROGRAMS", "_PROGRAMS_SUMMED"):
        monkeypatch.setattr(imputation, name, {})


def test_imputation_caches_hold_no_history(windows, monkeypatch):
    (sa, *wa), (sc_, *wc) = windows
    first = _fit(sa, *wa)
    # Other inputs through the same caches: another window; another model and window size.
    other = _fit(sc_, *wc)
    imputation._condensed_cached(imputation._models(sa.vehicle, 0.2), sa.estimator.r + 2)
    imputation._program(sa.estimator.r + 2)
    again = _fit(sa, *wa)
    _empty_imputation_caches(monkeypatch)
    fresh = _fit(sa, *wa)
    assert first.status == "ok" and not np.allclose(first.alpha, other.alpha, atol=1e-3)
    for r in (again, fresh):
        assert r.status == first.status
        np.testing.assert_array_equal(r.alpha, first.alpha)
        assert r.residual == first.residual
    # Keys are values, not object ids: a new, equal model object hits the same entry.
    m1 = imputation.DiscreteModels.build(sa.vehicle, sa.dt_s)
    m2 = imputation.DiscreteModels.build(sa.vehicle, sa.dt_s)
    assert imputation._condensed_cached(m1, 3) is imputation._condensed_cached(m2, 3)


def test_free_nv_cache_is_keyed_by_the_whole_scenario_and_the_replayed_file(tmp_path,
                                                                            monkeypatch):
    monkeypatch.setattr(simulate, "_FREE_NV_CACHE", {})
    short = A.replace(sim={"duration_s": 2.0})
    cached = simulate.free_nvs(short)
    monkeypatch.setattr(simulate, "_FREE_NV_CACHE", {})
    assert cached == simulate.free_nvs(short)
    faster = short.replace(initial={"nv_v0_m_s": short.nvs[0].v0_m_s + 2.0})
    assert simulate.free_nvs(faster)[0][0] > cached[0][0]
    # Same path, new recording: a new entry, not the old travel.
    path = tmp_path / "nv.csv"
    rows = lambda v: "t,s,v,a\n" + "".join(f"{k * 0.1:.1f},{v * k * 0.1:.6f},{v},0\n"  # noqa: E731
                                           for k in range(30))
    path.write_text(rows(10.0))
    replay = short.replace(nv_driver={"model": "replay", "replay_csv": str(path)})
    slow = simulate.free_nvs(replay)[0]
    path.write_text(rows(14.0))
    fast = simulate.free_nvs(replay)[0]
    assert fast[0] == pytest.approx(slow[0] * 1.4, rel=0.05)


def test_stop_rows_cache_cannot_be_mutated():
    C_, f, _ = stop_rows(A.vehicle, A.dt_s)
    with pytest.raises(ValueError):
        C_[0, 0] = 0.0
    with pytest.raises(ValueError):
        f[0] = 0.0


def test_backend_probes_are_per_process_constants(monkeypatch):
    first = {b: backends.probe(b) for b in backends.BACKENDS}
    monkeypatch.setattr(backends, "_AVAIL", {})
    assert {b: backends.probe(b) for b in backends.BACKENDS} == first
    assert first["bnb"] == (True, "")


def test_softened_model_cache_holds_no_history(monkeypatch):
    """The receding fit's softened model (one NV QCQP per model, ``_SOFT_QCQP``): the same
    command first, after other weights and states went through it, and from an empty cache."""
    sc = A
    args = (sc.vehicle, sc.dt_s, sc.nv_mpc.T, sc.nvs[0].v_ref, 0.0)
    kw = dict(keepout=(sc.nv_mpc.ellipse_a_m, sc.nv_mpc.ellipse_b_lanes), nv_lane=1.0,
              soft_keepout=True)
    x, ego = np.array([0.0, 12.0, 0.0]), np.array([2.0, 12.0, 0.0, 0.95, 0.0])
    first = imputation.nv_mpc_first_input(x, 1.0, (0.2, 0.3, 0.5), *args, ego, **kw)
    assert np.isfinite(first)
    imputation.nv_mpc_first_input(x + [1.0, -3.0, 0.5], 2.0, (1.0, 0.0, 0.0), *args,
                                  ego - [4.0, 0, 0, 0, 0], **kw)
    again = imputation.nv_mpc_first_input(x, 1.0, (0.2, 0.3, 0.5), *args, ego, **kw)
    monkeypatch.setattr(imputation, "_SOFT_QCQP", {})
    fresh = imputation.nv_mpc_first_input(x, 1.0, (0.2, 0.3, 0.5), *args, ego, **kw)
    assert again == first and fresh == first


def test_lead_stop_time_cache_holds_no_history(monkeypatch):
    """following.lead_stop_time's memo: the same time first, after other states, emptied."""
    from aimpc_drake import following
    u, tau = -6.0, 0.3
    first = following.lead_stop_time(12.0, -1.0, u, tau)
    for v in np.linspace(0.0, 30.0, 50):
        following.lead_stop_time(v, 0.5, u, tau)
    again = following.lead_stop_time(12.0, -1.0, u, tau)
    monkeypatch.setattr(following, "_STOP_TIMES", {})
    fresh = following.lead_stop_time(12.0, -1.0, u, tau)
    assert first == again == fresh == following._lead_stop_time(12.0, -1.0, u, tau) > 0.0
