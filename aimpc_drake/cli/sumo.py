"""``aimpc sumo``: one merge with SUMO driving the NV (Krauss or IDM), our controller the ego.

Prints the same summary and JSON fields as ``aimpc run`` plus ``sumo``: SUMO's own collision
count, its step count and its SSM device's min TTC / max DRAC for the ego-NV pair.  With
``--flow VEH_PER_H`` the main lanes carry SUMO's own traffic instead and the ego observes the
``--nvs K`` nearest target-lane cars (:mod:`aimpc_drake.systems.sumo_traffic`); ``sumo`` then
also holds the collisions with the ego, the SSM device's gaps and our own checks against the
observed cars.  Needs the optional extra ``pip install -e ".[sumo]"``; without it the command
exits with status 2 and says so.
"""

from __future__ import annotations

import json

from ..cosim import run_sumo, run_sumo_traffic
from ..params import NV_COUNT_RANGE, SUMO_FLOW_MAX_VEH_H, SUMO_NV_MODELS, builtin_scenarios
from ..solvers import BACKENDS
from ..cosim import traffic_scenario
from ..diagram import SumoNv, check_loop
from ..systems.sumo_cosim import libsumo_module
from ..systems.sumo_traffic import check_flow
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
    r.add_argument("--seed", type=int, default=None,
                   help="SUMO's random seed (default 42; with --flow it draws the traffic)")
    r.add_argument("--flow", default=None, metavar="VEH_PER_H",
                   help="fill both main lanes with SUMO's own traffic, this many cars per hour "
                        f"and lane (a whole number in [1, {SUMO_FLOW_MAX_VEH_H}], Poisson "
                        "arrivals); the ego observes the --nvs nearest target-lane cars")
    lo, hi = NV_COUNT_RANGE
    r.add_argument("--nvs", default=None, metavar="K",
                   help=f"with --flow: the number K of target-lane cars the ego observes, "
                        f"{lo} to {hi} (default sumo.flow_nvs = 2: the nearest leader and "
                        "follower; K - K // 2 ahead, K // 2 behind, re-chosen every SUMO step)")
    r.add_argument("--json", action="store_true", help="print exactly one JSON object")
    r.set_defaults(func=cmd_sumo)


def cmd_sumo(args) -> int:
    if args.nv_weights is not None:
        raise ValueError("--nv-weights sets a QCQP NV's weights; SUMO's NV has none (its "
                         "car-following model is --nv-model)")
    flow = None if args.flow is None else check_flow(args.flow)
    if flow is None and args.nvs is not None:
        raise ValueError("--nvs sets how many cars of SUMO's traffic the ego observes; it "
                         "needs --flow")
    if flow is not None:
        for opt, value in (("--nv-speed", args.nv_speed), ("--nv-offset", args.nv_offset)):
            if value is not None:
                raise ValueError(f"{opt} sets the NV's start; with --flow the NVs are SUMO's "
                                 "traffic")
    n_nvs = None
    if args.nvs is not None:
        lo, hi = NV_COUNT_RANGE
        try:
            n_nvs = int(args.nvs)
        except ValueError:
            n_nvs = None
        if n_nvs is None or str(n_nvs) != args.nvs.strip() or not lo <= n_nvs <= hi:
            raise ValueError(f"--nvs {args.nvs!r}: the number of observed cars is an integer "
                             f"in [{lo}, {hi}]")
    sc = scenario_with_overrides(args)
    if args.seed is not None:
        sc = sc.replace(sumo={"seed": args.seed})
    check_time_limit(args.time_limit)
    check_backend(args.backend)
    if flow is not None:
        check_loop(traffic_scenario(sc, n_nvs), args.method, SumoNv(args.sumo_nv_model,
                                                                    flow_veh_h=flow))
    with c_stdout_to_stderr():
        libsumo_module()  # a clear one-line error when the extra is absent
        if flow is None:
            run = run_sumo(sc, args.method, args.sumo_nv_model, backend=args.backend,
                           time_limit_s=args.time_limit)
        else:
            run = run_sumo_traffic(sc, args.method, flow, n_nvs, args.sumo_nv_model,
                                   backend=args.backend, time_limit_s=args.time_limit,
                                   duration_s=args.duration)
        out = run.to_json()
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        print_run_summary(sc, args.method, run, out, auto_backend=args.backend == "auto")
        s = out["sumo"]
        ssm = s["ssm"]

        def f(v, unit):
            return "n/a" if v is None else f"{v:.2f} {unit}"
        if flow is None:
            print(f"  SUMO: {s['collisions']} collisions in {s['steps']} steps of "
                  f"{s['step_s']:g} s; SSM device: {ssm['conflicts']} encounters, min TTC "
                  f"{f(ssm['min_ttc_s'], 's')}, max DRAC {f(ssm['max_drac_m_s2'], 'm/s^2')}")
            return 0
        obs = s["observed"]
        print(f"  SUMO traffic: {s['flow_veh_h']:g} veh/h per lane (seed {s['seed']}), "
              f"{s['cars_inserted']} cars; the ego observed {s['observed_nvs']} slots, "
              f"{obs['cars']} cars, {s['slot_changes']} slot changes")
        print(f"  SUMO: {s['ego_collisions']} collisions with the ego, {s['collisions']} in all, "
              f"in {s['steps']} steps of {s['step_s']:g} s; SSM device (ego): "
              f"{ssm['conflicts']} encounters, min TTC {f(ssm['min_ttc_s'], 's')}, max DRAC "
              f"{f(ssm['max_drac_m_s2'], 'm/s^2')}, min gap to its leader "
              f"{f(ssm['min_space_gap_m'], 'm')}, min time gap {f(ssm['min_time_gap_s'], 's')}")
        print(f"  observed cars: collision {'YES' if obs['collision'] else 'no'}, lane-band "
              f"intrusion {'YES' if obs['lane_band_intrusion'] else 'no'}, min gap "
              f"{f(obs['min_gap_m'], 'm')}, min headway {f(obs['min_time_headway_s'], 's')}")
    return 0
