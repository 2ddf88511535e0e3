"""Parameters and scenarios: frozen, validated dataclasses, loaded from YAML.

Every value the paper gives is used as given (Table "Model parameters", Table "Simulation
parameters", the scenario tables).  Every value the paper leaves open is chosen ONCE here, with its
unit and a one-line reason in the field's docstring comment; ``docs/parameters.md`` lists them.

Units: metres, seconds, m/s, m/s^2.  Lateral lane position ``l`` is in *lane units* (lane number,
0 = acceleration lane, 1 = right main lane (the NV's), 2 = left main lane), because the paper's
lateral model has gain K = 1 from the integer lane command to ``l``.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import yaml


# The operational envelope: limits on values the paper does not bound, beyond which the models
# or the solvers stop meaning anything (or a run would not finish).  Checked at construction.
MAX_ABS = 1e6            # any number, any unit: no quantity of a highway merge is larger
DT_RANGE_S = (0.01, 10.0)  # sampling time: below 10 ms no MIQP fits a period; above 10 s no plan
ACTUATOR_LAG_MAX_S = 2.0  # ego actuator lag: 5 sampling periods; a slower car follows no plan
TAU_MIN_S = 0.01         # longitudinal lag: below 10 ms the ZOH model is numerically degenerate
OMEGA_MAX_RAD_S = 100.0  # lateral natural frequency: far above any car's (paper: 1.091)
N_MAX = 200              # ego horizon steps: the MIQP grows ~N^2; 200 steps is 80 s at 0.4 s
T_MAX = 50               # NV horizon steps: the QCQP is solved many times a step
TIME_GAP_MAX_S = 3.0     # speed-dependent spacing: 3 s is beyond every highway rule (2 s)
R_MAX = 100              # estimator window samples
DURATION_MAX_S = 3600.0  # one hour of simulated driving
S0_MAX_ABS_M = 1e4       # |ego start| [m]: positions far from 0 lose float precision in the MIQP
OFFSET_MAX_ABS_M = 1000.0  # |NV offset| [m]: beyond any interaction with the ego
RAMP_MAX_M = 1e4         # ramp end at most this far ahead of the ego's start [m]
SIGMA_MAX = 100.0        # obs_noise standard deviation, any state


_repr = reprlib.Repr()
_repr.maxstring = _repr.maxother = 60
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 6
_repr.maxlong = 24


def short_repr(value: Any) -> str:
    """A repr of at most a line, for error messages (a value may be a 20000-element list)."""
    try:
        return _repr.repr(value)
    except Exception:  # noqa: BLE001 - a message must never fail
        return f"<{type(value).__name__}>"


def _key_list(keys) -> str:
    """Keys for an error message, each on the message's one line (a key may be "\\n")."""
    return ", ".join(k if k.isprintable() else short_repr(k) for k in keys)


