"""Adversarial audit of the `aimpc` CLI: about 390 bad or edge-case invocations, each checked
for its exit status, a traceback on stderr, a one-line message, and (with --json) exactly one
JSON object on stdout.  Written by an independent helper session; kept so it can be re-run.

    python analysis/cli_audit/audit.py [NAME-FILTER ...]      # about 5 minutes

Scratch files and results.json go to $CLI_AUDIT_DIR (default /tmp/aimpc_cli_audit)."""
from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import random
import resource
import shlex
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

AIMPC = shutil.which("aimpc") or "aimpc"
ROOT = Path(os.environ.get("CLI_AUDIT_DIR", "/tmp/aimpc_cli_audit"))
W = ROOT / "work"
W.mkdir(parents=True, exist_ok=True)
os.chdir(W)
TIMEOUT_DEFAULT = 120

CASES: list[dict] = []


def case(name, argv, expect="err", json_mode=None, timeout=TIMEOUT_DEFAULT, stdin=None):
    """expect: 'err' (must exit 2 cleanly), 'ok' (must exit 0 with finite output),
    'either' (exit 0 with finite output, or a clean exit 2)."""
    if json_mode is None:
        json_mode = "--json" in argv
    CASES.append(dict(name=name, argv=[AIMPC, *argv], expect=expect, json=json_mode,
                      timeout=timeout))


def wfile(name, content, mode="w"):
    p = W / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8")
    return str(p)


QUICK = ["--backend", "bnb", "--duration", "0.8"]


def yaml_case(name, text, expect="err", quick=True, extra=(), timeout=TIMEOUT_DEFAULT):
    f = wfile(f"sc_{name}.yaml", text)
    argv = ["run", "--scenario", f, "--json", *(QUICK if quick else ["--backend", "bnb"]), *extra]
    case(f"yaml:{name}", argv, expect, timeout=timeout)


# --------------------------------------------------------------------------- scenario files
yaml_case("empty", "")
yaml_case("comment-only", "# nothing\n# here\n")
yaml_case("whitespace-only", "   \n\n  \n")
yaml_case("null-doc", "null\n")
yaml_case("tilde-doc", "~\n")
yaml_case("top-list", "- initial\n- sim\n")
yaml_case("top-scalar-int", "42\n")
yaml_case("top-scalar-str", "hello world\n")
yaml_case("top-empty-list", "[]\n")
yaml_case("top-empty-map", "{}\n", expect="ok")
yaml_case("syntax-unclosed-flow", "initial: {ego_v0_m_s: 10\n")
yaml_case("syntax-bad-indent", "initial:\n  ego_v0_m_s: 10\n nv_v0_m_s: 12\n")
yaml_case("syntax-tab-indent", "initial:\n\tego_v0_m_s: 10\n")
yaml_case("syntax-colon-garbage", "initial: : : :\n")
yaml_case("multi-doc", "initial: {ego_v0_m_s: 10}\n---\ninitial: {ego_v0_m_s: 11}\n")
yaml_case("duplicate-key", "initial:\n  ego_v0_m_s: 10\n  ego_v0_m_s: 11\n")
yaml_case("duplicate-top-key", "initial: {}\ninitial: {}\n")
yaml_case("unhashable-key", "? [a, b]\n: 1\n")
yaml_case("python-tag", "initial: !!python/object/apply:os.system ['echo pwned']\n")
yaml_case("binary-tag", "initial:\n  ego_v0_m_s: !!binary aGVsbG8=\n")
yaml_case("unknown-top-key", "warp: 9\n")
yaml_case("unknown-section-key", "initial:\n  warp: 9\n")
yaml_case("nonstring-top-key", "1: 2\n")
yaml_case("nonstring-section-key", "initial:\n  1: 2\n")
yaml_case("null-key", "initial:\n  ~: 2\n")
yaml_case("section-list", "initial: []\n")
yaml_case("section-scalar", "initial: 5\n")
yaml_case("section-string", "vehicle: fast\n")
yaml_case("section-null", "initial:\n", expect="ok")
yaml_case("string-for-number", "initial:\n  ego_v0_m_s: fast\n")
yaml_case("bool-for-number", "initial:\n  ego_v0_m_s: true\n")
yaml_case("list-for-number", "initial:\n  ego_v0_m_s: [10]\n")
yaml_case("null-for-number", "initial:\n  ego_v0_m_s: null\n")
yaml_case("N-float", "ego_mpc:\n  N: 15.0\n")
yaml_case("N-string", "ego_mpc:\n  N: '15'\n")
yaml_case("N-zero", "ego_mpc:\n  N: 0\n")
yaml_case("N-negative", "ego_mpc:\n  N: -3\n")
yaml_case("N-huge-1e8", "ego_mpc:\n  N: 100000000\n", expect="err", timeout=60)
yaml_case("N-huge-400-digits", "ego_mpc:\n  N: 1" + "0" * 400 + "\n")
yaml_case("T-zero", "nv_mpc:\n  T: 0\n")
yaml_case("T-huge", "nv_mpc:\n  T: 1000000\n", expect="err", timeout=60)
yaml_case("r-zero", "estimator:\n  r: 0\n")
yaml_case("r-huge-400-digits", "estimator:\n  r: 1" + "0" * 400 + "\n")
yaml_case("r-huge", "estimator:\n  r: 1000000000\n", expect="either", timeout=60)
yaml_case("dt-zero", "ego_mpc: {dt_s: 0}\nnv_mpc: {dt_s: 0}\n")
yaml_case("dt-negative", "ego_mpc: {dt_s: -0.4}\nnv_mpc: {dt_s: -0.4}\n")
yaml_case("dt-nan", "ego_mpc: {dt_s: .nan}\n")
yaml_case("dt-inf", "ego_mpc: {dt_s: .inf}\n")
yaml_case("dt-1e309-str", "ego_mpc: {dt_s: 1e309}\n")
yaml_case("dt-1.0e+309", "ego_mpc: {dt_s: 1.0e+309}\n")
yaml_case("dt-mismatch", "ego_mpc: {dt_s: 0.3}\n")
yaml_case("dt-both-0.2", "ego_mpc: {dt_s: 0.2}\nnv_mpc: {dt_s: 0.2}\n", expect="either")
yaml_case("dt-tiny-both", "ego_mpc: {dt_s: 1.0e-300}\nnv_mpc: {dt_s: 1.0e-300}\n",
          expect="err", timeout=60)
