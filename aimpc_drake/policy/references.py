"""Reference positions of the ego MPC, fixed once from the first valid observation."""

from __future__ import annotations

import numpy as np


def first_reference(current: float | None, x: np.ndarray | None, t: float,
                    v_ref: float) -> float | None:
    """The reference position at t = 0, s_ref0, with s_ref(t) = s_ref0 + v_ref t.

    Kept once set (``current`` not None).  Otherwise taken from the observation ``x`` (its
    position ``x[0]``) at time ``t`` as ``x[0] - v_ref t``, i.e. the reference line through the
    first valid observation; ``None`` (not set yet) while ``x`` is missing or not finite, so no
    state is ever derived from an unchecked observation.  At t = 0 it is the observed position."""
    if current is not None:
        return current
    if x is None:
        return None
    x = np.asarray(x, float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        return None
    return float(x[0]) - float(v_ref) * float(t)
