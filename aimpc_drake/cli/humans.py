"""``aimpc humans``: predict the human NVs of the authors' logs with every NV model; the
authors' imputer cross-checked against the weights they logged."""

from __future__ import annotations

import json
import sys
import time

from ..humans.authors import IMPUTER_OF, cross_check, summarise as summarise_check
from ..humans.benchmark import MODELS, predict_run
from ..humans.hil_log import find_logs, read_log
from ..humans.report import format_markdown, summarise
from ..params import HumansParams
from ._common import c_stdout_to_stderr, jsonable, prepare_out_dir


def _names(text: str | None, allowed, option: str) -> list[str] | None:
    if text is None:
        return None
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [x for x in names if allowed is not None and x not in allowed]
    if not names or bad:
        raise ValueError(f"{option} {text!r}: allowed a comma-separated list of "
                         f"{', '.join(allowed)}")
    return names


def cmd_humans(args) -> int:
    experiments = _names(args.experiments, None, "--experiments")
    models = _names(args.models, MODELS, "--models") or list(MODELS)
    if args.max_runs is not None and args.max_runs < 1:
        raise ValueError(f"--max-runs {args.max_runs}: must be >= 1")
    out = prepare_out_dir(args.out)
    found = find_logs(args.logs, experiments)
    logs = []
    for exp, files in found.items():
        for f in files[:args.max_runs]:
            logs.append(read_log(f, exp if exp.startswith("expt") else None))
    hp = HumansParams()
    runs, checks = {}, {}
    t0 = time.perf_counter()
    with c_stdout_to_stderr():
        for i, log in enumerate(logs):
            runs[f"{log.experiment}/{log.name}"] = predict_run(log, models, hp)
            if log.alphas is not None and log.experiment in IMPUTER_OF:
                checks.setdefault(log.experiment, []).extend(cross_check(log))
            if args.progress:
                print(f"[{i + 1}/{len(logs)}] {log.experiment}/{log.name} "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    summary = summarise(runs, hp)
    summary["cross_check"] = {e: {k: v for k, v in summarise_check(c).items()}
                              for e, c in checks.items()}
    summary["options"] = {"logs": str(args.logs), "experiments": sorted(found),
                          "models": models, "max_runs": args.max_runs}
    summary["wall_s"] = time.perf_counter() - t0
    text = format_markdown(summary)
    for e, c in summary["cross_check"].items():
        text += (f"\n\nCross-check, {e}: the authors' imputer re-implemented reproduces "
                 f"{c['matched']} of the {c['unique']} logged windows with a unique optimum "
                 f"within 1e-3 ({100 * (c['matched_fraction'] or 0):.1f} %); "
                 f"{c['unmatched_explained']} of the {c['unmatched']} others lie within the "
                 f"solver's tolerance plus the log's rounding (largest miss "
                 f"{c['unmatched_max_error']:.3g}); {c['not_unique']} of {c['windows']} "
                 f"windows have no unique optimum")
    if out is not None:
        (out / "humans.json").write_text(json.dumps(jsonable(summary), indent=1))
        (out / "humans.md").write_text(text + "\n")
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(text)
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("humans", help="predict the human NVs of the authors' logs with every "
                                      "NV model (open loop), and cross-check the authors' "
                                      "imputer")
    p.add_argument("--logs", required=True, metavar="DIR",
                   help="a checkout of autonomous-viranjan/Interactive-Motion-Planning, a "
                        "directory of exptN folders of logs, or one log file")
    p.add_argument("--experiments", metavar="LIST", help="e.g. expt1,expt4 (default: all)")
    p.add_argument("--models", metavar="LIST", help=f"subset of {','.join(MODELS)}")
    p.add_argument("--max-runs", type=int, metavar="N",
                   help="the first N runs of each experiment (a quick look)")
    p.add_argument("--out", metavar="DIR", help="write humans.json and humans.md here")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--progress", action="store_true", help="one line per run on stderr")
    p.set_defaults(func=cmd_humans)
