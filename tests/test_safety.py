"""Safety by construction: bad first observations, ramp end, continuous-time spacing,
no reversing; the independent safety checks on dense logs."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from aimpc_drake.faults import FaultInjector
from aimpc_drake.safety_measures import min_speed_exact, safety_checks
from aimpc_drake.params import FaultParams, FaultSpec, load_scenario
from aimpc_drake.policy.references import first_reference
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.solvers.merge_bnb import StructuredMergeBnb
from aimpc_drake.systems.ego_controller import AimpcController
from tests.helpers import update1

METHODS = ("aimpc", "nonadaptive", "cv", "ca")
SC_B = load_scenario("B")
STEPS_B = int(round(SC_B.sim.duration_s / SC_B.dt_s))


def _seed_only_at(kind: str, k: int, rate: float = 0.1) -> int:
    """A seed whose ``kind`` schedule fires at step k and at no other step of scenario B."""
    for seed in range(100000):
        inj = FaultInjector(FaultParams({kind: FaultSpec(rate, seed)}), SC_B.dt_s)
        if [j for j in range(STEPS_B) if inj.fires(kind, j)] == [k]:
            return seed
    raise AssertionError("no seed found")


# ------------------------------------------------------------------ bad first observations
def test_first_reference_never_from_a_bad_observation():
    assert first_reference(None, np.array([np.nan, 1, 0]), 0.0, 12.0) is None
    assert first_reference(None, None, 0.4, 12.0) is None
    assert first_reference(None, np.array([10.0, 1, 0]), 0.8, 12.0) == pytest.approx(10 - 9.6)
    assert first_reference(3.0, np.array([10.0, 1, 0]), 0.8, 12.0) == 3.0


@pytest.fixture(scope="module")
def fault_free_b():
    return {m: run_closed_loop(SC_B, m, backend="bnb", hindrance=False) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind", ["obs_drop", "obs_hold"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_one_bad_observation_early_merges_like_fault_free(method, kind, k, fault_free_b):
    """One dropped (NaN) or held (stale) NV observation at step k = 0, 1 or 2 of scenario B:
    the run merges like the fault-free run (same side, merge time within 1 s), every later step
    is solved or uses the plan's prediction, and no step after the fault is a safe stop."""
    free = fault_free_b[method]
    sc = SC_B.replace(faults=FaultParams({kind: FaultSpec(0.1, _seed_only_at(kind, k))}))
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False)
    assert kind in r.steps[k].faults
    later = [s.status for s in r.steps[k + 1:]]
    assert all(st in ("optimal", "predicted_nv", "time_limit_incumbent") for st in later), later
    assert r.metrics.merged == free.metrics.merged
    if free.metrics.merged:
        assert r.metrics.merge_position == free.metrics.merge_position
        # A gap restarts aiMPC's estimation window (r + 1 consecutive samples): its estimate,
        # and with it the merge, may come up to (r + 1) dt later; a fault at step 0 (no plan
        # to predict from: one safe-stop step) shifts B's knife-edge merge ahead by 1.2 s for
        # the non-adaptive MPC too.
        slack = (sc.estimator.r + 1) * sc.dt_s
        assert abs(r.metrics.merge_time_s - free.metrics.merge_time_s) <= slack + 1e-9
    assert not r.metrics.collision and not r.metrics.ran_off_ramp


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("k", [0, 1, 2])
def test_nan_observation_early_leaves_no_nan_state(method, k):
    """A NaN NV observation (no fault schedule: the controller cannot know it is coming) at step
    k: the controller's reference positions are finite afterwards and the next step solves."""
    sc = SC_B
    ctrl = AimpcController.from_scenario(sc, method=method, backend="bnb")
    ctx = ctrl.CreateDefaultContext()
    x_ego = np.array([0.0, sc.initial.ego_v0_m_s, 0.0, 0.0, 0.0])
    nv_v = sc.nvs[0].v0_m_s
    sim = Simulator(ctrl, ctx)
    if method == "aimpc":
        ctrl.GetInputPort("alpha").FixValue(ctx, np.array([0.0, 1.0, 0.0]))
    dt = sc.dt_s
    for j in range(k + 2):
        t = j * dt
        x_e = x_ego + np.array([x_ego[1] * t, 0, 0, 0, 0])
        x_n = (np.full(3, np.nan) if j == k
               else np.array([sc.nvs[0].offset_m + nv_v * t, nv_v, 0.0]))
        ctrl.GetInputPort("ego_state").FixValue(ctx, x_e)
        ctrl.GetInputPort("nv_state").FixValue(ctx, x_n)
        sim.AdvanceTo(t + 1e-6)  # the update at t_j reads these inputs
    assert ctx.get_abstract_state(0).get_value().record.t == pytest.approx((k + 1) * dt)
    st = ctx.get_abstract_state(0).get_value()
    assert st.nv_s_ref0 is not None and math.isfinite(st.nv_s_ref0[0])
    assert math.isfinite(st.ego_s_ref0)
    assert st.record.status in ("optimal", "time_limit_incumbent"), st.record
    assert math.isfinite(st.record.cost)


