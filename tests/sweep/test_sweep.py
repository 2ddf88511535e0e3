"""aimpc sweep: context-reset runner, scenario space, statistics, Parquet rows, executors,
failed rows, kill-and-resume, Dask LocalCluster, the command line."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow", reason="the sweep needs the [sweep] extra (pyarrow)")

from aimpc_drake.cli import main  # noqa: E402
from aimpc_drake.params import SweepSpace, SweepStats, load_scenario  # noqa: E402
from aimpc_drake.simulate import run_closed_loop  # noqa: E402
from aimpc_drake.sweep import report  # noqa: E402
from aimpc_drake.sweep.engine import execute  # noqa: E402
from aimpc_drake.sweep.runner import LoopRunner, structure_key  # noqa: E402
from aimpc_drake.sweep.space import build_scenarios, random_overrides  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402
from aimpc_drake.sweep.study import plan, provenance  # noqa: E402

from tests.helpers import REPO_ROOT, TEST_BACKEND, analysis_module  # noqa: E402

HOOKS = "tests.sweep._hooks"
# Runs compared for equality must not depend on wall time: a per-step limit far above any solve
# (the default, ego_mpc.solve_time_limit_s = 1 s, can bind on a loaded machine).
NO_LIMIT_S = 600.0


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")])
    return env


# --- the runner: one diagram per structure, re-run by resetting the Context ----------------

def test_context_reset_rerun_equals_fresh_build():
    """A re-used diagram, after runs of other scenarios, gives exactly the fresh run."""
    A = load_scenario("A").replace(sim={"duration_s": 2.0})
    A2 = A.replace(initial={"ego_v0_m_s": 12.5, "nv_offset_m": -6.0, "nv_v0_m_s": 9.0})
    runner = LoopRunner(TEST_BACKEND, NO_LIMIT_S)
    for method in ("aimpc", "cv"):
        for sc in (A, A2, A):
            got = runner.run(sc, method)
            ref = run_closed_loop(sc, method, TEST_BACKEND, time_limit_s=NO_LIMIT_S)
            assert np.array_equal(got.ego, ref.ego) and np.array_equal(got.nv, ref.nv)
            assert got.metrics == ref.metrics
            assert [s.status for s in got.steps] == [s.status for s in ref.steps]
    # Initial states live in the Context: 2 methods x 1 structure = 2 diagrams for 6 runs.
    assert runner.builds == 2
    assert structure_key(A) == structure_key(A2)
    assert structure_key(A) != structure_key(A.replace(nv_mpc={"q": (0.0, 0.0, 1.0)}))


# --- the scenario space -----------------------------------------------------------------

def test_random_samples_reproducible_and_in_range():
    sp = SweepSpace()
    a, _ = build_scenarios(samples=30, seed=7)
    b, _ = build_scenarios(samples=10, seed=7)
    assert [s["scenario"] for s in a[:10]] == [s["scenario"] for s in b]  # N extends, same seed
    c, _ = build_scenarios(samples=10, seed=8)
    assert [s["hash"] for s in c] != [s["hash"] for s in b]
    lattice = {tuple(round(w, 12) for w in q) for q in sp.weight_points()}
    assert len(lattice) == 28 and (0.0, 1.0, 0.0) in lattice
    for s in a:
        ini = s["scenario"]["initial"]
        assert sp.ego_v0_m_s[0] <= ini["ego_v0_m_s"] <= sp.ego_v0_m_s[1]
        assert sp.nv_offset_m[0] <= ini["nv_offset_m"] <= sp.nv_offset_m[1]
        assert tuple(s["scenario"]["nv_mpc"]["q"]) in lattice
    assert random_overrides(sp, 7, 3) == a[3]["overrides"]


def test_grid_file(tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text("base: B\ngrid:\n  ego_speed: [9, 11]\n  nv_offset: {start: -4, stop: 4, "
                 "step: 4}\n  road.ramp_end_m: {start: 80, stop: 95, num: 2}\n"
                 "set:\n  sim.duration_s: 2.0\n")
    scs, spec = build_scenarios(grid=g)
    assert len(scs) == 2 * 3 * 2 and spec["kind"] == "grid"
    offs = sorted({s["scenario"]["initial"]["nv_offset_m"] for s in scs})
    assert offs == [-4.0, 0.0, 4.0]
    assert {s["scenario"]["road"]["ramp_end_m"] for s in scs} == {80.0, 95.0}
    assert all(s["scenario"]["nv_mpc"]["q"] == [0.0, 0.0, 1.0] for s in scs)  # B's NV
    assert all(s["scenario"]["sim"]["duration_s"] == 2.0 for s in scs)


@pytest.mark.parametrize("text, needle", [
    ("grid: {}\n", "non-empty 'grid:'"),
    ("grid:\n  ego_speed: {start: 1, stop: 2}\n", "grid.ego_speed"),
    ("grid:\n  ego_speed: [9, 99]\n", "initial.ego_v0_m_s = 99"),
    ("grid:\n  nv_weights: [[1, 1, 1]]\n", "nv_mpc.q"),
    ("grid:\n  no_such.field: [1]\n", "unknown scenario key"),
    ("grid:\n  x: [1]\nextra: 1\n", "unknown key(s) extra"),
    # the base scenario and the number of NVs as dimensions (test_sweep_knv.py)
    ("grid:\n  scenario: [A, nope]\n", "grid.scenario: scenario 'nope'"),
    ("grid:\n  scenario: [1]\n", "grid.scenario"),
    ("base: A\ngrid:\n  scenario: [B]\n", "not both"),
    ("grid:\n  n_nv: [0, 2]\n", "grid.n_nv: allowed integers 1 to 6"),
    ("grid:\n  n_nv: [7]\n", "grid.n_nv"),
    ("grid:\n  n_nv: [1.5]\n", "grid.n_nv"),
    ("grid:\n  n_nv: [true]\n", "grid.n_nv"),
    ("grid:\n  nv_spacing: [20]\n", "give n_nv too"),
    ("grid:\n  n_nv: [2]\n  nv_spacing: [-1]\n", "grid.nv_spacing"),
    ("grid:\n  n_nv: [2]\n  nv_speed_delta: [.inf]\n", "grid.nv_speed_delta"),
    ("grid:\n  n_nv: [2]\n  nv_spacing: [2]\n", "bodies overlap"),
    ("base: gap\ngrid:\n  nv_offset: [-20]\n", "front to back"),
])
def test_grid_errors_one_line(tmp_path, text, needle):
    g = tmp_path / "g.yaml"
    g.write_text(text)
    with pytest.raises(ValueError) as exc:
        build_scenarios(grid=g)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


# --- statistics ---------------------------------------------------------------------------

def test_wilson_bootstrap_sign_test():
    # Wilson 95 %: textbook values (Newcombe 1998): 0/10 -> [0, 0.2775]; 5/10 -> [.2366, .7634]
    _, lo, hi = report.wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    p, lo, hi = report.wilson(5, 10)
    assert p == 0.5 and lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634,
                                                                                       abs=1e-4)
    assert report.wilson(0, 0) == (None, None, None)
    # Sign test: 9 wins, 1 loss -> p = 2 * 11/1024
    assert report.sign_test(9, 1) == pytest.approx(22 / 1024)
    assert report.sign_test(0, 0) is None
    # Bootstrap: covers the mean of a normal sample, reproducible, width ~ 2 * 1.96 sigma/sqrt(n)
    x = np.random.default_rng(1).normal(3.0, 2.0, 400)
    m, lo, hi, n = report.bootstrap_mean(x)
    assert n == 400 and lo < m < hi and lo < 3.0 < hi
    assert hi - lo == pytest.approx(2 * 1.96 * 2.0 / 20, rel=0.2)
    assert report.bootstrap_mean(x) == (m, lo, hi, n)
    assert report.bootstrap_mean([None, float("nan")])[3] == 0


def _row(sid, method, merged, jerk, **kw):
    return {"scenario_id": sid, "method": method, "status": "ok", "merged": merged,
            "outcome": "behind" if merged else "stuck", "collision": False,
            "ran_off_ramp": False, "ego_rms_jerk": jerk, "steps": 20, "steps_not_optimal": 0,
            "p.initial.ego_v0_m_s": 10.0, "p.initial.nv_v0_m_s": 12.0,
            "p.initial.nv_offset_m": 0.0, "solve_ms": [1.0, 2.0], **kw}


def test_summary_paired_and_failure_region():
    rows = []
    for i in range(10):
        rows.append(_row(f"s{i}", "aimpc", True, 1.0))
        rows.append(_row(f"s{i}", "cv", i >= 7, 2.0 if i < 8 else 1.0))
    rows.append({"scenario_id": "s10", "method": "cv", "status": "failed", "error": "X: boom"})
    s = report.summarize(rows, ["aimpc", "cv"])
    cv = s["methods"]["cv"]
    assert cv["runs"] == 10 and cv["failed"] == 1 and cv["failure_reasons"] == {"X: boom": 1}
    assert cv["rates"]["merged"]["k"] == 3 and cv["rates"]["merged"]["n"] == 10
    pj = s["paired"]["cv"]["ego_rms_jerk"]
    assert (pj["wins"], pj["ties"], pj["losses"]) == (8, 2, 0)
    assert pj["sign_test_p"] == pytest.approx(2 / 256)
    pm = s["paired"]["cv"]["merged"]
    assert (pm["wins"], pm["ties"], pm["losses"]) == (7, 3, 0)
    there = s["failure_region"]["cv"]["aimpc_merges_there"]
    assert (there["k"], there["n"]) == (7, 7)
    assert s["methods"]["aimpc"]["solve_ms"]["max"] == 2.0
    text = report.format_text(s)
    assert "cv unable to merge in 7/10; aimpc merges in 7/7" in text
    assert "aimpc: no failures (merges in all 10 runs)" in text


def test_failure_map_without_failures_says_so(tmp_path):
    """Every run merges: the failure map's panel and the text report say "no failures"."""
    from aimpc_drake.viz import sweep_plots

    rows = [_row(f"s{i}", m, True, 1.0) for i in range(4) for m in ("aimpc", "cv")]
    said = []
    real_text = sweep_plots.plt.Axes.text

    def text(ax, x, y, s, *a, **k):
        said.append(s)
        return real_text(ax, x, y, s, *a, **k)

    import unittest.mock as um
    with um.patch.object(sweep_plots.plt.Axes, "text", text):
        p = sweep_plots.plot_failure_map(rows, tmp_path, ["aimpc", "cv"], "aimpc")
    assert p is not None and p.stat().st_size > 1000
    assert said == ["no failures:\ncv merges in all 4 runs"]
    assert "cv: no failures (merges in all 4 runs)" in report.format_text(
        report.summarize(rows, ["aimpc", "cv"]))


