"""Discretisation against the matrix exponential, and the plants against the discrete model."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from aimpc_drake.models import DiscreteModels, ego_continuous, nv_continuous, zoh
from aimpc_drake.params import VehicleParams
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


@pytest.mark.parametrize("plant_cls,n,m", [(EgoPlant, 5, 2), (NvPlant, 3, 1)])
def test_plant_one_period_equals_discrete_model(plant_cls, n, m):
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=n) + np.r_[0, 10, np.zeros(n - 2)]
    u = rng.normal(size=m)
    plant = plant_cls(VEH, x0)
    assert plant.get_input_port(0).get_name() == "u" and plant.get_input_port(0).size() == m
    assert plant.get_output_port(0).get_name() == "state" and plant.get_output_port(0).size() == n
    assert plant.num_continuous_states() == n
    # The state output does not depend on the input directly.
    assert not plant.HasDirectFeedthrough(0, 0)
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    plant.get_input_port(0).FixValue(plant.GetMyContextFromRoot(ctx), u)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(0.4)
    x1 = ctx.get_continuous_state_vector().CopyToVector()
    d = DiscreteModels.build(VEH, 0.4)
    Ad, Bd = (d.Ad, d.Bd) if n == 5 else (d.Ad_nv, d.Bd_nv)
    np.testing.assert_allclose(x1, Ad @ x0 + Bd @ u, atol=1e-6)


@pytest.mark.parametrize("plant_cls,A_of", [(EgoPlant, ego_continuous), (NvPlant, nv_continuous)])
def test_plant_scalar_conversion_gives_the_model_jacobians(plant_cls, A_of):
    """ToAutoDiffXd works and d(xdot)/d(x, u) is the model's (A, B) exactly."""
    from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff, ExtractGradient

    A, B = A_of(VEH)
    n, m = B.shape
    plant = plant_cls(VEH, np.r_[0.0, 10.0, np.zeros(n - 2)]).ToAutoDiffXd()
    ctx = plant.CreateDefaultContext()
    xu = InitializeAutoDiff(np.arange(n + m, dtype=float) * 0.1)
    ctx.SetContinuousState(xu[:n, 0])
    plant.get_input_port(0).FixValue(ctx, xu[n:, 0])
    xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
    assert isinstance(xdot[0], AutoDiffXd)
    np.testing.assert_array_equal(ExtractGradient(xdot), np.hstack([A, B]))


def test_plant_state_is_set_in_the_context_not_the_constructor():
    plant = NvPlant(VEH, [0.0, 10.0, 0.0])
    ctx = plant.CreateDefaultContext()
    np.testing.assert_array_equal(ctx.get_continuous_state_vector().CopyToVector(), [0, 10, 0])
    plant.set_state(ctx, [5.0, 12.0, -1.0])
    np.testing.assert_array_equal(ctx.get_continuous_state_vector().CopyToVector(), [5, 12, -1])
    with pytest.raises(ValueError, match="3 entries"):
        plant.set_state(ctx, [1.0, 2.0])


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
    from aimpc_drake.paramdoc import parameter_table

    readme = (root / "README.md").read_text()
    begin, end = "<!-- parameter-table:begin -->\n", "\n<!-- parameter-table:end -->"
    assert readme[readme.index(begin) + len(begin):readme.index(end)] == parameter_table()
    # Every open value carries a reason on its line.
    for line in document().splitlines():
        if line.startswith("| `"):
            assert line.rstrip(" |").split("|")[-1].strip(), f"no reason given: {line}"
