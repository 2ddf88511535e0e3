"""The methods' one vocabulary: the names ``aimpc run --method`` takes, and what each means for
the ego's model of the NV.

=============== ===================================== ===============================
method          NV model in the ego's MIQP            NV weights (``alpha`` port)
=============== ===================================== ===============================
``aimpc``       the NV's own MPC, jointly (``joint``)  imputed online by the estimator
``nonadaptive`` ``joint``                             fixed (1/3, 1/3, 1/3)
``oracle``      ``joint``                             each NV's true ``q`` (QCQP NVs)
``fixed:Q,Q,Q`` ``joint``                             those, normalised to sum 1
``oracle-tracking`` ``joint``                         each NV's true weights at each step
                                                      (its driver's ``nv_nature``; changes
                                                      with a switch)
``contingency`` three branches on the nearest target-   imputed online (the rational
                lane NV: rational (``joint``),        branch), as ``aimpc``
                indifferent, contesting
                (:mod:`~aimpc_drake.formulations.contingency`)
``cv``          constant-velocity extrapolation       -
``ca``          constant-acceleration extrapolation   -
=============== ===================================== ===============================

The formulation (:class:`~aimpc_drake.formulations.joint_miqp.JointMiqp`) knows only the NV
model, its ``mode`` ``"joint"`` | ``"cv"`` | ``"ca"`` (:data:`NV_PREDICTIONS`); systems and
the CLI take the method.  :func:`nv_prediction` maps one to the other.  The method -> weights
rule lives here only: :func:`fixed_weights` (from a scenario), :func:`method_weights` (a
controller's).
"""

from __future__ import annotations

import numpy as np

from .params import Scenario

METHODS = ("aimpc", "nonadaptive", "oracle", "cv", "ca", "contingency")  # and "fixed:QS,QV,QA"
#: The contingency MIQP (one branch per NV hypothesis) with aiMPC's imputed weights.
CONTINGENCY = "contingency"
FIXED_PREFIX = "fixed:"
#: The joint MIQP given each NV's current true weights (an upper bound for a switching NV; the
#: controller reads them one period late, as it reads the estimator).  Not in ``METHODS``: it
#: needs NV drivers that publish their nature (the diagram's QCQP NVs).
ORACLE_TRACKING = "oracle-tracking"
#: The formulation's NV models (``JointMiqp(..., mode)``).
NV_PREDICTIONS = ("joint", "cv", "ca")


def parse_method(method: str) -> tuple[str, np.ndarray | None]:
    """``method`` -> (kind, the fixed NV weights its name gives, or None).

    Kinds: ``"aimpc"`` (weights on the controller's ``alpha`` port: the estimator's, or the
    NVs' true current ones for ``oracle-tracking``, None; ``contingency`` too: its rational
    branch is aiMPC's joint prediction), ``"joint"`` (the joint MIQP with
    fixed weights: ``nonadaptive`` = (1/3, 1/3, 1/3), ``fixed:QS,QV,QA`` = those, >= 0,
    normalised to sum 1, ``oracle`` = None here: each NV's true weights, from the scenario,
    :func:`fixed_weights`), ``"cv"`` / ``"ca"`` (None).  ``ValueError`` with one line for
    anything else.
    """
    allowed = f"allowed {', '.join(METHODS)} or {FIXED_PREFIX}QS,QV,QA (or {ORACLE_TRACKING})"
    if not isinstance(method, str):
        raise ValueError(f"method {method!r}: {allowed}")
    if method in ("aimpc", "cv", "ca"):
        return method, None
    if method in (ORACLE_TRACKING, CONTINGENCY):   # weights on the alpha port, as aimpc
        return "aimpc", None
    if method == "nonadaptive":
        return "joint", np.full(3, 1.0 / 3.0)
    if method == "oracle":
        return "joint", None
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


def fixed_weights(method: str, scenario: Scenario, true_weights: bool = True
                  ) -> np.ndarray | None:
    """The NV weights a fixed-weight method gives the joint MIQP, (K, 3) with NV 1 first
    (``oracle``: each NV's true ``q``; ``nonadaptive`` / ``fixed:``: the same for every NV),
    or None (``aimpc``, ``cv``, ``ca``).  ``true_weights``: whether the NVs' drivers have the
    weights ``oracle`` reads (only the QCQP NV does: ``nv_driver.model: qcqp``; an IDM, rule,
    replay or SUMO NV has none, and ``oracle`` is refused with one line)."""
    kind, alpha = parse_method(method)
    if kind != "joint":
        return None
    K = scenario.n_nv
    if method == "oracle":
        others = [m for m in scenario.nv_models() if m != "qcqp"]
        if not true_weights or others:
            driver = (f"the NV driver {others[0]!r}" if true_weights else "SUMO's NV")
            raise ValueError(f"method 'oracle' gives the joint MIQP the NVs' true weights, and "
                             f"{driver} has none; use {FIXED_PREFIX}QS,QV,QA")
        return np.array([np.asarray(n.q, float) for n in scenario.nvs])
    return np.tile(alpha, (K, 1))


def method_weights(method: str, nv_weights, K: int) -> np.ndarray:
    """The (K, 3) weights a controller of a fixed-weight ``method`` uses: ``nv_weights`` for
    ``oracle`` (required), the name's for ``nonadaptive`` / ``fixed:`` (``nv_weights``, if
    given, must be the same: a method name is never silently overridden)."""
    _, alpha = parse_method(method)
    if alpha is None:
        if nv_weights is None:
            raise ValueError(f"method {method!r} needs nv_weights (K, 3): the NVs' true weights")
        w = np.asarray(nv_weights, float)
    else:
        w = np.tile(alpha, (K, 1))
        if nv_weights is not None and not np.allclose(np.asarray(nv_weights, float), w):
            raise ValueError(f"nv_weights {np.asarray(nv_weights).tolist()} contradict method "
                             f"{method!r}: give one of them")
    if w.shape != (K, 3) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"nv_weights shape {w.shape}: need ({K}, 3) finite weights >= 0")
    return w


def nv_prediction(method: str) -> str:
    """The NV model (``"joint"``, ``"cv"`` or ``"ca"``) of a method name; the model names
    themselves are accepted too.  ``ValueError`` with one line for anything else."""
    if method in NV_PREDICTIONS:
        return method
    kind, _ = parse_method(method)
    return kind if kind in ("cv", "ca") else "joint"
