"""Dense logs of an exact plant, computed after the run from its step starts.

A :class:`~aimpc_drake.systems.linear_plant.LinearPlant_` in its exact form with an input
period h_u holds its state ``x_k`` at the last step start ``t_k`` and a held input ``u``; its
``state`` output at any time t of the step is the flow ``states_from([x_k, t_k], (t,), u)``.  A
Drake ``VectorLogSink`` on ``state`` with a shorter period h (the closed loops' 0.05 s) makes
the Simulator stop every h only to evaluate that flow.  :class:`FlowLog` logs the plant's
``flow_start`` output ``[x_k, t_k, u]`` at h_u instead (the steps the Simulator makes anyway)
and computes the samples at ``j h`` from it when they are read, with the plant's own
arithmetic: the same values, to the last digit, as the ``VectorLogSink`` at h would have logged
(``tests/systems/test_flow_log.py`` compares them), and none of the Simulator's steps at h.

Which record gives the sample at ``t_j = j h``: a publish at time ``tau`` reads the context at
the end of the step that reaches ``tau``, before that instant's updates, exactly as the dense
sink at ``t_j`` would; between ``t_j`` and the first record time ``tau >= t_j`` nothing the flow
reads changes (the plant updates and its input changes only at multiples of h_u, which are the
record times).  After the last record the context's current step start and input give the
samples up to its time (a run ended between record times).

:meth:`FlowLog.state` and :meth:`FlowLog.input` are read like a ``VectorLogSink``:
``FindLog(root_context)`` returns an object with ``sample_times()`` and ``data()`` (one column
per sample), ``FindMutableLog(root_context).Clear()`` empties the records.  The sample times are
``j * h`` for every j with ``j * h`` at most the context's time, the times Drake's periodic
publish gives (offset 0; the tests compare them).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import LogVectorOutput

from .linear_plant import LinearPlant


class FlowSamples:
    """Samples read from a :class:`FlowLog`: ``sample_times()`` (M,), ``data()`` (size, M)."""

    def __init__(self, times: np.ndarray, data: np.ndarray) -> None:
        self._t, self._data = times, data

    def sample_times(self) -> np.ndarray:
        return self._t

    def data(self) -> np.ndarray:
        return self._data

    def num_samples(self) -> int:
        return len(self._t)


class _View:
    """The ``VectorLogSink``-like reader of one part (state or input) of a :class:`FlowLog`."""

    def __init__(self, log: "FlowLog", part: str) -> None:
        self._log, self._part = log, part

    def FindLog(self, context) -> FlowSamples:  # noqa: N802 - Drake's name
        return self._log.samples(context)[self._part]

    def FindMutableLog(self, context):  # noqa: N802
        return self._log.sink.FindMutableLog(context)

    def set_name(self, name: str) -> None:
        self.name = name

    def get_name(self) -> str:
        return getattr(self, "name", self._log.sink.get_name())


class FlowLog:
    """Dense samples (period ``period_s``) of an exact plant's ``state`` output and of its held
    input ``u``, from its ``flow_start`` output logged at the plant's input period (see the
    module docstring).  ``plant``: a float LinearPlant with ``exact`` and ``input_period_s``."""

    @staticmethod
    def applies(plant) -> bool:
        """Whether a FlowLog can log ``plant``: a float LinearPlant in its exact form with an
        input period (any other plant is logged with ``LogVectorOutput``)."""
        return isinstance(plant, LinearPlant) and plant.exact and plant.input_period_s is not None

    def __init__(self, plant, builder, period_s: float, name: str) -> None:
        if not self.applies(plant):
            raise ValueError(f"FlowLog({plant.get_name()}): needs an exact plant with an "
                             "input period (log its 'state' with LogVectorOutput otherwise)")
        self.plant, self.period_s = plant, float(period_s)
        self.sink = LogVectorOutput(plant.GetOutputPort("flow_start"), builder,
                                    plant.input_period_s)
        self.sink.set_name(name)
        # The full state's size (hidden states included): flow_start is [x_k, t_k, u].
        self._n = plant.GetOutputPort("flow_start").size() - 1 - plant.get_input_port(0).size()
        self._memo = None   # (what the last read read, its samples)

    def state(self) -> _View:
        """The ``state`` output's samples (a ``VectorLogSink``-like reader)."""
        return _View(self, "state")

    def input(self) -> _View:
        """The held input's samples (what a ``VectorLogSink`` on the port feeding ``u`` logs)."""
        return _View(self, "input")

    def samples(self, context) -> dict[str, FlowSamples]:
        """{"state": ..., "input": ...}: every sample up to ``context``'s time (``context``: the
        diagram's root context)."""
        log = self.sink.FindLog(context)
        ctx = self.plant.GetMyContextFromRoot(context)
        t_end = float(ctx.get_time())
        current = self.plant.GetOutputPort("flow_start").Eval(ctx)
        tau, data = log.sample_times(), log.data()
        # The samples are a function of the records, the time and the current step start:
        # the state and input readers of one run share one computation.
        key = (t_end, tau.tobytes(), data.tobytes(), current.tobytes())
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        rec = np.vstack([data.T, current[None, :]])   # rows [x_k, t_k, u]
        h = self.period_s
        count = int(np.floor(t_end / h)) + 2
        while count > 0 and (count - 1) * h > t_end:
            count -= 1
        times = h * np.arange(count)
        which = np.searchsorted(tau, times, side="left")   # the first record at or after t_j
        n, n_out = self._n, len(self.plant.state_names)
        # Each record's samples at once (``which`` is sorted: contiguous runs per record).
        cut = np.flatnonzero(np.diff(which)) + 1
        starts, ends = np.r_[0, cut], np.r_[cut, count]
        t_all = times.tolist()
        states = []
        for a, b in zip(starts.tolist(), ends.tolist()):
            r = np.ascontiguousarray(rec[which[a]])
            states += self.plant.states_from(r[:n + 1], t_all[a:b], r[n + 1:])
        state = (np.array(states)[:, :n_out].T.copy() if states
                 else np.empty((n_out, 0)))
        inputs = rec[which, n + 1:].T.copy()
        out = {"state": FlowSamples(times, state), "input": FlowSamples(times.copy(), inputs)}
        self._memo = (key, out)
        return out
