"""Discretisation against the matrix exponential, and the plants against the discrete model."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from aimpc_drake.models import (DiscreteModels, ego_continuous, ego_lagged_continuous,
                                nv_continuous, zoh)
from aimpc_drake.params import SimParams, VehicleParams
from aimpc_drake.systems.ego_plant import EgoPlant
from aimpc_drake.systems.nv_plant import NvPlant

VEH = VehicleParams()


@pytest.mark.parametrize("dt", [0.1, 0.4, 1.0])
@pytest.mark.parametrize("which", ["ego", "nv"])
def test_zoh_matches_expm_and_integration(which, dt):
    A, B = (ego_continuous if which == "ego" else nv_continuous)(VEH)
    Ad, Bd = zoh(A, B, dt)
    np.testing.assert_allclose(Ad, expm(A * dt), atol=1e-12)
    # Bd = int_0^dt expm(A s) ds B, checked by integrating xdot = A x + B u from 0.
    rng = np.random.default_rng(0)
    u = rng.normal(size=B.shape[1])
    sol = solve_ivp(lambda t, x: A @ x + B @ u, (0, dt), np.zeros(A.shape[0]),
                    rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Bd @ u, sol.y[:, -1], atol=1e-9)


def test_paper_parameters_and_structure():
    A, B = ego_continuous(VEH)
    assert VEH.tau_s == 0.275 and VEH.omega_n_rad_s == 1.091 and VEH.zeta == 1 and VEH.K == 1
    assert A[2, 2] == pytest.approx(-1 / 0.275)
    assert A[4, 3] == pytest.approx(-1.091**2) and A[4, 4] == pytest.approx(-2 * 1.091)
    # Lateral and longitudinal dynamics are decoupled.
    assert np.all(A[:3, 3:] == 0) and np.all(A[3:, :3] == 0)
    m = DiscreteModels.build(VEH, 0.4)
    # Steady state of the lateral model: l -> K * u_l.
    lat = np.linalg.solve(np.eye(2) - m.Ad[3:, 3:], m.Bd[3:, 1])
    assert lat[0] == pytest.approx(1.0)


def test_zoh_rejects_bad_dt():
    with pytest.raises(ValueError):
        zoh(*nv_continuous(VEH), 0.0)


PLANTS = [(EgoPlant, 5, 2), (NvPlant, 3, 1)]


def _discrete(n, dt):
    d = DiscreteModels.build(VEH, dt)
    return (d.Ad, d.Bd) if n == 5 else (d.Ad_nv, d.Bd_nv)


@pytest.mark.parametrize("plant_cls,n,m", PLANTS)
def test_exact_plant_follows_the_discrete_model_between_and_at_samples(plant_cls, n, m):
    """The exact plant (no integrator; what the closed loops use): one period is the ZOH model
    to round-off, at the end and at every instant in between (the state output between steps),
    also when the Simulator stops in the middle of the period; its output depends on u
    directly."""
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=n) + np.r_[0, 10, np.zeros(n - 2)]
    u = rng.normal(size=m)
    plant = plant_cls(VEH, x0, exact=True)
    assert plant.exact and plant.num_continuous_states() == 0
    assert plant.get_input_port(0).get_name() == "u" and plant.get_input_port(0).size() == m
    assert plant.get_output_port(0).get_name() == "state" and plant.get_output_port(0).size() == n
    assert plant.HasDirectFeedthrough(0, 0)
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    plant.get_input_port(0).FixValue(ctx, u)
    for t in (0.13, 0.3, 0.4):                      # steps of 0.13, 0.17 and 0.1 s
        sim.AdvanceTo(t)
        Ad, Bd = _discrete(n, t)
        np.testing.assert_allclose(plant.get_state(ctx), Ad @ x0 + Bd @ u, rtol=0, atol=1e-12)
        # Between steps the output is the flow from the last step start.
        ctx_mid = ctx.Clone()
        ctx_mid.SetTime(t + 0.05)
        Ad, Bd = _discrete(n, t + 0.05)
        np.testing.assert_allclose(plant.get_output_port(0).Eval(ctx_mid), Ad @ x0 + Bd @ u,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("plant_cls,n,m", PLANTS)
def test_integrated_plant_one_period_equals_discrete_model(plant_cls, n, m):
    """``exact=False`` (the constructor's default): continuous state integrated by the
    Simulator, no feedthrough."""
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=n) + np.r_[0, 10, np.zeros(n - 2)]
    u = rng.normal(size=m)
    plant = plant_cls(VEH, x0)
    assert not plant.exact and plant.num_continuous_states() == n
    # The state output does not depend on the input directly.
    assert not plant.HasDirectFeedthrough(0, 0)
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    plant.get_input_port(0).FixValue(plant.GetMyContextFromRoot(ctx), u)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(0.4)
    x1 = ctx.get_continuous_state_vector().CopyToVector()
    Ad, Bd = _discrete(n, 0.4)
    np.testing.assert_allclose(x1, Ad @ x0 + Bd @ u, atol=1e-6)
    np.testing.assert_array_equal(plant.get_state(ctx), x1)


@pytest.mark.parametrize("plant_cls,A_of", [(EgoPlant, ego_continuous), (NvPlant, nv_continuous)])
def test_plant_scalar_conversion_gives_the_model_jacobians(plant_cls, A_of):
    """ToAutoDiffXd works for both forms: d(xdot)/d(x, u) of the integrated plant is the model's
    (A, B) exactly; d(state(t))/d(x_k, u) of the exact plant a period after its last step start
    is the ZOH model's (Ad, Bd)."""
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

    A, B = A_of(VEH)
    n, m = B.shape
    x0 = np.r_[0.0, 10.0, np.zeros(n - 2)]
    xu = InitializeAutoDiff(np.arange(n + m, dtype=float) * 0.1)
    plant = plant_cls(VEH, x0, exact=False).ToAutoDiffXd()
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState(xu[:n, 0])
    plant.get_input_port(0).FixValue(ctx, xu[n:, 0])
    xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
    assert isinstance(xdot[0], AutoDiffXd)
    np.testing.assert_array_equal(ExtractGradient(xdot), np.hstack([A, B]))

    plant = plant_cls(VEH, x0, exact=True).ToAutoDiffXd()
    assert plant.exact
    ctx = plant.CreateDefaultContext()
    ctx.SetDiscreteState(np.r_[xu[:n, 0], AutoDiffXd(0.0)])
    plant.get_input_port(0).FixValue(ctx, xu[n:, 0])
    ctx.SetTime(0.4)
    x1 = plant.get_output_port(0).Eval(ctx)
    assert isinstance(x1[0], AutoDiffXd)
    Ad, Bd = _discrete(n, 0.4)
    np.testing.assert_allclose(ExtractGradient(x1), np.hstack([Ad, Bd]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("exact", [True, False])
def test_plant_state_is_set_in_the_context_not_the_constructor(exact):
    plant = NvPlant(VEH, [0.0, 10.0, 0.0], exact=exact)
    ctx = plant.CreateDefaultContext()
    np.testing.assert_array_equal(plant.get_state(ctx), [0, 10, 0])
    plant.set_state(ctx, [5.0, 12.0, -1.0])
    np.testing.assert_array_equal(plant.get_state(ctx), [5, 12, -1])
    with pytest.raises(ValueError, match="3 entries"):
        plant.set_state(ctx, [1.0, 2.0])
    if exact:
        # The state is set at the context's time; the flow runs from there, never backwards.
        ctx.SetTime(2.0)
        plant.get_input_port(0).FixValue(ctx, [0.0])
        plant.set_state(ctx, [5.0, 12.0, 0.0])
        ctx.SetTime(3.0)
        np.testing.assert_allclose(plant.get_state(ctx), [17.0, 12.0, 0.0], atol=1e-12)
        ctx.SetTime(1.0)
        with pytest.raises(ValueError, match="before"):
            plant.get_state(ctx)


def test_exact_plant_with_a_feedthrough_controller_is_refused_at_build():
    """A static feedback (direct feedthrough state -> u) closes an algebraic loop with the exact
    plant; Drake refuses it at Build(), the integrated plant takes it."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain

    for exact in (True, False):
        b = DiagramBuilder()
        plant = b.AddSystem(NvPlant(VEH, [0.0, 10.0, 0.0], exact=exact))
        gain = b.AddSystem(MatrixGain(np.array([[0.0, -0.5, 0.0]])))
        b.Connect(plant.get_output_port(0), gain.get_input_port(0))
        b.Connect(gain.get_output_port(0), plant.get_input_port(0))
        if exact:
            with pytest.raises(RuntimeError, match="lgebraic loop"):
                b.Build()
        else:
            b.Build()


def test_plant_rejects_bad_initial_state():
    with pytest.raises(ValueError, match="5 entries"):
        EgoPlant(VEH, [0, 1, 2])
    with pytest.raises(ValueError, match="finite"):
        NvPlant(VEH, [0, np.nan, 0])


def test_parameter_docs_are_current():
    """docs/parameters.md is generated from params.py; regenerate it when a value changes:
    python -m aimpc_drake.paramdoc > docs/parameters.md"""
    from pathlib import Path

    from aimpc_drake.paramdoc import document

    root = Path(__file__).resolve().parents[1]
    assert (root / "docs" / "parameters.md").read_text() == document()
    # Every open value carries a reason on its line.
    for line in document().splitlines():
        if line.startswith("| `"):
            assert line.rstrip(" |").split("|")[-1].strip(), f"no reason given: {line}"


def test_exact_plant_beside_an_integrated_one():
    """An exact plant in a diagram that has continuous state (an integrated plant beside it):
    the Simulator asks both for derivatives; both follow their models."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    b = DiagramBuilder()
    ego = b.AddSystem(EgoPlant(VEH, exact=True))
    nv = b.AddSystem(NvPlant(VEH))
    b.Connect(b.AddSystem(ConstantVectorSource([0.5, 0.0])).get_output_port(0),
              ego.GetInputPort("u"))
    b.Connect(b.AddSystem(ConstantVectorSource([0.2])).get_output_port(0), nv.GetInputPort("u"))
    sim = Simulator(b.Build())
    sim.get_mutable_integrator().set_target_accuracy(1e-9)
    sim.AdvanceTo(0.4)
    ctx = sim.get_context()
    m = DiscreteModels.build(VEH, 0.4)
    np.testing.assert_allclose(ego.get_state(ctx), m.Bd @ [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(nv.get_state(ctx), m.Bd_nv[:, 0] * 0.2, atol=1e-7)


@pytest.mark.parametrize("exact", [True, False])
def test_ego_actuator_lag_is_a_hidden_first_order_state(exact):
    """``actuator_lag_s``: the same ports and 5-entry state; u_a reaches the plant through
    w' = (u_a - w) / lag (w starts at the state's a), u_l untouched; lag 0 is the model."""
    veh, lag, x0, u = VehicleParams(), 0.4, [0.0, 10.0, 1.0, 0.0, 0.0], [3.0, 1.0]
    out = {}
    for lag_s in (0.0, lag):
        p = EgoPlant(veh, x0, exact=exact, actuator_lag_s=lag_s)
        sim = Simulator(p)
        sim.get_mutable_integrator().set_target_accuracy(1e-10)
        ctx = p.GetMyContextFromRoot(sim.get_mutable_context())
        p.GetInputPort("u").FixValue(ctx, u)
        sim.AdvanceTo(1.2)
        assert p.GetOutputPort("state").size() == 5
        out[lag_s] = p.get_state(ctx)
    A, B = ego_lagged_continuous(veh, lag)
    Phi, Gam = zoh(A, B, 1.2)
    want = Phi @ np.r_[x0, x0[2]] + Gam @ np.asarray(u)
    np.testing.assert_allclose(out[lag], want[:5], atol=1e-7)
    np.testing.assert_allclose(out[lag][3:], out[0.0][3:], atol=1e-9)  # lateral: no lag
    assert out[lag][2] < out[0.0][2] - 0.2                              # a lags behind
    with pytest.raises(ValueError, match="sim.ego_actuator_lag_s"):
        SimParams(ego_actuator_lag_s=0.001)


class _PeriodicCommand:
    """A discrete source whose output (a state) changes every ``period`` s, as the package's
    controllers and drivers do."""

    @staticmethod
    def make(period: float, values):
        from pydrake.systems.framework import BasicVector, LeafSystem

        class Src(LeafSystem):
            def __init__(self):
                super().__init__()
                self._i = self.DeclareDiscreteState(1)
                self.DeclareStateOutputPort("u", self._i)
                self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._upd)

            def _upd(self, context, state):
                k = int(round(context.get_time() / period))
                state.get_mutable_discrete_state(0).SetAtIndex(0, values[k % len(values)])

        return Src()


@pytest.mark.parametrize("input_period_s", [None, 0.4])
def test_exact_plant_updated_at_its_inputs_period_equals_the_per_step_plant(input_period_s):
    """``input_period_s``: the plant moves its state only at the period of its input, while a
    logger samples it 8 times per period; every sample is the same flow as the per-step
    plant's (round-off), and the updates are fewer."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    values = [1.0, -2.0, 0.5, -0.3, 1.2]
    logs = {}
    for period in (None, input_period_s):
        b = DiagramBuilder()
        src = b.AddSystem(_PeriodicCommand.make(0.4, values))
        plant = b.AddSystem(NvPlant(VEH, [0.0, 10.0, 0.0], exact=True, input_period_s=period))
        b.Connect(src.get_output_port(0), plant.get_input_port(0))
        log = LogVectorOutput(plant.get_output_port(0), b, 0.05)
        sim = Simulator(b.Build())
        sim.AdvanceTo(2.0)
        logs[period] = log.FindLog(sim.get_context()).data()
    assert logs[None].shape[1] == 41
    np.testing.assert_allclose(logs[input_period_s], logs[None], rtol=0, atol=1e-11)
    # The exact answer, period by period.
    m = DiscreteModels.build(VEH, 0.4)
    x = np.array([0.0, 10.0, 0.0])
    for k in range(5):
        np.testing.assert_allclose(logs[input_period_s][:, 8 * k], x, rtol=0, atol=1e-11)
        x = m.Ad_nv @ x + m.Bd_nv[:, 0] * values[k]


def test_input_period_is_checked_and_kept_by_scalar_conversion():
    with pytest.raises(ValueError, match="input_period_s"):
        NvPlant(VEH, [0.0, 10.0, 0.0], exact=True, input_period_s=0.0)
    p = EgoPlant(VEH, exact=True, input_period_s=0.4)
    assert p.input_period_s == 0.4 and p.ToAutoDiffXd().input_period_s == 0.4
    assert EgoPlant(VEH, exact=True).input_period_s is None
