"""``identify(u, y, dt, vehicle=NAME)`` with its defaults on the multisine records of every
new shipped vehicle (``auvsid.experiments.vehicles.vehicle_record``; docs/vehicle-records.md).

Protocol (the acceptance of the vehicles issue, and ``bench/vehicle_identification.py``):
identify on the first 60 % of the record with no option but ``vehicle=``; free run over the
whole record on the measured commands, from rest when the record starts at rest (the torpedo,
the ROV) or from the state estimated on its first samples (the ship, logged under way); fit %
of the velocities the vehicle's actuators excite on the last 40 %, against the noise-free
outputs.  Targets: clean >= 95 %, 20 dB errors-in-variables noise >= 85 %, on seeds 0 and 1.
Each bound below is the target where the measured fit clears it, else the measured value
less a margin (the figures are in ``bench/results/vehicle_identification.json``).  The noisy
cases and the second seed are slow (``-m slow``, 1-5 min each), as is the torpedo's
full-length record (its simulation steps the fin mixer in Python); the default suite runs one
clean case per vehicle and the fast property tests of the pieces.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import auvsid
from auvsid.experiments.vehicles import vehicle_record
from auvsid.metrics import fit_percent
from auvsid.model.simulation import choose_initial_state

#: (vehicle, record length s, noise, seed, lower bounds (fit %) of the excited velocities,
#: slow); the targets 95 % clean and 85 % at 20 dB, or the measured value less a margin where
#: it is short of them or clears them by less than a point (bench/results/
#: vehicle_identification.json: p of the 300 s torpedo, and u of the ship clean, 95.2 and
#: 95.1 % at seeds 0 and 1, v 95.8 % at seed 1)
CASES = [
    ("torpedo-fossen", 300.0, None, 0, {"u": 95.0, "p": 94.0, "q": 95.0, "r": 95.0}, False),
    ("bluerov2-heavy", 1200.0, None, 0, {"u": 95.0, "v": 95.0, "w": 95.0, "r": 95.0}, False),
    ("kvlcc2-mmg", 2400.0, None, 0, {"u": 94.0, "v": 95.0, "r": 95.0}, False),
    ("torpedo-fossen", 1200.0, None, 0, {"u": 95.0, "p": 95.0, "q": 95.0, "r": 95.0}, True),
    ("torpedo-fossen", 1200.0, None, 1, {"u": 95.0, "p": 95.0, "q": 95.0, "r": 95.0}, True),
    ("torpedo-fossen", 1200.0, "eiv20db", 0, {"u": 85.0, "p": 85.0, "q": 85.0, "r": 85.0}, True),
    ("torpedo-fossen", 1200.0, "eiv20db", 1, {"u": 85.0, "p": 85.0, "q": 85.0, "r": 85.0}, True),
    ("bluerov2-heavy", 1200.0, None, 1, {"u": 95.0, "v": 95.0, "w": 95.0, "r": 95.0}, True),
    ("bluerov2-heavy", 1200.0, "eiv20db", 0, {"u": 85.0, "v": 85.0, "w": 85.0, "r": 85.0}, True),
    ("bluerov2-heavy", 1200.0, "eiv20db", 1, {"u": 85.0, "v": 85.0, "w": 85.0, "r": 85.0}, True),
    ("kvlcc2-mmg", 2400.0, None, 1, {"u": 94.0, "v": 94.5, "r": 95.0}, True),
    ("kvlcc2-mmg", 2400.0, "eiv20db", 0, {"u": 85.0, "v": 85.0, "r": 85.0}, True),
    ("kvlcc2-mmg", 2400.0, "eiv20db", 1, {"u": 85.0, "v": 85.0, "r": 85.0}, True),
]


def _protocol(vehicle, duration, noise, seed=0):
    rec = vehicle_record(vehicle, duration=duration, seed=seed, noise=noise)
    n = rec.split_index(0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = auvsid.identify(rec.u[:n], rec.y[:n], dt=rec.dt, vehicle=vehicle)
        start = choose_initial_state(model, rec.u, rec.y, "auto")
        y_sim = (model.simulate(rec.u, y_init=rec.y[:start.window]) if start.measured
                 else model.simulate(rec.u))
    fits = dict(zip(rec.y_names, fit_percent(rec.extra["y_clean"][n:], y_sim[n:]),
                    strict=True))
    return rec, model, start, fits


def _check(fits, bounds, rec, model):
    assert set(bounds) == set(rec.meta["excited"])  # every excited velocity is asserted
    short = {k: round(float(fits[k]), 2) for k, b in bounds.items()
             if not (np.isfinite(fits[k]) and fits[k] >= b)}
    assert not short, (f"{rec.meta['vehicle']}: {short} below {bounds} "
                       f"({model.provenance['selection']['label']})")


@pytest.mark.parametrize(
    ("vehicle", "duration", "noise", "seed", "bounds"),
    [pytest.param(*c[:5], marks=[pytest.mark.slow] if c[5] else [],
                  id=f"{c[0]}-{c[1]:g}s-{c[2] or 'clean'}-seed{c[3]}") for c in CASES])
def test_identification_meets_the_bounds(vehicle, duration, noise, seed, bounds):
    rec, model, start, fits = _protocol(vehicle, duration, noise, seed)
    assert type(model).__name__ == "AUVLiftedModel"
    assert model.layout.name == vehicle
    if noise is None:  # the ship is logged under way, run from its measured start
        assert start.mode == ("measured" if vehicle == "kvlcc2-mmg" else "rest")
    # the ship's state is all measured: its search holds out segments of the record
    kind = model.provenance["selection"]["validation"]["kind"]
    assert kind == ("4 contiguous segments, leave one out" if vehicle == "kvlcc2-mmg"
                    else "split")
    _check(fits, bounds, rec, model)


def test_every_new_vehicle_has_a_default_suite_case_and_two_seeds():
    fast = {c[0] for c in CASES if not c[5]}
    assert fast == {"torpedo-fossen", "bluerov2-heavy", "kvlcc2-mmg"}
    # clean and 20 dB cases of the full record for every vehicle, at seeds 0 and 1
    full = {(c[0], c[2], c[3]) for c in CASES if c[1] >= 1200.0}
    assert full == {(v, n, s) for v in fast for n in (None, "eiv20db") for s in (0, 1)}


def test_bounds_agree_with_the_bench_results():
    """The bounds above are the bench's measured fits less a margin (or the targets)."""
    import json
    from pathlib import Path

    path = Path(__file__).parents[1] / "bench" / "results" / "vehicle_identification.json"
    cases = {(c["vehicle"], c["noise"], c["seed"]): c for c in
             json.loads(path.read_text())["cases"]}
    for vehicle, duration, noise, seed, bounds, _ in CASES:
        c = cases.get((vehicle, noise or "clean", seed))
        if c is None or c["duration_s"] != duration:
            continue
        for k, b in bounds.items():
            assert c["fit_percent"][k] >= b, (vehicle, noise, seed, k)
            assert b >= min(c["target"], c["fit_percent"][k] - 3.0)  # margin at most 3


