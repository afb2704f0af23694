"""Monte Carlo coverage of the calibration's 95 % intervals (``auvsid.parallel.calibration``).

Eight 30 s logs of REMUS 100 (Fossen's file) with yaw damping x1.3, yaw added mass x0.75,
rudder lift x1.25, the thrust coefficient x0.8 and the propeller lag x2, 30 dB
errors-in-variables noise on the commands and the velocities and process noise, calibrated
from the unperturbed file: the intervals estimate +- 1.96 sigma (Gauss-Newton with the
residuals' colour) cover the truth at about the nominal level. The same design with M = 100
logs on a Dask cluster is the bench (``bench/calibrate.py``, ``coverage``), whose figure the
README quotes; here M = 8 (40 intervals) and a bound with margin. (A 15 s design with three
coefficients under-covers, about 0.88 over 40 logs: K_T0's EIV bias from the noisy
propeller command is then comparable with its sigma.)
"""

from __future__ import annotations

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.parallel.calibration import calibration_coverage, wilson_interval
from auvsid.sim import NoiseSpec, load_vehicle
from auvsid.sim.coefficients import coefficient_values, with_coefficients

PRIOR = load_vehicle("remus100-fossen")
FACTORS = {"damping.linear[5]": 1.3, "added_mass.diagonal[5]": 0.75,
           "actuators.delta_r.C_L_delta": 1.25, "actuators.n.map.K_T0": 0.8,
           "actuators.n.time_constant_s": 2.0}
TRUTH = dict(zip(FACTORS, map(float, coefficient_values(PRIOR, list(FACTORS))
                              * np.array(list(FACTORS.values()))), strict=True))
NOISE = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], input_snr_db=30.0,
                  output_snr_db=30.0)
N, DT = 600, 0.05
_T = np.arange(N) * DT
COMMANDS = np.c_[np.where(_T < 15, 1000.0, 1400.0), 0.15 * np.sign(np.sin(2 * np.pi * _T / 10)),
                 0.05 * np.sign(np.sin(2 * np.pi * _T / 7))]
KW = {"nu0": [1.5, 0, 0, 0, 0, 0], "eta0": [0, 0, 30.0, 0, 0, 0]}


def study(n_runs, **kw):
    return calibration_coverage(with_coefficients(PRIOR, TRUTH), PRIOR, TRUTH, COMMANDS, DT,
                                noise=NOISE, n_runs=n_runs, seed=7, **KW, **kw)


@pytest.fixture(scope="module")
def res():
    return study(8)


def test_intervals_cover_the_truth_at_about_the_nominal_level(res):
    assert res["n_ok"] == 8 and res["failed"] == {}
    assert res["z"].shape == (8, 5)
    assert res["coverage"] >= 0.85, res["coverage_per_coefficient"]
    lo, hi = res["coverage_interval"]
    assert lo <= res["coverage"] <= hi and hi > 0.95  # consistent with the nominal 0.95
    # sigma is neither far too small nor far too large: normalised errors of unit spread
    assert 0.6 < res["std_normalised_error"] < 1.5


@pytest.mark.slow
def test_twenty_logs_cover_at_least_ninety_percent():
    """Twenty logs (100 intervals): coverage >= 90 %, and the sigmas are the spread, not
    merely wide."""
    big = study(20)
    assert big["n_ok"] == 20 and big["coverage"] >= 0.90, big["z"].round(2)
    assert 0.6 < big["std_normalised_error"] < 1.5


def test_runs_keep_their_seeds_when_the_study_grows(res):
    small = study(3)
    assert np.array_equal(small["z"], res["z"][:3])


def test_wilson_interval_reference_values():
    # Wilson (1927): 95 of 100 at 95 % -> [0.8883, 0.9785]; 0 of 10 -> [0, 0.2775]
    assert wilson_interval(95, 100) == pytest.approx((0.88825, 0.97847), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-4)


def test_bad_input_is_one_line():
    with pytest.raises(InputError, match="n_runs"):
        study(0)
    with pytest.raises(InputError, match="level"):
        study(2, level=1.2)
    # inputs every run shares are checked once, before any task runs
    bad = COMMANDS.copy()
    bad[5, 0] = np.nan
    for cmds, words in ((COMMANDS[:, :2], "3 columns"), (bad, "NaN")):
        with pytest.raises(InputError, match=words):
            calibration_coverage(PRIOR, PRIOR, TRUTH, cmds, DT, noise=NOISE, n_runs=2)
    with pytest.raises(InputError, match="damping.linear"):
        calibration_coverage(PRIOR, PRIOR, {"damping.lineer[5]": 1.0}, COMMANDS, DT,
                             noise=NOISE, n_runs=2)