yaml_case("dt-huge-both", "ego_mpc: {dt_s: 1.0e+300}\nnv_mpc: {dt_s: 1.0e+300}\n",
          expect="either", quick=False, timeout=60)
yaml_case("ego-v-huge-int", "initial:\n  ego_v0_m_s: 1" + "0" * 400 + "\n")
yaml_case("offset-huge-int", "initial:\n  nv_offset_m: 1" + "0" * 400 + "\n")
yaml_case("tau-zero", "vehicle: {tau_s: 0}\n")
yaml_case("tau-negative", "vehicle: {tau_s: -0.275}\n")
yaml_case("tau-tiny", "vehicle: {tau_s: 1.0e-300}\n", expect="either")
yaml_case("omega-zero", "vehicle: {omega_n_rad_s: 0}\n")
yaml_case("zeta-negative", "vehicle: {zeta: -1}\n")
yaml_case("umin-positive", "vehicle: {u_min_m_s2: 1}\n")
yaml_case("slope-positive", "vehicle: {m1_1_s: 0.1}\n")
yaml_case("b-zero", "vehicle: {b1_m_s2: 0}\n")
yaml_case("length-huge", "vehicle: {length_m: 1.0e+6}\n")
yaml_case("vmax-tiny", "vehicle: {v_max_m_s: 1.0}\n")
yaml_case("neg-weight-qv", "ego_mpc: {q_v: -1}\n")
yaml_case("neg-weight-terminal", "ego_mpc: {terminal_weight: -5}\n")
yaml_case("neg-gap", "ego_mpc: {gap_m: -3}\n")
yaml_case("zero-qua", "ego_mpc: {q_ua: 0}\n")
yaml_case("huge-weight", "ego_mpc: {q_l: 1.0e+300}\n", expect="either")
yaml_case("nv-q-sum-1.5", "nv_mpc: {q: [0.5, 0.5, 0.5]}\n")
yaml_case("nv-q-two", "nv_mpc: {q: [1, 0]}\n")
yaml_case("nv-q-four", "nv_mpc: {q: [1, 0, 0, 0]}\n")
yaml_case("nv-q-zeros", "nv_mpc: {q: [0, 0, 0]}\n")
yaml_case("nv-q-negative", "nv_mpc: {q: [-1, 1, 1]}\n")
yaml_case("nv-q-nan", "nv_mpc: {q: [.nan, 0, 1]}\n")
yaml_case("nv-q-strings", "nv_mpc: {q: [a, b, c]}\n")
yaml_case("nv-q-scalar", "nv_mpc: {q: 1}\n")
yaml_case("nv-q-mapping", "nv_mpc: {q: {a: 1}}\n")
yaml_case("nv-q-bools", "nv_mpc: {q: [true, false, false]}\n")
yaml_case("nv-q-string-scalar", "nv_mpc: {q: '0,1,0'}\n")
yaml_case("nv-q-neg-zero", "nv_mpc: {q: [-0.0, 1, 0]}\n", expect="ok")
yaml_case("alpha0-bad", "estimator: {alpha0: [0.5, 0.5, 0.5]}\n")
yaml_case("alpha0-strings", "estimator: {alpha0: [x, y, z]}\n")
yaml_case("ego-speed-negative", "initial: {ego_v0_m_s: -1}\n")
yaml_case("ego-speed-40", "initial: {ego_v0_m_s: 40}\n")
yaml_case("ego-speed-just-above", "initial: {ego_v0_m_s: 36.000001}\n")
yaml_case("nv-speed-above", "initial: {nv_v0_m_s: 100}\n")
yaml_case("vref-above", "ego_mpc: {v_ref_m_s: 50}\n")
yaml_case("nv-vref-negative", "nv_mpc: {v_ref_m_s: -1}\n")
yaml_case("nv-vref-null", "nv_mpc: {v_ref_m_s: null}\n", expect="ok")
yaml_case("ramp-end-behind", "road: {ramp_end_m: -10}\n")
yaml_case("ramp-end-on-ego", "road: {ramp_end_m: 4.5}\n")
yaml_case("ramp-end-behind-start", "initial: {ego_s0_m: 200}\n")
yaml_case("ramp-end-just-ahead", "road: {ramp_end_m: 4.6}\n", expect="either")
yaml_case("start-inside-other-car", "road: {lane_width_m: 1.5}\n")
yaml_case("lane-equals-width", "road: {lane_width_m: 1.8}\n")
yaml_case("offset-huge-float", "initial: {nv_offset_m: 1.0e+300}\n", expect="either")
yaml_case("ego-s0-hugely-negative", "initial: {ego_s0_m: -1.0e+300}\n", expect="either")
yaml_case("ego-s0-large-negative", "initial: {ego_s0_m: -1.0e+12}\n", expect="either")
yaml_case("ellipse-b-0.5", "nv_mpc: {ellipse_b_lanes: 0.5}\n")
yaml_case("ellipse-a-small", "nv_mpc: {ellipse_a_m: 3}\n")
yaml_case("n-lanes-2", "road: {n_lanes: 2}\n")
yaml_case("l-ref-2", "ego_mpc: {l_ref: 2}\n")
yaml_case("duration-zero", "sim: {duration_s: 0}\n", quick=False)
yaml_case("duration-negative", "sim: {duration_s: -1}\n", quick=False)
yaml_case("duration-nan", "sim: {duration_s: .nan}\n", quick=False)
yaml_case("duration-string", "sim: {duration_s: 8s}\n", quick=False)
yaml_case("duration-huge", "sim: {duration_s: 1.0e+9}\n", expect="err", quick=False, timeout=60)
yaml_case("fault-rate-1.5", "faults: {obs_drop: {rate: 1.5}}\n")
yaml_case("fault-rate-neg", "faults: {obs_drop: {rate: -0.1}}\n")
yaml_case("fault-rate-nan", "faults: {obs_drop: {rate: .nan}}\n")
yaml_case("fault-seed-neg", "faults: {obs_drop: {rate: 0.5, seed: -1}}\n")
yaml_case("fault-seed-float", "faults: {obs_drop: {rate: 0.5, seed: 1.5}}\n")
yaml_case("fault-seed-string", "faults: {obs_drop: {rate: 0.5, seed: x}}\n")
yaml_case("fault-seed-huge", "faults: {obs_drop: {rate: 0.5, seed: 1" + "0" * 60 + "}}\n",
          expect="either")
