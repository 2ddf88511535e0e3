"""``aimpc sumo``: one merge with SUMO driving the NV (Krauss or IDM), our controller the ego.

Prints the same summary and JSON fields as ``aimpc run`` plus ``sumo``: SUMO's own collision
count, its step count and its SSM device's min TTC / max DRAC for the ego-NV pair.  Needs the
optional extra ``pip install -e ".[sumo]"``; without it the command exits with status 2 and says
so.
"""

from __future__ import annotations

import json

from ..cosim import run_sumo
from ..params import SUMO_NV_MODELS, builtin_scenarios
from ..solvers import BACKENDS
from ..systems.sumo_cosim import libsumo_module
from ._common import (METHOD_HELP, c_stdout_to_stderr, check_backend, check_time_limit,
                      finite_float, floats3, jsonable, method_arg)
from .run import print_run_summary, scenario_with_overrides


def add_parser(sub) -> None:
    r = sub.add_parser("sumo", help="one merge co-simulated with SUMO (the NV is SUMO's)")
    r.add_argument("--scenario", default="A",
                   help=f"built-in scenario ({', '.join(builtin_scenarios())}) or a YAML file")
    r.add_argument("--method", default="aimpc", type=method_arg,
                   help=METHOD_HELP + "; oracle is refused: SUMO's NV has no weights")
    r.add_argument("--nv-model", dest="sumo_nv_model", default="krauss", choices=SUMO_NV_MODELS,
                   help="SUMO's car-following model for the NV (default krauss)")
    r.add_argument("--backend", default="auto", choices=("auto", *BACKENDS))
    r.add_argument("--ego-speed", type=finite_float, metavar="M_S")
    r.add_argument("--nv-speed", type=finite_float, metavar="M_S")
    r.add_argument("--nv-offset", type=finite_float, metavar="M",
                   help="NV start position minus ego start position")
    r.add_argument("--nv-weights", type=floats3, metavar="QS,QV,QA",
                   help="refused: SUMO's NV has no weights (its model is --nv-model)")
    r.add_argument("--duration", type=finite_float, metavar="S")
    r.add_argument("--time-limit", type=finite_float, default=None, metavar="S",
                   help="per-step MIQP time limit (default: none, solve to optimality)")
    r.add_argument("--seed", type=int, default=None, help="SUMO's random seed (default 42)")
    r.add_argument("--json", action="store_true", help="print exactly one JSON object")
    r.set_defaults(func=cmd_sumo)


def cmd_sumo(args) -> int:
    if args.nv_weights is not None:
        raise ValueError("--nv-weights sets a QCQP NV's weights; SUMO's NV has none (its "
                         "car-following model is --nv-model)")
    sc = scenario_with_overrides(args)
    if args.seed is not None:
        sc = sc.replace(sumo={"seed": args.seed})
    check_time_limit(args.time_limit)
    check_backend(args.backend)
    with c_stdout_to_stderr():
        libsumo_module()  # a clear one-line error when the extra is absent
        run = run_sumo(sc, args.method, args.sumo_nv_model, backend=args.backend,
                       time_limit_s=args.time_limit)
        out = run.to_json()
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        print_run_summary(sc, args.method, run, out, auto_backend=args.backend == "auto")
        s = out["sumo"]
        ssm = s["ssm"]

        def f(v, unit):
            return "n/a" if v is None else f"{v:.2f} {unit}"
        print(f"  SUMO: {s['collisions']} collisions in {s['steps']} steps of {s['step_s']:g} s; "
              f"SSM device: {ssm['conflicts']} encounters, min TTC {f(ssm['min_ttc_s'], 's')}, "
              f"max DRAC {f(ssm['max_drac_m_s2'], 'm/s^2')}")
    return 0
