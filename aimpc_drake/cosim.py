"""The closed loop with SUMO driving the NV (``aimpc sumo``), run by Drake's Simulator.

    ego_plant --ego_state--> ego_controller, sumo (SumoCoSim), estimator
    sumo      --nv_state---> ego_controller, estimator
    estimator --alpha------> ego_controller            (aiMPC only)
    ego_controller --command--> ego_plant, sumo

It is the package's one closed loop (:func:`aimpc_drake.diagram.build_closed_loop` with
``sumo=SumoNv(...)``): the NV's plant and driver are one
:class:`~aimpc_drake.systems.sumo_cosim.SumoCoSim`.  The result is a
:class:`~aimpc_drake.simulate.RunResult` (the same metrics and JSON as ``aimpc run``) plus SUMO's
collision count and its SSM device's measures.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pydrake.systems.analysis import Simulator

from .diagram import SumoNv
from .params import SUMO_DURATION_MAX_S, Scenario
from .simulate import RunResult, run_closed_loop
from .systems.sumo_cosim import SumoCoSim


def parse_ssm(path: str | Path) -> dict:
    """SUMO's SSM device output for the ego-NV pair: min TTC [s], max DRAC [m/s^2], min PET
    [s] over its conflicts (None where SUMO recorded no value) and the number of conflicts."""
    out = {"conflicts": 0, "min_ttc_s": None, "max_drac_m_s2": None, "pet_s": None}
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError):
        return out

    def value(el):
        try:
            v = float(el.get("value"))
        except (TypeError, ValueError):
            return None
        return v if np.isfinite(v) else None

    for c in root.iter("conflict"):
        if {c.get("ego"), c.get("foe")} != {"ego", "nv"}:
            continue
        out["conflicts"] += 1
        for tag, key, better in (("minTTC", "min_ttc_s", min), ("maxDRAC", "max_drac_m_s2", max),
                                 ("PET", "pet_s", min)):
            for el in c.iter(tag):
                v = value(el)
                if v is not None:
                    out[key] = v if out[key] is None else better(out[key], v)
    return out


def simulate_with_sumo(diagram, sumo: SumoCoSim, duration_s: float, setup=None) -> Simulator:
    """Run ``diagram`` (which contains ``sumo``) for ``duration_s`` and always close SUMO, which
    writes its SSM file; ``setup(context)`` may set initial states first."""
    sim = Simulator(diagram)
    if setup is not None:
        setup(sim.get_mutable_context())
    try:
        sim.Initialize()
        sim.AdvanceTo(duration_s)
    finally:
        sumo.close()
    return sim


def run_sumo(scenario: Scenario, method: str, nv_model: str = "krauss", backend: str = "auto",
             time_limit_s: float | None = None, duration_s: float | None = None,
             hindrance: bool = True) -> RunResult:
    """One co-simulated merge (the package's one closed loop, NV 1 driven by SUMO);
    ``RunResult.sumo`` holds SUMO's collision count and its SSM device's measures."""
    T = scenario.sim.duration_s if duration_s is None else float(duration_s)
    if not 0 < T <= SUMO_DURATION_MAX_S:
        raise ValueError(f"duration {T!r} is out of range for sumo: allowed (0, "
                         f"{SUMO_DURATION_MAX_S:g}] s")
    with tempfile.TemporaryDirectory(prefix="aimpc_ssm_") as tmp:
        ssm_file = Path(tmp) / "ssm.xml"
        res = run_closed_loop(scenario, method, backend, time_limit_s, duration_s=T,
                              hindrance=hindrance, sumo=SumoNv(nv_model, ssm_file))
        ssm = parse_ssm(ssm_file)
    stats = res.sumo_stats
    final = stats[-1] if len(stats) else np.zeros(2)
    res.sumo = {"nv_model": nv_model, "collisions": int(final[0]), "steps": int(final[1]),
                "step_s": scenario.sumo.step_s, "ssm": ssm}
    return res
