"""Imputation of the NV's weights (aimpc_drake.formulations.imputation): known answers from exactly optimal
data, noise, degeneracy, the stacked-vs-summed deviation, the CSV helper."""

from __future__ import annotations

import os

import numpy as np
import pytest

from aimpc_drake.formulations.imputation import (KEEPOUT_CLOSE, forward_nv_window, impute_csv,
                                    impute_weights, residual_at_alpha)
from aimpc_drake.params import VehicleParams

P = VehicleParams()
DT = 0.4
V_REF = 12.0


def _active(states, controls, tol=1e-7):
    """(#steps with u on u_min, #steps with u on the velocity-dependent upper line)."""
    v = states[:-1, 1]
    lower = int(np.sum(np.abs(controls - P.u_min_m_s2) < tol))
    upper = int(np.sum(np.abs(controls - np.array([P.u_max(vi) for vi in v])) < tol))
    return lower, upper


# (r, alpha, x0, t0, s_ref0, (lower active steps, upper active steps)) -- the activity is
# asserted, so these cases really exercise the admissibility constraints.
CASES = [
    (3, (0.0, 1.0, 0.0), [0.0, 10.5, 0.0], 0.0, 0.0, (0, 1)),   # far below v_ref: u on m v + b
    (3, (0.0, 1.0, 0.0), [0.0, 14.0, 0.0], 0.0, 0.0, (1, 0)),   # far above v_ref: u on u_min
    (3, (0.0, 0.0, 1.0), [0.0, 10.0, 0.5], 0.0, 0.0, (0, 0)),
    (3, (0.0, 0.5, 0.5), [0.0, 10.0, 0.0], 0.0, 0.0, (0, 0)),
    (3, (0.0, 0.5, 0.5), [0.0, 8.0, 0.0], 0.0, 0.0, (0, 1)),
    (3, (0.2, 0.3, 0.5), [-3.0, 11.0, 0.2], 0.0, 0.0, (0, 0)),
    (3, (1.0, 0.0, 0.0), [0.0, 12.0, 3.0], 0.0, 0.0, (0, 1)),
    (3, (0.2, 0.3, 0.5), [40.0, 11.0, 0.2], 3.2, 0.0, (0, 0)),  # absolute time in s_ref
    (6, (0.0, 1.0, 0.0), [0.0, 16.0, 0.0], 0.0, 0.0, (2, 0)),
    (6, (1.0, 0.0, 0.0), [0.0, 14.0, 0.0], 0.0, 0.0, (3, 1)),
    (6, (0.2, 0.3, 0.5), [0.0, 8.0, 0.0], 0.0, 0.0, (0, 2)),
    (6, (0.2, 0.3, 0.5), [0.0, 16.0, 0.0], 0.0, 0.0, (1, 0)),
    # interior weights, first step free, later steps on the upper line: the only cases where
    # the lambda * dg/dv terms of the x-stationarity change the answer
    (6, (0.66, 0.18, 0.16), [12.0, 4.3, -1.6], 0.0, 0.0, (0, 3)),
    (6, (0.65, 0.25, 0.1), [9.3, 5.7, 0.0], 0.0, 0.0, (0, 3)),
]


@pytest.mark.parametrize("r, alpha, x0, t0, s_ref0, activity", CASES)
def test_exactly_optimal_data_gives_back_the_weights(r, alpha, x0, t0, s_ref0, activity):
    X, U = forward_nv_window(x0, t0, alpha, P, DT, r, V_REF, s_ref0)
    assert _active(X, U) == activity
    t = t0 + DT * np.arange(r + 1)
    res = impute_weights(X, t, P, DT, V_REF, s_ref0)
    assert res.status == "ok" and res.identifiable, res.detail
    err = np.max(np.abs(res.alpha - np.asarray(alpha)))
    assert err < 1e-3          # the required accuracy ...
    assert err < 1e-8          # ... and what the active-set polish actually achieves
    assert res.residual < 1e-20
    assert res.alpha.sum() == pytest.approx(1.0) and np.all(res.alpha >= 0)


def test_forward_window_obeys_dynamics_and_constraints():
    from aimpc_drake.models import DiscreteModels
    m = DiscreteModels.build(P, DT)
    X, U = forward_nv_window([0.0, 14.0, 0.0], 0.0, (0.0, 1.0, 0.0), P, DT, 3, V_REF, 0.0)
    for i in range(3):
        np.testing.assert_allclose(X[i + 1], m.Ad_nv @ X[i] + m.Bd_nv.ravel() * U[i],
                                   atol=1e-12)
        assert U[i] >= P.u_min_m_s2 - 1e-9 and U[i] <= P.u_max(X[i, 1]) + 1e-9


