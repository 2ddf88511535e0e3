"""Summarise results.pkl (+ stress results if present) -> summary.json and a text report."""
import os
import pickle, json, sys, numpy as np
from collections import defaultdict
files = sys.argv[1:] or [os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "results.pkl")]
R = []
for f in files:
    R += pickle.load(open(f, "rb"))
def rel(a, b): return abs(a - b) / max(1.0, abs(b))
def sgn(a, b): return (a - b) / max(1.0, abs(b))
groups = defaultdict(list)
for r in R:
    groups[(r["N"], r["mode"], r["tag"])].append(r)
out = {"n_instances": len(R), "groups": [], "mismatches": [], "worst": {}}
print(f"{'N':>3} {'mode':<6} {'tag':<22} {'n':>5} {'bnb opt':>7} {'bnb inf':>7} "
      f"{'st!=own':>7} {'st!=grb':>7} {'max|d| own':>10} {'max|d| grb':>10} {'n grb':>5} {'n scip':>6} {'max|d| scip':>11} {'chk fail':>8}")
for key in sorted(groups):
    G = groups[key]
    def stat(r, s): return r.get(s + "_status")
    n_opt = sum(stat(r, "bnb") == "optimal" for r in G)
    n_inf = sum(stat(r, "bnb") == "infeasible" for r in G)
    st_own = sum((stat(r, "bnb") == "optimal") != (stat(r, "own") == "optimal")
                 or (stat(r, "bnb") == "infeasible") != (stat(r, "own") == "infeasible") for r in G)
    Gg = [r for r in G if stat(r, "grb") != "not_run"]
    st_grb = sum((stat(r, "bnb") == "optimal") != (stat(r, "grb") == "optimal")
                 or (stat(r, "bnb") == "infeasible") != (stat(r, "grb") == "infeasible") for r in Gg)
    d_own = [rel(r["bnb_cost"], r["own_cost"]) for r in G if "bnb_cost" in r and "own_cost" in r]
    d_grb = [rel(r["bnb_cost"], r["grb_cost"]) for r in Gg if "bnb_cost" in r and "grb_cost" in r]
    Gs = [r for r in G if "scip_status" in r]
    d_scip = [rel(r["bnb_cost"], r["scip_cost"]) for r in Gs if "bnb_cost" in r and "scip_cost" in r]
    chk = sum(("bnb_check" in r) and not (r["bnb_check"] and r["bnb_viol"] <= 1e-6 and r["bnb_intviol"] <= 1e-9) for r in G)
    row = dict(N=key[0], mode=key[1], tag=key[2], n=len(G), bnb_optimal=n_opt, bnb_infeasible=n_inf,
               status_mismatch_own=st_own, status_mismatch_grb=st_grb, n_grb=len(Gg), n_scip=len(Gs),
               max_rel_own=max(d_own, default=0), max_rel_grb=max(d_grb, default=0),
               max_rel_scip=max(d_scip, default=0), bnb_check_fail=chk)
    out["groups"].append(row)
    print(f"{key[0]:>3} {key[1]:<6} {key[2]:<22} {len(G):>5} {n_opt:>7} {n_inf:>7} {st_own:>7} {st_grb:>7} "
          f"{row['max_rel_own']:>10.2e} {row['max_rel_grb']:>10.2e} {len(Gg):>5} {len(Gs):>6} {row['max_rel_scip']:>11.2e} {chk:>8}")
# totals per (mode, N)
print("\nper (N, mode):")
tot = defaultdict(lambda: defaultdict(int))
for r in R:
    t = tot[(r["N"], r["mode"])]; t["n"] += 1; t["grb"] += r.get("grb_status") not in (None, "not_run"); t["scip"] += "scip_status" in r
for k in sorted(tot): print(" ", k, dict(tot[k]))
# mismatch list
for r in R:
    reasons = []
    for ref in ("own", "grb", "scip"):
        s = r.get(ref + "_status")
        if s in (None, "not_run"): continue
        if (r["bnb_status"] == "optimal") != (s == "optimal") or (r["bnb_status"] == "infeasible") != (s == "infeasible"):
            reasons.append(f"status bnb={r['bnb_status']} {ref}={s}")
        elif "bnb_cost" in r and ref + "_cost" in r and rel(r["bnb_cost"], r[ref + "_cost"]) > 1e-6:
            reasons.append(f"cost {ref}: bnb={r['bnb_cost']:.9g} {ref}={r[ref + '_cost']:.9g} rel={sgn(r['bnb_cost'], r[ref + '_cost']):+.2e}")
    if "bnb_check" in r and not (r["bnb_check"] and r["bnb_viol"] <= 1e-6 and r["bnb_intviol"] <= 1e-9):
        reasons.append(f"bnb point infeasible viol={r['bnb_viol']:.2e}")
    if r["bnb_status"] == "optimal" and r.get("bnb_gap", 0) > 1e-6:
        reasons.append(f"bnb optimal with gap {r['bnb_gap']:.2e}")
    if reasons:
        out["mismatches"].append(dict(k=r["k"], N=r["N"], tag=r["tag"], scenario=r["scenario"], method=r["method"],
            mode=r["mode"], initial=r["initial"], step=r["step"], t0=r["t0"], x_ego=r["x_ego"], x_nv=r["x_nv"],
            ul_applied=r["ul_applied"], alpha=r["alpha"], ego_s_ref0=r["ego_s_ref0"], nv_s_ref0=r["nv_s_ref0"],
            reasons=reasons, bnb_detail=r.get("bnb_detail")))
