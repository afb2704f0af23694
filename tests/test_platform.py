"""The platform without a server: messages, the bus, the runtime with a manual clock.

The runtime's telemetry must be exactly the mission runner's rows for the same seed and the
same operator action, and the one-process and one-process-per-component layouts must
deliver identical messages (the two routes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.platform.components import (
    TELEMETRY_COLUMNS,
    Identifier,
    component_specs,
    platform_noise,
)
from auvsid.platform.messages import LocalBus, check_message, make_bus, message
from auvsid.platform.runtime import Platform, validate_command

LIMITS = {"n_max_rpm": 1525.0, "delta_r_max_rad": math.radians(15.0),
          "delta_s_max_rad": math.radians(15.0), "depth_max_m": 100.0}


# ------------------------------------------------------------------ messages
@pytest.mark.parametrize("bad, why", [
    ([1], "exactly the keys"),
    ({"topic": "tick", "t": 0.0}, "exactly the keys"),
    ({"topic": "warp", "t": 0.0, "payload": {}}, "unknown topic 'warp'"),
    ({"topic": "tick", "t": float("nan"), "payload": {}}, "finite number"),
    ({"topic": "tick", "t": True, "payload": {}}, "finite number"),
    ({"topic": "tick", "t": 0.0, "payload": [1]}, "payload must be a dict"),
    ({"topic": "tick", "t": 0.0, "payload": {"x": [1.0, float("inf")]}}, "payload.x[1]"),
    ({"topic": "tick", "t": 0.0, "payload": {"x": object()}}, "not JSON-serialisable"),
])
def test_check_message_refuses(bad, why):
    with pytest.raises(InputError, match=None) as exc:
        check_message(bad)
    assert why in str(exc.value)
    assert "\n" not in str(exc.value)


class _Chain:
    """tick -> event(n + 1); event with n < 3 -> event(n + 1): checks breadth-first order."""

    topics = ("tick", "event")

    def __init__(self, name):
        self.name = name

    def handle(self, msg):
        n = msg["payload"]["n"]
        if msg["topic"] == "event" and n >= 3:
            return []
        return [message("event", msg["t"], {"n": n + 1, "by": self.name})]


def test_local_bus_delivers_breadth_first_in_subscription_order():
    bus = LocalBus([_Chain("a"), _Chain("b")])
    got = [(m["topic"], m["payload"]["n"], m["payload"].get("by"))
           for m in bus.publish(message("tick", 0.0, {"n": 0}))]
    assert got[:3] == [("tick", 0, None), ("event", 1, "a"), ("event", 1, "b")]
    # each event of n < 3 is answered by both: 1 + 2 + 4 + 8 messages
    assert len(got) == 15
    assert [n for _, n, _ in got] == [0] + [1] * 2 + [2] * 4 + [3] * 8


def test_bus_refuses_a_bad_reply():
    class Bad:
        topics = ("tick",)

        def handle(self, msg):
            return [{"topic": "tick", "t": float("nan"), "payload": {}}]

    with pytest.raises(InputError, match="finite"):
        LocalBus([Bad()]).publish(message("tick", 0.0))


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("body, why", [
    ("override", "JSON object"),
    ({"command": "warp"}, "unknown command 'warp'"),
    ({"command": "override", "delta_r": 90}, "delta_r=90 deg is out of range [-15, 15]"),
    ({"command": "override", "delta_r": float("nan")}, "must be finite"),
    ({"command": "override", "delta_r": "10"}, "must be a number"),
    ({"command": "override", "delta_r": True}, "must be a number"),
    ({"command": "override", "n_rpm": 2000}, "n_rpm=2000 rpm is out of range"),
    ({"command": "override", "depth": -1}, "depth=-1 m is out of range"),
    ({"command": "override"}, "give at least one"),
    ({"command": "override", "rudder": 5}, "unknown argument(s) rudder"),
    ({"command": "deploy", "mission": "spiral"}, "mission must be circle"),
    ({"command": "deploy", "mission": "circle", "params": {"radius": float("nan")}},
     "params.radius must be finite"),
    ({"command": "inject", "fault": "fire"}, "fault must be one of"),
    ({"command": "inject", "fault": "stuck_fin", "channel": "n_rpm"}, "a stuck fin is"),
    ({"command": "inject", "fault": "thrust_loss", "fraction": 1.5}, "out of range [0, 1]"),
    ({"command": "inject", "fault": "sensor_frozen", "channel": "depth"}, "sensor channel"),
    ({"command": "speed", "speed_up": 0}, "out of range"),
])
def test_validate_command_refuses(body, why):
    with pytest.raises(InputError) as exc:
        validate_command(body, LIMITS)
    assert why in str(exc.value)
    assert "\n" not in str(exc.value)


def test_validate_command_converts_degrees():
    c = validate_command({"command": "override", "delta_r": 10, "delta_s": -5.0,
                          "duration": 20}, LIMITS)
    assert c == {"command": "override", "delta_r": math.radians(10.0),
                 "delta_s": math.radians(-5.0), "duration": 20.0}
    c = validate_command({"command": "inject", "fault": "stuck_fin", "channel": "delta_s",
                          "value": 8}, LIMITS)
    assert c["value"] == pytest.approx(math.radians(8.0), abs=0)


# ------------------------------------------------------------------ the runtime
def _telemetry(delivered):
    msgs = [m["payload"] for m in delivered if m["topic"] == "telemetry"]
    return {c: np.concatenate([np.asarray(p[c], dtype=float).reshape(len(p["t"]), -1)
                               for p in msgs]) for c in TELEMETRY_COLUMNS}


def test_runtime_telemetry_equals_run_mission():
    """Manual clock, 10 ticks of 3 s, a rudder override at t = 12 s through the API: the
    telemetry is run_mission's log at the control rate, bit for bit."""
    from auvsid.missions import Override, circle, run_mission
    from auvsid.sim import Simulator

    bus = make_bus(component_specs(seed=3, diagnosis=False, learn_s=1e9))
    got = bus.publish(message("deploy", 0.0, {"mission": "circle", "params": {}}))
    for k in range(10):
        if k == 4:
            got += bus.publish(message("command", 12.0, {"command": "override",
                                                         "delta_r": math.radians(6.0)}))
        got += bus.publish(message("tick", 3.0 * k, {"seconds": 3.0}))
    tel = _telemetry(got)
    veh = bus.components[0].vehicle
    log = run_mission(Simulator(veh, dt=0.02, seed=3), circle(), 30.0, noise=platform_noise(),
                      seed=3, overrides=[Override(t=12.0, delta_r=math.radians(6.0))])
    assert tel["t"].shape == (300, 1)
    np.testing.assert_array_equal(tel["t"][:, 0], log.t[::5])
    np.testing.assert_array_equal(tel["eta"], log.eta[::5])
    np.testing.assert_array_equal(tel["nu_meas"], log.nu_meas[::5])
    np.testing.assert_array_equal(tel["u_meas"], log.u_meas[::5])
    np.testing.assert_array_equal(tel["commands"], log.commands[::5])
    np.testing.assert_array_equal(tel["mode"][:, 0], log.extra["mode"][::5])
    # the override holds the rudder command at 6 deg from t = 12 s
    assert np.all(tel["commands"][tel["t"][:, 0] >= 12.0, 1] == math.radians(6.0))
    assert np.any(tel["commands"][tel["t"][:, 0] < 12.0, 1] != math.radians(6.0))


