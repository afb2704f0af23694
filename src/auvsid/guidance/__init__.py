"""Guidance: LOS, integral LOS and adaptive LOS path following on lines, circles and waypoints.

The path-planning half of the mission-control computer (seed §3, C2).

>>> from auvsid.guidance import LinePath, PathFollower
>>> f = PathFollower(LinePath((0.0, 0.0), (1000.0, 0.0)), law="los", delta=50.0)
>>> psi, z = f.step(0.0, 50.0, 0.1)      # 50 m east of a northward line: steer 45 deg left
>>> round(psi, 6)
-0.785398
"""

from __future__ import annotations

from auvsid.guidance.kernels import (
    alos_heading,
    alos_rate,
    circle_errors,
    ilos_heading,
    ilos_rate,
    line_errors,
    los_heading,
)
from auvsid.guidance.los import LAWS, PathFollower
from auvsid.guidance.paths import CirclePath, LinePath, WaypointPath

__all__ = [
    "PathFollower",
    "LAWS",
    "LinePath",
    "CirclePath",
    "WaypointPath",
    "line_errors",
    "circle_errors",
    "los_heading",
    "ilos_heading",
    "ilos_rate",
    "alos_heading",
    "alos_rate",
]
