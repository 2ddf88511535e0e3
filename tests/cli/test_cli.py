"""The command line: JSON fields, exit status 2 on bad input, the diagram."""

import json
import sys

import pytest

from aimpc_drake.cli import main

from tests.helpers import REPO_ROOT, TEST_BACKEND

FIELDS = {"schema", "scenario", "method", "backend", "n_nv", "merged", "merge_position",
          "merge_slot", "merge_gap", "merge_time_s", "ran_off_ramp", "collision", "nv_collision",
          "min_gap_m", "ego_rms_jerk", "ego_max_jerk", "solve_time_ms", "solver_status_counts",
          "steps", "faults_injected", "nvs", "trajectory"}
NV_FIELDS = {"index", "lane", "travel_m", "hindrance_m", "cost_increase", "safety",
             "alpha_history", "nv_prediction_error", "weight_error", "nv_status_counts",
             "estimator_status_counts"}
NV_OPTIONAL = {"tracking"}   # only with a switch, a tracking option or oracle-tracking


def _doc_keys(marker: str) -> set[str]:
    """The keys a table of docs/json.md lists (``a``, ``b`` in its first column)."""
    import re
    text = (REPO_ROOT / "docs" / "json.md").read_text()
    block = text[text.index(f"<!-- {marker}:begin -->"):text.index(f"<!-- {marker}:end -->")]
    return {k for line in block.splitlines()[3:] for k in
            re.findall(r"`([a-z_]+)`", line.split("|")[1])}


def test_json_doc_lists_every_key():
    """docs/json.md names every key of the schema, top level and per NV, and no other."""
    assert _doc_keys("json-top") == FIELDS | {"nv_model"}
    assert _doc_keys("json-nv") == NV_FIELDS | NV_OPTIONAL


def test_run_json_fields(capsys, tmp_path):
    rc = main(["run", "--scenario", "A", "--method", "cv", "--backend", TEST_BACKEND,
               "--duration", "2.0", "--json", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    d = json.loads(out)  # exactly one JSON object on stdout
    assert FIELDS <= set(d) and len(d["nvs"]) == d["n_nv"] == 1
    assert set(d["nvs"][0]) == NV_FIELDS
    assert d["scenario"] == "A" and d["method"] == "cv" and d["backend"] == TEST_BACKEND
    assert isinstance(d["merged"], bool) and isinstance(d["collision"], bool)
    assert d["merge_position"] in ("ahead", "behind", None)
    assert set(d["solve_time_ms"]) >= {"median", "p95", "max"}
    assert len(d["trajectory"]) == 5
    rec = d["trajectory"][0]
    assert {"t", "ego_s", "ego_v", "ego_a", "ego_l", "nv_s", "nv_v", "nv_a"} <= set(rec)
    assert rec["ego_v"] == pytest.approx(10.0) and rec["nv_v"] == pytest.approx([12.0])
    # The figure's name carries the override, so variants do not overwrite each other.
    assert (tmp_path / "A_cv_duration2.png").stat().st_size > 10_000
    assert d["settings"]["overrides"] == {"duration": 2.0}
    assert d["settings"]["backend_requested"] == TEST_BACKEND


@pytest.mark.parametrize("argv,needle", [
    (["run", "--scenario", "nope"], "neither a built-in"),
    (["run", "--nv-weights", "0.5,0.5,0.5"], "summing to 1"),
    (["run", "--nv-weights", "1,0"], "three numbers"),
    (["run", "--ego-speed", "-3"], "ego_v0_m_s"),
    (["run", "--duration", "0"], "duration_s"),
    (["run", "--method", "magic"], "allowed aimpc, nonadaptive, oracle, cv, ca, contingency or fixed:"),
])
def test_bad_input_exits_2_with_one_clear_line(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        sys.exit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_malformed_scenario_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("initial:\n  ego_v0_m_s: fast\n")
    assert main(["run", "--scenario", str(bad)]) == 2
    assert "ego_v0_m_s must be a number" in capsys.readouterr().err
    bad.write_text("initial: {warp: 9}\n")
    assert main(["run", "--scenario", str(bad)]) == 2
    assert "unknown key" in capsys.readouterr().err




@pytest.mark.parametrize("x, text", [(-1e-9, "0.00"), (-0.004, "0.00"), (-1.234, "-1.23"),
                                     (0.0, "0.00"), (2.005, "2.00")])
def test_summary_numbers_have_no_negative_zero(x, text):
    from aimpc_drake.cli._common import fixed2
    assert fixed2(x) == text
