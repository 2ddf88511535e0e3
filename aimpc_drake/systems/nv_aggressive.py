"""A gap-closing ("aggressive") NV: IDM that speeds up to deny a cut-in ahead of it.

While the ego is trying to cut in ahead (its lateral position is above
``nv_driver.aggr_commit_lanes`` but its body is not yet in the NV's lane, and its rear bumper is
at most ``aggr_range_m`` ahead of the NV's front bumper and not behind the NV's centre) the NV
accelerates as hard as it may (u_max(v)) up to ``v_ref + aggr_dv_m_s``, as human drivers do to
close a gap.  Once the ego's body is in its lane ahead of it, it has lost the race and follows
the ego by IDM (:mod:`aimpc_drake.systems.nv_idm`); otherwise it cruises by IDM.  The paper's
symmetric keep-out ellipse makes its NV always get out of the ego's way; this one does not.
"""

from __future__ import annotations

from ..params import NvDriverParams, RoadParams, VehicleParams
from ._nv_driver import NV_STATUS_RULE, ego_in_nv_lane
from .nv_idm import NvIdmDriver, clip_command, idm_acceleration


def contesting(vehicle: VehicleParams, road: RoadParams, nv_driver: NvDriverParams,
               x_nv, ego) -> bool:
    """The ego attempts a cut-in that the NV can still deny (see the module docstring)."""
    p, L = nv_driver, vehicle.length_m
    rear_ahead = (ego[0] - 0.5 * L) - (x_nv[0] + 0.5 * L)
    return bool(ego[3] > p.aggr_commit_lanes
                and not ego_in_nv_lane(float(ego[3]), vehicle, road)
                and ego[0] >= x_nv[0] - 0.5 * L and rear_ahead <= p.aggr_range_m)


class NvAggressiveDriver(NvIdmDriver):
    """Gap-closing driver with the ports of ``NvQcqpController``: IDM unless contesting.

    Same constructor and :meth:`from_scenario` as
    :class:`~aimpc_drake.systems.nv_idm.NvIdmDriver` (reads also ``nv_driver.aggr_*``).
    """

    def command(self, t, x_nv, ego, extra):
        if not contesting(self._vehicle, self._road, self._p, x_nv, ego):
            return super().command(t, x_nv, ego, extra)
        v = float(x_nv[1])
        veh = self._vehicle
        v_top = self._v0 + self._p.aggr_dv_m_s
        u = (veh.u_max(max(v, 0.0)) if v < v_top
             else idm_acceleration(v, v_top, None, 0.0, self._p))
        return clip_command(u, v, veh), NV_STATUS_RULE, True
