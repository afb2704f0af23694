"""Simulator orchestration: numba equals the NumPy fallback, stepping equals run, batch equals
single runs, seeding, and clear one-line errors at the boundary."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import auvsid.sim as S
from auvsid._numba import HAVE_NUMBA
from auvsid._validation import InputError
from auvsid.sim import Current, NoiseSpec, Simulator, load_vehicle

DT = 0.02

_SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from auvsid._numba import HAVE_NUMBA
    from auvsid.sim import Current, NoiseSpec, Simulator
    n = 300
    k = np.arange(n)
    cmd = np.column_stack([1200 + 300 * np.sin(0.01 * k), 0.3 * np.sin(0.03 * k),
                           0.2 * np.cos(0.02 * k)])   # saturates the fins at times
    cur = Current.gauss_markov(0.3, 1.0, speed_std=0.05, speed_tau=20.0, direction_std=0.1)
    noise = NoiseSpec(process_std=[1, 1, 1, 0.1, 0.1, 0.1], output_std=0.01, input_snr_db=30)
    out = {"numba": np.array(HAVE_NUMBA)}
    for name in ("remus100-fossen", "remus100-prestero"):
        for integ in ("rk4", "euler"):
            sim = Simulator(name, dt=0.02, seed=3, integrator=integ, current=cur)
            log = sim.run(cmd, noise=noise, nu0=[1, 0, 0, 0, 0, 0])
            out[name + integ] = np.hstack([log.eta, log.nu, log.u_applied, log.u_meas,
                                           log.nu_meas])
    np.savez(sys.argv[1], **out)
""")


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs numba for the compiled side")
def test_numba_equals_the_numpy_fallback(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(_SCRIPT, encoding="utf-8")
    res = {}
    for label, env in (("nb", {}), ("py", {"AUVSID_DISABLE_NUMBA": "1"})):
        out = tmp_path / f"{label}.npz"
        subprocess.run([sys.executable, str(script), str(out)], check=True,
                       env={**os.environ, **env}, timeout=300)
        res[label] = np.load(out)
    assert bool(res["nb"]["numba"]) and not bool(res["py"]["numba"])
    for key in res["nb"].files:
        if key == "numba":
            continue
        a, b = res["nb"][key], res["py"][key]
        scale = np.maximum(np.abs(b).max(axis=0), 1.0)
        assert np.all(np.abs(a - b).max(axis=0) <= 1e-12 * scale), key


def _cmd(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    return np.column_stack([1300 + 200 * np.sin(0.05 * t + rng.uniform(0, 6)),
                            0.2 * np.sin(0.2 * t + rng.uniform(0, 6)),
                            0.1 * np.sin(0.13 * t + rng.uniform(0, 6))])


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_stepping_reproduces_run_exactly(integrator):
    cur = Current.gauss_markov(0.3, 1.0, speed_std=0.05, speed_tau=20.0, direction_std=0.1)
    sim = Simulator("remus100-fossen", dt=DT, seed=7, integrator=integrator, current=cur)
    noise = NoiseSpec(process_std=[2, 2, 2, 0.2, 0.2, 0.2])
    cmd = _cmd(400)
    log = sim.run(cmd, noise=noise, eta0=[0, 0, 3, 0, 0, 0.5])
    s = sim.initial_state(eta0=[0, 0, 3, 0, 0, 0.5], noise=noise)
    eta, nu, ua = [], [], []
    for k in range(len(cmd)):
        eta.append(s.eta)
        nu.append(s.nu)
        ua.append(sim.applied(s))
        s = sim.step(s, cmd[k])
    np.testing.assert_array_equal(np.array(eta), log.eta)
    np.testing.assert_array_equal(np.array(nu), log.nu)
    np.testing.assert_array_equal(np.array(ua), log.u_applied)
    np.testing.assert_array_equal(s.x[:12], log.meta["final_state"]["eta"]
                                  + log.meta["final_state"]["nu"])
    assert s.k == 400 and s.t == pytest.approx(400 * DT)


def test_batch_equals_single_runs_with_spawned_streams():
    sim = Simulator("remus100-prestero", dt=DT, seed=42)
    B, n = 5, 300
    cmd = np.stack([_cmd(n, seed=b) for b in range(B)])
    noise = NoiseSpec(process_std=1.0, input_std=[5.0, 0.01, 0.01], output_snr_db=25)
    logs = sim.run_batch(cmd, noise=noise, nu0=[1.5, 0, 0, 0, 0, 0])
    assert len(logs) == B
    children = np.random.SeedSequence(42).spawn(B)
    for b in range(B):
        single = Simulator("remus100-prestero", dt=DT, seed=children[b])
        ref = single.run(cmd[b], noise=noise, nu0=[1.5, 0, 0, 0, 0, 0])
        for f in ("eta", "nu", "u_applied", "u_meas", "nu_meas"):
            np.testing.assert_array_equal(getattr(logs[b], f), getattr(ref, f))
        assert logs[b].meta["batch_index"] == b
    # different vehicles got different noise
    assert not np.allclose(logs[0].nu_meas - logs[0].nu, logs[1].nu_meas - logs[1].nu)


def test_same_seed_same_log_other_seed_other_noise():
    cmd = _cmd(200)
    noise = NoiseSpec(output_std=0.01, process_std=0.5)
    a = Simulator("remus100-fossen", seed=1).run(cmd, noise=noise)
    b = Simulator("remus100-fossen", seed=1).run(cmd, noise=noise)
    c = Simulator("remus100-fossen", seed=2).run(cmd, noise=noise)
    np.testing.assert_array_equal(a.nu_meas, b.nu_meas)
    assert not np.array_equal(a.nu_meas, c.nu_meas)
    # noise-free runs do not depend on the seed at all
    np.testing.assert_array_equal(Simulator("remus100-fossen", seed=1).run(cmd).nu,
                                  Simulator("remus100-fossen", seed=9).run(cmd).nu)


def test_log_metadata_and_times():
    sim = Simulator("remus100-fossen", dt=0.05, seed=3, integrator="euler", current=(0.2, 1.0))
    log = sim.run(_cmd(100), t=10.0 + 0.05 * np.arange(100))
    m = log.meta
    assert m["vehicle"] == "remus100-fossen" and m["dt"] == 0.05 and m["integrator"] == "euler"
    assert m["seed"] == 3 and m["noise"] is None and m["current"]["speed"] == 0.2
    assert m["auvsid_version"] == S.simulator.__version__
    assert log.t[0] == 10.0 and len(log) == 100
    assert log.u_meas is log.u_applied and log.nu_meas is log.nu and not log.noisy


# ----------------------------------------------------------------------- bad input


@pytest.mark.parametrize("commands,msg", [
    (np.zeros((10, 2)), "commands must have 3 columns"),
    (np.zeros(10), "commands must have shape"),
    (np.zeros((0, 3)), "at least 1 samples"),
    (np.array([[1500.0, np.nan, 0.0]]), "commands contains NaN"),
    (np.array([[1500.0, 0.0, np.inf]]), "commands contains inf"),
    ("fast", r"commands holds text \(<U4\); numeric data are needed"),
])
def test_bad_commands(commands, msg):
    with pytest.raises(InputError, match=msg) as exc:
        Simulator("remus100-fossen").run(commands)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kwargs,msg", [
    ({"dt": 0.0}, "dt must be finite and > 0"),
    ({"dt": -0.02}, "dt must be finite and > 0"),
    ({"dt": math.nan}, "dt must be finite and > 0"),
    ({"integrator": "rk45"}, "integrator must be one of"),
    ({"seed": -1}, "seed must be a non-negative integer"),
    ({"current": (0.3,)}, "current must be"),
    ({"current": (-0.3, 0.0)}, "current speed must be finite and >= 0"),
])
def test_bad_simulator_arguments(kwargs, msg):
    with pytest.raises(InputError, match=msg):
        Simulator("remus100-fossen", **kwargs)


