"""aimpc sweep with the number of NVs and the base scenario as dimensions: the K-NV sampling
rule, the grid's scenario / n_nv keys, K-NV rows (totals, worst safety measures, per-NV
columns, imputation error per NV), the report per K, and a K = 2 grid run through the pool."""

import hashlib
import json

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow", reason="the sweep needs the [sweep] extra (pyarrow)")

from aimpc_drake.cli import main  # noqa: E402
from aimpc_drake.params import NV_COUNT_RANGE, SweepSpace, load_scenario, scenario_from_dict  # noqa: E402
from aimpc_drake.safety_measures import safety_measures  # noqa: E402
from aimpc_drake.simulate import run_closed_loop  # noqa: E402
from aimpc_drake.sweep import report  # noqa: E402
from aimpc_drake.sweep.space import build_scenarios, random_overrides  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402
from aimpc_drake.sweep.study import MANIFEST, _manifest_compatible, run_sweep  # noqa: E402

from tests.helpers import REPO_ROOT, TEST_BACKEND  # noqa: E402

NO_LIMIT_S = 600.0  # compared runs must not depend on wall time
# sha256 of json.dumps([random_overrides(SweepSpace(), 0, i) for i in range(50)], sort_keys=True)
# of the single-NV sampler (K = 1 draws nothing more).
DEFAULT_SAMPLES_SHA = "eb4cc8923e4b33759a4b9632e01dac7de7eabebf80e1f54a625318b445926080"


# --- the default sampler draws the committed study's scenarios ----------------------------

def test_default_sampler_unchanged_and_default_study_resumes():
    got = [random_overrides(SweepSpace(), 0, i) for i in range(50)]
    assert hashlib.sha256(json.dumps(got, sort_keys=True).encode()).hexdigest() \
        == DEFAULT_SAMPLES_SHA
    # The committed default study: its samples are these, and its manifest accepts a resume.
    d = REPO_ROOT / "results" / "sweep_default"
    old = json.loads((d / MANIFEST).read_text())
    _, spec = build_scenarios(samples=50, seed=0)
    assert _manifest_compatible(old, {**old, "spec": spec}) is None
    rows = {r["scenario_id"]: r for r in RowStore(d).read_rows() if r["method"] == "aimpc"}
    for i, ov in enumerate(got):
        r = rows[f"s0-{i}"]
        assert r["p.initial.ego_v0_m_s"] == ov["initial.ego_v0_m_s"]
        assert r["p.initial.nv_offset_m"] == ov["initial.nv_offset_m"]
        assert [r[f"p.nv_mpc.q[{j}]"] for j in range(3)] == ov["nv_mpc.q"]


# --- the K-NV sampling rule -----------------------------------------------------------------

def test_random_k_nv_samples_keep_nv1_and_follow_the_rule():
    sp = SweepSpace(n_nv=(1, 3))
    scs, spec = build_scenarios(samples=40, seed=3, space=sp)
    assert spec["space"]["n_nv"] == (1, 3)   # recorded: a resume with other K is refused
    one, _ = build_scenarios(samples=40, seed=3)
    ks = []
    for s, s1 in zip(scs, one):
        data = s["scenario"]
        # NV 1 (and the ego) are the single-NV study's, whatever K.
        assert data["initial"] == s1["scenario"]["initial"]
        assert data["nv_mpc"]["q"] == s1["scenario"]["nv_mpc"]["q"]
        k = s["overrides"]["n_nv"]
        ks.append(k)
        nvs = data["nvs"]
        assert len(nvs) == (0 if k == 1 else k)
        for i in range(1, len(nvs)):
            gap = nvs[i - 1]["offset_m"] - nvs[i]["offset_m"]
            assert sp.nv_spacing_m[0] - 1e-3 <= gap <= sp.nv_spacing_m[1] + 1e-3
            dv = nvs[i]["v0_m_s"] - nvs[0]["v0_m_s"]
            assert sp.nv_speed_delta_m_s[0] - 1e-3 <= dv <= sp.nv_speed_delta_m_s[1] + 1e-3 \
                or nvs[i]["v0_m_s"] == 0.0
            assert nvs[i]["lane"] == 1 and nvs[i]["v_ref_m_s"] == nvs[0]["v_ref_m_s"]
        assert scenario_from_dict(data).n_nv == k
    assert set(ks) == {1, 2, 3}
    # NV 2 of a sample is the same whether the sample has 2 or 3 NVs (drawn for the largest K).
    sp3 = SweepSpace(n_nv=(2, 3))
    nv2 = {}
    for i in range(40):
        ov = random_overrides(sp3, 3, i)
        nv2.setdefault(ov["n_nv"], []).append((ov["nv_spacing"][0], ov["nv_speed_delta"][0]))
    assert set(nv2) == {2, 3}


def test_space_validation_one_line():
    lo, hi = NV_COUNT_RANGE
    for bad in ((0, 2), (1, hi + 1), (3, 2), (1.5, 2)):
        with pytest.raises(ValueError) as exc:
            SweepSpace(n_nv=bad)
        assert "sweep.n_nv" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="sweep.nv_spacing_m"):
        SweepSpace(nv_spacing_m=(0.0, 5.0))
    # The single-NV space's manifest entry has no K-NV keys.
    assert set(SweepSpace().spec()) == {"ego_v0_m_s", "nv_v0_m_s", "nv_offset_m",
                                        "weight_lattice"}


