"""``aimpc run``: simulate one closed-loop merge."""

from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path

from pydrake.geometry import Meshcat

from ..diagram import check_loop
from ..formulations.imputation import write_observation_csv
from ..params import NV_MODELS, FaultParams, builtin_scenarios, load_scenario, parse_fault
from ..simulate import run_closed_loop
from ..solvers import BACKENDS
from ..viz.animate import check_animation_path, write_animation
from ..viz.meshcat import finish_recording, start_recording, write_static_html
from ..viz.plotting import plot_run
from ..viz.progress import progress_bar, sim_progress
from ._common import (METHOD_HELP, c_stdout_to_stderr, check_backend, check_output_file,
                      check_time_limit, finite_float, fixed2, floats3, floats3_of, jsonable,
                      method_arg, prepare_out_dir)


def effective_settings(args, sc) -> dict:
    """What this run used beyond the scenario's name: the command-line overrides, the faults
    (with seeds) and the time limit; recorded in ``--json`` and in the figure's title."""
    overrides = {k: getattr(args, k) for k in ("ego_speed", "nv_speed", "nv_offset",
                                                "nv_weights", "duration")
                 if getattr(args, k, None) is not None}
    return {
        "scenario_source": args.scenario,
        "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in overrides.items()},
        "faults": {k: {"rate": v.rate, "seed": v.seed} for k, v in sc.faults.specs.items()},
        "obs_noise_sigma": (list(sc.faults.obs_noise_sigma)
                            if sc.faults.rate("obs_noise") > 0 else None),
        "backend_requested": args.backend,
        "time_limit_s": (args.time_limit if args.time_limit is not None
                         else sc.ego_mpc.solve_time_limit_s),
        "initial": {"ego_v0_m_s": sc.initial.ego_v0_m_s},
        "nvs": [{"lane": n.lane, "offset_m": n.offset_m, "v0_m_s": n.v0_m_s, "q": list(n.q),
                 "v_ref_m_s": n.v_ref} for n in sc.nvs],
        "duration_s": sc.sim.duration_s,
    }


def settings_line(settings: dict) -> str:
    """The overrides and faults in one line, for a figure's title ('' when there are none)."""
    parts = [f"{k.replace('_', '-')} {v}" for k, v in settings["overrides"].items()]
    parts += [f"fault {k} rate {v['rate']:g} seed {v['seed']}"
              for k, v in settings["faults"].items()]
    if settings["obs_noise_sigma"] is not None:
        parts.append(f"obs-noise-sigma {settings['obs_noise_sigma']}")
    return "; ".join(parts)


#: Longest figure stem [characters]; a longer one keeps its first characters and ends in a
#: hash of the whole, so the name stays readable, short and unique.
MAX_FIGURE_STEM = 64


def _name_part(text: str) -> str:
    """``text`` with every character outside ``[A-Za-z0-9.-]`` as ``-`` (a portable file name)."""
    return re.sub(r"[^A-Za-z0-9.-]+", "-", text).strip("-") or "x"


def _short_hash(text: str, n: int = 6) -> str:
    return hashlib.sha1(text.encode()).hexdigest()[:n]


