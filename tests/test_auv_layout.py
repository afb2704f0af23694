"""The AUV-aware lifted model for any actuator layout (``auvsid.auv.layout``).

* REMUS 100 (the default layout) is bit-identical to the code before layouts existed: the
  fingerprints of ``tests/data/auv_reference.json`` (written by
  ``tests/data/make_auv_reference.py`` before the change) are reproduced.
* A synthetic 3-DOF ship-like plant written here, whose nonlinear terms (thrust n|n|, the
  advance-speed term n·u, rudder forces u²·δ through a first-order rudder lag) are features
  of the ship layout, is recovered exactly from noise-free data.
* Shapes and names of the features of a four-fin torpedo and an eight-thruster ROV layout;
  a REMUS record with a subset of its outputs; the recursive forms on a non-REMUS layout;
  bad layouts and data refused with one-line errors.
"""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.auv import AUVLifting, FinEffectivenessRLS, LiftedRLS, LiftingSpec, fit_lifted
from auvsid.auv.fit import regressor_matrix, solve_regression
from auvsid.auv.layout import REMUS_LAYOUT, VehicleLayout, layout_from_vehicle
from auvsid.auv.lifting import command_lags
from auvsid.auv.select import search_grid
from auvsid.metrics import fit_percent

DATA = Path(__file__).parent / "data"
DT = 0.1
T_RUDDER = 0.5  # s, the ship plant's rudder lag
T_PROP = 2.0  # s, its propeller lag
#: the ship plant: linear part A on [u, v, r] and the coefficients of its nonlinear terms
A_SHIP = np.array([[0.98, 0.0, 0.0], [0.0, 0.90, 0.02], [0.0, 0.01, 0.92]])
K_THRUST = 2e-3  # u(k+1) += K_THRUST ñ|ñ|
K_ADVANCE = -1e-3  # u(k+1) += K_ADVANCE ñ u
K_RUDDER = np.array([0.0, 0.03, -0.02])  # [u v r](k+1) += K_RUDDER u² δ̃
K_WASH = np.array([0.0, 4e-4, -3e-4])  # [u v r](k+1) += K_WASH ñ|ñ| δ̃ (rudder in the wake)
SHIP = VehicleLayout((("delta", "fin", T_RUDDER), ("n", "thrust", T_PROP)),
                     outputs=("u", "v", "r"), submerged=False, thrust_features=True,
                     name="ship-plant")


