"""Flight mode numbers (HEARTBEAT.custom_mode) of the supported autopilots, declared once.

The ground station switches to AUTO with them (:attr:`AutopilotProfile.auto_custom_mode`)
and the simulator reports its mode with them.
"""

from __future__ import annotations

# ArduPlane Mode::Number (ArduPlane/mode.h).
PLANE_MODES = {
    "manual": 0,
    "circle": 1,
    "stabilize": 2,
    "fbwa": 5,
    "auto": 10,
    "rtl": 11,
    "loiter": 12,
    "guided": 15,
}
# ArduCopter Mode::Number (ArduCopter/mode.h).
COPTER_MODES = {"stabilize": 0, "auto": 3, "guided": 4, "loiter": 5, "rtl": 6}

# PX4 custom_mode: main mode << 16 | sub mode << 24 (px4_custom_mode.h).
PX4_MAIN_MANUAL, PX4_MAIN_AUTO = 1, 4  # PX4_CUSTOM_MAIN_MODE_MANUAL, _AUTO
PX4_AUTO_SUB = {"loiter": 3, "auto": 4, "rtl": 5}  # PX4_CUSTOM_SUB_MODE_AUTO_LOITER, ...


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode for a main mode and (in AUTO) a sub mode."""
    return (main << 16) | (sub << 24)


PX4_AUTO_MISSION = px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_SUB["auto"])
