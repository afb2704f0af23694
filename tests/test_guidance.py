"""Guidance: path geometry, LOS laws, and their closed-loop behaviour on a kinematic vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.guidance import (
    CirclePath,
    LinePath,
    PathFollower,
    WaypointPath,
    circle_errors,
    ilos_rate,
    line_errors,
    los_heading,
)


def test_line_errors_geometry():
    # path heading east (pi/2); a vehicle 3 m north of it is on its port side: y_e = -3
    pi_p, y_e, s = line_errors(3.0, 10.0, 0.0, 0.0, 0.0, 100.0)
    assert pi_p == pytest.approx(math.pi / 2)
    assert y_e == pytest.approx(-3.0) and s == pytest.approx(10.0)
    # a diagonal path: rotation preserves distance
    pi_p, y_e, s = line_errors(1.0, 2.0, 0.0, 0.0, 10.0, 10.0)
    assert math.hypot(y_e, s) == pytest.approx(math.hypot(1.0, 2.0))
    assert y_e == pytest.approx((2.0 - 1.0) / math.sqrt(2))


def test_circle_errors_geometry():
    # clockwise (starboard turns): centre to starboard; inside the circle y_e > 0
    pi_p, y_e, phi = circle_errors(500.0, 300.0, 500.0, 500.0, 300.0, 1)
    assert y_e == pytest.approx(100.0)            # 200 m from the centre, R = 300
    assert phi == pytest.approx(-math.pi / 2)      # due west of the centre
    assert pi_p == pytest.approx(0.0)              # clockwise there means heading north
    pi_p, y_e, _ = circle_errors(500.0, 300.0, 500.0, 500.0, 300.0, -1)
    assert y_e == pytest.approx(-100.0) and pi_p == pytest.approx(-math.pi)


def test_los_points_back_to_the_path():
    assert los_heading(0.0, 50.0, 50.0) == pytest.approx(-math.pi / 4)
    assert los_heading(0.0, -1e6, 50.0) == pytest.approx(math.pi / 2, abs=1e-4)
    # the ILOS integrator rate is bounded by 1/2 (its anti-windup, eq. 12.109)
    ye = np.linspace(-1e4, 1e4, 2001)
    assert np.max(np.abs([ilos_rate(v, 0.0, 30.0, 1.0) for v in ye])) <= 0.5 + 1e-12


def _kinematic_run(path, law, beta=0.0, U=2.0, T=2000.0, h=0.1, x0=(0.0, 0.0), **kw):
    """Unicycle whose course is the commanded heading plus a constant crab angle beta."""
    f = PathFollower(path, law=law, **kw)
    x, y = x0
    ye = np.empty(int(T / h))
    for k in range(ye.size):
        psi, _ = f.step(x, y, h, k * h)
        x += h * U * math.cos(psi + beta)
        y += h * U * math.sin(psi + beta)
        ye[k] = f.y_e
    return ye, f


def test_plain_los_leaves_the_crab_offset_ilos_and_alos_remove_it():
    # a 0.1 rad crab (e.g. a cross current): plain LOS settles where atan(y_e/Delta) = beta,
    # so y_e = Delta tan(beta) (Fossen 2021 §12.4.2); ILOS and ALOS drive it to zero.
    beta, delta = 0.1, 30.0
    line = LinePath((0.0, 0.0), (1e5, 0.0))
    ye, _ = _kinematic_run(line, "los", beta=beta, delta=delta, x0=(0.0, 40.0))
    assert ye[-1] == pytest.approx(delta * math.tan(beta), rel=1e-6)
    ye, _ = _kinematic_run(LinePath((0.0, 0.0), (1e5, 0.0)), "ilos", beta=beta, delta=delta,
                           kappa=1.0, x0=(0.0, 40.0))
    assert abs(ye[-1]) < 1e-3
    ye, f = _kinematic_run(LinePath((0.0, 0.0), (1e5, 0.0)), "alos", beta=beta, delta=delta,
                           gamma=2e-3, x0=(0.0, 40.0), T=4000.0)
    assert abs(ye[-1]) < 1e-2
    assert f.y_int == pytest.approx(beta, abs=1e-3)   # the crab-angle estimate converges


def test_ilos_follows_the_seed_circle_kinematically():
    c = CirclePath((500.0, 500.0), 300.0, depth=10.0)
    ye, f = _kinematic_run(c, "ilos", U=2.5, T=1500.0, delta=30.0, kappa=1.0)
    assert np.max(np.abs(ye[-3000:])) < 0.05
    # along-track progress: the arc length travelled, unwrapped past a full turn
    assert f.s > 2 * math.pi * 300.0


def test_alos_projection_bounds_the_estimate():
    f = PathFollower(LinePath((0.0, 0.0), (1e4, 0.0)), law="alos", gamma=1.0, beta_max=0.2)
    for _ in range(100):
        f.step(0.0, 500.0, 1.0)
    assert f.y_int == pytest.approx(0.2)


def test_waypoints_switch_inside_the_acceptance_circle():
    wp = WaypointPath([[100.0, 0.0, 5.0], [100.0, 100.0, 8.0]], acceptance_radius=[5.0, 2.0])
    f = PathFollower(wp, law="los", delta=20.0)
    x, y, h = 0.0, 0.0, 0.1
    for k in range(5000):
        psi, z_ref = f.step(x, y, h, k * h)
        if wp.done:
            break
        x += h * 2.0 * math.cos(psi)
        y += h * 2.0 * math.sin(psi)
    assert wp.done
    assert np.all(wp.reached_dist <= wp.radii)
    assert np.all(np.isfinite(wp.reached_t)) and wp.reached_t[0] < wp.reached_t[1]
    assert wp.reached_t[0] == pytest.approx((100.0 - 5.0) / 2.0, abs=0.2)
    assert z_ref == 8.0


def test_path_input_errors():
    with pytest.raises(InputError, match="radius must be finite and > 0"):
        CirclePath((0.0, 0.0), 0.0)
    with pytest.raises(InputError, match="waypoints contains NaN"):
        WaypointPath([[0.0, math.nan]])
    with pytest.raises(InputError, match=r"shape \(n, 2\) or \(n, 3\)"):
        WaypointPath([1.0, 2.0])
    with pytest.raises(InputError, match="acceptance_radius"):
        WaypointPath([[1.0, 2.0]], acceptance_radius=0.0)
    with pytest.raises(InputError, match="line start and end must differ"):
        LinePath((1.0, 1.0), (1.0, 1.0))
    with pytest.raises(InputError, match="guidance law must be one of"):
        PathFollower(LinePath((0, 0), (1, 0)), law="pursuit")
