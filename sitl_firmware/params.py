"""Firmware parameters derived from a scenario vehicle, where the firmware has one.

- ``speed`` (true airspeed): ArduPlane AIRSPEED_CRUISE, PX4 FW_AIRSPD_TRIM, both as the
  equivalent airspeed at the mission's altitude (the minimum and maximum airspeeds
  widened to hold it).
- ``max_turn_rate``: the bank of a level turn at TURN_RATE_FRACTION of that rate,
  atan(V 0.85 w / g): ArduPlane ROLL_LIMIT_DEG, PX4 FW_R_LIM.
- ``guidance.period`` / ``damping``: ArduPlane NAVL1_PERIOD / NAVL1_DAMPING; PX4 flies
  NPFG, not L1: NPFG_PERIOD / NPFG_DAMPING.
- ``guidance.wp_radius``: ArduPlane WP_RADIUS, PX4 NAV_ACC_RAD.
- ``system_id``: ArduPilot SYSID_THISMAV (``--sysid``), PX4 MAV_SYS_ID.
- ``position``, ``heading``: ArduPilot ``--home LAT,LON,ALT,HDG``; PX4 PX4_HOME_LAT /
  LON / ALT (its SIH simulator has no start heading).

No firmware parameter: ``range``, ``cost_weight``, ``capabilities`` (planning only).
Copters get their acceptance radius (WPNAV_RADIUS, cm / NAV_ACC_RAD) and speed
(WPNAV_SPEED, cm/s / MPC_XY_CRUISE) and the system id.
"""

from __future__ import annotations

import math

from planner.scenario import Vehicle

G = 9.80665  # m/s^2
# The firmware limits bank, not turn rate; the same bank turns faster as the airspeed dips in
# a turn, and the roll loop overshoots its demand. Measured on ArduPlane 4.5.7 at 13 m/s with
# the bank of the full rate: up to 1.22 x the rate. The bank limit is that of this fraction
# of the scenario's rate, so the flown rate stays near the plan's.
TURN_RATE_FRACTION = 0.85

# ArduPlane's ROLL_LIMIT_DEG range (Parameters.cpp: 0..90) and PX4's FW_R_LIM (35..90).
_AP_ROLL = (10.0, 65.0)
_PX4_ROLL = (35.0, 65.0)


def bank_for_turn_rate(speed: float, turn_rate_deg: float) -> float:
    """Bank angle (deg) of a coordinated level turn at ``turn_rate_deg`` and ``speed``:
    w = g tan(phi) / V."""
    return math.degrees(math.atan(speed * math.radians(turn_rate_deg) / G))


def bank_limit_unheld(vehicle: Vehicle, kind: str) -> str | None:
    """Why the firmware ``kind`` cannot hold ``vehicle``'s turn rate (its bank limit has a
    floor above the bank that rate needs), or None when it can."""
    floor = _AP_ROLL[0] if kind == "ardupilot" else _PX4_ROLL[0]
    name = "ROLL_LIMIT_DEG" if kind == "ardupilot" else "FW_R_LIM"
    if _bank(vehicle) >= floor:
        return None
    return (
        f"{name} is at least {floor:g} deg, above the {_bank(vehicle):.1f} deg that "
        f"{vehicle.max_turn_rate:g} deg/s at {vehicle.speed:g} m/s needs"
    )


def _bank(vehicle: Vehicle) -> float:
    return bank_for_turn_rate(vehicle.speed, TURN_RATE_FRACTION * vehicle.max_turn_rate)


def _clip(value: float, bounds: tuple[float, float]) -> float:
    return min(max(value, bounds[0]), bounds[1])


def eas_for_tas(tas: float, altitude_amsl_m: float) -> float:
    """The equivalent airspeed of ``tas`` at ``altitude_amsl_m`` in the ISA troposphere:
    EAS = TAS sqrt(rho / rho0). Both autopilots take airspeed set-points as EAS
    (ArduPlane's AIRSPEED_CRUISE through AP_AHRS::get_EAS2TAS, PX4's FW_AIRSPD_TRIM as
    calibrated airspeed), while the planner's speed is the true one."""
    sigma = (1.0 - 2.25577e-5 * max(altitude_amsl_m, 0.0)) ** 4.2559
    return tas * math.sqrt(sigma)


def ardupilot_params(
    vehicle: Vehicle, frame: str = "plane", altitude_amsl_m: float = 0.0
) -> dict[str, float]:
    """Parameters for an ArduPilot vehicle flying as ``vehicle`` plans."""
    g = vehicle.guidance
    if frame != "plane":
        # ArduCopter: WPNAV_RADIUS and WPNAV_SPEED in cm, cm/s (AC_WPNav::var_info)
        return {"WPNAV_RADIUS": g.wp_radius * 100.0, "WPNAV_SPEED": vehicle.speed * 100.0}
    v = round(eas_for_tas(vehicle.speed, altitude_amsl_m), 2)
    return {
        "AIRSPEED_CRUISE": v,
        "AIRSPEED_MIN": min(10.0, round(0.75 * v, 1)),
        "AIRSPEED_MAX": max(30.0, round(1.4 * v, 1)),
        "ROLL_LIMIT_DEG": round(_clip(_bank(vehicle), _AP_ROLL), 1),
        "NAVL1_PERIOD": g.period,
        "NAVL1_DAMPING": g.damping,
        "WP_RADIUS": g.wp_radius,
    }


def px4_params(
    vehicle: Vehicle, frame: str = "airplane", altitude_amsl_m: float = 0.0
) -> dict[str, float]:
    """Parameters for a PX4 vehicle flying as ``vehicle`` plans."""
    g = vehicle.guidance
    if frame != "airplane":
        return {"NAV_ACC_RAD": g.wp_radius, "MPC_XY_CRUISE": vehicle.speed}
    v = round(eas_for_tas(vehicle.speed, altitude_amsl_m), 2)
    return {
        "FW_AIRSPD_TRIM": v,
        "FW_AIRSPD_MIN": min(10.0, round(0.75 * v, 1)),
        "FW_AIRSPD_MAX": max(20.0, round(1.4 * v, 1)),
        "FW_R_LIM": round(_clip(_bank(vehicle), _PX4_ROLL), 1),
        "NPFG_PERIOD": g.period,
        "NPFG_DAMPING": g.damping,
        "NAV_ACC_RAD": g.wp_radius,
    }