def _check(cond: bool, name: str, allowed: str, value: Any) -> None:
    if not cond:
        raise ValueError(f"{name} = {short_repr(value)} is out of range: allowed {allowed}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(name: str, value: float) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok:
        try:
            ok = math.isfinite(float(value)) and abs(float(value)) <= MAX_ABS
        except OverflowError:  # an int too large for a float
            ok = False
    _check(ok, name, f"a finite number with |x| <= {MAX_ABS:g}", value)


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle dynamics and geometry (both cars share them)."""

    tau_s: float = 0.275          # longitudinal lag; paper Table "Model parameters"
    omega_n_rad_s: float = 1.091  # lateral natural frequency; paper
    zeta: float = 1.0             # lateral damping ratio; paper
    K: float = 1.0                # lateral gain; paper
    length_m: float = 4.5         # L; open in paper: a mid-size passenger car
    width_m: float = 1.8          # open: a mid-size passenger car
    u_min_m_s2: float = -5.0      # u_a,min; open: firm braking, about 0.5 g
    # Admissibility lines u <= m v + b (engine-map approximation after Dollar et al.); open in
    # the paper.  Line 1: traction/low-gear limit, nearly flat; line 2: power limit, falling
    # with speed.  They cross at 17.4 m/s (3.15 m/s^2).
    m1_1_s: float = -0.02         # [1/s] line 1 slope: traction limit, nearly flat (open)
    b1_m_s2: float = 3.5          # [m/s^2] line 1 at rest: ~0.36 g, a brisk passenger car (open)
    m2_1_s: float = -0.15         # [1/s] line 2 slope: power limit falls with speed (open)
    b2_m_s2: float = 5.76         # [m/s^2] line 2 intercept: crosses line 1 at 17.4 m/s (open)
    v_max_m_s: float = 36.0       # open: above any highway speed in the scenarios

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(f"vehicle.{f.name}", getattr(self, f.name))
        _check(self.tau_s >= TAU_MIN_S, "vehicle.tau_s", f">= {TAU_MIN_S:g} s", self.tau_s)
        _check(0 < self.omega_n_rad_s <= OMEGA_MAX_RAD_S, "vehicle.omega_n_rad_s",
               f"(0, {OMEGA_MAX_RAD_S:g}] rad/s", self.omega_n_rad_s)
        _check(self.zeta > 0, "vehicle.zeta", "> 0", self.zeta)
        _check(self.K > 0, "vehicle.K", "> 0", self.K)
        _check(self.length_m > 0, "vehicle.length_m", "> 0 m", self.length_m)
        _check(self.width_m > 0, "vehicle.width_m", "> 0 m", self.width_m)
        _check(self.u_min_m_s2 < 0, "vehicle.u_min_m_s2", "< 0 m/s^2", self.u_min_m_s2)
        _check(self.v_max_m_s > 0, "vehicle.v_max_m_s", "> 0 m/s", self.v_max_m_s)
        _check(self.b1_m_s2 > 0 and self.b2_m_s2 > 0, "vehicle.b1_m_s2/b2_m_s2",
               "> 0 (the car must be able to accelerate from rest)", (self.b1_m_s2, self.b2_m_s2))
        _check(self.m1_1_s <= 0, "vehicle.m1_1_s", "<= 0 1/s (the limit falls with speed)",
               self.m1_1_s)
        _check(self.m2_1_s <= 0, "vehicle.m2_1_s", "<= 0 1/s (the limit falls with speed)",
               self.m2_1_s)
        # Braking must stay admissible at every speed, or the MIQP is infeasible at speed.
        _check(self.u_max(self.v_max_m_s) > self.u_min_m_s2, "vehicle.v_max_m_s",
               f"a speed at which u_max(v) > u_min = {self.u_min_m_s2} m/s^2", self.v_max_m_s)

    def u_max(self, v: float) -> float:
        """Largest admissible acceleration command at speed ``v`` [m/s^2]."""
        return min(self.m1_1_s * v + self.b1_m_s2, self.m2_1_s * v + self.b2_m_s2)

    def closing_distance(self, dv: float) -> float:
        """Distance [m] a follower closes on a leader that keeps its speed, starting ``dv`` m/s
        faster at a = 0 and braking at u_min (held, with the lag) until the speeds are equal."""
        dv = float(dv)
        if not dv > 0.0:
            return 0.0
        u, tau = self.u_min_m_s2, self.tau_s

        def rel(t: float) -> tuple[float, float]:  # relative speed and distance closed at t
            e = 1.0 - math.exp(-t / tau)
            return dv + u * (t - tau * e), dv * t + 0.5 * u * t * t - u * tau * (t - tau * e)

        lo, hi = 0.0, dv / -u + tau + 1e-9  # rel. speed <= dv + u (t - tau) <= 0 at hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if rel(mid)[0] > 0.0 else (lo, mid)
        return rel(hi)[1]

    def v_admissible_max(self) -> float:
        """Speed above which no positive acceleration is admissible [m/s] (capped at v_max)."""
        roots = [-b / m for m, b in ((self.m1_1_s, self.b1_m_s2), (self.m2_1_s, self.b2_m_s2))
                 if m < 0]
        return min([self.v_max_m_s, *roots])


@dataclass(frozen=True)
class RoadParams:
    """A 2-lane highway with an on-ramp whose acceleration lane ends (paper, Section IV)."""

    lane_width_m: float = 3.7     # open: a standard highway lane
    ramp_end_m: float = 95.0      # open: end of the acceleration lane, measured along s
    ego_lane0: int = 0            # ego starts in the acceleration lane (lane 0)
    nv_lane: int = 1              # the NV drives in the right main lane (paper: "its own lane")
    n_lanes: int = 3              # acceleration lane, right main lane, left main lane

    def __post_init__(self) -> None:
        _finite("road.lane_width_m", self.lane_width_m)
        _finite("road.ramp_end_m", self.ramp_end_m)
        _check(self.lane_width_m > 0, "road.lane_width_m", "> 0 m", self.lane_width_m)
        for name in ("ego_lane0", "nv_lane", "n_lanes"):
            _check(_is_int(getattr(self, name)), f"road.{name}", "an integer",
                   getattr(self, name))
        _check(self.n_lanes == 3, "road.n_lanes", "3 (acceleration, right, left lane)", self.n_lanes)
        _check(self.ego_lane0 == 0, "road.ego_lane0", "0 (the ego starts on the ramp)",
               self.ego_lane0)
        _check(self.nv_lane == 1, "road.nv_lane", "1 (the right main lane)", self.nv_lane)


@dataclass(frozen=True)
class EgoMpcParams:
    """The ego's joint MIQP (paper eq. (1)); weights and references are open in the paper."""

    dt_s: float = 0.4             # paper Table "Simulation parameters"
    N: int = 15                   # ego horizon (6 s); paper
    q_s: float = 0.0              # ego position weight; 0: the merge, not a schedule, decides s
    q_v: float = 1.0              # ego speed-tracking weight [1/(m/s)^2]
    q_a: float = 1.0              # ego acceleration weight (paper's first q_a)
    q_ua: float = 1.0             # ego acceleration-command weight (paper's second q_a)
    q_l: float = 20.0             # lane-tracking weight [1/lane^2]: merging is the goal
    q_dul: float = 2.0            # cost of changing the lane command from the applied one
    v_ref_m_s: float = 16.0       # ego reference speed [m/s]: the main lane's schedule speed
                                  # (57.6 km/h), above every initial speed of the studies
    l_ref: int = 1                # ego reference lane: the right main lane
    terminal_weight: float = 5.0  # J^Terminal = terminal_weight * stage cost at x(N) (open)
    gap_m: float = 3.0            # "gap" in L + gap; open: ~1/4 s at merge speed
    time_gap_s: float = 0.0       # [s] speed-dependent spacing: bumper gap >= gap +
                                  # time_gap x follower speed (the ego when behind, the NV when
                                  # ahead), at the samples. 0 (the paper's spacing): on 59
                                  # random scenarios 0.3/0.6/1.0 s cut aiMPC's merges 100 % ->
                                  # 97/95/92 % and gave 5-7 runs an infeasible step (0 at 0), for
                                  # a 5th-pct. headway 0.23 -> 0.43/0.69/0.92 s; the rows bind on
                                  # the NV behind, which the ego cannot hold back (docs/safety.md)
    max_lane_changes: int = 1     # lane command may change at most once per horizon (deviation)
    solve_time_limit_s: float = 1.0  # [s] per-step MIQP wall-time limit (`aimpc run`, controller)
                                     # unless --time-limit / time_limit_s is given: 2.5 periods,
                                     # ~35x the slowest bnb step's CPU time in the envelope
                                     # study (28.8 ms, docs/performance.md); at the limit the
                                     # best admissible incumbent is applied, else the ladder
    ramp_stop_margin_m: float = 1.0  # [m] the ego's planned way out (a stop) ends this
                                     # far before the ramp end at the latest: 1 m on top of the
                                     # rows' own over-estimate of the stopping distance (<= 6 m)
    way_out_steps: int = 1        # predicted steps k = 1..this that carry the ramp-end way-out
                                  # rows; 1 is what the guarantee needs (the next state is the
                                  # one realised) and keeps more merges than N (docs/robustness)
    actuator_lag_s: float = 0.0   # [s] the first-order actuator lag the controller assumes in
                                  # front of the ego's u_a (sim.ego_actuator_lag_s is the car's):
                                  # its stops, ramp-end rows and standstill command then hold
                                  # for that car (docs/safety.md, section 1b); 0: the MPC's model
    entry_response_s: float = 0.4  # [s] the entry rows assume a target-lane NV keeps its
                                   # largest command this long after the ego's body starts
                                   # entering its lane in front of it, then brakes at u_min:
                                   # one period, the response time of the safe stop's
                                   # follower test (docs/safety.md, section 6)
    entry_periods: int = 0        # plan periods p = 0..min(this, N)-1 that carry the entry
                                  # rows (docs/safety.md, section 6); 0: off. On, they cost
                                  # aiMPC and CV merges in the K > 1 study (section 7); with 2
                                  # instead of all 15, scenario 11 (CV) steers towards the lane
                                  # on an unchecked plan, is refused a period later and stops
    band_guard: bool = False      # on: the ego's body commits to the target lane's band ahead
                                  # of a follower that cannot absorb its braking only with the
                                  # commit to the merge available, and then holds it
                                  # (docs/safety.md, section 6, "The band guard"); off: the
                                  # studies in docs/ are computed without it except where a
                                  # table says "with the band guard"
    soft_gap_fallback: bool = False  # after a proven-infeasible MIQP, re-solve with the gap of
                                     # the next 3 steps shrunk, before the safe stop; off: it
                                     # trades bumper gap for comfort, and the safe stop keeps the
                                     # full gap (docs/robustness.md)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("soft_gap_fallback", "band_guard"):
                _check(isinstance(getattr(self, f.name), bool), f"ego_mpc.{f.name}",
                       "true or false", getattr(self, f.name))
                continue
            _finite(f"ego_mpc.{f.name}", getattr(self, f.name))
        _check(DT_RANGE_S[0] <= self.dt_s <= DT_RANGE_S[1], "ego_mpc.dt_s",
               f"[{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}] s", self.dt_s)
        _check(_is_int(self.N) and 1 <= self.N <= N_MAX, "ego_mpc.N",
               f"integer in [1, {N_MAX}]", self.N)
        for name in ("q_s", "q_v", "q_a", "q_ua", "q_l", "q_dul", "terminal_weight", "gap_m",
                     "time_gap_s", "ramp_stop_margin_m", "entry_response_s"):
            _check(getattr(self, name) >= 0, f"ego_mpc.{name}", ">= 0", getattr(self, name))
        _check(self.time_gap_s <= TIME_GAP_MAX_S, "ego_mpc.time_gap_s",
               f"<= {TIME_GAP_MAX_S:g} s", self.time_gap_s)
        _check(self.solve_time_limit_s > 0, "ego_mpc.solve_time_limit_s", "> 0 s",
               self.solve_time_limit_s)
        _check(self.q_ua > 0, "ego_mpc.q_ua", "> 0 (keeps the QP strictly convex in u)", self.q_ua)
        _check(self.v_ref_m_s >= 0, "ego_mpc.v_ref_m_s", ">= 0 m/s", self.v_ref_m_s)
        _check(_is_int(self.l_ref) and self.l_ref in (0, 1), "ego_mpc.l_ref", "0 or 1",
               self.l_ref)
        _check(self.actuator_lag_s == 0.0 or TAU_MIN_S <= self.actuator_lag_s
               <= ACTUATOR_LAG_MAX_S, "ego_mpc.actuator_lag_s",
               f"0 or in [{TAU_MIN_S:g}, {ACTUATOR_LAG_MAX_S:g}] s", self.actuator_lag_s)
        _check(_is_int(self.entry_periods) and self.entry_periods >= 0,
               "ego_mpc.entry_periods", "integer >= 0 (0: off)", self.entry_periods)
        _check(_is_int(self.way_out_steps) and 1 <= self.way_out_steps <= self.N,
               "ego_mpc.way_out_steps", f"integer in [1, N = {self.N}]", self.way_out_steps)
        _check(_is_int(self.max_lane_changes) and self.max_lane_changes == 1,
               "ego_mpc.max_lane_changes", "1", self.max_lane_changes)


@dataclass(frozen=True)
class NvMpcParams:
    """The NVs' own QCQP MPC (paper Section II-E), shared by every NV; each NV's true weights
    and reference speed are its own (:class:`NvSpec`)."""

    dt_s: float = 0.4             # paper
    T: int = 3                    # NV horizon (1.2 s); paper
    ellipse_a_m: float = 12.0     # semi-major axis a [m]: L + gap + 4.5 m (0.75 s at 16 m/s),
                                  # beyond the ego's planned gap, so a close cut-in makes the NV react
    ellipse_b_lanes: float = 0.8  # semi-minor axis b in lane units; open: < 1 so a car in the
                                  # next lane (|dl| = 1) is outside, > 0.5 so a straddler is inside
    ego_slack_weight: float = 1e4  # soft keep-out penalty, only used if the hard QCQP fails;
                                   # also the exact L1 penalty of the leader-following rows
    follow_gap_m: float = 3.0     # [m] a follower NV keeps its centre L + this behind its
                                  # leader's projection: the ego's own gap_m,
                                  # so the joint MIQP predicts the same rule
    follow_safe: bool = True      # a follower NV also keeps, hard, the distance from which it
                                  # can stop behind its leader if that brakes at u_min from now
                                  # on (RSS, with the lag; aimpc_drake/following.py); off: the
                                  # spacing rows alone, which let followers rear-end

    def __post_init__(self) -> None:
        _finite("nv_mpc.dt_s", self.dt_s)
        _check(DT_RANGE_S[0] <= self.dt_s <= DT_RANGE_S[1], "nv_mpc.dt_s",
               f"[{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}] s", self.dt_s)
        _check(_is_int(self.T) and 1 <= self.T <= T_MAX, "nv_mpc.T",
               f"integer in [1, {T_MAX}]", self.T)
        _finite("nv_mpc.ellipse_a_m", self.ellipse_a_m)
        _finite("nv_mpc.ellipse_b_lanes", self.ellipse_b_lanes)
        _check(self.ellipse_a_m > 0, "nv_mpc.ellipse_a_m", "> 0 m", self.ellipse_a_m)
        _check(0.5 < self.ellipse_b_lanes < 1.0, "nv_mpc.ellipse_b_lanes", "(0.5, 1.0) lanes",
               self.ellipse_b_lanes)
        _finite("nv_mpc.ego_slack_weight", self.ego_slack_weight)
        _check(self.ego_slack_weight > 0, "nv_mpc.ego_slack_weight", "> 0",
               self.ego_slack_weight)
        _finite("nv_mpc.follow_gap_m", self.follow_gap_m)
        _check(self.follow_gap_m >= 0, "nv_mpc.follow_gap_m", ">= 0 m", self.follow_gap_m)
        _check(isinstance(self.follow_safe, bool), "nv_mpc.follow_safe", "true or false",
               self.follow_safe)


@dataclass(frozen=True)
class EstimatorParams:
    """Online imputation of the NV's weights (paper Section III)."""

    r: int = 3                    # observation window (1.2 s); paper
    alpha0: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)  # initial estimate; paper Figs.
    # Inverse problem: "window" = the paper's (KKT residuals of one open-loop problem over the
    # window, the NV's keep-out included); "receding" = each observed command is the first input
    # of the NV's horizon-T MPC from that step's state (docs/imputation.md; exact for the
    # simulated NV, about 30 ms more per update here, so an option, not the default).
    fit: str = "window"           # the paper's window fit; "receding" is exact, ~30 ms more/update
    # What a window whose best fit leaves a high residual (imputation.RESIDUAL_FLAG, the data
    # are not explained by the fit problem) does to the estimate: "keep" it (the paper: no
    # such test), "hold" the previous estimate, or "discount" (move a fraction
    # ``discount`` of the way).  Chosen on the attribution study (docs/imputation.md).
    high_residual: str = "keep"   # high-residual windows: keep the fit (open; chosen on the attribution study)
    discount: float = 0.25        # fraction of the step taken on a high-residual window (open)
    # Tracking an NV that changes its nature (params.NvSwitch; not in the paper): a shorter
    # window (r = 2, the fewest steps that fix the two free weights) forgets sooner; so do
    # discounted residuals; a detector restarts the window at a jump (docs/switching.md).
    forgetting: float = 1.0       # residual weight lambda^j of the step j steps before the
                                  # newest; 1: the paper's equal weights. < 1 lets a long
                                  # (noise-robust) window forget a change in ~1/(1 - lambda) steps
    change: str = "off"           # change detector: off (the paper), restart (a jump empties
                                  # the window; the estimate is held until r + 1 samples) or
                                  # shrink (it refits from 2 post-jump steps, growing back to r)
    change_threshold_m_s2: float = 0.5  # [m/s^2] a jump: the newest command differs from the
                                        # estimate's prediction by more than this (10 % of the
                                        # braking range) and by change_ratio x the last difference
    change_ratio: float = 3.0     # a jump, not a lasting misfit: over this x the previous
                                  # step's difference. On 30 non-switching random scenarios
                                  # alarms in 2.5 % (window fit) / 0.5 % (receding) of steps;
                                  # the threshold alone: 15 % / 2 % (switching_study --calibrate)
    # What a degenerate window (several weights fit it alike) does to the estimate: "hold" the
    # previous estimate (no new estimate without a unique fit), or take the weights "nearest"
    # the previous estimate among those that reproduce the window's commands as well as the
    # fit (receding fit: its tie set, RecedingFit.nearest): the estimate keeps what the data
    # cannot decide and changes what they contradict (docs/switching.md)
    degenerate: str = "hold"      # degenerate windows: hold the estimate, or nearest that fits

    def __post_init__(self) -> None:
        _check(_is_int(self.r) and 1 <= self.r <= R_MAX, "estimator.r",
               f"integer in [1, {R_MAX}]", self.r)
        _finite("estimator.forgetting", self.forgetting)
        _check(0.0 < self.forgetting <= 1.0, "estimator.forgetting", "(0, 1]", self.forgetting)
        _check(self.change in ("off", "restart", "shrink"), "estimator.change",
               "'off', 'restart' or 'shrink'", self.change)
        _finite("estimator.change_threshold_m_s2", self.change_threshold_m_s2)
        _check(self.change_threshold_m_s2 > 0, "estimator.change_threshold_m_s2", "> 0 m/s^2",
               self.change_threshold_m_s2)
        _finite("estimator.change_ratio", self.change_ratio)
        _check(self.change_ratio >= 1, "estimator.change_ratio", ">= 1", self.change_ratio)
        _check(self.fit in ("window", "receding"), "estimator.fit", "'window' or 'receding'",
               self.fit)
        _check(self.degenerate in ("hold", "nearest"), "estimator.degenerate",
               "'hold' or 'nearest'", self.degenerate)
        _check(self.degenerate == "hold" or self.fit == "receding", "estimator.degenerate",
               "'hold' unless fit: receding (the equivalent set is the receding model's)",
               self.degenerate)
        _check(self.change == "off" or self.r >= 2, "estimator.r",
               ">= 2 with a change detector (it refits from 2 steps)", self.r)
        _check(self.high_residual in ("keep", "hold", "discount"), "estimator.high_residual",
               "'keep', 'hold' or 'discount'", self.high_residual)
        _finite("estimator.discount", self.discount)
        _check(0.0 <= self.discount <= 1.0, "estimator.discount", "[0, 1]", self.discount)
        _check(isinstance(self.alpha0, (tuple, list)) and len(self.alpha0) == 3
               and all(isinstance(a, (int, float)) and not isinstance(a, bool)
                       and math.isfinite(a) and a >= 0 for a in self.alpha0)
               and abs(sum(self.alpha0) - 1) <= 1e-6, "estimator.alpha0",
               "three weights >= 0 summing to 1", self.alpha0)


