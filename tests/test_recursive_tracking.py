"""Tracking an abrupt change of the poles: plain forgetting, and change detection with restart.

The system is ours (issue "Recursive identification that tracks a change"): 4 states, 2
inputs, 2 outputs, two complex pole pairs of modulus 0.93 and 0.82 that jump at sample
``JUMP`` to 0.72 and 0.55 (angles 0.35 and 1.1 rad/sample kept; B and C fixed), a coloured
input (first-order low pass, pole 0.7) and 25 dB errors-in-variables noise on the measured
inputs and outputs (noise std 10^(-25/20) of each channel's rms over the record).

Acceptance: three memory lengths 3/(1 - lambda) after the jump, the mean eigenvalue error
(Hungarian matching) of PM-EIV, RecursivePOMOESP and RPBSID with a residual CUSUM and restart
is within 1.5x that of a batch ``EIVMOESP(order=4, horizon=4)`` fit on the last 1/(1 - lambda)
samples, averaged over seeds (both sides on the same records), at lambda = 0.999 and 0.9995.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from auvsid.identify import EIVMOESP
from auvsid.recursive import PMEIV, RPBSID, ChangeDetection, RecursivePOMOESP
from systems import coloured_input

JUMP = 3000
N_INIT = 1000


def _rot(rho, ang):
    c, s = rho * np.cos(ang), rho * np.sin(ang)
    return np.array([[c, -s], [s, c]])


def jump_system(before=True):
    """(A, B, C) before or after the jump (block-diagonal A, fixed B and C)."""
    r1, r2 = (0.93, 0.82) if before else (0.72, 0.55)
    A = np.zeros((4, 4))
    A[:2, :2] = _rot(r1, 0.35)
    A[2:, 2:] = _rot(r2, 1.1)
    B = np.array([[1.0, 0.0], [0.0, 0.5], [0.3, 1.0], [0.8, -0.4]])
    C = np.array([[1.0, 0.0, 0.6, 0.0], [0.0, 0.7, 0.0, 1.0]])
    return A, B, C


def jump_data(seed, N, jump=JUMP, snr_db=25.0):
    """Measured (u, y) of the pole-jump system with EIV noise at ``snr_db``."""
    A0, B, C = jump_system(True)
    A1 = jump_system(False)[0]
    rng = np.random.default_rng(seed)
    u = coloured_input(rng, N, 2)
    x = np.zeros(4)
    y = np.empty((N, 2))
    for k in range(N):
        y[k] = C @ x
        x = (A0 if k < jump else A1) @ x + B @ u[k]
    k = 10 ** (-snr_db / 20)
    return (u + k * u.std(axis=0) * rng.standard_normal(u.shape),
            y + k * y.std(axis=0) * rng.standard_normal(y.shape))


def eig_err(ev, true):
    c = np.abs(np.asarray(ev)[:, None] - np.asarray(true)[None, :])
    i, j = linear_sum_assignment(c)
    return float(c[i, j].mean())


TRUE_AFTER = np.linalg.eigvals(jump_system(False)[0])


def make(name, lam, cd):
    if name == "PMEIV":
        return PMEIV(order=4, horizon=4, past=4, forgetting=lam, change_detection=cd)
    if name == "RecursivePOMOESP":
        return RecursivePOMOESP(order=4, horizon=4, forgetting=lam, change_detection=cd)
    return RPBSID(order=4, horizon=4, past=8, forgetting=lam, change_detection=cd)


def run_jump(name, lam, seed, cd):
    """(recursive error, batch error, estimator) at JUMP + 3 memory lengths."""
    mem = int(round(1 / (1 - lam)))
    N = JUMP + 3 * mem
    u, y = jump_data(seed, N)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = make(name, lam, cd).initialize(u[:N_INIT], y[:N_INIT])
        est.update_block(u[N_INIT:], y[N_INIT:])
        bat = EIVMOESP(order=4, horizon=4).fit(u[N - mem:], y[N - mem:]).model_
    return eig_err(est.eigenvalues_, TRUE_AFTER), eig_err(bat.eigenvalues(), TRUE_AFTER), est


ESTIMATORS = ("PMEIV", "RecursivePOMOESP", "RPBSID")
CD = ChangeDetection()


@pytest.mark.parametrize("name", ESTIMATORS)
def test_restart_after_jump_matches_batch_window_fast(name):
    """lambda = 0.999, two seeds: within 1.5x the batch window fit, one alarm after the jump."""
    rec, bat = [], []
    for seed in (0, 1):
        r, b, est = run_jump(name, 0.999, seed, CD)
        rec.append(r)
        bat.append(b)
        assert len(est.restarts_) >= 1 and all(a > JUMP for a in est.alarms_), est.alarms_
        assert est.alarms_[0] < JUMP + 500  # detected within half a memory length
    assert np.mean(rec) <= 1.5 * np.mean(bat), (rec, bat)


@pytest.mark.slow
@pytest.mark.parametrize("lam", [0.999, 0.9995])
@pytest.mark.parametrize("name", ESTIMATORS)
def test_restart_after_jump_matches_batch_window(name, lam):
    rec, bat = [], []
    for seed in (0, 1, 2, 3):
        r, b, est = run_jump(name, lam, seed, CD)
        rec.append(r)
        bat.append(b)
        assert all(a > JUMP for a in est.alarms_), est.alarms_
    assert np.mean(rec) <= 1.5 * np.mean(bat), (rec, bat)


def test_no_false_alarm_without_change():
    """The same system without the jump: no alarm over 6 memory lengths (lambda = 0.999)."""
    for name in ESTIMATORS:
        u, y = jump_data(5, 7000, jump=10**9)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = make(name, 0.999, CD).initialize(u[:N_INIT], y[:N_INIT])
            est.update_block(u[N_INIT:], y[N_INIT:])
        assert est.alarms_ == [], (name, est.alarms_)


def test_restart_is_update_block_equals_loop_and_reset():
    """A restart inside update_block gives the same state as the per-sample loop; reset()
    forgets alarms and restarts and returns to the initial warm start."""
    u, y = jump_data(1, JUMP + 2500)
    cd = ChangeDetection(window=600)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = make("PMEIV", 0.999, cd).initialize(u[:N_INIT], y[:N_INIT])
        b = make("PMEIV", 0.999, cd).initialize(u[:N_INIT], y[:N_INIT])
        A0 = a.A_.copy()
        a.update_block(u[N_INIT:], y[N_INIT:])
        for k in range(N_INIT, u.shape[0]):
            b.update(u[k], y[k])
    assert a.restarts_ == b.restarts_ and len(a.restarts_) >= 1
    assert a.n_samples_seen_ == b.n_samples_seen_ == u.shape[0]
    assert np.array_equal(a.A_, b.A_)
    a.reset()
    assert a.alarms_ == [] and a.restarts_ == [] and np.array_equal(a.A_, A0)
    assert a.n_samples_seen_ == N_INIT


def test_change_detection_bad_parameters():
    from auvsid._validation import InputError

    with pytest.raises(InputError, match="threshold"):
        ChangeDetection(threshold=-1.0)
    with pytest.raises(InputError, match="window"):
        ChangeDetection(window=0)
    u, y = jump_data(0, 1500)
    with pytest.raises(InputError, match="change_detection"):
        PMEIV(order=4, horizon=4, change_detection="cusum").initialize(u, y)


@pytest.mark.parametrize("name", ESTIMATORS)
def test_variable_forgetting_after_jump(name):
    """action="forget": the alarm raises the forgetting for one window instead of
    restarting; three memory lengths after the jump the estimate is again within 1.5x the
    batch window fit (two seeds, lambda = 0.999), with no re-initialisation."""
    cd = ChangeDetection(action="forget")
    rec, bat = [], []
    for seed in (0, 1):
        r, b, est = run_jump(name, 0.999, seed, cd)
        rec.append(r)
        bat.append(b)
        assert est.restarts_ == [] and est.alarms_ and est.alarms_[0] > JUMP
    assert np.mean(rec) <= 1.5 * np.mean(bat), (rec, bat)
