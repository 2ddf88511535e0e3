"""Helpers shared by the tests (import as ``from tests.helpers import ...``)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

# The licence-free backend is what CI must prove; AIMPC_TEST_BACKEND overrides it.
TEST_BACKEND = os.environ.get("AIMPC_TEST_BACKEND", "bnb")
REPO_ROOT = Path(__file__).resolve().parents[1]


def analysis_module(name: str):
    """The script ``analysis/{name}.py`` loaded as a module (analysis/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "analysis" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def sample_indices(run) -> list[int]:
    """Index of the dense log instant nearest to each control step's time."""
    return [int(np.argmin(np.abs(run.t - s.t))) for s in run.steps]


def assert_ego_admissible(run, vehicle, tol_upper: float = 1e-3) -> None:
    """The ego's commands at the sampling instants are finite, integer in the lane and inside the
    admissible set u_min <= u_a <= min(m1 v + b1, m2 v + b2) (the command is held in between),
    and its speed never drops below 0 on the dense log."""
    idx = sample_indices(run)
    u = np.array([s.command[0] for s in run.steps])
    ul = np.array([s.command[1] for s in run.steps])
    v = run.ego[idx, 1]
    assert np.all(np.isfinite(u)) and set(ul) <= {0.0, 1.0}
    assert np.all(u >= vehicle.u_min_m_s2 - 1e-6)
    assert np.all(u <= np.minimum(vehicle.m1_1_s * v + vehicle.b1_m_s2,
                                  vehicle.m2_1_s * v + vehicle.b2_m_s2) + tol_upper)
    assert np.all(run.ego[:, 1] >= -1e-6)


def run_system(system, inputs: dict, t_end: float = 0.0):
    """One LeafSystem alone under a Simulator with its inputs fixed; returns its context.

    ``Simulator.Initialize()`` only dispatches the initialization events; the periodic update at
    t = 0 runs in the first ``AdvanceTo`` (here ``AdvanceTo(t_end)``, also for t_end = 0)."""
    sim = Simulator(system)
    ctx = system.GetMyContextFromRoot(sim.get_mutable_context())
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(ctx, np.asarray(value, float))
    sim.Initialize()
    sim.AdvanceTo(t_end)
    return ctx


def k1(kwargs: dict) -> dict:
    """``JointMiqp.update`` arguments of one NV in the per-NV shapes the program takes:
    ``x_nv`` and ``alpha`` (1, 3), ``nv_s_ref0`` (1,)."""
    out = dict(kwargs)
    for key in ("x_nv", "alpha"):
        if out.get(key) is not None:
            out[key] = np.asarray(out[key], float).reshape(-1, 3)
    if out.get("nv_s_ref0") is not None:
        out["nv_s_ref0"] = np.atleast_1d(np.asarray(out["nv_s_ref0"], float))
    return out


def update1(m, *args, **kwargs):
    """``m.update(*args, **kwargs)`` with one NV's arguments given in their own shapes
    (:func:`k1`)."""
    import inspect
    bound = inspect.signature(m.update).bind(*args, **kwargs)
    return m.update(**k1(dict(bound.arguments)))