@dataclass(frozen=True)
class InitialState:
    """The ego's initial conditions (the paper gives only the speeds); each NV's are its own
    (:class:`NvSpec`)."""

    ego_v0_m_s: float = 10.0      # [m/s] the paper's studies start the ego at 10-11 m/s
    ego_s0_m: float = 0.0         # [m] the origin of s

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(f"initial.{f.name}", getattr(self, f.name))
        _check(abs(self.ego_s0_m) <= S0_MAX_ABS_M, "initial.ego_s0_m",
               f"[-{S0_MAX_ABS_M:g}, {S0_MAX_ABS_M:g}] m", self.ego_s0_m)
        _check(self.ego_v0_m_s >= 0, "initial.ego_v0_m_s", ">= 0 m/s", self.ego_v0_m_s)


#: Neighbouring vehicles a scenario may hold (``nvs:``): 1..4 is the studied range, 6 is
#: accepted (the joint MIQP grows ~K, the branch-and-bound's slots K + 1).
NV_COUNT_RANGE = (1, 6)
NV_LANES = (1, 2)  # main lanes: 1 = right (the ego merges into it), 2 = left (never entered)
#: NV 1's fields in the single-NV spelling of scenario files, sweep dimensions and
#: :meth:`Scenario.replace` ((section, key) -> :class:`NvSpec` field). NV 1 is stored once,
#: in ``Scenario.nvs[0]``; these names only read and write it.
NV1_ALIASES = {("initial", "nv_offset_m"): "offset_m", ("initial", "nv_v0_m_s"): "v0_m_s",
               ("nv_mpc", "q"): "q", ("nv_mpc", "v_ref_m_s"): "v_ref_m_s"}


#: What can set off an NV's switch (``NvSwitch.trigger``).
SWITCH_TRIGGERS = ("time", "ego_crosses_line", "gap_below")
#: Driver models an NV may switch to, per model it starts as (qcqp -> idm/aggressive, idm ->
#: aggressive): the rule drivers only; a replayed recording has no nature to change.
SWITCH_MODELS = {"qcqp": ("idm", "aggressive"), "idm": ("aggressive",), "aggressive": ()}
#: ``nv_driver`` keys a switch may change (the rule drivers' behaviour, not their period).
SWITCH_DRIVER_KEYS = ("idm_a_m_s2", "idm_b_m_s2", "idm_T_s", "idm_s0_m", "idm_delta",
                      "aggr_range_m", "aggr_dv_m_s", "aggr_commit_lanes")


@dataclass(frozen=True)
class NvSwitch:
    """An NV whose nature changes once during the run (``nvs[i].switch``, ``nv_switch``; not in
    the paper).  From the first driver update at which the trigger holds, the NV drives with
    the new weights / reference speed / driver parameters / driver model; ``None`` (and ``()``)
    leaves a value as it was.  The trigger is checked by
    :func:`aimpc_drake.policy.switching.switch_due` at each of the NV driver's updates.
    """

    trigger: str = "time"         # time, ego_crosses_line (the ego's body starts to cross the
                                  # lane line, l > l_in) or gap_below (bumper gap to the ego)
    time_s: float = 4.0           # [s] trigger time: the run's middle (8 s), mid-merge
    gap_m: float = 10.0           # [m] trigger gap_below: abs(s_ego - s_nv) - L below this (about
                                  # 0.7 s at 14 m/s, inside the keep-out's 12 m semi-axis)
    q: tuple[float, float, float] | None = None  # new QCQP weights (q_s, q_v, q_a); None: kept
    v_ref_m_s: float | None = None  # [m/s] new reference speed; None: kept (s_ref stays
                                    # continuous at the switch)
    model: str | None = None      # new driver model (SWITCH_MODELS); None: kept
    nv_driver: tuple[tuple[str, float], ...] = ()  # new rule-driver parameters (idm_*, aggr_*)

    def __post_init__(self) -> None:
        _check(self.trigger in SWITCH_TRIGGERS, "switch.trigger", ", ".join(SWITCH_TRIGGERS),
               self.trigger)
        _finite("switch.time_s", self.time_s)
        _check(0 <= self.time_s <= DURATION_MAX_S, "switch.time_s",
               f"[0, {DURATION_MAX_S:g}] s", self.time_s)
        _finite("switch.gap_m", self.gap_m)
        _check(self.gap_m > 0, "switch.gap_m", "> 0 m", self.gap_m)
        if self.q is not None:
            _check(isinstance(self.q, (tuple, list)) and len(self.q) == 3, "switch.q",
                   "three weights (q_s, q_v, q_a)", self.q)
            for w in self.q:
                _finite("switch.q", w)
            _check(all(w >= 0 for w in self.q) and abs(sum(self.q) - 1.0) <= 1e-6, "switch.q",
                   "three weights >= 0 summing to 1", self.q)
        if self.v_ref_m_s is not None:
            _finite("switch.v_ref_m_s", self.v_ref_m_s)
            _check(self.v_ref_m_s >= 0, "switch.v_ref_m_s", ">= 0 m/s", self.v_ref_m_s)
        models = sorted({m for ms in SWITCH_MODELS.values() for m in ms})
        _check(self.model is None or self.model in models, "switch.model",
               ", ".join(models), self.model)
        _check(isinstance(self.nv_driver, tuple)
               and all(isinstance(kv, tuple) and len(kv) == 2 and kv[0] in SWITCH_DRIVER_KEYS
                       for kv in self.nv_driver), "switch.nv_driver",
               f"a mapping of {', '.join(SWITCH_DRIVER_KEYS)}", self.nv_driver)

    @property
    def changes(self) -> bool:
        """Whether the switch changes anything."""
        return (self.q is not None or self.v_ref_m_s is not None or self.model is not None
                or bool(self.nv_driver))

    def driver_after(self, before: "NvDriverParams") -> "NvDriverParams":
        """The ``nv_driver`` section after the switch (model and rule parameters)."""
        kw = dict(self.nv_driver)
        if self.model is not None:
            kw["model"] = self.model
        return dataclasses.replace(before, **kw) if kw else before


@dataclass(frozen=True)
class NvSpec:
    """One neighbouring vehicle (an entry of ``Scenario.nvs``, NV 1 first; the paper has one).

    A scenario file gives the NVs as an ``nvs:`` list, or NV 1 alone in the single-NV spelling
    of :data:`NV1_ALIASES` (``initial.nv_offset_m``, ``initial.nv_v0_m_s``, ``nv_mpc.q``,
    ``nv_mpc.v_ref_m_s``). NVs of one lane are listed front to back: each follows the one
    listed before it in its lane.
    """

    lane: int = 1                 # 1 = right main lane (the ego's target), 2 = left main lane
    offset_m: float = 0.0         # [m] start minus the ego's start; open: side by side (the ambiguous case)
    v0_m_s: float = 12.0          # [m/s] initial speed; the paper's studies start the NV at 10-12 m/s
    q: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)  # true weights (q_s, q_v, q_a) of its QCQP, scenario-specific
    v_ref_m_s: float | None = 16.0  # [m/s] reference speed: the ego's schedule speed, so an NV's nature shows in how it accelerates towards it; None: v0
    switch: NvSwitch | None = None  # the NV's change of nature during the run; None: none
                                    # (NV 1: also spelt nv_switch)
    model: str | None = None      # its driver (NV_MODELS); None: the scenario's nv_driver.model

    def __post_init__(self) -> None:
        _check(self.switch is None or isinstance(self.switch, NvSwitch), "nvs.switch",
               "a switch mapping or null", type(self.switch).__name__)
        _check(_is_int(self.lane) and self.lane in NV_LANES, "nvs.lane",
               "1 (right main lane) or 2 (left main lane)", self.lane)
        _finite("nvs.offset_m", self.offset_m)
        _check(abs(self.offset_m) <= OFFSET_MAX_ABS_M, "nvs.offset_m",
               f"[-{OFFSET_MAX_ABS_M:g}, {OFFSET_MAX_ABS_M:g}] m", self.offset_m)
        _finite("nvs.v0_m_s", self.v0_m_s)
        _check(self.v0_m_s >= 0, "nvs.v0_m_s", ">= 0 m/s", self.v0_m_s)
        _check(isinstance(self.q, (tuple, list)) and len(self.q) == 3, "nvs.q",
               "three weights (q_s, q_v, q_a)", self.q)
        for w in self.q:
            _finite("nvs.q", w)
        _check(all(w >= 0 for w in self.q), "nvs.q", "each weight >= 0", self.q)
        _check(abs(sum(self.q) - 1.0) <= 1e-6, "nvs.q", "weights summing to 1", self.q)
        if self.v_ref_m_s is not None:
            _finite("nvs.v_ref_m_s", self.v_ref_m_s)
            _check(self.v_ref_m_s >= 0, "nvs.v_ref_m_s", ">= 0 m/s", self.v_ref_m_s)
        _check(self.model is None or (isinstance(self.model, str) and self.model in NV_MODELS),
               "nvs.model", ", ".join(NV_MODELS) + " (or none: nv_driver.model)", self.model)

    @property
    def v_ref(self) -> float:
        """The reference speed: given, or the initial speed."""
        return self.v0_m_s if self.v_ref_m_s is None else float(self.v_ref_m_s)


