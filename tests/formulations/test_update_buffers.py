"""JointMiqp.update reuses buffers and keeps results per lateral state across updates: after
any sequence of updates, the program and the record must be bitwise those of a fresh program
given only the last update, and no record may share memory with anything a later update
writes."""

import dataclasses

import numpy as np
import pytest

from aimpc_drake.formulations.joint_miqp import JointMiqp
from aimpc_drake.params import load_scenario


def program_state(prog) -> list[bytes]:
    """Every binding's coefficients and bounds, as bytes (the sign of a zero included)."""
    out = []
    for b in prog.GetAllConstraints():
        e = b.evaluator()
        parts = [e.lower_bound(), e.upper_bound()]
        if hasattr(e, "GetDenseA"):
            parts.append(e.GetDenseA())
        out.append(b"|".join(np.ascontiguousarray(p).tobytes() for p in parts))
    for b in prog.GetAllCosts():
        e = b.evaluator()
        if hasattr(e, "Q"):
            parts = [e.Q(), e.b(), np.array([e.c(), float(e.is_convex())])]
        else:
            parts = [e.a(), np.array([e.b()])]
        out.append(b"|".join(np.ascontiguousarray(p).tobytes() for p in parts))
    return out


def record_arrays(upd) -> dict[str, bytes | object]:
    out = {}
    for f in dataclasses.fields(upd):
        v = getattr(upd, f.name)
        vs = v if isinstance(v, tuple) else (v,)
        out[f.name] = tuple((a.dtype.str, a.shape, a.tobytes()) if isinstance(a, np.ndarray)
                            else a for a in vs)
    return out


def inputs(sc, n: int = 12):
    """A lane change (l from 0 to the NV lane, the lane command switching at step 3) with the
    waiting and one lateral state repeated (kept results reused), then the start of the next
    run on the same program (back at l = 0); NVs drifting, weights and a softened spacing
    changing."""
    rng = np.random.default_rng(7)
    K, N = len(sc.nvs), sc.ego_mpc.N
    L = sc.vehicle.length_m
    lat = [(0.0, 0.0)] * 4 + [(0.07, 0.31), (0.22, 0.40), (0.38, 0.39), (0.07, 0.31),
                              (0.52, 0.33), (0.81, 0.12), (1.0, 0.0), (0.0, 0.0)]
    for k in range(n):
        l, r = lat[k]
        x_ego = np.array([5.0 * k, 14.0 + 0.3 * k, rng.uniform(-2, 1.5), l, r])
        x_nv = np.column_stack([np.arange(K) * -12.0 + 3.0 * k + rng.uniform(-3, 3, K),
                                rng.uniform(9, 16, K), rng.uniform(-1.5, 1.0, K)])
        alpha = rng.uniform(0, 1, (K, 3))
        if k % 2:
            alpha[0, 1] = 1e-14   # snapped to 0
        yield dict(t0=0.4 * k, x_ego=x_ego, x_nv=x_nv, ul_applied=int(3 <= k < n - 1),
                   alpha=alpha, ego_s_ref0=1.0 * k, nv_s_ref0=rng.uniform(-5, 5, K),
                   spacing_m=None if k % 3 else np.linspace(L, L + sc.ego_mpc.gap_m, N),
                   w_act=x_ego[2] + 0.5)


def cases():
    pl = load_scenario("platoon")
    ego = dataclasses.replace(pl.ego_mpc, entry_periods=pl.ego_mpc.N, time_gap_s=0.3,
                              actuator_lag_s=0.2)
    return [("A", load_scenario("A"), "joint", {}), ("A-cv", load_scenario("A"), "cv", {}),
            ("platoon", pl, "joint", {"ego_mpc": ego}),
            ("two_lanes", load_scenario("two_lanes"), "ca", {})]


def arrays_in(obj, depth=2):
    """The arrays an object holds (in its attributes, lists, tuples and dicts)."""
    if isinstance(obj, np.ndarray):
        return [obj]
    if depth == 0:
        return []
    if isinstance(obj, dict):
        vals = obj.values()
    elif isinstance(obj, (list, tuple)):
        vals = obj
    else:
        return []
    return [a for v in vals for a in arrays_in(v, depth - 1)]


@pytest.mark.parametrize("name,sc,mode,kw", cases(), ids=[c[0] for c in cases()])
def test_updates_equal_a_fresh_program(name, sc, mode, kw):
    m = JointMiqp.from_scenario(sc, mode, **kw)
    kept = []
    for args in inputs(sc):
        upd = m.update(**args)
        kept.append((upd, record_arrays(upd)))
        fresh = JointMiqp.from_scenario(sc, mode, **kw)   # has seen no earlier update
        assert record_arrays(upd) == record_arrays(fresh.update(**args))
        assert program_state(m.prog) == program_state(fresh.prog)
    # No record changed afterwards; all are read-only and none shares memory with another or
    # with what the program keeps (buffers, kept lateral results).
    arrays = []
    for upd, rec in kept:
        assert record_arrays(upd) == rec
        for f in dataclasses.fields(upd):
            for a in arrays_in((getattr(upd, f.name),)):
                assert not a.flags.writeable
                arrays.append(a)
    held = arrays_in(vars(m), depth=4)
    assert len(held) > 20
    for i, a in enumerate(arrays):
        assert not any(np.shares_memory(a, b) for b in arrays[i + 1:] + held)