# --- rows on disk --------------------------------------------------------------------------

def test_store_rows_survive_and_dedupe(tmp_path):
    st = RowStore(tmp_path)
    st.write({"scenario_id": "a", "method": "cv", "status": "failed", "scenario_hash": "h",
              "x": None})
    st.write({"scenario_id": "b", "method": "cv", "status": "ok", "scenario_hash": "h",
              "x": 1.5, "solve_ms": [1.0]})
    (tmp_path / "rows" / ".part-half-written.parquet.tmp").write_bytes(b"PAR1garbage")
    assert st.done() == {("a", "cv"): ("failed", "h"), ("b", "cv"): ("ok", "h")}
    st.compact()
    assert not list((tmp_path / "rows").glob("part-*.parquet"))
    st.write({"scenario_id": "a", "method": "cv", "status": "ok", "scenario_hash": "h",
              "x": 2})  # a retried row replaces the failed one
    rows = {r["scenario_id"]: r for r in RowStore(tmp_path).read_rows()}
    assert rows["a"]["status"] == "ok" and rows["a"]["x"] == 2.0 and rows["b"]["x"] == 1.5


# --- executors, failed rows ----------------------------------------------------------------

def _tasks(n=3, methods=("cv",), duration=0.8):
    scs, _ = build_scenarios(samples=n, seed=3, duration_s=duration)
    return plan(scs, list(methods), TEST_BACKEND, NO_LIMIT_S, provenance())


