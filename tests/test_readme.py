"""The README's examples are true: the "compose your own diagram" block runs as printed."""

import contextlib
import io
import re

from aimpc_drake.params import load_scenario
from aimpc_drake.road import lane_thresholds

from tests.helpers import REPO_ROOT


def test_compose_your_own_diagram_block_runs_and_merges():
    text = (REPO_ROOT / "README.md").read_text()
    block = text[text.index("<!-- compose:begin -->"):text.index("<!-- compose:end -->")]
    code = block.split("```python\n", 1)[1].rsplit("```", 1)[0]
    out = io.StringIO()
    scope: dict = {"__name__": "readme_compose"}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md:compose", "exec"), scope)
    sc = load_scenario("A")
    _, l_clear = lane_thresholds(sc.vehicle, sc.road)
    assert scope["lane"][-1] >= l_clear
    printed = re.search(r"ego lane at the end: ([0-9.]+)", out.getvalue()).group(1)
    assert f"`ego lane at the end: {printed}`" in text  # the README quotes what it prints


def test_virtual_environments_are_ignored():
    """The README's `python -m venv .venv` (and the CI's .ci-venv) never show in `git status`."""
    patterns = {ln.strip() for ln in (REPO_ROOT / ".gitignore").read_text().splitlines()}
    assert {".venv/", ".ci-venv/"} <= patterns
