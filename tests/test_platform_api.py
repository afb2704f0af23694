"""The platform's HTTP and websocket API (Starlette TestClient, manual clock): refusals keep
the server running, two tabs see the same state, a reconnected tab loses nothing, the logs
download and parse back with the operator's actions."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("httpx")

from starlette.testclient import TestClient  # noqa: E402

from auvsid.platform.app import create_app  # noqa: E402
from auvsid.platform.runtime import Platform  # noqa: E402


@pytest.fixture()
def served():
    pf = Platform(diagnosis=False, learn_s=20.0)
    with TestClient(create_app(pf, clock=False, push_s=0.02)) as client:
        yield pf, client
    pf.close()


def _post(client, body):
    return client.post("/api/command", json=body)


def test_page_and_plotly_are_served(served):
    _, client = served
    page = client.get("/")
    assert page.status_code == 200 and 'id="plot3d"' in page.text
    js = client.get("/static/plotly.min.js")
    assert js.status_code == 200 and len(js.content) > 1_000_000
    assert client.get("/static/app.js").status_code == 200
    assert client.get("/static/nothing.js").status_code == 404


@pytest.mark.parametrize("raw, why", [
    (b"{not json", "malformed JSON"),
    (b'{"command": "warp"}', "unknown command 'warp'"),
    (b'{"command": "override", "delta_r": 90}', "delta_r=90 deg is out of range [-15, 15]"),
    (b'{"command": "override", "delta_r": NaN}', "delta_r must be finite"),
    (b'{"command": "override", "delta_r": "ten"}', "delta_r must be a number"),
    (b'[1, 2]', "a command is a JSON object"),
    (b'{"command": "speed", "speed_up": 1e9}', "out of range"),
    (b'{"command": "hold"}', "no mission deployed"),
])
def test_bad_commands_get_400_and_the_server_keeps_serving(served, raw, why):
    pf, client = served
    r = client.post("/api/command", content=raw, headers={"Content-Type": "application/json"})
    assert r.status_code == 400
    msg = r.json()["error"]
    assert why in msg and "\n" not in msg
    state = client.get("/api/state")
    assert state.status_code == 200 and state.json()["mode"] == "idle"
    # still works: a good command after the bad one
    assert _post(client, {"command": "deploy", "mission": "circle"}).status_code == 200


def test_refusal_during_a_mission_changes_nothing(served):
    pf, client = served
    assert _post(client, {"command": "deploy", "mission": "circle"}).status_code == 200
    pf.advance(5.0)
    before = client.get("/api/state").json()
    r = _post(client, {"command": "override", "delta_r": 90})
    assert r.status_code == 400
    r2 = _post(client, {"command": "deploy", "mission": "lawnmower"})
    assert r2.status_code == 400 and "a mission is flying" in r2.json()["error"]
    pf.advance(5.0)
    after = client.get("/api/state").json()
    assert after["epoch"] == before["epoch"] == 1
    assert len(after["rows"]["t"]) == 20
    assert max(abs(d) for d in after["rows"]["delta_r"]) <= 15.0
    assert [a["ok"] for a in after["actions"]] == [True, False, False]
    assert not any(e["event"].startswith("override") for e in after["events"])


def _drain(ws, until):
    """Receive updates until ``until(merged)`` holds; returns the merged state."""
    merged = {"rows": {}, "events": [], "actions": [], "identifier": []}
    for _ in range(200):
        upd = ws.receive_json()
        for k, v in upd["rows"].items():
            merged["rows"].setdefault(k, []).extend(v)
        for k in ("events", "actions", "identifier"):
            merged[k].extend(upd[k])
        merged["mode"], merged["t"] = upd["mode"], upd["t"]
        if until(merged):
            return merged
    raise AssertionError("the websocket never delivered the expected state")


def test_two_tabs_see_the_same_state_and_a_reconnected_tab_loses_nothing(served):
    pf, client = served
    _post(client, {"command": "deploy", "mission": "circle", "params": {"radius": 250}})
    with client.websocket_connect("/ws") as tab1, client.websocket_connect("/ws") as tab2:
        first = tab1.receive_json()
        assert first["reset"] and first["mission"]["mission"] == "circle"
        assert len(first["plan"]) == 200
        tab2.receive_json()
        pf.advance(10.0)
        _post(client, {"command": "override", "delta_r": 4})
        pf.advance(10.0)

        def done(m):
            return len(m["rows"].get("t", [])) >= 40 and any(
                a["action"] == "override" for a in m["actions"])
        s1, s2 = _drain(tab1, done), _drain(tab2, done)
    assert s1["rows"] == s2["rows"]
    assert s1["actions"] == s2["actions"]
    # the tabs are closed; the mission goes on; a new tab gets the whole history
    pf.advance(10.0)
    _post(client, {"command": "abort"})
    pf.advance(5.0)
    with client.websocket_connect("/ws") as tab3:
        full = tab3.receive_json()
    assert full["reset"]
    assert full["rows"]["t"][:40] == s1["rows"]["t"][:40]
    assert full["rows"]["x"][:40] == s1["rows"]["x"][:40]
    assert len(full["rows"]["t"]) == 70
    assert [a["action"] for a in full["actions"]] == ["deploy", "override", "abort"]
    assert full["mode"] in ("abort", "surfaced", "stopped")
    t = np.asarray(full["rows"]["t"])
    dr = np.asarray(full["rows"]["delta_r"])
    assert np.all(dr[(t >= 10) & (t < 30)] == pytest.approx(4.0, abs=1e-12))
    # the same as GET /api/state
    assert client.get("/api/state").json()["rows"] == full["rows"]


def test_logs_download_and_parse_back_with_the_actions(served, tmp_path):
    pf, client = served
    assert client.get("/api/log.csv").status_code == 404          # nothing deployed yet
    _post(client, {"command": "deploy", "mission": "circle"})
    pf.advance(8.0)
    _post(client, {"command": "override", "delta_r": -6, "duration": 4})
    pf.advance(8.0)
    _post(client, {"command": "abort"})
    pf.advance(4.0)
    from auvsid.sim import Log

    r = client.get("/api/log.csv")
    assert r.status_code == 200
    assert "attachment" in r.headers["content-disposition"]
    path = tmp_path / "s.csv"
    path.write_bytes(r.content)
    log = Log.read(path)
    assert len(log.t) == 1000                              # 20 s at dt = 0.02 s
    assert log.u_meas is not None and log.nu_meas is not None
    acts = log.meta["platform_actions"]
    assert [a["action"] for a in acts] == ["deploy", "override", "abort"]
    assert acts[1]["t"] == pytest.approx(8.0) and acts[1]["detail"] == "delta_r=-6, duration=4"
    events = [e["event"] for e in log.meta["events"]]
    assert "abort" in events
    on = log.t >= 8.0
    held = on & (log.t < 12.0)
    assert np.all(log.commands[held, 1] == math.radians(-6.0))
    # plain csv reader: header lines start with "#", then the column names
    rows = [row for row in csv.reader(io.StringIO(r.text)) if not row[0].startswith("#")]
    assert rows[0][0] == "t" and len(rows) == 1001
    pa = pytest.importorskip("pyarrow.parquet")
    rp = client.get("/api/log.parquet")
    assert rp.status_code == 200
    table = pa.read_table(io.BytesIO(rp.content))
    assert table.num_rows == 1000
    meta = json.loads(table.schema.metadata[b"auvsid_meta"])
    assert [a["action"] for a in meta["platform_actions"]] == ["deploy", "override", "abort"]
    np.testing.assert_array_equal(table.column("t").to_numpy(), log.t)
    assert client.get("/api/log.xlsx").status_code == 400


def test_injected_frozen_sensor_raises_an_alarm_and_mission_control_surfaces():
    """Fault detection in mission control: a yaw-rate sensor frozen from the API after the
    detector's 120 s learning; with on_alarm="surface" the vehicle surfaces."""
    pytest.importorskip("auvsid.missions.diagnosis")
    pf = Platform(diagnosis=True, on_alarm="surface", learn_s=60.0)
    try:
        with TestClient(create_app(pf, clock=False)) as client:
            _post(client, {"command": "deploy", "mission": "circle"})
            for _ in range(13):
                pf.advance(10.0)
            st = client.get("/api/state").json()
            assert st["diagnosis"][-1]["learning"] is False
            assert st["diagnosis"][-1]["alarms"] == 0
            r = _post(client, {"command": "inject", "fault": "sensor_frozen", "channel": "r"})
            assert r.status_code == 200, r.text
            assert r.json()["result"]["event"] == "inject"
            pf.advance(5.0)
            st = client.get("/api/state").json()
        ev = [(e["event"], e["detail"]) for e in st["events"] if e["t"] >= 130.0]
        assert ev[0] == ("inject", "SensorFrozen channel=r at t=130 s")
        alarm = next(e for e in st["events"] if e["event"] == "alarm")
        assert alarm["detail"] == "sensor_frozen r"
        assert 130.0 < alarm["t"] < 132.0            # 10 exact repeats at 10 Hz
        assert ("surface", "alarm: sensor_frozen") in ev
        assert st["mode"] == "abort"                   # rising to the surface
        assert st["diagnosis"][-1]["alarms"] >= 1
    finally:
        pf.close()