@dataclass(frozen=True)
class SimParams:
    duration_s: float = 8.0       # paper Table "Simulation parameters"
    exact_plants: bool = True     # plants move by the exact flow of their linear model under
                                  # the held command (no integrator, systems/linear_plant.py):
                                  # the plant is the MPC's ZOH model to round-off, and a closed
                                  # loop costs ~40 % less; False integrates xdot = Ax + Bu
                                  # (the paper's continuous plant) at integrator_accuracy
    integrator_accuracy: float = 1e-7  # Simulator's target accuracy for continuous states (the
                                       # plants with exact_plants = False, a composer's own
                                       # continuous systems): at Drake's default a plan that
                                       # brakes to v = 0 at a sample is realised as
                                       # v = -2e-6 m/s; at 1e-7 the plant follows it to ~2e-9
    ego_actuator_lag_s: float = 0.0  # [s] a first-order lag in front of the ego plant's u_a
                                     # (the car is not the MPC's model); 0: the model itself
                                     # (the MPC knows no such lag)

    def __post_init__(self) -> None:
        _finite("sim.duration_s", self.duration_s)
        _finite("sim.ego_actuator_lag_s", self.ego_actuator_lag_s)
        _check(self.ego_actuator_lag_s == 0.0 or self.ego_actuator_lag_s >= TAU_MIN_S,
               "sim.ego_actuator_lag_s", f"0 or >= {TAU_MIN_S:g} s", self.ego_actuator_lag_s)
        _check(self.ego_actuator_lag_s <= ACTUATOR_LAG_MAX_S, "sim.ego_actuator_lag_s",
               f"<= {ACTUATOR_LAG_MAX_S:g} s", self.ego_actuator_lag_s)
        _check(0 < self.duration_s <= DURATION_MAX_S, "sim.duration_s",
               f"(0, {DURATION_MAX_S:g}] s", self.duration_s)
        _check(isinstance(self.exact_plants, bool), "sim.exact_plants", "true or false",
               self.exact_plants)
        _finite("sim.integrator_accuracy", self.integrator_accuracy)
        _check(1e-12 <= self.integrator_accuracy <= 1e-1, "sim.integrator_accuracy",
               "[1e-12, 0.1]", self.integrator_accuracy)


#: NV driver models selectable by ``nv_driver.model`` (``--nv-model``): ``qcqp`` is the
#: paper's NV (the MPC the ego assumes); the others are drivers the ego did not model.
NV_MODELS = ("qcqp", "idm", "aggressive", "replay")
NV_PERIOD_RANGE_S = (0.01, 1.0)  # rule drivers' update period: a human reacts in 0.1-1 s


@dataclass(frozen=True)
class NvDriverParams:
    """Which driver moves the NV, and the parameters of the rule-based ones.

    ``qcqp`` uses ``nv_mpc``; ``idm`` (Treiber, Hennecke & Helbing 2000) follows the ego once
    the ego's body is in the NV's lane ahead of it, else cruises to ``nv_v_ref``; ``aggressive``
    is IDM that also speeds up to deny a cut-in ahead of it; ``replay`` follows the recorded
    trajectory ``replay_csv`` (``t,s,v,a``) and does not react.  Not in the paper.
    """

    model: str = "qcqp"           # qcqp | idm | aggressive | replay (see NV_MODELS)
    period_s: float = 0.1         # [s] update period of idm/aggressive/replay: SUMO's step,
                                  # a human's reaction scale, 4 updates per ego period
    idm_a_m_s2: float = 1.5       # [m/s^2] IDM maximum acceleration a; Treiber's highway value
    idm_b_m_s2: float = 2.0       # [m/s^2] IDM comfortable deceleration b; Treiber's value
    idm_T_s: float = 1.5          # [s] IDM desired time headway T; Treiber's highway value
    idm_s0_m: float = 2.0         # [m] IDM jam distance s0 (bumper to bumper); Treiber's value
    idm_delta: float = 4.0        # IDM acceleration exponent delta; Treiber's value
    aggr_range_m: float = 15.0    # [m] the aggressive NV contests a cut-in whose rear bumper is
                                  # at most this far ahead of its front (about 1 s at 16 m/s)
    aggr_dv_m_s: float = 4.0      # [m/s] it speeds up to at most v_ref + this while contesting
    aggr_commit_lanes: float = 0.1  # [lane] the ego's lateral progress out of the acceleration
                                    # lane (l above this) that the NV reads as a cut-in attempt
    replay_csv: str = ""          # CSV path (t,s,v,a; t uniform from the first row) for replay;
                                  # positions are shifted so row 1 is the NV's start
    replay_k_s: float = 0.5       # [1/s^2] replay tracker position gain (drift correction)
    replay_k_v: float = 1.5       # [1/s] replay tracker speed gain (critically damped with k_s)

    def __post_init__(self) -> None:
        _check(isinstance(self.model, str) and self.model in NV_MODELS, "nv_driver.model",
               ", ".join(NV_MODELS), self.model)
        for f in fields(self):
            if f.name not in ("model", "replay_csv"):
                _finite(f"nv_driver.{f.name}", getattr(self, f.name))
        lo, hi = NV_PERIOD_RANGE_S
        _check(lo <= self.period_s <= hi, "nv_driver.period_s", f"[{lo:g}, {hi:g}] s",
               self.period_s)
        for name in ("idm_a_m_s2", "idm_b_m_s2", "idm_T_s", "idm_delta", "aggr_range_m"):
            _check(getattr(self, name) > 0, f"nv_driver.{name}", "> 0", getattr(self, name))
        for name in ("idm_s0_m", "aggr_dv_m_s", "replay_k_s", "replay_k_v"):
            _check(getattr(self, name) >= 0, f"nv_driver.{name}", ">= 0", getattr(self, name))
        _check(0 < self.aggr_commit_lanes < 1, "nv_driver.aggr_commit_lanes", "(0, 1) lanes",
               self.aggr_commit_lanes)
        _check(isinstance(self.replay_csv, str), "nv_driver.replay_csv", "a file path (string)",
               self.replay_csv)
        if self.model == "replay" and not self.replay_csv:
            raise ValueError("nv_driver.replay_csv is required when nv_driver.model is replay "
                             "(a CSV file t,s,v,a; on the CLI --nv-csv FILE)")


#: NV car-following models SUMO offers in ``aimpc sumo --nv-model``.
SUMO_NV_MODELS = ("krauss", "idm")
SUMO_DURATION_MAX_S = 120.0  # the shipped network's main road (5 km) outlasts 120 s at v_max
#: Largest flow per lane of ``aimpc sumo --flow`` [veh/h]: a Krauss lane (tau 1 s, our car
#: length) carries about 2400 veh/h at 16 m/s; above that SUMO only queues insertions.
SUMO_FLOW_MAX_VEH_H = 2400


@dataclass(frozen=True)
class SumoParams:
    """SUMO co-simulation (``aimpc sumo``): the NV is driven by SUMO, the ego by our controller.

    The NV's vType is SUMO's passenger car with our length and width; with ``idm`` its IDM
    parameters are ``nv_driver.idm_*``.  Its desired speed is ``nv_v_ref``.  Not in the paper.
    """

    step_s: float = 0.1           # [s] SUMO step; 4 per ego period (SUMO's default is 1 s, too
                                  # coarse for a 0.4 s controller)
    seed: int = 42                # SUMO's random seed (Krauss dawdling), fixed: reproducible
    lateral_resolution_m: float = 0.1  # [m] sublane width: the ego's lateral motion is ours to
                                       # 0.1 m, and a straddling ego is the NV's leader
    krauss_sigma: float = 0.5     # Krauss driver imperfection; SUMO's default
    krauss_tau_s: float = 1.0     # [s] Krauss reaction time / desired headway; SUMO's default
    nv_accel_m_s2: float = 2.6    # [m/s^2] NV maximum acceleration (Krauss); SUMO's default
    nv_decel_m_s2: float = 4.5    # [m/s^2] NV comfortable deceleration (Krauss); SUMO's default
    nv_min_gap_m: float = 2.5     # [m] NV standstill gap (Krauss); SUMO's default
    ssm_range_m: float = 100.0    # [m] SSM device detection range; covers every encounter here
    flow_nvs: int = 2             # K target-lane cars the ego observes in SUMO traffic (--flow): the nearest leader and follower, the least that sees both sides of a gap
    flow_warmup_s: float = 60.0   # [s] SUMO runs the flow this long before the ego appears: a car inserted at x = -500 m passes x = +300 m at 16 m/s, so the lanes around the ego hold traffic in steady state
    flow_duration_s: float = 30.0  # [s] default run length in traffic: the ramp is passed in about 8 s; the rest leaves a safe stop time to find a gap
    observe_range_m: float = 150.0  # [m] the ego observes target-lane cars within this distance of its centre: beyond the ego's 6 s horizon reach at the speeds here
    phantom_distance_m: float = 300.0  # [m] an empty slot holds a phantom car this far ahead (behind) of the ego at its speed: past the observation range and the horizon's reach, so it binds no row

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(f"sumo.{f.name}", getattr(self, f.name))
        _check(0.01 <= self.step_s <= 1.0, "sumo.step_s", "[0.01, 1] s", self.step_s)
        _check(_is_int(self.seed) and 0 <= self.seed < 2**31, "sumo.seed",
               "an integer in [0, 2^31)", self.seed)
        _check(0.01 <= self.lateral_resolution_m <= 1.0, "sumo.lateral_resolution_m",
               "[0.01, 1] m", self.lateral_resolution_m)
        _check(0 <= self.krauss_sigma <= 1, "sumo.krauss_sigma", "[0, 1]", self.krauss_sigma)
        for name in ("krauss_tau_s", "nv_accel_m_s2", "nv_decel_m_s2", "ssm_range_m"):
            _check(getattr(self, name) > 0, f"sumo.{name}", "> 0", getattr(self, name))
        _check(self.nv_min_gap_m >= 0, "sumo.nv_min_gap_m", ">= 0 m", self.nv_min_gap_m)
        lo, hi = NV_COUNT_RANGE
        _check(_is_int(self.flow_nvs) and lo <= self.flow_nvs <= hi, "sumo.flow_nvs",
               f"an integer in [{lo}, {hi}]", self.flow_nvs)
        for name in ("flow_warmup_s", "flow_duration_s", "observe_range_m"):
            _check(getattr(self, name) > 0, f"sumo.{name}", "> 0", getattr(self, name))
        _check(self.flow_duration_s <= SUMO_DURATION_MAX_S, "sumo.flow_duration_s",
               f"(0, {SUMO_DURATION_MAX_S:g}] s", self.flow_duration_s)
        _check(self.phantom_distance_m > self.observe_range_m, "sumo.phantom_distance_m",
               f"> sumo.observe_range_m = {self.observe_range_m:g} m", self.phantom_distance_m)