# ------------------------------------------------------------------ closed-loop regressions
def _random_case(method, ev, nv, off, q):
    sc = load_scenario("A").replace(initial={"ego_v0_m_s": ev, "nv_v0_m_s": nv,
                                             "nv_offset_m": off}, nv_mpc={"q": q})
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False)
    return r, safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0])


@pytest.mark.parametrize("case", [
    # without the way-out rows: off the end at 13.5 m/s after 12 safe stops (aimpc), and at 15.4 m/s.
    ("aimpc", 23.42, 24.42, -1.73, (0.1808, 0.6275, 0.1917)),
    ("aimpc", 14.01, 21.99, -7.44, (0.0532, 0.9468, 0.0)),
    # without the continuous-time spacing: the bumpers 1.65 m overlapping between samples.
    ("cv", 5.16, 22.9, -11.52, (0.5728, 0.0, 0.4272)),
    ("aimpc", 22.45, 6.85, 8.36, (0.1158, 0.5283, 0.3559)),
    # without the no-reverse rows: v down to -0.21 m/s inside a period, every step optimal.
    ("nonadaptive", 11.94, 22.38, -11.77, (0.0, 1.0, 0.0)),
])
def test_random_cases_that_broke_an_unguarded_program_are_safe(case):
    r, chk = _random_case(*case)
    assert not chk["collision"] and not chk["ramp_overrun"]
    assert not chk["lane_band_intrusion"] and not chk["reversed"]
    assert chk["min_speed_m_s"] >= 0.0
    if chk["min_gap_m"] is not None:
        assert chk["min_gap_m"] > 0.0


# ------------------------------------------------------------------ independent checks
def test_safety_checks_flag_what_they_should():
    sc = load_scenario("A")
    L = sc.vehicle.length_m
    t = np.arange(0, 2.0001, 0.05)
    n = t.size
    ego = np.zeros((n, 5))
    ego[:, 1] = 10.0
    ego[:, 0] = 10.0 * t
    nv = np.column_stack([ego[:, 0] + L + 3.0, np.full(n, 10.0), np.zeros(n)])
    c = safety_checks(sc, t, ego, nv, np.zeros(n))
    assert c == {**c, "collision": False, "lane_band_intrusion": False, "ramp_overrun": False,
                 "reversed": False, "min_gap_m": None}
    # Entering the NV's lane band with the bumpers 1 m overlapping: intrusion, not a collision
    # (the bodies are laterally apart until l > 1 - W / lane width).
    ego2 = ego.copy()
    ego2[:, 3] = 0.3
    nv2 = nv.copy()
    nv2[:, 0] = ego[:, 0] + L - 1.0
    c = safety_checks(sc, t, ego2, nv2, np.zeros(n))
    assert c["lane_band_intrusion"] and not c["collision"]
    assert c["min_gap_m"] == pytest.approx(-1.0)
    ego2[:, 3] = 0.9
    assert safety_checks(sc, t, ego2, nv2, np.zeros(n))["collision"]
    # Past the ramp end in lane 0.
    ego3 = ego.copy()
    ego3[:, 0] += 80.0
    c = safety_checks(sc, t, ego3, nv, np.zeros(n))
    assert c["ramp_overrun"] and c["overrun_speed_m_s"] == pytest.approx(10.0)
    # Reversing inside an interval only: v = 0.02 at the samples, a < 0 < u.
    tau = sc.vehicle.tau_s
    ts = np.linspace(0, 0.4, 4001)
    v = 0.2 + 3.0 * ts + (-3.0 - 3.0) * tau * (1 - np.exp(-ts / tau))
    vmin = min_speed_exact(np.array([0.0, 0.4]), np.array([0.2, v[-1]]),
                           np.array([-3.0, 0.0]), np.array([3.0, 3.0]), tau)
    assert v[-1] > 0 and vmin < -0.05  # positive at both samples, negative inside
    assert vmin == pytest.approx(v.min(), abs=1e-6)