def _load_reference_module():
    spec = importlib.util.spec_from_file_location("make_auv_reference",
                                                  DATA / "make_auv_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------- REMUS unchanged
def test_remus_fingerprints_unchanged():
    mod = _load_reference_module()
    ref = json.loads((DATA / "auv_reference.json").read_text())
    new = mod.compute()
    assert set(new) == set(ref["fingerprints"])
    same_platform = mod.environment() == ref["environment"]
    for key, r in ref["fingerprints"].items():
        n = new[key]
        assert n["shape"] == r["shape"], key
        if same_platform:  # the numbers of the code before layouts, to the bit
            assert n["sha256"] == r["sha256"], key
        elif r["norm"] is not None and not key.startswith("clean.multi."):
            # another BLAS kernel (another CPU, OPENBLAS_CORETYPE): the same numbers to
            # rounding, compared by their 2-norm. Not the forced-SIV fit on two 70 s pieces
            # ("clean.multi"): its model is unstable (spectral radius 1.16) and its free run
            # diverges, so its digits are rounding by nature; it is checked to the bit above
            assert float.fromhex(n["norm"]) == pytest.approx(float.fromhex(r["norm"]),
                                                             rel=1e-6, abs=1e-9), key


def test_remus_layout_is_the_default():
    spec = LiftingSpec()
    assert spec.layout == REMUS_LAYOUT and spec.lags == (1.0, 0.1, 0.1)
    assert (spec.n_xi, spec.n_zeta) == (27, 43)
    d = spec.to_dict()
    assert LiftingSpec.from_dict(d) == spec
    del d["layout"]  # a model file written before layouts: REMUS 100
    assert LiftingSpec.from_dict(d) == spec
    assert search_grid(REMUS_LAYOUT) == search_grid()
    assert dict(search_grid())["lags"] == (None, (0.5, 0.1, 0.1), (1.0, 0.1, 0.1),
                                           (2.0, 0.1, 0.1))


# ---------------------------------------------------------------------- the ship plant
def _lag(c, T):
    """ũ(0) = 0, ũ(k) = a ũ(k−1) + (1 − a) c(k−1), a = exp(−dt/T)."""
    a = np.exp(-DT / T)
    out = np.zeros_like(c)
    for k in range(1, c.shape[0]):
        out[k] = a * out[k - 1] + (1 - a) * c[k - 1]
    return out


def _multisine(rng, n, periods, amp):
    t = np.arange(n) * DT
    return sum(amp * np.sin(2 * np.pi * t / p + rng.uniform(0, 2 * np.pi)) for p in periods)


def ship_record(n=3000, seed=0, rudder_gain=1.0, wash=0.0):
    """Commands [δ, n] and outputs [u, v, r] of the plant, starting at rest."""
    rng = np.random.default_rng(seed)
    delta = _multisine(rng, n, (23.0, 13.0, 7.0, 4.0), 0.08)
    rps = 5.0 + _multisine(rng, n, (30.0, 17.0, 9.0), 0.8)
    rps[:30] = np.linspace(0.0, rps[30], 30)  # spin up from rest
    u_cmd = np.column_stack([delta, rps])
    dl, nl = _lag(delta, T_RUDDER), _lag(rps, T_PROP)
    y = np.zeros((n, 3))
    for k in range(n - 1):
        x = y[k]
        y[k + 1] = (A_SHIP @ x + K_RUDDER * rudder_gain * x[0] ** 2 * dl[k]
                    + wash * K_WASH * nl[k] * abs(nl[k]) * dl[k]
                    + np.array([K_THRUST * nl[k] * abs(nl[k]) + K_ADVANCE * nl[k] * x[0],
                                0.0, 0.0]))
    return u_cmd, y


def test_ship_plant_recovered_exactly():
    u, y = ship_record()
    spec = LiftingSpec(layout=SHIP, ridge=0.0, deflate=False, siv=False)
    m = fit_lifted(u, y, DT, spec)
    np.testing.assert_allclose(m.A, A_SHIP, atol=1e-8)
    xi, zeta = m.lifting.feature_names()
    L = m.lifting
    j = xi.index("n~|n~|")
    np.testing.assert_allclose(m.M[:, j] / L.xs_[j], [K_THRUST, 0, 0], atol=1e-9)
    j = zeta.index("n~*u")
    np.testing.assert_allclose(m.M[:, len(xi) + j] / L.zs_[j], [K_ADVANCE, 0, 0], atol=1e-9)
    j = zeta.index("u2*delta~")
    np.testing.assert_allclose(m.M[:, len(xi) + j] / L.zs_[j], K_RUDDER, atol=1e-8)
    y_sim = m.simulate(u)
    assert np.all(fit_percent(y, y_sim) > 99.999)
    # the model's own lags are the plant's (step 1)
    np.testing.assert_allclose(m.lagged_commands(u)[:, 0], _lag(u[:, 0], T_RUDDER),
                               atol=1e-12)


def test_ship_plant_with_propeller_wash_recovered_exactly():
    u, y = ship_record(wash=1.0)
    base = LiftingSpec(layout=SHIP, ridge=0.0, deflate=False, siv=False)
    m = fit_lifted(u, y, DT, base.replace(wash=True))
    np.testing.assert_allclose(m.A, A_SHIP, atol=1e-8)
    xi, zeta = m.lifting.feature_names()
    j = zeta.index("n~|n~|*delta~")
    np.testing.assert_allclose(m.M[:, len(xi) + j] / m.lifting.zs_[j], K_WASH, atol=1e-9)
    assert np.all(fit_percent(y, m.simulate(u)) > 99.999)
    # without the wash block the same data are not in the span of the features
    m0 = fit_lifted(u, y, DT, base)
    assert np.max(np.abs(m0.A - A_SHIP)) > 1e-4


def test_identify_with_a_vehicle_layout_selects_and_fits():
    import auvsid

    u, y = ship_record(n=2500, seed=1)
    ne = 1500  # identify on the first 60 %, free run from rest scored on the unseen 40 %
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = auvsid.identify(u[:ne], y[:ne], dt=DT, vehicle=SHIP)
    assert type(m).__name__ == "AUVLiftedModel" and m.layout == SHIP
    sel = m.provenance["selection"]
    assert sel["strategy"] == "auv-lifted" and "layout=[ship-plant" in sel["label"]
    y_sim = m.simulate(u)
    # a surface vessel's search starts with the velocity products and the wash block on
    # (auvsid.auv.select.SURFACE_BASE), which this plant does not have: 99.2 % on this record,
    # 99.9 % from the plain defaults, where the greedy search's 1-point margin keeps them
    assert np.all(fit_percent(y[ne:], y_sim[ne:]) > 98.5)
    same = type(m).from_dict(json.loads(json.dumps(m.to_dict())))  # the model file
    assert same.layout == SHIP and same.spec == m.spec
    np.testing.assert_array_equal(same.simulate(u), y_sim)


def test_ship_layout_several_experiments_and_a_start_under_way():
    # two runs from rest, one fit (no regression row spans the two): exact; a piece cut
    # from a third run under way, run free from its measured first samples (its lags start
    # settled at its first command, the plant's were not: a transient of a few T_prop)
    runs = [ship_record(n=1500, seed=s) for s in (4, 5)]
    spec = LiftingSpec(layout=SHIP, ridge=0.0, deflate=False, siv=False)
    m = fit_lifted([r[0] for r in runs], [r[1] for r in runs], DT, spec)
    assert m.provenance["n_experiments"] == 2
    assert m.provenance["start_attitude"]["reason"] == "no attitude block"
    np.testing.assert_allclose(m.A, A_SHIP, atol=1e-8)
    u6, y6 = ship_record(n=2000, seed=6)
    piece_u, piece_y = u6[800:], y6[800:]
    y_sim = m.simulate(piece_u, y_init=piece_y[:50])
    np.testing.assert_allclose(y_sim[0], piece_y[0])
    assert np.all(fit_percent(piece_y[50:], y_sim[50:]) > 90.0)
    assert np.abs(y_sim[-300:] - piece_y[-300:]).max() < 1e-6  # the transient has died out
    # the piece as an experiment of the fit too: it is fitted with its own start
    m3 = fit_lifted([r[0] for r in runs] + [piece_u], [r[1] for r in runs] + [piece_y], DT,
                    spec)
    assert m3.provenance["n_experiments"] == 3
    assert np.all(fit_percent(piece_y[50:], m3.simulate(piece_u, y_init=piece_y[:50])[50:])
                  > 90.0)


def test_identify_vehicle_refuses_bad_data_and_options():
    import auvsid

    u, y = ship_record(n=600)
    with pytest.raises(InputError, match=r"y has 2 columns but the layout of 'ship-plant' has 3"):
        auvsid.identify(u, y[:, :2], dt=DT, vehicle=SHIP)
    with pytest.raises(InputError, match=r"u has 3 columns but the layout"):
        auvsid.identify(np.column_stack([u, u[:, :1]]), y, dt=DT, vehicle=SHIP)
    with pytest.raises(ValueError, match="does not take order"):
        auvsid.identify(u, y, dt=DT, vehicle=SHIP, order=4)


def test_recursive_forms_on_a_ship_layout():
    u, y = ship_record(n=2400, seed=3)
    spec = LiftingSpec(layout=SHIP, ridge=1e-6)
    rls = LiftedRLS(spec=spec, forgetting=1.0).initialize(u[:1200], y[:1200], dt=DT)
    rls.update_block(u[1200:], y[1200:])
    assert rls.theta_.shape == (3 + spec.n_xi + spec.n_zeta + 1, 3)
    # at λ = 1 the recursion is the batch solution with the initial window's ridge
    L = rls.lifting_
    ut = command_lags(u, DT, spec.lags)
    X, Z = L.features(ut, y, np.zeros((y.shape[0], 2)))
    Phi = regressor_matrix(y[:-1] / rls.sy_, X[:-1], Z[:-1])
    theta = solve_regression(Phi, y[1:] / rls.sy_, rls.R_)
    np.testing.assert_allclose(rls.theta_, theta, rtol=1e-6, atol=1e-8)
    # fin effectiveness of the rudder: 1 on the plant itself, 0.5 with its force halved
    m = fit_lifted(u, y, DT, LiftingSpec(layout=SHIP, ridge=0.0, deflate=False, siv=False))
    fe = FinEffectivenessRLS(m, forgetting=0.995).update_block(u, y)
    assert fe.effectiveness_.shape == (1,) and abs(fe.effectiveness_[0] - 1.0) < 1e-4
    uh, yh = ship_record(n=2400, seed=3, rudder_gain=0.5)
    fe = FinEffectivenessRLS(m, forgetting=0.995).update_block(uh, yh)
    assert abs(fe.effectiveness_[0] - 0.5) < 0.02


# ---------------------------------------------------------------------- REMUS subset
def test_remus_record_with_a_subset_of_outputs():
    # 150 s records (clean and 30 dB EIV noise): the free run of the u, v, r model fitted on
    # each reproduces it (the six-output model's fits on them: 97.7/94.9/92.1 and
    # 95.3/88.9/93.1 % on u/v/r)
    d = np.load(DATA / "auv_reference_records.npz")
    lay = REMUS_LAYOUT.replace(outputs=["u", "v", "r"], submerged=False)
    spec = LiftingSpec(layout=lay, siv=False)
    assert not spec.attitude and spec.n_zeta == 2 * 3 * 2 + 2 * (1 + 2 * 3)
    for key in ("0", "1"):
        u, y = d["u" + key], d["y" + key][:, [0, 1, 5]]  # u, v, r
        m = fit_lifted(u, y, DT, spec)
        assert m.A.shape == (3, 3) and m.y_names == ["u", "v", "r"]
        fits = fit_percent(y, m.simulate(u))
        assert np.all(fits > 80.0) and fits[0] > 90.0, fits
    with pytest.raises(InputError, match="y has 6 columns but the layout has 3 outputs"):
        fit_lifted(u, d["y0"], DT, spec)


# ---------------------------------------------------------------------- shapes and names
def _random_signals(lay, n=400, seed=0):
    rng = np.random.default_rng(seed)
    ut = rng.uniform(-0.3, 0.3, (n, lay.n_in))
    y = rng.normal(scale=0.1, size=(n, lay.n_out))
    if lay.index("u") >= 0:
        y[:, lay.index("u")] += 1.5
    return ut, y, rng.normal(scale=0.05, size=(n, 2))


def test_four_fin_torpedo_layout_features():
    acts = [{"name": "n", "kind": "propeller", "time_constant_s": 0.1}] + [
        {"name": f"d{i}", "kind": "fin", "time_constant_s": 0.1} for i in range(1, 5)]
    lay = layout_from_vehicle(acts)
    assert lay.fins == (1, 2, 3, 4) and lay.thrusters == (0,) and lay.has_attitude
    spec = LiftingSpec(layout=lay, deflate=False)
    ut, y, att = _random_signals(lay)
    lift = AUVLifting(spec).fit(ut, y, att)
    X, Z = lift.features(ut, y, att)
    hu, hy, hs = spec.hu, spec.hy, spec.hs
    assert X.shape == (400, 5 + 2 * 5 * hu + 1)
    assert Z.shape == (400, 2 * 6 * hy + 4 * (1 + 2 * hs) + 1 + 5)
    xi, zeta = lift.feature_names()
    assert (len(xi), len(zeta)) == (X.shape[1], Z.shape[1])
    assert xi[:5] == ["n~", "d1~", "d2~", "d3~", "d4~"] and xi[-1] == "n~|n~|"
    k = 2 * 6 * hy
    assert zeta[k:k + 4] == ["u2*d1~", "u2*d2~", "u2*d3~", "u2*d4~"]
    assert zeta[k + 4] == "u2*d1~_cos1" and "n~*u" in zeta
    assert zeta[-5:] == ["phi", "theta", "sin(theta)", "cos(theta)", "cos(theta)sin(phi)"]
    # the u²-scheduled columns are u² times the fin's own columns (before standardisation)
    raw = Z * lift.zs_ + lift.zm_
    j = zeta.index("u2*d3~")
    np.testing.assert_allclose(raw[:, j], np.clip(y[:, 0], lift.lo_[5], lift.hi_[5]) ** 2
                               * ut[:, 3], rtol=1e-10, atol=1e-14)


def test_eight_thruster_rov_layout_features():
    acts = [{"name": f"t{i}", "kind": "thruster", "time_constant_s": 0.03, "neutral": 1500.0}
            for i in range(1, 9)]
    lay = layout_from_vehicle(acts, outputs=("u", "v", "w", "r"))
    assert lay.fins == () and lay.thrusters == tuple(range(8)) and not lay.has_attitude
    assert lay.neutral == (1500.0,) * 8
    spec = LiftingSpec(layout=lay)
    assert not spec.attitude and spec.n_sched == 0
    ut, y, att = _random_signals(lay)
    lift = AUVLifting(spec).fit(ut, y, att)
    X, Z = lift.features(ut, y, att)
    assert X.shape == (400, 8 + 2 * 8 * spec.hu + 8)
    assert Z.shape == (400, 2 * 4 * spec.hy + 8)
    xi, zeta = lift.feature_names()
    assert xi[-8:] == [f"t{i}~|t{i}~|" for i in range(1, 9)]
    assert zeta[-8:] == [f"t{i}~*u" for i in range(1, 9)]
    # velocity products (Coriolis, quadratic damping): l (l + 1) / 2 more columns
    sp2 = spec.replace(products=True, deflate=False)
    lift2 = AUVLifting(sp2).fit(ut, y, att)
    _, Z2 = lift2.features(ut, y, att)
    _, zeta2 = lift2.feature_names()
    assert Z2.shape[1] == Z.shape[1] + 10 == len(zeta2)
    assert zeta2[-10:] == ["|u|u", "u*v", "u*w", "u*r", "|v|v", "v*w", "v*r", "|w|w", "w*r",
                           "|r|r"]
    raw2 = Z2 * lift2.zs_ + lift2.zm_
    np.testing.assert_allclose(raw2[:, zeta2.index("v*r")], y[:, 1] * y[:, 3], rtol=1e-10,
                               atol=1e-14)
    np.testing.assert_allclose(raw2[:, zeta2.index("|w|w")], np.abs(y[:, 2]) * y[:, 2],
                               rtol=1e-10, atol=1e-14)
    raw = X * lift.xs_ + lift.xm_
    np.testing.assert_allclose(raw[:, xi.index("t3~|t3~|")], ut[:, 2] * np.abs(ut[:, 2]),
                               rtol=1e-10, atol=1e-14)
    # PWM commands are lifted relative to their neutral 1500 µs (rest is 0)
    rng = np.random.default_rng(1)
    pwm = 1500.0 + rng.uniform(-200, 200, (300, 8))
    pwm[:5] = 1500.0
    yy = np.cumsum(rng.normal(scale=0.01, size=(300, 4)), axis=0)
    m = fit_lifted(pwm, yy, DT, spec.replace(siv=False))
    np.testing.assert_allclose(m.lagged_commands(pwm),
                               command_lags(pwm - 1500.0, DT, lay.lags), atol=1e-12)


def test_layout_from_shipped_vehicles():
    remus = layout_from_vehicle("remus100-fossen")
    assert remus.commands == (("n", "thrust", 1.0), ("delta_r", "fin", 0.1),
                              ("delta_s", "fin", 0.1))
    assert remus.thrust_features and remus.has_attitude
    ship = layout_from_vehicle("kvlcc2-mmg")
    assert ship.outputs == ("u", "v", "r") and not ship.submerged
    assert ship.kinds == ("fin", "thrust")


# ---------------------------------------------------------------------- refusals
@pytest.mark.parametrize("kwargs, message", [
    ({"commands": (("n", "jet", 1.0),)}, r"commands\[0\] \('n'\): unknown kind 'jet'"),
    ({"commands": (("n", "thrust", 1.0), ("n", "fin", 0.1))}, r"duplicate name"),
    ({"commands": (("n", "thrust", -1.0),)}, r"lag must be a finite time constant"),
    ({"commands": ()}, r"no commands"),
    ({"commands": (("n", "thrust", 1.0),), "outputs": ("u", "x")}, r"unknown output\(s\)"),
    ({"commands": (("n", "thrust", 1.0),), "outputs": ("u", "u")}, r"duplicate outputs"),
    ({"commands": (("n", "thrust", 1.0),), "neutral": (1.0, 2.0)}, r"neutral must hold 1"),
])
def test_bad_layouts_refused(kwargs, message):
    with pytest.raises(InputError, match=message) as exc:
        VehicleLayout(**kwargs)
    assert "\n" not in str(exc.value)


def test_bad_specs_and_vehicles_refused():
    no_u = VehicleLayout((("d", "fin", None),), outputs=("v", "r"))
    with pytest.raises(InputError, match="needs the surge speed u"):
        LiftingSpec(layout=no_u)
    assert LiftingSpec(layout=no_u, sched=False).n_sched == 0
    with pytest.raises(InputError, match="one time constant per command"):
        LiftingSpec(layout=SHIP, lags=(1.0, 0.1, 0.1))
    with pytest.raises(InputError, match=r"actuators\[0\] \('x'\): unknown kind 'sail'"):
        layout_from_vehicle([{"name": "x", "kind": "sail", "time_constant_s": 1.0}])
    with pytest.raises(InputError, match="unknown vehicle"):
        layout_from_vehicle("no-such-vehicle")
    u, y = ship_record(n=600)
    m = fit_lifted(u, y, DT, LiftingSpec(layout=SHIP, siv=False))
    with pytest.raises(InputError, match=r"channels must be fin commands"):
        FinEffectivenessRLS(m, channels=(1,))


@pytest.mark.parametrize("name", ["remus100-fossen", "remus100-prestero", "torpedo-fossen",
                                  "bluerov2-heavy", "kvlcc2-mmg"])
def test_layout_read_from_the_file_equals_the_loaded_vehicles(name):
    """identify(vehicle=NAME) reads the actuator list without the simulator; the layout is
    the one of the vehicle the simulator loads."""
    from auvsid.sim import load_vehicle
    from auvsid.sim.mmg import load_mmg

    loaded = load_mmg(name) if name == "kvlcc2-mmg" else load_vehicle(name)
    assert layout_from_vehicle(name) == layout_from_vehicle(loaded)


def test_unknown_vehicle_name_lists_the_shipped_ones():
    with pytest.raises(InputError, match="unknown vehicle 'remus200'; shipped vehicles: .*"
                                         "torpedo-fossen") as e:
        layout_from_vehicle("remus200")
    assert "\n" not in str(e.value)
