"""Scenarios with K NVs: the ``nvs`` schema, NV 1's single-NV spelling, validation, the
built-in scenarios."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from aimpc_drake.cli import main
from aimpc_drake.params import (NV_COUNT_RANGE, NvSpec, Scenario, VehicleParams, load_scenario,
                                scenario_from_dict)
from aimpc_drake.sweep.space import scenario_to_dict


def nv(offset, lane=1, v0=12.0, q=(0.0, 0.5, 0.5)):
    return {"lane": lane, "offset_m": offset, "v0_m_s": v0, "q": list(q)}


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_single_nv_files_load_as_nv_1(name):
    """The paper's files spell NV 1 in the single-NV keys (initial.nv_v0_m_s, nv_mpc.q, ...):
    it is stored once, as ``nvs[0]``, and dumps back to the same keys."""
    sc = load_scenario(name)
    assert sc.n_nv == 1 and len(sc.nvs) == 1
    (spec,) = sc.nvs
    text = (Path(__file__).parents[1] / "aimpc_drake" / "scenarios" / f"{name}.yaml").read_text()
    data = yaml.safe_load(text)
    assert spec.lane == sc.road.nv_lane
    assert spec.v0_m_s == data["initial"]["nv_v0_m_s"]
    assert list(spec.q) == list(data["nv_mpc"]["q"])
    assert not hasattr(sc.initial, "nv_v0_m_s") and not hasattr(sc.nv_mpc, "q")
    assert sc.nv_leaders() == (-1,)
    d = scenario_to_dict(sc)
    assert d["initial"]["nv_v0_m_s"] == spec.v0_m_s and d["nvs"] == []
    assert scenario_from_dict(d) == sc


def test_one_nv_list_means_the_single_nv_fields():
    a = load_scenario("A")
    b = scenario_from_dict({"name": "A", "initial": {"ego_v0_m_s": 10.0},
                            "nvs": [nv(0.0, v0=12.0, q=(0.0, 1.0, 0.0))]})
    assert b.initial == a.initial and b.nv_mpc == a.nv_mpc and b.nvs == a.nvs
    assert b.n_nv == 1


@pytest.mark.parametrize("name, K, leaders, lanes", [
    ("gap", 2, (-1, 0), (1, 1)),
    ("platoon", 3, (-1, 0, 1), (1, 1, 1)),
    ("two_lanes", 2, (-1, -1), (1, 2)),
])
def test_builtin_knv_scenarios(name, K, leaders, lanes):
    sc = load_scenario(name)
    assert sc.n_nv == K and sc.nv_leaders() == leaders
    assert tuple(n.lane for n in sc.nvs) == lanes
    first = sc.nvs[0]
    assert (sc.nvs[0].offset_m, sc.nvs[0].v0_m_s, tuple(sc.nvs[0].q)) == (
        first.offset_m, first.v0_m_s, first.q)
    # Same-lane NVs front to back, at least a car length apart (validated).
    for i, j in enumerate(leaders):
        if j >= 0:
            assert sc.nvs[j].offset_m - sc.nvs[i].offset_m >= sc.vehicle.length_m


@pytest.mark.parametrize("empty", [[], None])
def test_an_empty_list_is_the_single_nv(empty):
    """What a dumped single-NV Scenario carries (``nvs: []``) loads back to it."""
    assert scenario_from_dict({"nvs": empty}) == scenario_from_dict({})


def test_six_nvs_accepted_and_leaders_per_lane():
    items = [nv(40.0 - 10 * i) for i in range(4)] + [nv(5.0, lane=2), nv(-20.0, lane=2)]
    sc = scenario_from_dict({"nvs": items})
    assert sc.n_nv == NV_COUNT_RANGE[1] == 6
    assert sc.nv_leaders() == (-1, 0, 1, 2, -1, 4)
    assert sc.nvs[3].q == (0.0, 0.5, 0.5) and sc.nvs[3].v_ref == 16.0


def test_replace_of_nv1_fields_moves_nv1():
    sc = load_scenario("platoon")
    moved = sc.replace(initial={"nv_v0_m_s": 9.0}, nv_mpc={"q": (1.0, 0.0, 0.0)})
    assert moved.nvs[0].v0_m_s == 9.0 and moved.nvs[0].q == (1.0, 0.0, 0.0)
    assert moved.nvs[1:] == sc.nvs[1:]


def test_unavoidable_rear_end_at_the_start_is_refused(tmp_path, capsys):
    """A follower 20 m/s faster 10 m behind its leader (centres) closes more than the 5.5 m
    between the bodies even braking at u_min: a one-line error, exit 2 from the CLI; 12 m/s
    faster 25 m behind can still avoid it (the leader keeping its speed) and loads."""
    veh = VehicleParams()
    close = veh.closing_distance(20.0)
    # braking at u_min after the lag: between dv tau / 2 + dv^2 / (2 |u|) and that + dv tau / 2
    assert 20.0**2 / 10 + 20.0 * veh.tau_s / 2 < close < 20.0**2 / 10 + 20.0 * veh.tau_s
    with pytest.raises(ValueError, match=r"nvs\[1\]\.offset_m = -10\.0 .* even if that keeps "
                       r"its speed") as exc:
        scenario_from_dict({"nvs": [nv(0.0, v0=5.0), nv(-10.0, v0=25.0)]})
    assert "\n" not in str(exc.value)
    assert scenario_from_dict({"nvs": [nv(0.0, v0=5.0), nv(-25.0, v0=17.0)]}).n_nv == 2
    path = tmp_path / "crash.yaml"
    path.write_text("nvs:\n  - {offset_m: 0.0, v0_m_s: 5.0}\n  - {offset_m: -10.0, v0_m_s: 25.0}\n")
    assert main(["run", "--scenario", str(path), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a crash at the start" in err[0]


@pytest.mark.parametrize("data, message", [
    ({"nvs": [nv(60.0 - 9 * i) for i in range(7)]}, "nvs must be a list of 1 to 6"),
    ({"nvs": "abc"}, "nvs must be a list"),
    ({"nvs": [nv(0.0), nv(3.0)]}, "nvs[1].offset_m = 3.0 is out of range: allowed < nvs[0]"),
    ({"nvs": [nv(0.0), nv(-2.0)]}, "nvs[1].offset_m = -2.0 is out of range: allowed <= nvs[0]"
                                   ".offset_m - L"),
    ({"nvs": [nv(0.0), nv(-10.0, lane=3)]}, "nvs[1].lane = 3 is out of range"),
    ({"nvs": [nv(0.0), {"offset": 1.0}]}, "unknown key(s) in 'nvs[1]': offset"),
    ({"nvs": [nv(0.0, q=(1.0, 1.0, 1.0))]}, "nvs[0].q = (1.0, 1.0, 1.0) is out of range"),
    ({"nvs": [nv(0.0, v0=37.0)]}, "nvs[0].v0_m_s = 37.0 is out of range"),
    ({"initial": {"nv_v0_m_s": 37.0}}, "initial.nv_v0_m_s = 37.0 is out of range"),
    ({"nvs": [nv(0.0), nv(-10.0, v0=37.0)]}, "nvs[1].v0_m_s = 37.0 is out of range"),
    ({"nvs": [nv(0.0)], "initial": {"nv_offset_m": 5.0}},
     "initial.nv_offset_m = 5.0 contradicts nvs[0] (NV 1) = 0.0"),
    ({"nvs": [nv(0.0)], "nv_mpc": {"q": [1.0, 0.0, 0.0]}}, "nv_mpc.q = [1.0, 0.0, 0.0] "
                                                           "contradicts nvs[0]"),
])
def test_bad_nvs_one_line_errors(data, message):
    with pytest.raises(ValueError) as exc:
        scenario_from_dict(data)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_scenario_constructed_directly_is_validated():
    with pytest.raises(ValueError, match="1 to 6 NVs"):
        Scenario(nvs=())   # a scenario has at least NV 1
    assert Scenario(nvs=(NvSpec(offset_m=3.0),)).nvs[0].offset_m == 3.0


def test_cli_bad_nv_list_exits_2(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("nvs:\n  - {offset_m: 0.0}\n  - {offset_m: 2.0}\n")
    rc = main(["run", "--scenario", str(path), "--json"])   # in-process: the CLI's contract
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    err = err.strip().splitlines()
    assert len(err) == 1 and "nvs[1].offset_m = 2.0" in err[0]


@pytest.mark.parametrize("name", ["A", "gap", "platoon", "two_lanes"])
def test_yaml_form_round_trip(name):
    """The mapping a sweep ships to its workers loads back to the same K-NV scenario."""
    sc = load_scenario(name)
    assert scenario_from_dict(scenario_to_dict(sc)) == sc
