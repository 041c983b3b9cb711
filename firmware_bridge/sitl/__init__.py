"""The simulated vehicle as a MAVLink autopilot (docs/mavlink.md): autopilot.py (the scheduler),
commands.py, params.py (the PARAM protocol), guided.py (the GUIDED adapter), streams.py, lockstep.py,
health.py, sensors.py, battery.py."""

from firmware_bridge.sitl.autopilot import SitlAutopilot, SitlConfig, SitlStats
from firmware_bridge.sitl.lockstep import LOCKSTEP_COMMAND
from firmware_bridge.sitl.streams import DEFAULT_RATES_HZ, STREAM_NAMES, STREAMS

__all__ = ["SitlAutopilot", "SitlConfig", "SitlStats", "LOCKSTEP_COMMAND", "DEFAULT_RATES_HZ", "STREAM_NAMES",
           "STREAMS"]
