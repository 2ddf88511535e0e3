"""``analysis/switching_study.py``: its scenario draws are valid and balanced, one run's record
carries what the tables need, and the summary counts delays, false alarms and pairs right."""

import numpy as np
import pytest

from tests.helpers import analysis_module

mod = analysis_module("switching_study")


def test_draws_are_valid_balanced_and_reproducible():
    from aimpc_drake.params import scenario_from_dict

    n = 84
    ds = [mod.draw_switching(mod.SEED, i, n) for i in range(n + 6)]
    assert ds[5] == mod.draw_switching(mod.SEED, 5, n)
    pairs = {(d["before"], d["after"]) for d in ds[:n]}
    assert len(pairs) == 12                                   # both directions, 4 natures
    assert {d["trigger"] for d in ds[:n]} == set(mod.TRIGGERS)
    assert {d["K"] for d in ds[:n]} == {1, 2}
    assert all(d["kind"] == "model" and d["trigger"] != "ego_crosses_line" for d in ds[n:])
    for d in ds:
        sc = mod.build(d, "aimpc-shrink")                     # a valid scenario
        assert sc.estimator.change == "shrink" and sc.n_nv == d["K"]
        assert sc.nvs[0].switch is not None
        if d["trigger"] == "gap_below":                      # starts farther than the gap
            assert abs(d["nv_offset"]) - 4.5 > sc.nvs[0].switch.gap_m
        assert scenario_from_dict(d["scenario"]).nvs[0].switch == sc.nvs[0].switch


def _rec(sid, label, delay, t_sw=2.0, merged=True, jerk=1.0, alarms=0, kind="weights", K=1):
    return {"id": sid, "kind": kind, "before": "v", "after": "a", "trigger": "time", "K": K,
            "label": label, "merged": merged, "collision": False, "ramp_overrun": False,
            "ego_rms_jerk": jerk, "nv_cost_increase": 0.0, "pred_err_1_2": 0.1,
            "tracking": [{"nv": 1, "switched": True, "t_switch": t_sw, "delay_s": delay,
                          "delay_equiv_s": None if delay is None else min(delay, 0.8),
                          "alarms": {"false_alarms": 0, "first_alarm_delay_s": 0.4},
                          "pred_err_around": 0.2}],
            "alarms_per_nv": [alarms] * K, "est_steps": 21}


def test_summary_counts_delays_late_switches_and_pairs():
    recs = [_rec("a", "aimpc", 1.2), _rec("b", "aimpc", None), _rec("c", "aimpc", 0.4, t_sw=6.0),
            _rec("a", "aimpc-shrink", 0.8, jerk=0.5), _rec("b", "aimpc-shrink", 2.0),
            _rec("c", "aimpc-shrink", 0.4, t_sw=6.0, merged=False)]
    s = mod.summarise(recs)
    t = s["tracking"]["aimpc"]
    assert (t["switches"], t["late"], t["tracked"]) == (2, 1, 1)     # c switched too late
    assert t["delay_median_s"] == pytest.approx(1.2) and np.isinf(t["delay_p90_s"])
    assert s["tracking"]["aimpc-shrink"]["delay_p90_s"] == pytest.approx(2.0)
    # the delay to the equivalent set beside it, from the same switches
    assert s["tracking"]["aimpc-shrink"]["delay_equiv_p90_s"] == pytest.approx(0.8)
    assert np.isinf(t["delay_equiv_p90_s"]) and t["equiv_tracked"] == 1
    p = s["paired"]["aimpc-shrink"]
    assert (p["merged"]["wins"], p["merged"]["ties"]) == (1, 2)       # aimpc merged, shrink not
    assert (p["ego_rms_jerk"]["losses"], p["ego_rms_jerk"]["ties"]) == (1, 2)
    text = mod.tables(s)
    assert "| aimpc | 2 | 1 / 0 | 1 | 1.20 | never |" in text


def test_one_run_record(tmp_path):
    d = mod.draw_switching(mod.SEED, 0, 12)
    rec = mod.run_one((d, "oracle-tracking"))
    assert "error" not in rec and rec["tracking"][0]["switched"]
    assert rec["tracking"][0]["delay_s"] == pytest.approx(0.0, abs=1e-9)
    assert not rec["collision"] and len(rec["alpha"]) == len(rec["alpha_t"])


def test_summary_counts_identification():
    """The identification table: switches the commands do not decide by 2.4 s, late estimates
    whose commands had decided, estimates within 0.1 before the commands decided."""
    recs = []
    for sid, delay, ident in (("a", 1.2, 0.8), ("b", 3.2, None), ("c", 2.8, 2.0),
                              ("d", 0.4, 3.6)):
        r = _rec(sid, "aimpc-receding-nearest", delay)
        r["tracking"][0]["delay_ident_s"] = ident
        recs.append(r)
    i = mod.summarise(recs)["tracking"]["aimpc-receding-nearest"]["ident"]
    assert (i["identified"], i["not_by_limit"]) == (3, 2)
    assert (i["late_but_identified"], i["faster_than_data"]) == (1, 2)   # c; b and d
    assert i["median_s"] == pytest.approx(2.0) and np.isinf(i["p90_s"])
    assert "| aimpc-receding-nearest | 4 | 3 | 2.00 / never | 2 (50.0 %) | 1 | 2 |" in \
        mod.tables(mod.summarise(recs))
