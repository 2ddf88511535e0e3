"""The NV as an Intelligent Driver Model (IDM) driver (Treiber, Hennecke & Helbing 2000).

Its leader is the car ahead of it in its lane: the ego once the ego's body is in the NV's lane
(l > l_in) and the ego's centre is ahead of the NV's, and (K NVs) the NV ahead of it in its lane
(``leader_state``), whichever is nearer; without one it cruises towards its desired speed
``v0 = NvSpec.v_ref``:

    u = a [1 - (v / v0)^delta - (s*(v, dv) / g)^2],   s* = s0 + max(0, v T + v dv / (2 sqrt(a b)))

with ``g`` the bumper-to-bumper gap s_ego - s_nv - L and ``dv = v - v_ego`` (closing speed).  The
command is clipped to the vehicle's admissible range [u_min, u_max(v)] and is never negative at
standstill.  Parameters: ``nv_driver`` (``idm_*``, ``period_s``), ``vehicle``, ``road``.  Ports: see
:mod:`aimpc_drake.systems._nv_driver`.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import NvDriverParams, NvSwitch, RoadParams, Scenario, VehicleParams
from ..policy.switching import switch_due, v_ref_after
from ._nv_driver import NV_STATUS_RULE, RuleDriver, ego_in_nv_lane


def idm_acceleration(v: float, v0: float, gap_m: float | None, dv: float,
                     p: NvDriverParams) -> float:
    """IDM acceleration [m/s^2] at speed ``v`` with desired speed ``v0``; ``gap_m`` None: no
    leader.  A gap <= 0 (overlap) returns -inf (the caller clips it to full braking)."""
    v0 = max(float(v0), 1e-3)
    free = 1.0 - (max(v, 0.0) / v0) ** p.idm_delta
    if gap_m is None:
        return p.idm_a_m_s2 * free
    if gap_m <= 0.0:
        return -math.inf
    s_star = p.idm_s0_m + max(0.0, v * p.idm_T_s
                              + v * dv / (2.0 * math.sqrt(p.idm_a_m_s2 * p.idm_b_m_s2)))
    return p.idm_a_m_s2 * (free - (s_star / gap_m) ** 2)


def clip_command(u: float, v: float, vehicle: VehicleParams) -> float:
    """The admissible command range [u_min, u_max(v)]; no reversing at standstill."""
    u = float(np.clip(u, vehicle.u_min_m_s2, vehicle.u_max(max(v, 0.0))))
    return max(u, 0.0) if v <= 0.0 else u


def leader_gap(vehicle: VehicleParams, road: RoadParams, x_nv: np.ndarray,
               ego: np.ndarray) -> tuple[float, float] | None:
    """(gap [m], closing speed [m/s]) to the ego if it leads the NV in the NV's lane, else None."""
    if ego_in_nv_lane(float(ego[3]), vehicle, road) and ego[0] > x_nv[0]:
        return float(ego[0] - x_nv[0] - vehicle.length_m), float(x_nv[1] - ego[1])
    return None


def contesting(vehicle: VehicleParams, road: RoadParams, nv_driver: NvDriverParams,
               x_nv, ego) -> bool:
    """The ego attempts a cut-in that the aggressive NV can still deny (see
    :mod:`aimpc_drake.systems.nv_aggressive`)."""
    p, L = nv_driver, vehicle.length_m
    rear_ahead = (ego[0] - 0.5 * L) - (x_nv[0] + 0.5 * L)
    return bool(ego[3] > p.aggr_commit_lanes
                and not ego_in_nv_lane(float(ego[3]), vehicle, road)
                and ego[0] >= x_nv[0] - 0.5 * L and rear_ahead <= p.aggr_range_m)


