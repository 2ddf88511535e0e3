"""Backend ``bnb``: our exact branch-and-bound.

On the joint merge MIQP, when the caller passes it (``structured=``), the structured search of
:mod:`aimpc_drake.solvers.merge_bnb` (DAQP node QPs, OSQP optional); otherwise (or when it
declines, or with a node limit) the generic tree of :mod:`aimpc_drake.solvers.bnb`.
"""

from __future__ import annotations

from .backend_base import Backend, BackendOutput
from .bnb import solve_bnb_data


def solve_bnb(handler, data, time_limit_s, x0, branch_priority, node_limit, cache):
    """The structured ``handler`` first (if given and no node limit), else the generic bnb;
    returns ``(x, cost, status, nodes, bound, detail)``."""
    if handler is not None and node_limit is None:
        out = handler(data, time_limit_s, x0)
        if out is not None:
            return out
    o = solve_bnb_data(data, time_limit_s, x0, branch_priority, node_limit, cache)
    return o.x, o.cost, o.status, o.nodes, o.bound, o.detail


class BnbBackend(Backend):
    name = "bnb"

    def probe(self):
        try:
            import osqp  # noqa: F401  (a core dependency; probed like the others)
        except Exception as e:  # noqa: BLE001
            return False, f"{type(e).__name__}: {e}"
        return True, ""

    def solve(self, req):
        return BackendOutput(*solve_bnb(req.structured, req.data, req.time_limit_s, req.x0,
                                        req.branch_priority, req.node_limit,
                                        req.data.meta["structure"].solver_cache))