# ------------------------------------------------------------------ the rows themselves
def test_stop_rows_cover_the_stopping_distance_and_the_ramp_stop_keeps_the_limit():
    from aimpc_drake.policy.fallback import ramp_stop_command
    from aimpc_drake.stopping import (propagate, stop_command,
                                             stop_rows, stopping_distance)
    sc = load_scenario("A")
    veh, dt = sc.vehicle, sc.dt_s
    C, f, slack = stop_rows(veh, dt)
    assert np.all(C >= 0) and 0 < slack < 8.0
    rng = np.random.default_rng(3)
    v = rng.uniform(0, veh.v_max_m_s, 400)
    a = rng.uniform(veh.u_min_m_s2, veh.b2_m_s2, 400)
    D = stopping_distance(v, a, veh, dt)
    plane = (C[:, 0][:, None] * v + C[:, 1][:, None] * a + f[:, None]).max(axis=0)
    assert np.all(plane >= D)
    assert stopping_distance(20.0, 0.0, veh, dt) == pytest.approx(45.5, abs=0.1)
    # From any state whose stop ends before the limit, the ramp stop (held, re-decided every
    # period) ends before it too, never reverses, and brakes gently when far away.
    end = sc.road.ramp_end_m - veh.length_m / 2
    for v0 in (5.0, 12.0, 20.0, 25.0):
        s = end - stopping_distance(v0, 0.0, veh, dt) - 0.5
        x = np.array([s, v0, 0.0])
        for _ in range(40):
            u, kept = ramp_stop_command(*x, end, veh, dt)
            assert kept
            ts = np.linspace(0, dt, 81)
            assert propagate(*x, u, ts, veh.tau_s)[1].min() >= -1e-9
            x = np.array(propagate(*x, u, dt, veh.tau_s))
        assert x[0] <= end + 1e-6 and abs(x[1]) < 1e-3
    u, kept = ramp_stop_command(0.0, 12.0, 0.0, end, veh, dt)
    assert kept and -1.5 < u <= 0.0
    assert stop_command(20.0, 0.0, veh, dt) == veh.u_min_m_s2


def test_no_reverse_rows_are_sufficient():
    from aimpc_drake.formulations.joint_miqp import norev_breakpoints
    from aimpc_drake.stopping import propagate
    veh, dt = load_scenario("A").vehicle, 0.4
    phi, T = norev_breakpoints(veh.tau_s, dt)
    rng = np.random.default_rng(7)
    ts = np.linspace(0, dt, 801)
    n_ok = n_tight = 0
    for _ in range(4000):
        v, a, u = rng.uniform(0, 2), rng.uniform(-5, 4), rng.uniform(-5, 4)
        ends = v >= 0 and propagate(0, v, a, u, dt, veh.tau_s)[1] >= 0
        rows = np.all(v + a * veh.tau_s * phi + u * T >= 0)
        vt = propagate(0, v, a, u, ts, veh.tau_s)[1]
        if ends and rows:
            n_ok += 1
            assert vt.min() >= -1e-9
        elif ends and vt.min() >= 0:
            n_tight += 1  # conservative: safe but cut by the rows
    assert n_ok > 1000 and n_tight < 0.05 * n_ok


