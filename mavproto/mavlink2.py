"""Speak MAVLink 2 everywhere, whatever imported pymavlink first.

pymavlink's ``mavutil`` picks MAVLink 1 or 2 message classes from the
MAVLINK20 environment variable when it is first imported, while ``mavwp``
reads the variable on every call. Setting the variable and realigning the
dialect here (import this module before using ``mavutil``) keeps the two in
step, so connections sign and carry MAVLink 2 fields and ``mavwp`` still loads
files in the same process.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

if float(mavutil.mavlink.WIRE_PROTOCOL_VERSION) < 2:
    mavutil.set_dialect(mavutil.current_dialect)

__all__ = ["mavutil"]