def test_wrong_reference_origin_breaks_the_fit():
    """The fit really uses s_ref: a 2 m error in s_ref0 spoils the recovered weights."""
    alpha = (0.2, 0.3, 0.5)
    X, _ = forward_nv_window([-3.0, 11.0, 0.2], 0.0, alpha, P, DT, 3, V_REF, 0.0)
    t = DT * np.arange(4)
    res = impute_weights(X, t, P, DT, V_REF, 2.0)
    assert np.max(np.abs(res.alpha - alpha)) > 1e-2


# Noise: sigma_s = 0.01 m, sigma_v = 0.01 m/s, sigma_a = 0.01 m/s^2, 50 fixed seeds.  Measured
# max |alpha error|: 0.103 (r = 3) and 0.0122 (r = 6); over 200 seeds 0.182 and 0.0168.
SIGMA = np.array([0.01, 0.01, 0.01])


@pytest.mark.parametrize("r, bound", [(3, 0.2), (6, 0.03)])
def test_noise_error_stays_bounded(r, bound):
    alpha = np.array([0.2, 0.3, 0.5])
    X, _ = forward_nv_window([-3.0, 11.0, 0.2], 0.0, alpha, P, DT, r, V_REF, 0.0)
    t = DT * np.arange(r + 1)
    errors = []
    for seed in range(50):
        rng = np.random.default_rng(seed)
        res = impute_weights(X + SIGMA * rng.normal(size=X.shape), t, P, DT, V_REF, 0.0)
        assert res.status == "ok"
        errors.append(np.max(np.abs(res.alpha - alpha)))
    assert max(errors) < bound
    assert np.median(errors) < bound / 2


def test_no_excitation_is_degenerate():
    """On the reference (s = s_ref, v = v_ref, a = 0) every alpha fits equally."""
    t = 1.2 + DT * np.arange(4)
    X = np.column_stack([5.0 + V_REF * t, np.full(4, V_REF), np.zeros(4)])
    res = impute_weights(X, t, P, DT, V_REF, 5.0)
    assert res.status == "degenerate" and not res.identifiable
    assert "excitation" in res.detail


def test_constant_position_offset_is_degenerate():
    """Cruising at v_ref with a position offset is optimal for any alpha with alpha_s = 0:
    alpha_v : alpha_a is not identifiable."""
    X, _ = forward_nv_window([3.0, V_REF, 0.0], 0.0, (0.0, 0.5, 0.5), P, DT, 3, V_REF, 0.0)
    np.testing.assert_allclose(X[:, 1], V_REF, atol=1e-9)
    res = impute_weights(X, DT * np.arange(4), P, DT, V_REF, 0.0)
    assert res.status == "degenerate" and not res.identifiable


def test_all_steps_on_the_constraint_is_degenerate():
    """Accelerating at the admissibility limit at every step: the controls are set by the
    constraint, so a whole range of weights explains them."""
    X, U = forward_nv_window([0.0, 8.0, 0.0], 0.0, (1.0, 0.0, 0.0), P, DT, 3, V_REF, 0.0)
    assert _active(X, U) == (0, 3)
    res = impute_weights(X, DT * np.arange(4), P, DT, V_REF, 0.0)
    assert res.status == "degenerate" and not res.identifiable


def test_summed_residual_is_not_identifiable_stacked_is():
    """The paper's literal r_stat (summed over time) admits wrong weights at zero residual;
    the stacked residual rejects them (PAPER-NOTES item 9, docs/imputation.md)."""
    truth = (0.2, 0.3, 0.5)
    X, _ = forward_nv_window([-3.0, 11.0, 0.2], 0.0, truth, P, DT, 3, V_REF, 0.0)
    t = DT * np.arange(4)
    stacked = impute_weights(X, t, P, DT, V_REF, 0.0)
    summed = impute_weights(X, t, P, DT, V_REF, 0.0, residual_form="summed")
    assert stacked.status == "ok" and np.max(np.abs(stacked.alpha - truth)) < 1e-6
    assert summed.status == "degenerate" and not summed.identifiable
    for wrong in [(0.6, 0.2, 0.2), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)]:
        assert residual_at_alpha(X, t, P, DT, V_REF, 0.0, wrong, residual_form="summed") < 1e-9
        assert residual_at_alpha(X, t, P, DT, V_REF, 0.0, wrong) > 1e-4
    assert residual_at_alpha(X, t, P, DT, V_REF, 0.0, truth) < 1e-9
    # residual_at_alpha must not leave alpha fixed in the cached program
    again = impute_weights(X, t, P, DT, V_REF, 0.0)
    np.testing.assert_allclose(again.alpha, stacked.alpha, atol=1e-9)


def _ego_ahead(s0, v, r, lane=1.0):
    t = DT * np.arange(r + 1)
    return np.column_stack([s0 + v * t, np.full(r + 1, v), np.zeros(r + 1),
                            np.full(r + 1, lane), np.zeros(r + 1)])


