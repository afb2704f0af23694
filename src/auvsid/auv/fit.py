"""Ridge least squares and simulated-output IV for the lifted AUV model.

Steps 5 and 6 of ``docs/theory/auv-model.md``.

Regression on the scaled outputs ys = y/std(y) (std only, so rest stays 0):

    Φ(k) = [ys(k), ξ(k), ζ(k), 1],   target ys(k+1),   Θ = (ΦᵀΦ + λN W)⁻¹ ΦᵀY       (step 5)

with W = diag(0 on ys, 1 on the features, 0 on the intercept).  The SIV step (step 6)
replaces Φ by instruments Z(k) = [ŷs(k), ξ(k), ζ̂(k), 1] built from the step-5 model's free
run over the identification window: Θ_IV = (ZᵀΦ + λN W)⁻¹ ZᵀY, kept only when validation
accepts it (score ≥ LS score − 0.5 with ``siv="gated"``, ``docs/theory/selection.md``).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from auvsid._params import validate_params
from auvsid._validation import InputError, as_matrix, check_positive
from auvsid.auv.attitude import (
    complementary_attitude,
    euler_attitude,
    fit_start_attitudes,
    start_attitude_paths,
)
from auvsid.auv.layout import REMUS_LAYOUT
from auvsid.auv.lifting import AUVLifting, LiftingSpec, command_lags
from auvsid.auv.model import AUVLiftedModel
from auvsid.identify._base import (
    BaseEstimator,
    _fingerprint,
    check_dt,
    check_experiments,
    is_experiment_list,
)

__all__ = [
    "AUVLifted",
    "SIV_TOLERANCE",
    "check_units",
    "VALIDATION_SPLIT",
    "experiment_start_attitudes",
    "fit_lifted",
    "free_run_score",
    "regressor_matrix",
    "ridge_weights",
    "solve_regression",
]

#: SIV kept when its validation score >= the LS score minus this (the SIV gate)
SIV_TOLERANCE = 0.5
#: estimation fraction of the validation split inside the identification window
VALIDATION_SPLIT = 0.75
#: per-output fit clamp of the validation score
FIT_CLAMP = -100.0


def regressor_matrix(ys, X, Z):
    """Φ = [ys, ξ, ζ, 1], shape (N, 6 + n_xi + n_zeta + 1) (step 5).

    >>> regressor_matrix(np.zeros((2, 6)), np.ones((2, 3)), np.ones((2, 1))).shape
    (2, 11)
    """
    return np.hstack([ys, X, Z, np.ones((ys.shape[0], 1))])


def ridge_weights(n_y, n_feat):
    """W = diag(0 on the outputs, 1 on the features, 0 on the intercept) (step 5).

    >>> ridge_weights(2, 3).tolist()
    [0.0, 0.0, 1.0, 1.0, 1.0, 0.0]
    """
    return np.r_[np.zeros(n_y), np.ones(n_feat), 0.0]


def solve_regression(Phi, Yt, penalty, Zinst=None):
    """Θ = (ZᵀΦ + diag(penalty))⁻¹ ZᵀY with Z = Φ by default (LS), shape (d, l).

    Parameters
    ----------
    Phi : ndarray, shape (N, d)
    Yt : ndarray, shape (N, l)
        Targets (rows aligned with Phi).
    penalty : ndarray, shape (d,)
        Ridge diagonal λN W.
    Zinst : ndarray, shape (N, d), optional
        Instruments (SIV step 6).

    Examples
    --------
    >>> Phi = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    >>> solve_regression(Phi, Phi @ [[2.0], [3.0]], np.zeros(2)).ravel().round(12).tolist()
    [2.0, 3.0]
    """
    Z = Phi if Zinst is None else Zinst
    G = Z.T @ Phi + np.diag(penalty)  # ZᵀΦ + λN W
    rhs = Z.T @ Yt
    try:
        return np.linalg.solve(G, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(G, rhs, rcond=None)[0]


#: largest plausible body rate in rad/s: larger values look like deg/s (one turn per ~2 s)
MAX_RATE = 3.0
#: largest plausible fin command in rad (90°): larger values look like degrees
MAX_FIN = np.pi / 2


def check_units(u, y, layout=REMUS_LAYOUT):
    """Raise ``InputError`` when the rates look like deg/s or the fin commands like degrees.

    Rates whose 99.5th percentile of |p|, |q|, |r| exceeds 3 rad/s, or fin commands beyond
    90°, cannot be an AUV's in rad; small rates in deg/s (below 3°/s) cannot be told apart.
    The rates and fins are the layout's (REMUS 100: outputs 3-5, inputs 1 and 2).

    >>> import numpy as np
    >>> check_units(np.zeros((5, 3)), np.full((5, 6), 0.1)) is None
    True
    """
    rates = list(layout.rate_outputs)
    if rates:
        peak = float(np.percentile(np.abs(y[:, rates]), 99.5))
        if peak > MAX_RATE:
            if layout == REMUS_LAYOUT:
                what, where, fix = "p, q, r", "outputs 3-5", "np.radians(y[:, 3:6])"
            else:
                what = ", ".join(layout.outputs[i] for i in rates)
                where, fix = f"outputs {rates}", f"np.radians(y[:, {rates}])"
            raise InputError(f"the rates {what} ({where}) reach {peak:.3g} (99.5th percentile):"
                             f" they look like deg/s, the AUV model needs rad/s ({fix})"
                             "; pass method=... to identify them as they are")
    fins = list(layout.fins)
    if fins:
        peak = float(np.max(np.abs(u[:, fins])))
        if peak > MAX_FIN:
            where = "inputs 1, 2" if layout == REMUS_LAYOUT else f"inputs {fins}"
            raise InputError(f"the fin commands ({where}) reach {peak:.3g}: they look like "
                             "degrees, the AUV model needs rad; pass method=... to use them as "
                             "they are")


def _validate(u, y, dt, layout=REMUS_LAYOUT):
    if layout != REMUS_LAYOUT:
        layout.check_channels(np.asarray(u), np.asarray(y))
    u = as_matrix("u", u, layout.n_in, min_rows=20)
    y = as_matrix("y", y, layout.n_out, min_rows=20)
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y must have the same number of samples, got {u.shape[0]} and "
                         f"{y.shape[0]}")
    check_units(u, y, layout)
    return u, y, check_positive("dt", dt)


def _validate_experiments(u, y, dt, layout=REMUS_LAYOUT):
    """Lists of experiments checked one by one (errors name the experiment)."""
    us, ys = check_experiments("AUVLifted", u, y)
    out_u, out_y = [], []
    for i, (ui, yi) in enumerate(zip(us, ys, strict=True)):
        if layout != REMUS_LAYOUT:
            layout.check_channels(np.asarray(ui), np.asarray(yi), f"experiment {i}")
        ui = as_matrix(f"u of experiment {i}", ui, layout.n_in, min_rows=20)
        yi = as_matrix(f"y of experiment {i}", yi, layout.n_out, min_rows=20)
        try:
            check_units(ui, yi, layout)
        except InputError as exc:
            raise InputError(f"experiment {i}: {exc}") from None
        out_u.append(ui)
        out_y.append(yi)
    return out_u, out_y, check_positive("dt", dt)


def _assemble(Theta, sy, spec, lifting, dt, prov, u_names, y_names):
    """Undo the output scaling: y = sy ⊙ ys, so A = S A_s S⁻¹, M = S M_s, b = S b_s."""
    l = sy.shape[0]
    A_s = Theta[:l].T
    M_s = Theta[l:-1].T
    b_s = Theta[-1]
    A = sy[:, None] * A_s / sy[None, :]
    M = sy[:, None] * M_s
    b = sy * b_s
    return AUVLiftedModel(A, M, b, lifting, dt, u_names=u_names, y_names=y_names,
                          provenance=prov)


def fit_lifted(u, y, dt, spec=None, siv=None, u_names=None, y_names=None):
    """Fit the lifted model (steps 1-6 of ``docs/theory/auv-model.md``) on one window.

    Parameters
    ----------
    u : array_like, shape (n_samples, m), or a list of them
        Commands of ``spec.layout`` ([n_cmd, δr_cmd, δs_cmd] for the default REMUS 100
        layout); the record starts at rest.  Several experiments
        as a list, one array per experiment: the lags and the attitude are computed in each
        experiment from its own start (the lags from rest, or settled at the first command
        for an experiment recorded under way: :func:`experiment_lags`), the lifting's ranges
        and the output scales over all of them, and the regression rows (k -> k+1) are
        formed inside each experiment and stacked.
    y : array_like, shape (n_samples, l), or a list of them
        The layout's body velocities ([u v w p q r] by default), rates in rad/s.
    dt : float
    spec : LiftingSpec, optional
        Default :class:`LiftingSpec()` (the REMUS 100 layout).
    siv : bool, optional
        Apply the SIV step (ungated); default ``spec.siv is True``.  The gate of
        ``siv="gated"`` is applied by :class:`AUVLifted`.

    Returns
    -------
    AUVLiftedModel
        ``provenance`` holds the options, the ridge, whether SIV was applied and timings.

    Examples
    --------
    >>> from auvsid.experiments.records import remus_record
    >>> rec = remus_record(seed=0, duration=120.0)
    >>> m = fit_lifted(rec.u, rec.y, rec.dt)
    >>> m.spec.hu, m.n_lifted, m.provenance["siv_applied"]
    (4, 70, False)
    """
    spec = LiftingSpec() if spec is None else spec
    if not isinstance(spec, LiftingSpec):
        raise InputError(f"spec must be a LiftingSpec, got {type(spec).__name__}")
    if spec.attitude_filter is not None:  # step 2b: the complementary attitude
        if is_experiment_list(u):
            raise InputError("attitude_filter takes one record, not a list of experiments")
        return _fit_attitude_filter(u, y, dt, spec, (spec.siv is True) if siv is None else
                                    bool(siv), u_names, y_names)
    if spec.prefilter is not None:  # identification only (LiftingSpec.prefilter)
        from auvsid.auv.lifting import prefilter_records

        if is_experiment_list(u):
            _validate_experiments(u, y, dt, spec.layout)
        else:
            _validate(u, y, dt, spec.layout)
        u, y = prefilter_records(u, y, spec.prefilter)
    if is_experiment_list(u):
        return _fit_lifted_experiments(u, y, dt, spec, siv, u_names, y_names)
    lay = spec.layout
    u, y, dt = _validate(u, y, dt, lay)
    siv = (spec.siv is True) if siv is None else bool(siv)
    t0 = time.perf_counter()
    ut = command_lags(lay.centre(u), dt, spec.lags)  # step 1
    att = euler_attitude(lay.rates(y), dt, spec.roll_leak,
                         midpoint=spec.kinematics == "midpoint")  # step 2
    lifting = AUVLifting(spec).fit(ut, y, att)  # steps 3-4
    X, Z = lifting.features(ut, y, att)
    sy = y.std(axis=0)
    if np.any(sy == 0):
        raise InputError(f"output(s) {np.flatnonzero(sy == 0).tolist()} are constant: nothing "
                         "to identify")
    ys = y / sy  # scale only, rest stays 0 (step 5)
    Phi = regressor_matrix(ys[:-1], X[:-1], Z[:-1])
    Yt = ys[1:]
    n_rows = Phi.shape[0]
    if n_rows <= Phi.shape[1]:
        raise InputError(f"data too short: {Phi.shape[1]} regressors need more than "
                         f"{Phi.shape[1]} samples, got {y.shape[0]}")
    penalty = spec.ridge * n_rows * ridge_weights(lay.n_out, spec.n_xi + spec.n_zeta)
    Theta = solve_regression(Phi, Yt, penalty)
    t_ls = time.perf_counter() - t0
    prov = {"method": "AUVLifted", "options": spec.to_dict(), "label": spec.label(),
            "n_samples": int(y.shape[0]), "data_fingerprint": _fingerprint(u, y),
            "n_parameters": int(Theta.size), "estimator": "ridge LS (step 5)",
            "siv_applied": False, "fit_seconds": round(t_ls, 3)}
    model = _assemble(Theta, sy, spec, lifting, dt, prov, u_names, y_names)
    if not siv:
        return model
    # step 6: instruments from the step-5 model's free run over the same window
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yh = model.simulate(u, x0=y[0])
    if not np.all(np.isfinite(yh)):
        model.provenance["siv_applied"] = False
        model.provenance["siv_reason"] = "the LS model's free run diverged: no instruments"
        return model
    atth = euler_attitude(lay.rates(yh), dt, spec.roll_leak,
                          midpoint=spec.kinematics == "midpoint")
    _, Zh = lifting.features(ut, yh, atth)
    Zinst = regressor_matrix(yh[:-1] / sy, X[:-1], Zh[:-1])
    Theta_iv = solve_regression(Phi, Yt, penalty, Zinst)
    prov = {**prov, "estimator": "simulated-output IV (step 6)", "siv_applied": True,
            "fit_seconds": round(time.perf_counter() - t0, 3)}
    return _assemble(Theta_iv, sy, spec, lifting, dt, prov, u_names, y_names)


#: refits of the complementary attitude (``LiftingSpec.attitude_filter``, step 2b)
ATTITUDE_PASSES = 5
#: prefilter cutoff (fraction of Nyquist) of the first fit of step 2b, at most
BOOT_PREFILTER = 0.04


def _fit_attitude_filter(u, y, dt, spec, siv=False, u_names=None, y_names=None):
    """:func:`fit_lifted` with the complementary attitude of step 2b.

    A first fit at the prefilter cutoff min(``spec.prefilter``, :data:`BOOT_PREFILTER`),
    with the roll leaked at τ = ``spec.attitude_filter`` (the errors-in-variables noise
    biases it least, though it cannot resolve a fast roll), supplies a free run; the
    regression's attitude is then :func:`~auvsid.auv.attitude.complementary_attitude` of
    the measured rates' integral and that run's attitude, the LS fit (step 5) repeated on
    it :data:`ATTITUDE_PASSES` times, each pass from the previous pass's free run.  Kept:
    the pass whose free run over the window fits the (prefiltered) outputs best
    (:func:`free_run_score`).  With ``siv`` the SIV step (step 6) follows on that pass's
    attitude, its instruments from the kept model's free run.
    """
    from auvsid.auv.lifting import prefilter_records

    lay = spec.layout
    u, y, dt = _validate(u, y, dt, lay)
    t0 = time.perf_counter()
    tau = spec.attitude_filter
    mid = spec.kinematics == "midpoint"
    boot_pf = BOOT_PREFILTER if spec.prefilter is None else min(spec.prefilter, BOOT_PREFILTER)
    model = fit_lifted(u, y, dt, spec.replace(attitude_filter=None, roll_leak=tau,
                                              prefilter=boot_pf, siv=False), siv=False)
    uf, yf = prefilter_records(u, y, spec.prefilter) if spec.prefilter is not None else (u, y)
    sy = yf.std(axis=0)
    if np.any(sy == 0):
        raise InputError(f"output(s) {np.flatnonzero(sy == 0).tolist()} are constant: nothing "
                         "to identify")
    ut = command_lags(lay.centre(uf), dt, spec.lags)  # step 1
    meas = euler_attitude(lay.rates(yf), dt, None, midpoint=mid)  # step 2, measured rates
    best, best_score, scores = None, -np.inf, []
    for _ in range(ATTITUDE_PASSES):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ysim, states = model.simulate(uf, x0=yf[0], return_states=True)
        if not np.all(np.isfinite(ysim)):
            break
        # the run's own attitude (its kinematics, held in its ranges): [y, ũ, φ̂, θ̂]
        att = complementary_attitude(meas, states[:, -2:], dt, tau)  # step 2b
        lifting = AUVLifting(spec).fit(ut, yf, att)  # steps 3-4
        X, Z = lifting.features(ut, yf, att)
        Phi = regressor_matrix(yf[:-1] / sy, X[:-1], Z[:-1])
        if Phi.shape[0] <= Phi.shape[1]:
            raise InputError(f"data too short: {Phi.shape[1]} regressors need more than "
                             f"{Phi.shape[1]} samples, got {y.shape[0]}")
        penalty = spec.ridge * Phi.shape[0] * ridge_weights(lay.n_out, spec.n_xi + spec.n_zeta)
        Theta = solve_regression(Phi, yf[1:] / sy, penalty)  # step 5
        model = _assemble(Theta, sy, spec, lifting, dt, {}, u_names, y_names)
        score, _ = free_run_score(model, uf, yf, 0)
        scores.append(round(score, 3) if np.isfinite(score) else None)
        if score > best_score:
            best, best_score = model, score
            kept = (lifting, X, Phi, penalty, states)
    if best is None:  # no pass ran: the measured-rate attitude
        model = fit_lifted(u, y, dt, spec.replace(attitude_filter=None), siv=False,
                           u_names=u_names, y_names=y_names)
        model.provenance["attitude_filter"] = {"passes": 0, "reason": "the first fit's free "
                                               "run diverged: the measured-rate attitude"}
        return model
    estimator, siv_applied = "ridge LS (step 5) on the complementary attitude (step 2b)", False
    if siv:  # step 6 on the kept pass: instruments from its model's free run
        lifting, X, Phi, penalty, _ = kept
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yh, sh = best.simulate(uf, x0=yf[0], return_states=True)
        if np.all(np.isfinite(yh)):
            _, Zh = lifting.features(ut, yh, sh[:, -2:])
            Zinst = regressor_matrix(yh[:-1] / sy, X[:-1], Zh[:-1])
            Theta_iv = solve_regression(Phi, yf[1:] / sy, penalty, Zinst)
            best = _assemble(Theta_iv, sy, spec, lifting, dt, {}, u_names, y_names)
            estimator = "simulated-output IV (step 6) on the complementary attitude (step 2b)"
            siv_applied = True
    best.provenance.update({
        "method": "AUVLifted", "options": spec.to_dict(), "label": spec.label(),
        "n_samples": int(y.shape[0]), "data_fingerprint": _fingerprint(u, y),
        "n_parameters": int(best.A.size + best.M.size + best.b.size),
        "estimator": estimator, "siv_applied": siv_applied,
        "attitude_filter": {"tau": tau, "first_fit_prefilter": boot_pf,
                            "window_scores": scores, "kept_pass": int(np.argmax(
                                [-np.inf if v is None else v for v in scores]))},
        "fit_seconds": round(time.perf_counter() - t0, 3)})
    return best


def starts_at_rest(y, window=None, tol=None, layout=REMUS_LAYOUT) -> bool:
    """Whether an AUV record starts at rest: its surge speed (output 0) over the first
    ``window`` samples has a median |u| within ``tol`` of its range (1st to 99th
    percentile), the thresholds of :func:`auvsid.model.simulation.rest_offset`.

    The surge speed says whether the propeller was already turning (the rpm lag is the
    one that matters; the other outputs respond to a start from rest within a second).
    For a layout without u among its outputs every output is judged so (all must be at
    rest).

    >>> import numpy as np
    >>> y = np.outer(np.linspace(0, 2, 100), np.ones(6))
    >>> starts_at_rest(y), starts_at_rest(y[50:])
    (True, False)
    """
    from auvsid.model.simulation import REST_SAMPLES, REST_TOL

    w = REST_SAMPLES if window is None else int(window)
    tol = REST_TOL if tol is None else float(tol)
    y = np.asarray(y, dtype=float)
    iu = layout.index("u")
    cols = [iu] if iu >= 0 else list(range(y.shape[1]))
    for c in cols:
        sig = y[:, c]
        lo, hi = np.percentile(sig, [1.0, 99.0])
        if not np.median(np.abs(sig[:w])) <= tol * max(hi - lo, 0.0):
            return False
    return True


def experiment_lags(u, y, dt, lags, layout=REMUS_LAYOUT):
    """The lagged commands of one experiment (step 1) and their start ũ(0).

    An experiment that starts at rest (:func:`starts_at_rest`) starts its lags at rest, as a
    single record does; one recorded under way (a run cut from a longer log, a manoeuvre
    started at speed) starts them settled at its first command, ũ(0) = u(0), the start
    ``AUVLiftedModel.simulate(u, y_init=...)`` uses.  Returns (ũ, ũ(0)): ũ relative to the
    layout's rest, ũ(0) in the commands' own units (the ``lag0`` of ``simulate``).
    """
    if starts_at_rest(y, layout=layout):
        rest = np.zeros(u.shape[1]) if layout.neutral is None else np.asarray(layout.neutral)
        return command_lags(layout.centre(u), dt, lags), rest
    u0 = u[0].copy()
    c = layout.centre(u)
    c0 = c[0].copy()
    return command_lags(c - c0, dt, lags) + c0, u0  # linear lags: ũ - ũ(0) starts at 0


def experiment_start_attitudes(ys, feats, sy, dt, spec):
    """The start attitude (φ0, θ0) of each experiment of a multi-experiment fit (step 2).

    An experiment that starts at rest (:func:`starts_at_rest`) floats level: φ0 = θ0 = 0,
    and those experiments fix the attitude reference.  The others (a piece cut from a
    longer log, a run begun under way) are estimated jointly with the regression by
    :func:`auvsid.auv.attitude.fit_start_attitudes` on the restoring equations v, w, p, q;
    with none at rest, the first experiment is the reference (its start stays 0).  Without
    the attitude block, or when every experiment starts at rest, nothing is estimated and
    every start is 0 (the fit is the one of experiments integrated from rest).

    Parameters
    ----------
    ys : list of ndarray, shape (n_i, l)
    feats : list of (ndarray, ndarray)
        Each experiment's ξ and ζ (the attitude block's columns are not used).
    sy : ndarray, shape (l,)
        Output scales of the regression.
    dt : float
    spec : LiftingSpec

    Returns
    -------
    starts : ndarray, shape (n_experiments, 2)
        (φ0, θ0) in rad.
    info : dict
        ``estimated`` (the experiments estimated), ``reference``, ``reference_at_rest``
        (False: the angles are relative to the first experiment's start), ``phi0_deg``,
        ``theta0_deg``, and the residual sums of squares ``rss_zero``/``rss`` of the
        restoring equations at the zero start and at the estimate (plain JSON).
    """
    n = len(ys)
    lay = spec.layout
    starts = np.zeros((n, 2))
    at_rest = [i for i, yi in enumerate(ys) if starts_at_rest(yi, layout=lay)]
    free = [i for i in range(n) if i not in at_rest]
    reference = at_rest if at_rest else [0]
    if not at_rest:
        free = free[1:]  # no experiment at rest: the first one is the reference
    info = {"estimated": [], "reference": reference, "reference_at_rest": bool(at_rest),
            "phi0_deg": [0.0] * n, "theta0_deg": [0.0] * n}
    if not spec.attitude or not free:
        info["reason"] = ("no attitude block" if not spec.attitude else
                          "every experiment starts at rest" if at_rest else
                          "one experiment, the reference")
        return starts, info
    n1 = spec.n_part1
    cols = list(lay.restoring_outputs)
    Phi0 = np.vstack([regressor_matrix(yi[:-1] / sy, X[:-1], Z[:-1, :n1])
                      for yi, (X, Z) in zip(ys, feats, strict=True)])
    Y = np.vstack([yi[1:, cols] / sy[cols] for yi in ys])
    # unpenalised: a ridge on the attitude block biases the start toward the zero start
    starts, fit = fit_start_attitudes([lay.rates(yi) for yi in ys], dt, Phi0, Y, free,
                                      ridge=0.0,
                                      roll_leak=spec.roll_leak,
                                      midpoint=spec.kinematics == "midpoint")
    info.update({"estimated": free, "phi0_deg": np.degrees(starts[:, 0]).round(4).tolist(),
                 "theta0_deg": np.degrees(starts[:, 1]).round(4).tolist(),
                 "rss_zero": round(fit["rss0"], 8), "rss": round(fit["rss"], 8),
                 "iterations": fit["iterations"],
                 "method": "variable projection on the restoring equations v, w, p, q"})
    return starts, info


def _fit_lifted_experiments(u, y, dt, spec, siv, u_names, y_names):
    """:func:`fit_lifted` on several experiments: rows per experiment, stacked."""
    lay = spec.layout
    us, ys_raw, dt = _validate_experiments(u, y, dt, lay)
    if len(us) == 1:
        return fit_lifted(us[0], ys_raw[0], dt, spec, siv, u_names, y_names)
    siv = (spec.siv is True) if siv is None else bool(siv)
    t0 = time.perf_counter()
    mid = spec.kinematics == "midpoint"
    starts = [experiment_lags(ui, yi, dt, spec.lags, lay)
              for ui, yi in zip(us, ys_raw, strict=True)]
    uts = [ut for ut, _ in starts]  # step 1, from each experiment's own start
    atts = [euler_attitude(lay.rates(yi), dt, spec.roll_leak, midpoint=mid) for yi in ys_raw]
    u_all, y_all = np.concatenate(us), np.concatenate(ys_raw)
    lifting = AUVLifting(spec).fit(np.concatenate(uts), y_all, np.concatenate(atts))  # ranges
    feats = [lifting.features(ut, yi, att) for ut, yi, att in zip(uts, ys_raw, atts,
                                                                   strict=True)]
    sy = y_all.std(axis=0)
    if np.any(sy == 0):
        raise InputError(f"output(s) {np.flatnonzero(sy == 0).tolist()} are constant: nothing "
                         "to identify")
    att0, att_info = experiment_start_attitudes(ys_raw, feats, sy, dt, spec)
    if att_info["estimated"]:  # step 2 from each experiment's estimated start attitude
        atts = start_attitude_paths([lay.rates(yi) for yi in ys_raw], dt, att0, spec.roll_leak,
                                    mid)
        lifting = AUVLifting(spec).fit(np.concatenate(uts), y_all, np.concatenate(atts))
        feats = [lifting.features(ut, yi, att) for ut, yi, att in zip(uts, ys_raw, atts,
                                                                       strict=True)]
    # step 5 rows k -> k+1 inside each experiment (no row pairs two experiments)
    Phi = np.vstack([regressor_matrix(yi[:-1] / sy, X[:-1], Z[:-1])
                     for yi, (X, Z) in zip(ys_raw, feats, strict=True)])
    Yt = np.vstack([yi[1:] / sy for yi in ys_raw])
    n_rows = Phi.shape[0]
    if n_rows <= Phi.shape[1]:
        raise InputError(f"data too short: {Phi.shape[1]} regressors need more than "
                         f"{Phi.shape[1]} regression rows over all experiments, got {n_rows}")
    penalty = spec.ridge * n_rows * ridge_weights(lay.n_out, spec.n_xi + spec.n_zeta)
    Theta = solve_regression(Phi, Yt, penalty)
    prov = {"method": "AUVLifted", "options": spec.to_dict(), "label": spec.label(),
            "n_samples": int(y_all.shape[0]), "data_fingerprint": _fingerprint(u_all, y_all),
            "n_experiments": len(us), "experiment_samples": [int(a.shape[0]) for a in us],
            "start_attitude": att_info,
            "n_parameters": int(Theta.size), "estimator": "ridge LS (step 5)",
            "siv_applied": False, "fit_seconds": round(time.perf_counter() - t0, 3)}
    model = _assemble(Theta, sy, spec, lifting, dt, prov, u_names, y_names)
    if not siv:
        return model
    # step 6: instruments from the step-5 model's free run over each experiment
    Zs = []
    for ui, (ut, lag0), yi, (X, _), a0 in zip(us, starts, ys_raw, feats, att0, strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yh = model.simulate(ui, x0=yi[0], lag0=lag0,
                                attitude0=a0 if att_info["estimated"] else None)
        if not np.all(np.isfinite(yh)):
            model.provenance["siv_applied"] = False
            model.provenance["siv_reason"] = ("the LS model's free run diverged: no "
                                              "instruments")
            return model
        atth = euler_attitude(lay.rates(yh), dt, spec.roll_leak, phi0=a0[0], theta0=a0[1],
                              midpoint=mid)
        _, Zh = lifting.features(ut, yh, atth)
        Zs.append(regressor_matrix(yh[:-1] / sy, X[:-1], Zh[:-1]))
    Theta_iv = solve_regression(Phi, Yt, penalty, np.vstack(Zs))
    prov = {**prov, "estimator": "simulated-output IV (step 6)", "siv_applied": True,
            "fit_seconds": round(time.perf_counter() - t0, 3)}
    return _assemble(Theta_iv, sy, spec, lifting, dt, prov, u_names, y_names)


def experiment_free_run_score(model, u, y, clamp=FIT_CLAMP):
    """Free-run score of one held-out experiment from its own start.

    The start is the model's rest or the state estimated from the experiment's first
    samples, as :func:`auvsid.model.simulation.choose_initial_state` decides ("auto": rest
    when the experiment starts at the model's rest); the samples of that window are not
    scored.  Mean fit %, each output clamped at ``clamp``; a diverged run scores −inf.
    Returns (score, per-output fits or None).
    """
    from auvsid.metrics import fit_percent
    from auvsid.model.simulation import choose_initial_state

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = choose_initial_state(model, u, y, "auto")
        ys = model.simulate(u, y_init=y[:start.window]) if start.measured else model.simulate(u)
    k0 = start.skip
    tail = ys[k0:]
    if not np.all(np.isfinite(tail)):
        return -np.inf, None
    fits = fit_percent(y[k0:], tail)
    return float(np.mean(np.maximum(fits, clamp))), fits


def free_run_score(model, u, y, n_est, clamp=FIT_CLAMP):
    """Mean free-run fit % over samples n_est.. of a run from rest (``docs/theory/selection.md``).

    Each output's fit is clamped at ``clamp``; a diverged run scores −inf.
    Returns (score, per-output fits or None).
    """
    from auvsid.metrics import fit_percent

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ys = model.simulate(u)
    tail = ys[n_est:]
    if not np.all(np.isfinite(tail)):
        return -np.inf, None
    fits = fit_percent(y[n_est:], tail)
    return float(np.mean(np.maximum(fits, clamp))), fits


def check_validation_window(y, n_est, what="validation window", min_ratio=0.05):
    """Warn when an output has almost no variance in y[n_est:] (fit % is meaningless there).

    Returns the list of offending output indices.
    """
    from auvsid.identify._base import IdentificationWarning

    y = np.asarray(y, float)
    s_val = y[n_est:].std(axis=0)
    s_all = y[:n_est].std(axis=0)
    bad = [int(j) for j in np.flatnonzero(s_val < min_ratio * np.maximum(s_all, 1e-300))]
    if bad:
        warnings.warn(f"the {what} (samples {n_est}..{y.shape[0] - 1}) has almost no variance "
                      f"in output(s) {bad} (std < {min_ratio:g} x the estimation part): fit % "
                      "is meaningless there (e.g. a steady circle); score an excited window",
                      IdentificationWarning, stacklevel=3)
    return bad


class AUVLifted(BaseEstimator):
    """Estimator of the AUV-aware lifted model (scikit-learn conventions).

    Parameters
    ----------
    hu, hy, hs, margin, lags, attitude, sched, deflate, roll_leak, ridge, siv, layout, products,
    wash, crossflow, prefilter
        The options of :class:`~auvsid.auv.lifting.LiftingSpec` (``layout``: the vehicle's
        commands and outputs, :class:`~auvsid.auv.layout.VehicleLayout`; default REMUS 100's;
        ``lags="layout"``: the layout's time constants).  With ``siv="gated"``
        the SIV step is tried on the first 75 % of the data and kept only if its free-run
        score on the last 25 % is ≥ the LS score − 0.5 (the SIV gate); the chosen
        estimator is then refitted on the whole record.  With several experiments
        (``fit([u_0, ...], [y_0, ...])``) the gate holds out whole experiments instead
        (:func:`auvsid.identify.auto.experiment_folds`, scored by
        :func:`experiment_free_run_score`).

    Attributes
    ----------
    model_ : AUVLiftedModel
    siv_scores_ : dict or None
        The validation scores of the gate (``ls``, ``siv``).

    Examples
    --------
    >>> from auvsid.auv import AUVLifted
    >>> from auvsid.experiments.records import remus_record
    >>> rec = remus_record(seed=0, duration=120.0)
    >>> m = AUVLifted(siv=False).fit(rec.u, rec.y, dt=rec.dt).model_
    >>> m.simulate(rec.u).shape
    (1200, 6)
    """

    _parameter_constraints: dict = {
        k: LiftingSpec._parameter_constraints[k]
        for k in ("hu", "hy", "hs", "margin", "lags", "attitude", "sched", "deflate",
                  "roll_leak", "ridge", "siv", "layout", "products", "wash",
                  "crossflow", "prefilter")
    }
    _accepts_experiments = True

    def __init__(self, hu=4, hy=2, hs=3, margin=0.1, lags="layout", attitude=True,
                 sched=True, deflate=True, roll_leak=None, ridge=1e-3, siv="gated",
                 layout=REMUS_LAYOUT, products=False, wash=False, crossflow=False,
                 prefilter=None):
        self.hu, self.hy, self.hs, self.margin = hu, hy, hs, margin
        self.lags, self.attitude, self.sched, self.deflate = lags, attitude, sched, deflate
        self.roll_leak, self.ridge, self.siv = roll_leak, ridge, siv
        self.layout, self.products, self.wash = layout, products, wash
        self.crossflow, self.prefilter = crossflow, prefilter

    def spec(self) -> LiftingSpec:
        """The options as a validated :class:`LiftingSpec`."""
        return LiftingSpec(**self.get_params())

    def fit(self, u, y, dt=0.1, *, u_names=None, y_names=None):
        """Fit on commands u (N, m) and body velocities y (N, l) of the layout (REMUS 100:
        3 and 6); returns self."""
        validate_params(self)
        check_dt(dt, "AUVLifted.fit")
        spec = self.spec()
        lay = spec.layout
        self.siv_scores_ = None
        siv = spec.siv
        if is_experiment_list(u):  # several experiments: the gate holds out experiments
            u, y, dt = _validate_experiments(u, y, dt, lay)
            if siv == "gated":
                from auvsid.auv.select import experiments_score

                s_ls = experiments_score(spec, u, y, dt, siv=False)
                s_iv = experiments_score(spec, u, y, dt, siv=True)
                siv = bool(s_iv >= s_ls - SIV_TOLERANCE)  # the SIV gate
                self.siv_scores_ = {"ls": s_ls, "siv": s_iv, "kept": siv}
        else:
            u, y, dt = _validate(u, y, dt, lay)
        if siv == "gated":
            n_est = int(VALIDATION_SPLIT * u.shape[0])
            check_validation_window(y, n_est, "SIV gate's validation window")
            ls = fit_lifted(u[:n_est], y[:n_est], dt, spec, siv=False)
            iv = fit_lifted(u[:n_est], y[:n_est], dt, spec, siv=True)
            s_ls, _ = free_run_score(ls, u, y, n_est)
            s_iv, _ = free_run_score(iv, u, y, n_est) if iv.provenance["siv_applied"] else (
                -np.inf, None)
            siv = bool(s_iv >= s_ls - SIV_TOLERANCE)  # the SIV gate
            self.siv_scores_ = {"ls": s_ls, "siv": s_iv, "kept": siv}
        self.model_ = fit_lifted(u, y, dt, spec, siv=bool(siv), u_names=u_names,
                                 y_names=y_names)
        if self.siv_scores_ is not None:
            self.model_.provenance["siv_gate"] = {
                k: (round(v, 3) if isinstance(v, float) and np.isfinite(v) else
                    (None if isinstance(v, float) else v))
                for k, v in self.siv_scores_.items()}
        return self