def test_hold_resume_surface_from_the_api(served):
    pf, client = served
    _post(client, {"command": "deploy", "mission": "lawnmower", "params": {"legs": 2}})
    pf.advance(5.0)
    assert _post(client, {"command": "hold"}).json()["result"]["event"] == "hold"
    pf.advance(5.0)
    assert client.get("/api/state").json()["mode"] == "hold"
    r = _post(client, {"command": "hold"})
    assert r.status_code == 400 and "cannot hold" in r.json()["error"]
    assert _post(client, {"command": "resume"}).status_code == 200
    pf.advance(5.0)
    assert client.get("/api/state").json()["mode"] == "follow"
    assert _post(client, {"command": "surface"}).json()["result"]["event"] == "surface"
    pf.advance(5.0)
    st = client.get("/api/state").json()
    assert st["mode"] == "abort"
    r = _post(client, {"command": "abort"})
    assert r.status_code == 400 and "already" in r.json()["error"]
    assert [(a["action"], a["ok"]) for a in st["actions"]] == [
        ("deploy", True), ("hold", True), ("hold", False), ("resume", True), ("surface", True)]


def test_a_component_bug_answers_500_and_the_server_goes_on(served, monkeypatch):
    pf, client = served
    _post(client, {"command": "deploy", "mission": "circle"})
    pf.advance(2.0)
    session = pf.bus.components[0].session

    def broken():
        raise ZeroDivisionError("hold\nbroke")

    monkeypatch.setattr(session, "hold", broken)
    r = _post(client, {"command": "hold"})
    assert r.status_code == 500
    assert r.json()["error"] == "internal error: ZeroDivisionError: hold broke"
    assert client.get("/api/state").status_code == 200
    assert _post(client, {"command": "override", "delta_r": 3}).status_code == 200
    assert [(a["action"], a["ok"]) for a in pf.state.actions] == [
        ("deploy", True), ("hold", False), ("override", True)]