def _ellipse(X, ego):
    return ((X[1:, 0] - ego[1:, 0]) / 12.0) ** 2 + ((1.0 - ego[1:, 3]) / 0.8) ** 2


# (r, alpha, ego start [m], ego speed [m/s]): a slower ego in the NV's lane ahead of an NV that
# wants to speed up; its keep-out binds at exactly one step (r = 3) or at one or two (r = 6).
KEEPOUT_CASES = [
    (3, (0.2, 0.3, 0.5), 12.5, 10.0, 1),
    (3, (0.2, 0.3, 0.5), 13.5, 9.0, 1),
    (3, (0.0, 0.5, 0.5), 13.0, 9.5, 1),
    (6, (0.2, 0.3, 0.5), 14.0, 10.0, 1),
    (6, (0.0, 0.5, 0.5), 15.0, 10.0, 1),
    (6, (0.5, 0.3, 0.2), 14.0, 10.0, 1),
]


@pytest.mark.parametrize("r, alpha, es, ev, n_active", KEEPOUT_CASES)
def test_keepout_in_the_fit_recovers_weights_where_it_binds(r, alpha, es, ev, n_active):
    ego = _ego_ahead(es, ev, r)
    X, U = forward_nv_window([0.0, 11.0, 0.2], 0.0, alpha, P, DT, r, V_REF, 0.0, ego)
    X_free, _ = forward_nv_window([0.0, 11.0, 0.2], 0.0, alpha, P, DT, r, V_REF, 0.0)
    ell = _ellipse(X, ego)
    assert np.sum(np.abs(ell - 1.0) < 1e-9) == n_active       # the keep-out binds ...
    assert np.all(ell >= 1.0 - 1e-9)
    assert np.max(np.abs(X[:, 0] - X_free[:, 0])) > 0.3        # ... and changed the motion
    t = DT * np.arange(r + 1)
    fit = impute_weights(X, t, P, DT, V_REF, 0.0, ego)
    assert fit.status == "ok" and fit.keepout_near and not fit.high_residual, fit.detail
    assert np.max(np.abs(fit.alpha - np.asarray(alpha))) < 1e-8
    assert fit.residual < 1e-18
    # Without the keep-out the same data are fitted badly and the window is flagged.
    blind = impute_weights(X, t, P, DT, V_REF, 0.0, ego, fit_keepout=False)
    assert np.max(np.abs(blind.alpha - np.asarray(alpha))) > 0.3
    assert blind.high_residual and blind.residual > 1e-5


def test_keepout_binding_at_two_of_three_steps_is_degenerate():
    # Counting (docs/imputation.md): r = 3 leaves 3 u-rows for 2 degrees of freedom of alpha,
    # and every active constraint's multiplier absorbs one; two binding steps leave one row.
    ego = _ego_ahead(12.2, 10.5, 3)
    X, _ = forward_nv_window([0.0, 11.0, 0.2], 0.0, (0.2, 0.3, 0.5), P, DT, 3, V_REF, 0.0, ego)
    assert np.sum(np.abs(_ellipse(X, ego) - 1.0) < 1e-9) == 2
    fit = impute_weights(X, DT * np.arange(4), P, DT, V_REF, 0.0, ego)
    assert fit.status == "degenerate" and not fit.identifiable


def test_keepout_proximity_only_where_the_ego_is_laterally_inside():
    alpha = (0.2, 0.3, 0.5)
    X, _ = forward_nv_window([-3.0, 11.0, 0.2], 0.0, alpha, P, DT, 3, V_REF, 0.0)
    t = DT * np.arange(4)
    # An ego on the ramp right beside the NV: lateral term (1/0.8)^2 = 1.56 > 1 at every step,
    # so the keep-out can never bind (a diagnostic on the ellipse value < 2 would fire here).
    ramp = np.column_stack([X[:, 0], X[:, 1], X[:, 2], np.zeros(4), np.zeros(4)])
    near = np.column_stack([X[:, 0] + 2.0, X[:, 1], X[:, 2], np.full(4, 0.6), np.zeros(4)])
    r_ramp = impute_weights(X, t, P, DT, V_REF, 0.0, ramp)
    r_near = impute_weights(X, t, P, DT, V_REF, 0.0, near)
    assert r_ramp.keepout_min == np.inf and not r_ramp.keepout_near
    assert r_near.keepout_near and r_near.keepout_min < KEEPOUT_CLOSE
    assert "keep-out" in r_near.detail and "keep-out" not in r_ramp.detail
    # Inside the ellipse (g > 0) the keep-out's multiplier is 0: the estimate is unchanged.
    np.testing.assert_allclose(r_near.alpha, alpha, atol=1e-9)
    np.testing.assert_allclose(r_ramp.alpha, alpha, atol=1e-9)
    with pytest.raises(ValueError, match="ego_states"):
        impute_weights(X, t, P, DT, V_REF, 0.0, ramp[:, :3])


