"""Seeing a run: the diagram without system Graphviz, the recorded plans, the animation, the
Meshcat page, progress bars."""

import base64
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from aimpc_drake.cli import main
from aimpc_drake.params import load_scenario
from aimpc_drake.simulate import run_closed_loop
from aimpc_drake.viz import render
from aimpc_drake.viz.animate import FRAME_PX, frame_times, render_frames, write_animation
from aimpc_drake.viz.progress import progress_bar, progress_enabled

from tests.helpers import REPO_ROOT, TEST_BACKEND

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


# ---------------------------------------------------------------- diagram
def test_diagram_renders_without_system_graphviz(tmp_path, monkeypatch):
    """Even where Graphviz is installed: hide `dot`, the pip renderer must do it all."""
    real_which = shutil.which
    monkeypatch.setattr(render.shutil, "which",
                        lambda name, *a, **k: None if name == "dot" else real_which(name, *a, **k))
    name, exe = render.find_renderer("auto")
    assert name == "graphviz-pure"
    with pytest.raises(ValueError, match="not on the PATH"):
        render.find_renderer("dot")
    used, paths = render.write_diagrams(load_scenario("A"), ("aimpc", "cv"), tmp_path)
    assert used == "graphviz-pure"
    assert len(paths) == 2 * 2 * 3  # methods x views x (dot, svg, png)
    full = (tmp_path / "closed_loop_aimpc.svg").read_text()
    for sys_name in ("ego_controller", "nv_controller", "nv_weight_estimator", "ego_plant",
                     "log_plans"):
        assert sys_name in full
    loop = (tmp_path / "closed_loop_aimpc_loop.svg").read_text()
    assert "nv_weight_estimator" in loop and "VectorLogSink" not in loop
    assert "PlanRecorder" not in loop and "aimpc_drake.systems" not in loop
    # cv has no estimator
    assert "nv_weight_estimator" not in (tmp_path / "closed_loop_cv.svg").read_text()
    w_full, h_full = _png_size(tmp_path / "closed_loop_aimpc.png")
    w_loop, h_loop = _png_size(tmp_path / "closed_loop_aimpc_loop.png")
    assert w_loop < 0.7 * w_full and w_loop / h_loop < 4.5  # fits a README column


