"""The methods' one vocabulary: the names ``aimpc run --method`` takes, and what each means for
the ego's model of the NV.

=============== ===================================== ===============================
method          NV model in the ego's MIQP            NV weights (``alpha`` port)
=============== ===================================== ===============================
``aimpc``       the NV's own MPC, jointly (``joint``)  imputed online by the estimator
``nonadaptive`` ``joint``                             fixed (1/3, 1/3, 1/3)
``oracle``      ``joint``                             the NV's true ``nv_mpc.q``
``fixed:Q,Q,Q`` ``joint``                             those, normalised to sum 1
``cv``          constant-velocity extrapolation       -
``ca``          constant-acceleration extrapolation   -
=============== ===================================== ===============================

The formulation (:class:`~aimpc_drake.formulations.joint_miqp.JointMiqp`) knows only the NV
model, its ``mode`` ``"joint"`` | ``"cv"`` | ``"ca"`` (:data:`NV_PREDICTIONS`); systems and
the CLI take the method.  :func:`nv_prediction` maps one to the other and also accepts the
three model names themselves (the controller's old ``mode=`` values).
"""

from __future__ import annotations

import numpy as np

from .params import Scenario

METHODS = ("aimpc", "nonadaptive", "oracle", "cv", "ca")  # and "fixed:QS,QV,QA"
FIXED_PREFIX = "fixed:"
#: The formulation's NV models (``JointMiqp(..., mode)``).
NV_PREDICTIONS = ("joint", "cv", "ca")


def parse_method(method: str, scenario: Scenario | None = None
                 ) -> tuple[str, np.ndarray | None]:
    """``method`` -> (kind, the fixed NV weights the joint MIQP uses, or None).

    Kinds: ``"aimpc"`` (weights from the estimator, None), ``"joint"`` (the joint MIQP with
    fixed weights: ``nonadaptive`` = (1/3, 1/3, 1/3), ``oracle`` = the scenario's true NV
    weights ``nv_mpc.q``, ``fixed:QS,QV,QA`` = those, >= 0, normalised to sum 1), ``"cv"`` /
    ``"ca"`` (None).  ``ValueError`` with one line for anything else.
    """
    allowed = f"allowed {', '.join(METHODS)} or {FIXED_PREFIX}QS,QV,QA"
    if not isinstance(method, str):
        raise ValueError(f"method {method!r}: {allowed}")
    if method in ("aimpc", "cv", "ca"):
        return method, None
    if method == "nonadaptive":
        return "joint", np.full(3, 1.0 / 3.0)
    if method == "oracle":
        if scenario is None:
            return "joint", None
        return "joint", np.asarray(scenario.nv_mpc.q, dtype=float)
    if method.startswith(FIXED_PREFIX):
        try:
            q = np.array([float(x) for x in method[len(FIXED_PREFIX):].split(",")])
        except ValueError:
            q = np.zeros(0)
        if (q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q < 0)
                or not q.sum() > 0):
            raise ValueError(f"method {method[:60]!r}: {FIXED_PREFIX}QS,QV,QA needs three "
                             f"finite weights >= 0, not all 0")
        return "joint", q / q.sum()
    raise ValueError(f"method {method[:60]!r}: {allowed}")


def nv_prediction(method: str) -> str:
    """The NV model (``"joint"``, ``"cv"`` or ``"ca"``) of a method name; the model names
    themselves are accepted too.  ``ValueError`` with one line for anything else."""
    if method in NV_PREDICTIONS:
        return method
    kind, _ = parse_method(method)
    return kind if kind in ("cv", "ca") else "joint"
