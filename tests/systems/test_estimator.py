"""NvWeightEstimator LeafSystem: structure (ports, feedthrough), then behaviour under a
Simulator with fixed inputs (window filling, estimate, fallbacks)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.formulations import imputation
from aimpc_drake.formulations.imputation import (ImputationResult, forward_nv_window,
                                                 nv_mpc_first_input)
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import Scenario
from aimpc_drake.systems import estimator as est_mod
from aimpc_drake.systems.estimator import (KEPT_BAD_INPUT, KEPT_DEGENERATE, KEPT_SOLVER_FAILED,
                                           UPDATED, WINDOW_FILLING, NvWeightEstimator)

from tests.helpers import run_system

SC = Scenario()
DT = SC.dt_s
R = SC.estimator.r
ALPHA0 = np.asarray(SC.estimator.alpha0)
V_REF = SC.nvs[0].v_ref
EGO_FAR = np.array([-60.0, 10.0, 0.0, 0.0, 0.0])
TRUTH = np.array([0.2, 0.3, 0.5])


class Harness:
    """Steps the estimator one sample at a time: the update at t_k reads the input fixed
    before AdvanceTo((k+1) dt)."""

    def __init__(self, system=None):
        self.sys = system or NvWeightEstimator.from_scenario(SC)
        self.ctx = self.sys.CreateDefaultContext()
        self.sim = Simulator(self.sys, self.ctx)
        self.sim.Initialize()
        self.k = 0

    def step(self, nv, ego=EGO_FAR):
        self.sys.GetInputPort("nv_state").FixValue(self.ctx, np.asarray(nv, dtype=float))
        self.sys.GetInputPort("ego_state").FixValue(self.ctx, np.asarray(ego, dtype=float))
        self.k += 1
        self.sim.AdvanceTo(self.k * DT)
        return self.alpha(), self.status()

    def alpha(self):
        return np.array(self.sys.GetOutputPort("alpha").Eval(self.ctx))

    def status(self):
        return np.array(self.sys.GetOutputPort("estimator_status").Eval(self.ctx))


def _optimal_window(x0=(5.0, 10.0, 0.0)):
    # the estimator's reference origin is the first observation: s_ref0 = x0[0] at t = 0
    X, _ = forward_nv_window(x0, 0.0, TRUTH, SC.vehicle, DT, R, V_REF, x0[0])
    return X


def test_ports_and_sizes():
    sys = NvWeightEstimator.from_scenario(SC)
    assert sys.num_input_ports() == 4 and sys.num_output_ports() == 2
    assert sys.GetInputPort("obs_faults").size() == 3
    assert sys.GetInputPort("nv_identity").size() == 1
    assert sys.GetInputPort("nv_state").size() == 3
    assert sys.GetInputPort("ego_state").size() == 5
    assert sys.GetOutputPort("alpha").size() == 3
    assert sys.GetOutputPort("estimator_status").size() == 4
    ctx = sys.CreateDefaultContext()
    np.testing.assert_allclose(sys.GetOutputPort("alpha").Eval(ctx), ALPHA0)
    assert sys.GetOutputPort("estimator_status").Eval(ctx)[0] == WINDOW_FILLING


def test_no_direct_feedthrough():
    sys = NvWeightEstimator.from_scenario(SC)
    assert not sys.HasAnyDirectFeedthrough()
    for i in range(sys.num_input_ports()):
        for o in range(sys.num_output_ports()):
            assert not sys.HasDirectFeedthrough(i, o)


def test_window_fills_then_estimates():
    h = Harness()
    X = _optimal_window()
    for k in range(R):
        alpha, status = h.step(X[k])
        np.testing.assert_allclose(alpha, ALPHA0)
        assert status[0] == WINDOW_FILLING and status[1] == k + 1 and np.isnan(status[2])
    alpha, status = h.step(X[R])
    assert status[0] == UPDATED and status[1] == R + 1 and status[2] < 1e-12
    np.testing.assert_allclose(alpha, TRUTH, atol=1e-6)


def test_reference_origin_is_the_first_observation():
    """Same data, different first position: if s_ref0 were not taken from the first sample the
    position error would change and so would the estimate."""
    for s0 in (0.0, 123.0):
        h = Harness()
        X = _optimal_window((s0, 10.0, 0.0))
        for k in range(R + 1):
            alpha, status = h.step(X[k])
        assert status[0] == UPDATED
        np.testing.assert_allclose(alpha, TRUTH, atol=1e-6)


def test_window_slides_at_r_plus_one_samples():
    h = Harness()
    X = _optimal_window()
    for k in range(R + 1):
        h.step(X[k])
    # keep driving along the last state's free motion; the window stays at r + 1 samples
    for _ in range(3):
        _, status = h.step(X[-1])
        assert status[1] == R + 1 and status[0] in (UPDATED, KEPT_DEGENERATE,
                                                     est_mod.HIGH_RESIDUAL)


@pytest.mark.parametrize("bad", [[np.nan, 10.0, 0.0], [0.0, np.inf, 0.0]])
def test_bad_input_keeps_estimate_and_restarts_window(bad):
    h = Harness()
    X = _optimal_window()
    for k in range(R + 1):
        h.step(X[k])
    estimate = h.alpha()
    alpha, status = h.step(bad)
    assert status[0] == KEPT_BAD_INPUT and status[1] == 0 and np.isnan(status[2])
    np.testing.assert_allclose(alpha, estimate)
    # bad ego input too
    alpha, status = h.step(X[0], ego=[0.0, np.nan, 0.0, 0.0, 0.0])
    assert status[0] == KEPT_BAD_INPUT
    alpha, status = h.step(X[0])
    assert status[0] == WINDOW_FILLING and status[1] == 1
    np.testing.assert_allclose(alpha, estimate)


def test_bad_first_input_then_alpha0():
    h = Harness()
    alpha, status = h.step([np.nan, 0.0, 0.0])
    assert status[0] == KEPT_BAD_INPUT
    np.testing.assert_allclose(alpha, ALPHA0)


def test_degenerate_window_keeps_previous_estimate():
    h = Harness()
    X = _optimal_window((0.0, 10.0, 0.0))   # s_ref0 = 0
    for k in range(R + 1):
        h.step(X[k])
    estimate = h.alpha()
    np.testing.assert_allclose(estimate, TRUTH, atol=1e-6)
    h.step([np.nan, 0.0, 0.0])              # restart the window
    for j in range(R + 1):                  # then cruise exactly on the reference
        t = h.k * DT
        alpha, status = h.step([V_REF * t, V_REF, 0.0])
    assert status[0] == KEPT_DEGENERATE and status[1] == R + 1
    np.testing.assert_allclose(alpha, estimate)


def test_degenerate_first_window_keeps_alpha0():
    h = Harness()
    for k in range(R + 1):
        t = k * DT
        alpha, status = h.step([7.0 + V_REF * t, V_REF, 0.0])
    assert status[0] == KEPT_DEGENERATE
    np.testing.assert_allclose(alpha, ALPHA0)


def test_solver_failure_keeps_previous_estimate(monkeypatch):
    def failing(*args, **kwargs):
        return ImputationResult(np.full(3, np.nan), float("nan"), "solver_failed", False,
                                "forced failure")
    monkeypatch.setattr(est_mod, "impute_weights", failing)
    h = Harness()
    X = _optimal_window()
    for k in range(R + 1):
        alpha, status = h.step(X[k])
    assert status[0] == KEPT_SOLVER_FAILED
    np.testing.assert_allclose(alpha, ALPHA0)


def test_update_calls_imputation_once_per_period(monkeypatch):
    calls = []
    real = imputation.impute_weights

    def counting(*args, **kwargs):
        calls.append(args[1][-1])
        return real(*args, **kwargs)
    monkeypatch.setattr(est_mod, "impute_weights", counting)
    h = Harness()
    X = _optimal_window()
    for k in range(R + 1):
        h.step(X[k])
    for _ in range(5):      # evaluating outputs never solves
        h.alpha(), h.status()
    assert len(calls) == 1 and calls[0] == pytest.approx(R * DT)


@pytest.mark.parametrize("policy", ["keep", "hold", "discount"])
def test_high_residual_policy(monkeypatch, policy):
    fitted = np.array([0.0, 1.0, 0.0])

    def high(*args, **kwargs):
        return ImputationResult(fitted.copy(), 1e-3, "ok", True, "forced", 1e-3, None, False,
                                True)
    monkeypatch.setattr(est_mod, "impute_weights", high)
    sc = SC.replace(estimator={"high_residual": policy, "discount": 0.25})
    h = Harness(NvWeightEstimator.from_scenario(sc))
    X = _optimal_window()
    for k in range(R + 1):
        alpha, status = h.step(X[k])
    assert status[0] == est_mod.HIGH_RESIDUAL
    want = {"keep": fitted, "hold": ALPHA0, "discount": ALPHA0 + 0.25 * (fitted - ALPHA0)}
    np.testing.assert_allclose(alpha, want[policy], atol=1e-12)


def test_receding_fit_in_the_estimator():
    # The NV driven by its own receding-horizon MPC: the receding fit gives the weights back.
    m = DiscreteModels.build(SC.vehicle, DT)
    sc = SC.replace(estimator={"fit": "receding"})
    h = Harness(NvWeightEstimator.from_scenario(sc))
    x = np.array([5.0, 10.0, 0.0])
    for k in range(R + 1):
        alpha, status = h.step(x)
        u = nv_mpc_first_input(x, k * DT, TRUTH, SC.vehicle, DT, SC.nv_mpc.T, V_REF, 5.0,
                               EGO_FAR + k * DT * np.array([10.0, 0, 0, 0, 0]))
        x = m.Ad_nv @ x + m.Bd_nv[:, 0] * u
    assert status[0] == UPDATED
    np.testing.assert_allclose(alpha, TRUTH, atol=1e-7)


def test_estimator_params_checked():
    for bad in ({"fit": "magic"}, {"high_residual": "drop"}, {"discount": 2.0}):
        with pytest.raises(ValueError, match="estimator"):
            SC.replace(estimator=bad)


def test_faults_reach_the_estimator_only_through_its_port():
    """A scenario's faults change nothing by themselves; a stale flag on ``obs_faults``
    (drop or hold) makes the step a bad input, a noise flag does not."""
    from aimpc_drake.params import FaultParams, FaultSpec

    faulty = SC.replace(faults=FaultParams({"obs_drop": FaultSpec(1.0)}))
    nv = [0.0, 12.0, 0.0]
    for flags, want in (((0, 0, 0), WINDOW_FILLING), ((1, 0, 0), WINDOW_FILLING),
                        ((0, 1, 0), KEPT_BAD_INPUT), ((0, 0, 1), KEPT_BAD_INPUT), (None, None)):
        est = NvWeightEstimator.from_scenario(faulty)
        inputs = {"nv_state": nv, "ego_state": EGO_FAR}
        if flags is not None:
            inputs["obs_faults"] = flags
        ctx = run_system(est, inputs)
        code = est.GetOutputPort("estimator_status").Eval(ctx)[0]
        assert code == (WINDOW_FILLING if want is None else want), (flags, code)


def test_receding_fit_failure_keeps_previous_estimate(monkeypatch):
    def raising(*args, **kwargs):
        raise ValueError("forced")
    monkeypatch.setattr(est_mod, "impute_receding", raising)
    h = Harness(NvWeightEstimator.from_scenario(SC.replace(estimator={"fit": "receding"})))
    X = _optimal_window()
    for k in range(R + 1):
        alpha, status = h.step(X[k])
    assert status[0] == KEPT_SOLVER_FAILED
    np.testing.assert_allclose(alpha, ALPHA0)


def test_another_car_restarts_the_window():
    """A new identity on ``nv_identity`` (SUMO traffic: another car in the slot) restarts the
    window with that observation and re-fixes the reference; the estimate is kept."""
    h = Harness()
    X = _optimal_window()
    ident = h.sys.GetInputPort("nv_identity")
    for k in range(R + 1):
        ident.FixValue(h.ctx, [7.0])
        alpha, status = h.step(X[k])
    assert status[0] == UPDATED and status[1] == R + 1
    ident.FixValue(h.ctx, [7.0])          # the same car: the window slides on
    alpha, status = h.step(X[R] + np.array([X[R][1] * DT, 0.0, 0.0]))
    assert status[1] == R + 1
    fitted = alpha.copy()
    ident.FixValue(h.ctx, [8.0])          # another car 40 m ahead: a new window of one sample
    alpha, status = h.step(X[R] + np.array([40.0, 0.0, 0.0]))
    assert status[0] == WINDOW_FILLING and status[1] == 1
    np.testing.assert_allclose(alpha, fitted)
