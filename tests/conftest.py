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
    runs in this process."""
    if (hasattr(config, "workerinput")                       # an xdist worker itself
            or not config.pluginmanager.hasplugin("xdist")
            or config.option.numprocesses is not None
            or config.args_source != pytest.Config.ArgsSource.TESTPATHS
            or config.option.usepdb or config.option.collectonly):
        return
    config.option.numprocesses = DEFAULT_WORKERS
