"""Figures of a run: top view of the merge and time histories (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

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


#: [m] each further NV's footprints are drawn this much smaller on every side, so that outlines of
#: several NVs at one place (a platoon: NV 2 later where NV 1 was) nest instead of coinciding.
NV_INSET_M = 0.22


def nv_footprint(s: float, y: float, vehicle, k: int) -> tuple[tuple[float, float], float, float]:
    """``(corner, length, width)`` of NV ``k``'s (0-based) outline centred at (s, y): the car's
    size less ``k * NV_INSET_M`` on every side (NV 1 to scale)."""
    d = k * NV_INSET_M
    L, W = vehicle.length_m - 2 * d, max(vehicle.width_m - 2 * d, 0.3)
    return (s - L / 2, y - W / 2), L, W


def place_labels(ax, labels, fontsize: float = 6.0, max_rows: int = 4) -> list:
    """Annotate ``labels`` = ``[(s, y, direction, text, colour), ...]`` so that no two overlap.

    ``direction`` +1 puts a label above its anchor, -1 below.  Labels are taken in order of s;
    each goes in the first row (0, 1, ... label heights further out) where its box clears every
    label already placed (the text's extent estimated from the font size at the axes' current
    size, with a margin); with ``max_rows`` rows full, in the least crowded one.  A label moved
    off its first row has a thin leader line to its anchor.  Returns the annotations."""
    bbox = ax.get_window_extent()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    px_per_pt = ax.figure.dpi / 72.0
    m_per_px_x = (x1 - x0) / max(bbox.width, 1.0)
    m_per_px_y = (y1 - y0) / max(bbox.height, 1.0)
    row_h = 1.45 * fontsize * px_per_pt * m_per_px_y
    placed: list[tuple[float, float, float, float]] = []
    box = dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.85)
    out = []
    for s, y, d, text, color in sorted(labels, key=lambda lab: lab[0]):
        half_w = 0.5 * (0.62 * len(text) + 0.8) * fontsize * px_per_pt * m_per_px_x
        best, best_hits = 0, None
        for r in range(max_rows):
            lo = y + d * r * row_h if d > 0 else y - (r + 1) * row_h
            rect = (s - half_w, s + half_w, lo, lo + row_h)
            hits = sum(not (rect[1] <= p[0] or p[1] <= rect[0] or rect[3] <= p[2]
                            or p[3] <= rect[2]) for p in placed)
            if best_hits is None or hits < best_hits:
                best, best_hits = r, hits
            if hits == 0:
                break
        lo = y + d * best * row_h if d > 0 else y - (best + 1) * row_h
        placed.append((s - half_w, s + half_w, lo, lo + row_h))
        leader = dict(arrowstyle="-", color=color, lw=0.5, shrinkA=0, shrinkB=0) if best else None
        out.append(ax.annotate(text, (s, y), xytext=(s, lo + 0.5 * row_h), fontsize=fontsize,
                               ha="center", va="center", color=color, bbox=box, zorder=4,
                               arrowprops=leader))
    return out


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
    may overlap without touching in time: the labels say when), each label below its car, placed so that they do not overlap (:func:`place_labels`).  Each NV
    has its colour (legend); NV k's outlines are drawn ``NV_INSET_M`` smaller per NV before it
    (:func:`nv_footprint`), so outlines of two NVs at one place stay apart."""
    sc, W, veh = run.scenario, run.scenario.road.lane_width_m, run.scenario.vehicle
    tracks = nv_tracks(run)
    s_max = max(run.ego[:, 0].max(), *(x[:, 0].max() for _, _, _, x, _ in tracks)) + 10
    draw_road(ax, sc, s_max)
    ax.plot(run.ego[:, 0], run.ego[:, 3] * W, color=EGO_COLOR, label="ego", lw=1)
    for label, color, lane, x, _ in tracks:
        ax.plot(x[:, 0], np.full(len(x), lane * W), color=color, label=label, lw=1)
    idx = np.linspace(0, len(run.t) - 1, n_snapshots).astype(int)
    labels = []
    for i in idx:
        s, y = run.ego[i, 0], run.ego[i, 3] * W
        ax.add_patch(Rectangle((s - veh.length_m / 2, y - veh.width_m / 2), veh.length_m,
                               veh.width_m, fill=False, ec=EGO_COLOR, lw=1.3, zorder=3))
        labels.append((s, y - veh.width_m / 2 - 0.15, -1, f"{run.t[i]:.1f}s", EGO_COLOR))
        for k, (_, color, lane, x, _) in enumerate(tracks):
            corner, L, Wk = nv_footprint(x[i, 0], lane * W, veh, k)
            ax.add_patch(Rectangle(corner, L, Wk, fill=False, ec=color, lw=1.3, zorder=3))
            labels.append((x[i, 0], lane * W - veh.width_m / 2 - 0.15, -1, f"{run.t[i]:.1f}s",
                           color))
    fb = _fallback_times(run)
    if fb:
        ii = [int(np.argmin(np.abs(run.t - t))) for t in fb]
        ax.plot(run.ego[ii, 0], run.ego[ii, 3] * W, "x", color=FALLBACK_COLOR, ms=7, mew=2,
                zorder=5, label="ego at a fallback step")
    ax.set_xlim(min(run.ego[0, 0], *(x[0, 0] for _, _, _, x, _ in tracks)) - 8, s_max)
    ax.set_ylim(-0.5 * W - 0.5, 2.5 * W + 0.5)
    place_labels(ax, labels)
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


def run_figure(run, subtitle: str = ""):
    """The figure of ``run``: the top view above the time plots (speed, acceleration, jerk,
    lane); :func:`plot_run` saves it, a notebook shows it."""
    fig = plt.figure(figsize=(10, 8))
    gs = fig.add_gridspec(5, 1, height_ratios=[1.6, 1, 1, 1, 1])
    top_view(fig.add_subplot(gs[0]), run, subtitle=subtitle)
    axes = [fig.add_subplot(gs[i]) for i in range(1, 5)]
    time_plots(axes, run)
    fig.tight_layout()
    return fig


def plot_run(run, out_dir: str | Path, stem: str | None = None, subtitle: str = ""
             ) -> list[Path]:
    """Write the top view and the time plots of ``run`` into ``out_dir``; returns the paths.
    ``subtitle``: a second title line (e.g. the run's overrides and faults)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or f"{run.scenario.name}_{run.method}"
    fig = run_figure(run, subtitle)
    path = out / f"{stem}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
