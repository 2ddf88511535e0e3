"""``aimpc humans`` on the vendored logs: the table, the JSON, the cross-check; bad input."""

import json

import pytest

from aimpc_drake.cli import main
from tests.humans.test_hil_log import VENDORED


def test_humans_command_table_json_and_files(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["humans", "--logs", str(VENDORED), "--experiments", "expt4,expt3",
               "--models", "cv,ca,mpc_equal", "--out", str(out), "--json"])
    assert rc == 0
    j = json.loads(capsys.readouterr().out)
    assert j["runs"] == 2 and j["models"] == ["cv", "ca", "mpc_equal"]
    assert j["pooled"]["cv"]["1.2"]["n"] == j["origins"] >= 1
    assert j["cross_check"]["expt4"]["matched_fraction"] >= 0.9
    text = (out / "humans.md").read_text()
    assert "| constant velocity |" in text and "Cross-check, expt4" in text
    assert json.loads((out / "humans.json").read_text())["origins"] == j["origins"]


@pytest.mark.parametrize("argv, match", [
    (["--logs", "/nonexistent/hil"], "no such file"),
    (["--logs", str(VENDORED), "--models", "cv,psychic"], "--models"),
    (["--logs", str(VENDORED), "--experiments", "expt9"], "--experiments expt9"),
    (["--logs", str(VENDORED), "--max-runs", "0"], "--max-runs"),
])
def test_humans_bad_input_exit_2_one_line(argv, match, capsys):
    assert main(["humans", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