# ------------------------------------------------------- the complementary attitude (step 2b)
def test_complementary_attitude_removes_the_random_walk_of_noisy_rates():
    from auvsid.auv.attitude import complementary_attitude, euler_attitude

    dt, tau = 0.1, 5.0

    def errors(n, seed):
        rng = np.random.default_rng(seed)
        t = np.arange(n) * dt
        rates = np.column_stack([0.02 * np.sin(0.9 * t) + 0.001 * np.sin(0.05 * t),
                                 0.03 * np.sin(0.4 * t + 1.0), np.zeros(n)])
        true = euler_attitude(rates, dt)
        sigma = 0.1 * rates[:, :2].std(axis=0)   # 20 dB white noise on p and q
        noisy = rates + np.column_stack([sigma * rng.standard_normal((n, 2)), np.zeros(n)])
        meas = euler_attitude(noisy, dt)
        model = 0.9 * true + 0.002   # a model's attitude: a 10 % gain error and an offset
        est = complementary_attitude(meas, model, dt, tau)
        return (meas - true).std(axis=0), (est - true).std(axis=0)

    short_meas, short_est = np.mean([errors(2000, s) for s in range(3)], axis=0)
    long_meas, long_est = np.mean([errors(8000, s) for s in range(3)], axis=0)
    assert np.all(short_est < 0.6 * short_meas) and np.all(long_est < 0.4 * long_meas)
    # the measured integral's error grows with the record (a random walk), the estimate's not
    assert np.all(long_meas > 1.5 * short_meas)
    assert np.all(long_est < 1.2 * short_est)
    t = np.arange(500) * dt
    true = np.column_stack([0.1 * np.sin(t), 0.05 * np.cos(0.3 * t)])
    np.testing.assert_allclose(complementary_attitude(true, true, dt, tau), true, atol=1e-15)