#: Fault kinds (see :mod:`aimpc_drake.faults`).  Solver faults act on the ego's MIQP solve;
#: observation faults on the NV state the ego controller and the estimator see (the plants and the
#: NV's own controller always see the true state).
FAULT_KINDS = (
    "solver_fail",               # the solve raises (RuntimeError)
    "solver_none",               # the solve returns no result object at all (None)
    "solver_garbage",            # the solve claims "optimal" but returns a NaN point
    "solver_timeout",            # time limit reached without an incumbent
    "solver_timeout_incumbent",  # time limit reached with an incumbent (node limit 1)
    "obs_noise",                 # Gaussian noise on the observed NV state (sigma per state)
    "obs_drop",                  # observed NV state replaced by NaN
    "obs_hold",                  # observed NV state replaced by the last delivered one
)


@dataclass(frozen=True)
class FaultSpec:
    """One fault kind: injected at a control step with probability ``rate``, drawn from a
    generator seeded by (``seed``, kind, step index), so a run is reproducible."""

    rate: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _finite("faults.rate", self.rate)
        _check(0.0 <= self.rate <= 1.0, "faults.rate", "[0, 1] (probability per step)",
               self.rate)
        _check(_is_int(self.seed) and self.seed >= 0, "faults.seed", "an integer >= 0",
               self.seed)


@dataclass(frozen=True)
class FaultParams:
    """Fault injection for robustness studies (all off by default).

    Args:
        specs: kind -> :class:`FaultSpec`, kinds from :data:`FAULT_KINDS`.
        obs_noise_sigma: standard deviation of ``obs_noise`` per NV state (s [m], v [m/s],
            a [m/s^2]).
    """

    specs: Mapping[str, FaultSpec] = field(default_factory=dict)
    obs_noise_sigma: tuple[float, float, float] = (0.5, 0.2, 0.2)

    def __post_init__(self) -> None:
        _check(isinstance(self.specs, Mapping), "faults", "a mapping kind -> {rate, seed}",
               self.specs)
        for kind, spec in self.specs.items():
            _check(kind in FAULT_KINDS, "faults", f"kinds {', '.join(FAULT_KINDS)}", kind)
            _check(isinstance(spec, FaultSpec), f"faults.{kind}", "a FaultSpec", spec)
        sig = self.obs_noise_sigma
        _check(isinstance(sig, (tuple, list)) and len(sig) == 3
               and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                       and math.isfinite(x) and 0 <= x <= SIGMA_MAX for x in sig),
               "faults.obs_noise_sigma",
               f"three numbers in [0, {SIGMA_MAX:g}] (s m, v m/s, a m/s^2)", sig)

    def rate(self, kind: str) -> float:
        spec = self.specs.get(kind)
        return 0.0 if spec is None else spec.rate

    @property
    def active(self) -> bool:
        return any(spec.rate > 0 for spec in self.specs.values())


