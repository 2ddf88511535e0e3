"""Surrogate safety measures (aimpc_drake.safety_measures) on hand-built logs with known answers."""

import numpy as np
import pytest

from aimpc_drake.params import load_scenario
from aimpc_drake.safety_measures import safety_measures

A = load_scenario("A")


def _logs(ego_s, ego_v, nv_s, nv_v, t_lane=1.0, T=5.0):
    t = np.round(np.arange(0, T + 1e-9, 0.05), 10)
    ego = np.zeros((t.size, 5))
    ego[:, 0], ego[:, 1] = ego_s(t), ego_v
    ego[:, 3] = np.where(t >= t_lane, 1.0, 0.0)
    nv = np.zeros((t.size, 3))
    nv[:, 0], nv[:, 1] = nv_s(t), nv_v
    return t, ego, nv


def test_safety_measures_ego_ahead_of_a_faster_nv():
    # Ego 10 m/s starts 20 m ahead of a 12 m/s NV and is in its lane from t = 1 s.  Gap
    # g(t) = 15.5 - 2 t, closing at 2 m/s: smallest at t = 5 s (5.5 m).
    t, ego, nv = _logs(lambda t: 20 + 10 * t, 10.0, lambda t: 12 * t, 12.0)
    sm = safety_measures(A, t, ego, nv)
    assert sm.lane_entry_time_s == pytest.approx(1.0)
    assert sm.min_ttc_s == pytest.approx(5.5 / 2)
    assert sm.min_time_headway_s == pytest.approx(5.5 / 12)
    assert sm.max_drac_m_s2 == pytest.approx(2.0 ** 2 / (2 * 5.5))
    # The NV's front reaches the ego's rear position at entry (27.75 m) at t = 2.125 s.
    assert sm.pet_s == pytest.approx(1.125, abs=1e-9)
    assert sm.ramp_margin_m == pytest.approx(A.road.ramp_end_m - (30 + 2.25))
    # Counted by the ego's centre instead (SUMO's lane assignment) it starts at the same step.
    assert safety_measures(A, t, ego, nv, in_lane_above=0.5).min_ttc_s == sm.min_ttc_s


def test_safety_measures_ego_behind_and_never_in_lane():
    # Ego 10 m/s behind a slower NV (8 m/s) ahead of it: the ego closes in.
    t, ego, nv = _logs(lambda t: -20 + 10 * t, 10.0, lambda t: -10 + 8 * t, 8.0, T=2.0)
    sm = safety_measures(A, t, ego, nv)
    # Gap 10 - 4.5 - 2 t closes at 2 m/s: TTC min at t = 2 s: 1.5 / 2.
    assert sm.min_ttc_s == pytest.approx(1.5 / 2)
    assert sm.min_time_headway_s == pytest.approx(1.5 / 10)
    # The NV's rear passed the ego's front position at entry (-7.75 m) at t = 0.5625 s.
    assert sm.pet_s == pytest.approx(1.0 - 0.5625, abs=1e-9)
    # A faster NV ahead: never closing; no TTC, DRAC 0.
    t, ego, nv = _logs(lambda t: -20 + 10 * t, 10.0, lambda t: 12 * t, 12.0)
    sm = safety_measures(A, t, ego, nv)
    assert sm.min_ttc_s is None and sm.max_drac_m_s2 == 0.0
    # Never in the NV's lane: nothing applies but the ramp margin (never cleared: None).
    t, ego, nv = _logs(lambda t: 10 * t, 10.0, lambda t: 12 * t, 12.0, t_lane=99.0)
    sm = safety_measures(A, t, ego, nv)
    assert sm.lane_entry_time_s is None and sm.min_ttc_s is None and sm.ramp_margin_m is None
