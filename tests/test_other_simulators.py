"""Issue 7: "the same must hold for such a log made by any other REMUS simulator".

Two other REMUS 100 simulators write the issue's 10 Hz CSV log (``t, n_cmd, delta_r_cmd,
delta_s_cmd, u, v, w, p, q, r``) with 30 dB errors-in-variables noise:

1. **PVS** (Fossen's Python Vehicle Simulator, ``remus100``), in the independent
   transcription of ``tests/test_sim_pvs.py`` (its own M, C, D, lift, cross-flow and Euler
   step, built from PVS's primary constants; it shares no code with ``auvsid.sim``). The
   issue's criterion holds: identified with the library's defaults on the first 60 %, the
   free run from rest scores >= 80 % on u, q and r over the last 40 %.
2. **Prestero's** coefficient model (``remus100-prestero``, the MIT thesis of 2001). That
   vehicle is open-loop unstable in pitch at its trim speed and 7 N buoyant: it cannot fly a
   replayed open-loop record without leaving the water (``SurfaceWarning``), so its log is
   flown under its depth and heading autopilots (set-point steps with a fin dither, as a sea
   trial would be). On such a log the free-run criterion is unattainable *by any model*:
   the true simulator itself, replaying the logged (measured) commands from the logged
   initial state, diverges and climbs out of the water (free-run fit u / q / r of
   -1671 / -358 / -204 % on seed 3, -1904 / -411 / -219 on seed 4, -942 / -38 / -39 on
   seed 5), because the unstable pitch mode amplifies the 30 dB command noise and the
   process noise. The same protocol on the stable Fossen vehicle replays at 91 / 94 / 96 %.
   What a model can be asked for there is prediction and a bounded free run: the identified
   model's 1 s-ahead prediction over the last 40 % scores u 84.6 / 81.5 / 85.0,
   q 88.9 / 77.7 / 85.5, r 94.6 / 94.7 / 94.0 % (seeds 3 / 4 / 5), and its free run stays
   finite (identify never returns a diverging model). The test runs seed 3 and asserts
   75 %, the floor of the three seeds.

Measured for the PVS log (seed 11): free-run fit u 92.9, q 94.2, r 91.5 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import auvsid
from auvsid import signals
from auvsid._validation import InputError
from auvsid.cli import main
from auvsid.control.kernels import weak_pitch_depth_hold
from auvsid.experiments.records import autopilot_flight, autopilot_references
from auvsid.metrics import fit_percent
from auvsid.sim import NoiseSpec, Simulator, SurfaceWarning, load_vehicle
from test_sim_pvs import PVSRemus, pvs_step

COLUMNS = ["t", "n_cmd", "delta_r_cmd", "delta_s_cmd", "u", "v", "w", "p", "q", "r"]
IO = ["--inputs", "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,v,w,p,q,r", "--time", "t"]
SNR_DB = 30.0
H, DECIMATE = 0.02, 5  # 50 Hz simulation, 10 Hz log


def eiv(rng, u, y):
    """Measured (u, y): white noise at SNR_DB per channel by the simulator's SNR rule."""
    spec = NoiseSpec(input_snr_db=SNR_DB, output_snr_db=SNR_DB)
    return (u + spec.sample(rng, u.shape[0], "input", u),
            y + spec.sample(rng, y.shape[0], "output", y))


def write_csv(path, t, u, y):
    np.savetxt(path, np.column_stack([t, u, y]), delimiter=",", header=",".join(COLUMNS),
               comments="", fmt="%.10g")


def pvs_log(duration, seed):
    """A PVS-simulator record: Case 1 commands with the weak pitch/depth hold of
    ``auvsid.control.kernels.weak_pitch_depth_hold`` closed on PVS's own state, PVS's
    amplitude limits (15 deg, 1525 rpm), logged at 10 Hz with 30 dB EIV noise."""
    base = signals.case1_commands(duration, H)  # the reproduction's Case 1 sums of sinusoids
    n = base.shape[0]
    veh = PVSRemus()
    lim = math.radians(15.0)
    eta, nu, ua = np.zeros(6), np.zeros(6), np.zeros(3)
    cmds, nus = np.empty((n, 3)), np.empty((n, 6))
    for k in range(n):
        c = base[k].copy()
        c[2] += weak_pitch_depth_hold(eta[4], eta[2], 0.3, 0.02, 10.0)
        c = np.array([min(max(c[0], 0.0), 1525.0), min(max(c[1], -lim), lim),
                      min(max(c[2], -lim), lim)])
        cmds[k], nus[k] = c, nu
        eta, nu, ua = pvs_step(veh, eta, nu, ua, c, H)
    rng = np.random.default_rng(seed)
    u, y = cmds[::DECIMATE], nus[::DECIMATE]
    return np.arange(len(u)) * H * DECIMATE, *eiv(rng, u, y), u, y