def rule_command(vehicle: VehicleParams, road: RoadParams, p: NvDriverParams, v0: float,
                 aggressive: bool, x_nv, ego, leader=None) -> tuple[float, bool]:
    """(command [m/s^2], reacting to the ego) of the IDM driver, or of the aggressive one
    (:mod:`aimpc_drake.systems.nv_aggressive`) with ``aggressive``; ``v0``: desired speed;
    ``leader``: the state [s, v, a] of the NV ahead in its lane (K NVs) or None.  IDM follows
    the nearer of the ego (in its lane, ahead) and the leader NV; the aggressive NV, contesting,
    is never faster than IDM behind the leader NV."""
    v = float(x_nv[1])
    nv_lead = (None if leader is None else
               (float(leader[0] - x_nv[0] - vehicle.length_m), float(x_nv[1] - leader[1])))
    if aggressive:
        if contesting(vehicle, road, p, x_nv, ego):
            v_top = v0 + p.aggr_dv_m_s
            u = (vehicle.u_max(max(v, 0.0)) if v < v_top
                 else idm_acceleration(v, v_top, None, 0.0, p))
            if nv_lead is not None:
                u = min(u, idm_acceleration(v, v_top, nv_lead[0], nv_lead[1], p))
            return clip_command(u, v, vehicle), True
    lead = leader_gap(vehicle, road, x_nv, ego)
    reacting = lead is not None
    if nv_lead is not None and (lead is None or nv_lead[0] < lead[0]):
        lead = nv_lead
    u = idm_acceleration(v, v0, None if lead is None else lead[0],
                         0.0 if lead is None else lead[1], p)
    return clip_command(u, v, vehicle), reacting


class NvIdmDriver(RuleDriver):
    """IDM driver with the ports of ``NvQcqpController`` (period ``nv_driver.period_s``).

    Args:
        vehicle, road: the NV's model and the road; nv_driver: ``idm_*``, ``period_s`` (and
            ``aggr_*`` for :class:`~aimpc_drake.systems.nv_aggressive.NvAggressiveDriver`);
        nv_v_ref_m_s: the desired speed v0 [m/s]; switch: the NV's change of nature
            (:class:`~aimpc_drake.params.NvSwitch`: new ``idm_*`` / ``aggr_*``, desired speed,
            or ``model: aggressive``), or None; name: the system's name.
        From a Scenario: :meth:`from_scenario`.

    Its own discrete state (``extra``), also the output ``nv_nature`` (6, named by
    :data:`~aimpc_drake.systems.nv_controller.NvNature`), is the nature it drives with: [NaN,
    NaN, NaN (no cost weights), desired speed m/s, switched 0/1, switch time s (NaN before)];
    with a switch, :func:`~aimpc_drake.policy.switching.switch_due` is checked at every update.
    """

    AGGRESSIVE = False

    def __init__(self, vehicle: VehicleParams, road: RoadParams, nv_driver: NvDriverParams,
                 nv_v_ref_m_s: float, *, switch: NvSwitch | None = None,
                 leader: bool = False, name: str | None = None) -> None:
        self._switch = switch
        self._v0_init = float(nv_v_ref_m_s)
        super().__init__(vehicle, road, nv_driver.period_s, NV_STATUS_RULE, leader=leader,
                         name=name)
        self._p = nv_driver
        self._v0 = float(nv_v_ref_m_s)
        if switch is not None:
            after = switch.driver_after(nv_driver)
            aggressive = after.model == "aggressive" or (self.AGGRESSIVE and switch.model is None)
            self._after = (after, v_ref_after(switch, self._v0), aggressive)

    def _declare_nature(self) -> None:
        self.DeclareStateOutputPort("nv_nature", self._extra_index)

    def _extra_size(self) -> int:
        return 6

    def _initial_extra(self):
        return np.array([np.nan, np.nan, np.nan, float(self._v0_init), 0.0, np.nan])

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv: int = 0, **kwargs):
        """The driver of NV ``nv`` of a Scenario: ``vehicle``, ``road``, ``nv_driver``, the
        NV's reference speed (``nvs[nv].v_ref``) and its switch (``nvs[nv].switch``); a
        ``leader_state`` input if it follows another NV (``scenario.nv_leaders()``)."""
        kwargs.setdefault("name", f"nv_driver_{nv + 1}")
        kwargs.setdefault("switch", scenario.nvs[nv].switch)
        kwargs.setdefault("leader", scenario.nv_leaders()[nv] >= 0)
        return cls(scenario.vehicle, scenario.road, scenario.nv_driver,
                   scenario.nvs[nv].v_ref, **kwargs)

    def command(self, t, x_nv, ego, extra):
        p, v0, aggressive = self._p, self._v0, self.AGGRESSIVE
        if self._switch is not None:
            if extra[4] == 0.0 and switch_due(self._switch, t, x_nv, ego, self._vehicle,
                                              self._road):
                extra[3], extra[4], extra[5] = self._after[1], 1.0, t
            if extra[4] == 1.0:
                p, v0, aggressive = self._after
        u, reacting = rule_command(self._vehicle, self._road, p, v0, aggressive, x_nv, ego,
                                   leader=self._leader)
        return u, NV_STATUS_RULE, reacting
