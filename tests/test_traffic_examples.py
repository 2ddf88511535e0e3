"""Two K-NV scenarios whose follower NVs rear-ended their leaders with the spacing rows alone
(`nv_mpc.follow_safe: false`): with the RSS follow rule no method has an NV-NV collision."""

from __future__ import annotations

import pytest

from aimpc_drake.params import scenario_from_dict
from aimpc_drake.simulate import run_closed_loop

from tests.helpers import TEST_BACKEND

EX_K2 = {  # NV 2 starts 30 m behind a slower leader, wants 22.5 m/s
    "road": {"ramp_end_m": 247.6}, "ego_mpc": {"gap_m": 4.48, "v_ref_m_s": 15.37},
    "nv_mpc": {"ellipse_a_m": 14.56}, "initial": {"ego_v0_m_s": 21.47},
    "nvs": [{"lane": 1, "offset_m": 14.19, "v0_m_s": 16.55, "q": [0.186, 0.801, 0.013],
             "v_ref_m_s": 12.07},
            {"lane": 1, "offset_m": -15.92, "v0_m_s": 11.97, "q": [0.306, 0.68, 0.014],
             "v_ref_m_s": 22.48}]}
EX_K3 = {  # NV 2 accelerates towards a leader braking to 13 m/s
    "road": {"ramp_end_m": 190.2}, "ego_mpc": {"gap_m": 4.35, "v_ref_m_s": 23.03},
    "nv_mpc": {"ellipse_a_m": 14.99}, "initial": {"ego_v0_m_s": 13.44},
    "nvs": [{"lane": 1, "offset_m": -1.61, "v0_m_s": 20.76, "q": [0.146, 0.154, 0.7],
             "v_ref_m_s": 13.25},
            {"lane": 1, "offset_m": -22.41, "v0_m_s": 10.02, "q": [0.549, 0.086, 0.365],
             "v_ref_m_s": 20.25},
            {"lane": 1, "offset_m": -44.64, "v0_m_s": 21.51, "q": [0.045, 0.455, 0.5],
             "v_ref_m_s": 20.25}]}


@pytest.mark.slow
@pytest.mark.parametrize("data", [EX_K2, EX_K3], ids=["ex_k2", "ex_k3"])
def test_followers_never_rear_end_their_leaders(data):
    sc = scenario_from_dict(data)
    for method in ("aimpc", "nonadaptive", "cv", "ca"):
        r = run_closed_loop(sc, method, backend=TEST_BACKEND, hindrance=False,
                            time_limit_s=600.0)
        assert not r.metrics.nv_collision, method
    old = run_closed_loop(sc.replace(nv_mpc={"follow_safe": False}), "aimpc",
                          backend=TEST_BACKEND, hindrance=False, time_limit_s=600.0)
    assert old.metrics.nv_collision   # the rule is what makes the difference