yaml_case("fault-unknown-kind", "faults: {cosmic_ray: {rate: 0.5}}\n")
yaml_case("fault-unknown-field", "faults: {obs_drop: {rate: 0.5, burst: 3}}\n")
yaml_case("fault-spec-scalar", "faults: {obs_drop: 0.5}\n")
yaml_case("faults-list", "faults: []\n")
yaml_case("sigma-negative", "faults: {obs_noise_sigma: [-1, 0, 0]}\n")
yaml_case("sigma-two", "faults: {obs_noise_sigma: [1, 2]}\n")
yaml_case("sigma-string", "faults: {obs_noise_sigma: abc}\n")
yaml_case("name-list", "name: [a]\n")
yaml_case("description-int", "description: 5\n")
yaml_case("paper-result-list", "paper_result: [a]\n")
yaml_case("unicode-name", "name: \"Ünïcødé 🚗 合流\"\ndescription: \"ß\"\n", expect="ok")
yaml_case("bom-utf8", "\ufeffinitial: {ego_v0_m_s: 10}\n", expect="either")
yaml_case("sexagesimal", "initial: {ego_v0_m_s: 1:30}\n")
yaml_case("deep-nesting", "initial: " + "[" * 20000 + "]" * 20000 + "\n")
yaml_case("long-value-list", "initial:\n  ego_v0_m_s: [" + ", ".join(["1"] * 20000) + "]\n")
yaml_case("alias-bomb",
          "a: &a [x,x,x,x,x,x,x,x,x,x]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
          "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
          "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]\nname: [*e,*e,*e,*e,*e,*e,*e,*e,*e,*e]\n",
          timeout=60)
# non-text files
wfile("sc_binary.yaml", bytes(random.Random(1).randrange(256) for _ in range(4096)))
case("file:binary-junk", ["run", "--scenario", str(W / "sc_binary.yaml"), "--json", *QUICK])
wfile("sc_utf16.yaml", "initial: {ego_v0_m_s: 10}\n".encode("utf-16"))
case("file:utf16", ["run", "--scenario", str(W / "sc_utf16.yaml"), "--json", *QUICK])
wfile("sc_latin1.yaml", "name: caf\xe9\n".encode("latin-1"))
case("file:latin1", ["run", "--scenario", str(W / "sc_latin1.yaml"), "--json", *QUICK])
wfile("sc_nul.yaml", b"initial:\n  ego_v0_m_s: 1\x000\n")
case("file:nul-byte", ["run", "--scenario", str(W / "sc_nul.yaml"), "--json", *QUICK])
case("file:nonexistent", ["run", "--scenario", str(ROOT / "nope" / "none.yaml"), "--json"])
case("file:directory", ["run", "--scenario", str(W), "--json"])
case("file:dev-null", ["run", "--scenario", "/dev/null", "--json"])
case("file:empty-string", ["run", "--scenario", "", "--json"])
case("file:name-too-long", ["run", "--scenario", "x" * 300, "--json"])
case("file:path-component-too-long", ["run", "--scenario", "/tmp/" + "y" * 300 + "/a.yaml"])
case("file:path-too-long", ["run", "--scenario", "/".join(["abcdefgh"] * 600)])
fifo = W / "sc_fifo.yaml"
if not fifo.exists():
    os.mkfifo(fifo)
