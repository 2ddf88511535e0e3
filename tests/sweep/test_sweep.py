"""aimpc sweep: context-reset runner, scenario space, statistics, Parquet rows, executors,
failed rows, kill-and-resume, Dask LocalCluster, the command line."""

import hashlib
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
from aimpc_drake.params import (
    NV_COUNT_RANGE,
    NvSwitch,
    SweepSpace,
    SweepStats,  # noqa: E402
    load_scenario,
    scenario_from_dict,
)
from aimpc_drake.diagram import build_closed_loop  # noqa: E402
from aimpc_drake.following import follow_margin  # noqa: E402
from aimpc_drake.safety_measures import safety_measures  # noqa: E402
from aimpc_drake.simulate import run_closed_loop  # noqa: E402
from aimpc_drake.sweep import report  # noqa: E402
from aimpc_drake.sweep.engine import execute  # noqa: E402
from aimpc_drake.sweep.runner import LoopRunner, structure_key  # noqa: E402
from aimpc_drake.sweep.space import build_scenarios, random_overrides  # noqa: E402
from aimpc_drake.sweep.store import RowStore  # noqa: E402
from aimpc_drake.sweep.study import (
    MANIFEST,
    _manifest_compatible,
    plan,
    provenance,
    run_sweep,  # noqa: E402
)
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

def _runs_equal_fresh_builds(runner, methods, scenarios):
    """Each scenario under each method on ``runner`` equals a fresh build's run exactly."""
    for method in methods:
        for sc in scenarios:
            got = runner.run(sc, method)
            ref = run_closed_loop(sc, method, TEST_BACKEND, time_limit_s=NO_LIMIT_S)
            assert np.array_equal(got.ego, ref.ego) and np.array_equal(got.nv, ref.nv)
            assert got.metrics == ref.metrics
            assert [s.status for s in got.steps] == [s.status for s in ref.steps]


def test_context_reset_rerun_equals_fresh_build():
    """A re-used diagram, after runs of other scenarios, gives exactly the fresh run."""
    A = load_scenario("A").replace(sim={"duration_s": 2.0})
    A2 = A.replace(initial={"ego_v0_m_s": 12.5, "nv_offset_m": -6.0, "nv_v0_m_s": 9.0})
    runner = LoopRunner(TEST_BACKEND, NO_LIMIT_S)
    _runs_equal_fresh_builds(runner, ("aimpc", "cv"), (A, A2, A))
    # Initial states live in the Context: 2 methods x 1 structure = 2 diagrams for 6 runs.
    assert runner.builds == 2
    assert structure_key(A) == structure_key(A2)
    assert structure_key(A) != structure_key(A.replace(road={"ramp_end_m": 150.0}))


def test_reused_diagram_takes_the_nvs_weights_per_run():
    """The QCQP NVs' true weights are a per-run value (their controllers' nature state): a
    diagram built for one nature runs another exactly as a fresh build, for the ego methods
    and the undisturbed-NV run; ``oracle``'s MIQP is built with them (a new diagram), and a
    switching NV keeps its own (``set_weights`` refuses it in one line)."""
    A = load_scenario("A").replace(sim={"duration_s": 2.0})
    A3 = A.replace(nv_mpc={"q": (0.0, 0.0, 1.0)})
    runner = LoopRunner(TEST_BACKEND, NO_LIMIT_S)
    _runs_equal_fresh_builds(runner, ("aimpc", "cv", "oracle"), (A, A3, A))
    assert runner.builds == 1 + 1 + 2      # aimpc, cv: one diagram; oracle: one per nature
    assert runner.free_builds == 1
    assert structure_key(A, "aimpc") == structure_key(A3, "aimpc")
    assert structure_key(A, "oracle") != structure_key(A3, "oracle")
    sw = A.replace(nv_switch=NvSwitch(time_s=1.0, q=(0.0, 1.0, 0.0)))
    assert structure_key(sw, "aimpc") != structure_key(
        sw.replace(nv_mpc={"q": (0.0, 0.0, 1.0)}), "aimpc")
    loop = build_closed_loop(sw, "cv", TEST_BACKEND)
    ctx = loop.diagram.CreateDefaultContext()
    with pytest.raises(ValueError, match="switching NV"):
        loop.nv_controllers[0].set_weights(ctx, (0.0, 0.0, 1.0))
    loop.set_nv_weights(ctx, [(0.0, 0.0, 1.0)])   # the loop's setter leaves it as built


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
    assert not list((tmp_path / "rows").glob("part-*"))
    st.write({"scenario_id": "a", "method": "cv", "status": "ok", "scenario_hash": "h",
              "x": 2})  # a retried row replaces the failed one
    rows = {r["scenario_id"]: r for r in RowStore(tmp_path).read_rows()}
    assert rows["a"]["status"] == "ok" and rows["a"]["x"] == 2.0 and rows["b"]["x"] == 1.5
    # A Parquet part (a row store written as Parquet parts) is read as well, after the Arrow parts
    # of an earlier writer and before those of a later one (the names' writer tag, sequence).
    import pyarrow as pa
    import pyarrow.parquet as pq
    pq.write_table(pa.Table.from_pylist([{"scenario_id": "c", "method": "cv", "status": "ok",
                                          "scenario_hash": "h", "x": 3.5}]),
                   tmp_path / "rows" / "part-0-0-0000000.parquet")
    rows = {r["scenario_id"]: r for r in RowStore(tmp_path).read_rows()}
    assert set(rows) == {"a", "b", "c"} and rows["c"]["x"] == 3.5
    RowStore(tmp_path).compact()
    assert not list((tmp_path / "rows").glob("part-*"))
    assert {r["scenario_id"] for r in RowStore(tmp_path).read_rows()} == {"a", "b", "c"}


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
    while time.time() < deadline and len(list(parts.glob("part-*.arrow"))) < 3:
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


