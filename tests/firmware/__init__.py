"""mavplan against real autopilot firmware (ArduPilot and PX4 SITL builds), marked ``firmware``."""
