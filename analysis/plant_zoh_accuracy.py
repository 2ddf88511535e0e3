"""How closely one sampling period of the plants (Drake's Simulator, a held command) matches the
exact zero-order-hold model: the exact plants (``exact=True``, what ``run_closed_loop`` uses,
``sim.exact_plants``), and the integrated ones at the Simulator's default integrator accuracy, at
``sim.integrator_accuracy`` and at a target accuracy of 1e-10 (what ``tests/test_models.py``
uses).  Prints the largest absolute state error over random initial states and commands, and
writes the same lines to ``OUT/plant_zoh_accuracy.txt``.

    python analysis/plant_zoh_accuracy.py [--trials 20] [--out results/plant_zoh_accuracy]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import SimParams, VehicleParams
from aimpc_drake.systems.ego_plant import EgoPlant
from aimpc_drake.systems.nv_plant import NvPlant


def worst_error(accuracy: float | None, trials: int, dt: float = 0.4, seed: int = 1,
                exact: bool = False) -> float:
    veh = VehicleParams()
    d = DiscreteModels.build(veh, dt)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(trials):
        for cls, n, m, Ad, Bd in ((EgoPlant, 5, 2, d.Ad, d.Bd), (NvPlant, 3, 1, d.Ad_nv, d.Bd_nv)):
            x0 = rng.normal(size=n) + np.r_[0, 10, np.zeros(n - 2)]
            u = rng.normal(size=m)
            plant = cls(veh, x0, exact=exact)
            sim = Simulator(plant)
            if accuracy is not None:
                sim.get_mutable_integrator().set_target_accuracy(accuracy)
            plant.get_input_port(0).FixValue(sim.get_mutable_context(), u)
            sim.AdvanceTo(dt)
            x1 = plant.get_state(sim.get_context())
            worst = max(worst, float(np.abs(x1 - (Ad @ x0 + Bd @ u)).max()))
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="random cases per plant")
    ap.add_argument("--out", default="results/plant_zoh_accuracy", metavar="DIR")
    a = ap.parse_args(argv)
    lines = [f"exact plants: largest error {worst_error(None, a.trials, exact=True):.2g} over "
             f"{2 * a.trials} periods"]
    print(lines[-1], flush=True)
    for acc in (None, SimParams().integrator_accuracy, 1e-10):
        lines.append(f"integrated, target accuracy {acc or 'default'}: largest error "
                     f"{worst_error(acc, a.trials):.2g} over {2 * a.trials} periods")
        print(lines[-1], flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "plant_zoh_accuracy.txt").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
