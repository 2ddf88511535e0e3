"""Shared pytest set-up: a headless matplotlib backend.  Shared helpers live in
``tests/helpers.py`` (imported as a module, never ``from conftest import``)."""

import os

# As the package does (aimpc_drake/__init__.py), before numpy is first imported (by matplotlib).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