case("file:fifo", ["run", "--scenario", str(fifo), "--json"], timeout=30)
loop = W / "sc_loop.yaml"
if not loop.is_symlink():
    os.symlink(loop, loop)
case("file:symlink-loop", ["run", "--scenario", str(loop), "--json"])
case("file:lowercase-builtin", ["run", "--scenario", "a", "--json"])
case("file:builtin-with-ext", ["run", "--scenario", "A.yaml", "--json"])
uni = wfile("sc_ünï 合流.yaml", "initial: {ego_v0_m_s: 10}\n")
case("file:unicode-path-valid", ["run", "--scenario", uni, "--json", *QUICK], expect="ok")

# --------------------------------------------------------------------------- run: CLI args
R = ["run", "--json", *QUICK]
for flag in ("--ego-speed", "--nv-speed"):
    for v in ("abc", "nan", "inf", "-inf", "1e309", "-1", "40", "36.0001", "", " ", "1e-400x"):
        case(f"run{flag}={v!r}", [*R, f"{flag}={v}"])
for v in ("1_0", "\u0661\u0660", "\uff11\uff10"):  # underscore, Arabic-Indic, fullwidth digits
    case(f"run--ego-speed={v!r}(odd-but-numeric)", [*R, f"--ego-speed={v}"], expect="either")
case("run--ego-speed=0 (edge)", [*R, "--ego-speed", "0"], expect="ok")
case("run--ego-speed=36 --nv-speed=36 (edge)", [*R, "--ego-speed", "36", "--nv-speed", "36"],
     expect="ok")
case("run--nv-speed=0 (edge)", [*R, "--nv-speed", "0"], expect="ok")
case("run--ego-speed=1e-300 (edge)", [*R, "--ego-speed", "1e-300"], expect="ok")
for v in ("nan", "inf", "abc"):
    case(f"run--nv-offset={v}", [*R, f"--nv-offset={v}"])
for v in ("1e308", "-1e308", "1e15", "-1e15"):
    case(f"run--nv-offset={v}", [*R, f"--nv-offset={v}"], expect="either")
for v in ("1,0", "0.5,0.5,0.5", "a,b,c", "1,0,0,", "", "nan,0,1", "inf,0,0", "-1,1,1",
          "0.3333,0.3333,0.3333", "1/3,1/3,1/3", "1;0;0", "1,0,0,0", ",,", "1e309,0,0",
          "0.1,0.1,0.1", "-1e-3,1.001,0"):
    case(f"run--nv-weights={v!r}", [*R, f"--nv-weights={v}"])
for v in ("-0,1,0", "0,1,0", " 0 , 1 , 0 ", "1,0,0", "0,0,1", "\uff11,0,0", "1e-7,1,0"):
    case(f"run--nv-weights={v!r}(valid)", [*R, f"--nv-weights={v}"], expect="ok")
RD = ["run", "--json", "--backend", "bnb"]
for v in ("0", "-0", "-1", "nan", "inf", "1e309", "abc", "-1e-9"):
    case(f"run--duration={v}", [*RD, f"--duration={v}"])
case("run--duration=0.4 (one period)", [*RD, "--duration", "0.4"], expect="ok")
case("run--duration=0.1 (< one period)", [*RD, "--duration", "0.1"], expect="either")
case("run--duration=0.5 (not a multiple)", [*RD, "--duration", "0.5"], expect="either")
case("run--duration=1e-9 (tiny)", [*RD, "--duration", "1e-9"], expect="either")
case("run--duration=1e-300 (tiny)", [*RD, "--duration", "1e-300"], expect="either")
case("run--duration=0.4000000001", [*RD, "--duration", "0.4000000001"], expect="either")
case("run--duration=1e7 (huge)", [*RD, "--duration", "1e7"], expect="err", timeout=60)
for v in ("0", "-1", "nan", "inf", "abc"):
    case(f"run--time-limit={v}", [*R, f"--time-limit={v}"])
case("run--time-limit=1e-12", [*R, "--time-limit", "1e-12"], expect="either")
for v in ("solver_fail:1.5", "solver_fail:-0.1", "solver_fail:nan", "solver_fail:inf",
          "solver_fail:0.5:-1", "solver_fail:0.5:1.5", "solver_fail:0.5:abc", "bogus:0.5",
          "solver_fail", "solver_fail:0.5:1:2", "SOLVER_FAIL:0.5", ":0.5", "solver_fail::1",
          "", "solver_fail:1e309", "obs_drop: 0.5x"):
    case(f"run--fault={v!r}", [*R, f"--fault={v}"])
for v in ("solver_fail:1", "solver_garbage:1", "solver_timeout:1", "obs_drop:1", "obs_hold:1",
          "obs_noise:1:7", "solver_none:0.5:3", "solver_timeout_incumbent:1"):
    case(f"run--fault={v}(valid)", [*R, f"--fault={v}"], expect="ok")
case("run--fault big seed", [*R, "--fault", "obs_drop:0.5:" + "9" * 40], expect="either")
for v in ("-1,0,0", "nan,0,0", "1,2", "1e309,0,0", "a,b,c"):
    case(f"run--obs-noise-sigma={v!r}", [*R, "--fault", "obs_noise:1", f"--obs-noise-sigma={v}"])
case("run--obs-noise-sigma huge", [*R, "--fault", "obs_noise:1", "--obs-noise-sigma",
                                   "1e300,1e300,1e300"], expect="either")