def _binding_instances():
    """States where the new rows decide the optimum (rows, state): the way out near the ramp
    end at speed, the lane band entered between samples beside a fast NV, no reversing while
    stopping just before the end; and two where the way out makes the program infeasible."""
    return [
        ("ramp_stop", dict(t0=0.0, x_ego=[40.0, 18.0, 0.0, 0.0, 0.0], x_nv=[-60.0, 10.0, 0.0],
                           ul_applied=0)),
        ("lane_band", dict(t0=0.0, x_ego=[0.0, 6.0, 0.0, 0.05, 0.2], x_nv=[-14.0, 22.0, 0.0],
                           ul_applied=1)),
        ("no_reverse", dict(t0=0.0, x_ego=[90.5, 1.5, -4.0, 0.0, 0.0],
                            x_nv=[-60.0, 10.0, 0.0], ul_applied=0)),
        ("ramp_stop", dict(t0=0.0, x_ego=[55.0, 16.0, 1.0, 0.1, 0.3], x_nv=[45.0, 12.0, 0.0],
                           ul_applied=1)),
    ]


def _program(mode):
    from aimpc_drake.formulations.joint_miqp import JointMiqp
    sc = load_scenario("A").replace(ego_mpc={"N": 4, "way_out_steps": 4})
    return JointMiqp.from_scenario(sc, mode)


def _enumerated(m, upd):
    from tests.solvers.test_merge_bnb import _FixedBinaryQp, _assignments

    from aimpc_drake.solvers import extract
    data = extract(m.prog)
    qp = _FixedBinaryQp(data)
    return data, min(qp.cost(bits) for bits in _assignments(m, data, upd))


@pytest.mark.parametrize("mode", ["joint", "cv"])
@pytest.mark.parametrize("which", range(4))
def test_structured_bnb_exact_with_the_safety_rows(mode, which):
    """Exhaustive enumeration (N = 4, every binary assignment the binary-only rows allow, each
    QP solved by Clarabel) against the structured bnb, with the way-out rows on every step."""
    m = _program(mode)
    upd = update1(m, **_binding_instances()[which][1], alpha=np.array([0.2, 0.5, 0.3]))
    _assert_bnb_is_the_enumerated_optimum(m, upd, tol=1e-5)


def _assert_bnb_is_the_enumerated_optimum(m, upd, tol):
    """The structured bnb's status and cost are those of the exhaustive enumeration."""
    from aimpc_drake.solvers import solve
    res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    assert "structured" in res.detail
    data, best = _enumerated(m, upd)
    if not np.isfinite(best):
        assert res.status == "infeasible"
        return
    assert res.status == "optimal", res.detail
    assert res.get_optimal_cost() == pytest.approx(best, rel=tol, abs=tol)
    assert data.max_violation(res.get_x_val()) <= 1e-6


@pytest.mark.parametrize("which", range(3))
def test_safety_rows_bind(which):
    """The instances are not vacuous: without that family of rows the optimum is lower."""
    from aimpc_drake.solvers import solve
    rows, inst = _binding_instances()[which]
    m = _program("cv")
    upd = update1(m, **inst)
    r1 = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
    assert r1.status == "optimal"
    ev = getattr(m, rows).evaluator()
    n = ev.num_constraints()
    ev.set_bounds(np.full(n, -np.inf), np.full(n, np.inf))
    _, relaxed = _enumerated(m, upd)
    assert relaxed < r1.get_optimal_cost() - 1e-4


def test_safe_stop_ahead_in_band_keeps_the_way_out():
    """Ahead of the NV with the body in its lane, the safe stop speeds away only if the ego is
    then clear of the acceleration lane before the ramp end; otherwise the verified ramp stop
    (a study run after a timed-out solve ran off the end at 24.7 m/s here)."""
    sc = load_scenario("A")
    c = AimpcController.from_scenario(sc, method="cv", backend="bnb")
    veh = sc.vehicle
    nv = np.array([20.0, 12.0, 0.0])
    u, lane = c._safe_command(np.array([30.0, 12.0, 0.0, 0.8, 0.0]), nv)
    assert u == pytest.approx(veh.u_max(12.0)) and lane == 1.0  # clear long before the end
    # Returning to lane 0 (l < 0.5) 28 m before the end at 14 m/s: never clear, so it stops.
    u, lane = c._safe_command(np.array([65.0, 14.0, 0.0, 0.3, 0.0]), np.array([50.0, 12.0, 0.0]))
    assert lane == 0.0 and u < 0.0
    from aimpc_drake.stopping import stopping_distance
    assert 65.0 + stopping_distance(14.0, 0.0, veh, sc.dt_s) <= c.miqp.s_end