def autopilot_log(vehicle, duration, seed, dither_deg=3.0):
    """A sea-trial-like record flown under the vehicle's own autopilots
    (:func:`auvsid.experiments.records.autopilot_references` and ``autopilot_flight``:
    heading steps within ±45°, depth steps 9-11 m, rpm levels 93-100 % of cruise, each held
    20-90 s, a 2-sine dither of ``dither_deg`` on both fins), the Case 2 process noise; 10 Hz
    log with 30 dB EIV noise. Returns (t, u_meas, y_meas, u_clean, eta0)."""
    veh = load_vehicle(vehicle)
    rng = np.random.default_rng(seed)
    refs = autopilot_references(veh, duration, rng, h=H)
    noise = NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02])  # Case 2's
    fl = autopilot_flight(veh, refs, seed=seed, noise=noise, dither_deg=dither_deg,
                          decimate=DECIMATE)
    u, y = fl["commands"][::DECIMATE], fl["nu"][::DECIMATE]
    return (np.arange(len(u)) * H * DECIMATE, *eiv(rng, u, y), u, list(fl["eta0"]))


def replay_fit(sim, u_meas, y_meas, eta0, i0):
    """Free-run fit % of the TRUE simulator replaying the logged commands from the logged
    initial state (the best any model can do in free run)."""
    log = sim.run(np.repeat(u_meas, DECIMATE, axis=0), eta0=eta0).decimate(DECIMATE)
    return fit_percent(y_meas[i0:], log.nu[i0:])


def run(argv, capsys):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_pvs_simulator_log_meets_the_free_run_criterion(tmp_path, capsys):
    import json

    t, u, y, _, _ = pvs_log(1500.0, seed=11)
    log = tmp_path / "pvs.csv"
    write_csv(log, t, u, y)
    rc, out, err = run(["identify", log, *IO, "--train", "0.6", "--out", tmp_path / "id",
                        "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["model"]["type"] == "AUVLiftedModel"
    rc, out, err = run(["validate", tmp_path / "id" / "model.json", log, *IO,
                        "--score-from", "0.6", "--out", tmp_path / "val", "--json"], capsys)
    assert rc == 0, err
    free = json.loads(out)["free_run"]["fit_percent"]
    for name in ("u", "q", "r"):  # the criterion, on a log of another simulator
        assert free[name] >= 80.0, (name, free)  # measured 92.9 / 94.2 / 91.5


@pytest.fixture(scope="module")
def prestero():
    return autopilot_log("remus100-prestero", 1500.0, seed=3)


def test_prestero_free_run_criterion_is_unattainable_even_for_the_true_simulator(prestero):
    t, u, y, u_clean, eta0 = prestero
    i0 = int(0.6 * len(t))
    with pytest.warns(SurfaceWarning):  # the replay climbs out of the water
        truth = replay_fit(Simulator("remus100-prestero", dt=H), u, y, eta0, i0)
    assert truth[0] < 0.0 and truth[4] < 0.0 and truth[5] < 0.0, truth  # -1671 / -358 / -204
    # the same protocol on the open-loop stable Fossen/PVS vehicle replays fine: it is the
    # vehicle's instability, not the protocol
    t2, u2, y2, _, eta02 = autopilot_log("remus100-fossen", 600.0, seed=3)
    j0 = int(0.6 * len(t2))
    stable = replay_fit(Simulator("remus100-fossen", dt=H), u2, y2, eta02, j0)
    assert min(stable[[0, 4, 5]]) >= 88.0, stable  # measured 91.4 / 93.8 / 96.0


def test_prestero_log_identified_model_predicts_and_never_diverges(prestero):
    t, u, y, *_ = prestero
    i0 = int(0.6 * len(t))
    model = auvsid.identify(u[:i0], y[:i0], dt=0.1)
    assert isinstance(model, auvsid.AUVLiftedModel)
    assert np.all(np.isfinite(model.simulate(u)))  # finite free run over the whole record
    pred = model.predict(u, y, steps=10)  # 1 s ahead, from the measured outputs
    fits = fit_percent(y[i0:], pred[i0:])
    for j, name in ((0, "u"), (4, "q"), (5, "r")):
        assert fits[j] >= 75.0, (name, fits)  # measured seed 3: 84.6 / 88.9 / 94.6


def test_autopilot_flight_bad_input_is_one_line():
    veh = load_vehicle("remus100-prestero")
    with pytest.raises(InputError, match="duration"):
        autopilot_references(veh, -5.0, np.random.default_rng(0))
    with pytest.raises(InputError, match="refs lacks psi, z, h"):
        autopilot_flight(veh, {"rpm": np.zeros(3)})
    refs = autopilot_references(veh, 2.0, np.random.default_rng(0))
    with pytest.raises(InputError, match=r"refs\['z'\] has shape"):
        autopilot_flight(veh, {**refs, "z": refs["z"][:-1]})
