"""The NV solve's shortcuts give the values of the direct computations to the last digit: the
memos of `stopping.stop_command` and `following.follow_margin`, the leader projection's one
`propagate` over all steps, and `following._lead_stop_time` stopping at its fixed point."""

import numpy as np

from aimpc_drake import following, stopping
from aimpc_drake.formulations.nv_qcqp import NvQcqp
from aimpc_drake.params import NvMpcParams, VehicleParams

VEH = VehicleParams()
DT = 0.4


def _states(n, seed):
    rng = np.random.default_rng(seed)
    v = np.concatenate([rng.uniform(0.0, 0.6, n // 2), rng.uniform(0.0, 30.0, n - n // 2)])
    a = rng.uniform(VEH.u_min_m_s2, max(VEH.b1_m_s2, VEH.b2_m_s2), n)
    return v, a


def test_stop_command_memo_holds_no_history(monkeypatch):
    v, a = _states(40, 1)
    direct = [stopping._stop_command_scalar(float(x), float(y), VEH, DT) for x, y in zip(v, a)]
    first = [stopping.stop_command(x, y, VEH, DT) for x, y in zip(v, a)]
    again = [stopping.stop_command(x, y, VEH, DT) for x, y in zip(v[::-1], a[::-1])][::-1]
    monkeypatch.setattr(stopping, "_STOP_COMMANDS", {})
    fresh = [stopping.stop_command(x, y, VEH, DT) for x, y in zip(v, a)]
    assert first == again == fresh == direct
    assert any(u > VEH.u_min_m_s2 for u in direct)   # some states near standstill bisect
    # 0.0 and -0.0 share a memo entry: the command does not depend on the sign of a zero.
    for x, y in ((0.0, -1.0), (0.3, 0.0), (0.0, 0.0)):
        assert (stopping._stop_command_scalar(-x if x == 0 else x, -y if y == 0 else y, VEH, DT)
                == stopping._stop_command_scalar(x, y, VEH, DT))


def test_follow_margin_memo_holds_no_history(monkeypatch):
    v, a = _states(12, 2)
    cases = [((0.0, vf, af), (8.0 + 3.0 * i, max(vf - 1.0, 0.0), -1.0))
             for i, (vf, af) in enumerate(zip(v, a))]
    direct = [following._follow_margin(xf, xl, VEH, DT, 7.0, DT, VEH.u_min_m_s2)
              for xf, xl in cases]
    first = [following.follow_margin(xf, xl, VEH, DT, 7.0, delay=DT) for xf, xl in cases]
    again = [following.follow_margin(np.array(xf), np.array(xl), VEH, DT, 7.0, delay=DT)
             for xf, xl in cases]
    monkeypatch.setattr(following, "_MARGINS", {})
    fresh = [following.follow_margin(xf, xl, VEH, DT, 7.0, delay=DT) for xf, xl in cases]
    assert first == again == fresh == direct
    # Another vehicle (an equal value, another object) is its own entry, with the same value.
    other = VehicleParams()
    assert following.follow_margin(*cases[0], other, DT, 7.0, delay=DT) == direct[0]
    assert following.follow_margin(*cases[0], VEH, DT, 6.0, delay=DT) != direct[0]


def test_lead_stop_time_fixed_point_exit_is_exact():
    def sixty_steps(v0, a0, u, tau):
        if v0 <= 0.0 and a0 <= 0.0:
            return 0.0
        hi = (v0 + max(a0 - u, 0.0) * tau) / -u + 1e-9
        lo = 0.0 if v0 > 0.0 else 1e-12
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            vm = v0 + u * mid + (a0 - u) * tau * (1.0 - np.exp(-mid / tau))
            lo, hi = (mid, hi) if vm > 0.0 else (lo, mid)
        return hi

    v, a = _states(60, 3)
    for x, y in list(zip(v, a)) + [(0.0, 0.5), (0.0, -1.0), (1e-9, 0.0)]:
        for u in (VEH.u_min_m_s2, -2.0):
            assert (following._lead_stop_time(float(x), float(y), u, VEH.tau_s)
                    == sixty_steps(float(x), float(y), u, VEH.tau_s))


def test_leader_projection_equals_step_by_step():
    nv = NvQcqp(VEH, NvMpcParams(), 20.0, q=(0.2, 0.3, 0.5), leader=True)
    assert nv.params.follow_safe
    rng = np.random.default_rng(4)
    leaders = [(50.0, 0.0, 0.0), (50.0, 0.0, -2.0), (50.0, 0.5, -3.0), (50.0, -0.1, 0.5),
               (12.0, 3.0, -6.0)]
    leaders += [(rng.uniform(0, 200), rng.uniform(0, 30), rng.uniform(-6, 2)) for _ in range(30)]
    T, dt, sp = nv.T, nv.dt, nv.follow_spacing_m
    times = dt + np.concatenate([[0.0], nv._follow_tail])
    nt = times.size
    for x in leaders:
        want = np.empty((T, nv._follow_F.shape[0]))
        s, v, a = x[0], max(x[1], 0.0), x[2]
        for i in range(T):
            t0 = i * dt
            if a < 0:
                t0 = min(t0, v / -a)
            proj = (s + v * t0 + 0.5 * a * t0**2, v + a * t0,
                    a if (a >= 0 or t0 < v / -a) else 0.0)
            B = following.lead_lowest_positions(proj, times, VEH) - sp
            rest = following.lead_lowest_positions(proj, [np.inf], VEH)[0]
            want[i, :nt] = B - nv._follow_const[:nt]
            want[i, nt:] = rest - sp - nv._follow_const[nt:]
        got = nv.leader_projection(np.array(x))
        assert got.tobytes() == want.tobytes(), x
