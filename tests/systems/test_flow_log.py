"""FlowLog: the dense samples computed after the run from an exact plant's step starts are the
samples a Drake VectorLogSink on the plant's state (and on its input) logs, to the last digit;
and a closed loop with exact plants takes no Simulator step at the dense log period."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from aimpc_drake.diagram import LOG_PERIOD_S, build_closed_loop
from aimpc_drake.params import VehicleParams, load_scenario
from aimpc_drake.systems.ego_plant import EgoPlant
from aimpc_drake.systems.flow_log import FlowLog
from aimpc_drake.systems.nv_plant import NvPlant


class _Steps(LeafSystem):
    """A command that jumps to a random value every ``period`` s (offset 0)."""

    def __init__(self, m, period, seed, lo, hi):
        super().__init__()
        self._rng, self._lo, self._hi = np.random.default_rng(seed), lo, hi
        idx = self.DeclareDiscreteState(BasicVector(np.zeros(m)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._step)
        self.DeclareStateOutputPort("y", idx)

    def _step(self, context, state):
        state.get_mutable_vector().SetFromVector(
            self._rng.uniform(self._lo, self._hi, len(self._lo)))


def _loop(plant, source_period, log_period, seed):
    b = DiagramBuilder()
    plant = b.AddSystem(plant)
    m = plant.get_input_port(0).size()
    lo, hi = (np.array([-4.0, 0.0]), np.array([2.0, 1.0])) if m == 2 else (
        np.array([-4.0]), np.array([2.0]))
    src = b.AddSystem(_Steps(m, source_period, seed, lo, hi))
    b.Connect(src.get_output_port(0), plant.get_input_port(0))
    flow = FlowLog(plant, b, log_period, "flow")
    sinks = (LogVectorOutput(plant.GetOutputPort("state"), b, log_period),
             LogVectorOutput(src.get_output_port(0), b, log_period))
    return b.Build(), flow, sinks


def _same(flow, sinks, ctx):
    for view, sink in zip((flow.state(), flow.input()), sinks):
        got, want = view.FindLog(ctx), sink.FindLog(ctx)
        assert np.array_equal(got.sample_times(), want.sample_times())
        assert np.array_equal(got.data(), want.data())   # to the last digit
    return len(sinks[0].FindLog(ctx).sample_times())


@pytest.mark.parametrize("lag", [0.0, 0.3])
@pytest.mark.parametrize("period,log_period,T", [(0.4, 0.05, 8.0), (0.4, 0.05, 3.33),
                                                  (0.1, 0.03, 2.0), (0.2, 0.05, 1.95)])
def test_ego_samples_equal_the_sinks(lag, period, log_period, T):
    x0 = np.array([-80.0, 24.0, 0.5, 0.2, 0.0])
    plant = EgoPlant(VehicleParams(), x0, exact=True, actuator_lag_s=lag, input_period_s=period)
    diagram, flow, sinks = _loop(plant, period, log_period, seed=3)
    sim = Simulator(diagram)
    sim.Initialize()
    sim.AdvanceTo(T / 2)      # read mid-run (a run ended between records) ...
    _same(flow, sinks, sim.get_context())
    sim.AdvanceTo(T)          # ... and at the end
    n = _same(flow, sinks, sim.get_context())
    # every j h up to T, as Drake's periodic publish: 1.95 s is past 39 * 0.05 s in floats
    assert n == sum(j * log_period <= T for j in range(int(T / log_period) + 3))


def test_nv_samples_equal_the_sinks_after_a_reset():
    plant = NvPlant(VehicleParams(), np.array([-30.0, 25.0, 0.0]), exact=True,
                    input_period_s=0.1)
    diagram, flow, sinks = _loop(plant, 0.1, 0.05, seed=5)
    sim = Simulator(diagram)
    sim.Initialize()
    sim.AdvanceTo(4.0)
    first = flow.state().FindLog(sim.get_context()).data().copy()
    # A re-run from another state on the same Simulator (what the sweep's runner does).
    ctx = sim.get_mutable_context()
    diagram.SetDefaultContext(ctx)
    ctx.SetTime(0.0)
    plant.set_state(ctx, [-10.0, 20.0, 0.0])
    for lg in (flow.state(), *sinks):
        lg.FindMutableLog(ctx).Clear()
    sim.Initialize()
    sim.AdvanceTo(4.0)
    _same(flow, sinks, sim.get_context())
    assert not np.array_equal(first, flow.state().FindLog(sim.get_context()).data())


def test_needs_an_exact_plant_with_an_input_period():
    for plant in (NvPlant(VehicleParams(), np.zeros(3), exact=False),
                  NvPlant(VehicleParams(), np.zeros(3), exact=True)):
        with pytest.raises(ValueError, match="needs an exact plant with an input period"):
            FlowLog(plant, DiagramBuilder(), 0.05, "flow")


def test_closed_loop_takes_no_step_at_the_log_period():
    sc = load_scenario("A").replace(sim={"duration_s": 4.0})
    loop = build_closed_loop(sc, "cv", backend="bnb")
    sim = Simulator(loop.diagram)
    sim.Initialize()
    sim.AdvanceTo(sc.sim.duration_s)
    periods = [sc.dt_s] + [d.period_s for d in loop.nv_controllers]
    # One step per distinct update time of the controllers and drivers (plus round-off twins),
    # not one per LOG_PERIOD_S.
    assert sim.get_num_steps_taken() <= 2 * sc.sim.duration_s / min(periods) + 2
    assert sim.get_num_steps_taken() < sc.sim.duration_s / LOG_PERIOD_S
    t = loop.loggers["ego"].FindLog(sim.get_context()).sample_times()
    assert len(t) == round(sc.sim.duration_s / LOG_PERIOD_S) + 1
