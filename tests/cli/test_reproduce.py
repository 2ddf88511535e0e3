"""`aimpc impute` and `aimpc reproduce`: the CLI contracts of the paper-reproduction issue."""

import contextlib
import io
import json
import math

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.formulations.imputation import forward_nv_window
from aimpc_drake.params import VehicleParams

from tests.helpers import REPO_ROOT, TEST_BACKEND, analysis_module


def _write_csv(path, alpha, n=12, dt=0.4, v_ref=14.0):
    veh = VehicleParams()
    x = np.array([0.0, 10.0, 0.0])
    rows = [(0.0, *x)]
    t = 0.0
    for _ in range(n):
        states, _ = forward_nv_window(x, t, np.asarray(alpha), veh, dt, 3, v_ref, 0.0)
        x = states[1]
        t += dt
        rows.append((t, *x))
    path.write_text("t,s,v,a\n" + "\n".join(",".join(f"{v:.10f}" for v in r) for r in rows))
    return path


def test_impute_cli_json(tmp_path, capsys):
    csv = _write_csv(tmp_path / "nv.csv", (0.0, 1.0, 0.0))
    rc = main(["impute", str(csv), "--dt", "0.4", "--v-ref", "14", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert {"alpha_history", "alpha_final"} <= set(d)
    assert len(d["alpha_history"][0]) == 4
    # A receding-horizon trajectory is not exactly optimal for a free-terminal window, so the
    # estimate is approximate; the dominant weight must still be recovered.
    assert int(np.argmax(d["alpha_final"])) == 1


@pytest.mark.parametrize("text,needle", [
    ("t,s,v\n0,0,1\n0.4,0.4,1\n", "a"),
    ("t,s,v,a\n0,0,1,0\n0.4,x,1,0\n", "numeric"),
    ("t,s,v,a\n", "row"),
])
def test_impute_cli_malformed(tmp_path, capsys, text, needle):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    assert main(["impute", str(p), "--dt", "0.4", "--v-ref", "14"]) == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


def test_impute_cli_bad_window(tmp_path, capsys):
    csv = _write_csv(tmp_path / "nv.csv", (0.0, 0.0, 1.0), n=4)
    assert main(["impute", str(csv), "--dt", "0.4", "--v-ref", "14", "--window", "x"]) == 2
    assert main(["impute", str(csv), "--dt", "0", "--v-ref", "14"]) == 2


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["reproduce", "--json", "--backend", TEST_BACKEND, "--out", str(out)])
    assert rc == 0
    return json.loads(buf.getvalue()), out


def test_reproduce_json_tables(reproduced):
    d, out = reproduced
    rows = d["tables"]
    assert [(r["study"], r["method"]) for r in rows] == [
        ("A", "cv"), ("A", "ca"), ("A", "aimpc"), ("B", "nonadaptive"), ("B", "aimpc"),
        ("C", "nonadaptive"), ("C", "aimpc")]
    for r in rows:
        assert {"study", "method", "merged", "merge_position", "nv_hindrance_m", "ego_rms_jerk",
                "ego_max_jerk", "alpha_final", "paper_result"} <= set(r)
        assert r["paper_result"]
        assert not r["collision"]
    # The NV's own cost increase is reported per row, and A's reductions follow from the rows.
    row = {(r["study"], r["method"]): r for r in rows}
    assert all(r["nv_cost_increase"] is not None for r in rows)
    for base in ("cv", "ca"):
        cb, ca = row[("A", base)]["nv_cost_increase"], row[("A", "aimpc")]["nv_cost_increase"]
        got = d["comparisons"][f"A_nv_cost_increase_reduction_vs_{base}_pct"]
        if cb <= 1e-9:  # the baseline does not disturb the NV: nothing to reduce
            assert got is None
        else:
            assert got == pytest.approx(100 * (cb - ca) / cb)
    # The imputation tends to the dominant true weight in A (alpha_v) and B (alpha_a).
    final = {r["study"]: r["alpha_final"] for r in rows if r["method"] == "aimpc"}
    assert int(np.argmax(final["A"])) == 1
    assert int(np.argmax(final["B"])) == 2


GOLDEN = REPO_ROOT / "docs" / "figures" / "reproduce.json"


def _assert_same(got, want, where):
    """Equal to round-off: numbers to 1e-6 relative (1e-9 absolute), everything else exactly."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), f"{where}: keys differ"
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: lengths differ"
        for i, (g, w) in enumerate(zip(got, want)):
            _assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(got, bool):
        assert isinstance(got, (int, float)) and math.isclose(got, want, rel_tol=1e-6,
                                                              abs_tol=1e-9), \
            f"{where}: {got!r} != {want!r}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def test_golden_run_matches_committed_reproduce_json(reproduced):
    """The seven paper rows and the comparisons equal the committed docs/figures/reproduce.json
    (written by analysis/reproduce_figures.py with the bnb backend): a change of behaviour shows
    here and must come with a regenerated file."""
    want = json.loads(GOLDEN.read_text())
    if {r["backend"] for r in want["tables"]} != {TEST_BACKEND}:
        pytest.skip(f"the committed file was made with another backend than {TEST_BACKEND}")
    d, _ = reproduced
    _assert_same(d["tables"], want["tables"], "tables")
    _assert_same(d["comparisons"], want["comparisons"], "comparisons")


def test_reproduce_figures(reproduced):
    d, out = reproduced
    names = {p.name for p in out.iterdir()}
    assert {"studyA_imputation.png", "studyB_imputation.png", "studyC_imputation.png",
            "studyB_motion_comparison.png", "studyA_cv.png", "studyA_aimpc.png"} <= names


def test_aimpc_outcomes_are_the_papers(reproduced):
    """aiMPC rows come out as the paper reports (documented deviations: the baselines of A and
    C's non-adaptive row merge; see README "Results")."""
    d, _ = reproduced
    row = {(r["study"], r["method"]): r for r in d["tables"]}
    assert row[("A", "aimpc")]["merged"] and row[("A", "aimpc")]["merge_position"] == "behind"
    assert row[("B", "aimpc")]["merged"] and row[("B", "aimpc")]["merge_position"] == "ahead"
    assert row[("C", "aimpc")]["merged"] and row[("C", "aimpc")]["merge_position"] == "behind"
    assert row[("B", "nonadaptive")]["merge_position"] == "ahead"
    # B: adapting makes the merge smoother (lower RMS and peak jerk).
    assert row[("B", "aimpc")]["ego_rms_jerk"] < row[("B", "nonadaptive")]["ego_rms_jerk"]
    assert row[("B", "aimpc")]["ego_max_jerk"] < row[("B", "nonadaptive")]["ego_max_jerk"]
    # C: the imputation is approximate, alpha_v the largest weight, not the exact (0, .5, .5).
    c = np.asarray(row[("C", "aimpc")]["alpha_final"])
    assert np.argmax(c) == 1 and np.abs(c - [0, 0.5, 0.5]).max() > 0.05


def test_analysis_reproduce_script(tmp_path, capsys):
    """``analysis/reproduce_figures.py`` (the script behind docs/figures) writes the study's
    figures, a JSON whose rows are the text table's, and rejects an unknown study."""
    mod = analysis_module("reproduce_figures")
    assert mod.main(["--studies", "B", "--out", str(tmp_path), "--backend", TEST_BACKEND]) == 0
    d = json.loads((tmp_path / "reproduce.json").read_text())
    assert [r["method"] for r in d["tables"]] == ["nonadaptive", "aimpc"]
    text = (tmp_path / "tables.txt").read_text()
    for r in d["tables"]:
        assert r["result"] in text
        sc = r["solver_status_counts"]
        assert f"{sc.get('optimal', 0)}/{sum(sc.values())}" in text
    assert {"studyB_nonadaptive.png", "studyB_aimpc.png", "studyB_imputation.png",
            "studyB_motion_comparison.png"} <= {p.name for p in tmp_path.iterdir()}
    assert not (tmp_path / "studyA_cv.png").exists()
    capsys.readouterr()
    assert mod.main(["--studies", "D", "--out", str(tmp_path)]) == 2
    assert "allowed" in capsys.readouterr().err


def test_sensitivity_pairs_aimpc_against_each_baseline():
    """``analysis/sensitivity.py``'s paired comparison of the NV's cost increase in study A."""
    mod = analysis_module("sensitivity")

    def rec(off, j):
        return {"offset": off, "dv_ego": 0.0, "dv_nv": 0.0, "nv_cost_increase": j}

    rows = [{"study": "A", "method": "cv", "records": [rec(0, 10.0), rec(1, 4.0), rec(2, 0.0)]},
            {"study": "A", "method": "ca", "records": [rec(0, 1.0), rec(1, 4.0), rec(2, 0.0)]},
            {"study": "A", "method": "aimpc",
             "records": [rec(0, 5.0), rec(1, 4.001), rec(2, 3.0)]}]
    cv, ca = mod._paired_nv_cost(rows)
    assert (cv["lower"], cv["equal"], cv["higher"]) == (1, 1, 1)
    assert cv["n_reduction"] == 2 and cv["median_reduction_pct"] == pytest.approx(
        np.median([50.0, -0.025]))
    assert (ca["lower"], ca["equal"], ca["higher"]) == (0, 1, 2)
