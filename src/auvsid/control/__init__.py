"""Motion control: propeller-speed, heading (integral SMC or PID) and depth autopilots.

The motion-control computer of the platform (seed §3, C3). Gains are stored per vehicle
parameter set in ``auvsid/control/gains/<name>.toml`` (Fossen's for
remus100-fossen; ``docs/theory/control.md``).

>>> from auvsid.control import Autopilot
>>> ap = Autopilot("remus100-fossen", n_max=1525.0, delta_max=0.2618)
>>> ap.gains.heading.law
'ismc'
"""

from __future__ import annotations

from auvsid.control.autopilot import (
    STATE_NAMES,
    Autopilot,
    DepthAutopilot,
    HeadingAutopilot,
    SpeedAutopilot,
)
from auvsid.control.gains import AutopilotGains, available_gains, load_gains

__all__ = [
    "Autopilot",
    "SpeedAutopilot",
    "HeadingAutopilot",
    "DepthAutopilot",
    "AutopilotGains",
    "load_gains",
    "available_gains",
    "STATE_NAMES",
]
