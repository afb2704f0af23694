"""Dead reckoning through the kinematics: exact against the simulator's own pose."""

from __future__ import annotations

import numpy as np
import pytest

from auvsid import signals
from auvsid._validation import InputError
from auvsid.navigation import calibrated_dead_reckoning, dead_reckon
from auvsid.sim import Simulator, load_vehicle


def test_straight_line_and_circle_closed_form():
    eta = dead_reckon(np.tile([2.0, 0, 0, 0, 0, 0], (11, 1)), dt=0.5, eta0=[1, 2, 3, 0, 0, 0])
    np.testing.assert_allclose(eta[-1], [11.0, 2.0, 3.0, 0, 0, 0], atol=1e-12)
    # circle: u = 1 m/s, r = 0.02 rad/s -> radius 50 m, centre at (0, 50)
    eta = dead_reckon(np.tile([1.0, 0, 0, 0, 0, 0.02], (3001, 1)), dt=0.1)
    np.testing.assert_allclose(np.hypot(eta[:, 0], eta[:, 1] - 50.0), 50.0, atol=1e-6)
    assert eta[-1, 5] == pytest.approx(0.02 * 300.0)


def test_true_velocities_reproduce_the_simulated_pose():
    """Two independent routes: the simulator integrates (eta, nu) jointly with RK4; dead
    reckoning integrates the logged nu alone. Agreement within the ZOH discretisation."""
    veh = load_vehicle("remus100-fossen")
    sim = Simulator(veh, dt=0.02, seed=1)
    log = sim.run(signals.design_commands("multisine", 300.0, 0.02, seed=1, vehicle=veh))
    eta = dead_reckon(log.nu, 0.02, log.eta[0])
    travelled = np.sum(np.linalg.norm(np.diff(log.eta[:, :2], axis=0), axis=1))
    err = np.max(np.linalg.norm(eta[:, :3] - log.eta[:, :3], axis=1))
    assert err < 1e-3 * travelled  # < 0.1 % of the ~500 m run
    assert np.max(np.abs(eta[:, 3:] - log.eta[:, 3:])) < 2e-3


def test_calibration_restarts_from_the_true_pose():
    nu = np.tile([1.0, 0, 0, 0, 0, 0], (101, 1))
    eta_true = np.zeros((101, 6))
    eta_true[:, 1] = 5.0  # the truth is 5 m east all along
    t = np.arange(101) * 0.1
    eta = calibrated_dead_reckoning(nu, eta_true, 0.1, t, t_fix=5.0)
    assert eta[49, 1] == 5.0 and eta[50, 0] == pytest.approx(0.0)  # restarted at the fix
    assert eta[-1, 0] == pytest.approx(5.0)
    with pytest.raises(InputError, match="outside the record"):
        calibrated_dead_reckoning(nu, eta_true, 0.1, t, t_fix=50.0)


def test_bad_input():
    with pytest.raises(InputError, match="6 columns"):
        dead_reckon(np.zeros((5, 3)), 0.1)
    with pytest.raises(InputError, match="dt"):
        dead_reckon(np.zeros((5, 6)), 0.0)
