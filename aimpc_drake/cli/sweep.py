"""``aimpc sweep``: many closed loops over a grid or random samples, paired across methods."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from ..params import SweepSpace
from ..solvers import BACKENDS
from ..sweep.engine import DASK_TLS_KEYS
from ..sweep.report import format_text, summarize
from ..sweep.store import RowStore
from ..sweep.study import MANIFEST, SUMMARY, SUMMARY_TEXT, run_sweep
from ..viz.sweep_plots import make_figures
from ._common import (c_stdout_to_stderr, check_backend, check_time_limit, finite_float,
                      jsonable, prepare_out_dir)


def _pos_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0 or v > 10**7:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed an integer in [0, 1e7]")
    return v


def _methods(text: str) -> list[str]:
    """``aimpc,cv,fixed:0,1,0`` -> ``["aimpc", "cv", "fixed:0,1,0"]``: a bare number continues
    the ``fixed:`` method before it (whose weights are comma-separated too)."""
    ms: list[str] = []
    for tok in (t.strip() for t in text.split(",")):
        if not tok:
            continue
        try:
            float(tok)
            is_num = True
        except ValueError:
            is_num = False
        if is_num and ms and ms[-1].startswith("fixed:") and ms[-1].count(",") < 2:
            ms[-1] += f",{tok}"
        else:
            ms.append(tok)
    if not ms:
        raise argparse.ArgumentTypeError(f"{text!r}: a comma-separated list of methods")
    return ms


def _n_nv(text: str) -> tuple[int, int]:
    """``2`` -> (2, 2), ``1-3`` -> (1, 3) (checked by params.SweepSpace)."""
    lo, sep, hi = text.partition("-")
    try:
        return (int(lo), int(hi) if sep else int(lo))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer K or a range LO-HI") from None


def add_parser(sub) -> None:
    s = sub.add_parser("sweep", help="many closed loops over a grid or random scenarios, "
                       "paired across methods, with a statistical report")
    src = s.add_mutually_exclusive_group()
    src.add_argument("--grid", metavar="FILE.yaml", help="grid of scenario fields (see docs/sweep.md)")
    src.add_argument("--samples", type=_pos_int, metavar="N",
                     help="N random scenarios over the documented ranges (params.SweepSpace)")
    s.add_argument("--seed", type=_pos_int, default=0, metavar="S", help="random study seed")
    s.add_argument("--base", metavar="SCENARIO",
                   help="base scenario of --samples (built-in or YAML; default: the defaults)")
    s.add_argument("--n-nv", type=_n_nv, default=None, metavar="K|LO-HI",
                   help="--samples: K NVs, or K drawn uniformly from LO..HI (1..6; default 1; "
                        "NVs 2..K by the rule of params.SweepSpace); a grid has its n_nv key")
    s.add_argument("--methods", type=_methods, default=["aimpc", "nonadaptive", "cv", "ca"],
                   metavar="M1,M2,...", help="methods, each run on every scenario "
                   "(default aimpc,nonadaptive,cv,ca)")
    s.add_argument("--backend", default="auto", choices=("auto", *BACKENDS))
    s.add_argument("--time-limit", type=finite_float, default=None, metavar="S",
                   help="per-step MIQP time limit (default: the scenario's ego_mpc.solve_time_limit_s, 1 s)")
    s.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="simulated time per run (default: the scenario's)")
    ex = s.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=_pos_int, default=None, metavar="K",
                    help="local worker processes (default: the cores there are; 0: in this "
                         "process)")
    ex.add_argument("--scheduler", metavar="tls://HOST:8786",
                    help="a Dask scheduler; it runs whatever any client that reaches it sends, "
                         "so on a shared network use tls:// with --tls-* (docs/sweep.md)")
    ex.add_argument("--dask-local", type=_pos_int, default=None, metavar="K",
                    help="start a Dask LocalCluster of K worker processes")
    s.add_argument("--tls-ca-file", metavar="CA.pem",
                   help="--scheduler tls://: the CA certificate the scheduler's is signed by")
    s.add_argument("--tls-cert", metavar="CLIENT.pem",
                   help="--scheduler tls://: this client's certificate (PEM; may hold the key)")
    s.add_argument("--tls-key", metavar="CLIENT.key",
                   help="--scheduler tls://: this client's private key (if not in --tls-cert)")
    s.add_argument("--run-timeout", type=finite_float, default=None, metavar="S",
                   help="local pool: a run longer than S s is killed and recorded as failed")
    s.add_argument("--out", default="out/sweep", metavar="DIR",
                   help="rows (Parquet), summary.json, summary.txt, figures (default out/sweep)")
    s.add_argument("--resume", action="store_true", help="continue the sweep in --out, "
                   "skipping the rows it already has")
    s.add_argument("--retry-failed", action="store_true", help="with --resume: re-run failed rows")
    s.add_argument("--report-only", action="store_true",
                   help="summarise the rows already in --out; run nothing")
    s.add_argument("--reference", default="aimpc", metavar="M",
                   help="method the paired comparisons are against (default aimpc)")
    s.add_argument("--no-plots", action="store_true", help="skip the figures")
    s.add_argument("--json", action="store_true", help="print exactly one JSON object; no "
                   "progress bar")
    s.set_defaults(func=cmd_sweep)


def tls_settings(args) -> dict[str, str | None] | None:
    """The client's TLS files for ``--scheduler tls://...`` (None: Dask's configuration gives
    them); ``ValueError`` (one line) for an inconsistent or missing setting.  A ``tls://``
    scheduler needs a CA file and a client certificate, from the options or from Dask's
    configuration (``engine.DASK_TLS_KEYS``)."""
    given = {k: getattr(args, f"tls_{k}") for k in ("ca_file", "cert", "key")}
    any_given = any(v is not None for v in given.values())
    tls = bool(args.scheduler) and args.scheduler.startswith("tls://")
    if any_given and not tls:
        raise ValueError("--tls-ca-file, --tls-cert, --tls-key are for --scheduler "
                         "tls://HOST:PORT")
    if not tls:
        return None
    if not any_given:
        try:
            import dask.config
        except ImportError:
            raise ValueError("the Dask executor needs dask[distributed]: pip install -e "
                             "\".[sweep]\"") from None

        if all(dask.config.get(k, None) for k in DASK_TLS_KEYS[:2]):
            return None
        raise ValueError(f"--scheduler {args.scheduler}: give --tls-ca-file and --tls-cert "
                         "(and --tls-key), or set them in Dask's configuration "
                         "(distributed.comm.tls.ca-file, distributed.comm.tls.client.cert)")
    for k in ("ca_file", "cert"):
        if given[k] is None:
            raise ValueError(f"--scheduler tls://: --tls-{k.replace('_', '-')} is missing")
    for k, v in given.items():
        if v is not None and not os.path.isfile(v):
            raise ValueError(f"--tls-{k.replace('_', '-')} {v!r}: no such file")
    return given


def cmd_sweep(args) -> int:
    out = prepare_out_dir(args.out)
    for name in ("time_limit", "duration", "run_timeout"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"--{name.replace('_', '-')} = {v!r}: allowed a number > 0 s")
    check_time_limit(args.time_limit)
    tls = tls_settings(args)
    stats = None
    if not args.report_only:
        if args.grid is None and args.samples is None:
            raise ValueError("give --grid FILE.yaml or --samples N (or --report-only)")
        if args.samples == 0:
            raise ValueError("--samples 0: allowed an integer >= 1")
        if args.dask_local == 0:
            raise ValueError("--dask-local 0: allowed an integer >= 1")
        check_backend(args.backend)
        space = None
        if args.n_nv is not None:
            if args.grid is not None:
                raise ValueError("--n-nv is for --samples; a grid gives n_nv as a dimension")
            space = SweepSpace(n_nv=args.n_nv)
        with c_stdout_to_stderr():
            stats = run_sweep(out, grid=args.grid, samples=args.samples, seed=args.seed,
                              base=args.base, methods=args.methods, backend=args.backend,
                              time_limit_s=args.time_limit, duration_s=args.duration,
                              resume=args.resume, retry_failed=args.retry_failed,
                              workers=args.workers, scheduler=args.scheduler,
                              dask_local=args.dask_local, quiet=args.json,
                              run_timeout_s=args.run_timeout, space=space, dask_tls=tls)
    rows = RowStore(out).read_rows()
    if not rows:
        raise ValueError(f"--out {str(out)!r} holds no sweep rows")
    methods = None
    mpath = out / MANIFEST
    if mpath.exists():
        try:
            methods = json.loads(mpath.read_text()).get("methods")
        except ValueError:
            methods = None
    present = list(dict.fromkeys(r["method"] for r in rows))
    methods = [m for m in (methods or present) if m in present] + \
        [m for m in present if m not in (methods or [])]
    ref = args.reference if args.reference in methods else methods[0]
    with c_stdout_to_stderr():
        summary = summarize(rows, methods, reference=ref)
        if stats is not None:
            summary["execution"] = stats
        if not args.no_plots:
            summary["figures"] = [str(p) for p in make_figures(rows, out, methods, ref)]
    text = format_text(summary)
    if stats is not None:
        text += (f"\n\n{stats['ran']} runs ({stats['failed']} failed, {stats['skipped_done']} "
                 f"already done) in {stats['wall_s']:.1f} s on {stats['executor']} with "
                 f"{stats['workers']} workers")
    for name, content in ((SUMMARY, json.dumps(jsonable(summary), indent=1)),
                          (SUMMARY_TEXT, text + "\n")):
        tmp = out / (name + ".tmp")
        tmp.write_text(content)
        os.replace(tmp, out / name)
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(text)
        print(f"rows: {out / 'rows.parquet'}; summary: {out / SUMMARY}, {out / SUMMARY_TEXT}")
        for p in summary.get("figures", []):
            print(f"figure: {p}")
    sys.stdout.flush()
    return 0
