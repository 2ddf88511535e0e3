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

:func:`run_sumo_traffic` merges the ego into SUMO's own traffic instead (``aimpc sumo --flow``):
one :class:`~aimpc_drake.systems.sumo_traffic.SumoTrafficCoSim` is the K NVs, the K observed
target-lane cars (docs/sumo-traffic.md).
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pydrake.systems.analysis import Simulator

from .diagram import SumoNv
from .params import SUMO_DURATION_MAX_S, NV_COUNT_RANGE, NvSpec, Scenario
from .safety_measures import safety_checks
from .road import collides
from .simulate import RunResult, run_closed_loop
from .systems.sumo_cosim import EGO_ID, NV_ID, SumoCoSim


def parse_ssm(path: str | Path, traffic: bool = False) -> dict:
    """SUMO's SSM device output for the ego-NV pair: min TTC [s], max DRAC [m/s^2], min PET
    [s] over its conflicts (None where SUMO recorded no value) and the number of conflicts.
    ``traffic``: over the ego's conflicts with any car, plus the device's global measures for
    the ego: ``min_space_gap_m`` (SGAP, the bumper gap to its leader) and ``min_time_gap_s``
    (TGAP, that gap over the ego's speed)."""
    out = {"conflicts": 0, "min_ttc_s": None, "max_drac_m_s2": None, "pet_s": None}
    if traffic:
        out.update(min_space_gap_m=None, min_time_gap_s=None)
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
        if ((EGO_ID not in (c.get("ego"), c.get("foe"))) if traffic
                else {c.get("ego"), c.get("foe")} != {EGO_ID, NV_ID}):
            continue
        out["conflicts"] += 1
        for tag, key, better in (("minTTC", "min_ttc_s", min), ("maxDRAC", "max_drac_m_s2", max),
                                 ("PET", "pet_s", min)):
            for el in c.iter(tag):
                v = value(el)
                if v is not None:
                    out[key] = v if out[key] is None else better(out[key], v)
    if traffic:
        for g in root.iter("globalMeasures"):
            if g.get("ego") != EGO_ID:
                continue
            for tag, key in (("minSGAP", "min_space_gap_m"), ("minTGAP", "min_time_gap_s")):
                for el in g.iter(tag):
                    v = value(el)
                    if v is not None:
                        out[key] = v if out[key] is None else min(out[key], v)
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


def traffic_scenario(scenario: Scenario, n_nvs: int | None = None) -> Scenario:
    """The scenario of a run in SUMO traffic: its ego, road, MPC and estimator; its NVs
    replaced by K target-lane slots (``n_nvs``, default ``sumo.flow_nvs``) with NV 1's
    reference speed and weights (the slots' starting entries are placeholders: SUMO fills
    them from the traffic at t = 0); duration ``sumo.flow_duration_s`` unless the scenario's
    ``sim.duration_s`` was set away from its default."""
    K = scenario.sumo.flow_nvs if n_nvs is None else n_nvs
    lo, hi = NV_COUNT_RANGE
    if isinstance(K, bool) or not isinstance(K, int) or not lo <= K <= hi:
        raise ValueError(f"--nvs {K!r}: the number of observed cars is an integer in "
                         f"[{lo}, {hi}]")
    nv1, L = scenario.nvs[0], scenario.vehicle.length_m
    slots = tuple(NvSpec(lane=scenario.road.nv_lane, offset_m=-2.0 * L * j, v0_m_s=nv1.v_ref,
                         q=nv1.q, v_ref_m_s=nv1.v_ref) for j in range(K))
    return scenario.replace(nvs=slots)