@pytest.mark.parametrize("states, t, match", [
    (np.zeros((4, 2)), DT * np.arange(4), "shape"),
    (np.zeros((1, 3)), np.zeros(1), "shape"),
    (np.zeros((4, 3)), DT * np.arange(3), "t must have shape"),
    (np.full((4, 3), np.nan), DT * np.arange(4), "finite"),
    (np.zeros((4, 3)), np.array([0.0, 0.4, 0.9, 1.2]), "uniformly"),
])
def test_malformed_windows_raise(states, t, match):
    with pytest.raises(ValueError, match=match):
        impute_weights(states, t, P, DT, V_REF, 0.0)


def test_residual_form_is_checked():
    with pytest.raises(ValueError, match="residual_form"):
        impute_weights(np.zeros((4, 3)), DT * np.arange(4), P, DT, V_REF, 0.0,
                       residual_form="mean")


# ----------------------------------------------------------------------------------- CSV

def _write_csv(path, t, X, ego=None):
    lines = ["t,s,v,a" + (",ego_s,ego_v,ego_l" if ego is not None else "")]
    for i in range(len(t)):
        row = [t[i], *X[i]] + (list(ego[i]) if ego is not None else [])
        lines.append(",".join(repr(float(x)) for x in row))
    path.write_text("\n".join(lines) + "\n")


def test_csv_sliding_window_and_full(tmp_path):
    alpha = np.array([0.2, 0.3, 0.5])
    t0 = 1.6
    x0 = [30.0, 11.0, 0.2]
    # the CSV convention: s_ref(t) = s(t0) + v_ref (t - t0)
    s_ref0 = x0[0] - V_REF * t0
    X, _ = forward_nv_window(x0, t0, alpha, P, DT, 3, V_REF, s_ref0)
    t = t0 + DT * np.arange(4)
    f = tmp_path / "window.csv"
    ego = np.column_stack([X[:, 0] - 40.0, X[:, 1], np.zeros(4)])
    _write_csv(f, t, X, ego)
    out = impute_csv(f, DT, V_REF, 3)
    assert len(out["alpha_history"]) == 1 and out["status_history"] == ["UPDATED"]
    assert out["fit_status_history"] == ["ok"] and out["keepout_in_fit"] is True
    assert out["alpha_history"][0][0] == pytest.approx(t[-1])
    np.testing.assert_allclose(out["alpha_final"], alpha, atol=1e-3)

    X6, _ = forward_nv_window(x0, t0, alpha, P, DT, 6, V_REF, s_ref0)
    f6 = tmp_path / "full.csv"
    _write_csv(f6, t0 + DT * np.arange(7), X6)
    full = impute_csv(f6, DT, V_REF, "full")
    assert len(full["alpha_history"]) == 1
    np.testing.assert_allclose(full["alpha_final"], alpha, atol=1e-3)
    sliding = impute_csv(f6, DT, V_REF, 3)
    assert len(sliding["alpha_history"]) == 4
    assert all(len(row) == 4 for row in sliding["alpha_history"])


@pytest.mark.parametrize("text, window, match", [
    ("t,s,v\n0,0,12\n0.4,4.8,12\n", 1, "missing column"),
    ("t,s,v,a\n0,0,12,0\n0.4,x,12,0\n", 1, "not a number"),
    ("t,s,v,a\n0,0,12,0\n0.4,nan,12,0\n", 1, "not finite"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12,0\n0.9,9.6,12,0\n", 1, "uniform"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12,0\n0.4,4.8,12,0\n", 1, "increasing"),
    ("t,s,v,a\n0.8,0,12,0\n0.4,4.8,12,0\n", 1, "increasing"),
    ("t,s,v,a\n0,0,12,0\n", 1, "at least 2"),
    ("", 1, "empty"),
    ("t,s,v,a,ego_s\n0,0,12,0,1\n0.4,4.8,12,0,1\n", 1, "ego columns"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12\n", 1, "fields"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12,0\n", 3, "needs at least 4 rows"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12,0\n", "half", "window"),
    ("t,s,v,a\n0,0,12,0\n0.4,4.8,12,0\n", 0, "window"),
])
def test_malformed_csv_raises(tmp_path, text, window, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        impute_csv(f, DT, V_REF, window)


def test_missing_csv_file_raises(tmp_path):
    with pytest.raises(ValueError, match="not a readable regular file"):
        impute_csv(tmp_path / "nope.csv", DT, V_REF, 3)
    with pytest.raises(ValueError, match="not a readable regular file"):
        impute_csv(tmp_path, DT, V_REF, 3)  # a directory
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # would block a reader forever
    with pytest.raises(ValueError, match="not a readable regular file"):
        impute_csv(fifo, DT, V_REF, 3)
