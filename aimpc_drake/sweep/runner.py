"""One worker's closed loops: Drake diagrams built once and re-run by resetting the Context.

A :class:`LoopRunner` lives in one worker process (or thread).  For each method and each
*structure* of a scenario (everything a system reads at construction: vehicle, road, both MPCs'
parameters, the estimator, the faults) it builds the closed-loop diagram and its ``Simulator``
once.  A run then resets that Simulator's Context to the diagram's defaults, writes the scenario's
initial states into the two plants (``ClosedLoop.set_initial_states``), clears the loggers, and simulates.  Initial
speeds and the NV offset therefore never rebuild anything; a new NV weight vector or ramp length
builds one more diagram (kept in a bounded LRU cache).  Nothing Drake is ever pickled: workers
receive plain scenario dictionaries and return plain rows.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, fields

from pydrake.systems.analysis import Simulator

from ..diagram import (ClosedLoop, build_closed_loop, build_free_nvs, initial_ego_state,
                       initial_nv_states)
from ..params import Scenario
from ..simulate import RunResult, collect_result, free_nv_values, make_simulator

MAX_CACHED_LOOPS = 32  # diagrams kept per worker (each ~1 MB); LRU beyond that


def structure_key(scenario: Scenario) -> str:
    """What the systems of a closed loop read at construction: the scenario without its initial
    state, duration and labels.  NV 1's start goes with ``initial`` (its lane, weights and
    resolved reference speed stay: ``v_ref_m_s: null`` means its initial speed); NVs 2..K
    stay in the key, so a reused diagram's default states for them are this scenario's."""
    nv1 = scenario.nvs[0]
    rest = {f.name: getattr(scenario, f.name) for f in fields(scenario)
            if f.name not in ("name", "description", "paper_result", "initial", "sim", "nvs")}
    return (f"{rest!r}|ego_s0={scenario.initial.ego_s0_m!r}"
            f"|nv1={(nv1.lane, nv1.q, nv1.v_ref_m_s, nv1.v_ref)!r}|nvs={scenario.nvs[1:]!r}")


@dataclass
class _Entry:
    loop: ClosedLoop
    sim: Simulator


def _reset(sim: Simulator, diagram, set_states, loggers) -> None:
    """Context back to the diagram's defaults at t = 0, ``set_states(context)`` writes the
    initial states, the loggers emptied, the integrator reset."""
    ctx = sim.get_mutable_context()
    diagram.SetDefaultContext(ctx)
    ctx.SetTime(0.0)
    set_states(ctx)
    for lg in loggers:
        lg.FindMutableLog(ctx).Clear()
    # The error-controlled integrator carries its step-size history from the last run; reset
    # it so that a re-run is the same computation as a fresh Simulator's.
    sim.get_mutable_integrator().Reset()
    sim.Initialize()


class LoopRunner:
    """Runs closed loops on cached diagrams (see the module docstring)."""

    def __init__(self, backend: str = "auto", time_limit_s: float | None = None,
                 max_cached: int = MAX_CACHED_LOOPS) -> None:
        self.backend = backend
        self.time_limit_s = time_limit_s
        self.max_cached = int(max_cached)
        self._loops: OrderedDict[tuple[str, str], _Entry] = OrderedDict()
        self._free: OrderedDict[str, tuple] = OrderedDict()
        self._free_values: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self.builds = 0        # closed-loop diagrams built by this runner
        self.free_builds = 0   # undisturbed-NV diagrams built

    @staticmethod
    def _lru_put(cache: OrderedDict, key, value, limit: int) -> None:
        cache[key] = value
        cache.move_to_end(key)
        while len(cache) > limit:
            cache.popitem(last=False)

    def _entry(self, scenario: Scenario, method: str) -> _Entry:
        key = (method, structure_key(scenario))
        entry = self._loops.get(key)
        if entry is None:
            loop = build_closed_loop(scenario, method, self.backend, self.time_limit_s)
            entry = _Entry(loop, make_simulator(loop.diagram, scenario))
            self.builds += 1
            self._lru_put(self._loops, key, entry, self.max_cached)
        else:
            self._loops.move_to_end(key)
            entry.sim.get_mutable_integrator().set_target_accuracy(
                scenario.sim.integrator_accuracy)
        return entry

    def free_nv(self, scenario: Scenario) -> tuple[tuple, tuple]:
        """((travel,), (own cost,)) of the scenario's NVs undisturbed, on a cached diagram
        (:func:`aimpc_drake.simulate.free_nvs`)."""
        vkey = repr(scenario)
        if vkey in self._free_values:
            return self._free_values[vkey]
        skey = structure_key(scenario)
        cached = self._free.get(skey)
        if cached is None:
            diagram, plants, logs, _ = build_free_nvs(scenario)
            cached = (diagram, plants, logs, make_simulator(diagram, scenario))
            self.free_builds += 1
            self._lru_put(self._free, skey, cached, self.max_cached)
        diagram, plants, logs, sim = cached
        sim.get_mutable_integrator().set_target_accuracy(scenario.sim.integrator_accuracy)
        x_nv0 = initial_nv_states(scenario)

        def set_states(ctx):
            for plant, x in zip(plants, x_nv0):
                plant.set_state(ctx, x)

        _reset(sim, diagram, set_states, logs)
        sim.AdvanceTo(scenario.sim.duration_s)
        value = free_nv_values(scenario, logs, sim.get_context())
        self._lru_put(self._free_values, vkey, value, 4 * self.max_cached)
        return value

    def run(self, scenario: Scenario, method: str, hindrance: bool = True) -> RunResult:
        """The same closed loop as :func:`aimpc_drake.simulate.run_closed_loop`."""
        entry = self._entry(scenario, method)
        loop, sim = entry.loop, entry.sim
        x_ego0, x_nv0 = initial_ego_state(scenario), initial_nv_states(scenario)
        _reset(sim, loop.diagram, lambda ctx: loop.set_initial_states(ctx, x_ego0, x_nv0),
               loop.loggers.values())
        T = scenario.sim.duration_s
        sim.AdvanceTo(T)
        free = self.free_nv(scenario) if hindrance else (None, None)
        return collect_result(loop, sim.get_context(), T, hindrance, free, scenario=scenario)
