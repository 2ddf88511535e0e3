"""``NvWeightEstimator``: online imputation of the NV's cost weights (paper Section III).

A discrete LeafSystem.  Every dt (offset 0) a periodic unrestricted update appends the current
observation (time, NV state, ego state) to a sliding window kept in abstract state; once the window
holds r+1 consecutive samples it calls :func:`aimpc_drake.formulations.imputation.impute_weights` and stores
the estimate.  Outputs are the stored discrete state (``DeclareStateOutputPort``): they never
solve and never depend on the inputs, so the estimator adds no direct feedthrough.

Timing: the update at t_k reads the observation at t_k; a controller whose periodic update runs at
the same instant sees the estimator's pre-update state, i.e. the estimate from the window ending
at t_{k-1}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State

from ..faults import OBS_KINDS
from ..formulations.imputation import (ESTIMATE_STATUSES, IDENT_TOL, RH_FLAG_M_S2,
                                       impute_receding, impute_weights, nv_mpc_first_input,
                                       observed_command)
from ..params import EstimatorParams, NvMpcParams, Scenario, VehicleParams
from ._naming import default_name

# Codes of estimator_status[0].
WINDOW_FILLING = 0       # fewer than r+1 consecutive samples; alpha = alpha0 or the last estimate
UPDATED = 1              # alpha imputed from the current window
KEPT_DEGENERATE = 2      # window not identifiable; previous alpha kept
KEPT_SOLVER_FAILED = 3   # imputation QP failed; previous alpha kept
KEPT_BAD_INPUT = 4       # NaN/inf or flagged-stale observation; not entered, window restarted,
                         # previous alpha kept
HIGH_RESIDUAL = 5        # the window's best fit leaves a high residual; alpha per
                         # estimator.high_residual (kept, held or discounted)
CHANGE_DETECTED = 6      # the change detector (estimator.change) saw a jump: the window keeps
                         # only the newest step; previous alpha held until the next fit
#: The fewest steps a fit after a detected change uses (``change: shrink``): two free weights.
R_MIN_AFTER_CHANGE = 2

# The package's status convention: a status port carries the code at index 0, the index into
# the module's STATUS_NAMES; STATUS_CODES maps back.
STATUS_NAMES = ESTIMATE_STATUSES  # (also the names `aimpc impute` reports)
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}
assert [STATUS_CODES[n] for n in STATUS_NAMES] == [WINDOW_FILLING, UPDATED, KEPT_DEGENERATE,
                                                   KEPT_SOLVER_FAILED, KEPT_BAD_INPUT,
                                                   HIGH_RESIDUAL, CHANGE_DETECTED]

#: Named views of the outputs (= the discrete states): ``alpha`` and ``estimator_status``.
NvWeights = namedview("NvWeights", ("alpha_s", "alpha_v", "alpha_a"))
EstimatorStatus = namedview("EstimatorStatus", ("code", "samples", "residual", "change_stat"))


@dataclass(frozen=True)
class _Window:
    """Immutable window memory (replaced, never mutated, in the unrestricted update)."""

    times: tuple[float, ...] = ()
    nv: tuple[tuple[float, float, float], ...] = ()
    ego: tuple[tuple[float, ...], ...] = ()
    s_ref0: float | None = None   # NV reference position at t = 0, fixed by the first sample
    armed: bool = False           # the estimate comes from a fit since the last (re)start: the
                                  # change detector may test it
    short_ok: bool = False        # after a detected change (shrink): fit from 2 steps on
    last_stat: float = float("nan")  # the detector's statistic at the previous update

    def __deepcopy__(self, memo):
        return self   # frozen tuples of floats: Drake's copy of the abstract state can share it


class NvWeightEstimator(LeafSystem):
    """Sliding-window imputation of the NV's weights alpha = (alpha_s, alpha_v, alpha_a).

    Args:
        vehicle: the NV's vehicle model; dt_s: sampling period [s] (of the observations and
            of this system's update); estimator: ``r`` (window) and ``alpha0`` (initial
            estimate, fit options); nv_mpc: the NV model's horizon and keep-out (receding fit);
            nv_v_ref_m_s: the NV's reference speed as the ego assumes it [m/s]; nv_lane: the
            NV's lane [lane units].
        ident_tol: identifiability threshold passed to ``impute_weights``.
        name: the system's name (unique in a diagram).
        From a Scenario: :meth:`from_scenario`.

    Input ports:
        nv_state (3): observed NV state [s m, v m/s, a m/s^2].
        ego_state (5): ego state [s, v, a, l, r_l] (only annotates keep-out proximity).
        obs_faults (3): flags (noise, drop, hold) from ``NvObservationFaults``: a dropped or
            held observation is stale and treated like a missing one; unconnected: none.
        nv_identity (1): which car the observation is of (any number; SUMO traffic's slots,
            :mod:`aimpc_drake.systems.sumo_traffic`): when it changes, the window restarts
            with this observation and the reference position is re-fixed by it, so a fit never
            mixes two cars; the estimate is kept until the new car's window is full (in a flow
            of one car type, the last car's weights are the better prior).  Unconnected: one
            car throughout.

    Output ports:
        alpha (3, named by ``NvWeights``): current estimate.
        estimator_status (4, named by ``EstimatorStatus``): [code, samples in the window
            (the window length; the fit spans samples - 1 steps), residual of this update's
            fit (NaN if no fit was made), the change detector's statistic |u_pred - u_obs|
            m/s^2 (NaN if it did not test)].

    Tracking options (``estimator``): ``forgetting`` discounts old steps' residuals;
    ``change`` (restart | shrink) tests, at each update once the estimate comes from a fit,
    whether the newest observed command differs from the first input the NV's MPC would give
    with the current estimate (:func:`~aimpc_drake.formulations.imputation.nv_mpc_first_input`)
    by more than ``change_threshold_m_s2`` and by more than ``change_ratio`` times the
    previous update's difference (a jump, not a lasting misfit); if so (``CHANGE_DETECTED``)
    the window keeps only its newest step, and the next fit uses the post-change samples only
    (shrink: from ``R_MIN_AFTER_CHANGE`` steps on; restart: once it holds r + 1 samples).
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, estimator: EstimatorParams,
                 nv_mpc: NvMpcParams, nv_v_ref_m_s: float, nv_lane: float, *,
                 ident_tol: float = IDENT_TOL, name: str | None = None):
        super().__init__()
        self.set_name(name or default_name("nv_weight_estimator"))
        self._vehicle = vehicle
        self._dt = float(dt_s)
        self._r = int(estimator.r)
        self._alpha0 = np.asarray(estimator.alpha0, dtype=float)
        self._v_ref = float(nv_v_ref_m_s)
        self._ident_tol = float(ident_tol)
        est = estimator
        self._fit, self._policy, self._discount = est.fit, est.high_residual, est.discount
        self._forgetting, self._change = float(est.forgetting), est.change
        self._change_thr = float(est.change_threshold_m_s2)
        self._change_ratio = float(est.change_ratio)
        self._degenerate = est.degenerate
        self._T = int(nv_mpc.T)
        self._keepout = (nv_mpc.ellipse_a_m, nv_mpc.ellipse_b_lanes)
        self._slack_weight = float(nv_mpc.ego_slack_weight)
        self._nv_lane = float(nv_lane)

        self._nv_port = self.DeclareVectorInputPort("nv_state", 3)
        self._ego_port = self.DeclareVectorInputPort("ego_state", 5)
        # Observation faults (aimpc_drake.faults): a dropped or held observation is stale, which
        # the estimator knows (as from a timestamp) and treats like a NaN one; noise it cannot.
        self._obs_faults_port = self.DeclareVectorInputPort("obs_faults", len(OBS_KINDS))
        self._identity_port = self.DeclareVectorInputPort("nv_identity", 1)
        self._window_index = self.DeclareAbstractState(AbstractValue.Make(_Window()))
        self._identity_index = self.DeclareDiscreteState(np.array([np.nan]))  # the window's car
        self._alpha_index = self.DeclareDiscreteState(self._alpha0.copy())
        self._status_index = self.DeclareDiscreteState(
            np.array([WINDOW_FILLING, 0.0, np.nan, np.nan]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareStateOutputPort("alpha", self._alpha_index)
        self.DeclareStateOutputPort("estimator_status", self._status_index)

    @classmethod
    def from_scenario(cls, scenario: Scenario, nv: int = 0, **kwargs) -> "NvWeightEstimator":
        """The estimator of NV ``nv`` (0 = NV 1) of a Scenario: ``vehicle``, ``dt_s``,
        ``estimator``, ``nv_mpc`` (horizon and keep-out of the receding-horizon fit), the NV's
        reference speed and lane (``scenario.nvs[nv]``); default name
        ``nv_weight_estimator_<nv+1>``.  The fit does not model a follower's leader rows."""
        spec = scenario.nvs[nv]
        kwargs.setdefault("name", f"nv_weight_estimator_{nv + 1}")
        return cls(scenario.vehicle, scenario.dt_s, scenario.estimator, scenario.nv_mpc,
                   spec.v_ref, spec.lane, **kwargs)

    @property
    def r(self) -> int:
        return self._r

    def _update(self, context: Context, state: State) -> None:
        t = float(context.get_time())
        nv = np.asarray(self._nv_port.Eval(context), dtype=float)
        ego = np.asarray(self._ego_port.Eval(context), dtype=float)
        window: _Window = context.get_abstract_state(self._window_index).get_value()
        alpha = np.asarray(context.get_discrete_state(self._alpha_index).value(), dtype=float)
        mutable_window = state.get_mutable_abstract_state(self._window_index)
        alpha_state = state.get_mutable_discrete_state(self._alpha_index)
        status_state = state.get_mutable_discrete_state(self._status_index)

        if self._identity_port.HasValue(context):
            car = float(self._identity_port.Eval(context)[0])
            previous = float(context.get_discrete_state(self._identity_index).value()[0])
            if np.isfinite(previous) and car != previous:   # another car: a new window
                window = _Window()
            state.get_mutable_discrete_state(self._identity_index).set_value([car])
        stale = False
        if self._obs_faults_port.HasValue(context):
            _, drop, hold = np.asarray(self._obs_faults_port.Eval(context)) > 0.5
            stale = bool(drop or hold)
        if stale or not (np.all(np.isfinite(nv)) and np.all(np.isfinite(ego))):
            # A gap breaks the chain of consecutive samples the dynamics relate: restart.
            mutable_window.set_value(_Window(s_ref0=window.s_ref0))
            status_state.set_value([KEPT_BAD_INPUT, 0.0, np.nan, np.nan])
            return

        s_ref0 = window.s_ref0 if window.s_ref0 is not None else float(nv[0] - self._v_ref * t)
        times, nvs, egos = window.times, window.nv, window.ego
        if times and abs(t - times[-1] - self._dt) > 1e-6 * max(1.0, self._dt):
            times, nvs, egos = (), (), ()   # not consecutive (e.g. a forced event): restart
        armed, short_ok = (window.armed, window.short_ok) if times else (False, False)
        last = window.last_stat if times else float("nan")
        keep = self._r  # keep the r newest + this one = r + 1
        times = (times + (t,))[-(keep + 1):]
        nvs = (nvs + (tuple(nv),))[-(keep + 1):]
        egos = (egos + (tuple(ego),))[-(keep + 1):]
        stat = np.nan
        if self._change != "off" and armed and len(times) >= 2:
            stat = self._change_stat(nvs[-2], times[-2], egos[-2], nv, alpha, s_ref0)
            if stat > self._change_thr and np.isfinite(last) and stat > self._change_ratio * last:
                # A jump: the newest step is the only one known to be of the new nature.
                mutable_window.set_value(_Window(times[-2:], nvs[-2:], egos[-2:], s_ref0,
                                                 False, self._change == "shrink"))
                status_state.set_value([CHANGE_DETECTED, 2.0, np.nan, stat])
                return
        n = len(times)
        need = R_MIN_AFTER_CHANGE + 1 if short_ok else self._r + 1
        if n < need:
            mutable_window.set_value(_Window(times, nvs, egos, s_ref0, armed, short_ok, stat))
            status_state.set_value([WINDOW_FILLING, float(n), np.nan, stat])
            return

        near = None
        args = (np.array(nvs), np.array(times), self._vehicle, self._dt, self._v_ref, s_ref0,
                np.array(egos))
        if self._fit == "receding":
            try:
                rh = impute_receding(*args, T=self._T, keepout=self._keepout,
                                     nv_lane=self._nv_lane, grid=10,
                                     forgetting=self._forgetting,
                                     prior=alpha if self._degenerate == "nearest" else None,
                                     soft_keepout=True, slack_weight=self._slack_weight)
                status, fit_alpha, residual = rh.status, rh.alpha, rh.rms_u
                near = rh.nearest
                high = bool(rh.rms_u > RH_FLAG_M_S2)
            except (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError):
                # never a traceback mid-run: a failed fit keeps the previous estimate
                status, fit_alpha, residual, high = "failed", alpha, float("nan"), False
        else:
            res = impute_weights(*args, ident_tol=self._ident_tol, keepout=self._keepout,
                                 nv_lane=self._nv_lane, forgetting=self._forgetting)
            status, fit_alpha, residual = res.status, res.alpha, res.residual
            high = res.high_residual
        if status == "ok" and high:
            code = HIGH_RESIDUAL
            if self._policy == "keep":
                alpha_state.set_value(fit_alpha)
            elif self._policy == "discount":
                new = alpha + self._discount * (fit_alpha - alpha)
                alpha_state.set_value(new / new.sum())
            else:
                alpha_state.set_value(alpha)
        elif status == "ok":
            alpha_state.set_value(fit_alpha)
            code = UPDATED
        elif status == "degenerate":
            alpha_state.set_value(alpha)
            if near is not None:
                alpha_state.set_value(near)
            code = KEPT_DEGENERATE
        else:
            alpha_state.set_value(alpha)
            code = KEPT_SOLVER_FAILED
        fitted = code in (UPDATED, HIGH_RESIDUAL)
        mutable_window.set_value(_Window(times, nvs, egos, s_ref0, armed or fitted,
                                         short_ok and n < self._r + 1, stat))
        status_state.set_value([code, float(n), residual, stat])

    def _change_stat(self, x_prev, t_prev: float, ego_prev, x_now, alpha: np.ndarray,
                     s_ref0: float) -> float:
        """|first input of the NV's MPC from the previous sample with weights ``alpha`` -
        the command observed between the previous and this sample| [m/s^2]; NaN if the model
        has no feasible input there (the NV softened its keep-out)."""
        u_obs = observed_command(x_prev, x_now, self._vehicle, self._dt)
        try:
            u_hat = nv_mpc_first_input(np.asarray(x_prev, float), t_prev, alpha, self._vehicle,
                                       self._dt, self._T, self._v_ref, s_ref0,
                                       np.asarray(ego_prev, float), keepout=self._keepout,
                                       nv_lane=self._nv_lane)
        except (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError):
            return float("nan")
        return float(abs(u_hat - u_obs)) if np.isfinite(u_hat) else float("nan")
