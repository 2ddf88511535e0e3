"""The receding fit's model of an NV that softens its keep-out (its hard QCQP infeasible): the
softened problem as the NV's own QCQP solves it, and the identification delay of a switch."""

from __future__ import annotations

import numpy as np
import pytest

from aimpc_drake.formulations.imputation import impute_receding, nv_mpc_first_input
from aimpc_drake.formulations.nv_qcqp import NvQcqp
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import NvMpcParams, VehicleParams, load_scenario
from aimpc_drake.tracking import identification_delay

P = VehicleParams()
DT = 0.4
V_REF = 16.0
M = DiscreteModels.build(P, DT)


def _inside(rng):
    """An NV state and an ego inside its keep-out (beside it, in its lane band)."""
    x0 = np.array([rng.uniform(-5, 5), rng.uniform(8, 16), rng.uniform(-1, 1)])
    ego = np.array([x0[0] + rng.uniform(-6, 6), rng.uniform(8, 16), 0.0,
                    rng.uniform(0.8, 1.0), rng.uniform(-0.1, 0.1)])
    return x0, ego


@pytest.mark.parametrize("q", [(0.2, 0.3, 0.5), (1.0, 0.0, 0.0), (0.0, 0.5, 0.5)])
def test_soft_model_is_the_nvs_softened_qcqp(q):
    """Where no keep-out side is feasible, the model's command is the NV QCQP's softened one
    (from the same guesses); the hard model has none."""
    rng = np.random.default_rng(11)
    qcqp = NvQcqp(P, NvMpcParams(), V_REF, q=q)
    soft = 0
    for _ in range(8):
        x0, ego = _inside(rng)
        t0 = rng.uniform(0, 4)
        hard = nv_mpc_first_input(x0, t0, q, P, DT, 3, V_REF, 0.0, ego)
        u = nv_mpc_first_input(x0, t0, q, P, DT, 3, V_REF, 0.0, ego, soft_keepout=True)
        sol = qcqp.solve(x0, t0, ego, u_guess=qcqp._policy_guess(x0, "brake"))
        if sol.status != "soft_keepout":
            assert abs(u - hard) < 1e-12    # a hard-feasible step: the soft flag changes nothing
            continue
        soft += 1
        assert np.isnan(hard)
        assert abs(u - sol.u0) < 1e-6
    assert soft >= 3


def test_receding_fit_uses_softened_steps():
    """A window the NV drove with its softened keep-out: without the soft model no step is
    usable (the fit fails); with it every step is, and the true weights reproduce them."""
    q = (0.2, 0.3, 0.5)
    x = np.array([0.0, 12.0, 0.0])
    ego = np.array([2.0, 12.0, 0.0, 0.95, 0.0])
    xs, egos = [x], []
    for k in range(3):
        egos.append(ego.copy())
        u = nv_mpc_first_input(xs[-1], k * DT, q, P, DT, 3, V_REF, 0.0, ego,
                               soft_keepout=True)
        assert np.isnan(nv_mpc_first_input(xs[-1], k * DT, q, P, DT, 3, V_REF, 0.0, ego))
        xs.append(M.Ad_nv @ xs[-1] + M.Bd_nv[:, 0] * u)
        ego = ego + DT * np.array([ego[1], 0.0, 0.0, 0.0, 0.0])
    egos.append(ego)
    X, E, t = np.array(xs), np.array(egos), DT * np.arange(4)
    assert impute_receding(X, t, P, DT, V_REF, 0.0, E, grid=5).status == "failed"
    fit = impute_receding(X, t, P, DT, V_REF, 0.0, E, grid=5, soft_keepout=True)
    assert fit.steps == 3 and fit.status in ("ok", "degenerate")
    assert fit.rms_u < 1e-6


def _obs(q, x0, n, sc):
    """n + 1 samples of NV 1 of ``sc`` driven by the model with weights q, the ego far away
    in its lane (no keep-out)."""
    spec = sc.nvs[0]
    xs = [np.asarray(x0, float)]
    ego = np.array([-80.0, 10.0, 0.0, 0.0, 0.0])
    egos = []
    for k in range(n + 1):
        egos.append(ego + k * DT * np.array([ego[1], 0, 0, 0, 0]))
    for k in range(n):
        u = nv_mpc_first_input(xs[-1], k * DT, q, sc.vehicle, DT, sc.nv_mpc.T, spec.v_ref,
                               float(x0[0]), egos[k], nv_lane=spec.lane)
        xs.append(M.Ad_nv @ xs[-1] + M.Bd_nv[:, 0] * u)
    return DT * np.arange(n + 1), np.array(xs), np.array(egos)


def test_identification_delay():
    """Commands off the bounds identify two free weights in two steps; a run of full braking
    (every weight brakes at u_min) identifies nothing."""
    sc = load_scenario("A")
    assert sc.dt_s == DT
    v = sc.nvs[0].v_ref
    q = (0.2, 0.3, 0.5)
    t, X, E = _obs(q, [0.0, v - 1.0, 0.0], 6, sc)
    out = identification_delay(sc, 0, t, X, E, 0.0, q)
    assert out["counted"] >= 1 and out["delay_s"] is not None and out["delay_s"] <= 0.8 + 1e-9
    assert all(a >= b for a, b in zip(out["radius"], out["radius"][1:]))
    # an NV far ahead of its schedule and fast: every weight brakes at u_min
    q = (1.0, 0.0, 0.0)
    t, X, E = _obs(q, [60.0, v + 8.0, 0.0], 3, sc)
    assert np.allclose([(X[j + 1, 2] - M.Ad_nv[2, 2] * X[j, 2]) / M.Bd_nv[2, 0]
                        for j in range(3)], P.u_min_m_s2)
    out = identification_delay(sc, 0, t, X, E, 0.0, q)
    assert out["counted"] == 3 and out["delay_s"] is None and out["radius"][-1] > 0.5
