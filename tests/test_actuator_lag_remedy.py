"""``ego_mpc.actuator_lag_s``: the controller's stops, way-out bound and standstill command for an
ego whose u_a passes through a first-order lag (``aimpc_drake.actuator_lag``)."""

import numpy as np
import pytest
from scipy.linalg import expm

from aimpc_drake import actuator_lag as L
from aimpc_drake import stopping
from aimpc_drake.diagram import check_loop
from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.models import ego_lagged_continuous
from aimpc_drake.params import EgoMpcParams, VehicleParams, load_scenario
from aimpc_drake.policy.fallback import ramp_stop_command

VEH = VehicleParams()
DT = 0.4
LAM = 0.4


@pytest.mark.parametrize("lam", [0.2, VEH.tau_s, 0.4])
def test_closed_form_is_the_lagged_plant(lam):
    """propagate = the matrix exponential of the plant's lagged model (models.py), the double
    root lam = tau included."""
    A, B = ego_lagged_continuous(VEH, lam)
    M = np.zeros((8, 8))
    M[:6, :6], M[:6, 6:] = A, B
    x0, u = np.array([3.0, 10.0, 1.0, 0.0, 0.0, -2.0]), np.array([-3.0, 0.0])
    E = expm(M * 0.37)
    x = E[:6, :6] @ x0 + E[:6, 6:] @ u
    got = L.propagate(3.0, 10.0, 1.0, -2.0, -3.0, 0.37, VEH.tau_s, lam)
    assert np.allclose(got, x[[0, 1, 2, 5]], atol=1e-9)


def _closed_loop(rule, s_end, x0, periods=14):
    """The lagged plant (lag LAM) under ``rule(s, v, a, w)`` each period: (largest s - s_end,
    smallest speed inside any period, exact)."""
    s, v, a, w = x0
    s_max, v_min = -np.inf, np.inf
    for _ in range(periods):
        u = rule(s, v, a, w)
        v_min = min(v_min, float(L.min_speed(v, a, w, u, DT, VEH.tau_s, LAM)))
        s, v, a, w = (float(x) for x in L.propagate(s, v, a, w, u, DT, VEH.tau_s, LAM))
        s_max = max(s_max, s)
    return s_max - s_end, v_min


def test_lag_free_ramp_stop_overruns_the_lagged_car_and_the_lagged_rule_does_not():
    """18 m/s, accelerating (a = 1.3, actuator at 1.2 m/s^2), the end 0.5 m beyond the lagged
    car's stopping distance: the model's rule says its gentle stop ends in time, and on the
    lagged car it runs past the end and then reverses; the lagged rule stops before the end
    without reversing."""
    x0 = (0.0, 18.0, 1.3, 1.2)
    s_end = L.stopping_distance(18.0, 1.3, 1.2, VEH, DT, LAM) + 0.5
    assert ramp_stop_command(0.0, 18.0, 1.3, s_end, VEH, DT)[1]   # "kept" for the model
    over, vmin = _closed_loop(lambda s, v, a, w: ramp_stop_command(s, v, a, s_end, VEH, DT)[0],
                              s_end, x0, periods=30)
    assert over > 1.0 and vmin < -0.5
    over, vmin = _closed_loop(
        lambda s, v, a, w: ramp_stop_command(s, v, a, s_end, VEH, DT, LAM, w)[0], s_end, x0)
    assert over <= 0.0 and vmin >= 0.0


def test_lagged_standstill_command_does_not_reverse():
    """2.6 m/s at full braking (the actuator at u_min): the model's exact stop at v = 0 rolls
    the lagged car backwards; the lagged stop command and the guard (no_reverse) do not."""
    x0 = (0.0, 2.6, -5.0, -5.0)
    _, vmin = _closed_loop(lambda s, v, a, w: stopping.stop_command(v, a, VEH, DT), 0.0, x0)
    assert vmin < -0.3
    _, vmin = _closed_loop(lambda s, v, a, w: L.stop_command(v, a, w, VEH, DT, LAM), 0.0, x0)
    assert vmin >= 0.0
    _, vmin = _closed_loop(lambda s, v, a, w: L.no_reverse(
        v, a, w, stopping.stop_command(v, a, VEH, DT), VEH, DT, LAM), 0.0, x0)
    assert vmin >= 0.0


