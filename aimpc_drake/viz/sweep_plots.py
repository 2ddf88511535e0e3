"""Figures of a sweep: outcome maps over (ego speed, NV speed) and over the offset, per method,
and distributions of the per-run measures.  K NVs: speeds and offset are NV 1's; the outcome map
over speeds marks each K with its own marker where rows of several K are present."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

import matplotlib.pyplot as plt

OUTCOMES = ("ahead", "behind", "between", "stuck", "off_ramp", "collision", "failed")
COLOURS = {"ahead": "tab:blue", "behind": "tab:green", "between": "tab:purple",
           "stuck": "tab:orange", "off_ramp": "tab:red", "collision": "black",
           "failed": "tab:gray"}
MARKERS = ("o", "s", "^", "D", "v", "P")  # K = 1..6


def _outcome(r: Mapping[str, Any]) -> str:
    return "failed" if r.get("status") != "ok" else str(r.get("outcome"))


def _methods(rows, methods):
    return methods or sorted({r["method"] for r in rows})


def plot_outcome_maps(rows: list[Mapping[str, Any]], out_dir: str | Path,
                      methods: list[str] | None = None) -> list[Path]:
    out_dir = Path(out_dir)
    methods = _methods(rows, methods)
    paths = []
    n = len(methods)
    # (ego speed, NV speed)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.6), squeeze=False, sharex=True,
                             sharey=True)
    ks = sorted({int(r.get("n_nv") or 1) for r in rows})
    for ax, m in zip(axes[0], methods):
        rs = [r for r in rows if r["method"] == m]
        for oc in OUTCOMES:
            for k in ks:
                sel = [r for r in rs if _outcome(r) == oc and int(r.get("n_nv") or 1) == k]
                if sel:
                    label = f"{oc} ({len(sel)})" if len(ks) == 1 else f"{oc}, K={k} ({len(sel)})"
                    ax.scatter([r["p.initial.ego_v0_m_s"] for r in sel],
                               [r["p.initial.nv_v0_m_s"] for r in sel], s=6, c=COLOURS[oc],
                               marker=MARKERS[(k - 1) % len(MARKERS)], label=label,
                               alpha=0.8, linewidths=0)
        ax.set_title(m)
        ax.set_xlabel("ego initial speed [m/s]")
        ax.legend(fontsize=6, loc="upper left", markerscale=2)
    axes[0][0].set_ylabel("NV initial speed [m/s]" if ks == [1] else "NV 1 initial speed [m/s]")
    fig.tight_layout()
    p = out_dir / "outcome_map_speeds.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    # offset: outcome shares per offset bin
    offs = np.asarray([r["p.initial.nv_offset_m"] for r in rows], float)
    if offs.size:
        edges = np.linspace(offs.min(), offs.max() + 1e-9, 11)
        fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.2), squeeze=False, sharey=True)
        for ax, m in zip(axes[0], methods):
            rs = [r for r in rows if r["method"] == m]
            o = np.asarray([r["p.initial.nv_offset_m"] for r in rs], float)
            b = np.clip(np.digitize(o, edges) - 1, 0, len(edges) - 2)
            counts = np.zeros((len(OUTCOMES), len(edges) - 1))
            for r, bi in zip(rs, b):
                counts[OUTCOMES.index(_outcome(r)), bi] += 1
            share = counts / np.maximum(counts.sum(axis=0), 1)
            centres = 0.5 * (edges[1:] + edges[:-1])
            bottom = np.zeros(len(centres))
            for i, oc in enumerate(OUTCOMES):
                if counts[i].any():
                    ax.bar(centres, share[i], width=np.diff(edges) * 0.95, bottom=bottom,
                           color=COLOURS[oc], label=oc)
                    bottom += share[i]
            ax.set_title(m)
            ax.set_xlabel("NV offset [m]")
        axes[0][0].set_ylabel("share of runs")
        axes[0][-1].legend(fontsize=6, loc="lower right")
        fig.tight_layout()
        p = out_dir / "outcome_map_offset.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_distributions(rows: list[Mapping[str, Any]], out_dir: str | Path,
                       methods: list[str] | None = None,
                       measures=("ego_rms_jerk", "ego_max_jerk", "nv_cost_increase",
                                 "min_time_headway_s", "merge_time_s", "min_gap_m")) -> Path:
    methods = _methods(rows, methods)
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for ax, name in zip(axes.flat, measures):
        data = [[r[name] for r in rows if r["method"] == m and r.get("status") == "ok"
                 and isinstance(r.get(name), (int, float)) and np.isfinite(r[name])]
                for m in methods]
        if any(data):
            ax.boxplot([d if d else [np.nan] for d in data], showfliers=True,
                       flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(methods) + 1), methods, fontsize=8)
        ax.set_title(name)
    fig.tight_layout()
    p = Path(out_dir) / "distributions.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p


def plot_failure_map(rows: list[Mapping[str, Any]], out_dir: str | Path,
                     methods: list[str] | None = None, reference: str = "aimpc") -> Path | None:
    """Per method other than the reference: the scenarios it fails to merge, over (NV minus ego
    initial speed, offset), marked by what the reference does there; all scenarios in grey.
    A method with no failures says so on its panel ("no failures")."""
    methods = [m for m in _methods(rows, methods) if m != reference]
    ref = {r["scenario_id"]: r for r in rows if r["method"] == reference
           and r.get("status") == "ok"}
    if not methods or not ref:
        return None
    n = len(methods)
    fig, axes = plt.subplots(1, n, figsize=(3.8 * n, 3.6), squeeze=False, sharex=True,
                             sharey=True)

    def xy(rs):
        return ([r["p.initial.nv_v0_m_s"] - r["p.initial.ego_v0_m_s"] for r in rs],
                [r["p.initial.nv_offset_m"] for r in rs])

    for ax, m in zip(axes[0], methods):
        rs = [r for r in rows if r["method"] == m and r.get("status") == "ok"]
        ax.scatter(*xy(rs), s=3, c="0.85", linewidths=0, label=f"all ({len(rs)})")
        fails = [r for r in rs if not r.get("merged") and r["scenario_id"] in ref]
        rescued = [r for r in fails if ref[r["scenario_id"]].get("merged")]
        both = [r for r in fails if not ref[r["scenario_id"]].get("merged")]
        if rescued:
            ax.scatter(*xy(rescued), s=9, c="tab:green", linewidths=0,
                       label=f"{m} fails, {reference} merges ({len(rescued)})")
        if both:
            ax.scatter(*xy(both), s=9, c="tab:red", marker="x", linewidths=0.8,
                       label=f"both fail ({len(both)})")
        if not fails:
            ax.text(0.5, 0.5, f"no failures:\n{m} merges in all {len(rs)} runs",
                    transform=ax.transAxes, ha="center", va="center", fontsize=9,
                    bbox={"boxstyle": "round", "fc": "white", "ec": "0.6"})
        ax.set_title(f"{m}: unable to merge ({len(fails)} of {len(rs)})")
        ax.set_xlabel("NV minus ego initial speed [m/s]")
        ax.legend(fontsize=6, loc="upper left", markerscale=1.5)
    axes[0][0].set_ylabel("NV offset [m]")
    fig.tight_layout()
    p = Path(out_dir) / "failure_map.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p


def make_figures(rows, out_dir, methods=None, reference: str = "aimpc") -> list[Path]:
    paths = [*plot_outcome_maps(rows, out_dir, methods),
             plot_distributions(rows, out_dir, methods),
             plot_failure_map(rows, out_dir, methods, reference)]
    return [p for p in paths if p is not None]