def test_attitude_filter_options():
    from auvsid._validation import InputError
    from auvsid.auv.layout import layout_from_vehicle
    from auvsid.auv.lifting import LiftingSpec
    from auvsid.auv.select import ATTITUDE_BUNDLE, SEARCH_GRID, _candidate, search_grid

    torpedo = layout_from_vehicle("torpedo-fossen")
    with pytest.raises(InputError, match="attitude_filter replaces the roll leak"):
        LiftingSpec(layout=torpedo, attitude_filter=5.0, roll_leak=5.0)
    s = LiftingSpec(layout=torpedo, attitude_filter=5.0)
    assert "attfilter=5" in s.label() and LiftingSpec.from_dict(s.to_dict()) == s
    assert "attitude_filter" not in LiftingSpec().to_dict()   # REMUS descriptions unchanged
    ship = layout_from_vehicle("kvlcc2-mmg")
    assert LiftingSpec(layout=ship, attitude_filter=5.0).attitude_filter is None  # no block
    names = [n for n, _ in search_grid(torpedo)]
    assert names[:2] == ["prefilter", ATTITUDE_BUNDLE]
    assert ATTITUDE_BUNDLE not in [n for n, _ in search_grid(ship)]
    assert search_grid(LiftingSpec().layout) == SEARCH_GRID
    c = _candidate(LiftingSpec(layout=torpedo, roll_leak=5.0), ATTITUDE_BUNDLE, (5.0, 0.4))
    assert (c.attitude_filter, c.prefilter, c.roll_leak) == (5.0, 0.4, None)
    assert _candidate(c, "roll_leak", 5.0) == c   # the leak is not tried on top of it


def test_rov_yaw_demand_matches_the_forces_noise_share():
    """Per-command 20 dB noise, projected on the generalized force: at the library default
    yaw moment (0.6 N m) the yaw moment's noise ratio is several times the forces'; at
    ROV_DEMAND it is within a factor 1.6 (docs/vehicle-records.md)."""
    import tomllib
    from pathlib import Path

    from auvsid.control.allocation import ThrustAllocator
    from auvsid.control.rov import excitation_commands
    from auvsid.experiments.vehicles import ROV_DEMAND, load_any

    veh = load_any("bluerov2-heavy")
    data = tomllib.loads(Path(veh.path).read_text(encoding="utf-8"))
    alloc = ThrustAllocator.from_actuators(data["actuators"])
    net = float(data["rigid_body"]["weight"]) - float(data["rigid_body"]["buoyancy"])

    def ratios(amplitude):
        cmd, _ = excitation_commands(alloc, 600.0, 0.1, amplitude=amplitude, net_weight=net)
        dev = cmd - np.median(cmd, axis=0)
        B = np.asarray(alloc.B)
        signal = (dev @ B.T).std(axis=0)
        noise = np.sqrt((B ** 2) @ (0.1 * cmd.std(axis=0)) ** 2)   # 20 dB per command
        return noise[[0, 1, 2, 5]] / signal[[0, 1, 2, 5]]             # X, Y, Z, N

    old = ratios((8.0, 8.0, 8.0, 0.6))
    new = ratios(ROV_DEMAND)
    assert old[3] > 2.5 * old[:3].max()
    assert new[3] < 1.6 * new[:3].max()


# ------------------------------------------------------------- the search's new pieces
def _ship_layout():
    from auvsid.auv.layout import VehicleLayout

    return VehicleLayout((("delta", "fin", None), ("n", "thrust", None)), ("u", "v", "r"),
                         submerged=False, thrust_features=True, name="ship")


def test_crossflow_columns_are_abs_yi_times_yj():
    from auvsid.auv.lifting import AUVLifting, LiftingSpec

    rng = np.random.default_rng(3)
    n = 400
    y = np.column_stack([1.0 + 0.1 * rng.standard_normal(n), 0.2 * rng.standard_normal(n),
                         0.05 * rng.standard_normal(n)])
    ut = np.column_stack([0.1 * rng.standard_normal(n), 5.0 + rng.standard_normal(n)])
    att = np.zeros((n, 2))
    spec = LiftingSpec(layout=_ship_layout(), products=True, crossflow=True, deflate=False)
    L = AUVLifting(spec).fit(ut, y, att)
    _, Z = L.features(ut, y, att)
    _, names = L.feature_names()
    assert len(names) == spec.n_zeta == Z.shape[1]
    out = {"u": 0, "v": 1, "r": 2}
    pairs = [(a, b) for a in out for b in out if a != b]
    for a, b in pairs:  # |y_a| y_b, standardised (step 4.5); inside the ranges, no clipping
        j = names.index(f"|{a}|{b}")
        raw = np.abs(y[:, out[a]]) * y[:, out[b]]
        np.testing.assert_allclose(Z[:, j] * L.zs_[j] + L.zm_[j], raw, rtol=1e-12,
                                   atol=1e-14)
    assert spec.n_zeta - spec.replace(crossflow=False).n_zeta == len(pairs)


