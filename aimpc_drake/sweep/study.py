"""A whole sweep: plan the tasks, skip what is done, execute, compact, report.

``DIR/sweep.json`` records what the sweep is (scenario source, methods, backend, time limit,
package version) so that ``--resume`` can refuse a directory holding a different sweep; a resume
may add samples (same seed) or methods.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Mapping

from .. import __version__
from ..diagram import build_closed_loop
from ..params import SweepSpace, scenario_from_dict
from .engine import DEFAULT_TASK_FN, execute
from .space import build_scenarios, n_nv_of
from .store import RowStore

MANIFEST = "sweep.json"
SUMMARY = "summary.json"
SUMMARY_TEXT = "summary.txt"  # the report as ``aimpc sweep`` prints it (tables, no paths)


def provenance() -> dict[str, Any]:
    """Package version (and git commit where the package is a checkout), Drake version."""
    meta = {"package_version": __version__, "drake_version": _dist_version("drake")}
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=5)
        meta["git_commit"] = (out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
                              if out.returncode == 0 else None)
    except (OSError, subprocess.SubprocessError):
        meta["git_commit"] = None
    return meta


def _dist_version(name: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:  # noqa: BLE001
        return None


def check_methods(methods: list[str], scenario: Mapping[str, Any], backend: str) -> None:
    """Every method must be one the closed loop accepts: build it once here (one-line error)."""
    if not methods:
        raise ValueError("--methods: give at least one method")
    if len(set(methods)) != len(methods):
        raise ValueError(f"--methods {','.join(methods)}: a method is repeated")
    sc = scenario_from_dict(scenario)
    for m in methods:
        try:
            build_closed_loop(sc, m, backend)
        except ValueError as exc:
            raise ValueError(f"--methods: {exc}") from None


def check_methods_all(methods: list[str], scenarios: list[Mapping[str, Any]],
                      backend: str) -> None:
    """:func:`check_methods` on the first scenario of each (base scenario, K): a method the
    closed loop refuses for one of them is one line before the sweep, not failed rows."""
    firsts = {}
    for s in scenarios:
        firsts.setdefault((s.get("base_scenario"), n_nv_of(s["scenario"])), s["scenario"])
    for sc in firsts.values():
        check_methods(methods, sc, backend)


def _group_key(task: Mapping[str, Any]) -> str:
    """Tasks that share every constructed system (all but the initial state) run next to each
    other, so each worker re-uses its diagrams instead of rebuilding them."""
    body = {k: v for k, v in task["scenario"].items()
            if k not in ("name", "description", "paper_result", "initial", "sim")}
    return json.dumps(body, sort_keys=True, default=str)


def plan(scenarios: list[Mapping], methods: list[str], backend: str,
         time_limit_s: float | None, meta: Mapping[str, Any]) -> list[dict[str, Any]]:
    tasks = [{**{k: s.get(k) for k in ("scenario_id", "index", "seed", "scenario", "hash",
                                       "base_scenario")},
              "method": m, "backend": backend, "time_limit_s": time_limit_s, "meta": dict(meta)}
             for s in scenarios for m in methods]
    order = {k: i for i, k in enumerate(dict.fromkeys(_group_key(t) for t in tasks))}
    tasks.sort(key=lambda t: (order[_group_key(t)], t["index"], methods.index(t["method"])))
    return tasks


def _manifest_compatible(old: Mapping, new: Mapping) -> str | None:
    """None if a resume may continue ``old`` with ``new``; else what differs."""
    for key in ("backend", "time_limit_s"):
        if old.get(key) != new.get(key):
            return f"{key} {old.get(key)!r} != {new.get(key)!r}"
    a, b = dict(old.get("spec", {})), dict(new.get("spec", {}))
    a.pop("samples", None), b.pop("samples", None)
    if json.dumps(a, sort_keys=True, default=str) != json.dumps(b, sort_keys=True, default=str):
        return "the scenario space (grid file contents, seed, ranges or base) differs"
    return None


def run_sweep(out_dir: str | os.PathLike, *, grid=None, samples=None, seed: int = 0,
              base: str | None = None, methods: list[str], backend: str = "auto",
              time_limit_s: float | None = None, duration_s: float | None = None,
              resume: bool = False, retry_failed: bool = False, workers: int | None = None,
              scheduler: str | None = None, dask_local: int | None = None,
              quiet: bool = False, run_timeout_s: float | None = None,
              fn_path: str | None = None, space: SweepSpace | None = None,
              dask_tls: dict[str, str | None] | None = None) -> dict[str, Any]:
    """Run (or continue) a sweep into ``out_dir``; returns the execution statistics.
    ``dask_tls``: the client's certificates for a ``tls://`` scheduler
    (:func:`aimpc_drake.sweep.engine.dask_security`)."""
    scenarios, spec = build_scenarios(grid=grid, samples=samples, seed=seed, base=base,
                                      duration_s=duration_s, space=space)
    check_methods_all(methods, scenarios, backend)
    out = Path(out_dir)
    store = RowStore(out)
    manifest = {"spec": spec, "methods": methods, "backend": backend,
                "time_limit_s": time_limit_s, **provenance()}
    mpath = out / MANIFEST
    done = store.done()
    if mpath.exists() or done:
        if not resume:
            raise ValueError(f"--out {str(out)!r} already holds a sweep; pass --resume to "
                             f"continue it, or choose another --out")
        if mpath.exists():
            try:
                old = json.loads(mpath.read_text())
            except (OSError, ValueError) as exc:
                raise ValueError(f"{mpath}: unreadable ({exc})") from None
            why = _manifest_compatible(old, manifest)
            if why:
                raise ValueError(f"--resume: {out} holds a different sweep ({why})")
            manifest["methods"] = list(dict.fromkeys([*old.get("methods", []), *methods]))
    tmp = mpath.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1, default=str))
    os.replace(tmp, mpath)

    tasks = plan(scenarios, methods, backend, time_limit_s, provenance_row(manifest))
    todo = []
    skipped = 0
    for t in tasks:
        prev = done.get((t["scenario_id"], t["method"]))
        if prev is not None and prev[1] == t["hash"] and (prev[0] == "ok" or not retry_failed):
            skipped += 1
            continue
        todo.append(t)
    t0 = time.perf_counter()
    stats = execute(todo, store, workers=workers, scheduler=scheduler, dask_local=dask_local,
                    quiet=quiet, fn_path=fn_path or DEFAULT_TASK_FN, run_timeout_s=run_timeout_s,
                    dask_tls=dask_tls)
    store.compact()
    return {"executor": stats.executor, "workers": stats.workers, "tasks": len(tasks),
            "skipped_done": skipped, "ran": stats.rows, "failed": stats.failed,
            "worker_restarts": stats.worker_restarts, "wall_s": time.perf_counter() - t0,
            **stats.extra}


def provenance_row(manifest: Mapping[str, Any]) -> dict[str, Any]:
    return {k: manifest.get(k) for k in ("package_version", "git_commit", "drake_version")}
