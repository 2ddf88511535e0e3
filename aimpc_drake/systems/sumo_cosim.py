"""SUMO as a discrete-update LeafSystem: SUMO drives the NV, our controller drives the ego.

libsumo runs SUMO in-process.  Every ``sumo.step_s`` (offset 0) one unrestricted update

1. places SUMO's ego where our ``EgoPlant`` will be at the end of the step (the exact
   zero-order-hold prediction from ``ego_state`` and the held ``ego_command``; in a step that
   starts at a controller update the command is the one held before it, as Drake's
   simultaneous updates see it: millimetres, 2 cm laterally when the lane command switches,
   for that step) with ``moveToXY``: with the
   sublane model (``--lateral-resolution``) its lateral position follows our lateral model
   exactly, and its lane is set explicitly (lane-change mode 0: SUMO never changes it itself);
   its speed is set with speed mode 0 (no clipping to SUMO's limits; the vType limits are ours);
2. advances SUMO by one ``simulationStep``;
3. stores the NV's state [s, v, a] at the end of the step, and SUMO's collision count.

Ports
    inputs  ``ego_state`` (5: s [m], v [m/s], a [m/s^2], l [lane], r_l [lane/s]) and
            ``ego_command`` (2: u_a [m/s^2], u_l [lane], held by the ego's controller)
    outputs ``nv_state`` (3: s, v, a of the NV, linearly interpolated between SUMO steps, so it
            is exact at every step time and an update at t_k sees the NV at t_k),
            ``nv_status`` (3: status code 6 "sumo", SUMO step wall time [s], NV's leader is the
            ego 0/1), ``sumo_stats`` (2: collisions SUMO has reported so far, steps taken).
    No direct feedthrough: outputs depend on discrete state and time only.

SUMO's simulation is the one piece of state outside the Context (libsumo holds one simulation
per process): an initialization event (re)starts it, so re-initialising the Simulator restarts
SUMO from the scenario's initial state.  Call :meth:`SumoCoSim.close` at the end to write SUMO's
SSM output.  Only one ``SumoCoSim`` may be running in a process at a time.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, LeafSystem

from ..models import ego_continuous, zoh
from ..params import (SUMO_NV_MODELS, InitialState, NvDriverParams, NvSpec, RoadParams, Scenario,
                      SumoParams, VehicleParams)
from ..sumo.network import (MAIN_END_X_M, MAIN_START_X_M, MERGE_START_X_M, lane_y,
                            network_for)
from ._nv_driver import NV_STATUS_SUMO
from ._naming import default_name

EGO_ID, NV_ID = "ego", "nv"
#: Named views of the discrete states: the NV at the last two SUMO steps (interpolated by the
#: ``nv_state`` output) and the ``sumo_stats`` output.
SumoNvMemory = namedview("SumoNvMemory", ("t_prev", "s", "v", "a", "s_next", "v_next",
                                          "a_next"))
SumoStats = namedview("SumoStats", ("collisions", "steps"))


def libsumo_module():
    """libsumo, or ``ValueError`` with the install command when the extra is absent."""
    try:
        # libsumo prints a pyarrow version note on import (not relevant here): keep it quiet.
        with contextlib.redirect_stdout(io.StringIO()):
            import libsumo
    except ImportError:
        raise ValueError('SUMO is not installed: pip install -e ".[sumo]" (eclipse-sumo, '
                         'libsumo)') from None
    return libsumo


def sumo_args(net: str | Path, sp: SumoParams, ssm_file: str | None,
              ssm_vehicles: tuple[str, ...] | None = None) -> list[str]:
    """SUMO's command line for the co-simulation: step, sublane model, collisions kept and
    counted (bodies overlapping, junctions too), SSM device on every car (or on
    ``ssm_vehicles``) writing to ``ssm_file`` (None: no SSM device)."""
    args = ["sumo", "-n", str(net), "--step-length", f"{sp.step_s:g}",
            "--lateral-resolution", f"{sp.lateral_resolution_m:g}",
            "--collision.action", "warn", "--collision.check-junctions", "true",
            "--collision.mingap-factor", "0", "--seed", str(sp.seed),
            "--no-step-log", "true", "--no-warnings", "true", "--begin", "0"]
    if ssm_file is not None:
        equip = (["--device.ssm.probability", "1"] if ssm_vehicles is None
                 else ["--device.ssm.explicit", ",".join(ssm_vehicles)])
        args += [*equip, "--device.ssm.file", ssm_file,
                 "--device.ssm.measures", "TTC DRAC PET" if ssm_vehicles is None
                 else "TTC DRAC PET SGAP TGAP",
                 # thresholds that record every encounter: TTC < 1000 s, DRAC > 0, PET < 1000
                 # (and any spacing / time gap)
                 "--device.ssm.thresholds", "1000 0 1000" if ssm_vehicles is None
                 else "1000 0 1000 1000 1000",
                 "--device.ssm.range", f"{sp.ssm_range_m:g}",
                 "--device.ssm.trajectories", "true"]
    return args


def _common_vtype(veh: VehicleParams) -> str:
    return (f'length="{veh.length_m:g}" width="{veh.width_m:g}" speedFactor="1" '
            f'speedDev="0" emergencyDecel="{-veh.u_min_m_s2:g}"')


def ego_vtype_xml(veh: VehicleParams) -> str:
    """The ego's vType: our size and limits, SUMO's lane changing off (we move it)."""
    return (f'<vType id="{EGO_ID}" {_common_vtype(veh)} maxSpeed="{veh.v_max_m_s:g}" '
            f'accel="{max(veh.b1_m_s2, veh.b2_m_s2):g}" decel="{-veh.u_min_m_s2:g}" '
            f'minGap="0" maxSpeedLat="50" lcStrategic="-1" lcCooperative="-1" '
            f'lcSpeedGain="0" lcKeepRight="0"/>')


def nv_vtype_xml(veh: VehicleParams, sp: SumoParams, p: NvDriverParams, model: str,
                 v_ref: float, vtype_id: str = NV_ID, extra: str = "") -> str:
    """SUMO's passenger car with our size, desired speed ``v_ref`` and the car-following
    ``model`` (Krauss with ``sumo``'s parameters, or IDM with ``nv_driver.idm_*``)."""
    if model == "idm":
        cf = (f'carFollowModel="IDM" accel="{p.idm_a_m_s2:g}" decel="{p.idm_b_m_s2:g}" '
              f'tau="{p.idm_T_s:g}" minGap="{p.idm_s0_m:g}" delta="{p.idm_delta:g}"')
    else:
        cf = (f'carFollowModel="Krauss" accel="{sp.nv_accel_m_s2:g}" '
              f'decel="{sp.nv_decel_m_s2:g}" tau="{sp.krauss_tau_s:g}" '
              f'minGap="{sp.nv_min_gap_m:g}" sigma="{sp.krauss_sigma:g}"')
    return (f'<vType id="{vtype_id}" {_common_vtype(veh)} maxSpeed="{max(v_ref, 0.1):g}" '
            f'{cf}{extra}/>')


def additional_xml(*elements: str) -> str:
    return "<additional>\n" + "".join(f"  {e}\n" for e in elements) + "</additional>\n"


class SumoCoSim(LeafSystem):
    """SUMO co-simulation of the NV (see the module docstring).

    Args:
        vehicle, road, initial: the cars' model, the road and the initial state; sumo: the
            co-simulation's ``sumo`` section (step, sublane resolution, Krauss, SSM);
            nv_driver: the IDM parameters (``idm_*``); nv: the NV (start, speed, desired speed ``v_ref``)
            [m/s].
        nv_model: SUMO car-following model of the NV, ``krauss`` or ``idm``.
        with_ego: False runs the NV alone (the undisturbed reference run).
        ssm_file: where SUMO's SSM device writes its XML (None: no SSM device).
        name: the system's name (unique in a diagram).
        From a Scenario: :meth:`from_scenario`.
    """

    def __init__(self, vehicle: VehicleParams, road: RoadParams, initial: InitialState,
                 sumo: SumoParams, nv_driver: NvDriverParams, nv: NvSpec,
                 nv_model: str = "krauss", *, with_ego: bool = True,
                 ssm_file: str | Path | None = None, name: str | None = None) -> None:
        super().__init__()
        if nv_model not in SUMO_NV_MODELS:
            raise ValueError(f"--nv-model {nv_model!r}: allowed for sumo "
                             f"{', '.join(SUMO_NV_MODELS)}")
        self.set_name(name or default_name("sumo"))
        self._ls = libsumo_module()
        self._vehicle, self._road, self._initial = vehicle, road, initial
        self._sumo, self._nv_driver, self._v_ref = sumo, nv_driver, float(nv.v_ref)
        self._model = nv_model
        self._with_ego = with_ego
        self._ssm_file = None if ssm_file is None else str(ssm_file)
        self._h = sumo.step_s
        self._net = network_for(road, initial.ego_s0_m)
        self._s0 = initial.ego_s0_m   # SUMO x = s - s0
        self._running = False
        ini = initial
        x_nv0 = np.array([ini.ego_s0_m + nv.offset_m, nv.v0_m_s, 0.0])
        self._ego_port = self.DeclareVectorInputPort("ego_state", BasicVector(5))
        self._cmd_port = self.DeclareVectorInputPort("ego_command", BasicVector(2))
        self._Ad, self._Bd = zoh(*ego_continuous(vehicle), self._h)
        # nv: [t_prev, s, v, a (at t_prev), s, v, a (at t_prev + h)]
        self._nv_index = self.DeclareDiscreteState(np.array([0.0, *x_nv0, *x_nv0]))
        self._status_index = self.DeclareDiscreteState(np.array([float(NV_STATUS_SUMO), 0, 0]))
        self._stats_index = self.DeclareDiscreteState(np.zeros(2))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._h, 0.0, self._step)
        self.DeclareVectorOutputPort("nv_state", 3, self._calc_nv,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.xd_ticket()})
        self.DeclareStateOutputPort("nv_status", self._status_index)
        self.DeclareStateOutputPort("sumo_stats", self._stats_index)

    @property
    def nv_model(self) -> str:
        """SUMO's car-following model of the NV (``krauss`` or ``idm``)."""
        return self._model

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv_model: str = "krauss",
                      **kwargs) -> "SumoCoSim":
        """The co-simulation of a Scenario: ``vehicle``, ``road``, ``initial``, ``sumo``,
        ``nv_driver`` and NV 1 (``nvs[0]``: start, speed, reference speed)."""
        return cls(scenario.vehicle, scenario.road, scenario.initial, scenario.sumo,
                   scenario.nv_driver, scenario.nvs[0], nv_model, **kwargs)

    # -- SUMO's side ------------------------------------------------------------------------
    def _sumo_args(self) -> list[str]:
        return sumo_args(self._net, self._sumo, self._ssm_file)

    def vtypes_xml(self) -> str:
        """SUMO additional file with the two vTypes: the ego's limits are ours (speed mode 0
        lifts SUMO's checks anyway); the NV is SUMO's passenger car with our size, its desired
        speed ``nv_v_ref`` and its car-following model (Krauss or IDM with ``nv_driver.idm_*``)."""
        return additional_xml(ego_vtype_xml(self._vehicle),
                              nv_vtype_xml(self._vehicle, self._sumo, self._nv_driver,
                                           self._model, self._v_ref))

    def _place(self, s_centre: float, l: float) -> tuple[str, float, int]:
        """(edge, lane position of the front bumper, lane index) of a car at (s, l)."""
        L = self._vehicle.length_m
        x = s_centre - self._s0 + 0.5 * L
        edge, pos, lane = self._ls.simulation.convertRoad(x, lane_y(l, self._road))
        if edge.startswith(":") or edge == "ramp":
            raise ValueError(f"SUMO co-simulation: SUMO cannot insert a car at s = {s_centre:g} "
                             f"m, lane {l:g}: its front is on the ramp junction (about 18 m "
                             f"upstream of x = {MERGE_START_X_M:g} m from the ego's start) or "
                             f"off the main road")
        return edge, pos, lane

    def _start(self, context, state) -> None:
        ls = self._ls
        self.close()
        vtypes = Path(tempfile.mkdtemp(prefix="aimpc_sumo_")) / "vtypes.add.xml"
        vtypes.write_text(self.vtypes_xml())
        ls.start([*self._sumo_args(), "-a", str(vtypes)])
        self._running = True
        ini = self._initial
        # The NV's initial state is the one in the Context (the scenario's, or set_state's).
        memory = SumoNvMemory(context.get_discrete_state(self._nv_index).get_value())
        s_nv0, v_nv0 = memory.s_next, memory.v_next
        edge, pos, lane = self._place(s_nv0, self._road.nv_lane)
        ls.route.add("r_nv", list(ls.simulation.findRoute(edge, "main_down").edges))
        # Insert exactly where the scenario says, at its speed, without SUMO's safety checks.
        ls.vehicle.add(NV_ID, "r_nv", typeID=NV_ID, departLane=str(lane), departPos=f"{pos:.6f}",
                       departSpeed=f"{max(0.0, v_nv0):.6f}")
        if self._with_ego:
            edge, pos, lane = self._place(ini.ego_s0_m, self._road.ego_lane0)
            ls.route.add("r_ego", list(ls.simulation.findRoute(edge, "main_down").edges))
            ls.vehicle.add(EGO_ID, "r_ego", typeID=EGO_ID, departLane=str(lane),
                           departPos=f"{pos:.6f}", departSpeed=f"{ini.ego_v0_m_s:.6f}")
        ls.simulation.step()  # inserts the cars at their initial state: this is our t = 0
        if NV_ID not in ls.vehicle.getIDList():
            raise ValueError("SUMO refused to insert the NV at the scenario's initial state")
        x = self._read_nv()
        if abs(x[0] - s_nv0) > 0.01:
            self.close()
            raise ValueError(f"SUMO co-simulation: the NV's start s = {s_nv0:g} m lies outside "
                             f"the network's main road (ego start + [{MAIN_START_X_M + 20:g}, "
                             f"{MAIN_END_X_M - 100:g}] m)")
        if self._with_ego:
            ls.vehicle.setSpeedMode(EGO_ID, 0)
            ls.vehicle.setLaneChangeMode(EGO_ID, 0)
        state.get_mutable_discrete_state(self._nv_index).set_value(
            np.array([context.get_time(), *x, *x]))
        state.get_mutable_discrete_state(self._stats_index).set_value(np.zeros(2))

    def set_state(self, context, x_nv) -> None:
        """Set the NV's initial [s, v, a] in ``context`` (SUMO inserts it there, with speed v, at
        the next initialization; SUMO's cars start with zero acceleration)."""
        x = np.asarray(x_nv, dtype=float).reshape(-1)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError(f"NV state must be 3 finite numbers [s, v, a], got {x_nv!r}")
        self.GetMyMutableContextFromRoot(context).SetDiscreteState(
            self._nv_index, np.array([0.0, *x, *x]))

    def _read_nv(self) -> np.ndarray:
        ls, L = self._ls, self._vehicle.length_m
        x_front = ls.vehicle.getPosition(NV_ID)[0]
        return np.array([x_front - 0.5 * L + self._s0, ls.vehicle.getSpeed(NV_ID),
                         ls.vehicle.getAcceleration(NV_ID)])

    def _step(self, context, state) -> None:
        if not self._running:  # e.g. a Context copied after close(): restart from the scenario
            self._start(context, state)
        ls = self._ls
        h, L = self._h, self._vehicle.length_m
        t = context.get_time()
        nv = context.get_discrete_state(self._nv_index).get_value()
        stats = context.get_discrete_state(self._stats_index).get_value().copy()
        x_now = nv[4:7].copy()  # the NV at t (stored by the previous step)
        t0 = time.perf_counter()
        leader = 0.0
        if self._with_ego:
            ego = np.asarray(self._ego_port.Eval(context), dtype=float)
            cmd = np.asarray(self._cmd_port.Eval(context), dtype=float)
            if np.all(np.isfinite(ego)) and np.all(np.isfinite(cmd)):
                s1, v1, _, l1, _ = self._Ad @ ego + self._Bd @ cmd  # the plant at t + h
                v1 = max(0.0, v1)
                y = lane_y(l1, self._road)
                try:
                    ls.vehicle.moveToXY(EGO_ID, "", -1, s1 - self._s0 + 0.5 * L, y, 90.0, 1)
                    ls.vehicle.setSpeed(EGO_ID, v1)
                except ls.TraCIException:
                    pass  # SUMO could not map the ego (e.g. off the road): metrics say so
        ls.simulation.step()
        counts = SumoStats(stats)  # aliases ``stats``
        counts.collisions += len(ls.simulation.getCollisions())
        counts.steps += 1
        if NV_ID in ls.vehicle.getIDList():
            x_next = self._read_nv()
            lead = ls.vehicle.getLeader(NV_ID, 200.0)
            leader = float(bool(lead) and lead[0] == EGO_ID)
        else:  # the NV left the network (cannot happen within SUMO_DURATION_MAX_S)
            x_next = np.array([x_now[0] + x_now[1] * h, x_now[1], 0.0])
        elapsed = time.perf_counter() - t0
        state.get_mutable_discrete_state(self._nv_index).set_value(
            np.array([t, *x_now, *x_next]))
        state.get_mutable_discrete_state(self._status_index).set_value(
            [float(NV_STATUS_SUMO), elapsed, leader])
        state.get_mutable_discrete_state(self._stats_index).set_value(stats)

    def _calc_nv(self, context, output) -> None:
        nv = context.get_discrete_state(self._nv_index).get_value()
        f = min(1.0, max(0.0, (context.get_time() - nv[0]) / self._h))
        output.SetFromVector((1.0 - f) * nv[1:4] + f * nv[4:7])

    def close(self) -> None:
        """End SUMO's simulation (writes the SSM file); safe to call twice."""
        if self._running:
            try:
                self._ls.close()
            finally:
                self._running = False
        else:
            try:  # another SumoCoSim's simulation may still be open: one per process
                if self._ls.isLoaded():
                    self._ls.close()
            except (AttributeError, self._ls.TraCIException):
                pass