case("run--obs-noise-sigma 1e200", [*R, "--fault", "obs_noise:1", "--obs-noise-sigma",
                                    "1e200,1e200,1e200"], expect="either")
case("run--method bogus", [*R, "--method", "bogus"])
case("run--backend bogus", ["run", "--json", "--backend", "bogus"])
case("run--backend drake-gurobi", ["run", "--json", "--backend", "drake-gurobi", "--duration", "0.8"])
case("run--backend drake-mosek", ["run", "--json", "--backend", "drake-mosek", "--duration", "0.8"])
case("run unknown flag", [*R, "--warp", "9"])
case("run extra positional", [*R, "extra"])
case("run missing value", [*R, "--ego-speed"])
case("run --scenario Z", ["run", "--json", "--scenario", "Z"])
afile = wfile("i_am_a_file", "x\n")
case("run --out is a file", [*R, "--out", afile])
case("run --out under a file", [*R, "--out", afile + "/sub"])
case("run --out /proc (unwritable)", [*R, "--out", "/proc/aimpc_out"])
case("run --out /sys (unwritable)", [*R, "--out", "/sys/aimpc_out"])
case("run --out name too long", [*R, "--out", str(ROOT) + "/" + "z" * 300])
case("run --out valid", [*R, "--out", str(W / "outdir")], expect="ok")
# backends that print from C, JSON must stay clean
case("run --backend scip json", ["run", "--json", "--backend", "scip", "--duration", "1.2"],
     expect="ok", timeout=180)
case("run --backend gurobipy json", ["run", "--json", "--backend", "gurobipy", "--duration", "1.2"],
     expect="ok", timeout=180)
case("run --backend auto json", ["run", "--json", "--duration", "1.2"], expect="ok", timeout=180)
case("run --backend drake-bnb json", ["run", "--json", "--backend", "drake-bnb", "--duration",
                                      "0.4"], expect="ok", timeout=180)
for sc, m in (("B", "nonadaptive"), ("C", "cv"), ("B", "ca"), ("C", "aimpc")):
    case(f"run valid {sc} {m}", ["run", "--json", "--backend", "bnb", "--scenario", sc,
                                 "--method", m], expect="ok")
case("run text-mode valid", ["run", "--backend", "bnb", "--duration", "0.8"], expect="ok")
case("run text-mode duration<dt", ["run", "--backend", "bnb", "--duration", "0.1"],
     expect="either")
case("no command", [])
case("unknown command", ["warp"])

# --------------------------------------------------------------------------- diagram
case("diagram --out is a file", ["diagram", "--out", afile])
case("diagram --out /proc", ["diagram", "--out", "/proc/aimpc_diag"])
case("diagram --scenario missing", ["diagram", "--out", str(W / "d1"), "--scenario", "nope.yaml"])
case("diagram --scenario bad yaml", ["diagram", "--out", str(W / "d2"), "--scenario",
                                     str(W / "sc_nv-q-sum-1.5.yaml")])
case("diagram --method bogus", ["diagram", "--out", str(W / "d3"), "--method", "bogus"])
case("diagram valid", ["diagram", "--out", str(W / "diag")], expect="ok")

