"""following.stop_positions computes every period's grid in one array operation; it must give
the same numbers, to the last digit, as propagating period by period."""

import math

import numpy as np

from aimpc_drake.following import SUB, stop_positions
from aimpc_drake.params import VehicleParams
from aimpc_drake.stopping import STOP_MAX_STEPS, propagate, stop_command


def _period_by_period(x, veh, dt, n_periods=STOP_MAX_STEPS):
    s, v, a = (float(z) for z in x)
    sub = (dt / SUB) * np.arange(1, SUB + 1)
    out = [np.array([s])]
    for _ in range(n_periods):
        if v <= 1e-6:
            out.append(np.full(SUB * (n_periods - len(out) + 1), s))
            break
        u = veh.u_min_m_s2
        e = math.exp(-dt / veh.tau_s)
        v_end = v + u * dt + (a - u) * veh.tau_s * (1.0 - e)
        if min(v_end, v_end + (u + (a - u) * e) * veh.tau_s) < 0.0:
            u = float(stop_command(v, a, veh, dt))
        ss, vv, aa = propagate(s, v, a, u, sub, veh.tau_s)
        out.append(ss)
        s, v, a = float(ss[-1]), float(vv[-1]), float(aa[-1])
    return np.concatenate(out)[: SUB * n_periods + 1]


def test_stop_positions_equal_period_by_period():
    veh, rng = VehicleParams(), np.random.default_rng(7)
    for _ in range(300):
        v = rng.choice([rng.uniform(0.0, 36.0), rng.uniform(0.0, 0.3), 0.0, 2e-6])
        x = (rng.uniform(-50.0, 50.0), v, rng.uniform(-7.0, 3.0))
        for dt, n in ((0.4, STOP_MAX_STEPS), (0.2, 7)):
            ref = _period_by_period(x, veh, dt, n)
            got = stop_positions(x, veh, dt, n)
            assert got.shape == ref.shape
            assert got.tobytes() == ref.tobytes(), (x, dt, n)
