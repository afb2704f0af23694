"""auvsid.calibrate(..., start=...): the start of the output-error fit where the prior is poor.

A prior ten times off on eight REMUS 100 coefficients (Fossen's file is the truth): its free
runs leave the data so far that output error from the prior does not find the basin, while
a first fit on one-second windows of the same log (multiple shooting) does, and the final fit
then recovers every coefficient of the noise-free log exactly. The windows never straddle a
log (checked by construction); a start given as predicted outputs equal to the measured ones
is the same computation as ``start="shooting"``; bad starts are one line.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.calibrate import calibrate
from auvsid.calibrate.engine import shooting_windows, start_targets
from auvsid.calibrate.logs import as_cal_logs
from auvsid.sim import Simulator, load_vehicle
from auvsid.sim.coefficients import coefficient_values, with_coefficients

TRUTH = load_vehicle("remus100-fossen")
FREE = ["damping.linear[4]", "damping.linear[5]", "added_mass.diagonal[4]",
        "added_mass.diagonal[5]", "actuators.delta_r.C_L_delta", "actuators.delta_s.C_L_delta",
        "actuators.n.map.K_T0", "damping.linear[2]"]
#: the prior: each coefficient x0.1 or x10 of the truth
FACTORS = [0.1, 10.0, 0.1, 10.0, 0.1, 10.0, 0.1, 10.0]


def _log(duration=20.0, dt=0.05, phase=1.0):
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    cmd = np.c_[np.where(t < duration / 2, 1000.0, 1400.0),
                0.15 * np.sign(np.sin(2 * np.pi * t / 8)),
                0.1 * np.sign(np.sin(2 * np.pi * t / 6 + phase))]
    return Simulator(TRUTH, dt=dt).run(cmd, nu0=[1.5, 0, 0, 0, 0, 0], eta0=[0, 0, 30.0, 0, 0, 0])


@pytest.fixture(scope="module")
def case():
    truth = dict(zip(FREE, map(float, coefficient_values(TRUTH, FREE)), strict=True))
    poor = with_coefficients(TRUTH, {k: v * f for (k, v), f in
                                     zip(truth.items(), FACTORS, strict=True)})
    return _log(), truth, poor


def test_shooting_start_recovers_what_the_prior_start_cannot(case):
    log, truth, poor = case
    plain = calibrate(log, poor, FREE)
    started = calibrate(log, poor, FREE, start="shooting")
    err_plain = plain.relative_error(truth)
    err = started.relative_error(truth)
    assert max(err_plain.values()) > 0.3  # output error from the prior stays far off
    assert all(started.identifiable.values())
    assert max(err.values()) < 1e-3  # noise-free: exact recovery
    stages = started.provenance["options"]["stages"]
    assert stages[0]["stage"].startswith("start: ") and stages[0]["windows"] == 20
    assert started.provenance["options"]["start"] == "shooting"


def test_windows_stay_inside_their_log():
    logs = as_cal_logs([_log(3.0), _log(2.3, phase=2.0)], TRUTH)
    wins, parents = shooting_windows(logs, window_s=1.0, max_windows=60)
    # 60 + 46 samples, 20-sample windows: 3 in the first log, 2 in the second
    assert parents == [0, 0, 0, 1, 1]
    for w, i in zip(wins, parents, strict=True):
        lg = logs[i]
        a, b = map(int, w.name[len(lg.name) + 1:-1].split(":"))
        assert b - a == 20 and b <= len(lg)
        np.testing.assert_array_equal(w.cmds, lg.cmds[a:b])
        np.testing.assert_array_equal(w.y, lg.y[a:b])
        np.testing.assert_array_equal(w.x0[lg.idx], lg.y[a])
        np.testing.assert_array_equal(w.act0, lg.act0 if a == 0 else lg.cmds[a])
    few, _ = shooting_windows(logs, window_s=0.25, max_windows=4)
    assert len(few) == 4 and few[0].name.endswith("[0:5]") and few[-1].name.endswith("[40:45]")


def test_predictions_equal_to_the_data_are_the_shooting_start():
    log = _log(6.0)
    poor = with_coefficients(TRUTH, {"damping.linear[5]": 10 * float(
        coefficient_values(TRUTH, ["damping.linear[5]"])[0])})
    a = calibrate(log, poor, ["damping.linear[5]"], start="shooting", max_nfev=20)
    b = calibrate(log, poor, ["damping.linear[5]"], start=[log.nu_meas.copy()], max_nfev=20)
    assert a.estimates == b.estimates
    assert b.provenance["options"]["start"] == "model prediction"


def test_bad_starts_are_one_line():
    log = _log(3.0)
    logs = as_cal_logs(log, TRUTH)
    with pytest.raises(InputError, match="start must be 'prior', 'shooting'"):
        calibrate(log, TRUTH, ["damping.linear[5]"], start="subspace")
    with pytest.raises(InputError, match="2 predicted output arrays for 1 logs"):
        start_targets([log.nu_meas, log.nu_meas], logs)
    with pytest.raises(InputError, match=r"has shape \(60, 3\), the log's measured"):
        start_targets([log.nu_meas[:, :3]], logs)
    bad = log.nu_meas.copy()
    bad[5, 2] = np.nan
    with pytest.raises(InputError, match="contains NaN"):
        start_targets([bad], logs)

    class Broken:
        def simulate(self, u, y_init=None):
            raise ValueError("wrong input width")

    with pytest.raises(InputError, match="model's free run of log0 failed"):
        start_targets(Broken(), logs)
    with pytest.raises(InputError, match="start_window must be a positive"):
        calibrate(log, TRUTH, ["damping.linear[5]"], start="shooting", start_window=0.0)