# --------------------------------------------------------------------------- impute
def traj_rows(n=12, dt=0.4, v0=12.0, acc=0.5, t0=0.0):
    rows, s, v = [], 0.0, v0
    for k in range(n):
        rows.append((t0 + k * dt, s, v, acc if k < n // 2 else 0.0))
        s += v * dt
        v += (acc if k < n // 2 else 0.0) * dt
    return rows


def csv_text(rows, header="t,s,v,a"):
    return header + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n"


good = traj_rows()
IM = ["--dt", "0.4", "--v-ref", "16", "--json"]


def csv_case(name, text, expect="err", extra=None, timeout=TIMEOUT_DEFAULT):
    f = wfile(f"im_{name}.csv", text)
    case(f"impute:{name}", ["impute", f, *(IM if extra is None else extra)], expect,
         json_mode=True if extra is None else "--json" in extra, timeout=timeout)


csv_case("empty", "")
csv_case("header-only", "t,s,v,a\n")
csv_case("single-row", csv_text(good[:1]))
csv_case("two-rows-window3", csv_text(good[:2]))
csv_case("missing-column-v", "t,s,a\n0,0,0\n0.4,4.8,0\n0.8,9.6,0\n0.12,14.4,0\n")
csv_case("missing-column-t", "s,v,a\n0,12,0\n4.8,12,0\n9.6,12,0\n14.4,12,0\n")
csv_case("partial-ego-columns", csv_text([(*r, 0.0) for r in good], "t,s,v,a,ego_s"))
csv_case("non-numeric-cell", csv_text(good).replace("12.0", "twelve", 1))
csv_case("nan-cell", csv_text(good).replace("12.0", "nan", 1))
csv_case("inf-cell", csv_text(good).replace("12.0", "inf", 1))
csv_case("1e309-cell", csv_text(good).replace("12.0", "1e309", 1))
csv_case("empty-cell", "t,s,v,a\n0,0,,0\n0.4,4.8,12,0\n0.8,9.6,12,0\n1.2,14.4,12,0\n")
csv_case("short-row", "t,s,v,a\n0,0,12\n0.4,4.8,12,0\n0.8,9.6,12,0\n1.2,14.4,12,0\n")
csv_case("long-row", "t,s,v,a\n0,0,12,0,9\n0.4,4.8,12,0\n0.8,9.6,12,0\n1.2,14.4,12,0\n")
nm = list(good)
nm[5], nm[6] = nm[6], nm[5]
csv_case("non-monotone-time", csv_text(nm))
dup = list(good)
dup[4] = (dup[3][0], *dup[4][1:])
csv_case("duplicated-timestamp", csv_text(dup))
csv_case("dt-mismatch-file-0.2", csv_text(traj_rows(dt=0.2)))
nu = [(r[0] + (0.05 if i == 5 else 0.0), *r[1:]) for i, r in enumerate(good)]
csv_case("non-uniform-spacing", csv_text(nu))
csv_case("binary-junk", bytes(random.Random(2).randrange(256) for _ in range(2048)))
csv_case("utf16", csv_text(good).encode("utf-16"))
csv_case("bom-header", "\ufeff" + csv_text(good), expect="either")
csv_case("semicolon-separated", csv_text(good).replace(",", ";"))
csv_case("uppercase-header", csv_text(good, "T,S,V,A"))
csv_case("huge-values", csv_text([(r[0], r[1] * 1e300, r[2] * 1e300, r[3] * 1e300)
                                  for r in good]), expect="either")
csv_case("negative-speeds", csv_text([(r[0], -r[1], -r[2], -r[3]) for r in good]),
         expect="either")
csv_case("speeds-above-envelope", csv_text([(r[0], r[1] * 100, r[2] * 100, r[3]) for r in good]),
         expect="either")
csv_case("constant-state", csv_text([(0.4 * k, 0.0, 0.0, 0.0) for k in range(10)]),
         expect="either")
csv_case("nul-bytes", csv_text(good).replace("\n", "\x00\n", 3), expect="err")
csv_case("header-dup-columns", csv_text([(*r, r[0]) for r in good], "t,s,v,a,t"),
         expect="either")
csv_case("window-larger-than-file", csv_text(good), extra=["--dt", "0.4", "--v-ref", "16",
                                                            "--window", "100", "--json"])
csv_case("t-offset-huge", csv_text(traj_rows(t0=1e15)), expect="either")
csv_case("whitespace-cells", csv_text(good).replace(",", " , "), expect="ok")
csv_case("quoted-cells", "\n".join(",".join(f'"{c}"' for c in ln.split(","))
                                   for ln in csv_text(good).splitlines()) + "\n", expect="ok")
csv_case("ego-columns-valid", csv_text([(*r, r[1] - 20, 12.0, 0.0) for r in good],
                                       "t,s,v,a,ego_s,ego_v,ego_l"), expect="ok")
csv_case("ego-columns-nan", csv_text([(*r, float("nan"), 12.0, 0.0) for r in good],
                                     "t,s,v,a,ego_s,ego_v,ego_l"))
gf = wfile("im_good.csv", csv_text(good))
IMB = ["impute", gf]
for v in ("0", "-0.4", "nan", "inf", "abc", "1e-300"):
    case(f"impute --dt={v}", [*IMB, f"--dt={v}", "--v-ref", "16", "--json"])
for v in ("-1", "nan", "inf", "abc"):
    case(f"impute --v-ref={v}", [*IMB, "--dt", "0.4", f"--v-ref={v}", "--json"])
case("impute --v-ref=1e300", [*IMB, "--dt", "0.4", "--v-ref=1e300", "--json"], expect="either")
case("impute --v-ref=100 (above envelope)", [*IMB, "--dt", "0.4", "--v-ref=100", "--json"],
     expect="err")
for v in ("0", "-1", "abc", "3.5", "", "1e3"):
    case(f"impute --window={v!r}", [*IMB, "--dt", "0.4", "--v-ref", "16", f"--window={v}",
                                     "--json"])
case("impute --window= 3 (space)", [*IMB, "--dt", "0.4", "--v-ref", "16", "--window= 3",
                                     "--json"], expect="either")
case("impute --window=FULL", [*IMB, "--dt", "0.4", "--v-ref", "16", "--window=FULL", "--json"],
     expect="either")
case("impute missing --dt", [*IMB, "--v-ref", "16", "--json"])
case("impute missing csv", ["impute", "--dt", "0.4", "--v-ref", "16", "--json"])
case("impute nonexistent", ["impute", str(ROOT / "nope.csv"), *IM])
case("impute directory", ["impute", str(W), *IM])
case("impute name-too-long", ["impute", "q" * 300, *IM])
case("impute fifo", ["impute", str(fifo), *IM], timeout=20)
case("impute valid window 3", [*IMB, *IM], expect="ok")
case("impute valid full", [*IMB, "--dt", "0.4", "--v-ref", "16", "--window", "full", "--json"],
     expect="ok")
case("impute valid two rows r=1", ["impute", wfile("im_two.csv", csv_text(good[:2])), "--dt",
                                   "0.4", "--v-ref", "16", "--window", "1", "--json"],
     expect="ok")
case("impute valid text mode", [*IMB, "--dt", "0.4", "--v-ref", "16"], expect="ok")

# --------------------------------------------------------------------------- reproduce / bench
case("reproduce --backend bogus", ["reproduce", "--json", "--backend", "bogus"], timeout=300)
case("reproduce --backend drake-gurobi", ["reproduce", "--json", "--backend", "drake-gurobi"],
     timeout=300)
case("reproduce --time-limit -1", ["reproduce", "--json", "--backend", "bnb", "--time-limit",
                                   "-1"], timeout=300)
case("reproduce --time-limit nan", ["reproduce", "--json", "--backend", "bnb", "--time-limit",
                                    "nan"], timeout=300)
case("reproduce --time-limit 0", ["reproduce", "--json", "--backend", "bnb", "--time-limit",
                                  "0"], timeout=300)
case("reproduce --time-limit abc", ["reproduce", "--json", "--time-limit", "abc"])
case("reproduce --out is a file", ["reproduce", "--json", "--backend", "bnb", "--out", afile],
     timeout=300)
case("reproduce valid bnb json", ["reproduce", "--json", "--backend", "bnb"], expect="ok",
     timeout=300)
BQ = ["bench", "--json", "--scenarios", "A", "--steps", "1", "--horizons", "10",
      "--backends", "bnb"]


def bench(name, repl, expect="err", timeout=300):
    argv = list(BQ)
    for k, v in repl.items():
        if k in argv:
            i = argv.index(k)
            if v is None:
                del argv[i:i + 2]
            else:
                argv[i + 1] = v
        else:
            argv += [k, v]
    case(f"bench:{name}", argv, expect, timeout=timeout)


bench("horizons=1", {"--horizons": "1"})
bench("horizons=abc", {"--horizons": "abc"})
bench("horizons=empty", {"--horizons": ""})
bench("horizons=10,0", {"--horizons": "10,0"})
bench("horizons=100000", {"--horizons": "100000"}, timeout=60)
bench("backends=bogus", {"--backends": "bogus"})
bench("backends=empty", {"--backends": ","})
bench("backends=drake-gurobi", {"--backends": "drake-gurobi"})
bench("backends=drake-mosek", {"--backends": "drake-mosek"})
bench("steps=0", {"--steps": "0"})
bench("steps=-1", {"--steps": "-1"})
bench("steps=abc", {"--steps": "abc"})
bench("time-limit=-1", {"--time-limit": "-1"})
bench("time-limit=nan", {"--time-limit": "nan"})
bench("time-limit=0", {"--time-limit": "0"})
bench("time-limit=inf", {"--time-limit": "inf"})
bench("scenarios=Z", {"--scenarios": "Z"})
bench("scenarios=,", {"--scenarios": ","})
bench("scenarios=bad-yaml-file", {"--scenarios": str(W / "sc_nv-q-sum-1.5.yaml")})
bench("valid", {}, expect="ok")
bench("valid scip+gurobipy", {"--backends": "bnb,scip,gurobipy"}, expect="ok")


# stdout closed early (e.g. `| head`): a CLI should not print a traceback
CASES.append(dict(name="run --json | head -c 100 (broken pipe)", argv=[
    "bash", "-c", f"{AIMPC} run --json --backend bnb | head -c 100 >/dev/null; "
    "exit ${PIPESTATUS[0]}"], expect="any", json=False, timeout=120))
CASES.append(dict(name="impute --json | head -c 10 (broken pipe)", argv=[
    "bash", "-c", f"{AIMPC} impute {gf} --dt 0.4 --v-ref 16 --json | head -c 10 >/dev/null; "
    "exit ${PIPESTATUS[0]}"], expect="any", json=False, timeout=120))


# --------------------------------------------------------------------------- runner
def _limits():
    gb = 6 * 1024 ** 3
    resource.setrlimit(resource.RLIMIT_AS, (gb, gb))
    os.setsid()


def walk_numbers(obj, path=""):
    """Yield (path, value) for every number and every None in the JSON object."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from walk_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from walk_numbers(v, f"{path}[{i}]")
    elif obj is None or (isinstance(obj, (int, float)) and not isinstance(obj, bool)):
        yield path, obj


# nulls that are legitimate by the documented schema
LEGIT_NULL = (".merge_position", ".merge_time_s", ".min_gap_m", ".nv_hindrance_m",
              ".solve_time_ms.median", ".solve_time_ms.p95", ".solve_time_ms.max",
              ".merge_position", ".alpha_final", ".comparisons.A_hindrance_reduction_vs_cv_pct",
              ".comparisons.A_hindrance_reduction_vs_ca_pct")


def run_case(c):
    t0 = time.time()
    try:
        p = subprocess.run(c["argv"], capture_output=True, timeout=c["timeout"],
                           preexec_fn=_limits, cwd=W)
        rc, out, err, timed_out = p.returncode, p.stdout, p.stderr, False
    except subprocess.TimeoutExpired as e:
        rc, out, err, timed_out = None, e.stdout or b"", e.stderr or b"", True
    dt = time.time() - t0
    out_s = out.decode("utf-8", "replace")
    err_s = err.decode("utf-8", "replace")
    r = dict(name=c["name"], cmd=" ".join(shlex.quote(a) for a in c["argv"]), expect=c["expect"],
             rc=rc, timed_out=timed_out, secs=round(dt, 1), traceback="Traceback" in err_s,
             stderr_tail=err_s.strip().splitlines()[-3:] if err_s.strip() else [],
             stderr_lines=len([ln for ln in err_s.splitlines() if ln.strip()]),
             stderr_chars=len(err_s), stdout_head=out_s[:300])
    problems = []
    # JSON contract
    parsed = None
    if c["json"] and rc == 0:
        bad_const = []
        try:
            dec = json.JSONDecoder(parse_constant=lambda s: bad_const.append(s) or float(s))
            parsed, end = dec.raw_decode(out_s.strip())
            if end != len(out_s.strip()):
                problems.append("JSON: extra text after the object on stdout")
            if not isinstance(parsed, dict):
                problems.append("JSON: stdout is not an object")
            if bad_const:
                problems.append(f"JSON: non-standard constants {sorted(set(bad_const))}")
        except ValueError as e:
            problems.append(f"JSON: stdout not a single JSON object ({e}); head={out_s[:120]!r}")
    # exit status / traceback
    if timed_out:
        problems.append(f"TIMEOUT after {c['timeout']} s (no validation stopped it)")
    if r["traceback"]:
        problems.append("TRACEBACK on stderr")
    if rc is not None and rc < 0:
        problems.append(f"killed by signal {-rc}")
    if c["expect"] == "err" and rc not in (2, None):
        problems.append(f"WRONG EXIT: expected 2, got {rc}")
    if c["expect"] == "ok" and rc not in (0, None):
        problems.append(f"WRONG EXIT: expected 0, got {rc}")
    if c["expect"] == "any":
        pass
    elif c["expect"] == "either" and rc not in (0, 2, None):
        problems.append(f"WRONG EXIT: expected 0 or 2, got {rc}")
    if rc == 2 and not r["traceback"]:
        if r["stderr_lines"] != 1:
            problems.append(f"MESSAGE: {r['stderr_lines']} stderr lines, expected one")
        if r["stderr_chars"] > 600 and not any(len(a) > 250 for a in c["argv"]):
            problems.append(f"MESSAGE: {r['stderr_chars']} chars on stderr")
        if out_s.strip():
            problems.append("stdout not empty on error")
    # silent NaN / null / non-finite
    if rc == 0:
        if parsed is not None:
            legit = LEGIT_NULL + (() if any(a.startswith("--time-limit") for a in c["argv"])
                                  else (".settings.time_limit_s",))
            nulls = [pth for pth, v in walk_numbers(parsed)
                     if v is None and not pth.endswith(legit)]
            nonfinite = [pth for pth, v in walk_numbers(parsed)
                         if isinstance(v, float) and not math.isfinite(v)]
            if nulls:
                problems.append(f"SILENT NULL (NaN/inf masked) at {len(nulls)} places, e.g. "
                                f"{nulls[:4]}")
            if nonfinite:
                problems.append(f"NON-FINITE numbers at {nonfinite[:4]}")
            r["json_summary"] = {k: parsed.get(k) for k in
                                 ("steps", "merged", "merge_position", "collision",
                                  "solver_status_counts", "backend", "alpha_final",
                                  "ego_rms_jerk", "nv_travel_m")
                                 if isinstance(parsed, dict) and k in parsed}
        elif not c["json"]:
            import re
            if re.search(r"\b(nan|inf)\b", out_s, re.I):
                problems.append("NaN/inf in text output")
    r["problems"] = problems
    r["parsed"] = parsed
    return r


def main():
    import argparse

    ap = argparse.ArgumentParser(description="Adversarial audit of the aimpc CLI (about 390 "
                                 "invocations). Writes results.json to $CLI_AUDIT_DIR "
                                 f"(now {ROOT}).")
    ap.add_argument("only", nargs="*", metavar="NAME_PART",
                    help="run only the cases whose name contains one of these")
    ap.add_argument("--list", action="store_true", help="list the case names and exit")
    args = ap.parse_args()
    only = args.only
    cases = [c for c in CASES if not only or any(o in c["name"] for o in only)]
    if args.list:
        print("\n".join(c["name"] for c in cases))
        return
    if not cases:
        sys.exit(f"no case name contains any of {only}; nothing run, nothing written")
    names = [c["name"] for c in cases]
    assert len(set(names)) == len(names), [n for n in names if names.count(n) > 1]
    print(f"{len(cases)} cases", flush=True)
    t0 = time.time()
    results = []
    with cf.ThreadPoolExecutor(max_workers=3) as ex:
        for r in ex.map(run_case, cases):
            results.append(r)
            flag = "FAIL" if r["problems"] else "ok  "
            print(f"{flag} rc={r['rc']} {r['secs']:>6}s {r['name']}: "
                  f"{'; '.join(r['problems'])[:200]} | {(r['stderr_tail'] or [''])[-1][:160]}",
                  flush=True)
    for r in results:
        r.pop("parsed", None)
    out = ROOT / "results.json"
    out.write_text(json.dumps(results, indent=1))
    tally = dict(
        tried=len(results),
        clean_exit2=sum(r["rc"] == 2 and not r["problems"] for r in results),
        ok_success=sum(r["rc"] == 0 and not r["problems"] for r in results),
        tracebacks=sum(r["traceback"] for r in results),
        wrong_exit=sum(any(p.startswith("WRONG EXIT") for p in r["problems"]) for r in results),
        json_violations=sum(any(p.startswith("JSON") for p in r["problems"]) for r in results),
        silent_nan=sum(any(p.startswith(("SILENT", "NON-FINITE", "NaN")) for p in r["problems"])
                       for r in results),
        timeouts=sum(r["timed_out"] for r in results),
        message_issues=sum(any(p.startswith(("MESSAGE", "stdout not empty")) for p in r["problems"])
                           for r in results),
        failing_cases=sum(bool(r["problems"]) for r in results),
        wall_s=round(time.time() - t0, 1),
    )
    print(json.dumps(tally, indent=1))


if __name__ == "__main__":
    main()