def test_stop_end_is_non_decreasing_in_the_first_command():
    """What the first-command bound rests on (docs/safety.md, section 1b): s(dt) + D(x(dt)) is
    non-decreasing in u0 over the commands that keep v >= 0 (the only ones applied: the guard
    no_reverse raises the others), at random states."""
    rng = np.random.default_rng(7)
    for _ in range(8):
        v, a, w = rng.uniform(0, 30), rng.uniform(-5, 3), rng.uniform(-5, 3)
        ug = np.linspace(VEH.u_min_m_s2, VEH.u_max(v), 15)
        s1, v1, a1, w1 = L.propagate(0.0, v, a, w, ug, DT, VEH.tau_s, LAM)
        F = s1 + L.stopping_distance(np.maximum(v1, 0.0), a1, w1, VEH, DT, LAM)
        fwd = L.keeps(v, a, w, ug, DT, VEH.tau_s, LAM)
        assert np.all(np.diff(F[fwd]) >= -1e-9)


def _miqp(lag):
    return JointMiqp.from_scenario(load_scenario("A").replace(ego_mpc={"actuator_lag_s": lag}))


def test_first_command_bound_rows_admit_exactly_the_commands_that_keep_the_way_out():
    """Near the end, accelerating: the step-1 way-out rows admit u0 <= u*, and after u* the
    lagged car's stop ends before s_stop; a slightly larger u0 breaks a row.  Without the
    actuator state, or with the lag 0, the rows are the model's."""
    m = _miqp(LAM)
    s_stop = m.s_stop
    x = np.array([s_stop - 55.0, 18.0, 1.3, 0.0, 0.0])
    base = m.stop_ub()[:m.n_stop].copy()
    m._first_command_rows(x, 1.2)
    u_star = L.first_command_bound(*x[:3], 1.2, s_stop, VEH, DT, LAM)
    assert VEH.u_min_m_s2 < u_star < VEH.u_max(18.0)
    assert L.stop_end(*x[:3], 1.2, u_star, VEH, DT, LAM) <= s_stop
    ub = m.stop_ub()[:m.n_stop]
    assert np.all(ub <= base)

    def rows(u):
        s1, v1, a1 = stopping.propagate(*x[:3], u, DT, VEH.tau_s)
        return s1 + m.stop_C[:, 0] * v1 + m.stop_C[:, 1] * a1

    assert np.all(rows(u_star) <= ub + 1e-9)
    assert np.any(rows(u_star + 0.05) > ub)
    m._first_command_rows(x, None)
    assert np.array_equal(m.stop_ub()[:m.n_stop], base)
    m0 = _miqp(0.0)
    m0._first_command_rows(x, 1.2)
    assert m0._stop_ub_first is None


@pytest.mark.slow
def test_a_study_run_that_overran_with_the_lag_stops_in_time_with_the_remedy():
    """Random-study scenario 83 at sim.ego_actuator_lag_s = 0.4 s ran off the ramp end at
    6.4 m/s with the model's rule; with ego_mpc.actuator_lag_s = 0.4 no check fails."""
    from aimpc_drake.safety_measures import safety_checks
    from aimpc_drake.simulate import run_closed_loop
    base = load_scenario("A")
    scen = base.replace(initial={"ego_v0_m_s": 8.04, "nv_v0_m_s": 21.27, "nv_offset_m": -18.69},
                        nv_mpc={"q": (1.0, 0.0, 0.0)}, ego_mpc={"actuator_lag_s": LAM},
                        sim={"ego_actuator_lag_s": LAM})
    r = run_closed_loop(scen, "aimpc", backend="bnb", hindrance=False, time_limit_s=5.0)
    chk = safety_checks(scen, r.t, r.ego, r.nv[0], r.command[:, 0])
    assert not (chk["ramp_overrun"] or chk["reversed"] or chk["collision"]
                or chk["lane_band_intrusion"])


def test_default_is_the_model_and_bad_values_are_refused():
    """Default 0: every function is the lag-free one, the rows the model's; a lag below the
    smallest admissible is one line; method contingency refuses a lag."""
    assert EgoMpcParams().actuator_lag_s == 0.0
    assert L.stop_command(0.7, -2.0, 3.0, VEH, DT, 0.0) == stopping.stop_command(0.7, -2.0, VEH,
                                                                                 DT)
    assert L.stopping_distance(12.0, 1.0, -4.0, VEH, DT, 0.0) == stopping.stopping_distance(
        12.0, 1.0, VEH, DT)
    with pytest.raises(ValueError, match="ego_mpc.actuator_lag_s"):
        EgoMpcParams(actuator_lag_s=0.001)
    sc = load_scenario("A").replace(ego_mpc={"actuator_lag_s": 0.3})
    with pytest.raises(ValueError, match="contingency"):
        check_loop(sc, "contingency")
    check_loop(sc, "aimpc")