@dataclass(frozen=True)
class ContingencyParams:
    """The ``contingency`` method: one MIQP with a branch per hypothesis on the NV nearest the
    ego (:mod:`aimpc_drake.formulations.contingency`, docs/contingency.md); not in the paper.
    Section ``contingency`` of a scenario file; read only by the ``contingency`` method."""

    shared_steps: int = 3         # [steps] ego inputs (u_a, u_l) the branches share: those applied before
                                  # the NV's answer to a lane change can be measured: the command shows at
                                  # l > 0.1 lane (the aggressive driver's trigger) after 0.49 s, the answer one
                                  # NV period later, at the first sample >= 0.89 s (k = 3 at dt 0.4 s)
    belief: str = "data"          # "data": p(h) from the window's residuals; "fixed": p(h) = prior at every step
    prior: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)  # p(rational, indifferent, contesting) before any data, and the fixed belief
    sigma_a_m_s2: float = 0.3     # [m/s^2] std of the NV's one-step acceleration residual: observation noise plus model error of a right hypothesis
    window: int = 3               # one-step residuals (steps) in the likelihood: the estimator's window r (1.2 s)
    p_min: float = 0.05           # belief floor per hypothesis, then renormalised: none is ever ruled out
    indifferent_tau_s: float = 2.0  # [s] indifferent NV: u = (v_ref - v) / tau, a driver's relaxation time towards its own speed
    contest_dv_m_s: float = 4.0   # [m/s] contesting NV: u_max(v) up to v_ref + this, the aggressive driver's aggr_dv_m_s

    def __post_init__(self) -> None:
        _check(_is_int(self.shared_steps) and self.shared_steps >= 1,
               "contingency.shared_steps", "an integer >= 1 (at most the horizon N)",
               self.shared_steps)
        _check(self.belief in ("data", "fixed"), "contingency.belief", "data or fixed",
               self.belief)
        _check(len(self.prior) == 3 and all(isinstance(x, (int, float)) and x >= 0
                                            for x in self.prior)
               and abs(sum(self.prior) - 1) < 1e-9, "contingency.prior",
               "three probabilities >= 0 summing to 1", self.prior)
        for name in ("sigma_a_m_s2", "p_min", "indifferent_tau_s", "contest_dv_m_s"):
            _finite(f"contingency.{name}", getattr(self, name))
        _check(isinstance(self.sigma_a_m_s2, (int, float)) and self.sigma_a_m_s2 > 0,
               "contingency.sigma_a_m_s2", "> 0 m/s^2", self.sigma_a_m_s2)
        _check(_is_int(self.window) and 1 <= self.window <= R_MAX, "contingency.window",
               f"an integer in [1, {R_MAX}]", self.window)
        _check(isinstance(self.p_min, (int, float)) and 0 < self.p_min < 1 / 3,
               "contingency.p_min", "in (0, 1/3)", self.p_min)
        _check(isinstance(self.indifferent_tau_s, (int, float)) and self.indifferent_tau_s > 0,
               "contingency.indifferent_tau_s", "> 0 s", self.indifferent_tau_s)
        _check(isinstance(self.contest_dv_m_s, (int, float)) and self.contest_dv_m_s >= 0,
               "contingency.contest_dv_m_s", ">= 0 m/s", self.contest_dv_m_s)


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs."""

    name: str = "custom"
    description: str = ""
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    road: RoadParams = field(default_factory=RoadParams)
    ego_mpc: EgoMpcParams = field(default_factory=EgoMpcParams)
    nv_mpc: NvMpcParams = field(default_factory=NvMpcParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    initial: InitialState = field(default_factory=InitialState)
    sim: SimParams = field(default_factory=SimParams)
    paper_result: Mapping[str, str] = field(default_factory=dict)
    faults: FaultParams = field(default_factory=FaultParams)
    nv_driver: NvDriverParams = field(default_factory=NvDriverParams)
    sumo: SumoParams = field(default_factory=SumoParams)
    contingency: ContingencyParams = field(default_factory=ContingencyParams)
    # The K neighbouring vehicles, NV 1 first (K = 1: the paper's single NV).
    nvs: tuple[NvSpec, ...] = (NvSpec(),)

    def __post_init__(self) -> None:
        for name, cls in (*_SECTIONS.items(), ("faults", FaultParams)):
            _check(isinstance(getattr(self, name), cls), name, f"a {cls.__name__}",
                   type(getattr(self, name)).__name__)
        _check(abs(self.ego_mpc.dt_s - self.nv_mpc.dt_s) < 1e-12, "nv_mpc.dt_s",
               f"equal to ego_mpc.dt_s = {self.ego_mpc.dt_s}", self.nv_mpc.dt_s)
        _check(self.road.ramp_end_m > self.initial.ego_s0_m + self.vehicle.length_m,
               "road.ramp_end_m", f"> ego start + L = "
               f"{self.initial.ego_s0_m + self.vehicle.length_m} m", self.road.ramp_end_m)
        _check(self.road.ramp_end_m <= self.initial.ego_s0_m + RAMP_MAX_M, "road.ramp_end_m",
               f"<= ego start + {RAMP_MAX_M:g} m", self.road.ramp_end_m)
        # Speeds: the admissible envelope [0, v_adm], v_adm = min(v_max, speed where u_max = 0).
        vmax = self.vehicle.v_admissible_max()
        v = self.initial.ego_v0_m_s
        _check(v <= vmax, "initial.ego_v0_m_s", f"[0, {vmax:g}] m/s (admissible envelope)", v)
        _check(self.ego_mpc.v_ref_m_s <= vmax, "ego_mpc.v_ref_m_s",
               f"[0, {vmax:g}] m/s (admissible envelope)", self.ego_mpc.v_ref_m_s)
        # A start inside the other car: the cars start one lane apart, so their rectangles are
        # disjoint iff a lane is wider than a car (then |nv_offset| is free); a road whose lanes
        # are narrower than the cars puts the ego inside the NV whenever |offset| < L.
        veh, road = self.vehicle, self.road
        _check(road.lane_width_m > veh.width_m, "road.lane_width_m",
               f"> vehicle.width_m = {veh.width_m} m (cars in adjacent lanes must not overlap)",
               road.lane_width_m)
        # The NV's keep-out must contain the car it protects: a semi-axis shorter than a car
        # length would let the ego's centre closer than L, i.e. the bodies would overlap.
        _check(self.nv_mpc.ellipse_a_m >= veh.length_m, "nv_mpc.ellipse_a_m",
               f">= vehicle.length_m = {veh.length_m} m", self.nv_mpc.ellipse_a_m)
        self._check_nvs(vmax)
        self._check_switches(vmax)
        if "replay" in self.nv_models() and not self.nv_driver.replay_csv:
            i = self.nv_models().index("replay")
            raise ValueError(f"nvs[{i}].model = 'replay' needs nv_driver.replay_csv (a CSV "
                             "file t,s,v,a; on the CLI --nv-csv FILE)")

    def _check_switches(self, vmax: float) -> None:
        """Each NV's switch: it changes something the NV's driver has, to a model the NV may
        become (``SWITCH_MODELS``; the NV's driver is its own ``model``); with K > 1 NVs only their weights and reference
        speed may change."""
        K = self.n_nv
        for i, spec in enumerate(self.nvs):
            sw = spec.switch
            if sw is None:
                continue
            name = f"nvs[{i}].switch"
            _check(sw.changes, name, "a switch that changes q, v_ref_m_s, model or nv_driver",
                   "nothing")
            model = self.nv_models()[i]
            _check(model != "replay", name, "none for a replayed NV (a recording has no "
                   "nature to change)", "a switch")
            after = sw.model or model
            if sw.model is not None:
                allowed = SWITCH_MODELS.get(model, ())
                _check(K == 1, f"{name}.model", "none with K > 1 NVs (they are QCQP NVs; "
                       "switch their q or v_ref_m_s)", sw.model)
                _check(sw.model in allowed, f"{name}.model",
                       (", ".join(allowed) or "none") + f" for an NV driven by {model}",
                       sw.model)
                ratio = self.dt_s / self.nv_driver.period_s
                _check(model != "qcqp" or abs(ratio - round(ratio)) <= 1e-9,
                       "nv_driver.period_s", f"a divisor of dt = {self.dt_s:g} s (the QCQP NV "
                       f"switches to {sw.model}, which updates every period_s)",
                       self.nv_driver.period_s)
            _check(sw.q is None or after == "qcqp", f"{name}.q",
                   "only for an NV that stays qcqp (weights are the QCQP's)", sw.q)
            _check(not sw.nv_driver or after in ("idm", "aggressive"), f"{name}.nv_driver",
                   "only for an NV driven by idm or aggressive after the switch",
                   dict(sw.nv_driver))
            if sw.nv_driver:
                try:
                    sw.driver_after(self.nv_driver)
                except ValueError as exc:
                    raise ValueError(str(exc).replace("nv_driver.", f"{name}.nv_driver.")) \
                        from None
            if sw.v_ref_m_s is not None:
                _check(sw.v_ref_m_s <= vmax, f"{name}.v_ref_m_s",
                       f"[0, {vmax:g}] m/s (admissible envelope)", sw.v_ref_m_s)

    def _check_nvs(self, vmax: float) -> None:
        """The ``nvs`` list: K in range, speeds admissible, and per lane front to back with the
        bodies apart (one-line errors naming the NV)."""
        nvs = self.nvs
        _check(isinstance(nvs, tuple) and all(isinstance(n, NvSpec) for n in nvs), "nvs",
               "a list of NV entries", type(nvs).__name__)
        lo, hi = NV_COUNT_RANGE
        _check(lo <= len(nvs) <= hi, "nvs", f"{lo} to {hi} NVs (got {len(nvs)})", len(nvs))
        L = self.vehicle.length_m
        last: dict[int, tuple[int, float]] = {}
        for i, nv in enumerate(nvs):
            _check(nv.v0_m_s <= vmax, f"nvs[{i}].v0_m_s", f"[0, {vmax:g}] m/s (admissible "
                   "envelope)", nv.v0_m_s)
            _check(nv.v_ref <= vmax, f"nvs[{i}].v_ref_m_s", f"[0, {vmax:g}] m/s (admissible "
                   "envelope)", nv.v_ref)
            if nv.lane in last:
                j, s_j = last[nv.lane]
                _check(nv.offset_m < s_j, f"nvs[{i}].offset_m", f"< nvs[{j}].offset_m = "
                       f"{s_j:g} m (NVs of one lane are listed front to back)", nv.offset_m)
                _check(s_j - nv.offset_m >= L, f"nvs[{i}].offset_m", f"<= nvs[{j}].offset_m - "
                       f"L = {s_j - L:g} m (the NVs' bodies overlap at the start)", nv.offset_m)
                # A crash that no driver can avoid: braking at u_min from the start, NV i still
                # reaches NV j even if NV j keeps its speed.
                close = self.vehicle.closing_distance(nv.v0_m_s - nvs[j].v0_m_s)
                _check(s_j - nv.offset_m - L >= close, f"nvs[{i}].offset_m",
                       f"<= {s_j - L - close:.2f} m: {nv.v0_m_s - nvs[j].v0_m_s:.2f} m/s faster "
                       f"than nvs[{j}], it closes {close:.2f} m braking at u_min, so it hits "
                       f"nvs[{j}] even if that keeps its speed (a crash at the start)",
                       nv.offset_m)
            last[nv.lane] = (i, nv.offset_m)

    @property
    def n_nv(self) -> int:
        """K, the number of neighbouring vehicles."""
        return len(self.nvs)

    def nv_models(self) -> tuple[str, ...]:
        """Per NV, its driver: its own ``model``, else ``nv_driver.model``."""
        return tuple(n.model or self.nv_driver.model for n in self.nvs)

    def nv_leaders(self) -> tuple[int, ...]:
        """Per NV, the index of the NV it follows (the one listed before it in its lane), or
        -1 for the first NV of a lane."""
        out, last = [], {}
        for i, nv in enumerate(self.nvs):
            out.append(last.get(nv.lane, -1))
            last[nv.lane] = i
        return tuple(out)

    @property
    def dt_s(self) -> float:
        return self.ego_mpc.dt_s

    def replace(self, **sections: Any) -> "Scenario":
        """Copy with whole sections or section fields replaced, e.g.
        ``replace(initial={"ego_v0_m_s": 11.0})`` or ``replace(sim=SimParams(4.0))``; NV 1's
        fields also by their single-NV names (:data:`NV1_ALIASES`), e.g.
        ``replace(initial={"nv_offset_m": 5.0})``, ``replace(nv_mpc={"q": (0, 1, 0)})``."""
        kwargs, nv1 = {}, {}
        for key, value in sections.items():
            if key == "nv_switch":   # NV 1's switch (its single-NV spelling)
                nv1["switch"] = value
                continue
            if isinstance(value, Mapping) and key != "paper_result":
                value = dict(value)
                for (sec, alias), name in NV1_ALIASES.items():
                    if sec == key and alias in value:
                        nv1[name] = value.pop(alias)
                kwargs[key] = dataclasses.replace(getattr(self, key), **value)
            else:
                kwargs[key] = value
        if nv1:
            nvs = kwargs.get("nvs", self.nvs)
            if "q" in nv1:
                nv1["q"] = tuple(nv1["q"])
            try:
                kwargs["nvs"] = (dataclasses.replace(nvs[0], **nv1), *nvs[1:])
            except ValueError as exc:  # in the names the caller used
                raise ValueError(_nv1_names(str(exc))) from None
        try:
            return dataclasses.replace(self, **kwargs)
        except ValueError as exc:
            raise ValueError(_nv1_names(str(exc)) if nv1 else str(exc)) from None


_SECTIONS = {
    "vehicle": VehicleParams,
    "road": RoadParams,
    "ego_mpc": EgoMpcParams,
    "nv_mpc": NvMpcParams,
    "estimator": EstimatorParams,
    "initial": InitialState,
    "sim": SimParams,
    "nv_driver": NvDriverParams,
    "sumo": SumoParams,
    "contingency": ContingencyParams,
}
_TOP_KEYS = tuple(sorted({"name", "description", "paper_result", "faults", "nv_model", "nvs",
                          "nv_switch",
                          *_SECTIONS}))
_TUPLE_FIELDS = {("estimator", "alpha0"), ("nvs", "q"), ("contingency", "prior")}
_OPTIONAL_FIELDS = {("nvs", "v_ref_m_s")}  # null in YAML means the documented None


def _as_float(name: str, value: Any) -> float:
    try:
        return float(value)
    except OverflowError:  # an integer too large for a float
        raise ValueError(f"{name} = {short_repr(value)} is out of range: allowed a finite number "
                         f"with |x| <= {MAX_ABS:g}") from None


#: Fields whose value is a name or None (not a number).
_STRING_OR_NONE_FIELDS = {("nvs", "model")}


def _coerce(section: str, cls: type, data: Any) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(f"section '{section}' must be a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(map(str, set(data) - set(known)))
    if unknown:
        aliases = [a for (sec, a) in NV1_ALIASES if sec == section]
        raise ValueError(f"unknown key(s) in '{section}': {_key_list(unknown)}; "
                         f"allowed: {', '.join([*known, *aliases])}")
    kwargs = {}
    defaults = cls()   # one validated instance for every key's default
    for key, value in data.items():
        default = getattr(defaults, key)
        name = f"{section}.{key}"
        if (section, key) in _TUPLE_FIELDS:
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ValueError(f"{name} must be a list of three numbers, got {short_repr(value)}")
            value = tuple(_as_float(name, v) for v in value)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be true/false, got {short_repr(value)}")
        elif isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} must be an integer, got {short_repr(value)}")
        elif (section, key) in _STRING_OR_NONE_FIELDS:
            if value is not None and not isinstance(value, str):
                raise ValueError(f"{name} must be a name ({', '.join(NV_MODELS)}), got "
                                 f"{short_repr(value)}")
        elif isinstance(default, float) or default is None:
            if value is None and (default is None or (section, key) in _OPTIONAL_FIELDS):
                pass
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number, got {short_repr(value)}")
            else:
                value = _as_float(name, value)
        kwargs[key] = value
    return cls(**kwargs)


def scenario_from_dict(data: Mapping[str, Any]) -> Scenario:
    """Build a validated :class:`Scenario` from a plain mapping (e.g. parsed YAML)."""
    if not isinstance(data, Mapping):
        raise ValueError("a scenario must be a mapping of sections")
    allowed = set(_TOP_KEYS)
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f"unknown scenario key(s): {_key_list(unknown)}; "
                         f"allowed: {', '.join(sorted(allowed))}")
    kwargs: dict[str, Any] = {}
    for key in ("name", "description"):
        if key in data:
            if not isinstance(data[key], str):
                raise ValueError(f"{key} must be a string, got {data[key]!r}")
            kwargs[key] = data[key]
    if "paper_result" in data:
        pr = data["paper_result"]
        if not isinstance(pr, Mapping):
            raise ValueError("paper_result must be a mapping method -> text")
        kwargs["paper_result"] = {str(k): str(v) for k, v in pr.items()}
    sections = dict(data)
    if "nv_model" in sections:  # shorthand for nv_driver.model
        model = sections.pop("nv_model")
        driver = sections.get("nv_driver") or {}
        if not isinstance(driver, Mapping):
            raise ValueError(f"section 'nv_driver' must be a mapping, got {type(driver).__name__}")
        if "model" in driver and driver["model"] != model:
            raise ValueError(f"nv_model = {short_repr(model)} contradicts nv_driver.model = "
                             f"{short_repr(driver['model'])}: give one of them")
        sections["nv_driver"] = {**driver, "model": model}
    # NV 1 in the single-NV spelling (initial.nv_offset_m, ...): taken out of its sections.
    nv1: dict[str, Any] = {}
    for (sec, alias), name in NV1_ALIASES.items():
        if isinstance(sections.get(sec), Mapping) and alias in sections[sec]:
            sections[sec] = dict(sections[sec])
            nv1[name] = sections[sec].pop(alias)
    for section, cls in _SECTIONS.items():
        if section in sections:
            kwargs[section] = _coerce(section, cls, {} if sections[section] is None
                                      else sections[section])
    if "faults" in data:
        kwargs["faults"] = faults_from_dict(data["faults"])
    nv1_switch = None
    if data.get("nv_switch") is not None:   # NV 1's switch in the single-NV spelling
        nv1_switch = switch_from_dict("nv_switch", data["nv_switch"])
    items = data.get("nvs")
    if items is None or (isinstance(items, (list, tuple)) and not items):
        lane = kwargs["road"].nv_lane if "road" in kwargs else RoadParams().nv_lane
        try:
            kwargs["nvs"] = (dataclasses.replace(_coerce("nvs", NvSpec, {"lane": lane, **nv1}),
                                                 switch=nv1_switch),)
        except ValueError as exc:
            raise ValueError(_nv1_names(str(exc))) from None
    else:
        kwargs["nvs"] = _nvs_from_list(items, nv1)
        if nv1_switch is not None:
            if kwargs["nvs"][0].switch not in (None, nv1_switch):
                raise ValueError("nv_switch contradicts nvs[0].switch (NV 1): give NV 1 in one "
                                 "place")
            kwargs["nvs"] = (dataclasses.replace(kwargs["nvs"][0], switch=nv1_switch),
                             *kwargs["nvs"][1:])
    try:
        return Scenario(**kwargs)
    except ValueError as exc:
        msg = str(exc)
        if "nv_switch" in data:   # in the names the file used
            msg = msg.replace("nvs[0].switch", "nv_switch")
        raise ValueError(_nv1_names(msg) if "nvs" not in data else msg) from None


_SWITCH_USES = {"time_s": "time", "gap_m": "gap_below"}


def switch_to_dict(sw: NvSwitch) -> dict[str, Any]:
    """The YAML form of a switch (inverse of :func:`switch_from_dict`): the trigger, its
    parameter and what changes."""
    out: dict[str, Any] = {"trigger": sw.trigger}
    if sw.trigger == "time":
        out["time_s"] = sw.time_s
    elif sw.trigger == "gap_below":
        out["gap_m"] = sw.gap_m
    if sw.q is not None:
        out["q"] = list(sw.q)
    for key in ("v_ref_m_s", "model"):
        if getattr(sw, key) is not None:
            out[key] = getattr(sw, key)
    if sw.nv_driver:
        out["nv_driver"] = dict(sw.nv_driver)
    return out


def switch_from_dict(name: str, data: Any) -> NvSwitch:
    """``nv_switch:`` / ``nvs[i].switch:`` -> :class:`NvSwitch` (one-line errors naming
    ``name``): ``{trigger: time | ego_crosses_line | gap_below, time_s, gap_m, q, v_ref_m_s,
    model, nv_driver: {idm_*, aggr_*}}``."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{name} must be a mapping (trigger, time_s, gap_m, q, v_ref_m_s, "
                         f"model, nv_driver), got {short_repr(data)}")
    data = dict(data)
    driver = data.pop("nv_driver", None)
    model = data.pop("model", None)
    try:
        sw = _coerce(name, NvSwitch, {k: v for k, v in data.items()
                                      if k not in ("q", "v_ref_m_s", "trigger")})
        kw: dict[str, Any] = {}
        if "trigger" in data:
            if not isinstance(data["trigger"], str):
                raise ValueError(f"{name}.trigger must be one of {', '.join(SWITCH_TRIGGERS)},"
                                 f" got {short_repr(data['trigger'])}")
            kw["trigger"] = data["trigger"]
        if data.get("q") is not None:
            q = data["q"]
            if not isinstance(q, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in q):
                raise ValueError(f"{name}.q must be a list of three numbers, got {short_repr(q)}")
            kw["q"] = tuple(_as_float(f"{name}.q", v) for v in q)
        if data.get("v_ref_m_s") is not None:
            v = data["v_ref_m_s"]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{name}.v_ref_m_s must be a number, got {short_repr(v)}")
            kw["v_ref_m_s"] = _as_float(f"{name}.v_ref_m_s", v)
        if model is not None:
            if not isinstance(model, str):
                raise ValueError(f"{name}.model must be a driver model name, got "
                                 f"{short_repr(model)}")
            kw["model"] = model
        if driver is not None:
            if not isinstance(driver, Mapping):
                raise ValueError(f"{name}.nv_driver must be a mapping of "
                                 f"{', '.join(SWITCH_DRIVER_KEYS)}, got {short_repr(driver)}")
            unknown = sorted(map(str, set(driver) - set(SWITCH_DRIVER_KEYS)))
            if unknown:
                raise ValueError(f"unknown key(s) in '{name}.nv_driver': {_key_list(unknown)}; "
                                 f"allowed: {', '.join(SWITCH_DRIVER_KEYS)}")
            pairs = _coerce(f"{name}.nv_driver", NvDriverParams, dict(driver))
            kw["nv_driver"] = tuple((k, getattr(pairs, k)) for k in SWITCH_DRIVER_KEYS
                                    if k in driver)
        sw = dataclasses.replace(sw, **kw)
    except ValueError as exc:
        raise ValueError(str(exc).replace("switch.", f"{name}.", 1)
                         .replace("nv_driver.", f"{name}.nv_driver.", 1)
                         if not str(exc).startswith((name, "unknown key(s) in")) else str(exc)
                         ) from None
    trigger = sw.trigger
    for key, needs in _SWITCH_USES.items():
        if key in data and trigger != needs:
            raise ValueError(f"{name}.{key} is used only with trigger: {needs} (this switch's "
                             f"trigger is {trigger})")
    if not sw.changes:
        raise ValueError(f"{name} changes nothing: give q, v_ref_m_s, model or nv_driver")
    return sw


