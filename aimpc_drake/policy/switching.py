"""When an NV changes its nature (:class:`~aimpc_drake.params.NvSwitch`), and what it is then.

Pure functions the NV drivers call at each of their updates; the driver keeps "switched yet,
and when" in its Context.  A switch happens at the first update at which :func:`switch_due`
holds, and is never undone.
"""

from __future__ import annotations

import numpy as np

from ..params import NvSwitch, RoadParams, VehicleParams
from ..road import lane_thresholds


def bumper_gap(x_nv, ego, vehicle: VehicleParams) -> float:
    """Longitudinal bumper-to-bumper gap |s_ego - s_nv| - L [m] (negative: overlapping)."""
    return float(abs(float(ego[0]) - float(x_nv[0])) - vehicle.length_m)


def switch_due(sw: NvSwitch, t: float, x_nv, ego, vehicle: VehicleParams,
               road: RoadParams) -> bool:
    """Whether ``sw``'s trigger holds at time ``t`` [s] with the NV at ``x_nv`` (s, v, a) and
    the ego at ``ego`` (s, v, a, l, r_l):

    * ``time``: ``t >= time_s`` (to 1e-9 s, so a switch at a sampling instant happens there);
    * ``ego_crosses_line``: the ego's body has started to cross the line into the NV's lane
      (l > l_in, :func:`~aimpc_drake.road.lane_thresholds`);
    * ``gap_below``: the bumper gap :func:`bumper_gap` is below ``gap_m``.
    """
    if sw.trigger == "time":
        return bool(t >= sw.time_s - 1e-9)
    if not (np.all(np.isfinite(np.asarray(x_nv, float)))
            and np.all(np.isfinite(np.asarray(ego, float)))):
        return False   # an event on a non-finite measurement is not an event
    if sw.trigger == "ego_crosses_line":
        return bool(float(ego[3]) > lane_thresholds(vehicle, road)[0])
    if sw.trigger == "gap_below":
        return bool(bumper_gap(x_nv, ego, vehicle) < sw.gap_m)
    raise ValueError(f"switch trigger {sw.trigger!r}")


def q_after(sw: NvSwitch, q) -> tuple[float, float, float]:
    """The QCQP NV's weights after the switch (the new ones, if any)."""
    return tuple(float(x) for x in (q if sw.q is None else sw.q))


def v_ref_after(sw: NvSwitch, v_ref: float) -> float:
    """The NV's reference speed after the switch [m/s]."""
    return float(v_ref) if sw.v_ref_m_s is None else float(sw.v_ref_m_s)


def s_ref0_after(s_ref0: float, v_before: float, v_after: float, t_switch: float) -> float:
    """The reference origin after a change of reference speed at ``t_switch``: the reference
    position s_ref(t) = s_ref0 + v_ref t stays continuous there (the NV's schedule changes its
    speed, it does not jump)."""
    return float(s_ref0 + (v_before - v_after) * t_switch)