def test_the_real_time_clock_advances_and_stops_on_a_component_bug(monkeypatch):
    import asyncio

    pf = Platform(diagnosis=False, speed_up=100.0, tick_s=0.05)
    try:
        pf.command({"command": "deploy", "mission": "circle"})

        async def run(seconds):
            task = asyncio.create_task(pf.run_clock())
            await asyncio.sleep(seconds)
            task.cancel()

        import time

        w0 = time.monotonic()
        asyncio.run(run(0.6))
        wall = time.monotonic() - w0
        t1 = pf.state.t
        assert 2.0 < t1 <= 100.0 * wall + 1e-9      # 100x real time at most
        session = pf.bus.components[0].session

        def broken(seconds):
            raise RuntimeError("model computer down")

        monkeypatch.setattr(session, "advance", broken)
        asyncio.run(run(0.4))
        assert pf.clock_error == "RuntimeError: model computer down"
        assert pf.state.events[-1]["event"] == "clock_stopped"
        assert pf.state.t == t1
    finally:
        pf.close()


@pytest.mark.parametrize("mission, params, why", [
    ("circle", {"radius": 5}, "not larger than the turning radius 18.4 m"),
    ("circle", {"center": "abc"}, "center x must be a number"),
    ("circle", {"depth": 1000}, "beyond the depth limit 100 m"),
    ("circle", {"bogus": 1}, "unexpected keyword argument 'bogus'"),
    ("lawnmower", {"legs": 2.5}, "legs must be a positive integer"),
    ("waypoints", {}, "missing 1 required positional argument: 'points'"),
])
def test_a_refused_plan_is_a_400_and_the_next_deploy_flies(served, mission, params, why):
    pf, client = served
    r = _post(client, {"command": "deploy", "mission": mission, "params": params})
    assert r.status_code == 400 and why in r.json()["error"]
    assert client.get("/api/state").json()["epoch"] == 0
    assert _post(client, {"command": "deploy", "mission": "circle"}).status_code == 200
    pf.advance(1.0)
    assert client.get("/api/state").json()["mode"] == "follow"