@pytest.mark.parametrize("x_ego, x_nv", [
    # Sweep s0-951 at 3.2 s: the body in the NV's lane (l 0.38 > l_in), 8.5 m ahead of it, no
    # stop before the end left: returning (l < 0.5) and braking at u_min would be unsafe here.
    ([61.4368, 16.8032, -4.3835, 0.3764, 0.3857], [52.9341, 15.5449, 0.0554]),
    # Random study 514 at 2.8 s: l 0.23 <= l_in but moving left (entering), ahead of a slower NV.
    ([60.4878, 17.1222, -4.6172, 0.2304, 0.2956], [51.481, 13.8824, 1.9678]),
])
def test_safe_stop_ahead_commits_to_the_merge_when_that_clears_before_the_end(x_ego, x_nv):
    """Ahead of the NV (bodies apart), where speeding away loses the stop before the ramp end
    but a merge clears the acceleration lane before it: the safe stop commits to the merge (u_max, lane 1)
    instead of braking half in the NV's lane in front of it (the collision of sweep s0-951 and
    the lane-band intrusions of random-study scenarios 369 and 514)."""
    from aimpc_drake.stopping import propagate, stopping_distance
    sc = load_scenario("A")
    veh = sc.vehicle
    c = AimpcController.from_scenario(sc, method="aimpc", backend="bnb")
    x_ego, x_nv = np.array(x_ego), np.array(x_nv)
    s, v, a = x_ego[:3]
    # Speeding away fails here: one period at u_max loses the stop before the end (so a rule
    # without the commit would brake, in the NV's lane band, in front of the NV).
    s1, v1, a1 = propagate(s, v, a, veh.u_max(v), sc.dt_s, veh.tau_s)
    assert s1 + stopping_distance(float(v1), float(a1), veh, sc.dt_s) > c.miqp.s_stop
    u, lane = c._safe_command(x_ego, x_nv)
    assert lane == 1.0 and u == pytest.approx(veh.u_max(v))
    assert c.miqp.clear_before_end(*x_ego[:5], 1.0, u)
    # The same state with the NV's body beside the ego's (s - s_n < L): no commitment.
    beside = x_nv.copy()
    beside[0] = s - 0.5 * veh.length_m
    u, lane = c._safe_command(x_ego, beside)
    assert not (lane == 1.0 and u > 0.0)


@pytest.mark.parametrize("ev, nv, off, w", [
    (19.231, 7.2685, 15.7363, (0.0, 0.833333333333, 0.166666666667)),  # sweep s0-951: collision
    (23.45, 5.99, 24.04, (0.0, 0.5421, 0.4579)),                        # random study 514
])
def test_overtaking_a_slow_nv_near_the_ramp_end_is_safe(ev, nv, off, w):
    """Closed loops where a safe stop that brakes for the ramp end ahead of the NV collides
    (s0-951, bumper overlap -0.42 m at 5.6-6.0 s) or puts the ego's body in the NV's lane with
    the bumpers overlapping (514): no collision, no lane-band intrusion, no overrun, and the ego
    merges."""
    sc = load_scenario("A").replace(initial={"ego_v0_m_s": ev, "nv_v0_m_s": nv,
                                             "nv_offset_m": off}, nv_mpc={"q": w})
    r = run_closed_loop(sc, "aimpc", backend="bnb", hindrance=False, time_limit_s=600)
    chk = safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0])
    assert not chk["collision"] and not chk["lane_band_intrusion"]
    assert not chk["ramp_overrun"] and not chk["reversed"]
    assert chk["min_gap_m"] > 0.0
    assert r.metrics.merged


# ------------------------------------------------------------------ speed-dependent spacing
# Closing on an NV in its lane (behind, ahead) and entering its lane behind it: the time gap
# makes the rows bind in the joint mode (the cost rises), as checked in the binding test.
_TIME_GAP_INSTANCES = [
    dict(t0=0.0, x_ego=[10.0, 14.0, 0.0, 0.3, 0.5], x_nv=[25.0, 14.0, 0.0], ul_applied=1),
    dict(t0=0.0, x_ego=[0.0, 15.0, 0.0, 1.0, 0.0], x_nv=[30.0, 12.0, 0.0], ul_applied=1),
    dict(t0=0.0, x_ego=[40.0, 14.0, 0.0, 1.0, 0.0], x_nv=[10.0, 17.0, 0.0], ul_applied=1),
    dict(t0=0.0, x_ego=[0.0, 15.0, 0.0, 0.2, 0.5], x_nv=[30.0, 12.0, 0.0], ul_applied=1),
]