def _close(a, b, path="payload"):
    """Equal structure and strings, floats to 1e-8 relative."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-8, abs=1e-10), path
    else:
        assert a == b, path


def test_one_process_and_process_per_component_give_identical_messages():
    """The two routes: LocalBus and ProcessBus, same deploy, ticks, override, fault."""
    def fly(processes):
        bus = make_bus(component_specs(seed=5, diagnosis=False, learn_s=20.0),
                       processes=processes)
        try:
            out = bus.publish(message("deploy", 0.0, {"mission": "circle",
                                                      "params": {"radius": 200.0}}))
            for k in range(8):
                if k == 5:
                    out += bus.publish(message("command", 25.0, {
                        "command": "override", "delta_s": math.radians(-4.0)}))
                out += bus.publish(message("tick", 5.0 * k, {"seconds": 5.0}))
            return out
        finally:
            bus.close()

    one, many = fly(False), fly(True)
    assert [m["topic"] for m in one] == [m["topic"] for m in many]
    # telemetry and events bit for bit; the identifier's figures to 1e-8 (its LAPACK calls,
    # a QR and Cholesky factorisations, may round differently in another process)
    assert [m for m in one if m["topic"] != "identifier"] == \
        [m for m in many if m["topic"] != "identifier"]
    for a, b in zip(one, many, strict=True):
        if a["topic"] == "identifier":
            _close(a["payload"], b["payload"])
    ident = [m["payload"] for m in one if m["topic"] == "identifier"]
    # learnt on the first 200 samples (t = 0-19.9 s), then a report every 5 s: 19.9 ... 39.9 s
    assert len(ident) == 5
    assert [p["n_samples"] for p in ident] == list(range(200, 401, 50))
    assert all(p["status"] == "tracking" and len(p["eig_re"]) == 6 for p in ident)
    assert all(p["headline"] == "auv" and set(p["models"]) == {"auv", "seed"} for p in ident)
    assert all(p["models"]["seed"]["spectral_radius"] < 1.0 for p in ident)   # stable=True


def test_platform_state_actions_and_refusals():
    pf = Platform(diagnosis=False, learn_s=30.0)
    try:
        with pytest.raises(InputError, match="no mission deployed"):
            pf.command({"command": "hold"})
        pf.command({"command": "deploy", "mission": "circle", "duration": 40})
        with pytest.raises(InputError, match="a mission is flying"):
            pf.command({"command": "deploy", "mission": "circle"})
        pf.advance(10.0)
        ev = pf.command({"command": "override", "delta_r": 5})
        assert ev["t"] == pytest.approx(10.0)
        with pytest.raises(InputError, match="out of range"):
            pf.command({"command": "override", "delta_r": 90})
        pf.advance(10.0)
        pf.command({"command": "abort"})
        pf.advance(100.0)                       # stops at the duration, 40 s
        st = pf.state
        assert st.t == pytest.approx(40.0)         # the time of the next row
        assert st.mode in ("abort", "surfaced", "stopped")
        assert [a["action"] for a in st.actions] == ["hold", "deploy", "deploy", "override",
                                                     "override", "abort"]
        assert [a["ok"] for a in st.actions] == [False, True, False, True, False, True]
        assert st.actions[4]["detail"].startswith("refused: override: delta_r=90 deg")
        # page rows (2 Hz) carry the override in degrees
        t = np.asarray(st.rows["t"])
        dr = np.asarray(st.rows["delta_r"])
        assert len(t) == 80
        assert np.all(dr[(t >= 10.0) & (t < 20.0)] == pytest.approx(5.0, abs=1e-12))
        # the identifier learnt 30 s (300 samples), then reported every 5 s: 29.9 ... 39.9 s
        assert len(st.identifier) == 3
        assert st.identifier[-1]["n_samples"] == 400
        # a new tab gets everything; a cursor at the end gets nothing new
        full = st.since(None)
        assert full["reset"] and len(full["rows"]["t"]) == 80
        again = st.since(full["cursor"])
        assert not again["reset"] and again["rows"]["t"] == [] and again["events"] == []
        # the duration is over: a new mission may be deployed; a tab of the old one resets
        pf.command({"command": "deploy", "mission": "waypoints",
                    "params": {"points": [[100.0, 0.0, 5.0]]}, "duration": 10})
        pf.advance(20.0)
        new = st.since(full["cursor"])
        assert new["reset"] and new["epoch"] == 2 and new["mission"]["mission"] == "waypoints"
        assert len(new["rows"]["t"]) == 20 and new["rows"]["t"][0] == 0.0
        assert [e["event"] for e in new["events"]][0] == "deploy"
        assert len(st.actions) == 7
    finally:
        pf.close()


def _diagonal_system(eps=0.0, seed=1):
    """The noise-free, diagonal 6-state system u (3) -> y (6) at 10 Hz, y(k) = A y(k-1) +
    B u(k-1), with a relative perturbation ``eps`` on u and y."""
    rng = np.random.default_rng(0)
    n = 1500
    u = np.cumsum(rng.standard_normal((n, 3)), axis=0) * 0.1  # a coloured, drifting input
    a = np.diag([0.9, 0.8, 0.7, 0.95, 0.85, 0.6])
    b = rng.standard_normal((6, 3)) * 0.1
    y = np.zeros((n, 6))
    for k in range(1, n):
        y[k] = a @ y[k - 1] + b @ u[k - 1]
    if eps:
        r = np.random.default_rng(seed)
        u = u * (1.0 + eps * r.standard_normal(u.shape))
        y = y * (1.0 + eps * r.standard_normal(y.shape))
    return u, y, np.diag(a)


def _identify(u, y, **kw):
    ident = Identifier(learn_s=40.0, window_s=40.0, report_s=50.0, stable=False, **kw)
    out = []
    for k0 in range(0, u.shape[0], 100):
        sl = slice(k0, k0 + 100)
        out += ident.handle(message("telemetry", 0.1 * k0, {
            "t": (0.1 * np.arange(k0, k0 + 100)).tolist(), "u_meas": u[sl].tolist(),
            "nu_meas": y[sl].tolist()}))
    return [m["payload"] for m in out]


def test_identifier_reports_a_learnable_model():
    """The seed-structure model (PM-EIV's A, C; B, D by output-error LS) on a noise-free,
    perfectly identifiable system: fits >= 99 % on every output, the true eigenvalues, and a
    perturbation at the level of rounding changes no figure (OpenBLAS's kernels included:
    .ci/run repeats this test under OPENBLAS_CORETYPE=Haswell)."""
    u, y, poles = _diagonal_system()
    rep = _identify(u, y, models=("seed",))
    assert [p["status"] for p in rep] == ["tracking"] * 3 and rep[0]["headline"] == "seed"
    fits = np.array([p["fit"] for p in rep])
    assert fits.shape == (3, 6)
    assert np.all(fits > 99.0)      # measured: >= 99.9999 on every report
    ev = np.array(rep[-1]["eig_re"])
    np.testing.assert_allclose(np.sort(ev), np.sort(poles), atol=1e-5)
    assert np.all(np.abs(rep[-1]["eig_im"]) < 1e-5)
    assert all(rep[-1]["excited"])  # the outputs spread far beyond the default noise floor
    # relative 1e-12 on u and y: no fit moves by 0.01 points, no eigenvalue by 1e-6
    for s in (1, 2):
        pert = _identify(*_diagonal_system(1e-12, s)[:2], models=("seed",))
        np.testing.assert_allclose(np.array([p["fit"] for p in pert]), fits, atol=0.01)
        np.testing.assert_allclose(pert[-1]["eig_re"], rep[-1]["eig_re"], atol=1e-6)


def _circle_reports(excitation, duration=250.0, learn_s=120.0, seed=0):
    """The platform's vehicle computer on the circle with its sensor noise, feeding the
    identifier (AUV-aware model only); reports every 10 s."""
    from auvsid.platform.components import VehicleComputer

    vc = VehicleComputer(seed=seed, diagnosis=False)
    params = {"excitation": excitation} if excitation else {}
    vc.handle(message("deploy", 0.0, {"mission": "circle", "params": params}))
    ident = Identifier(learn_s=learn_s, report_s=10.0, models=("auv",),
                       vehicle="remus100-fossen")
    out = []
    for k in range(int(duration / 10.0)):
        for m in vc.handle(message("tick", 10.0 * k, {"seconds": 10.0})):
            if m["topic"] == "telemetry":
                out += ident.handle(m)
    return [(m["t"], m["payload"]["models"]["auv"]) for m in out
            if m["payload"]["status"] == "tracking" and m["t"] >= learn_s + 30.0]


@pytest.mark.parametrize("seed", [0, 1])
def test_online_auv_model_on_an_excited_circle(seed):
    """Circle mission with the platform's sensor noise and a commanded multisine (3 deg on
    rudder and stern plane, 200 rpm on the propeller): after its learning period the
    AUV-aware online model predicts u, q and r 1 s ahead with fits >= 90 % on every report
    (measured on seeds 0-3: u >= 93.0, q >= 93.0, r >= 92.3 %), q's error within 1.4x the
    gyro's noise. The model reads the commands as the fins' mean position over each sample
    interval (`interval_mean_commands`): with the position at the sample alone, the part of
    a 10 Hz command that acts within its own interval (fins' lag 0.1 s) was missing and q's
    fit stayed near 65 % even on noise-free data."""
    rep = _circle_reports({"amplitude_deg": 3.0, "rpm_amplitude": 200.0}, seed=seed)
    assert len(rep) >= 8
    fit = np.array([q["fit"] for _, q in rep], dtype=float)
    err = np.array([q["error_ratio"] for _, q in rep], dtype=float)
    assert np.all(fit[:, [0, 4, 5]] >= 90.0)                              # u, q, r
    assert np.all(err[:, 0] < 2.0) and np.all(err[:, 4] < 2.0)
    assert all(q["excited"][0] and q["excited"][4] and q["excited"][5] for _, q in rep)


def test_online_auv_model_on_a_calm_circle():
    """Without the excitation the surge speed is settled and the page is told that u
    carries too little excitation to judge its fit."""
    calm = _circle_reports(None, duration=200.0)
    assert calm and not any(q["excited"][0] for _, q in calm)            # u: settled
    assert all(q["error_ratio"][0] < 2.0 for _, q in calm)    # at the noise floor, though


def test_interval_mean_commands_against_a_fine_integration():
    """The mean actuator position over each sample interval (closed form) against the
    first-order lag integrated on a 1000x finer grid with the command held (zero-order hold),
    and the identifier's sample-by-sample route against the closed form."""
    from auvsid.platform.components import interval_mean_commands

    rng = np.random.default_rng(5)
    dt, lags, sub = 0.1, (1.0, 0.1, None), 1000
    c = rng.standard_normal((40, 3))
    mean = interval_mean_commands(c, dt, lags)
    h = dt / sub
    ref = np.empty_like(c)
    x = np.zeros(2)
    tau = np.array(lags[:2])
    for k in range(c.shape[0]):
        acc = np.zeros(2)
        for _ in range(sub):   # exact step of T x' = c - x over h, trapezoidal mean
            x1 = c[k, :2] + (x - c[k, :2]) * np.exp(-h / tau)
            acc += 0.5 * (x + x1)
            x = x1
        ref[k, :2] = acc / sub
    ref[:, 2] = c[:, 2]
    np.testing.assert_allclose(mean, ref, atol=1e-6)   # the trapezoid's error: ~1e-7
    from auvsid.auv.lifting import command_lags

    # the position at the sample (what the model read before): far off
    assert np.max(np.abs(command_lags(c, dt, lags) - ref)) > 0.3
    ident = Identifier(vehicle="remus100-fossen")
    online = np.array([ident._actuator_mean(ck) for ck in c])
    np.testing.assert_allclose(online, interval_mean_commands(c, dt, ident.lags), atol=1e-14)
    with pytest.raises(InputError, match="c must have shape"):
        interval_mean_commands(c[:, :2], dt, lags)


def test_prediction_quality_against_the_noise_floor():
    """error_ratio = RMS error / sensor std; a settled output (spread below 5x the noise)
    is flagged as too little excitation to judge, whatever its fit %."""
    from auvsid.platform.components import prediction_quality

    rng = np.random.default_rng(3)
    t = np.arange(600) * 0.1
    clean = np.column_stack([np.sin(0.5 * t), np.full_like(t, 1.5)])
    sd = np.array([0.01, 0.01])
    y = clean + sd * rng.standard_normal(clean.shape)
    q = prediction_quality(clean, y, sd)   # the perfect prediction: error = the noise
    np.testing.assert_allclose(q["error_ratio"], [1.0, 1.0], atol=0.1)
    assert q["excited"] == [True, False]
    assert q["fit"][0] > 97.0 and q["fit"][1] < 10.0   # the settled output's fit is noise
    yp = clean.copy()
    yp[::7] = np.nan                        # rows the model cannot predict are left out
    assert prediction_quality(yp, y, sd)["excited"] == [True, False]
    with pytest.raises(InputError, match="noise_std must be 6 positive numbers"):
        Identifier(noise_std=[0.1, 0.0, 0.1, 0.1, 0.1, 0.1])
    with pytest.raises(InputError, match="models must be distinct names"):
        Identifier(models=("seed", "seed"))


# ------------------------------------------------------------------ the command
def test_cli_dry_run_and_refusals(capsys):
    import json

    from auvsid.cli import main

    assert main(["platform", "serve", "--dry-run", "--speed-up", "20", "--port", "8123"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["speed_up"] == 20.0 and out["port"] == 8123 and out["host"] == "127.0.0.1"
    assert out["limits"]["n_max_rpm"] == 1525.0
    for argv, why in [(["--on-alarm", "panic"], "--on-alarm must be one of"),
                      (["--speed-up", "0"], "speed_up=0"),
                      (["--port", "70000"], "--port must be in"),
                      (["--vehicle", "submarine-x"], "submarine-x")]:
        assert main(["platform", "serve", "--dry-run", *argv]) == 2
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1


def test_cli_serves_with_one_process_per_component(tmp_path):
    """`auvsid platform serve --processes` in a subprocess: deploy over HTTP, the clock runs
    (50x), the state fills, a bad command is refused, SIGINT stops it."""
    import json
    import signal
    import socket
    import subprocess
    import sys
    import time
    import urllib.error
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = "import sys; from auvsid.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, "platform", "serve", "--port",
                             str(port), "--speed-up", "50", "--processes"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    base = f"http://127.0.0.1:{port}"

    def call(path, body=None):
        req = urllib.request.Request(base + path, data=None if body is None else
                                     json.dumps(body).encode(),
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=5) as r:
            return json.loads(r.read())

    try:
        deadline = time.time() + 30
        while True:
            try:
                call("/api/state")
                break
            except (urllib.error.URLError, ConnectionError):
                assert proc.poll() is None and time.time() < deadline, proc.stderr.read()
                time.sleep(0.2)
        assert call("/api/command", {"command": "deploy", "mission": "circle"})["ok"]
        with pytest.raises(urllib.error.HTTPError) as exc:
            call("/api/command", {"command": "override", "delta_s": 45})
        assert exc.value.code == 400
        deadline = time.time() + 30                 # 50x: 20 s of mission in 0.4 s unloaded
        while (st := call("/api/state"))["t"] <= 20.0:
            assert time.time() < deadline, st["t"]
            time.sleep(0.2)
        assert len(st["rows"]["t"]) > 40 and st["mode"] == "follow"
        assert [a["ok"] for a in st["actions"]] == [True, False]
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("sig, keep", [("SIGTERM", False), ("SIGINT", False),
                                       ("SIGTERM", True)])
def test_cli_session_folder_is_removed_on_a_signal_unless_kept(tmp_path, sig, keep):
    """`auvsid platform serve` writes the downloaded log into its session folder; SIGTERM or
    SIGINT stops the server and removes the folder, `--keep` keeps it (and says where)."""
    import os
    import signal
    import socket
    import subprocess
    import sys
    import time
    import urllib.error
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = "import sys; from auvsid.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "platform", "serve", "--port", str(port),
            "--speed-up", "50"] + (["--keep"] if keep else [])
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "TMPDIR": str(tmp_path)})
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 30
        while True:
            try:
                urllib.request.urlopen(base + "/api/state", timeout=5).read()
                break
            except (urllib.error.URLError, ConnectionError):
                assert proc.poll() is None and time.time() < deadline, proc.stderr.read()
                time.sleep(0.2)
        req = urllib.request.Request(base + "/api/command",
                                     data=b'{"command": "deploy", "mission": "circle"}',
                                     headers={"Content-Type": "application/json"})
        urllib.request.urlopen(req, timeout=5).read()
        time.sleep(1.0)
        assert urllib.request.urlopen(base + "/api/log.csv", timeout=30).read()
        folders = list(tmp_path.glob("auvsid-platform-*"))
        assert len(folders) == 1 and (folders[0] / "session.csv").exists()
    finally:
        proc.send_signal(getattr(signal, sig))
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
    assert proc.returncode is not None          # the server stopped on the signal
    left = list(tmp_path.glob("auvsid-platform-*"))
    if keep:
        assert left == folders and str(folders[0]) in err.decode()
    else:
        assert left == []


def test_real_time_clock_holds_its_speed_up_or_says_it_cannot():
    """The clock at 10x for 4 s of wall time: the simulation follows wall time x 10 within
    2 % (its achieved speed-up says the same), or the clock says it cannot keep up."""
    import asyncio
    import time

    pf = Platform(diagnosis=False, speed_up=10.0, learn_s=30.0)
    try:
        pf.command({"command": "deploy", "mission": "circle", "duration": 600})

        async def run(seconds):
            task = asyncio.create_task(pf.run_clock())
            await asyncio.sleep(0.5)               # the clock's first ticks anchor it
            t0, w0 = pf.state.t, time.monotonic()
            await asyncio.sleep(seconds)
            t1, w1 = pf.state.t, time.monotonic()
            task.cancel()
            return (t1 - t0) / (w1 - w0)

        ratio = asyncio.run(run(12.0))
        clock = dict(pf.clock)
    finally:
        pf.close()
    assert clock["requested"] == 10.0
    if clock["keeping_up"]:
        assert ratio == pytest.approx(10.0, rel=0.02)
        assert clock["achieved"] == pytest.approx(10.0, rel=0.02)
    else:
        assert [e for e in pf.state.events if e["event"] == "clock_behind"]