def test_failed_row_from_exception_and_from_a_dead_worker(tmp_path):
    tasks = _tasks(3)
    st = RowStore(tmp_path / "raise")
    stats = execute(tasks, st, workers=0, quiet=True, fn_path=f"{HOOKS}:raise_on_index_1")
    rows = {r["index"]: r for r in st.read_rows()}
    assert stats.rows == 3 and stats.failed == 1
    assert rows[1]["status"] == "failed" and "no-such-method" in rows[1]["error"]
    assert rows[1]["p.initial.ego_v0_m_s"] == tasks[1]["scenario"]["initial"]["ego_v0_m_s"]
    assert rows[0]["status"] == rows[2]["status"] == "ok"
    # A worker process that dies mid-task: its row is failed, the pool replaces it, goes on.
    st = RowStore(tmp_path / "crash")
    stats = execute(tasks, st, workers=2, quiet=True, fn_path=f"{HOOKS}:crash_on_index_1")
    rows = {r["index"]: r for r in st.read_rows()}
    assert len(rows) == 3 and stats.worker_restarts == 1
    assert rows[1]["status"] == "failed" and "WorkerDied" in rows[1]["error"]
    assert "exit code 3" in rows[1]["error"]
    assert rows[0]["status"] == rows[2]["status"] == "ok"


