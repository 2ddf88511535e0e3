"""An NV that follows a recorded trajectory (CSV ``t,s,v,a``, the format ``aimpc impute`` reads)
and does not react to the ego.

Simulation time 0 is the file's first row; positions are shifted so that the recording starts
where the NV starts (NV 1's ``offset_m`` still places it), and the NV starts with the first
row's speed and acceleration (:func:`replay_initial_state`).  Every ``nv_driver.period_s`` the
command is the exact zero-order-hold input that makes the plant's first-order acceleration lag
reach the recorded acceleration at the end of the period, plus a drift correction
``k_s (s_rec - s) + k_v (v_rec - v)``.  After the last row the NV holds the last recorded speed
(status ``replay_end``).  Behind another NV (K NVs, ``leader_state``) the command is never
above IDM's behind that NV (``nv_driver.idm_*``, desired speed the recorded one): a recording
does not drive into the car ahead.  Ports: see :mod:`aimpc_drake.systems._nv_driver`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.containers import namedview

from ..params import NvDriverParams, RoadParams, Scenario, VehicleParams
from ._nv_driver import NV_STATUS_REPLAY, NV_STATUS_REPLAY_END, RuleDriver
from .nv_idm import clip_command, idm_acceleration

_COLUMNS = ("t", "s", "v", "a")
#: Named view of the replay driver's own discrete state (``extra``).
ReplayMemory = namedview("ReplayMemory", ("initialised", "shift_m"))


@dataclass(frozen=True)
class Recording:
    """A recorded NV trajectory: times [s] from 0, positions [m], speeds [m/s], accel [m/s^2]."""

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def at(self, t: float) -> tuple[float, float, float, bool]:
        """(s, v, a, inside) at time ``t`` (linear interpolation; constant speed after the end)."""
        if t <= self.t[-1]:
            return (float(np.interp(t, self.t, self.s)), float(np.interp(t, self.t, self.v)),
                    float(np.interp(t, self.t, self.a)), True)
        dt = t - float(self.t[-1])
        return float(self.s[-1] + self.v[-1] * dt), float(self.v[-1]), 0.0, False


def read_recording(path: str | Path) -> Recording:
    """Read ``t,s,v,a`` (extra columns ignored); ``ValueError`` naming the row for bad data."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig") if path.is_file() else None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"replay CSV {path}: cannot read as UTF-8 text: {exc}") from None
    if text is None:
        raise ValueError(f"replay CSV {str(path)[:200]}: not a readable regular file")
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    header = [h.strip() for h in rows[0]] if rows else []
    missing = [c for c in _COLUMNS if c not in header]
    if missing:
        raise ValueError(f"replay CSV {path}: missing column(s) {', '.join(missing)} "
                         f"(expected t,s,v,a)")
    idx = [header.index(c) for c in _COLUMNS]
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"replay CSV {path}: row {lineno} has {len(row)} fields, header "
                             f"has {len(header)}")
        try:
            vals = [float(row[i]) for i in idx]
        except ValueError:
            raise ValueError(f"replay CSV {path}: row {lineno}: not a number") from None
        if not all(math.isfinite(x) and abs(x) <= 1e6 for x in vals):
            raise ValueError(f"replay CSV {path}: row {lineno}: values must be finite, |x| <= 1e6")
        data.append(vals)
    if len(data) < 2:
        raise ValueError(f"replay CSV {path}: needs at least 2 rows, got {len(data)}")
    arr = np.array(data)
    if np.any(np.diff(arr[:, 0]) <= 0):
        i = int(np.argmax(np.diff(arr[:, 0]) <= 0))
        raise ValueError(f"replay CSV {path}: t must be strictly increasing (row {i + 3})")
    if np.any(arr[:, 2] < -0.5):
        i = int(np.argmax(arr[:, 2] < -0.5))
        raise ValueError(f"replay CSV {path}: row {i + 2}: v = {arr[i, 2]:g} m/s is negative")
    return Recording(arr[:, 0] - arr[0, 0], arr[:, 1], arr[:, 2], arr[:, 3])


def replay_initial_state(scenario: Scenario, nv: int = 0) -> np.ndarray:
    """NV ``nv``'s initial [s, v, a] for ``replay``: the scenario's position, the first row's
    v, a."""
    rec = read_recording(scenario.nv_driver.replay_csv)
    ini = scenario.initial
    return np.array([ini.ego_s0_m + scenario.nvs[nv].offset_m, rec.v[0], rec.a[0]])


class NvReplayDriver(RuleDriver):
    """Non-reactive NV that tracks ``nv_driver.replay_csv``.

    Args:
        vehicle: the NV's model (``tau_s``); road: the road; nv_driver: ``replay_csv``,
            ``replay_k_s``, ``replay_k_v``, ``period_s``; recording: the trajectory (None: read
            ``nv_driver.replay_csv``); name: the system's name.
        From a Scenario: :meth:`from_scenario`.

    Discrete state ``extra`` (named by ``ReplayMemory``): [initialised 0/1, position shift
    s_nv(t1) - s_rec(t1) [m]].
    """

    def __init__(self, vehicle: VehicleParams, road: RoadParams, nv_driver: NvDriverParams,
                 recording: Recording | None = None, *, leader: bool = False,
                 name: str | None = None) -> None:
        self._rec = recording or read_recording(nv_driver.replay_csv)
        super().__init__(vehicle, road, nv_driver.period_s, NV_STATUS_REPLAY, leader=leader,
                         name=name)
        self._p = nv_driver
        self._k_s, self._k_v = nv_driver.replay_k_s, nv_driver.replay_k_v
        self._decay = math.exp(-self._period / vehicle.tau_s)

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv: int = 0, **kwargs) -> "NvReplayDriver":
        """The replay driver of NV ``nv`` of a Scenario: ``vehicle``, ``road`` and
        ``nv_driver`` (every replayed NV plays the one recording from its own start), and a
        ``leader_state`` input if it follows another NV."""
        kwargs.setdefault("name", f"nv_driver_{nv + 1}")
        kwargs.setdefault("leader", scenario.nv_leaders()[nv] >= 0)
        return cls(scenario.vehicle, scenario.road, scenario.nv_driver, **kwargs)

    @property
    def recording(self) -> Recording:
        return self._rec

    def _extra_size(self) -> int:
        return 2

    def command(self, t, x_nv, ego, extra):
        mem = ReplayMemory(extra)  # aliases ``extra``: writes go to the discrete state
        if mem.initialised == 0.0:
            mem.initialised, mem.shift_m = 1.0, float(x_nv[0]) - self._rec.at(t)[0]
        s_rec, v_rec, _, inside = self._rec.at(t)
        a_next = self._rec.at(t + self._period)[2]
        # Exact ZOH input for a(t + h) = a_next under a' = (u - a) / tau, then drift correction.
        u = (a_next - self._decay * float(x_nv[2])) / (1.0 - self._decay)
        u += self._k_s * (s_rec + mem.shift_m - float(x_nv[0])) + self._k_v * (v_rec - float(x_nv[1]))
        if self._leader is not None:  # behind another NV: never faster than IDM behind it
            v = float(x_nv[1])
            u = min(u, clip_command(idm_acceleration(
                v, max(v_rec, v, 1.0), float(self._leader[0] - x_nv[0] - self._vehicle.length_m),
                v - float(self._leader[1]), self._p), v, self._vehicle))
        return u, NV_STATUS_REPLAY if inside else NV_STATUS_REPLAY_END, False
