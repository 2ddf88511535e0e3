"""A log of an abstract output port (e.g. the ego controller's ``step_record``), kept in the
Context like Drake's ``VectorLogSink`` keeps vector logs.  The logged values must be immutable
(the step records are frozen): the log shares them between Drake's copies of the state.

``AbstractLogger(period_s, model_value)``: input ``value`` (abstract); a periodic update every
``period_s`` (offset 0) appends the value it reads.  Updates at one instant all read the state
before that instant's updates, so at t_k it reads what its source held *before* t_k (the
previous step's record); :meth:`records` adds the source's current value, so after
``AdvanceTo(T)`` it holds every value the source produced up to T, once each.  Values whose
``skip(value)`` is true (the source's placeholder before its first update) are not logged.
"""

from __future__ import annotations

from typing import Callable

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from ._naming import default_name


class _Log(tuple):
    """The log: a tuple of immutable values, shared by Drake's copies of the abstract state
    (which it makes at every event) instead of copied value by value."""

    __slots__ = ()

    def __deepcopy__(self, memo):
        return self


class AbstractLogger(LeafSystem):
    """Log of an abstract input, one entry per distinct value, in the Context."""

    def __init__(self, period_s: float, model_value, *,
                 key: Callable = lambda v: getattr(v, "t", None),
                 skip: Callable = lambda v: getattr(v, "status", None) == "none",
                 name: str | None = None):
        super().__init__()
        self.set_name(name or default_name("abstract_logger"))
        self._key, self._skip = key, skip
        self._in = self.DeclareAbstractInputPort("value", AbstractValue.Make(model_value))
        self._log = self.DeclareAbstractState(AbstractValue.Make(_Log()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period_s), 0.0, self._update)

    def _append(self, log: tuple, value) -> tuple:
        if self._skip(value) or (log and self._key(log[-1]) == self._key(value)):
            return log
        return _Log(log + (value,))

    def _update(self, context, state) -> None:
        log = context.get_abstract_state(self._log).get_value()
        state.get_mutable_abstract_state(self._log).set_value(
            self._append(log, self._in.Eval(context)))

    def records(self, context) -> tuple:
        """Everything logged in ``context`` (this system's or the diagram's root context),
        including the source's current value."""
        ctx = self.GetMyContextFromRoot(context)
        log = ctx.get_abstract_state(self._log).get_value()
        return self._append(log, self._in.Eval(ctx)) if self._in.HasValue(ctx) else log


def log_abstract_output(port, builder, period_s: float, **kwargs) -> AbstractLogger:
    """Add an :class:`AbstractLogger` of the abstract output ``port`` to ``builder`` (like
    Drake's ``LogVectorOutput`` for vector ports)."""
    logger = builder.AddSystem(AbstractLogger(period_s, port.Allocate().get_value(), **kwargs))
    builder.Connect(port, logger.get_input_port(0))
    return logger
