"""``MeshcatMergeView``: Drake's ``Meshcat`` view of a merge.  The road, the two cars as boxes,
each MPC step's plans as lines (the ego's planned path, the NV path the ego predicted), live while
simulating and recorded into a Meshcat animation that ``StaticHtml()`` exports as one
self-contained page (``aimpc_drake.viz.meshcat``).

``MeshcatMergeView`` is a LeafSystem (inputs ``ego_state``, ``nv_state``, ``ego_plan``,
``nv_plan``) with a periodic publish every ``period_s``.  Each publish sets the cars' poses with
``time_in_recording`` = the simulation time, so the same calls drive the live view and the
recording.  A new plan (it changes once per MPC step) is drawn as its own line object, shown from
that step on and hidden at the next: the recording replays the plans of each step as they were.

Coordinates: x = s [m] along the road, y = lateral position (lane index x lane width) [m], z up.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from .ego_controller import single_nv_program

EGO_RGBA = Rgba(0.12, 0.47, 0.71, 1.0)
NV_RGBA = Rgba(0.84, 0.15, 0.16, 1.0)
EGO_PLAN_RGBA = Rgba(0.12, 0.47, 0.71, 1.0)
NV_PLAN_RGBA = Rgba(0.84, 0.15, 0.16, 1.0)
RAMP_END_RGBA = Rgba(1.0, 0.6, 0.0, 1.0)
CAR_HEIGHT_M = 1.5
PLAN_Z_M = 0.05  # plans drawn just above the road surface


def check_meshcat_scenario(scenario) -> None:
    """``ValueError`` (one line) unless this view can show ``scenario``: it draws the paper's
    one NV in the right lane.  Callers check before they start a ``Meshcat`` server."""
    if not single_nv_program(scenario):
        raise ValueError(f"Meshcat shows one NV only; this scenario has K = "
                         f"{len(scenario.nv_specs())} (use --animate for the top view of all "
                         "NVs)")


def draw_road(meshcat: Meshcat, scenario, s_min: float, s_max: float) -> None:
    """Road surface, lane markings and the end of the acceleration lane (an orange wall)."""
    road, W = scenario.road, scenario.road.lane_width_m
    length = s_max - s_min
    mid = 0.5 * (s_min + s_max)
    # Main lanes (lanes 1 and 2) over the whole length, the acceleration lane (0) to its end.
    meshcat.SetObject("/road/main", Box(length, 2 * W, 0.02), Rgba(0.62, 0.62, 0.62, 1))
    meshcat.SetTransform("/road/main", RigidTransform([mid, 1.5 * W, -0.01]))
    ramp_len = road.ramp_end_m - s_min
    meshcat.SetObject("/road/ramp", Box(ramp_len, W, 0.02), Rgba(0.7, 0.7, 0.7, 1))
    meshcat.SetTransform("/road/ramp", RigidTransform([s_min + 0.5 * ramp_len, 0.0, -0.01]))
    meshcat.SetObject("/road/ramp_end", Box(0.6, W, 1.0), RAMP_END_RGBA)
    meshcat.SetTransform("/road/ramp_end", RigidTransform([road.ramp_end_m + 0.3, 0.0, 0.5]))
    white = Rgba(1, 1, 1, 1)
    for name, y, s1 in (("edge_right", -0.5 * W, road.ramp_end_m), ("ramp_line", 0.5 * W,
                        road.ramp_end_m), ("lane_line", 1.5 * W, s_max),
                        ("edge_left", 2.5 * W, s_max)):
        meshcat.SetLine(f"/road/{name}", np.array([[s_min, s1], [y, y], [0.01, 0.01]]),
                        line_width=2.0, rgba=white)


class MeshcatMergeView(LeafSystem):
    def __init__(self, meshcat: Meshcat, scenario, period_s: float = 0.05,
                 s_range: tuple[float, float] = (-20.0, 200.0)):
        super().__init__()
        self.meshcat = meshcat
        self.scenario = scenario
        N = self.N = scenario.ego_mpc.N
        self._ego_in = self.DeclareVectorInputPort("ego_state", 5)
        self._nv_in = self.DeclareVectorInputPort("nv_state", 3)
        self._ego_plan_in = self.DeclareVectorInputPort("ego_plan", (N + 1) * 5)
        self._nv_plan_in = self.DeclareVectorInputPort("nv_plan", (N + 1) * 3)
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)
        self._last_plan = None  # (ego_plan, nv_plan) last drawn
        self._shown = None      # path suffix of the plans shown now
        self._count = 0
        veh = scenario.vehicle
        draw_road(meshcat, scenario, *s_range)
        meshcat.SetObject("/cars/ego", Box(veh.length_m, veh.width_m, CAR_HEIGHT_M), EGO_RGBA)
        meshcat.SetObject("/cars/nv", Box(veh.length_m, veh.width_m, CAR_HEIGHT_M), NV_RGBA)
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        # A fixed camera over the first ~140 m, where an 8 s merge happens.
        meshcat.SetCameraPose([35.0, -32.0, 24.0], [75.0, 3.7, 0.0])

    def _publish(self, context) -> None:
        t = float(context.get_time())
        W = self.scenario.road.lane_width_m
        x_ego = self._ego_in.Eval(context)
        x_nv = self._nv_in.Eval(context)
        mc = self.meshcat
        mc.SetTransform("/cars/ego", RigidTransform([x_ego[0], x_ego[3] * W,
                                                      0.5 * CAR_HEIGHT_M]), t)
        mc.SetTransform("/cars/nv", RigidTransform([x_nv[0], self.scenario.road.nv_lane * W,
                                                     0.5 * CAR_HEIGHT_M]), t)
        ego_plan = np.asarray(self._ego_plan_in.Eval(context)).reshape(self.N + 1, 5)
        nv_plan = np.asarray(self._nv_plan_in.Eval(context)).reshape(self.N + 1, 3)
        if self._last_plan is not None and np.array_equal(
                self._last_plan[0], ego_plan, equal_nan=True) and np.array_equal(
                self._last_plan[1], nv_plan, equal_nan=True):
            return
        self._last_plan = (ego_plan.copy(), nv_plan.copy())
        if self._shown is not None:
            mc.SetProperty(f"/plans/{self._shown}", "visible", False, t)
        self._shown = None
        if not np.all(np.isfinite(ego_plan)):  # no plan at this step (safe stop)
            return
        name = f"step_{self._count:03d}"
        self._count += 1
        z = np.full(self.N + 1, PLAN_Z_M)
        mc.SetLine(f"/plans/{name}/ego", np.vstack([ego_plan[:, 0], ego_plan[:, 3] * W, z]),
                   line_width=4.0, rgba=EGO_PLAN_RGBA)
        if np.all(np.isfinite(nv_plan)):
            y = np.full(self.N + 1, self.scenario.road.nv_lane * W + 0.3)
            mc.SetLine(f"/plans/{name}/nv", np.vstack([nv_plan[:, 0], y, z]),
                       line_width=4.0, rgba=NV_PLAN_RGBA)
        # Hidden before its step (a recording replays from t = 0), shown from now on.
        if t > 0:
            mc.SetProperty(f"/plans/{name}", "visible", False, 0.0)
        mc.SetProperty(f"/plans/{name}", "visible", True, t)
        self._shown = name