def test_pool_rows_equal_inline_rows(tmp_path):
    tasks = _tasks(2, methods=("aimpc", "ca"))
    a, b = RowStore(tmp_path / "a"), RowStore(tmp_path / "b")
    execute(tasks, a, workers=0, quiet=True)
    execute(tasks, b, workers=2, quiet=True)
    keys = ("merged", "merge_time_s", "ego_rms_jerk", "min_gap_m", "nv_cost_increase",
            "imputation_error_final", "step_status_counts")
    ra = {(r["scenario_id"], r["method"]): r for r in a.read_rows()}
    rb = {(r["scenario_id"], r["method"]): r for r in b.read_rows()}
    assert set(ra) == set(rb) and len(ra) == 4
    for k in ra:
        assert ra[k]["status"] == "ok"
        assert {c: ra[k][c] for c in keys} == {c: rb[k][c] for c in keys}


def test_pool_workers_fork_from_one_single_threaded_server(tmp_path, monkeypatch):
    """Where the platform has a fork server, the local pool's workers are forked from one per
    calling process (pydrake imported there once, the second pool reuses it), the server runs
    a single thread, and each worker sees the caller's environment at its pool's start; with
    OpenBLAS threads asked for, the workers are spawned instead."""
    import multiprocessing as mp
    from multiprocessing import forkserver

    from aimpc_drake.sweep import engine

    if "forkserver" not in mp.get_all_start_methods():
        assert engine.START_METHOD is None and engine.pool_context().get_start_method() == "spawn"
        return
    assert engine.START_METHOD == "forkserver"
    tasks = _tasks(2)
    parents = set()
    for mark in ("one", "two"):
        monkeypatch.setenv("AIMPC_TEST_MARK", mark)
        st = RowStore(tmp_path / mark)
        stats = execute(tasks, st, workers=2, quiet=True, fn_path=f"{HOOKS}:environment_row")
        rows = st.read_rows()
        assert stats.rows == 2 and [r["mark"] for r in rows] == [mark, mark]
        assert len({r["pid"] for r in rows}) == 2 and os.getpid() not in {r["pid"] for r in rows}
        parents |= {r["ppid"] for r in rows}
    server = getattr(forkserver._forkserver, "_forkserver_pid", None)   # CPython's, private
    assert len(parents) == 1 and os.getpid() not in parents
    if server is not None:
        assert parents == {server}
        proc = Path(f"/proc/{server}")
        if proc.exists():   # Linux
            threads = [x for x in (proc / "status").read_text().splitlines()
                       if x.startswith("Threads:")]
            assert threads == ["Threads:\t1"]
            assert "pydrake" in (proc / "maps").read_text()   # preloaded
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert engine.pool_context().get_start_method() == "spawn"


def test_dask_local_cluster(tmp_path):
    pytest.importorskip("distributed", reason="the Dask executor needs the [sweep] extra")
    from aimpc_drake.sweep.engine import DASK_WORKER_CONFIG

    tasks = _tasks(2, methods=("cv",))
    a, b = RowStore(tmp_path / "a"), RowStore(tmp_path / "b")
    execute(tasks, a, workers=0, quiet=True)
    # The real task's rows, with the dask settings of the worker that ran them (one cluster).
    stats = execute(tasks, b, dask_local=1, quiet=True, fn_path=f"{HOOKS}:dask_worker_settings")
    assert stats.executor == "dask" and stats.workers == 1 and stats.rows == 2
    ra = {r["scenario_id"]: r for r in a.read_rows()}
    rb = {r["scenario_id"]: r for r in b.read_rows()}
    assert set(ra) == set(rb)
    for k in ra:
        assert rb[k]["status"] == "ok"
        assert rb[k]["ego_rms_jerk"] == ra[k]["ego_rms_jerk"]
        assert rb[k]["merge_time_s"] == ra[k]["merge_time_s"]
        assert 0 < rb[k]["cpu_s"] <= rb[k]["wall_s"] + 0.05   # the run's own CPU time
        # The LocalCluster's workers run with the engine's settings (the profiler off) ...
        assert rb[k]["profile_enabled"] is False
        assert rb[k]["tick_interval"] == DASK_WORKER_CONFIG["distributed.admin.tick.interval"]
    # ... or with Dask's defaults when asked.
    c = RowStore(tmp_path / "c")
    execute(tasks[:1], c, dask_local=1, quiet=True, fn_path=f"{HOOKS}:dask_worker_settings",
            dask_worker_config={})
    (row,) = c.read_rows()
    assert row["status"] == "ok" and row["profile_enabled"] is True


