"""A vehicle's waypoint guidance: which law its autopilot flies and with what parameters.

The value a scenario gives each vehicle (:class:`planner.scenario.Vehicle`); the law itself,
ArduPlane's L1 controller, is :mod:`planner.tracks.flight`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from planner.bounds import Number

#: Default roll time constant, s (AP_RollController: gains.tau, RLL2SRV_TCONST default 0.5).
ROLL_TIME_CONSTANT = 0.5
#: NAVL1_XTRACK_I default (AP_L1_Control var_info).
XTRACK_I_GAIN = 0.02
#: ArduPlane WP_RADIUS default, m.
WP_RADIUS = 90.0


@dataclass(frozen=True)
class Guidance:
    """A vehicle's waypoint guidance: ArduPlane's L1 controller (NAVL1_PERIOD, NAVL1_DAMPING).

    Scenario form: ``guidance: {law: l1, period: 20, damping: 0.75, wp_radius: 90}``
    (ArduPlane's defaults). ``xtrack_i`` is NAVL1_XTRACK_I, ``roll_tau`` the roll time
    constant.
    """

    # The bounds (a scenario file's, planner.load) are AP_L1_Control's var_info ranges.
    law: Literal["l1"] = "l1"
    period: Annotated[float, Number(gt=0, le=60)] = 20.0  # s, NAVL1_PERIOD
    damping: Annotated[float, Number(gt=0, le=1)] = 0.75  # NAVL1_DAMPING
    # m, WP_RADIUS: acceptance of items without param2
    wp_radius: Annotated[float, Number(gt=0, le=10000)] = WP_RADIUS
    xtrack_i: float = XTRACK_I_GAIN
    roll_tau: float = ROLL_TIME_CONSTANT

    def l1_distance(self, speed: float) -> float:
        """L1 distance, m: ``damping * period * speed / pi`` (AP_L1_Control::update_waypoint)."""
        return self.damping * self.period * speed / math.pi

    def turn_distance(self, wp_radius: float, speed: float, turn_angle_deg: float) -> float:
        """How early an item is taken for a turn of this angle, m.

        ``AP_L1_Control::turn_distance(wp_radius, turn_angle)``: min(WP_RADIUS, L1)
        for 90 degrees or more, linearly less for smaller turns (EAS2TAS taken as 1).
        """
        distance_90 = min(wp_radius, self.l1_distance(speed))
        turn = abs(turn_angle_deg)
        return distance_90 if turn >= 90.0 else distance_90 * turn / 90.0

    def acceptance(
        self, param2: float, wp_radius: float, speed: float, turn_angle_deg: float
    ) -> float:
        """An item's acceptance distance, m (``Plane::verify_nav_wp``): param2 if set,
        otherwise :meth:`turn_distance`."""
        if param2 > 0:
            return float(param2)
        return self.turn_distance(wp_radius, speed, turn_angle_deg)