def _nv1_names(message: str) -> str:
    """An error about NV 1 in the names of its single-NV spelling (what the file said)."""
    for (sec, alias), name in NV1_ALIASES.items():
        for prefix in ("nvs[0].", "nvs."):
            message = message.replace(f"{prefix}{name}", f"{sec}.{alias}")
    return message


def _nvs_from_list(items: Any, nv1: Mapping[str, Any]) -> tuple[NvSpec, ...]:
    """``nvs:`` -> (NvSpec, ...); NV 1 given also in the single-NV spelling (``nv1``, NvSpec
    field -> value) must say the same (one NV, one place)."""
    lo, hi = NV_COUNT_RANGE
    if not isinstance(items, (list, tuple)) or not lo <= len(items) <= hi:
        raise ValueError(f"nvs must be a list of {lo} to {hi} NV entries (lane, offset_m, "
                         f"v0_m_s, q, v_ref_m_s), got {short_repr(items)}")
    nvs = []
    for i, item in enumerate(items):
        item = {} if item is None else item
        sw = None
        if isinstance(item, Mapping) and "switch" in item:
            item = dict(item)
            raw = item.pop("switch")
            sw = None if raw is None else switch_from_dict(f"nvs[{i}].switch", raw)
        try:
            nvs.append(dataclasses.replace(_coerce("nvs", NvSpec, item), switch=sw))
        except ValueError as exc:
            raise ValueError(str(exc).replace("'nvs'", f"'nvs[{i}]'")
                             .replace("nvs.", f"nvs[{i}].", 1)) from None
    names = {name: key for key, name in NV1_ALIASES.items()}
    for name, given in nv1.items():
        value = getattr(nvs[0], name)
        mine = tuple(given) if name == "q" and isinstance(given, (list, tuple)) else given
        if mine != (tuple(value) if name == "q" else value):
            sec, alias = names[name]
            raise ValueError(f"{sec}.{alias} = {short_repr(given)} contradicts nvs[0] "
                             f"(NV 1) = {short_repr(value)}: give NV 1 in one place")
    return tuple(nvs)


def faults_from_dict(data: Any) -> FaultParams:
    """``faults:`` YAML section: ``{KIND: {rate: R, seed: S}, ..., obs_noise_sigma: [s, v, a]}``
    (kinds in :data:`FAULT_KINDS`)."""
    if data is None:
        return FaultParams()
    if not isinstance(data, Mapping):
        raise ValueError(f"section 'faults' must be a mapping, got {type(data).__name__}")
    allowed = (*FAULT_KINDS, "obs_noise_sigma")
    unknown = sorted(map(str, set(data) - set(allowed)))
    if unknown:
        raise ValueError(f"unknown key(s) in 'faults': {_key_list(unknown)}; "
                         f"allowed: {', '.join(allowed)}")
    specs = {}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "obs_noise_sigma":
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ValueError(f"faults.obs_noise_sigma must be a list of three numbers, "
                                 f"got {short_repr(value)}")
            kwargs["obs_noise_sigma"] = tuple(_as_float("faults.obs_noise_sigma", v)
                                              for v in value)
            continue
        specs[key] = _fault_spec(key, lambda v=value: _coerce(f"faults.{key}", FaultSpec,
                                                               {} if v is None else v))
    return FaultParams(specs=specs, **kwargs)


def parse_fault(text: str) -> tuple[str, FaultSpec]:
    """``KIND:RATE[:SEED]`` (the CLI's ``--fault``) -> (kind, spec)."""
    parts = str(text).split(":")
    if not 2 <= len(parts) <= 3 or parts[0] not in FAULT_KINDS:
        raise ValueError(f"--fault {text!r}: expected KIND:RATE[:SEED] with KIND one of "
                         f"{', '.join(FAULT_KINDS)}")
    try:
        rate = float(parts[1])
        seed = int(parts[2]) if len(parts) == 3 else 0
    except ValueError:
        raise ValueError(f"--fault {text!r}: RATE must be a number in [0, 1] and SEED an "
                         f"integer >= 0") from None
    return parts[0], _fault_spec(parts[0], lambda: FaultSpec(rate=rate, seed=seed))