def observed_checks(scenario: Scenario, res: RunResult) -> dict:
    """Our own checks against every car the ego observed: the run's dense logs split per car
    (its slot samples, by ``res.nv_identity``), :func:`safety_measures.safety_checks` on each
    stretch of two or more consecutive samples and :func:`road.collides` at single samples;
    ``collision``, ``lane_band_intrusion`` any over the cars, ``min_gap_m`` and
    ``min_time_headway_s`` the smallest; ``cars`` the number of distinct cars observed."""
    ids = np.asarray(res.nv_identity)
    out = {"cars": 0, "collision": False, "lane_band_intrusion": False, "min_gap_m": None,
           "min_time_headway_s": None}
    if ids.size == 0:
        return out
    n = min(len(ids), len(res.t))
    ids = ids[:n]
    cars = sorted({int(c) for c in np.unique(ids) if c >= 0})
    out["cars"] = len(cars)
    veh, road = scenario.vehicle, scenario.road

    def smaller(key, v):
        if v is not None and np.isfinite(v):
            out[key] = v if out[key] is None else min(out[key], float(v))

    for car in cars:
        hit = ids == car                          # (n, K): at most one slot per instant
        rows = np.flatnonzero(hit.any(axis=1))
        slot = np.argmax(hit[rows], axis=1)
        x = res.nv[slot, rows]                    # (m, 3) the car's samples
        breaks = np.flatnonzero(np.diff(rows) > 1) + 1
        for part in np.split(np.arange(len(rows)), breaks):
            r = rows[part]
            if len(r) < 2:
                if np.any(collides(res.ego[r, 0], res.ego[r, 3], x[part, 0],
                                   float(road.nv_lane), veh, road)):
                    out["collision"] = True
                continue
            chk = safety_checks(scenario, res.t[r], res.ego[r], x[part], res.command[r, 0])
            out["collision"] |= chk["collision"]
            out["lane_band_intrusion"] |= chk["lane_band_intrusion"]
            smaller("min_gap_m", chk["min_gap_m"])
            smaller("min_time_headway_s", chk["min_time_headway_s"])
    return out


def run_sumo_traffic(scenario: Scenario, method: str, flow_veh_h: float,
                     n_nvs: int | None = None, nv_model: str = "krauss", backend: str = "auto",
                     time_limit_s: float | None = None, duration_s: float | None = None
                     ) -> RunResult:
    """One merge into SUMO's own traffic (``flow_veh_h`` cars per hour and main lane; the ego
    observes ``n_nvs`` target-lane cars, :mod:`aimpc_drake.systems.sumo_traffic`).
    ``RunResult.sumo`` holds SUMO's collision counts (all, with the ego), its SSM device's
    measures for the ego, the traffic's counts and :func:`observed_checks`."""
    sc = traffic_scenario(scenario, n_nvs)
    T = sc.sumo.flow_duration_s if duration_s is None else float(duration_s)
    if not 0 < T <= SUMO_DURATION_MAX_S:
        raise ValueError(f"duration {T!r} is out of range for sumo: allowed (0, "
                         f"{SUMO_DURATION_MAX_S:g}] s")
    sc = sc.replace(sim={"duration_s": T})
    with tempfile.TemporaryDirectory(prefix="aimpc_ssm_") as tmp:
        ssm_file = Path(tmp) / "ssm.xml"
        res = run_closed_loop(sc, method, backend, time_limit_s, duration_s=T, hindrance=False,
                              sumo=SumoNv(nv_model, ssm_file, flow_veh_h))
        ssm = parse_ssm(ssm_file, traffic=True)
    stats = res.sumo_stats
    final = stats[-1] if len(stats) else np.zeros(5)
    res.sumo = {"nv_model": nv_model, "flow_veh_h": float(flow_veh_h), "observed_nvs": sc.n_nv,
                "collisions": int(final[0]), "ego_collisions": int(final[2]),
                "steps": int(final[1]), "step_s": sc.sumo.step_s, "seed": sc.sumo.seed,
                "cars_inserted": int(final[4]), "slot_changes": int(final[3]),
                "ssm": ssm, "observed": observed_checks(sc, res)}
    return res