def figure_stem(args, sc) -> str:
    """The figure's file name (without ``.png``): one per (scenario, method, NV driver, replay
    CSV, overrides, active faults, time limit), so runs into one ``--out`` do not overwrite
    each other.

    ``{scenario}_{method}``, then only what differs from the scenario's defaults:
    ``nv-{model}`` for a driver other than ``qcqp``, ``csv-{file stem}-{hash of its path}`` for a
    replayed CSV, the command-line overrides (``nv-offset-5``, ``duration0.8``), each fault that
    is on (``obs_drop0.5s7``: rate 0.5, seed 7) and ``tl{S}`` for ``--time-limit``.  The scenario
    is its built-in name or the YAML file's stem.  Longer than ``MAX_FIGURE_STEM`` characters:
    cut, and the last 7 are ``_`` and a hash of the whole name.  E.g. ``A_aimpc``,
    ``A_cv_nv-idm_nv-offset-3``, ``scenario-example_aimpc``."""
    source = str(getattr(args, "scenario", "") or sc.name)
    scen = sc.name if source in builtin_scenarios() else Path(source).stem
    parts = [_name_part(scen), _name_part(args.method)]
    drv = sc.nv_driver
    if drv.model != "qcqp":
        parts.append(f"nv-{drv.model}")
    if drv.replay_csv:
        csv = Path(drv.replay_csv)
        parts.append(f"csv-{_name_part(csv.stem)}-{_short_hash(str(csv.resolve()))}")
    for k in ("ego_speed", "nv_speed", "nv_offset", "nv_weights", "duration"):
        v = getattr(args, k, None)
        if v is not None:
            v = "-".join(f"{x:g}" for x in v) if isinstance(v, tuple) else f"{v:g}"
            parts.append(f"{k.replace('_', '-')}{v}")
    for kind, spec in sorted(sc.faults.specs.items()):
        if spec.rate > 0:
            parts.append(f"{kind}{spec.rate:g}s{spec.seed}")
    if sc.faults.rate("obs_noise") > 0 and getattr(args, "obs_noise_sigma", None) is not None:
        parts.append("sigma" + "-".join(f"{x:g}" for x in sc.faults.obs_noise_sigma))
    if getattr(args, "time_limit", None) is not None:
        parts.append(f"tl{args.time_limit:g}")
    stem = "_".join(parts)
    if len(stem) > MAX_FIGURE_STEM:
        stem = f"{stem[:MAX_FIGURE_STEM - 7].rstrip('_-')}_{_short_hash(stem)}"
    return stem


def scenario_with_overrides(args):
    """The scenario of ``--scenario`` with the command line's overrides, NV driver and faults."""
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
    sc = sc.replace(**changes) if changes else sc
    if getattr(args, "fault", None) or getattr(args, "obs_noise_sigma", None) is not None:
        specs = dict(sc.faults.specs)
        specs.update(parse_fault(text) for text in (args.fault or ()))
        sigma = (sc.faults.obs_noise_sigma if args.obs_noise_sigma is None
                 else tuple(args.obs_noise_sigma))
        sc = sc.replace(faults=FaultParams(specs=specs, obs_noise_sigma=sigma))
        if args.obs_noise_sigma is not None and sc.faults.rate("obs_noise") == 0:
            raise ValueError("--obs-noise-sigma sets the obs_noise fault's standard "
                             "deviations, but no obs_noise fault is on (add --fault "
                             "obs_noise:RATE[:SEED])")
    return sc


def cmd_run(args) -> int:
    sc = scenario_with_overrides(args)
    check_time_limit(args.time_limit)
    check_backend(args.backend)
    prepare_out_dir(args.out)
    if args.animate:
        check_animation_path(args.animate)
    if args.meshcat_html:
        check_html_path(args.meshcat_html)
    check_loop(sc, args.method)  # every refusal before a Meshcat server is started
    if args.impute_csv:
        check_output_file("--impute-csv", args.impute_csv, (".csv",))
    meshcat = None
    with c_stdout_to_stderr():
        if args.meshcat or args.meshcat_html:
            meshcat = Meshcat()
            start_recording(meshcat)
            if args.meshcat:
                print(f"Meshcat: open {meshcat.web_url()} (the run plays in real time)",
                      file=sys.stderr, flush=True)
        with progress_bar(sc.sim.duration_s, f"{sc.name} {args.method}", args.json,
                          unit="s simulated") as bar:
            run = run_closed_loop(sc, args.method, backend=args.backend,
                                  time_limit_s=args.time_limit, meshcat=meshcat,
                                  realtime_rate=1.0 if args.meshcat else None,
                                  progress=sim_progress(bar))
        out = run.to_json()
        out["settings"] = effective_settings(args, sc)
        if args.out:
            paths = plot_run(run, args.out, stem=figure_stem(args, sc),
                             subtitle=settings_line(out["settings"]))
            out["figures"] = [str(p) for p in paths]
        if args.animate:
            out["animation"] = str(write_animation(run, args.animate))
        if args.impute_csv:
            t_obs, nv_obs, ego_obs = run.observations()  # NV 1's
            out["impute_csv"] = str(write_observation_csv(args.impute_csv, t_obs, nv_obs[0],
                                                          ego_obs))
        if meshcat is not None:
            finish_recording(meshcat)
            if args.meshcat_html:
                write_static_html(meshcat, args.meshcat_html)
                out["meshcat_html"] = str(args.meshcat_html)
    for w in run_warnings(run, args, sc):
        print(f"aimpc: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        print_run_summary(sc, args.method, run, out, bool(args.out),
                          auto_backend=args.backend == "auto")
        if args.animate:
            print(f"  animation: {out['animation']}")
        if args.meshcat_html:
            print(f"  Meshcat page: {out['meshcat_html']}")
        if args.impute_csv:
            print(f"  impute-ready CSV: {out['impute_csv']} (aimpc impute {out['impute_csv']} "
                  f"--dt {sc.dt_s:g} --v-ref {sc.nvs[0].v_ref:g})")
    if args.meshcat and not args.json and sys.stdin.isatty():
        try:
            input(f"Meshcat at {meshcat.web_url()} (the recording replays there); "
                  "press Enter to exit ")
        except EOFError:
            pass
    return 0


