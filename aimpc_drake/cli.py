"""Command-line interface: ``aimpc run | diagram | impute | reproduce | bench``.

Bad input (scenario files, arguments) gives one line on stderr naming the field and what is
allowed, and exit status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import math
import shutil
import subprocess
import sys
from pathlib import Path

from .params import builtin_scenarios, load_scenario

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: exit 2 with one line
        self.exit(EXIT_BAD_INPUT, f"aimpc: error: {message}\n")


def _floats3(text: str) -> tuple[float, float, float]:
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers QS,QV,QA") from None
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers QS,QV,QA")
    return vals


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def _jsonable(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _c_stdout_to_stderr():
    """Send anything C libraries write to file descriptor 1 (e.g. OSQP's polishing notes) to
    stderr while computing, so that stdout carries only our output (one JSON object)."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (e.g. captured by a test harness)
        with contextlib.redirect_stdout(sys.stderr):
            yield
        return
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):  # PySys_WriteStdout goes here
            yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()  # C's stdout buffer must drain into stderr before fd 1 is restored
        os.dup2(saved, 1)
        os.close(saved)


def check_backend(name: str) -> None:
    """``ValueError`` unless ``name`` is ``auto`` or a backend usable here."""
    from .solvers import BACKENDS, available_backends

    if name == "auto":
        return
    if name not in BACKENDS:
        raise ValueError(f"--backend {name!r}: allowed auto, {', '.join(BACKENDS)}")
    if name not in available_backends():
        raise ValueError(f"backend {name!r} is not available here; available: "
                         f"{', '.join(available_backends())}")


def check_time_limit(value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"--time-limit = {value!r} is out of range: allowed a finite "
                         f"number > 0 s (omit it to solve to optimality)")


def prepare_out_dir(path: str | os.PathLike | None) -> Path | None:
    """Create ``--out`` before any work is done; ``ValueError`` if it cannot be written."""
    if path is None:
        return None
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".aimpc-write-test"
        probe.write_text("")
        probe.unlink()
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ValueError(f"--out {str(path)[:120]!r}: cannot create or write the directory "
                         f"({reason})") from None
    return out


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
    return sc.replace(**changes) if changes else sc


def cmd_run(args) -> int:
    from .simulate import run_closed_loop

    sc = scenario_with_overrides(args)
    if getattr(args, "fault", None) or getattr(args, "obs_noise_sigma", None) is not None:
        from .params import FaultParams, parse_fault

        specs = dict(sc.faults.specs)
        specs.update(parse_fault(text) for text in (args.fault or ()))
        sigma = (sc.faults.obs_noise_sigma if args.obs_noise_sigma is None
                 else tuple(args.obs_noise_sigma))
        sc = sc.replace(faults=FaultParams(specs=specs, obs_noise_sigma=sigma))
    check_time_limit(args.time_limit)
    check_backend(args.backend)
    prepare_out_dir(args.out)
    with _c_stdout_to_stderr():
        run = run_closed_loop(sc, args.method, backend=args.backend,
                              time_limit_s=args.time_limit)
        out = run.to_json()
        if args.out:
            from .plotting import plot_run

            paths = plot_run(run, args.out)
            out["figures"] = [str(p) for p in paths]
    if args.json:
        print(json.dumps(_jsonable(out)))
    else:
        m = run.metrics
        st = out["solve_time_ms"]
        print(f"scenario {sc.name}, method {args.method}, backend {out['backend']}")
        where = "ahead of" if m.merge_position == "ahead" else "behind"
        outcome = (f"merged {where} the NV at t = {m.merge_time_s:.2f} s"
                   if m.merged else "unable to merge")
        print(f"  outcome: {outcome}; collision: {'YES' if m.collision else 'no'}")
        gap = "n/a" if m.min_gap_m is None else f"{m.min_gap_m:.2f} m"
        dj = "n/a" if m.nv_cost_increase is None else f"{m.nv_cost_increase:.2f}"
        print(f"  min gap in the NV's lane: {gap}; NV travel {m.nv_travel_m:.2f} m, "
              f"hindrance {m.nv_hindrance_m:.2f} m, NV cost increase {dj}")
        print(f"  ego jerk RMS {m.ego_rms_jerk:.2f} m/s^3, peak {m.ego_max_jerk:.2f} m/s^3")
        if st["n"]:
            print(f"  solve time [ms]: median {st['median']:.1f}, p95 {st['p95']:.1f}, "
                  f"max {st['max']:.1f} over {st['n']} steps")
        print(f"  step status: {out['solver_status_counts']}")
        if out["faults_injected"]:
            print(f"  faults injected: {out['faults_injected']}")
        if args.out:
            print(f"  figures: {', '.join(out['figures'])}")
    return 0