def _time_gap_program(mode, T, N=4):
    from aimpc_drake.formulations.joint_miqp import JointMiqp
    sc = load_scenario("A").replace(ego_mpc={"N": N, "way_out_steps": N, "time_gap_s": T})
    return JointMiqp.from_scenario(sc, mode)


@pytest.mark.parametrize("T", [0.3, 1.0])
@pytest.mark.parametrize("mode", ["joint", "cv"])
@pytest.mark.parametrize("which", range(len(_TIME_GAP_INSTANCES)))
def test_structured_bnb_exact_with_a_time_gap(T, mode, which):
    """The time-gap rows (follower speed on each side's family) keep the structured search
    exact: enumeration of every binary assignment (N = 4, Clarabel per QP) agrees."""
    m = _time_gap_program(mode, T)
    upd = update1(m, **_TIME_GAP_INSTANCES[which], alpha=np.array([0.2, 0.5, 0.3]))
    _assert_bnb_is_the_enumerated_optimum(m, upd, tol=1e-6)


@pytest.mark.parametrize("which, T", [(0, 0.3), (1, 1.0), (3, 1.0)])
def test_time_gap_binds_and_holds_in_the_plan(which, T):
    """In the plan, wherever the ego is in the NV's lane (mu = 1), the bumper gap is at least
    gap + T x the follower's speed; without the time gap the optimum breaks that (the rows
    are not vacuous) and costs less."""
    from aimpc_drake.solvers import solve
    inst = _TIME_GAP_INSTANCES[which]

    def plan(T_):
        m = _time_gap_program("joint", T_)
        upd = update1(m, **inst, alpha=np.array([0.2, 0.5, 0.3]))
        res = solve(m.prog, backend="bnb", structured=StructuredMergeBnb(m).bound(upd))
        assert res.status == "optimal", res.detail
        return m, m.unpack(res.get_x_val(), 0.0), res.get_optimal_cost()

    def worst(m, p):
        xe, xn = p.ego_states[1:], p.nv_states[0, 1:]
        ahead = xe[:, 0] > xn[:, 0]
        bumper = np.abs(xe[:, 0] - xn[:, 0]) - m.vehicle.length_m
        need = m.p.gap_m + T * np.where(ahead, xn[:, 1], xe[:, 1])
        return float(np.min(np.where(p.mu > 0.5, bumper - need, np.inf)))

    m, p, cost = plan(T)
    assert worst(m, p) >= -1e-6
    m0, p0, cost0 = plan(0.0)
    assert worst(m0, p0) < -1e-3
    assert cost0 < cost - 1e-4


def test_zero_time_gap_is_the_paper_program():
    """time_gap_s = 0 builds exactly today's program (same variables, same matrices)."""
    from aimpc_drake.formulations.joint_miqp import JointMiqp
    from aimpc_drake.solvers import extract
    sc = load_scenario("A")
    inst = _TIME_GAP_INSTANCES[1]
    a = JointMiqp.from_scenario(sc, "joint")
    b, c = (JointMiqp.from_scenario(sc, "joint", ego_mpc=s.ego_mpc)
            for s in (sc.replace(ego_mpc={"time_gap_s": T}) for T in (0.0, 0.5)))
    for m in (a, b, c):
        update1(m, **inst, alpha=np.array([0.2, 0.5, 0.3]))
    da, db, dc = (extract(m.prog) for m in (a, b, c))
    assert (da.A != db.A).nnz == 0 and np.array_equal(da.l, db.l) and np.array_equal(da.u, db.u)
    assert dc.A.nnz == da.A.nnz + 2 * sc.ego_mpc.N  # one speed coefficient per collision row


