"""Figures of a run: top view of the merge and time histories (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

EGO_COLOR, NV_COLOR = "tab:blue", "tab:red"
RAMP_END_COLOR = "darkorange"   # the end of the acceleration lane (not a shade of grey)
FALLBACK_COLOR = "darkorange"   # steps that were not solved to a proven optimum
SOLVED = ("optimal", "time_limit_incumbent")
NV_COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def nv_tracks(run) -> list[tuple[str, str, float, np.ndarray, np.ndarray]]:
    """Every NV of a run as (label, colour, lane, dense log (n, 3), command (n,)), NV 1 first
    (one NV is labelled "NV", in ``NV_COLOR``)."""
    sc = run.scenario
    return [("NV" if run.n_nv == 1 else f"NV {i + 1}",
             NV_COLOR if run.n_nv == 1 else NV_COLORS[i % len(NV_COLORS)], float(n.lane),
             run.nv[i], run.nv_u[i]) for i, n in enumerate(sc.nvs)]


def draw_road(ax, scenario, s_max: float) -> None:
    road, W = scenario.road, scenario.road.lane_width_m
    s_end = road.ramp_end_m
    ax.axhspan(0.5 * W, 2.5 * W, color="0.93", zorder=0)
    ax.fill_between([min(0, s_max - 1e3), s_end], -0.5 * W, 0.5 * W, color="0.93", zorder=0,
                    lw=0)
    ax.fill_between([s_end, s_max], -0.5 * W, 0.5 * W, facecolor="white",
                    edgecolor=RAMP_END_COLOR, hatch="///", lw=0, zorder=0,
                    label="end of acceleration lane")
    ax.axhline(2.5 * W, color="k", lw=1.2)
    ax.plot([min(0, s_max - 1e3), s_end], [-0.5 * W] * 2, "k", lw=1.2)
    ax.plot([min(0, s_max - 1e3), s_end], [0.5 * W] * 2, "k--", lw=0.8)
    ax.plot([s_end, s_max], [0.5 * W] * 2, "k", lw=1.2)
    ax.axhline(1.5 * W, color="k", ls="--", lw=0.8)
    ax.plot([s_end, s_end], [-0.5 * W, 0.5 * W], color=RAMP_END_COLOR, lw=2.5)


def _fallback_times(run) -> list[float]:
    return [s.t for s in run.steps if s.status not in SOLVED]


def top_view(ax, run, n_snapshots: int = 6, subtitle: str = "") -> None:
    """The paths, and the cars at ``n_snapshots`` times as outlines (outlines of different times
    may overlap without touching in time: the labels say when), ego labels above the ego, NV
    labels below the NV."""
    sc, W, veh = run.scenario, run.scenario.road.lane_width_m, run.scenario.vehicle
    tracks = nv_tracks(run)
    s_max = max(run.ego[:, 0].max(), *(x[:, 0].max() for _, _, _, x, _ in tracks)) + 10
    draw_road(ax, sc, s_max)
    ax.plot(run.ego[:, 0], run.ego[:, 3] * W, color=EGO_COLOR, label="ego", lw=1)
    for label, color, lane, x, _ in tracks:
        ax.plot(x[:, 0], np.full(len(x), lane * W), color=color, label=label, lw=1)
    idx = np.linspace(0, len(run.t) - 1, n_snapshots).astype(int)
    box = dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.85)
    for j, i in enumerate(idx):
        cars = [(run.ego[i, 0], run.ego[i, 3] * W, EGO_COLOR, 1, "bottom")]
        cars += [(x[i, 0], lane * W, color, -1, "top") for _, color, lane, x, _ in tracks]
        for s, y, c, dy, va in cars:
            ax.add_patch(Rectangle((s - veh.length_m / 2, y - veh.width_m / 2), veh.length_m,
                                   veh.width_m, fill=False, ec=c, lw=1.3, zorder=3))
            ax.annotate(f"{run.t[i]:.1f}s", (s, y + dy * (veh.width_m / 2 + 0.15)),
                        fontsize=6, ha="center", va=va, color=c, bbox=box, zorder=4)
    fb = _fallback_times(run)
    if fb:
        ii = [int(np.argmin(np.abs(run.t - t))) for t in fb]
        ax.plot(run.ego[ii, 0], run.ego[ii, 3] * W, "x", color=FALLBACK_COLOR, ms=7, mew=2,
                zorder=5, label="ego at a fallback step")
    ax.set_xlim(min(run.ego[0, 0], *(x[0, 0] for _, _, _, x, _ in tracks)) - 8, s_max)
    ax.set_ylim(-0.5 * W - 0.5, 2.5 * W + 0.5)
    ax.set_xlabel("s [m]")
    ax.set_ylabel("lateral [m]")
    m = run.metrics
    where = m.merge_gap or m.merge_position
    outcome = (f"merged {where} at {m.merge_time_s:.2f} s" if m.merged
               else "unable to merge")
    ax.set_title(f"Scenario {sc.name}, {run.method}: {outcome}"
                 + (", COLLISION" if m.collision else "")
                 + (f"\n{subtitle}" if subtitle else ""), fontsize=9)
    ax.legend(loc="upper left", fontsize=7, ncol=4)


def time_plots(axes, run) -> None:
    t, tau = run.t, run.scenario.vehicle.tau_s
    jerk = (run.command[:, 0] - run.ego[:, 2]) / tau
    tracks = nv_tracks(run)
    series = [
        ("speed [m/s]", run.ego[:, 1], [x[:, 1] for _, _, _, x, _ in tracks]),
        ("acceleration [m/s²]", run.ego[:, 2], [x[:, 2] for _, _, _, x, _ in tracks]),
        ("jerk [m/s³]", jerk, [(u - x[:, 2]) / tau for _, _, _, x, u in tracks]),
        ("lane position [lane]", run.ego[:, 3],
         [np.full_like(t, lane) for _, _, lane, _, _ in tracks]),
    ]
    for ax, (label, e, ns) in zip(axes, series):
        ax.plot(t, e, color=EGO_COLOR, label="ego")
        for (name, color, _, _, _), n in zip(tracks, ns):
            ax.plot(t, n, color=color, label=name)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    for t_fb in _fallback_times(run):
        for ax in axes:
            ax.axvline(t_fb, color=FALLBACK_COLOR, lw=1.2, ls=":", zorder=0)
    if _fallback_times(run):
        axes[0].plot([], [], color=FALLBACK_COLOR, ls=":", label="fallback step")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)


def plot_run(run, out_dir: str | Path, stem: str | None = None, subtitle: str = ""
             ) -> list[Path]:
    """Write the top view and the time plots of ``run`` into ``out_dir``; returns the paths.
    ``subtitle``: a second title line (e.g. the run's overrides and faults)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or f"{run.scenario.name}_{run.method}"
    fig = plt.figure(figsize=(10, 8))
    gs = fig.add_gridspec(5, 1, height_ratios=[1.6, 1, 1, 1, 1])
    top_view(fig.add_subplot(gs[0]), run, subtitle=subtitle)
    axes = [fig.add_subplot(gs[i]) for i in range(1, 5)]
    time_plots(axes, run)
    fig.tight_layout()
    path = out / f"{stem}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
