"""One worker's closed loops: Drake diagrams built once and re-run by resetting the Context.

A :class:`LoopRunner` lives in one worker process (or thread).  For each method and each
*structure* of a scenario (everything a system reads at construction: vehicle, road, both MPCs'
parameters, the estimator, the faults) it builds the closed-loop diagram and its ``Simulator``
once.  A run then resets that Simulator's Context to the diagram's defaults, writes the scenario's
initial states into the plants (``ClosedLoop.set_initial_states``) and the NVs' true weights
into their controllers' state (``ClosedLoop.set_nv_weights``), clears the loggers, and
simulates.  Initial speeds, the NV offset and the NVs' natures therefore never rebuild anything
(except for ``oracle``, whose MIQP is built with the true weights, and NVs with a switch); a new
ramp length builds one more diagram (kept in a bounded LRU cache).  Nothing Drake is ever pickled: workers
receive plain scenario dictionaries and return plain rows.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, fields

from pydrake.systems.analysis import Simulator

from ..diagram import (ClosedLoop, build_closed_loop, build_free_nvs, initial_ego_state,
                       initial_nv_states, reweighable, set_nv_weights)
from ..params import Scenario
from ..simulate import RunResult, collect_result, free_nv_values, make_simulator

MAX_CACHED_LOOPS = 32  # diagrams kept per worker (each ~1 MB); LRU beyond that


def structure_key(scenario: Scenario, method: str | None = None) -> str:
    """What the systems of a closed loop (of ``method``; None: the undisturbed-NV diagram) read
    at construction: the scenario without its initial state, duration and labels, and without
    the true weights of the NVs that take them per run (a QCQP driver without a switch,
    :func:`~aimpc_drake.diagram.reweighable`; the ``oracle`` method's MIQP is built with
    them, so its key keeps them).  NV 1's start goes with ``initial`` (its lane and resolved
    reference speed stay: ``v_ref_m_s: null`` means its initial speed); NVs 2..K stay in the
    key, so a reused diagram's default states for them are this scenario's."""
    keep_q = method == "oracle"

    def nv_key(i):
        n = scenario.nvs[i]
        q = n.q if keep_q or not reweighable(scenario, i) else None
        if i == 0:
            return (n.lane, q, n.v_ref_m_s, n.v_ref)
        return repr({f.name: (q if f.name == "q" else getattr(n, f.name)) for f in fields(n)})

    rest = {f.name: getattr(scenario, f.name) for f in fields(scenario)
            if f.name not in ("name", "description", "paper_result", "initial", "sim", "nvs")}
    return (f"{rest!r}|ego_s0={scenario.initial.ego_s0_m!r}"
            f"|nv1={nv_key(0)!r}|nvs={[nv_key(i) for i in range(1, scenario.n_nv)]!r}")


def nv_weights(scenario: Scenario) -> list:
    """Each NV's true weights (K, 3), NV 1 first: what a reused diagram is given per run."""
    return [n.q for n in scenario.nvs]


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
        key = (method, structure_key(scenario, method))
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
            diagram, plants, logs, _, drivers = build_free_nvs(scenario)
            cached = (diagram, plants, logs, drivers, make_simulator(diagram, scenario))
            self.free_builds += 1
            self._lru_put(self._free, skey, cached, self.max_cached)
        diagram, plants, logs, drivers, sim = cached
        sim.get_mutable_integrator().set_target_accuracy(scenario.sim.integrator_accuracy)
        x_nv0 = initial_nv_states(scenario)

        def set_states(ctx):
            for plant, x in zip(plants, x_nv0):
                plant.set_state(ctx, x)
            set_nv_weights(drivers, ctx, nv_weights(scenario))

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
        q = nv_weights(scenario)

        def set_states(ctx):
            loop.set_initial_states(ctx, x_ego0, x_nv0)
            loop.set_nv_weights(ctx, q)

        _reset(sim, loop.diagram, set_states, loop.loggers.values())
        T = scenario.sim.duration_s
        sim.AdvanceTo(T)
        free = self.free_nv(scenario) if hindrance else (None, None)
        return collect_result(loop, sim.get_context(), T, hindrance, free, scenario=scenario)