def cmd_diagram(args) -> int:
    from .diagram import build_closed_loop

    sc = load_scenario(args.scenario)
    out = prepare_out_dir(args.out)
    loop = build_closed_loop(sc, args.method)
    dot_src = loop.diagram.GetGraphvizString(max_depth=1)
    stem = out / f"closed_loop_{args.method}"
    stem.with_suffix(".dot").write_text(dot_src)
    written = [stem.with_suffix(".dot")]
    dot = shutil.which("dot")
    if dot is None:
        print(f"wrote {written[0]}; Graphviz 'dot' is not installed, so no SVG/PNG "
              "(install graphviz, e.g. apt-get install graphviz)", file=sys.stderr)
        return 1
    for fmt in ("svg", "png"):
        path = stem.with_suffix(f".{fmt}")
        subprocess.run([dot, f"-T{fmt}", "-o", str(path)], input=dot_src.encode(), check=True)
        written.append(path)
    print("\n".join(str(p) for p in written))
    return 0


def cmd_impute(args) -> int:
    from .imputation import impute_csv

    window = args.window
    if window != "full":
        try:
            window = int(window)
        except ValueError:
            raise ValueError(f"--window {args.window!r}: an integer r >= 1 or 'full'") from None
        if window < 1:
            raise ValueError(f"--window {window}: must be >= 1")
    from .params import DT_RANGE_S, VehicleParams

    if not DT_RANGE_S[0] <= args.dt <= DT_RANGE_S[1]:
        raise ValueError(f"--dt {args.dt}: allowed [{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}] s")
    vmax = VehicleParams().v_admissible_max()
    if not 0 <= args.v_ref <= vmax:
        raise ValueError(f"--v-ref {args.v_ref}: allowed [0, {vmax:g}] m/s (admissible "
                         f"envelope)")
    with _c_stdout_to_stderr():
        out = impute_csv(args.csv, dt=args.dt, v_ref=args.v_ref, window=window)
    if args.json:
        print(json.dumps(_jsonable(out)))
    else:
        for row in out["alpha_history"]:
            print(f"t = {row[0]:7.2f} s  alpha = ({row[1]:.3f}, {row[2]:.3f}, {row[3]:.3f})")
        a = out["alpha_final"]
        print(f"final: alpha_s = {a[0]:.3f}, alpha_v = {a[1]:.3f}, alpha_a = {a[2]:.3f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .diagram import METHODS
    from .solvers import BACKENDS

    p = _Parser(prog="aimpc", description="Adaptive interactive mixed-integer MPC for "
                "highway merging, on Drake.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="simulate one closed-loop merge")
    r.add_argument("--scenario", default="A",
                   help=f"built-in scenario ({', '.join(builtin_scenarios())}) or a YAML file")
    r.add_argument("--method", default="aimpc", choices=METHODS)
    r.add_argument("--backend", default="auto", choices=("auto", *BACKENDS))
    r.add_argument("--ego-speed", type=_finite_float, metavar="M_S")
    r.add_argument("--nv-speed", type=_finite_float, metavar="M_S")
    r.add_argument("--nv-offset", type=_finite_float, metavar="M",
                   help="NV start position minus ego start position")
    r.add_argument("--nv-weights", type=_floats3, metavar="QS,QV,QA")
    r.add_argument("--duration", type=_finite_float, metavar="S")
    r.add_argument("--time-limit", type=_finite_float, default=None, metavar="S",
                   help="per-step MIQP time limit (default: none, solve to optimality)")
    r.add_argument("--fault", action="append", metavar="KIND:RATE[:SEED]",
                   help="inject a fault at RATE per control step (repeatable); KIND: "
                        "solver_fail, solver_none, solver_garbage, solver_timeout, "
                        "solver_timeout_incumbent, obs_noise, obs_drop, obs_hold")
    r.add_argument("--obs-noise-sigma", type=_floats3, metavar="S,V,A",
                   help="obs_noise standard deviations [m, m/s, m/s^2]")
    r.add_argument("--out", metavar="DIR", help="write figures here")
    r.add_argument("--json", action="store_true", help="print exactly one JSON object")
    r.set_defaults(func=cmd_run)

    d = sub.add_parser("diagram", help="render the closed-loop diagram (SVG, PNG)")
    d.add_argument("--out", default="diagrams", metavar="DIR")
    d.add_argument("--scenario", default="A")
    d.add_argument("--method", default="aimpc", choices=METHODS)
    d.set_defaults(func=cmd_diagram)

    im = sub.add_parser("impute", help="impute an NV's cost weights from a recorded trajectory")
    im.add_argument("csv", help="CSV with columns t,s,v,a (optional ego_s,ego_v,ego_l)")
    im.add_argument("--dt", type=_finite_float, required=True, metavar="S",
                    help="sampling time of the file")
    im.add_argument("--v-ref", type=_finite_float, required=True, metavar="M_S",
                    help="the NV's reference speed")
    im.add_argument("--window", default="3", metavar="R",
                    help="observation window r (samples r+1), or 'full' for one fit")
    im.add_argument("--json", action="store_true")
    im.set_defaults(func=cmd_impute)

    from .reproduce import add_parser as add_reproduce

    add_reproduce(sub)
    try:
        from .bench import add_parser as add_bench
    except ImportError:  # pragma: no cover - bench is optional tooling
        add_bench = None
    if add_bench is not None:
        add_bench(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except ValueError as exc:
        print(f"aimpc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `aimpc run --json | head`: the reader left; no traceback
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except (OSError, MemoryError) as exc:  # the machine, not the input: one line, status 1
        print(f"aimpc: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