def format_safety(sm: dict) -> str:
    """One line of the surrogate safety measures (``safety`` of the JSON)."""
    def f(key, unit, fmt=".2f"):
        v = sm.get(key)
        return "n/a" if v is None else f"{v:{fmt}} {unit}"
    return (f"min THW {f('min_time_headway_s', 's')}, min TTC {f('min_ttc_s', 's')}, "
            f"max DRAC {f('max_drac_m_s2', 'm/s^2')}, PET {f('pet_s', 's')}, "
            f"ramp margin {f('ramp_margin_m', 'm', '.1f')}")


def print_run_summary(sc, method: str, run, out: dict, figures: bool = False,
                      auto_backend: bool = False) -> None:
    """The human-readable summary of one run (``aimpc run`` and ``aimpc sumo``)."""
    m = run.metrics
    st = out["solve_time_ms"]
    print(f"scenario {sc.name}, method {method}, backend {out['backend']}, "
          f"NV driver {out['nv_model']}")
    where = m.merge_gap or "ahead of the NVs"
    outcome = (f"merged {where} at t = {m.merge_time_s:.2f} s"
               if m.merged else "unable to merge")
    nv_coll = ("" if run.n_nv == 1
               else f"; NV-NV collision: {'YES' if m.nv_collision else 'no'}")
    print(f"  outcome: {outcome}; collision: {'YES' if m.collision else 'no'}{nv_coll}")
    gap = "n/a" if m.min_gap_m is None else f"{m.min_gap_m:.2f} m"

    def each(v, unit=""):  # per NV: one value for K = 1, a list (NV 1 first) for K > 1
        if v is None:
            return "n/a"
        if len(v) == 1:
            return f"{fixed2(v[0])}{unit}"
        return "[" + ", ".join(fixed2(x) for x in v) + "]" + unit
    print(f"  min gap in the NV's lane: {gap}; NV travel {each(m.nv_travel_m, ' m')}, "
          f"hindrance {each(m.nv_hindrance_m, ' m')}, NV cost increase "
          f"{each(m.nv_cost_increase)}")
    print(f"  ego jerk RMS {m.ego_rms_jerk:.2f} m/s^3, peak {m.ego_max_jerk:.2f} m/s^3")
    for nv in out["nvs"]:
        if nv["safety"] is not None:
            label = "" if run.n_nv == 1 else f" (NV {nv['index']})"
            print(f"  safety{label}: {format_safety(nv['safety'])}")
    if st["n"]:
        chose = (f" (backend auto chose {out['backend']}; --backend bnb is the licence-free "
                 f"solver docs/performance.md times)" if auto_backend else "")
        print(f"  solve time [ms]: median {st['median']:.1f}, p95 {st['p95']:.1f}, "
              f"max {st['max']:.1f} over {st['n']} steps{chose}")
    print(f"  step status: {out['solver_status_counts']}")
    if out["faults_injected"]:
        print(f"  faults injected: {out['faults_injected']}")
    for nv in out["nvs"]:
        if "tracking" in nv:
            print(f"  NV {nv['index']}: {tracking_line(nv['tracking'])}")
    if figures:
        print(f"  figures: {', '.join(out['figures'])}")