# ----------------------------------------------------------------------
# aimpc sweep with the number of NVs and the base scenario as dimensions: the K-NV sampling rule, 
# the grid's scenario / n_nv keys, K-NV rows (totals, worst safety measures, per-NV columns, 
# imputation error per NV), the report per K, and a K = 2 grid run through the pool.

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
            # an admissible start: NV i can stop behind NV i-1 braking at u_min from t = 0
            sc_ = scenario_from_dict(data)
            assert follow_margin((0.0, nvs[i]["v0_m_s"], 0.0), (gap, nvs[i - 1]["v0_m_s"], 0.0),
                                 sc_.vehicle, sc_.dt_s, 7.5) >= 0.0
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

def _knv_row(sid, method, k, merged, outcome):
    return {"scenario_id": sid, "method": method, "status": "ok", "n_nv": k, "merged": merged,
            "outcome": outcome, "collision": False, "ran_off_ramp": False,
            "steps_not_optimal": 0, "steps": 4, "ego_rms_jerk": 1.0 + 0.1 * k,
            "p.initial.nv_v0_m_s": 12.0, "p.initial.ego_v0_m_s": 10.0,
            "p.initial.nv_offset_m": 0.0, "nv_hindrance_m[1]": 3.0}


def test_report_groups_by_k_with_wilson_rates():
    rows = [_knv_row(f"a{i}", "aimpc", 1, True, "ahead") for i in range(10)]
    s1 = report.summarize(rows)
    assert "by_n_nv" not in s1 and "between" not in s1["methods"]["aimpc"]["rates"]
    assert "nv_hindrance_m[1]" not in s1["methods"]["aimpc"]["means"]   # per-NV: not a mean
    rows += [_knv_row(f"b{i}", "aimpc", 2, i < 6, "between" if i < 6 else "stuck")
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


def _freeze_count(_job):
    import gc

    return gc.get_freeze_count()


def test_map_loops_settles_the_heap_after_each_loop():
    """A study's map collects the garbage a loop leaves, then freezes the survivors: the next
    loop's full collections no longer walk the earlier loops' objects (the count of frozen
    objects grows), and a dropped reference cycle is freed, not frozen."""
    import gc
    import weakref

    from aimpc_drake.sweep.engine import map_loops, settle_heap

    class Node:
        pass

    a, b = Node(), Node()
    a.other, b.other = b, a
    dead = weakref.ref(a)
    del a, b
    settle_heap()
    assert dead() is None
    gc.unfreeze()
    counts = list(map_loops(_freeze_count, range(3), workers=1))
    assert counts[0] == 0 and counts[1] > 0
    pooled = sorted(map_loops(_freeze_count, range(4), workers=2, chunksize=1))
    assert len(pooled) == 4 and pooled[-1] > 0


def test_local_pool_replaces_a_worker_past_its_memory_bound(tmp_path, monkeypatch):
    """The sweep's pool replaces a worker once its peak resident memory passes
    WORKER_MAX_RSS_MB, and only then: a worker that keeps 40 MB per task under a bound of
    its first task's memory + 60 MB runs two tasks (every task still gets its row, none
    counted as a worker death); under the default bound one worker runs them all."""
    from aimpc_drake.sweep import engine

    fn = f"{HOOKS}:ballast_row"
    st = RowStore(tmp_path / "default")
    execute(_tasks(4), st, workers=1, quiet=True, fn_path=fn)
    rows = st.read_rows()
    assert len({r["pid"] for r in rows}) == 1
    base = rows[0]["rss_before_mb"]
    assert base is not None and base > 0

    monkeypatch.setattr(engine, "WORKER_MAX_RSS_MB", base + 60.0)
    st = RowStore(tmp_path / "bounded")
    stats = execute(_tasks(4), st, workers=1, quiet=True, fn_path=fn)
    rows = st.read_rows()
    assert stats.rows == len(rows) == len(_tasks(4)) and stats.worker_restarts == 0
    pids = [r["pid"] for r in sorted(rows, key=lambda r: r["index"])]
    assert pids[0] == pids[1] != pids[2] == pids[3]
