"""Shared pytest set-up: a headless matplotlib backend.  Shared helpers live in
``tests/helpers.py`` (imported as a module, never ``from conftest import``)."""

import matplotlib

matplotlib.use("Agg")