def test_cli_diagram_with_path_lacking_dot(tmp_path, monkeypatch, capsys):
    """A fresh machine: no `dot` on the PATH, graphviz-pure found next to the interpreter.
    In-process (``cli.main``): the renderer is looked up in ``os.environ["PATH"]`` at the call."""
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    assert render.find_renderer()[0] == "graphviz-pure"
    rc = main(["diagram", "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "graphviz-pure" in err
    assert _png_size(tmp_path / "d" / "closed_loop_aimpc.png")[0] > 500
    svg = (tmp_path / "d" / "closed_loop_aimpc.svg").read_text()
    for name in ("ego_controller", "nv_controller", "nv_weight_estimator", "ego_plant"):
        assert name in svg
    assert (tmp_path / "d" / "closed_loop_aimpc.png").stat().st_size > 5_000


def test_loop_only_drops_loggers_and_their_edges():
    src = render.closed_loop_dot(load_scenario("A"), "aimpc")
    out = render.loop_only(src)
    nodes = dict(re.findall(r"^(s\w+) \[shape=none.*?<B>([^<]*)</B>", src, re.S | re.M))
    logs = {n for n, cls in nodes.items() if re.search("LogSink|Logger|Recorder", cls)}
    assert src.count("<B>VectorLogSink</B>") == 6 and "PlanRecorder" in src and len(logs) >= 7
    edges = re.findall(r"^(s\w+):\w+(?::e)? -> (s\w+):", src, re.M)
    kept = [e for e in edges if e[1] not in logs]
    # The loop's 11 edges all stay: ego -> controller, NV driver, estimator; NV -> driver,
    # estimator, states mux -> controller; estimator -> alpha mux -> controller; the commands.
    assert len(re.findall(r"->", out)) == len(kept) == 11
    assert not re.search("LogSink|Logger|Recorder", out)


def test_svg_of_a_built_diagram_names_its_systems():
    """What a notebook shows inline: the SVG text of a diagram one built, by the renderer the
    package picks."""
    from aimpc_drake.diagram import build_closed_loop

    loop = build_closed_loop(load_scenario("A"), "aimpc", backend=TEST_BACKEND)
    src = render.diagram_dot(loop.diagram)
    assert src == render.closed_loop_dot(load_scenario("A"), "aimpc")
    text = render.svg(render.loop_only(src))
    assert text.lstrip().startswith(("<?xml", "<svg")) and "</svg>" in text
    for name in ("ego_plant", "ego_controller", "nv_plant_1", "nv_weight_estimator_1"):
        assert name in text
    with pytest.raises(ValueError, match="--renderer"):
        render.svg(src, renderer="nope")


def test_run_figure_is_the_saved_figure(run_a, tmp_path):
    from aimpc_drake.viz.plotting import plot_run, run_figure

    fig = run_figure(run_a)
    assert len(fig.axes) == 5 and fig.axes[0].get_title().startswith("Scenario A, aimpc: ")
    assert [a.get_ylabel() for a in fig.axes[1:]] == [
        "speed [m/s]", "acceleration [m/s²]", "jerk [m/s³]", "lane position [lane]"]
    w, h = fig.get_size_inches() * 110
    assert _png_size(plot_run(run_a, tmp_path)[0]) == (round(w), round(h))


def test_diagram_is_the_same_every_time(tmp_path):
    """Drake lists the edges in hash order and numbers systems per process: the rendered files
    are canonical, byte for byte the same for the same graph (two builds, two renders)."""
    sc = load_scenario("A")
    for d in ("one", "two"):
        (tmp_path / d).mkdir()
        render.write_diagrams(sc, ("aimpc",), tmp_path / d)
    files = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert len(files) == 6
    for name in files:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), \
            name
    # Any edge order in gives the same string out.
    from aimpc_drake.diagram import build_closed_loop

    raw = build_closed_loop(sc, "aimpc").diagram.GetGraphvizString(max_depth=1).split("\n")
    edges = [i for i, ln in enumerate(raw) if "->" in ln]
    shuffled = list(raw)
    for i, j in zip(edges, reversed(edges)):
        shuffled[i] = raw[j]
    assert render.canonical_dot("\n".join(shuffled)) == render.canonical_dot("\n".join(raw))


def test_feedback_edges_stay_inside_the_frame():
    """The loops' closing edges (command -> ego plant, NV plant -> NV controller) are the only
    ones without compass points, so Graphviz does not route them round the frame."""
    src = render.closed_loop_dot(load_scenario("A"), "aimpc")
    names = dict(re.findall(r"^(s\d+) \[shape=none.*?name=(\w+)", src, re.S | re.M))
    free = re.findall(r"^(s\d+):(\w+) -> (s\d+):(\w+)$", src, re.M)
    assert sorted((names[a], names[c]) for a, _, c, _ in free) == [
        ("ego_controller", "ego_plant"), ("nv_plant_1", "nv_controller_1")]
    assert len(re.findall(r":e -> s\d+:\w+:w$", src, re.M)) == src.count("->") - 2


# ---------------------------------------------------------------- recorded plans
@pytest.fixture(scope="module")
def run_a():
    # 2.4 s of study A with aiMPC: includes the safe stop at t = 2.0 s.
    return run_closed_loop(load_scenario("A"), "aimpc", backend=TEST_BACKEND, duration_s=2.4,
                           hindrance=False)


@pytest.fixture(scope="module")
def run_platoon():
    # 1.6 s of the 3-NV platoon (one lane): enough for crowded snapshots and plans.
    return run_closed_loop(load_scenario("platoon"), "aimpc", backend=TEST_BACKEND,
                           duration_s=1.6, hindrance=False)


def test_knv_top_view_labels_apart_and_nv_outlines_nested(run_platoon):
    """K NVs in one lane: the time labels do not overlap each other, every NV has its colour
    in the legend, and NV k's outlines are smaller than NV k-1's (never coincide)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba
    from matplotlib.text import Text

    from aimpc_drake.viz.plotting import NV_INSET_M, nv_tracks, top_view

    fig, ax = plt.subplots(figsize=(10, 2.5))
    top_view(ax, run_platoon, n_snapshots=8)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [a for a in ax.texts if re.fullmatch(r"\d+\.\ds", a.get_text())]
    assert len(labels) == 8 * 4  # ego + 3 NVs at 8 times
    boxes = [Text.get_window_extent(a, r) for a in labels]  # the text, not its leader
    clashes = [(labels[i].get_text(), labels[j].get_text()) for i in range(len(boxes))
               for j in range(i) if boxes[i].overlaps(boxes[j])]
    assert clashes == []
    tracks = nv_tracks(run_platoon)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert all(name in legend for name, *_ in tracks)
    veh = run_platoon.scenario.vehicle
    for k, (_, color, *_) in enumerate(tracks):
        heights = {round(p.get_height(), 6) for p in ax.patches
                   if not p.get_fill() and p.get_edgecolor() == to_rgba(color)}
        assert heights == {round(veh.width_m - 2 * k * NV_INSET_M, 6)}
    plt.close(fig)


def test_knv_animation_gives_each_nv_its_predicted_colour(run_platoon):
    """The animation's predicted outlines: one legend entry per NV in its colour, and the
    outlines drawn in that colour, nested by NV."""
    from matplotlib.colors import to_rgba

    from aimpc_drake.viz.animate import _Scene
    from aimpc_drake.viz.plotting import nv_tracks

    scene = _Scene(run_platoon)
    try:
        scene.draw(1.0)
        tracks = nv_tracks(run_platoon)
        leg = scene.ax.get_legend()
        entries = {t.get_text(): h for t, h in zip(leg.get_texts(), leg.legend_handles)}
        for name, color, *_ in tracks:
            h = entries[f"{name} as the ego predicted it"]
            assert h.get_edgecolor() == to_rgba(color)
        sizes = []
        for (name, color, *_), boxes in zip(tracks, scene.plan_nv):
            shown = [b for b in boxes if b.get_visible()]
            assert shown and all(b.get_edgecolor()[:3] == to_rgba(color)[:3] for b in shown)
            sizes.append(shown[0].get_height())
        assert sizes == sorted(sizes, reverse=True) and len(set(sizes)) == len(sizes)
    finally:
        scene.close()


def test_plans_are_those_of_each_step(run_a):
    r = run_a
    N = r.scenario.ego_mpc.N
    assert r.ego_plans.shape == (len(r.steps), N + 1, 5)
    assert r.nv_plans.shape == (len(r.steps), 1, N + 1, 3)
    np.testing.assert_allclose(r.plan_t, [s.t for s in r.steps], atol=1e-12)
    statuses = [s.status for s in r.steps]
    # (A safe-stop step, where one occurs, has no plan.)
    assert set(statuses) <= {"optimal", "time_limit_incumbent", "fallback_safe_stop"}
    for k, st in enumerate(r.steps):
        i = int(np.argmin(np.abs(r.t - st.t)))
        if st.status == "fallback_safe_stop":
            assert np.all(np.isnan(r.ego_plans[k]))
            continue
        # A plan starts at the states measured at its own step (not the previous step's).
        np.testing.assert_allclose(r.ego_plans[k, 0, :4], r.ego[i, :4], atol=1e-9)
        np.testing.assert_allclose(r.nv_plans[k, 0, 0], r.nv[0][i], atol=1e-9)
        # Its first input is the command the step applied.
        assert abs(r.steps[k].command[0] - r.ego_plans[k, 1, 2]) < 10  # finite, sane
    # The weights each step used are the estimator's output at that step.
    np.testing.assert_allclose(r.plan_alpha[:, 0], r.alpha[0][:len(r.plan_alpha)], atol=1e-12)
    # Consecutive plans differ (they are not one plan repeated).
    assert not np.allclose(r.ego_plans[0], r.ego_plans[1])


# ---------------------------------------------------------------- animation
def test_animation_frames(run_a, tmp_path):
    frames = render_frames(run_a, fps=5.0)
    n = int(np.floor(run_a.t[-1] * 5.0 + 1e-6)) + 1  # 0, 0.2, ... up to the last sample
    assert len(frames) == len(frame_times(run_a, 5.0)) == n >= 12
    assert frames[0].shape == (FRAME_PX[1], FRAME_PX[0], 3)
    # The cars move, so the frames differ; the ego's blue (tab:blue 31,119,180) is drawn.
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).sum() > 0
    blue = np.all(np.abs(frames[0].astype(int) - (31, 119, 180)) < 12, axis=2)
    assert blue.sum() > 200
    # The GIF holds one frame per frame time (at 2 fps: 5 frames to render, not 12 again).
    p = write_animation(run_a, tmp_path / "a.gif", fps=2.0)
    import imageio.v3 as iio

    back = iio.imread(p)
    assert back.shape[0] == len(frame_times(run_a, 2.0)) >= 5
    assert back.shape[1:3] == (FRAME_PX[1], FRAME_PX[0])


def test_animation_mp4(run_a, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    p = write_animation(run_a, tmp_path / "a.mp4", fps=2.0)   # 5 frames
    import imageio.v2 as iio2

    with iio2.get_reader(p, format="FFMPEG") as rd:
        n = sum(1 for _ in rd)
    assert n == len(frame_times(run_a, 2.0)) >= 5


def test_cli_animate_and_bad_extension(tmp_path, capsys):
    rc = main(["run", "--scenario", "A", "--method", "cv", "--backend", TEST_BACKEND,
               "--duration", "0.8", "--animate", str(tmp_path / "x.gif")])
    assert rc == 0 and (tmp_path / "x.gif").stat().st_size > 10_000
    assert main(["run", "--duration", "0.8", "--animate", str(tmp_path / "x.avi")]) == 2
    err = capsys.readouterr().err
    assert "must end in .gif or .mp4" in err and "Traceback" not in err
    assert main(["run", "--duration", "0.8", "--meshcat-html", str(tmp_path / "x.txt")]) == 2


# ---------------------------------------------------------------- Meshcat
def _meshcat_messages(html: str) -> list[bytes]:
    return [base64.b64decode(m) for m in
            re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', html)]


def test_meshcat_html_contains_the_recording(tmp_path):
    msgpack = pytest.importorskip("msgpack")
    page = tmp_path / "b.html"
    rc = main(["run", "--scenario", "B", "--method", "aimpc", "--backend", TEST_BACKEND,
               "--duration", "2.0", "--meshcat-html", str(page), "--json"])
    assert rc == 0
    html = page.read_text()
    assert 500_000 < len(html) < 10_000_000
    assert "<script src=\"http" not in html  # self-contained: no external script
    msgs = [msgpack.unpackb(b, raw=False) for b in _meshcat_messages(html)]
    anims = [m for m in msgs if m.get("type") == "set_animation"]
    assert len(anims) == 1
    tracks = {a["path"]: a["clip"]["tracks"] for a in anims[0]["animations"]}
    # The cars move in the recording: one keyframe per 0.05 s publish, positions changing.
    ego = tracks["/cars/ego"]
    pos = [t for t in ego if t["name"] == ".position"][0]["keys"]
    assert len(pos) == 41  # 0 .. 2.0 s
    assert pos[-1]["value"][0] > pos[0]["value"][0] + 15  # the ego drove > 15 m
    # One plan object per step with a plan, each shown at its own step.
    plan_paths = sorted(p for p in tracks if p.startswith("/plans/step_"))
    assert len(plan_paths) == 5  # steps at 0, 0.4, ..., 1.6 s
    objects = {m["path"] for m in msgs if m.get("type") == "set_object"}
    assert "/plans/step_004/ego" in objects and "/cars/nv_1" in objects


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed")
def test_meshcat_page_screenshot(tmp_path):
    page = tmp_path / "b.html"
    assert main(["run", "--scenario", "B", "--method", "aimpc", "--backend", TEST_BACKEND,
                 "--duration", "1.2", "--meshcat-html", str(page), "--json"]) == 0
    shot = tmp_path / "shot.png"
    r = subprocess.run(["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                        "--enable-unsafe-swiftshader", "--window-size=1000,600",
                        "--virtual-time-budget=5000", f"--screenshot={shot}",
                        page.as_uri()], capture_output=True, timeout=180)
    assert shot.exists(), r.stderr[-500:]
    import imageio.v3 as iio

    img = iio.imread(shot)[..., :3].astype(int)
    # The scene is drawn: the grey road and the orange ramp-end wall cover real areas.
    grey = np.all(np.abs(img - img.mean(axis=2, keepdims=True)) < 6, axis=2) & (
        img[..., 0] < 140)
    assert grey.mean() > 0.02
    assert (img.std(axis=(0, 1)) > 5).all()


# ---------------------------------------------------------------- progress
def test_progress_silent_unless_terminal(tmp_path):
    with open(tmp_path / "log", "w") as f:
        assert not progress_enabled(False, f)
        with progress_bar(10, "x", stream=f) as bar:
            bar.update(10)
    assert (tmp_path / "log").read_text() == ""
    import fcntl
    import select
    import struct
    import termios

    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    with os.fdopen(slave, "w") as tty:
        assert progress_enabled(False, tty)
        assert not progress_enabled(True, tty)  # --json
        with progress_bar(4, "sim", stream=tty) as bar:
            for _ in range(4):
                bar.update(1)
        tty.flush()
        ready, _, _ = select.select([master], [], [], 5.0)
        out = os.read(master, 10_000).decode(errors="replace") if ready else ""
    os.close(master)
    assert "sim" in out and "/4" in out


# ---------------------------------------------------------------- newcomer's papercuts
def test_example_scenario_file_is_complete_and_current():
    from dataclasses import fields

    from aimpc_drake import paramdoc, params
    from aimpc_drake.params import Scenario

    path = REPO_ROOT / "docs" / "scenario-example.yaml"
    assert path.read_text() == paramdoc.example_scenario_yaml(), \
        "regenerate: python -m aimpc_drake.paramdoc --example > docs/scenario-example.yaml"
    sc = load_scenario(path)
    d = Scenario()
    # Every key at its default: the loaded scenario is the default one (bar name and faults).
    assert sc.replace(name=d.name, description=d.description, paper_result=d.paper_result,
                      faults=d.faults) == d
    assert set(sc.faults.specs) == set(params.FAULT_KINDS)
    assert all(spec.rate == 0.0 for spec in sc.faults.specs.values())
    import yaml

    data = yaml.safe_load(path.read_text())
    for section, cls in params._SECTIONS.items():  # every section and field is shown
        assert {f.name for f in fields(cls)} == set(data[section]), section


def test_obs_noise_sigma_without_the_fault_is_refused(capsys):
    assert main(["run", "--duration", "0.4", "--obs-noise-sigma", "0.3,0.1,0.1"]) == 2
    err = capsys.readouterr().err
    assert "no obs_noise fault is on" in err
    with pytest.raises(SystemExit) as exc:  # argparse's own error: exit 2, one line
        main(["run", "--duration", "0.4", "--obs-noise-sigma", "1,2"])
    assert exc.value.code == 2
    assert "S,V,A" in capsys.readouterr().err  # not QS,QV,QA


def test_tiny_time_limit_warns_and_settings_recorded(capsys):
    import json

    rc = main(["run", "--scenario", "A", "--backend", TEST_BACKEND, "--duration", "0.8",
               "--time-limit", "1e-9", "--nv-offset", "-2", "--fault", "obs_drop:0.5:7",
               "--json"])
    assert rc == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert "optimal" not in d["solver_status_counts"]
    assert "warning: no MPC step was solved" in cap.err and "1e-09 s" in cap.err
    s = d["settings"]
    assert s["overrides"] == {"nv_offset": -2.0, "duration": 0.8}
    assert s["faults"] == {"obs_drop": {"rate": 0.5, "seed": 7}}
    assert s["time_limit_s"] == 1e-9 and s["nvs"][0]["offset_m"] == -2.0


def test_figure_names_differ_per_variant(tmp_path):
    for off in ("-3", "3"):
        assert main(["run", "--scenario", "A", "--method", "cv", "--backend", TEST_BACKEND,
                     "--duration", "0.8", "--nv-offset", off, "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == ["A_cv_nv-offset-3_duration0.8.png", "A_cv_nv-offset3_duration0.8.png"]


def test_figure_names_are_short_and_unique_per_driver_and_csv(tmp_path):
    """The example scenario file (every fault listed at rate 0) gives a short name; the NV
    driver and the replayed CSV are in it; an over-long name ends in a hash of the whole."""
    from aimpc_drake.cli import build_parser
    from aimpc_drake.cli.run import MAX_FIGURE_STEM, figure_stem, scenario_with_overrides

    def stem(*argv):
        args = build_parser().parse_args(["run", *argv])
        return figure_stem(args, scenario_with_overrides(args))

    example = str(REPO_ROOT / "docs" / "scenario-example.yaml")
    assert stem("--scenario", example) == "scenario-example_aimpc"
    csvs = []
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        csvs.append(tmp_path / d / "nv.csv")
        csvs[-1].write_text("t,s,v,a\n0,0,14,0\n0.4,5.6,14,0\n")
    names = [stem("--scenario", "A"), stem("--scenario", "A", "--nv-model", "idm"),
             stem("--scenario", "A", "--nv-model", "aggressive"),
             stem("--scenario", "A", "--nv-csv", str(csvs[0])),
             stem("--scenario", "A", "--nv-csv", str(csvs[1])),
             stem("--scenario", "A", "--time-limit", "0.5"),
             stem("--scenario", "A", "--fault", "obs_drop:0.5:7")]
    assert names[:3] == ["A_aimpc", "A_aimpc_nv-idm", "A_aimpc_nv-aggressive"]
    assert names[3].startswith("A_aimpc_nv-replay_csv-nv-") and names[5] == "A_aimpc_tl0.5"
    assert names[6] == "A_aimpc_obs_drop0.5s7"
    assert len(set(names)) == len(names)
    long = [stem("--scenario", "A", "--method", "fixed:0.25,0.5,0.25", "--nv-model", "idm",
                 "--ego-speed", "15.5", "--nv-speed", "14.25", "--nv-offset", "-3.5",
                 "--duration", f"{d}", "--fault", "obs_hold:0.25:3") for d in (7.5, 7.6)]
    assert all(MAX_FIGURE_STEM - 3 <= len(n) <= MAX_FIGURE_STEM for n in long)
    assert long[0] != long[1]
    assert all(re.fullmatch(r"[A-Za-z0-9._-]+", n) for n in names + long)


def test_impute_says_which_windows_were_not_fitted(tmp_path, capsys):
    p = tmp_path / "const.csv"  # constant speed at v_ref: nothing to identify
    p.write_text("t,s,v,a\n" + "".join(f"{0.4 * k},{14 * 0.4 * k},14,0\n" for k in range(8)))
    assert main(["impute", str(p), "--dt", "0.4", "--v-ref", "14"]) == 0
    out = capsys.readouterr().out
    assert out.count("KEPT_DEGENERATE: held, this window was not fitted") == 5
    assert "5 of 5 windows were not fitted" in out


def test_meshcat_refusal_comes_before_the_server_starts(tmp_path, capsys, monkeypatch):
    """A loop that cannot be built (here ``oracle`` against IDM NVs, which have no true
    weights) is refused before a Meshcat server is started."""
    import aimpc_drake.cli.run as run_cli

    started = []
    monkeypatch.setattr(run_cli, "Meshcat", lambda *a, **k: started.append(1))
    for flag in (["--meshcat-html", str(tmp_path / "m.html")], ["--meshcat"]):
        assert main(["run", "--scenario", "platoon", "--nv-model", "idm", "--method", "oracle",
                     "--duration", "0.4", *flag]) == 2
        assert "has none" in capsys.readouterr().err
    assert started == [] and not (tmp_path / "m.html").exists()
