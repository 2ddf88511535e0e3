"""analysis/throughput.py: its result comparison finds differences, its summary reads the
per-loop times right (the timed child processes are exercised by the benchmark itself);
analysis/compiled_kernel_probe.py refuses what it cannot run."""

import sys

import pytest

from tests.helpers import analysis_module

thr = analysis_module("throughput")


def test_flatten_treats_one_element_lists_as_scalars():
    flat = thr.flatten({"a": [1.5], "b": {"c": [1, 2]}, "d": "x", "e": [[3.0]]})
    assert flat == {"a": 1.5, "b.c[0]": 1, "b.c[1]": 2, "d": "x", "e[0]": 3.0}


def test_compare_results_reports_every_kind_of_difference():
    a = {"L/aimpc": {"x": 1.0, "s": "optimal", "m": True, "n": float("nan")},
         "L/cv": {"x": 2.0}}
    same = {"L/aimpc": {"x": 1.0 + 5e-7, "s": "optimal", "m": True, "n": float("nan")},
            "L/cv": {"x": 2.0}}
    assert thr.compare_results(a, same, 1e-6)["differences"] == 0
    b = {"L/aimpc": {"x": 1.0 + 2e-6, "s": "fallback", "m": False, "n": float("nan"),
                     "extra": 0.0}}
    res = thr.compare_results(a, b, 1e-6)
    what = {d.get("leaf", d.get("what")) for d in res["list"]}
    assert what == {"x", "s", "m", "extra", "missing in B"}
    assert res["differences"] == 5


def test_summarise_medians_per_K_and_ratio_inputs():
    runs = [{"times": {"a/cv": {"K": 1, "wall": [0.1, 0.3], "cpu": [0.1, 0.2]},
                       "b/cv": {"K": 1, "wall": [0.5], "cpu": [0.4]},
                       "c/cv": {"K": 3, "wall": [1.0], "cpu": [0.9]}}}]
    s = thr.summarise(runs)
    assert s["1"]["loops"] == 2 and s["1"]["timed_runs"] == 3
    assert s["1"]["wall_median_of_loop_medians_s"] == pytest.approx(0.35)  # (0.2 + 0.5) / 2
    assert s["1"]["wall_sum_s"] == pytest.approx(0.9)
    assert s["1"]["wall_median_of_loop_minima_s"] == pytest.approx(0.3)  # (0.1 + 0.5) / 2
    assert s["3"]["cpu_median_s"] == pytest.approx(0.9)


def test_bad_counts_exit_2(tmp_path):
    with pytest.raises(SystemExit) as e:
        thr.main(["--rounds", "0", "--out", str(tmp_path)])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        thr.main(["--a", str(tmp_path), "--out", str(tmp_path)])
    assert e.value.code == 2


def test_instruction_dumps_read_per_loop(tmp_path):
    """--instructions: callgrind's per-loop dumps (named K<K>~key) are read and summarised."""
    (tmp_path / "cg.7").write_text("desc: Trigger: Program termination\ntotals: 0\n")
    (tmp_path / "cg.7.1").write_text("desc: Trigger: dump K1~k1-A/cv\nsummary: 0\ntotals: 300\n")
    (tmp_path / "cg.7.2").write_text("desc: Trigger: dump K1~k1-B/ca\ntotals: 100\n")
    (tmp_path / "cg.7.3").write_text("desc: Trigger: dump K3~k3-platoon/cv\ntotals: 900\n")
    counts = thr.read_dumps(tmp_path)
    assert counts == {"k1-A/cv": (1, 300), "k1-B/ca": (1, 100), "k3-platoon/cv": (3, 900)}
    s = thr.instruction_summary(counts)
    assert s["1"] == {"loops": 2, "median": 200.0, "sum": 400.0} and s["3"]["sum"] == 900.0


def test_paired_ratios_take_each_loops_median_over_rounds():
    """The lock-step figure: per loop the median of its rounds' A / B ratios, then per K the
    median over loops (a round that is slow for both of a pair moves neither)."""
    def rnd(times):
        return {"times": {k: {"K": K, "wall": [c], "cpu": [c]} for k, (K, c) in times.items()}}
    ra = [rnd({"a/cv": (1, 4.0), "b/cv": (1, 9.0), "p/cv": (3, 6.0)}),
          rnd({"a/cv": (1, 8.0), "b/cv": (1, 3.0), "p/cv": (3, 6.0)}),
          rnd({"a/cv": (1, 1.0), "b/cv": (1, 3.0), "p/cv": (3, 6.0)})]
    rb = [rnd({"a/cv": (1, 1.0), "b/cv": (1, 3.0), "p/cv": (3, 3.0)}),
          rnd({"a/cv": (1, 2.0), "b/cv": (1, 1.0), "p/cv": (3, 2.0)}),
          rnd({"a/cv": (1, 1.0), "b/cv": (1, 1.0), "p/cv": (3, 3.0)})]
    got = thr.paired_ratios(ra, rb)
    # a: ratios 4, 4, 1 -> 4; b: 3, 3, 3 -> 3; median over loops 3.5
    assert got["1"] == {"median": 3.5, "min": 3.0, "max": 4.0, "loops": 2,
                        "by_method": {"cv": 3.5}}
    assert got["3"]["median"] == 2.0   # 2, 3, 2
    ra[0]["times"]["a/aimpc"] = {"K": 1, "wall": [5.0], "cpu": [5.0]}
    rb[0]["times"]["a/aimpc"] = {"K": 1, "wall": [2.0], "cpu": [2.0]}
    by = thr.paired_ratios(ra, rb)["1"]["by_method"]
    assert by == {"cv": 3.5, "aimpc": 2.5} and thr.paired_ratios(ra, rb)["1"]["loops"] == 3


def test_lockstep_child_that_fails_reports_its_error(tmp_path):
    """A checkout whose package cannot run: the benchmark stops with the child's error, not a
    hang or a traceback of its own."""
    bad = tmp_path / "bad"
    (bad / "aimpc_drake").mkdir(parents=True)
    (bad / "aimpc_drake" / "__init__.py").write_text("raise ImportError('broken checkout')\n")
    kid = thr.LockstepChild(bad, {"random1": 0, "random3": 0, "seed": 0, "methods": ["cv"],
                                  "reps": 1}, tmp_path, "A")
    with pytest.raises(SystemExit, match="broken checkout"):
        kid.ready()
    kid.err.close()


def test_compiled_kernel_probe_refuses_without_numba_or_with_bad_counts(monkeypatch, capsys):
    """The probe of a compiled dual bound needs numba, which the package does not: without it,
    and with a count below 1, one line on stderr and exit status 2 (no closed loop runs)."""
    probe = analysis_module("compiled_kernel_probe")
    assert probe.main(["--loops", "0"]) == 2
    assert "at least 1" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "numba", None)   # import numba raises ImportError
    assert probe.main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs numba" in err[0]