def tracking_line(tr: dict) -> str:
    """One NV's switch and how the estimate followed it (the JSON's ``tracking`` entry)."""
    sw = tr.get("switch")
    if sw is None:
        text = "no switch"
    elif not sw["switched"]:
        text = f"switch on {sw['trigger']} never triggered"
    else:
        def nature(n):
            return n["model"] if n["q"] is None else "(" + ", ".join(
                f"{x:.3g}" for x in n["q"]) + ")"
        text = (f"switched at t = {sw['time_s']:.2f} s on {sw['trigger']}, "
                f"{nature(sw['before'])} -> {nature(sw['after'])}")
    if "tracking_delay_s" in tr:
        d = tr["tracking_delay_s"]
        text += ("; estimate within 0.1 never" if d is None
                 else f"; estimate within 0.1 after {d:.2f} s")
        if "tracking_delay_equivalent_s" in tr:
            e = tr["tracking_delay_equivalent_s"]
            text += (" (of weights that plan alike: never)" if e is None
                     else f" (of weights that plan alike: {e:.2f} s)")
    alarms = tr.get("change_alarms")
    if alarms:
        text += f"; CHANGE_DETECTED {alarms['alarms']} (before the switch {alarms['false_alarms']})"
    return text


def run_warnings(run, args, sc) -> list[str]:
    """Things a user should not miss: every MPC step a fallback (e.g. a --time-limit too small
    for any solve), or no step solved at all."""
    out = []
    steps = run.steps
    if steps and not any(s.status in ("optimal", "time_limit_incumbent") for s in steps):
        tl = args.time_limit if args.time_limit is not None else sc.ego_mpc.solve_time_limit_s
        counts = run.status_counts()
        out.append(f"no MPC step was solved ({counts}); the ego drove on fallbacks only"
                   + (f" (per-step time limit {tl:g} s: too small?)" if tl is not None else ""))
    return out


def check_html_path(path) -> None:
    """``ValueError`` (one line) unless ``path`` ends in .html and its folder can be created."""
    check_output_file("--meshcat-html", path, (".html", ".htm"))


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
    r.add_argument("--obs-noise-sigma", type=floats3_of("S,V,A"), metavar="S,V,A",
                   help="obs_noise standard deviations [m, m/s, m/s^2]; needs --fault "
                        "obs_noise:RATE (or an obs_noise fault in the scenario file)")
    r.add_argument("--out", metavar="DIR",
                   help="write the figure here, named by scenario, method, NV driver, replay CSV "
                        "and what else differs from the scenario (e.g. A_cv_nv-idm.png; at most "
                        f"{MAX_FIGURE_STEM} characters before .png)")
    r.add_argument("--animate", metavar="FILE.gif|FILE.mp4",
                   help="write an animation: top view to scale with each MPC step's plans")
    r.add_argument("--meshcat", action="store_true",
                   help="show the run live in Drake's Meshcat (in real time; prints the URL)")
    r.add_argument("--meshcat-html", metavar="FILE.html",
                   help="record the Meshcat view and save it as one self-contained page")
    r.add_argument("--impute-csv", metavar="FILE.csv",
                   help="write the NV's and the ego's states at each sampling instant as the "
                        "CSV `aimpc impute` reads (t,s,v,a,ego_s,ego_v,ego_l; true states)")
    r.add_argument("--json", action="store_true", help="print exactly one JSON object")
    r.set_defaults(func=cmd_run)
