"""Planned paths: straight lines, circles, and waypoint lists with acceptance radii.

A path answers, for a horizontal position ``(x, y)``, the path angle ``pi_p``, the signed
cross-track error ``y_e`` (+ to starboard of the path direction), the along-track progress
``s`` and the depth set point of the current leg (see :mod:`auvsid.guidance.kernels`).
Waypoint lists also switch legs when the vehicle enters the acceptance circle of the active
waypoint (Fossen 2021 §12.3.1, circle of acceptance) and record when each was reached.

>>> from auvsid.guidance.paths import CirclePath
>>> c = CirclePath(center=(500.0, 500.0), radius=300.0, depth=10.0)
>>> pi_p, y_e, s, z = c.errors(200.0, 500.0)     # due south of the centre, on the circle
>>> round(y_e, 9), z
(0.0, 10.0)
"""

from __future__ import annotations

import math

import numpy as np

from auvsid._validation import InputError, as_matrix, check_positive
from auvsid.guidance.kernels import circle_errors, line_errors

__all__ = ["LinePath", "CirclePath", "WaypointPath"]


def _check_depth(name: str, z) -> float:
    try:
        v = float(z)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number (m, positive down), got {z!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    return v


class LinePath:
    """Straight line from ``start`` to ``end`` (m, NED) at constant ``depth`` (m)."""

    kind = "line"

    def __init__(self, start, end, depth: float = 0.0):
        p = as_matrix("line end points", [start, end], 2)
        if np.hypot(*(p[1] - p[0])) <= 0:
            raise InputError("line start and end must differ")
        self.p0 = (float(p[0, 0]), float(p[0, 1]))
        self.p1 = (float(p[1, 0]), float(p[1, 1]))
        self.depth = _check_depth("depth", depth)
        self.done = False

    def errors(self, x: float, y: float) -> tuple[float, float, float, float]:
        """``(pi_p, y_e, s, z_ref)`` at ``(x, y)``."""
        pi_p, y_e, s = line_errors(x, y, *self.p0, *self.p1)
        return pi_p, y_e, s, self.depth

    def cross_track(self, x: float, y: float) -> float:
        """Cross-track error (m) at ``(x, y)``, without touching the path's state."""
        return line_errors(x, y, *self.p0, *self.p1)[1]

    def sample(self, n: int = 200) -> np.ndarray:
        """Points ``(n, 3)`` = [x y z] on the path, for plots."""
        a = np.linspace(0.0, 1.0, n)[:, None]
        xy = (1 - a) * np.array(self.p0) + a * np.array(self.p1)
        return np.column_stack([xy, np.full(n, self.depth)])


class CirclePath:
    """Circle of ``radius`` (m) about ``center`` (m, NED) at ``depth``; ``direction`` +1 is
    clockwise seen from above (starboard turn, psi increasing), -1 counter-clockwise."""

    kind = "circle"

    def __init__(self, center, radius: float, depth: float = 0.0, direction: int = 1):
        c = as_matrix("center", [center], 2)
        self.center = (float(c[0, 0]), float(c[0, 1]))
        self.radius = check_positive("radius", radius)
        self.depth = _check_depth("depth", depth)
        if direction not in (1, -1):
            raise InputError(f"direction must be +1 (clockwise) or -1, got {direction!r}")
        self.direction = int(direction)
        self.done = False
        self._phi0: float | None = None
        self._phi_prev = 0.0
        self._turns = 0.0

    def errors(self, x: float, y: float) -> tuple[float, float, float, float]:
        """``(pi_p, y_e, s, z_ref)``; ``s`` is the arc length travelled since the first call."""
        pi_p, y_e, phi = circle_errors(x, y, *self.center, self.radius, self.direction)
        if self._phi0 is None:
            self._phi0 = self._phi_prev = phi
        d = phi - self._phi_prev
        if d > math.pi:  # unwrap the polar angle
            self._turns -= 2.0 * math.pi
        elif d < -math.pi:
            self._turns += 2.0 * math.pi
        self._phi_prev = phi
        s = self.direction * (phi + self._turns - self._phi0) * self.radius
        return pi_p, y_e, s, self.depth

    def cross_track(self, x: float, y: float) -> float:
        """Cross-track error (m) at ``(x, y)``, without touching the path's state."""
        return circle_errors(x, y, *self.center, self.radius, self.direction)[1]

    def sample(self, n: int = 361) -> np.ndarray:
        """Points ``(n, 3)`` = [x y z] on the circle, for plots."""
        a = np.linspace(0.0, 2.0 * np.pi, n)
        return np.column_stack([self.center[0] + self.radius * np.cos(a),
                                self.center[1] + self.radius * np.sin(a),
                                np.full(n, self.depth)])


class WaypointPath:
    """Waypoints ``(n, 3)`` = [x y z] (or ``(n, 2)`` with ``depth``), each with an acceptance
    radius; legs are straight lines from the previous waypoint (the first from the start).

    Parameters
    ----------
    points : array_like, shape (n_waypoints, 2) or (n_waypoints, 3)
        Waypoint positions (m, NED, z positive down).
    acceptance_radius : float or array_like (n_waypoints,)
        Circle of acceptance of each waypoint (m).
    depth : float, optional
        Depth of all waypoints when ``points`` has two columns.
    start : (x, y), optional
        Start of the first leg; by default the position of the first :meth:`errors` call.

    Attributes
    ----------
    reached_t : ndarray (n_waypoints,)
        Time each waypoint was reached (NaN until then); the runner records it.
    reached_dist : ndarray (n_waypoints,)
        Distance to the waypoint when its leg switched (m).
    """

    kind = "waypoints"

    def __init__(self, points, acceptance_radius=10.0, depth: float | None = None,
                 start=None):
        p = np.asarray(points, dtype=float) if not isinstance(points, np.ndarray) else points
        if p.ndim != 2 or p.shape[1] not in (2, 3):
            raise InputError(f"waypoints must have shape (n, 2) or (n, 3), got {np.shape(p)}")
        p = as_matrix("waypoints", p, p.shape[1])
        if p.shape[1] == 2:
            z = 0.0 if depth is None else _check_depth("depth", depth)
            p = np.column_stack([p, np.full(len(p), z)])
        self.points = p
        r = np.broadcast_to(np.asarray(acceptance_radius, dtype=float), (len(p),)).copy()
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise InputError("acceptance_radius must be finite and > 0 for every waypoint")
        self.radii = r
        self.start = None if start is None else tuple(float(v) for v in start)
        self.active = 0
        self.done = False
        self.reached_t = np.full(len(p), np.nan)
        self.reached_dist = np.full(len(p), np.nan)
        self._leg0: tuple[float, float] | None = self.start

    def legs_from(self, start) -> np.ndarray:
        """Leg start points ``(n, 2)``: ``start`` then every waypoint but the last."""
        return np.vstack([np.asarray(start, dtype=float)[None, :2], self.points[:-1, :2]])

    def update(self, x: float, y: float, t: float) -> None:
        """Switch to the next leg when ``(x, y)`` is inside the active acceptance circle."""
        if self.done:
            return
        k = self.active
        d = math.hypot(self.points[k, 0] - x, self.points[k, 1] - y)
        if d <= self.radii[k]:
            self.reached_t[k] = t
            self.reached_dist[k] = d
            self._leg0 = (float(self.points[k, 0]), float(self.points[k, 1]))
            if k + 1 < len(self.points):
                self.active = k + 1
            else:
                self.done = True

    def errors(self, x: float, y: float) -> tuple[float, float, float, float]:
        """``(pi_p, y_e, s, z_ref)`` against the active leg; after the last waypoint the last
        leg is extended (the vehicle holds its course)."""
        if self._leg0 is None:
            self._leg0 = (x, y)
        k = self.active
        x1, y1 = float(self.points[k, 0]), float(self.points[k, 1])
        x0, y0 = self._leg0
        if math.hypot(x1 - x0, y1 - y0) == 0.0:  # leg of zero length: aim at the waypoint
            x0, y0 = x, y
            if math.hypot(x1 - x0, y1 - y0) == 0.0:
                x0, y0 = x1 - 1.0, y1
        pi_p, y_e, s = line_errors(x, y, x0, y0, x1, y1)
        return pi_p, y_e, s, float(self.points[k, 2])

    def cross_track(self, x: float, y: float) -> float:
        """Cross-track error (m) at ``(x, y)`` against the active leg (0 before the first
        :meth:`errors` call), without touching the path's state."""
        if self._leg0 is None:
            return 0.0
        k = self.active
        x1, y1 = float(self.points[k, 0]), float(self.points[k, 1])
        x0, y0 = self._leg0
        if math.hypot(x1 - x0, y1 - y0) == 0.0:
            return 0.0
        return line_errors(x, y, x0, y0, x1, y1)[1]

    def sample(self, n: int = 0) -> np.ndarray:
        """The waypoint polyline ``(n_points, 3)`` (with the start if known), for plots."""
        if self.start is not None:
            return np.vstack([[*self.start, self.points[0, 2]], self.points])
        return self.points.copy()