def test_dask_scheduler_over_tls(tmp_path, capsys):
    """A TLS scheduler and worker on 127.0.0.1 (Dask's temporary self-signed certificates, which
    need the cryptography package); the sweep connects with --tls-* and runs through it.  Bounded:
    the cluster is closed on the way out and an alarm stops the test after 120 s."""
    pytest.importorskip("distributed", reason="the Dask executor needs the [sweep] extra")
    pytest.importorskip("cryptography", reason="Security.temporary() needs cryptography")
    import logging

    from distributed import LocalCluster
    from distributed.security import Security

    sec = Security.temporary()
    pem = {"ca": sec.tls_ca_file, "cert": sec.tls_client_cert, "key": sec.tls_client_key}
    files = {}
    for name, text in pem.items():
        files[name] = tmp_path / f"{name}.pem"
        files[name].write_text(text)

    def too_long(*_):
        raise TimeoutError("the TLS sweep took longer than 120 s")

    old = signal.signal(signal.SIGALRM, too_long)
    signal.alarm(120)
    try:
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tls://",
                          host="127.0.0.1", security=sec, dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster:
            addr = cluster.scheduler_address
            assert addr.startswith("tls://127.0.0.1:")
            rc = main(["sweep", "--samples", "1", "--seed", "1", "--methods", "cv",
                       "--duration", "0.8", "--backend", TEST_BACKEND, "--scheduler", addr,
                       "--tls-ca-file", str(files["ca"]), "--tls-cert", str(files["cert"]),
                       "--tls-key", str(files["key"]), "--out", str(tmp_path / "sw"),
                       "--json", "--no-plots"])
            # The scheduler checks client certificates: one its CA did not sign does not get in.
            from distributed import Client

            stranger = Security.temporary()
            with pytest.raises((OSError, TimeoutError)):
                Client(addr, timeout=2, security=Security(
                    tls_ca_file=pem["ca"], tls_client_cert=stranger.tls_client_cert,
                    tls_client_key=stranger.tls_client_key, require_encryption=True))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    ex = json.loads(cap.out)["execution"]
    assert ex["executor"] == "dask" and ex["workers"] == 1
    assert ex["ran"] == 1 and ex["failed"] == 0


