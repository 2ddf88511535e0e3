"""Shared pytest set-up: a headless matplotlib backend, one BLAS thread, and the default suite
on two pytest-xdist workers.  Shared helpers live in ``tests/helpers.py`` (imported as a module,
never ``from conftest import``)."""

import os

import pytest

# As the package does (aimpc_drake/__init__.py), before numpy is first imported (by matplotlib).
# The xdist workers and every process a test starts inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

# Workers of a plain ``pytest`` (the README's command, the suite from ``testpaths``): two, the
# cores of the machine it is timed on (docs/testing.md), when they are free.  On a 2-core
# machine, idle, two workers cut the wall time; when the cores are taken they do not, and cost
# more CPU time than one process, so a busy machine runs the suite in one process.  Not ``-n auto``: a container may report the
# host's cores, and each worker holds its own pydrake (about 0.5 GB).
DEFAULT_WORKERS = 2
_CHOICE: list[str] = []       # the line pytest_report_header prints


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                                   # not Linux
        return os.cpu_count() or 1


def _default_workers() -> tuple[int, str]:
    """(workers, why): DEFAULT_WORKERS if the machine has them and the 1-minute load average
    is below its cores, else 0 (this process)."""
    cores = _cores()
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):                        # no load average (Windows)
        load = 0.0
    workers = min(DEFAULT_WORKERS, cores)
    if workers < 2:
        return 0, f"one process ({cores} core)"
    if load >= cores:
        return 0, (f"one process: load average {load:.1f} on {cores} cores "
                   f"(pytest -n {workers} to use workers anyway)")
    return workers, f"{workers} xdist workers (load average {load:.1f} on {cores} cores)"


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """``pytest`` alone runs the default suite on DEFAULT_WORKERS xdist workers where the cores
    are free (:func:`_default_workers`); anything the user chose wins: ``-n N`` (``-n 0``: in
    this process), ``-p no:xdist``, test paths or node ids (``pytest tests/x.py::y`` runs here,
    without workers' start-up), ``--pdb``, ``--collect-only``.  Without pytest-xdist installed
    (it is in the ``[test]`` extra) the suite runs in this process.  Workers are scheduled
    ``loadgroup`` unless ``--dist`` says otherwise (see pytest_collection_modifyitems)."""
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return                                               # an xdist worker, or no xdist
    if (config.option.numprocesses is None
            and config.args_source == pytest.Config.ArgsSource.TESTPATHS
            and not (config.option.usepdb or config.option.collectonly)):
        workers, why = _default_workers()
        config.option.numprocesses = workers
        _CHOICE.append(f"aimpc suite: {why}")
    if config.option.numprocesses and config.option.dist == "no":
        config.option.dist = "loadgroup"


def pytest_report_header(config):
    return list(_CHOICE)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under xdist, the tests of a module that share a module- or class-scoped fixture (one
    closed loop read by many tests) go to one worker (an ``xdist_group`` per module), so that
    the fixture is computed once, not once per worker; the other tests are spread one by one.
    With ``--dist loadgroup`` (the default here) the groups, the largest units that cannot be
    split, are handed out first and the single tests fill in after them (a shorter tail); the
    order within a module is kept, and a run without workers keeps the collection order."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    grouped = set()
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        defs = info.name2fixturedefs.values() if info is not None else ()
        if any(d.scope in ("module", "class", "package") for ds in defs for d in ds):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
            grouped.add(item.nodeid)
    # In a worker, setup_config has turned --dist loadgroup into the option ``loadgroup``.
    if getattr(config.option, "loadgroup", False):
        items.sort(key=lambda item: item.nodeid not in grouped)   # stable: groups first
