"""Surrogate safety measures of a merge, from the dense logs of a run (any NV driver, SUMO too).

Traffic-safety research judges a merge by surrogate measures rather than by collisions alone.
All are computed from the logs ``t`` (n,), ``ego`` (n, 5: s, v, a, l, r_l) and ``nv`` (n, 3: s,
v, a) over the instants at which the ego's body is in the NV's lane (l > l_in, the metrics'
definition) from the first such instant on.  There, the car whose centre is behind is the
*follower*, the gap is bumper to bumper, g = |s_ego - s_nv| - L, and the closing speed is
dv = v_follower - v_leader:

* **min time headway** [s]: min g / v_follower (instants with v_follower > 0.1 m/s);
* **min TTC** [s]: time to collision at constant speeds, min g / dv over instants with dv > 0
  (None: never closing);
* **max DRAC** [m/s^2]: deceleration rate to avoid a crash, max dv^2 / (2 g) over instants with
  dv > 0 (0 when never closing; the follower must brake at least this hard to avoid contact);
* **PET** [s]: post-encroachment time at the conflict point, where the ego enters the NV's
  lane.  Ego behind: from the NV's rear passing the ego's front bumper position at the lane
  entry to that entry; ego ahead: from the entry (the ego's rear at that point) to the NV's front
  reaching the point.  None where it does not apply (no lane entry, or the NV never reaches the
  point in the log).  SUMO's SSM device computes PET only for crossing and merging conflicts at
  junctions, not for a lane change, so it has no counterpart there;
* **ramp margin** [m]: the distance left from the ego's front bumper to the end of the
  acceleration lane when its body first clears the acceleration lane (l >= l_clear); None if it
  never does.

Time headway and TTC use the bumper gap; THW is often defined front to front in the
literature, which adds L / v.  Every value is None when the ego never enters the NV's lane.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .params import Scenario
from .road import collides, lane_thresholds
from .stopping import interior_speed_min

_V_MIN_M_S = 0.1  # below this the follower is (nearly) stopped: headway is not defined


@dataclass(frozen=True)
class SafetyMeasures:
    """See the module docstring for definitions; None where a measure does not apply."""

    lane_entry_time_s: float | None
    min_time_headway_s: float | None
    min_ttc_s: float | None
    max_drac_m_s2: float | None
    pet_s: float | None
    ramp_margin_m: float | None

    def to_json(self) -> dict:
        return asdict(self)


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float, start: int) -> float | None:
    """First time at or after index ``start`` at which x reaches ``level`` (linear interpolation
    between log instants); None if it never does."""
    above = np.flatnonzero(x[start:] >= level)
    if above.size == 0:
        return None
    j = start + int(above[0])
    if j == 0 or j == start:
        return float(t[j])
    x0, x1 = x[j - 1], x[j]
    f = (level - x0) / (x1 - x0) if x1 != x0 else 1.0
    return float(t[j - 1] + f * (t[j] - t[j - 1]))


def safety_measures(scenario: Scenario, t: np.ndarray, ego: np.ndarray,
                    nv: np.ndarray, *, in_lane_above: float | None = None) -> SafetyMeasures:
    """The measures of one run from its dense logs (see the module docstring).

    ``in_lane_above``: the lateral position [lane] above which the ego counts as in the NV's
    lane; default l_in (its body overlaps the lane).  0.5 counts it by its centre, as SUMO
    assigns lanes (used to cross-check with SUMO's SSM device)."""
    t = np.asarray(t, float)
    ego = np.asarray(ego, float)
    nv = np.asarray(nv, float)
    L = scenario.vehicle.length_m
    l_in, l_clear = lane_thresholds(scenario.vehicle, scenario.road)
    se, ve, le = ego[:, 0], ego[:, 1], ego[:, 3]
    sn, vn = nv[:, 0], nv[:, 1]

    ramp_margin = None
    clear = np.flatnonzero(le >= l_clear)
    if clear.size:
        k = int(clear[0])
        ramp_margin = float(scenario.road.ramp_end_m - (se[k] + 0.5 * L))

    in_lane = le > (l_in if in_lane_above is None else float(in_lane_above))
    if not np.any(in_lane):
        return SafetyMeasures(None, None, None, None, None, ramp_margin)
    k0 = int(np.flatnonzero(in_lane)[0])
    mask = in_lane.copy()
    mask[:k0] = False
    ego_ahead = se > sn
    gap = np.abs(se - sn) - L
    v_f = np.where(ego_ahead, vn, ve)
    v_l = np.where(ego_ahead, ve, vn)
    dv = v_f - v_l

    moving = mask & (v_f > _V_MIN_M_S) & (gap > 0)
    thw = float(np.min(gap[moving] / v_f[moving])) if np.any(moving) else None
    closing = mask & (dv > 0) & (gap > 0)
    ttc = float(np.min(gap[closing] / dv[closing])) if np.any(closing) else None
    drac = float(np.max(dv[closing] ** 2 / (2 * gap[closing]))) if np.any(closing) else 0.0
    if np.any(mask & (gap <= 0)):  # bodies overlap longitudinally in the same lane: contact
        ttc, drac = 0.0, float("inf")

    # PET at the conflict point where the ego enters the NV's lane: the first car's rear leaves
    # the point, the second car's front reaches it.
    t_entry = float(t[k0])
    if ego_ahead[k0]:
        point = se[k0] - 0.5 * L                                   # the ego's rear at entry
        t_next = _first_crossing(t, sn + 0.5 * L, point, k0)       # NV's front reaches it
        pet = None if t_next is None else t_next - t_entry
    else:
        point = se[k0] + 0.5 * L                                   # the ego's front at entry
        t_left = _first_crossing(t, sn - 0.5 * L, point, 0)        # NV's rear passed it
        pet = None if t_left is None else t_entry - t_left
    return SafetyMeasures(lane_entry_time_s=t_entry, min_time_headway_s=thw, min_ttc_s=ttc,
                          max_drac_m_s2=drac, pet_s=None if pet is None else float(pet),
                          ramp_margin_m=ramp_margin)


# ---------------------------------------------------------------------------- safety checks
# The strict checks of the safety studies (docs/safety.md): on the log refined between its
# instants, with the speed's exact interior minimum.
SAFETY_REFINE = 10  # dense-log intervals are refined 10x (0.005 s at the 0.05 s log) by cubic
                    # Hermite interpolation of s and l with their logged derivatives v and r_l


def _hermite(t: np.ndarray, x: np.ndarray, dx: np.ndarray, n: int) -> np.ndarray:
    """Cubic Hermite interpolation of x (with derivative dx) at n points per interval."""
    h = np.diff(t)[:, None]
    th = (np.arange(n) / n)[None, :]
    h00, h10 = 2 * th**3 - 3 * th**2 + 1, th**3 - 2 * th**2 + th
    h01, h11 = -2 * th**3 + 3 * th**2, th**3 - th**2
    out = (h00 * x[:-1, None] + h10 * h * dx[:-1, None] + h01 * x[1:, None]
           + h11 * h * dx[1:, None])
    return np.concatenate([out.reshape(-1), x[-1:]])


def min_speed_exact(t: np.ndarray, v: np.ndarray, a: np.ndarray, u: np.ndarray,
                    tau: float) -> float:
    """The smallest speed over the log, inside every interval too: the logged speeds and, with
    the command u held over [t_i, t_i+1], each interval's interior minimum
    (:func:`stopping.interior_speed_min`)."""
    t, v, a, u = (np.asarray(x, float) for x in (t, v, a, u))
    if len(t) < 2:
        return float(np.min(v))
    inside = interior_speed_min(v[:-1], a[:-1], u[:-1], np.diff(t), tau)
    return float(min(np.min(v), np.min(inside)))


def safety_checks(scenario: Scenario, t: np.ndarray, ego: np.ndarray, nv: np.ndarray,
                  u_a: np.ndarray) -> dict:
    """Safety measures of a closed-loop run from its dense logs alone (none of the controller's
    own flags or plans is used):

    * ``collision``: the two rectangles (L x W) overlap at some instant of the refined log;
    * ``lane_band_intrusion``: the ego's body is in the NV's lane (l > l_in) while the bumpers
      overlap longitudinally (|s_e - s_n| < L), at some refined instant (a near miss at least);
    * ``ramp_overrun``: the ego's front passes the end of the acceleration lane while its body is
      not fully in the main lane (l < l_clear); ``overrun_speed_m_s`` its speed when it first does;
    * ``reversed``: the ego's speed goes below 0 (exactly, inside each log interval, see
      :func:`min_speed_exact`), with tolerance ``1e-6`` m/s; ``min_speed_m_s``;
    * ``min_gap_m``: smallest bumper gap |s_e - s_n| - L while l > l_in (None if never);
      ``min_time_headway_s``: that gap divided by the follower's speed (the rear car), smallest
      over the same instants (inf when the follower stands still with a positive gap).
    """
    veh, road = scenario.vehicle, scenario.road
    l_in, l_clear = lane_thresholds(veh, road)
    L = veh.length_m
    n = SAFETY_REFINE
    se = _hermite(t, ego[:, 0], ego[:, 1], n)
    le = _hermite(t, ego[:, 3], ego[:, 4], n)
    ve = _hermite(t, ego[:, 1], ego[:, 2], n)
    sn = _hermite(t, nv[:, 0], nv[:, 1], n)
    vn = _hermite(t, nv[:, 1], nv[:, 2], n)
    ln = float(road.nv_lane)
    ds = se - sn
    lon = np.abs(ds) < L
    band = le > l_in
    over = (se + 0.5 * L > road.ramp_end_m) & (le < l_clear)
    over_speed = float(ve[np.argmax(over)]) if np.any(over) else None
    vmin = min_speed_exact(t, ego[:, 1], ego[:, 2], u_a, veh.tau_s)
    gap, hw = None, None
    if np.any(band):
        g = np.abs(ds[band]) - L
        follower_v = np.where(ds[band] >= 0, vn[band], ve[band])
        gap = float(g.min())
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(follower_v > 1e-6, g / np.maximum(follower_v, 1e-6),
                         np.where(g > 0, np.inf, -np.inf))
        hw = float(h.min())
    return {"collision": bool(np.any(collides(se, le, sn, ln, veh, road))),
            "lane_band_intrusion": bool(np.any(band & lon)),
            "ramp_overrun": bool(np.any(over)),
            "overrun_speed_m_s": over_speed,
            "reversed": bool(vmin < -1e-6),
            "min_speed_m_s": vmin,
            "min_gap_m": gap,
            "min_time_headway_s": hw}
