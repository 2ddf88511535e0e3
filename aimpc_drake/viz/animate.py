"""Animation of a run: a top view to scale with each MPC step's plans as they were at that step.

Each frame shows the road (the acceleration lane, the two main lanes, the end of the acceleration
lane hatched in orange), both cars as rectangles of the vehicle's length and width, the paths
driven so far, the ego's planned path and the NV path the ego predicted at the latest MPC step (each
NV in its own colour, named in the legend; where several NVs' outlines meet, the later NV's nest
inside), and
as text the time, the step, its status (with backend and solve time) and the NV weights that step
used.  The view follows the cars; x and y have the same scale.

Frames are drawn with matplotlib (Agg) into one reused figure and written with imageio: ``.gif``
through Pillow, ``.mp4`` through imageio-ffmpeg (libx264).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from ..formulations.contingency import HYPOTHESES  # noqa: E402
from .plotting import nv_footprint, nv_tracks  # noqa: E402

FORMATS = (".gif", ".mp4")
EGO_COLOR, NV_COLOR = "tab:blue", "tab:red"
RAMP_END_COLOR = "darkorange"
ROAD_COLOR = "0.86"
VIEW_BEHIND_M, VIEW_AHEAD_M = 25.0, 50.0  # the followed window around the two cars
FRAME_PX = (960, 256)                       # width, height (multiples of 16 for mp4)
AX_LEFT, AX_BOTTOM, AX_WIDTH = 0.055, 0.13, 0.93


def check_animation_path(path: str | Path) -> Path:
    """``ValueError`` (one line) unless ``path`` ends in .gif or .mp4 and its folder can be
    created; called before a run so a typo costs nothing."""
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise ValueError(f"--animate {str(path)[:120]!r}: the file must end in .gif or .mp4")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--animate {str(path)[:120]!r}: cannot create its folder "
                         f"({exc.strerror or exc})") from None
    if p.exists() and p.is_dir():
        raise ValueError(f"--animate {str(path)[:120]!r} is a directory")
    return p


def _step_index(plan_t: np.ndarray, t: float) -> int:
    """The latest MPC step at or before ``t`` (-1 before the first)."""
    return int(np.searchsorted(plan_t, t + 1e-9, side="right")) - 1


def _status_text(run, k: int) -> str:
    if k < 0 or k >= len(run.steps):
        return ""
    st = run.steps[k]
    if st.backend != "none":
        solver = f" ({st.backend}, {1e3 * st.solve_time_s:.1f} ms)"
    else:
        solver = ""
    text = f"MPC step {k + 1}/{len(run.steps)}: {st.status}{solver}"
    if st.status == "fallback_safe_stop":
        text += ", no plan: safe-stop command"
    return text


def _alpha_text(run, k: int) -> str:
    if run.method in ("cv", "ca"):
        return f"NV predicted at constant {'velocity' if run.method == 'cv' else 'acceleration'}"
    if k < 0 or k >= len(run.plan_alpha) or not np.all(np.isfinite(run.plan_alpha[k])):
        return ""
    a = np.asarray(run.plan_alpha[k]).reshape(-1)
    kind = "imputed" if run.method == "aimpc" else "fixed"
    if len(a) > 3:  # K NVs: one triple each
        return f"{kind} NV weights used (a_s, a_v, a_a): " + "  ".join(
            f"NV {i + 1} ({a[3 * i]:.2f}, {a[3 * i + 1]:.2f}, {a[3 * i + 2]:.2f})"
            for i in range(len(a) // 3))
    return f"{kind} NV weights used (a_s, a_v, a_a) = ({a[0]:.2f}, {a[1]:.2f}, {a[2]:.2f})"


def frame_times(run, fps: float) -> np.ndarray:
    T = float(run.t[-1])
    n = int(np.floor(T * fps + 1e-6)) + 1
    return np.arange(n) / fps


class _Scene:
    """One figure whose artists are moved from frame to frame."""

    def __init__(self, run, dpi: int = 80):
        self.run = run
        sc = run.scenario
        self.W = W = sc.road.lane_width_m
        self.veh = sc.vehicle
        self.tracks = tracks = nv_tracks(run)
        self.y_nv = [lane * W for _, _, lane, _, _ in tracks]
        nv_s = np.array([x[:, 0] for _, _, _, x, _ in tracks])  # (K, n)
        w, h = FRAME_PX
        self.fig = fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        # The window's width is fixed for the whole run (the cars' largest spread plus the
        # margins), and the axes' height matches it at equal scale: no rescaling between frames.
        spread = float(np.max(np.abs(run.ego[None, :, 0] - nv_s)))
        self.view_m = spread + VIEW_BEHIND_M + VIEW_AHEAD_M
        self.y_lim = (-0.5 * W - 0.6, 2.5 * W + 0.6)
        ax_h = AX_WIDTH * w * (self.y_lim[1] - self.y_lim[0]) / self.view_m / h
        self.ax = ax = fig.add_axes((AX_LEFT, AX_BOTTOM, AX_WIDTH, ax_h))
        self.ax_top = AX_BOTTOM + ax_h
        s_lo = min(run.ego[:, 0].min(), nv_s.min()) - VIEW_BEHIND_M - 10
        s_hi = max(run.ego[:, 0].max(), nv_s.max()) + VIEW_AHEAD_M + 10
        end = sc.road.ramp_end_m
        # Road surface: main lanes everywhere, the acceleration lane up to its end.
        ax.fill_between([s_lo, s_hi], 0.5 * W, 2.5 * W, color=ROAD_COLOR, lw=0, zorder=0)
        ax.fill_between([s_lo, end], -0.5 * W, 0.5 * W, color=ROAD_COLOR, lw=0, zorder=0)
        ax.fill_between([end, s_hi], -0.5 * W, 0.5 * W, facecolor="white",
                        edgecolor=RAMP_END_COLOR, hatch="///", lw=0, zorder=0)
        ax.plot([end, end], [-0.5 * W, 0.5 * W], color=RAMP_END_COLOR, lw=3, zorder=1,
                label="end of acceleration lane")
        ax.plot([s_lo, end], [-0.5 * W] * 2, "k", lw=1.2, zorder=1)
        ax.plot([s_lo, s_hi], [2.5 * W] * 2, "k", lw=1.2, zorder=1)
        ax.plot([s_lo, end], [0.5 * W] * 2, "k--", lw=0.8, zorder=1)
        ax.plot([end, s_hi], [0.5 * W] * 2, "k", lw=1.2, zorder=1)
        ax.plot([s_lo, s_hi], [1.5 * W] * 2, "k--", lw=0.8, zorder=1)
        ax.set_ylim(*self.y_lim)
        ax.set_xlabel("s [m]", fontsize=8, labelpad=1)
        ax.set_yticks([0, W, 2 * W], ["accel.", "right", "left"], fontsize=7)
        ax.tick_params(axis="x", labelsize=7, pad=1)
        L, Wc = self.veh.length_m, self.veh.width_m
        self.trail_ego, = ax.plot([], [], color=EGO_COLOR, lw=1, alpha=0.35, zorder=2)
        self.trail_nv = [ax.plot([], [], color=c, lw=1, alpha=0.35, zorder=2)[0]
                         for _, c, _, _, _ in tracks]
        self.plan_ego, = ax.plot([], [], "o--", color=EGO_COLOR, ms=2.5, lw=1.2, zorder=3,
                                 label="ego plan at the latest step")
        # Method contingency: each branch's ego plan (the first input is shared), and p(h).
        self.plan_branches = []
        if any(st.branch_plans for st in run.steps):
            for name, ls in zip(HYPOTHESES, (":", "-.", (0, (1, 2)))):
                self.plan_branches.append(ax.plot([], [], linestyle=ls, color=EGO_COLOR, lw=1.0,
                                                  alpha=0.8, zorder=3,
                                                  label=f"{name} branch")[0])
        # Each predicted NV: its footprint at each predicted step (outlines in the NV's colour,
        # NV k's nested inside NV k-1's where they meet: plotting.nv_footprint).
        self.plan_nv = []
        for k, (_, c, _, _, _) in enumerate(tracks):
            _, Lk, Wk = nv_footprint(0.0, 0.0, self.veh, k)
            self.plan_nv.append([ax.add_patch(Rectangle((0, 0), Lk, Wk, fill=False, ec=c,
                                                        lw=0.9, alpha=0.9, zorder=3,
                                                        visible=False))
                                 for _ in range(run.scenario.ego_mpc.N + 1)])
        self.box_ego = ax.add_patch(Rectangle((0, 0), L, Wc, color=EGO_COLOR, zorder=4))
        self.box_nv = [ax.add_patch(Rectangle((0, 0), L, Wc, color=c, zorder=4))
                       for _, c, _, _, _ in tracks]
        self.lab_ego = ax.text(0, 0, "ego", color="white", fontsize=6, ha="center",
                               va="center", zorder=5, fontweight="bold")
        self.lab_nv = [ax.text(0, 0, name, color="white", fontsize=6, ha="center",
                               va="center", zorder=5, fontweight="bold")
                       for name, _, _, _, _ in tracks]
        # One legend entry per NV for its predicted outlines, in its colour.
        handles = [ax.lines[0], self.plan_ego] + self.plan_branches
        labels = [h.get_label() for h in handles]
        for name, c, _, _, _ in tracks:
            handles.append(Rectangle((0, 0), 1, 1, fill=False, ec=c, lw=0.9))
            labels.append(f"{name} as the ego predicted it" + (" (each step)"
                                                               if len(tracks) == 1 else ""))
        ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                  ncol=min(len(handles), 5), fontsize=7, frameon=False, borderaxespad=0.1,
                  columnspacing=1.2, handlelength=1.6)
        m = run.metrics
        if m.merged:
            where = m.merge_gap or f"{m.merge_position} the NV"
            outcome = f"merged {where} at t = {m.merge_time_s:.2f} s"
        else:
            outcome = "unable to merge"
        if m.collision:
            outcome += ", COLLISION"
        fig.text(AX_LEFT, 0.97, f"Scenario {sc.name}, {run.method}: {outcome}", fontsize=9,
                 fontweight="bold", va="top")
        self.txt_time = fig.text(AX_LEFT, 0.89, "", fontsize=8, va="top", family="monospace")
        self.txt_alpha = fig.text(AX_LEFT, 0.82, "", fontsize=8, va="top", family="monospace")

    def draw(self, t: float) -> np.ndarray:
        run, W = self.run, self.W
        i = int(np.argmin(np.abs(run.t - t)))
        se, ye = run.ego[i, 0], run.ego[i, 3] * W
        L, Wc = self.veh.length_m, self.veh.width_m
        self.box_ego.set_xy((se - L / 2, ye - Wc / 2))
        self.lab_ego.set_position((se, ye))
        self.trail_ego.set_data(run.ego[: i + 1, 0], run.ego[: i + 1, 3] * W)
        for j, (_, _, _, x, _) in enumerate(self.tracks):
            self.box_nv[j].set_xy((x[i, 0] - L / 2, self.y_nv[j] - Wc / 2))
            self.lab_nv[j].set_position((x[i, 0], self.y_nv[j]))
            self.trail_nv[j].set_data(x[: i + 1, 0], np.full(i + 1, self.y_nv[j]))
        # The nearest NV (along the road) sets the window with the ego.
        sn = min((x[i, 0] for _, _, _, x, _ in self.tracks), key=lambda v: abs(v - se))
        k = _step_index(run.plan_t, t)
        if 0 <= k < len(run.ego_plans) and np.all(np.isfinite(run.ego_plans[k])):
            self.plan_ego.set_data(run.ego_plans[k][:, 0], run.ego_plans[k][:, 3] * W)
        else:
            self.plan_ego.set_data([], [])
        nv_ok = 0 <= k < len(run.nv_plans) and np.all(np.isfinite(run.nv_plans[k]))
        plans = (run.nv_plans[k].reshape(len(self.tracks), -1, 3) if nv_ok else None)
        for n, boxes in enumerate(self.plan_nv):
            for j, box in enumerate(boxes):
                box.set_visible(bool(nv_ok) and j > 0)  # j = 0 is where the NV is now
                if nv_ok and j > 0:
                    box.set_xy(nv_footprint(plans[n][j, 0], self.y_nv[n], self.veh, n)[0])
        lo = min(se, sn) - VIEW_BEHIND_M
        self.ax.set_xlim(lo, lo + self.view_m)
        self.txt_time.set_text(f"t = {t:5.2f} s   {_status_text(run, k)}")
        rec = None
        if self.plan_branches and 0 <= k < len(run.plan_t):
            rec = min(run.steps, key=lambda st: abs(st.t - run.plan_t[k]))
        for h, line in enumerate(self.plan_branches):
            if rec is not None and rec.branch_plans:
                b = np.asarray(rec.branch_plans[h], float)
                line.set_data(b[:, 0], b[:, 3] * W)
            else:
                line.set_data([], [])
        belief = ("" if rec is None or not rec.belief else "   p(" + ", ".join(
            f"{n[:3]} {p_:.2f}" for n, p_ in zip(HYPOTHESES, rec.belief)) + ")")
        self.txt_alpha.set_text(_alpha_text(run, k) + belief)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.fig)


def render_frames(run, fps: float = 10.0, dpi: int = 80) -> list[np.ndarray]:
    """All frames of ``run`` (RGB arrays, ``FRAME_PX``)."""
    if len(run.t) == 0:
        raise ValueError("the run has no logged samples to animate")
    scene = _Scene(run, dpi=dpi)
    try:
        return [scene.draw(float(t)) for t in frame_times(run, fps)]
    finally:
        scene.close()


def write_animation(run, path: str | Path, fps: float = 10.0, dpi: int = 80) -> Path:
    """Write the animation of ``run`` to ``path`` (.gif or .mp4); returns the path."""
    p = check_animation_path(path)
    frames = render_frames(run, fps=fps, dpi=dpi)
    if p.suffix.lower() == ".gif":
        import imageio.v3 as iio

        iio.imwrite(p, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
    else:
        import imageio.v2 as iio2

        try:
            writer = iio2.get_writer(p, format="FFMPEG", fps=fps, codec="libx264",
                                     quality=7, macro_block_size=16)
        except (ImportError, ValueError, RuntimeError) as exc:
            raise ValueError(f"--animate {p.name}: mp4 needs imageio-ffmpeg ({exc})") from None
        with writer:
            for f in frames:
                writer.append_data(f)
    return p
