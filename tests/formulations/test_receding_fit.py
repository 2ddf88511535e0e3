"""The receding-horizon inverse problem: each observed command is the first input of
the NV's horizon-T MPC from that step's state.  Exact receding-horizon data give back the
weights to round-off; the paper's open-loop window fit does not."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.formulations.imputation import (impute_receding, impute_weights,
                                                 nv_mpc_first_input)
from aimpc_drake.formulations.nv_qcqp import NvQcqp
from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import NvMpcParams, VehicleParams

P = VehicleParams()
DT = 0.4
V_REF = 16.0
M = DiscreteModels.build(P, DT)


def _closed_loop(alpha, x0, n, ego0=None, T=3):
    """The NV driven by its own receding-horizon MPC (nv_mpc_first_input) for n steps; an ego
    at constant speed and lateral rate."""
    xs, egos = [np.asarray(x0, float)], []
    ego = None if ego0 is None else np.asarray(ego0, float)
    for k in range(n):
        if ego is not None:
            egos.append(ego.copy())
        u = nv_mpc_first_input(xs[-1], k * DT, alpha, P, DT, T, V_REF, 0.0, ego)
        xs.append(M.Ad_nv @ xs[-1] + M.Bd_nv[:, 0] * u)
        if ego is not None:
            ego = ego + DT * np.array([ego[1], 0.0, 0.0, ego[4], 0.0])
    if ego is not None:
        egos.append(ego)
    return np.array(xs), (None if ego is None else np.array(egos))


@pytest.mark.parametrize("q", [(0.2, 0.3, 0.5), (0.5, 0.3, 0.2), (0.1, 0.6, 0.3)])
def test_nv_mpc_first_input_is_the_simulated_nvs_command(q):
    """The model the receding fit inverts is the simulated NV's QCQP (SNOPT, 1e-9)."""
    rng = np.random.default_rng(3)
    qcqp = NvQcqp(P, NvMpcParams(), V_REF, q=q)
    worst = 0.0
    for _ in range(12):
        x0 = np.array([rng.uniform(-5, 5), rng.uniform(6, 16), rng.uniform(-1, 1)])
        lane = rng.choice([0.0, 1.0])
        ego = np.array([x0[0] + rng.choice([-1, 1]) * rng.uniform(13, 20), rng.uniform(8, 14),
                        0.0, lane, 0.0])
        t0 = rng.uniform(0, 4)
        sol = qcqp.solve(x0, t0, ego)
        if sol.status != "optimal":
            continue
        u = nv_mpc_first_input(x0, t0, q, P, DT, 3, V_REF, 0.0, ego)
        worst = max(worst, abs(u - sol.u0))
    assert worst < 1e-5


@pytest.mark.parametrize("q", [(0.0, 0.5, 0.5), (0.2, 0.3, 0.5), (0.5, 0.3, 0.2)])
def test_receding_fit_recovers_weights_from_exact_closed_loop_data(q):
    X, _ = _closed_loop(q, [0.0, 10.0, 0.0], 10)
    t = DT * np.arange(11)
    fit = impute_receding(X, t, P, DT, V_REF, 0.0)
    assert fit.status == "ok" and fit.steps == 10
    assert np.max(np.abs(fit.alpha - np.asarray(q))) < 1e-7
    assert fit.rms_u < 1e-12
    # The paper's fit treats the same path as ONE open-loop optimum over the window: wrong.
    win = impute_weights(X, t, P, DT, V_REF, 0.0)
    assert np.max(np.abs(win.alpha - np.asarray(q))) > 0.02   # 1e5 times the receding error
    assert win.high_residual


def test_receding_fit_with_the_keepout_binding():
    # A slower ego merging into the NV's lane ahead of it: the NV's keep-out shapes its path.
    q = (0.0, 0.5, 0.5)
    X, E = _closed_loop(q, [0.0, 12.0, 0.0], 8, ego0=[15.0, 10.0, 0.0, 0.4, 0.3])
    t = DT * np.arange(9)
    free, _ = _closed_loop(q, [0.0, 12.0, 0.0], 8)
    assert np.max(np.abs(X[:, 0] - free[:, 0])) > 0.5     # the keep-out changed the motion
    fit = impute_receding(X, t, P, DT, V_REF, 0.0, E)
    assert fit.status == "ok"
    assert np.max(np.abs(fit.alpha - np.asarray(q))) < 1e-7
    blind = impute_receding(X, t, P, DT, V_REF, 0.0)       # the ego ignored
    assert blind.rms_u > 1e3 * max(fit.rms_u, 1e-12)


def test_receding_fit_short_window_and_bad_input():
    q = (0.2, 0.3, 0.5)
    X, _ = _closed_loop(q, [0.0, 10.0, 0.0], 3)
    t = DT * np.arange(4)
    fit = impute_receding(X, t, P, DT, V_REF, 0.0, grid=10)
    assert fit.status == "ok" and np.max(np.abs(fit.alpha - np.asarray(q))) < 1e-7
    with pytest.raises(ValueError, match="ego_states"):
        impute_receding(X, t, P, DT, V_REF, 0.0, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="T ="):
        impute_receding(X, t, P, DT, V_REF, 0.0, T=0)


def test_impute_cli_receding_fit(tmp_path, capsys):
    q = (0.0, 0.5, 0.5)
    X, _ = _closed_loop(q, [0.0, 10.0, 0.0], 8)
    t = DT * np.arange(9)
    path = tmp_path / "nv.csv"
    path.write_text("t,s,v,a\n" + "\n".join(f"{ti:.17g},{x[0]:.17g},{x[1]:.17g},{x[2]:.17g}"
                                            for ti, x in zip(t, X)) + "\n")
    out = {}
    for fit in ("receding", "window"):
        assert main(["impute", str(path), "--dt", "0.4", "--v-ref", "16", "--window", "full",
                     "--fit", fit, "--json"]) == 0
        out[fit] = np.array(json.loads(capsys.readouterr().out)["alpha_final"])
    assert np.max(np.abs(out["receding"] - q)) < 1e-7
    assert np.max(np.abs(out["window"] - q)) > 0.02