def test_unknown_vehicle_name_in_simulator():
    with pytest.raises(InputError, match="unknown vehicle 'remus'; known vehicles"):
        Simulator("remus")


def test_bad_run_arguments():
    sim = Simulator("remus100-fossen")
    cmd = np.zeros((10, 3))
    with pytest.raises(InputError, match="eta0 must have length 6"):
        sim.run(cmd, eta0=[0, 0, 0])
    with pytest.raises(InputError, match="nu0 contains NaN"):
        sim.run(cmd, nu0=[np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="t has 5 samples"):
        sim.run(cmd, t=np.arange(5) * DT)
    with pytest.raises(InputError, match="uniformly spaced"):
        sim.run(cmd, t=np.arange(10) * 0.1)
    with pytest.raises(InputError, match="noise must be a NoiseSpec"):
        sim.run(cmd, noise={"output_std": 0.1})
    with pytest.raises(InputError, match="batched commands must have shape"):
        sim.run_batch(cmd)
    with pytest.raises(InputError, match=r"commands\[1\] contains NaN"):
        sim.run_batch(np.stack([cmd, cmd * np.nan]))
    with pytest.raises(InputError, match="command must have length 3"):
        sim.step(sim.initial_state(), [1500.0, 0.0])
    with pytest.raises(InputError, match="state must come from"):
        sim.step((0, 0), [1500.0, 0.0, 0.0])
    with pytest.raises(InputError, match="needs process noise as process_std"):
        sim.initial_state(noise=NoiseSpec(process_snr_db=20))


def test_divergence_is_reported_not_returned():
    # a far too large step makes RK4 blow up: an error, never a silently wrong log
    sim = Simulator("remus100-fossen", dt=5.0)
    with pytest.raises(InputError, match="diverged"):
        sim.run(np.tile([1525.0, 0.2, 0.2], (400, 1)), nu0=[2, 1, 1, 1, 1, 1])


def test_public_names():
    for name in ("load_vehicle", "Simulator", "NoiseSpec", "Log", "Vehicle", "Current",
                 "SimState"):
        assert hasattr(S, name)
    veh = load_vehicle("remus100-fossen")
    assert isinstance(veh, S.Vehicle)


def test_leaving_the_water_is_flagged_not_hidden():
    """No free-surface model: a run that climbs above z = -1 m warns and records it."""
    import warnings

    from auvsid.sim import SurfaceWarning

    sim = Simulator(load_vehicle("remus100-prestero"), dt=0.02)  # 7 N buoyant, pitch-unstable
    with pytest.warns(SurfaceWarning, match="above the surface"):
        log = sim.run(np.tile([1200.0, 0.0, 0.0], (20000, 1)))
    assert log.meta["surfaced"]["z_min"] < -1.0
    assert log.eta[:, 2].min() == pytest.approx(log.meta["surfaced"]["z_min"])
    # a run that stays submerged is silent and has no such entry
    sim = Simulator(load_vehicle("remus100-fossen"), dt=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SurfaceWarning)
        log = sim.run(np.tile([1000.0, 0.0, 0.0], (5000, 1)), eta0=[0, 0, 20, 0, 0, 0])
    assert "surfaced" not in log.meta
