"""The tutorials run: every notebook under ``tutorials/`` executes top to bottom in a fresh
kernel of this interpreter, within its time budget, and shows what it is there to show; the
committed notebooks carry no outputs and no execution counts (outputs belong to the reader's
run)."""

import json
import sys
import time

import pytest

from tests.helpers import REPO_ROOT

TUTORIALS = REPO_ROOT / "tutorials"
NOTEBOOKS = sorted(TUTORIALS.glob("*.ipynb"))
# Per notebook, kernel start included, on 2 cores with the bnb backend: the tutorials' target.
BUDGET_S = 60.0
# What each notebook must show: (MIME type, a substring of it), or ("stdout", one of the
# alternatives) where an optional dependency decides which line is printed.
SHOWS = {
    "01_closed_loop": [("image/svg+xml", "ego_controller"), ("text/html", "<iframe srcdoc="),
                       ("image/png", ""), ("stdout", ("merged: True",))],
    "02_compose_your_own": [("image/svg+xml", "cruise_driver"), ("image/png", ""),
                            ("stdout", ("(merged)",))],
    "03_what_the_ego_believes": [("image/png", ""), ("stdout", ("HIGH_RESIDUAL",)),
                                 ("stdout", ("UPDATED",))],
    "04_many_scenarios": [("image/png", ""), ("stdout", (
        "the same outcomes as the local pool: True", "skipped: dask"))],
    "05_traffic": [("image/png", ""), ("stdout", ("merged between NV 1 and NV 2",)),
                   ("stdout", ("SUMO krauss:", "skipped: SUMO"))],
}
NEEDS = {"04_many_scenarios": "pyarrow"}   # beyond the kernel: the sweep's rows


def _code_cells(path):
    return [c for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]


def test_the_five_tutorials_are_there():
    assert [p.stem for p in NOTEBOOKS] == list(SHOWS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_notebook_is_clean(path):
    nb = json.loads(path.read_text())
    assert nb["metadata"]["kernelspec"]["name"] == "python3"
    first = nb["cells"][0]
    assert first["cell_type"] == "markdown" and "".join(first["source"]).startswith("# ")
    clear = "jupyter nbconvert --clear-output --inplace tutorials/*.ipynb"
    for cell in _code_cells(path):
        assert cell["outputs"] == [], f"{path.name}: a code cell has outputs ({clear})"
        assert cell["execution_count"] is None, f"{path.name}: a code cell has a count ({clear})"
    assert "widgets" not in nb["metadata"]


def _outputs(nb):
    """Every output of the executed notebook as (kind, text): stdout, stderr, or a MIME type."""
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if out["output_type"] == "stream":
                yield out["name"], out["text"]
            for mime, data in out.get("data", {}).items():
                yield mime, data if isinstance(data, str) else "".join(data)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom(path, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient", reason="the tutorials need the [tutorials] extra "
                                                      "(nbclient)")
    pytest.importorskip("ipykernel", reason="the tutorials need the [tutorials] extra (ipykernel)")
    import nbformat

    if path.stem in NEEDS:
        pytest.importorskip(NEEDS[path.stem], reason=f"{path.name} needs {NEEDS[path.stem]} "
                                                     "(the [tutorials] extra)")
    # The kernel "python3" is this interpreter, whatever kernels the machine has installed.
    spec = tmp_path / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / "runtime"))
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("import sys; print('kernel:', sys.executable)"))
    client = nbclient.NotebookClient(nb, timeout=BUDGET_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(TUTORIALS)}})
    t0 = time.perf_counter()
    client.execute()   # a failing cell raises CellExecutionError with its traceback
    wall = time.perf_counter() - t0
    assert wall < BUDGET_S, f"{path.name} took {wall:.1f} s (budget {BUDGET_S:g} s)"
    outputs = list(_outputs(nb))
    # (a stream may arrive joined to the previous cell's last output: a substring test)
    assert any(k == "stdout" and f"kernel: {sys.executable}\n" in t for k, t in outputs)
    for kind, want in SHOWS[path.stem]:
        texts = [text for k, text in outputs if k == kind]
        if kind == "stdout":
            assert any(w in t for t in texts for w in want), f"{path.name}: no {want} in stdout"
        else:
            assert any(want in t for t in texts), f"{path.name}: no {kind} output with {want!r}"
    assert not [t for k, t in outputs if k == "stderr" and "Traceback" in t]