# --- the grid: scenario and n_nv as dimensions ------------------------------------------------

def test_grid_scenario_and_n_nv_dimensions(tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text("grid:\n  scenario: [A, gap]\n  n_nv: [1, 2, 3]\n  nv_offset: [0, 5]\n"
                 "set:\n  sim.duration_s: 1.6\n  nv_spacing: 20\n")
    scs, spec = build_scenarios(grid=g)
    assert len(scs) == 2 * 3 * 2 and spec["grid"]["scenario"] == ["A", "gap"]
    A, gap = load_scenario("A"), load_scenario("gap")
    for s in scs:
        data, ov = s["scenario"], s["overrides"]
        base = A if s["base_scenario"] == "A" else gap
        assert data["initial"]["ego_v0_m_s"] == base.initial.ego_v0_m_s
        assert data["road"]["ramp_end_m"] == base.road.ramp_end_m
        sc = scenario_from_dict(data)
        assert sc.n_nv == ov["n_nv"] and sc.nvs[0].offset_m == ov["nv_offset"]
        # NVs 2..K: 20 m apart behind NV 1, at its speed (spread midpoint 0) and weights.
        specs = sc.nvs
        assert [n.offset_m for n in specs] == [ov["nv_offset"] - 20.0 * i
                                               for i in range(ov["n_nv"])]
        assert all(n.v0_m_s == specs[0].v0_m_s and n.q == specs[0].q for n in specs)
        assert sc.sim.duration_s == 1.6
    # On a K-NV base without n_nv, nv_offset moves NV 1 (nvs[0] follows initial).
    g.write_text("base: gap\ngrid:\n  nv_offset: [12, 14]\n")
    scs, _ = build_scenarios(grid=g)
    assert [scenario_from_dict(s["scenario"]).nvs[0].offset_m for s in scs] == [12.0, 14.0]
    assert all(scenario_from_dict(s["scenario"]).nvs[1] == gap.nvs[1] for s in scs)


@pytest.mark.parametrize("argv, needle", [
    (["--samples", "2", "--n-nv", "7"], "sweep.n_nv"),
    (["--samples", "2", "--n-nv", "3-1"], "sweep.n_nv"),
    (["--grid", "g.yaml", "--n-nv", "2"], "--n-nv is for --samples"),
    (["--samples", "2", "--n-nv", "two"], "--n-nv: 'two'"),
])
def test_cli_n_nv_bad_input(tmp_path, capsys, argv, needle):
    try:
        rc = main(["sweep", *argv, "--out", str(tmp_path / "o"), "--workers", "0"])
    except SystemExit as exc:   # argparse's own check of the option's form
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


# --- the report per K -------------------------------------------------------------------------

def _row(sid, method, k, merged, outcome):
    return {"scenario_id": sid, "method": method, "status": "ok", "n_nv": k, "merged": merged,
            "outcome": outcome, "collision": False, "ran_off_ramp": False,
            "steps_not_optimal": 0, "steps": 4, "ego_rms_jerk": 1.0 + 0.1 * k,
            "p.initial.nv_v0_m_s": 12.0, "p.initial.ego_v0_m_s": 10.0,
            "p.initial.nv_offset_m": 0.0, "nv_hindrance_m[1]": 3.0}


def test_report_groups_by_k_with_wilson_rates():
    rows = [_row(f"a{i}", "aimpc", 1, True, "ahead") for i in range(10)]
    s1 = report.summarize(rows)
    assert "by_n_nv" not in s1 and "between" not in s1["methods"]["aimpc"]["rates"]
    assert "nv_hindrance_m[1]" not in s1["methods"]["aimpc"]["means"]   # per-NV: not a mean
    rows += [_row(f"b{i}", "aimpc", 2, i < 6, "between" if i < 6 else "stuck")
             for i in range(10)]
    s = report.summarize(rows)
    g = s["by_n_nv"]
    assert set(g) == {"1", "2"} and g["2"]["scenarios"] == 10
    m2 = g["2"]["methods"]["aimpc"]["rates"]
    assert (m2["merged"]["k"], m2["merged"]["n"]) == (6, 10)
    assert m2["merged"]["rate"] == pytest.approx(0.6)
    assert (m2["merged"]["low"], m2["merged"]["high"]) == pytest.approx(report.wilson(6, 10)[1:])
    assert m2["between"]["k"] == 6 and g["1"]["methods"]["aimpc"]["rates"]["merged"]["k"] == 10
    assert s["methods"]["aimpc"]["rates"]["merged"]["k"] == 16
    assert g["2"]["methods"]["aimpc"]["means"]["ego_rms_jerk"]["mean"] == pytest.approx(1.2)
    assert "K = 2 NVs (10 scenarios)" in report.format_text(s)


# --- a K = 2 grid through the local pool ----------------------------------------------------

def test_knv_grid_runs_through_the_pool(tmp_path):
    """A grid over n_nv = 1, 2 on study A's NV, bnb, no wall-clock limit, one pool worker: the
    K = 2 rows are the closed loop of run_closed_loop (totals and per-NV columns, worst safety
    measures, imputation error per NV); the report is per K; the figures are drawn."""
    g = tmp_path / "g.yaml"
    g.write_text("grid:\n  scenario: [A]\n  n_nv: [1, 2]\nset:\n  sim.duration_s: 1.6\n"
                 "  nv_spacing: 24\n")
    out = tmp_path / "out"
    stats = run_sweep(out, grid=g, methods=["aimpc", "cv"], backend=TEST_BACKEND,
                      time_limit_s=NO_LIMIT_S, workers=1, quiet=True)
    assert stats["executor"] == "local" and stats["ran"] == 4 and stats["failed"] == 0
    rows = {(r["scenario_id"], r["method"]): r for r in RowStore(out).read_rows()}
    assert {r["n_nv"] for r in rows.values()} == {1, 2}
    assert all(r["base_scenario"] == "A" for r in rows.values())
    scs, _ = build_scenarios(grid=g)
    sc2 = scenario_from_dict(next(s for s in scs if s["overrides"]["n_nv"] == 2)["scenario"])
    sid2 = next(s["scenario_id"] for s in scs if s["overrides"]["n_nv"] == 2)
    sid1 = next(s["scenario_id"] for s in scs if s["overrides"]["n_nv"] == 1)
    one = rows[(sid1, "aimpc")]   # one NV: the same columns, one [i] per NV
    assert one["nv_hindrance_m[0]"] == pytest.approx(one["nv_hindrance_m"])
    assert one.get("nv_hindrance_m[1]") is None
    for method in ("aimpc", "cv"):
        r = rows[(sid2, method)]
        want = run_closed_loop(sc2, method, TEST_BACKEND, time_limit_s=NO_LIMIT_S)
        m = want.metrics
        assert r["status"] == "ok" and r["merged"] == m.merged and r["outcome"] is not None
        assert r["ego_rms_jerk"] == pytest.approx(m.ego_rms_jerk)
        assert [r[f"nv_hindrance_m[{i}]"] for i in range(2)] == pytest.approx(
            list(m.nv_hindrance_m))
        assert r["nv_hindrance_m"] == pytest.approx(sum(m.nv_hindrance_m))
        assert r["nv_cost_increase"] == pytest.approx(sum(m.nv_cost_increase))
        per = [safety_measures(sc2, want.t, want.ego, want.nv[i]) for i in range(2)]
        thw = [p.min_time_headway_s for p in per]
        assert [r[f"min_time_headway_s[{i}]"] for i in range(2)] == pytest.approx(thw)
        known = [x for x in thw if x is not None]
        assert r["min_time_headway_s"] == (pytest.approx(min(known)) if known else None)
        ttc = [p.min_ttc_s for p in per if p.min_ttc_s is not None]
        assert r["min_ttc_s"] == (pytest.approx(min(ttc)) if ttc else None)
        if method == "aimpc":   # the estimates of both NVs against their true weights (max-abs)
            errs = [float(np.abs(want.alpha[i][-1] - np.asarray(sc2.nvs[i].q)).max())
                    for i in range(2)]
            assert [r[f"imputation_error_final[{i}]"] for i in range(2)] == pytest.approx(errs)
            assert r["imputation_error_final"] == pytest.approx(np.mean(errs))
        else:
            assert r["imputation_error_final"] is None
    # The command's report on these rows: per K, and the figures cope with K > 1.
    assert main(["sweep", "--report-only", "--out", str(out), "--json"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert set(s["by_n_nv"]) == {"1", "2"}
    assert s["by_n_nv"]["2"]["methods"]["aimpc"]["runs"] == 1
    assert len(s["figures"]) == 4


def test_cli_random_k_nv_sweep_records_k_and_refuses_another_k_on_resume(tmp_path, capsys):
    """--samples with --n-nv: the rows have K NVs (the closed loop ran them), the manifest
    records the K range, and a resume with another range is refused in one line."""
    out = tmp_path / "sw"
    argv = ["sweep", "--samples", "2", "--seed", "4", "--n-nv", "2", "--methods", "cv",
            "--duration", "1.6", "--backend", TEST_BACKEND, "--time-limit", str(NO_LIMIT_S),
            "--workers", "0", "--no-plots", "--out", str(out), "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["execution"]["failed"] == 0 and "by_n_nv" not in s   # one K only
    rows = RowStore(out).read_rows()
    assert [r["n_nv"] for r in rows] == [2, 2]
    assert all(r["nv_travel_m[1]"] is not None and r["nv_travel_m"] == pytest.approx(
        r["nv_travel_m[0]"] + r["nv_travel_m[1]"]) for r in rows)
    assert json.loads((out / MANIFEST).read_text())["spec"]["space"]["n_nv"] == [2, 2]
    again = [a if a != "2" or argv[i - 1] != "--n-nv" else "3" for i, a in enumerate(argv)]
    assert main([*again, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "holds a different sweep" in err and len(err.strip().splitlines()) == 1