def _fault_spec(kind: str, make) -> FaultSpec:
    try:
        return make()
    except ValueError as exc:  # name the kind: "faults.rate" -> "faults.obs_noise.rate"
        msg = str(exc)
        for name in ("rate", "seed"):
            msg = msg.replace(f"faults.{name} ", f"faults.{kind}.{name} ")
        raise ValueError(msg) from None


class StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (PyYAML silently keeps the last one)."""


def _mapping_no_duplicates(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:  # unhashable key
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark) from None
        if dup:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                              _mapping_no_duplicates)

SCENARIO_DIR = Path(__file__).parent / "scenarios"


def yaml_message(exc: Exception) -> str:
    """PyYAML's error as one line: the problem and where (its own text spans several lines)."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    if problem is None:
        lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
        return short_repr(lines[0] if lines else type(exc).__name__)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return f"{problem}{where}"


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``"A"``, ``"B"``, ``"C"``) or any YAML file path."""
    path = Path(name_or_path)
    if str(name_or_path) in builtin_scenarios():
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # e.g. a name too long for the file system, a NUL byte
        is_file = False
    if not is_file:
        raise ValueError(f"scenario {short_repr(str(name_or_path))} is neither a built-in scenario "
                         f"({', '.join(builtin_scenarios())}) nor a readable file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the scenario file as UTF-8 text: {exc}") from None
    try:
        data = yaml.load(text, Loader=StrictLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML: {yaml_message(exc)}") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid YAML for a scenario: nested too deeply") from None
    if data is None:
        raise ValueError(f"{path}: the scenario file is empty; allowed: a mapping of sections "
                         f"({', '.join(_TOP_KEYS)})")
    try:
        return scenario_from_dict(data)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# Scenario sweeps (``aimpc sweep``, :mod:`aimpc_drake.sweep`): the study design, not the model.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpace:
    """Ranges of ``aimpc sweep --samples N``: each scenario draws its initial speeds and offset
    uniformly from these intervals and the NV's weights uniformly from a lattice on the simplex;
    every other value is the base scenario's (``Scenario()`` defaults)."""

    ego_v0_m_s: tuple[float, float] = (5.0, 20.0)    # [m/s] brackets the paper's 10-11 m/s by
                                                      # -5/+9 m/s, up to above the 16 m/s schedule
    nv_v0_m_s: tuple[float, float] = (5.0, 20.0)     # [m/s] the same interval for the NV (paper 10-12)
    nv_offset_m: tuple[float, float] = (-20.0, 20.0)  # [m] NV start minus ego start: beyond the
                                                      # keep-out semi-axis (12 m) plus a car length
    weight_lattice: int = 6       # NV weights (q_s, q_v, q_a) = (i, j, k)/6, i+j+k = 6: 28 natures,
                                  # incl. the paper's (0,1,0), (0,0,1), (0,.5,.5) and (1/3,1/3,1/3);
                                  # a lattice so that each worker builds one NV controller per nature
    # K NVs (not in the paper).  NV 1 is the NV drawn above.  NVs 2..K join it in the
    # target lane as a platoon NV 1 leads (a lane's NVs are listed front to back): NV i starts a
    # spacing behind NV i-1, at NV 1's speed plus a spread (clipped to the admissible
    # envelope), with its own weights from the lattice and NV 1's reference speed.  The draws for
    # NVs 2..K come after NV 1's and are made for the largest K, so sample i keeps NV 1 whatever
    # K is, and K = (1, 1) draws nothing (the samples of the single-NV study, unchanged).
    n_nv: tuple[int, int] = (1, 1)   # K drawn uniformly from these integers (1..6, the range
                                     # Scenario.nvs accepts; 1..4 is the studied range)
    nv_spacing_m: tuple[float, float] = (12.0, 36.0)  # [m] front to front behind the NV ahead:
                                     # 12 m leaves no room to merge between (two keep-out
                                     # semi-axes are 24 m; the platoon scenario has 18 m), 36 m
                                     # leaves room (3 s at 12 m/s); above L + follow gap (7.5 m)
    nv_speed_delta_m_s: tuple[float, float] = (-2.0, 2.0)  # [m/s] NV i's minus NV 1's initial
                                     # speed: a platoon closing or opening by up to 2 m/s
    # An --grid point with ``n_nv: K`` uses the midpoints of the two ranges (24 m, 0 m/s) unless
    # it gives ``nv_spacing`` / ``nv_speed_delta``; NVs 2..K then take NV 1's weights.

    def __post_init__(self) -> None:
        for name in ("ego_v0_m_s", "nv_v0_m_s", "nv_offset_m", "nv_spacing_m",
                     "nv_speed_delta_m_s"):
            lo_hi = getattr(self, name)
            _check(isinstance(lo_hi, (tuple, list)) and len(lo_hi) == 2, f"sweep.{name}",
                   "a pair (low, high)", lo_hi)
            for v in lo_hi:
                _finite(f"sweep.{name}", v)
            _check(lo_hi[0] <= lo_hi[1], f"sweep.{name}", "low <= high", lo_hi)
        _check(_is_int(self.weight_lattice) and 1 <= self.weight_lattice <= 100,
               "sweep.weight_lattice", "an integer in [1, 100]", self.weight_lattice)
        lo, hi = NV_COUNT_RANGE
        _check(isinstance(self.n_nv, (tuple, list)) and len(self.n_nv) == 2
               and all(_is_int(k) and lo <= k <= hi for k in self.n_nv)
               and self.n_nv[0] <= self.n_nv[1], "sweep.n_nv",
               f"a pair (low, high) of integers {lo} <= low <= high <= {hi}", self.n_nv)
        _check(self.nv_spacing_m[0] > 0, "sweep.nv_spacing_m", "> 0 m", self.nv_spacing_m)

    def grid_nv_spacing_m(self) -> float:
        """[m] NVs 2..K's spacing at a grid point that does not give ``nv_spacing``."""
        return 0.5 * (self.nv_spacing_m[0] + self.nv_spacing_m[1])

    def grid_nv_speed_delta_m_s(self) -> float:
        """[m/s] NVs 2..K's speed spread at a grid point that does not give ``nv_speed_delta``."""
        return 0.5 * (self.nv_speed_delta_m_s[0] + self.nv_speed_delta_m_s[1])

    def spec(self) -> dict:
        """What the samples depend on (a sweep's manifest): the K-NV ranges only where K can
        exceed 1, so a single-NV study's manifest does not depend on those ranges (``--resume``)."""
        out = dataclasses.asdict(self)
        if tuple(self.n_nv) == (1, 1):
            for name in ("n_nv", "nv_spacing_m", "nv_speed_delta_m_s"):
                out.pop(name)
        return out

    def weight_points(self) -> list[tuple[float, float, float]]:
        n = self.weight_lattice
        return [(i / n, j / n, (n - i - j) / n) for i in range(n + 1) for j in range(n + 1 - i)]


@dataclass(frozen=True)
class SweepStats:
    """How ``aimpc sweep`` summarises its rows."""

    confidence: float = 0.95      # two-sided level of every interval
    bootstrap_resamples: int = 2000  # percentile bootstrap of means; 2000: the 2.5 % quantile
                                     # then rests on 50 resamples (Efron & Tibshirani's advice)
    bootstrap_seed: int = 0       # the report is a function of the rows only
    tie_rel_tol: float = 1e-6     # paired numeric comparison: a tie if abs(a - b) <= tol *
                                  # max(abs(a), abs(b), 1) (runs equal to the printed digits are
                                  # not a "win")

    def __post_init__(self) -> None:
        _check(0.5 <= self.confidence < 1.0, "sweep.confidence", "[0.5, 1)", self.confidence)
        _check(_is_int(self.bootstrap_resamples) and 100 <= self.bootstrap_resamples <= 10**6,
               "sweep.bootstrap_resamples", "an integer in [100, 1e6]", self.bootstrap_resamples)
        _check(_is_int(self.bootstrap_seed) and self.bootstrap_seed >= 0, "sweep.bootstrap_seed",
               "an integer >= 0", self.bootstrap_seed)
        _check(0 <= self.tie_rel_tol < 1, "sweep.tie_rel_tol", "[0, 1)", self.tie_rel_tol)


@dataclass(frozen=True)
class HumansParams:
    """The human-prediction benchmark on the authors' logs (``aimpc humans``); not in the paper."""

    dt_s: float = 0.4             # sampling of the NV models and of the prediction origins [s]:
                                  # the paper's MPC step, so the models run as in closed loop
    horizons_s: tuple[float, float, float] = (1.2, 2.4, 4.8)  # prediction horizons [s]: the
                                  # NV's MPC horizon (T dt), twice it, four times it
    window: int = 3               # observation window r (r + 1 samples, 1.2 s) of the fits: the
                                  # estimator's default
    v_ref_m_s: float = 10.0       # the NV model's reference speed [m/s]: the authors' (their
                                  # jointmpc.h vref and imputer vref_), the logs' speed range
    v_move_m_s: float = 0.5       # origins start once the human NV has first exceeded this
                                  # speed [m/s]: before it, it stands at its spawn point
    receding_grid: int = 10       # simplex grid step 1/10 of the receding fit: 66 points, the
                                  # fit's own analysis grid (analysis/receding_fit.py)
    human_keepout_m: float = 5.0  # keep-out semi-axis a [m] of the people model: one car length,
                                  # the ~5 m gaps people accept in the logs (12 m: the paper's NV)
    people_q: tuple[float, float, float] = (0.0, 0.5, 0.5)  # the people model's weights: the
                                  # paper's intermediate NV, chosen on expt1-4 (docs/humans.md)

    def __post_init__(self) -> None:
        _check(DT_RANGE_S[0] <= self.dt_s <= DT_RANGE_S[1], "humans.dt_s",
               f"[{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}] s", self.dt_s)
        for h in self.horizons_s:
            _check(h > 0 and abs(round(h / self.dt_s) * self.dt_s - h) < 1e-9,
                   "humans.horizons_s", "multiples of dt_s", self.horizons_s)
        _check(_is_int(self.window) and self.window >= 1, "humans.window", "an integer >= 1",
               self.window)
        _check(self.v_ref_m_s >= 0 and self.v_move_m_s >= 0, "humans.v_ref_m_s",
               ">= 0 m/s", self.v_ref_m_s)
        _check(_is_int(self.receding_grid) and self.receding_grid >= 2, "humans.receding_grid",
               "an integer >= 2", self.receding_grid)
        _check(self.human_keepout_m > 0, "humans.human_keepout_m", "> 0 m",
               self.human_keepout_m)
        _check(len(self.people_q) == 3 and min(self.people_q) >= 0
               and abs(sum(self.people_q) - 1) < 1e-9, "humans.people_q",
               "three weights >= 0 summing to 1", self.people_q)
