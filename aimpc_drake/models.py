"""Vehicle models (paper Section II-B) and their exact zero-order-hold discretisation.

Ego state x = [s, v, a, l, r_l], input u = [u_a, u_l]; NV state x = [s, v, a], input u.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.common.containers import namedview
from scipy.linalg import expm

from .params import VehicleParams

EGO_STATE_NAMES = ("s", "v", "a", "l", "r_l")
EGO_INPUT_NAMES = ("u_a", "u_l")
NV_STATE_NAMES = ("s", "v", "a")
NV_INPUT_NAMES = ("u",)

#: Named views (Drake's ``namedview``) of the plants' state vectors and commands:
#: ``EgoState(x).v`` reads x[1]; ``EgoState(x).l = 1.0`` writes through to x.
EgoState = namedview("EgoState", EGO_STATE_NAMES)
EgoCommand = namedview("EgoCommand", EGO_INPUT_NAMES)
NvState = namedview("NvState", NV_STATE_NAMES)


def ego_continuous(p: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the ego (Dollar et al.'s decoupled model)."""
    tau, wn, zeta, K = p.tau_s, p.omega_n_rad_s, p.zeta, p.K
    A = np.array([
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 0, -1 / tau, 0, 0],
        [0, 0, 0, 0, 1],
        [0, 0, 0, -wn**2, -2 * zeta * wn],
    ], dtype=float)
    B = np.array([
        [0, 0],
        [0, 0],
        [1 / tau, 0],
        [0, 0],
        [0, K * wn**2],
    ], dtype=float)
    return A, B


def ego_lagged_continuous(p: VehicleParams, lag_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The ego with a first-order actuator lag ``lag_s`` [s] in front of u_a: state
    [s, v, a, l, r_l, w], w' = (u_a - w) / lag_s, and w drives a in place of u_a."""
    A5, B5 = ego_continuous(p)
    A = np.zeros((6, 6))
    A[:5, :5] = A5
    A[:5, 5] = B5[:, 0]
    A[5, 5] = -1.0 / lag_s
    B = np.zeros((6, 2))
    B[:5, 1] = B5[:, 1]
    B[5, 0] = 1.0 / lag_s
    return A, B


def nv_continuous(p: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the NV: longitudinal triple integrator with lag tau."""
    tau = p.tau_s
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], dtype=float)
    B = np.array([[0], [0], [1 / tau]], dtype=float)
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation via the matrix exponential of [[A, B], [0, 0]]."""
    if not dt > 0:
        raise ValueError(f"dt = {dt!r} must be > 0")
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class DiscreteModels:
    """Discrete ego and NV models at sampling time dt."""

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    Ad_nv: np.ndarray
    Bd_nv: np.ndarray

    @staticmethod
    def build(p: VehicleParams, dt: float) -> "DiscreteModels":
        Ad, Bd = zoh(*ego_continuous(p), dt)
        Ad_nv, Bd_nv = zoh(*nv_continuous(p), dt)
        return DiscreteModels(dt, Ad, Bd, Ad_nv, Bd_nv)


def accel_lag_factor(p: VehicleParams, dt: float) -> float:
    """e = exp(-dt/tau): a(i+1) = e a(i) + (1 - e) u(i) under a held command."""
    return float(np.exp(-dt / p.tau_s))


@lru_cache(maxsize=16)
def _lateral_step(p: VehicleParams, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The lateral model's exact step of length h: (Ad (2, 2), Bd (2,)), read-only."""
    A, B = ego_continuous(p)
    Ad, Bd = zoh(A[3:5, 3:5], B[3:5, 1:2], h)
    Bd = Bd[:, 0].copy()
    Ad.setflags(write=False)
    Bd.setflags(write=False)
    return Ad, Bd


def lateral_state(p: VehicleParams, l0: float, r0: float, cmd: float, h: float
                  ) -> tuple[float, float]:
    """The ego's lateral state (l, r_l) at t = h under a held lane command ``cmd`` from
    (l0, r0) (one exact ZOH step)."""
    Ad, Bd = _lateral_step(p, float(h))
    x = Ad @ np.array([l0, r0], float) + Bd * cmd
    return float(x[0]), float(x[1])


def lateral_path(p: VehicleParams, l0: float, r0: float, cmd: float, h: float,
                 n: int) -> np.ndarray:
    """The ego's lateral position l at t = h, 2h, ..., nh under a held lane command ``cmd``
    from (l0, r0) (exact ZOH steps), shape (n,): the one lateral roll-out of a held command
    (the safe stop's lateral peak, the ramp-end clearance test)."""
    Ad, Bd = _lateral_step(p, float(h))
    x = np.array([l0, r0], float)
    out = np.empty(int(n))
    for i in range(int(n)):
        x = Ad @ x + Bd * cmd
        out[i] = x[0]
    return out
