"""Road geometry shared by the formulation, the metrics and any composed system.

Lane coordinate l: 0 is the acceleration (on-ramp) lane, 1 the main lane the NV drives in
(``RoadParams.nv_lane``); one lane unit is ``RoadParams.lane_width_m`` metres.  Positions s are
the cars' centres along the road [m]; both cars are ``VehicleParams.length_m`` x ``width_m``
rectangles.
"""

from __future__ import annotations

import numpy as np

from .params import RoadParams, VehicleParams


def lane_thresholds(vehicle: VehicleParams, road: RoadParams) -> tuple[float, float]:
    """(l_in, l_clear) in lane units: the ego's body is out of the NV's lane for l <= l_in and
    fully out of the acceleration lane for l >= l_clear."""
    half = 0.5 * vehicle.width_m / road.lane_width_m
    return 0.5 - half, 0.5 + half


def collides(s_ego, l_ego, s_nv, l_nv, vehicle: VehicleParams, road: RoadParams):
    """Whether the two car rectangles overlap (elementwise over arrays; a bool for scalars).

    Laterally they overlap when the lane offset times the lane width is below the car width,
    longitudinally when the centres are closer than one car length (touching is no collision).
    """
    lat = np.abs(np.asarray(l_ego, float) - l_nv) * road.lane_width_m < vehicle.width_m
    lon = np.abs(np.asarray(s_ego, float) - np.asarray(s_nv, float)) < vehicle.length_m
    return lat & lon