def test_crossflow_needs_products_and_the_search_pairs_them():
    from auvsid._validation import InputError
    from auvsid.auv.lifting import LiftingSpec
    from auvsid.auv.select import HYDRO_BUNDLE, _candidate, search_grid

    lay = _ship_layout()
    with pytest.raises(InputError, match="crossflow=True extends the velocity products"):
        LiftingSpec(layout=lay, crossflow=True)
    base = LiftingSpec(layout=lay)
    assert _candidate(base, "crossflow", True).products
    both = _candidate(base, HYDRO_BUNDLE, True)
    assert both.products and both.crossflow and both.wash
    assert not _candidate(both, "products", False).crossflow
    names = [n for n, _ in search_grid(lay)]
    assert names[0] == "prefilter" and HYDRO_BUNDLE in names


def test_prefilter_keeps_slow_motion_and_removes_white_noise():
    from auvsid.auv.lifting import prefilter_records

    rng = np.random.default_rng(5)
    t = np.arange(6000) * 0.1
    slow = np.column_stack([np.sin(2 * np.pi * 0.01 * t), np.cos(2 * np.pi * 0.02 * t)])
    noise = 0.1 * rng.standard_normal(slow.shape)
    uf, yf = prefilter_records(slow + noise, slow, 0.1)   # cutoff 0.5 Hz at 10 Hz
    inner = slice(100, -100)  # away from the ends, where the padding acts
    np.testing.assert_allclose(yf[inner], slow[inner], atol=1e-3)   # the motion is kept
    left = np.var((uf - slow)[inner], axis=0) / np.var(noise, axis=0)
    assert np.all((left > 0.07) & (left < 0.13))          # ~ the 10 % of the band kept
    lists = prefilter_records([slow, slow], [slow, slow], 0.1)
    np.testing.assert_array_equal(lists[0][1], yf)


def test_search_scores_a_record_under_way_from_its_measured_start():
    from auvsid.auv import fit_lifted
    from auvsid.auv.fit import free_run_score
    from auvsid.auv.layout import layout_from_vehicle
    from auvsid.auv.lifting import LiftingSpec
    from auvsid.auv.select import split_free_run_score

    rec = vehicle_record("kvlcc2-mmg", duration=600.0, seed=0)
    n = rec.split_index(0.75)
    spec = LiftingSpec(layout=layout_from_vehicle("kvlcc2-mmg"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fit_lifted(rec.u[:n], rec.y[:n], rec.dt, spec)
    k = 600  # scored from 60 s on: a run from rest is still speeding up to 1.18 m/s there
    measured, _ = split_free_run_score(m, rec.u, rec.y, k)
    rest, _ = free_run_score(m, rec.u, rec.y, k)
    assert measured > 80.0 and measured > rest + 20.0


def test_attitude_filter_fit_records_its_passes_and_round_trips():
    import json

    from auvsid.auv.fit import ATTITUDE_PASSES, fit_lifted
    from auvsid.auv.layout import layout_from_vehicle
    from auvsid.auv.lifting import LiftingSpec

    rec = vehicle_record("bluerov2-heavy", duration=300.0, seed=2, noise="eiv20db")
    spec = LiftingSpec(layout=layout_from_vehicle("bluerov2-heavy"), attitude_filter=5.0,
                       prefilter=0.4, products=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fit_lifted(rec.u, rec.y, rec.dt, spec, siv=True)
    info = m.provenance["attitude_filter"]
    assert info["tau"] == 5.0 and info["first_fit_prefilter"] == 0.04
    assert len(info["window_scores"]) == ATTITUDE_PASSES
    kept = info["window_scores"][info["kept_pass"]]
    assert kept == max(s for s in info["window_scores"] if s is not None)
    assert m.provenance["siv_applied"]   # step 6 on the kept pass
    assert m.spec == spec and m.spec.roll_leak is None   # the model integrates without leak
    same = type(m).from_dict(json.loads(json.dumps(m.to_dict())))
    assert same.spec == spec
    np.testing.assert_array_equal(same.simulate(rec.u), m.simulate(rec.u))