print(f"\nmismatches: {len(out['mismatches'])}")
for mm in out["mismatches"][:30]:
    print(" ", mm["k"], mm["N"], mm["tag"], mm["scenario"], mm["method"], mm["initial"], "step", mm["step"], mm["reasons"])
# worst signed cost differences (bnb - ref)
for ref in ("own", "grb", "scip"):
    c = [(sgn(r["bnb_cost"], r[ref + "_cost"]), r) for r in R if "bnb_cost" in r and ref + "_cost" in r]
    if not c: continue
    c.sort(key=lambda z: -abs(z[0]))
    w = c[0][1]
    out["worst"][ref] = dict(rel_signed=c[0][0], n=len(c), n_bnb_higher_1e7=sum(z[0] > 1e-7 for z in c),
                             n_bnb_lower_1e7=sum(z[0] < -1e-7 for z in c),
                             k=w["k"], N=w["N"], tag=w["tag"], scenario=w["scenario"], method=w["method"], initial=w["initial"],
                             step=w["step"], t0=w["t0"], x_ego=w["x_ego"], x_nv=w["x_nv"], ul_applied=w["ul_applied"],
                             alpha=w["alpha"], ego_s_ref0=w["ego_s_ref0"], nv_s_ref0=w["nv_s_ref0"],
                             bnb_cost=w["bnb_cost"], ref_cost=w[ref + "_cost"])
    print(f"worst bnb-vs-{ref}: {c[0][0]:+.3e} (n={len(c)}; bnb higher by >1e-7: {out['worst'][ref]['n_bnb_higher_1e7']}, lower: {out['worst'][ref]['n_bnb_lower_1e7']})  k={w['k']} N={w['N']} {w['scenario']} {w['method']} {w['initial']} step {w['step']}")
# feasibility of bnb points
v = [r["bnb_viol"] for r in R if "bnb_viol" in r]
out["bnb_max_violation"] = max(v, default=0); out["bnb_check_all_ok"] = all(r.get("bnb_check", True) for r in R)
print(f"bnb max violation {out['bnb_max_violation']:.2e}; CheckSatisfied(1e-6) all ok: {out['bnb_check_all_ok']}; max int viol {max((r['bnb_intviol'] for r in R if 'bnb_intviol' in r), default=0):.1e}")
for ref in ("own", "grb"):
    vv = [r[ref + "_viol"] for r in R if ref + "_viol" in r]
    print(f"{ref} max violation {max(vv, default=0):.2e}")
# timings
print("\ntimes [ms] median / p95 / max:")
tim = {}
for N in (15, 10):
    for mode in ("joint", "cv", "ca", "all"):
        S = [r for r in R if r["N"] == N and (mode == "all" or r["mode"] == mode)]
        Sg = [r for r in S if "grb_time" in r]
        def st(vals):
            vals = np.array(vals) * 1e3
            return [float(np.median(vals)), float(np.percentile(vals, 95)), float(vals.max())] if vals.size else None
        row = dict(n=len(S), bnb=st([r["bnb_solve_time"] for r in S]),
                   bnb_on_grb_subset=st([r["bnb_solve_time"] for r in Sg]),
                   n_grb=len(Sg), grb_seam=st([r["grb_solve_time"] for r in Sg]),
                   own_grb_optimize=st([r["own_time"] for r in S]),
                   scip=st([r["scip_time"] for r in S if "scip_time" in r]))
        tim[f"N{N}_{mode}"] = row
        f = lambda x: "-" if x is None else "/".join(f"{v:.1f}" for v in x)
        print(f"  N={N} {mode:<5} n={len(S):>5} bnb {f(row['bnb'])} | same {len(Sg)} inst: bnb {f(row['bnb_on_grb_subset'])}  gurobipy(seam) {f(row['grb_seam'])} | own grb optimize() {f(row['own_grb_optimize'])} | scip {f(row['scip'])}")
out["times_ms"] = tim
import os
json.dump(out, open(os.environ.get("SUMMARY", os.path.join(os.environ.get("BNB_AUDIT_DIR", "results/bnb_audit"), "summary.json")), "w"), indent=1, default=float)
