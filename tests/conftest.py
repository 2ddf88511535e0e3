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
# cores of the machine it is timed on (README "Tests").  Not ``-n auto``: a container may report
# the host's cores, and each worker holds its own pydrake (about 0.5 GB).
DEFAULT_WORKERS = 2


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """``pytest`` alone runs the default suite on DEFAULT_WORKERS xdist workers; anything the user
    chose wins: ``-n N`` (``-n 0``: in this process), ``-p no:xdist``, test paths or node ids
    (``pytest tests/x.py::y`` runs here, without workers' start-up), ``--pdb``,
    ``--collect-only``.  Without pytest-xdist installed (it is in the ``[test]`` extra) the suite
    runs in this process.  Workers are scheduled ``loadgroup`` unless ``--dist`` says otherwise
    (see pytest_collection_modifyitems)."""
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return                                               # an xdist worker, or no xdist
    if (config.option.numprocesses is None
            and config.args_source == pytest.Config.ArgsSource.TESTPATHS
            and not (config.option.usepdb or config.option.collectonly)):
        config.option.numprocesses = DEFAULT_WORKERS
    if config.option.numprocesses and config.option.dist == "no":
        config.option.dist = "loadgroup"


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under xdist, the tests of a module that share a module- or class-scoped fixture (one
    closed loop read by many tests) go to one worker (an ``xdist_group`` per module), so that
    the fixture is computed once, not once per worker; the other tests are spread one by one."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        defs = info.name2fixturedefs.values() if info is not None else ()
        if any(d.scope in ("module", "class", "package") for ds in defs for d in ds):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
