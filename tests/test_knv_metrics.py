"""Metrics of a K-NV run on hand-built logs: the gap the ego took, collisions with
any NV and between NVs, per-NV hindrance and cost; one NV gives the single-NV metrics."""

from __future__ import annotations

import numpy as np
import pytest

from aimpc_drake.metrics import compute_metrics, compute_metrics_k
from aimpc_drake.params import load_scenario, scenario_from_dict

T = np.arange(0, 8.0001, 0.05)


def ego_log(v=12.0, merge_at=3.0, s0=0.0):
    """The ego at constant speed, moving from lane 0 to lane 1 over 1 s from ``merge_at``."""
    ego = np.zeros((len(T), 5))
    ego[:, 0] = s0 + v * T
    ego[:, 1] = v
    ego[:, 3] = np.clip((T - merge_at) / 1.0, 0.0, 1.0)
    return ego


def nv_log(offset, v=12.0):
    x = np.zeros((len(T), 3))
    x[:, 0] = offset + v * T
    x[:, 1] = v
    return x


@pytest.mark.parametrize("offsets, slot, gap, position", [
    ((12.0, -8.0, -28.0), 1, "between NV 1 and NV 2", "between"),
    ((30.0, 12.0, -10.0), 2, "between NV 2 and NV 3", "between"),
    ((-10.0, -28.0, -46.0), 0, "ahead of NV 1", "ahead"),
    ((48.0, 30.0, 12.0), 3, "behind NV 3", "behind"),
])
def test_the_gap_taken(offsets, slot, gap, position):
    sc = load_scenario("platoon")
    nvs = np.array([nv_log(o) for o in offsets])
    m = compute_metrics_k(sc, T, ego_log(), nvs, np.zeros(len(T)))
    assert m.merged and m.merge_slot == slot and m.merge_gap == gap
    assert m.merge_position == position
    assert not m.collision and m.nv_collision is False
    assert m.min_gap_m == pytest.approx(min(abs(o) for o in offsets) - 4.5)
    assert m.nv_travel_m == pytest.approx((96.0, 96.0, 96.0))


def test_left_lane_nv_is_not_a_gap_and_not_hit_beside():
    """two_lanes: the left-lane NV drives beside the merged ego: no collision, no slot."""
    sc = load_scenario("two_lanes")
    nvs = np.array([nv_log(-15.0), nv_log(0.0)])
    m = compute_metrics_k(sc, T, ego_log(), nvs, np.zeros(len(T)))
    assert m.merged and m.merge_slot == 0 and m.merge_gap == "ahead of NV 1"
    assert not m.collision


def test_collision_with_any_nv_and_between_nvs():
    sc = load_scenario("platoon")
    nvs = np.array([nv_log(14.0), nv_log(2.0), nv_log(-22.0)])   # NV 2 beside the ego's merge
    m = compute_metrics_k(sc, T, ego_log(), nvs, np.zeros(len(T)))
    assert m.collision
    nvs = np.array([nv_log(14.0), nv_log(-4.0, v=16.0), nv_log(-22.0)])  # NV 2 runs into NV 1
    m = compute_metrics_k(sc, T, ego_log(merge_at=9.0), nvs, np.zeros(len(T)))
    assert m.nv_collision and not m.merged and m.merge_slot is None


def test_per_nv_hindrance_and_cost():
    sc = load_scenario("gap")
    nvs = np.array([nv_log(10.0, v=13.0), nv_log(-12.0, v=11.0)])
    m = compute_metrics_k(sc, T, ego_log(v=13.0), nvs, np.zeros(len(T)),
                          nv_free_travel_m=(104.0, 104.0), nv_free_cost=(0.0, 0.0))
    assert m.nv_hindrance_m == pytest.approx((0.0, 104.0 - 88.0))
    # NV 2: q = (0, 1, 0), v_ref 13, 2 m/s slow at each of the 20 sampling instants.
    assert m.nv_cost_increase[0] == pytest.approx(0.0)
    assert m.nv_cost_increase[1] == pytest.approx(20 * 2.0**2)


def test_one_nv_equals_the_single_nv_metrics():
    sc = load_scenario("A")
    ego, nv = ego_log(v=10.0), nv_log(-8.0)
    u = np.full(len(T), 0.3)
    one = compute_metrics(sc, T, ego, nv, u, 100.0, 5.0)
    k = compute_metrics_k(sc, T, ego, nv[None], u, (100.0,), (5.0,))
    for f in ("merged", "merge_position", "merge_time_s", "ran_off_ramp", "collision",
              "min_gap_m", "ego_rms_jerk", "ego_max_jerk"):
        assert getattr(k, f) == getattr(one, f), f
    assert k.nv_travel_m == (one.nv_travel_m,) and k.nv_hindrance_m == (one.nv_hindrance_m,)
    assert k.nv_cost_increase == pytest.approx((one.nv_cost_increase,))
    # A one-NV list in the scenario file is the same scenario.
    assert scenario_from_dict({"nvs": [{"offset_m": 0.0}]}).nv_specs() == \
        scenario_from_dict({}).nv_specs()