def test_stop_command_never_reverses_between_grid_points():
    """Near standstill with a < 0, the hard stop's held command u > 0 has its speed minimum
    inside the period (where a(t) = 0).  A 41-point grid misses it: at the state of random-study
    scenario 1783 (CA) at 6.8 s a grid-checked command lets v reach -4.9e-6 m/s."""
    from aimpc_drake import stopping as fallback
    from aimpc_drake.stopping import propagate, stop_command
    sc = load_scenario("A")
    veh, dt = sc.vehicle, sc.dt_s
    rng = np.random.default_rng(3)
    states = [(0.00460366, -0.16317099)] + [(rng.uniform(0, 0.5), rng.uniform(-5, 0))
                                            for _ in range(200)]
    t = np.linspace(0.0, dt, 40001)
    checked = 0
    for v0, a0 in states:
        if propagate(0.0, v0, a0, veh.u_max(v0), t, veh.tau_s)[1].min() < 0.0:
            continue  # reverses whatever it does (v + a tau < 0 already): not a stop's task
        checked += 1
        u = stop_command(v0, a0, veh, dt)
        dense = propagate(0.0, v0, a0, u, t, veh.tau_s)[1].min()
        assert dense >= -1e-10, (v0, a0, u, dense)
        assert fallback.min_speed_in_period(v0, a0, u, dt, veh.tau_s) == pytest.approx(
            dense, abs=1e-9)
    assert checked > 50


@pytest.mark.parametrize("method, ev, nv, off, w", [
    ("ca", 23.79, 24.61, 2.63, (0.8904, 0.0967, 0.0129)),
])
def test_planned_standstill_is_not_realised_as_reversing(method, ev, nv, off, w):
    """A random-study run (1783) that brakes to a standstill at the ramp end: at Drake's
    default integrator accuracy a planned stop is realised at v = -2e-6 m/s, and a safe-stop
    command checked on a grid of points reaches -4.9e-6 m/s (flagged as reversing); here
    v >= -1e-8 m/s."""
    sc = load_scenario("A").replace(initial={"ego_v0_m_s": ev, "nv_v0_m_s": nv,
                                             "nv_offset_m": off}, nv_mpc={"q": w})
    r = run_closed_loop(sc, method, backend="bnb", hindrance=False, time_limit_s=600)
    chk = safety_checks(sc, r.t, r.ego, r.nv[0], r.command[:, 0])
    assert chk["min_speed_m_s"] < 0.05  # the ego does come to a standstill
    assert chk["min_speed_m_s"] >= -1e-8 and not chk["reversed"]


def test_safe_stop_merged_ahead_speeds_away_past_the_ramp_end():
    """Merged (body in the main lane) ahead of a faster NV near the ramp end: braking for the
    ramp end it no longer needs would let the NV rear-end the ego (time-gap study, scenario 7
    at time_gap_s = 0.3), so the safe stop speeds away."""
    sc = load_scenario("A")
    c = AimpcController.from_scenario(sc, method="nonadaptive", backend="bnb")
    x_ego = np.array([92.54, 17.50, 0.06, 0.98, 0.0])
    u, lane = c._safe_command(x_ego, np.array([76.54, 22.51, 0.5]))
    assert lane == 1.0 and u == pytest.approx(sc.vehicle.u_max(17.5))



def test_stop_command_for_one_state_is_the_array_form_to_the_last_digit():
    """The scalar path of stop_command (one state) returns exactly what the array form does,
    near standstill (the bisection and the interior speed minimum) and far from it."""
    from aimpc_drake.stopping import stop_command
    veh, dt = load_scenario("A").vehicle, 0.4
    rng = np.random.default_rng(5)
    v = np.concatenate([rng.uniform(-0.2, 2.5, 300), rng.uniform(0, veh.v_max_m_s, 100),
                        [0.0, 0.0, 1e-7, np.nan]])
    a = np.concatenate([rng.uniform(veh.u_min_m_s2, veh.b2_m_s2, 400), [0.0, -2.0, 1.0, 0.0]])
    one = np.array([stop_command(float(vi), float(ai), veh, dt) for vi, ai in zip(v, a)])
    arr = stop_command(v, a, veh, dt)
    assert np.array_equal(one, arr)
    assert np.sum((one > veh.u_min_m_s2) & np.isfinite(v)) > 50   # the bisection ran
