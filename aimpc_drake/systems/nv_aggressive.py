"""A gap-closing ("aggressive") NV: IDM that speeds up to deny a cut-in ahead of it.

While the ego is trying to cut in ahead (its lateral position is above
``nv_driver.aggr_commit_lanes`` but its body is not yet in the NV's lane, and its rear bumper is
at most ``aggr_range_m`` ahead of the NV's front bumper and not behind the NV's centre) the NV
accelerates as hard as it may (u_max(v)) up to ``v_ref + aggr_dv_m_s``, as human drivers do to
close a gap (behind another NV, K NVs: never faster than IDM behind it).  Once the ego's body is in its lane ahead of it, it has lost the race and follows
the ego by IDM (:mod:`aimpc_drake.systems.nv_idm`); otherwise it cruises by IDM.  The paper's
symmetric keep-out ellipse makes its NV always get out of the ego's way; this one does not.
"""

from __future__ import annotations

from .nv_idm import NvIdmDriver, contesting  # noqa: F401  (contesting: the cut-in test)


class NvAggressiveDriver(NvIdmDriver):
    """Gap-closing driver with the ports of ``NvQcqpController``: IDM unless contesting.

    Same constructor and :meth:`from_scenario` as
    :class:`~aimpc_drake.systems.nv_idm.NvIdmDriver` (reads also ``nv_driver.aggr_*``); the
    command is :func:`~aimpc_drake.systems.nv_idm.rule_command` with ``aggressive``.
    """

    AGGRESSIVE = True
