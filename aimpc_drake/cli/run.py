"""``aimpc run``: simulate one closed-loop merge."""

from __future__ import annotations

import json

from ..params import NV_MODELS, FaultParams, builtin_scenarios, load_scenario, parse_fault
from ..simulate import run_closed_loop
from ..solvers import BACKENDS
from ..viz.plotting import plot_run
from ._common import (METHOD_HELP, c_stdout_to_stderr, check_backend, check_time_limit,
                      finite_float, floats3, jsonable, method_arg, prepare_out_dir)


def scenario_with_overrides(args):
    sc = load_scenario(args.scenario)
    initial = {}
    if args.ego_speed is not None:
        initial["ego_v0_m_s"] = args.ego_speed
    if args.nv_speed is not None:
        initial["nv_v0_m_s"] = args.nv_speed
    if args.nv_offset is not None:
        initial["nv_offset_m"] = args.nv_offset
    changes = {}
    if initial:
        changes["initial"] = initial
    if args.nv_weights is not None:
        changes["nv_mpc"] = {"q": tuple(args.nv_weights)}
    if args.duration is not None:
        changes["sim"] = {"duration_s": args.duration}
    driver = {}
    if getattr(args, "nv_model", None) is not None:
        driver["model"] = args.nv_model
    if getattr(args, "nv_csv", None) is not None:
        driver["replay_csv"] = args.nv_csv
        driver.setdefault("model", "replay")
    if driver:
        changes["nv_driver"] = driver
    return sc.replace(**changes) if changes else sc


def cmd_run(args) -> int:
    sc = scenario_with_overrides(args)
    if getattr(args, "fault", None) or getattr(args, "obs_noise_sigma", None) is not None:
        specs = dict(sc.faults.specs)
        specs.update(parse_fault(text) for text in (args.fault or ()))
        sigma = (sc.faults.obs_noise_sigma if args.obs_noise_sigma is None
                 else tuple(args.obs_noise_sigma))
        sc = sc.replace(faults=FaultParams(specs=specs, obs_noise_sigma=sigma))
    check_time_limit(args.time_limit)
    check_backend(args.backend)
    prepare_out_dir(args.out)
    with c_stdout_to_stderr():
        run = run_closed_loop(sc, args.method, backend=args.backend,
                              time_limit_s=args.time_limit)
        out = run.to_json()
        if args.out:
            paths = plot_run(run, args.out)
            out["figures"] = [str(p) for p in paths]
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        print_run_summary(sc, args.method, run, out, bool(args.out))
    return 0


def format_safety(sm: dict) -> str:
    """One line of the surrogate safety measures (``safety`` of the JSON)."""
    def f(key, unit, fmt=".2f"):
        v = sm.get(key)
        return "n/a" if v is None else f"{v:{fmt}} {unit}"
    return (f"min THW {f('min_time_headway_s', 's')}, min TTC {f('min_ttc_s', 's')}, "
            f"max DRAC {f('max_drac_m_s2', 'm/s^2')}, PET {f('pet_s', 's')}, "
            f"ramp margin {f('ramp_margin_m', 'm', '.1f')}")


def print_run_summary(sc, method: str, run, out: dict, figures: bool = False) -> None:
    """The human-readable summary of one run (``aimpc run`` and ``aimpc sumo``)."""
    m = run.metrics
    st = out["solve_time_ms"]
    print(f"scenario {sc.name}, method {method}, backend {out['backend']}, "
          f"NV driver {out['nv_model']}")
    where = "ahead of" if m.merge_position == "ahead" else "behind"
    outcome = (f"merged {where} the NV at t = {m.merge_time_s:.2f} s"
               if m.merged else "unable to merge")
    print(f"  outcome: {outcome}; collision: {'YES' if m.collision else 'no'}")
    gap = "n/a" if m.min_gap_m is None else f"{m.min_gap_m:.2f} m"
    dj = "n/a" if m.nv_cost_increase is None else f"{m.nv_cost_increase:.2f}"
    hind = "n/a" if m.nv_hindrance_m is None else f"{m.nv_hindrance_m:.2f} m"
    print(f"  min gap in the NV's lane: {gap}; NV travel {m.nv_travel_m:.2f} m, "
          f"hindrance {hind}, NV cost increase {dj}")
    print(f"  ego jerk RMS {m.ego_rms_jerk:.2f} m/s^3, peak {m.ego_max_jerk:.2f} m/s^3")
    print(f"  safety: {format_safety(out['safety'])}")
    if st["n"]:
        print(f"  solve time [ms]: median {st['median']:.1f}, p95 {st['p95']:.1f}, "
              f"max {st['max']:.1f} over {st['n']} steps")
    print(f"  step status: {out['solver_status_counts']}")
    if out["faults_injected"]:
        print(f"  faults injected: {out['faults_injected']}")
    if figures:
        print(f"  figures: {', '.join(out['figures'])}")


def add_parser(sub) -> None:
    r = sub.add_parser("run", help="simulate one closed-loop merge")
    r.add_argument("--scenario", default="A",
                   help=f"built-in scenario ({', '.join(builtin_scenarios())}) or a YAML file")
    r.add_argument("--method", default="aimpc", type=method_arg, help=METHOD_HELP)
    r.add_argument("--backend", default="auto", choices=("auto", *BACKENDS))
    r.add_argument("--ego-speed", type=finite_float, metavar="M_S")
    r.add_argument("--nv-speed", type=finite_float, metavar="M_S")
    r.add_argument("--nv-offset", type=finite_float, metavar="M",
                   help="NV start position minus ego start position")
    r.add_argument("--nv-weights", type=floats3, metavar="QS,QV,QA")
    r.add_argument("--nv-model", choices=NV_MODELS, default=None,
                   help="the NV's driver (default: the scenario's nv_driver.model, qcqp)")
    r.add_argument("--nv-csv", metavar="FILE.csv",
                   help="recorded NV trajectory (t,s,v,a) for --nv-model replay")
    r.add_argument("--duration", type=finite_float, metavar="S")
    r.add_argument("--time-limit", type=finite_float, default=None, metavar="S",
                   help="per-step MIQP time limit (default: the scenario's "
                        "ego_mpc.solve_time_limit_s, 1 s; at the limit the best admissible "
                        "incumbent is applied, else the fallback ladder)")
    r.add_argument("--fault", action="append", metavar="KIND:RATE[:SEED]",
                   help="inject a fault at RATE per control step (repeatable); KIND: "
                        "solver_fail, solver_none, solver_garbage, solver_timeout, "
                        "solver_timeout_incumbent, obs_noise, obs_drop, obs_hold")
    r.add_argument("--obs-noise-sigma", type=floats3, metavar="S,V,A",
                   help="obs_noise standard deviations [m, m/s, m/s^2]")
    r.add_argument("--out", metavar="DIR", help="write figures here")
    r.add_argument("--json", action="store_true", help="print exactly one JSON object")
    r.set_defaults(func=cmd_run)