@pytest.mark.parametrize("argv, needle", [
    (["--scheduler", "tls://127.0.0.1:1"], "give --tls-ca-file and --tls-cert"),
    (["--scheduler", "tcp://127.0.0.1:1", "--tls-cert", "c.pem"], "are for --scheduler tls://"),
    (["--tls-ca-file", "ca.pem"], "are for --scheduler tls://"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-cert", "c.pem"], "--tls-ca-file is missing"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "/no/ca.pem", "--tls-cert",
      "/no/c.pem"], "no such file"),
])
def test_tls_settings_refused_in_one_line_before_connecting(tmp_path, capsys, monkeypatch, argv,
                                                           needle):
    for k in ("CA_FILE", "CLIENT__CERT", "CLIENT__KEY"):
        monkeypatch.delenv(f"DASK_DISTRIBUTED__COMM__TLS__{k}", raising=False)
    rc = main(["sweep", "--samples", "1", "--methods", "cv", *argv, "--out",
               str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


# --- kill and resume -----------------------------------------------------------------------

def test_kill_and_resume_loses_only_rows_in_flight(tmp_path, capsys):
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "aimpc_drake.cli", "sweep", "--samples", "4", "--seed", "5",
           "--methods", "cv,ca", "--duration", "2.0", "--backend", TEST_BACKEND,
           "--time-limit", str(NO_LIMIT_S),
           "--workers", "1", "--out", str(out), "--no-plots", "--json"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    parts = out / "rows"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(parts.glob("part-*.parquet"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {(r["scenario_id"], r["method"]): r["wall_s"] for r in RowStore(out).read_rows()}
    assert 3 <= len(before) < 8, "the sweep must be killed mid-way"
    # The resume in-process and inline (the killed sweep above is a real process with a pool
    # worker; how the rest is run is not what is tested, and --workers is not the sweep's identity).
    capsys.readouterr()
    rc = main(cmd[3:] + ["--resume", "--workers", "0"])
    text, err = capsys.readouterr()
    assert rc == 0, err
    summary = json.loads(text)
    ex = summary["execution"]
    assert ex["skipped_done"] == len(before) and ex["ran"] == 8 - len(before)
    rows = RowStore(out).read_rows()
    assert len(rows) == 8 and len({(x["scenario_id"], x["method"]) for x in rows}) == 8
    after = {(x["scenario_id"], x["method"]): x["wall_s"] for x in rows}
    assert all(after[k] == v for k, v in before.items())  # kept, not re-run
    assert (out / "rows.parquet").exists() and not list(parts.glob("part-*.parquet"))
    # A different sweep in the same directory is refused.
    assert main(["sweep", "--samples", "4", "--seed", "6", "--methods", "cv", "--out", str(out),
                 "--resume", "--json"]) == 2


# --- the command line ------------------------------------------------------------------------

def test_cli_sweep_json_and_figures(tmp_path, capsys):
    out = tmp_path / "sw"
    rc = main(["sweep", "--samples", "2", "--seed", "1", "--methods", "aimpc,cv",
               "--duration", "1.6", "--backend", TEST_BACKEND, "--workers", "0", "--out",
               str(out), "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)  # exactly one JSON object
    assert set(s["methods"]) == {"aimpc", "cv"} and s["scenarios"] == 2
    assert s["methods"]["aimpc"]["runs"] == 2 and "cv" in s["paired"]
    assert s["methods"]["aimpc"]["rates"]["merged"]["n"] == 2
    for f in s["figures"]:
        assert Path(f).stat().st_size > 1000
    assert json.loads((out / "summary.json").read_text())["scenarios"] == 2
    txt = (out / "summary.txt").read_text()  # the report's text, as printed without --json
    assert txt.startswith(report.format_text(s))
    assert "paired aimpc vs cv" in txt and "runs (0 failed" in txt
    # Refuses to mix into an existing sweep without --resume; --report-only re-reads it.
    assert main(["sweep", "--samples", "2", "--seed", "1", "--methods", "cv", "--out",
                 str(out)]) == 2
    assert main(["sweep", "--report-only", "--out", str(out), "--no-plots"]) == 0
    assert "paired aimpc vs cv" in capsys.readouterr().out


@pytest.mark.parametrize("argv, needle", [
    (["--samples", "0"], "--samples 0"),
    (["--samples", "2", "--methods", "aimpc,warp"], "--methods"),
    (["--grid", "/no/such/grid.yaml"], "--grid"),
    (["--samples", "2", "--methods", "cv,cv"], "repeated"),
    ([], "--grid FILE.yaml or --samples N"),
    (["--samples", "2", "--duration", "-1"], "--duration"),
])
def test_cli_sweep_bad_input(tmp_path, capsys, argv, needle):
    rc = main(["sweep", *argv, "--out", str(tmp_path / "o"), "--workers", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_methods_list_keeps_fixed_weights_together():
    from aimpc_drake.cli.sweep import _methods

    assert _methods("aimpc,cv,fixed:0,1,0,ca") == ["aimpc", "cv", "fixed:0,1,0", "ca"]
    assert _methods("fixed:0.5,0.5,0,fixed:1,0,0") == ["fixed:0.5,0.5,0", "fixed:1,0,0"]


def test_sweep_doc_tables_are_the_committed_default_study():
    """docs/sweep.md's tables are analysis/sweep_tables.py's output on the committed rows."""
    mod = analysis_module("sweep_tables")
    d = REPO_ROOT / "results" / "sweep_default"
    summary = json.loads((d / "summary.json").read_text())
    rows = RowStore(d).read_rows()
    assert len(rows) == 4000 and all(r["status"] == "ok" for r in rows)
    # The committed summary is the report of the committed rows.
    again = report.summarize(rows, list(summary["methods"]),  # rates and pairs need no
                             st=SweepStats(bootstrap_resamples=100))  # bootstrap
    assert again["methods"]["aimpc"]["rates"] == summary["methods"]["aimpc"]["rates"]
    assert again["paired"] == summary["paired"]
    text = mod.tables(summary)
    page = (REPO_ROOT / "docs" / "sweep.md").read_text()
    assert text[:text.index("Unable to merge, and what")].rstrip() in page
    region = mod.region_table(rows, list(summary["methods"]))
    for line in region.splitlines():
        if line.startswith("| aimpc") or line.startswith("| cv"):
            assert line in page
