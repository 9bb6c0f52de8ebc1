"""What the ground station and the simulated autopilot both speak.

Mission items (:mod:`mavproto.items`), MAV_MISSION_RESULT (:mod:`mavproto.results`),
the MAVLink 2 wire codec (:mod:`mavproto.wire`, :mod:`mavproto.mavlink2`),
signing keys (:mod:`mavproto.signing`) and the autopilot profiles
(:mod:`mavproto.profiles`): how each autopilot stores and hands back what it is
sent. ``groundstation`` and ``sitl_mock`` import this package; it imports
neither.
"""
