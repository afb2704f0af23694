"""Steady-state flight model of a Slocum glider and its calibration on a field record.

The model is the steady-state model of L. Merckelbach, A. Berger, G. Krahmann, M. Dengler and
J. R. Carpenter, "A dynamic flight model for Slocum gliders and implications for turbulence
microstructure measurements", *J. Atmos. Oceanic Technol.* 36 (2019) 281-296 (section 2, the
steady-state limit of their dynamic model), with the equations, constants and parametrisations
of its reference implementation, the ``gliderflight`` package (``SteadyStateGliderModel``,
version 1.2.1), so that a comparison of the two is one of the calibration, not of the physics.
With pitch θ, angle of attack α, glide angle θ + α, incident speed U, in-situ density ρ,
pressure p (Pa) and pumped volume V_bp (m^3):

    F_B - F_g = g [ρ (V_g (1 - ε p) + V_bp) - m_g]            buoyancy less weight   (B)
    L = ½ ρ S U² (a_h + a_w) α                               lift                   (L)
    D = ½ ρ S U² (C_d0 + C_d1 α²)                            drag                   (D)

and the force balances along and across the glide path, L = (F_B - F_g) cos(θ + α) and
D = (F_B - F_g) sin(θ + α), give

    α = (C_d0 + C_d1 α²) / ((a_h + a_w) tan(θ + α))           angle of attack        (A)
    U² = 2 (F_B - F_g) sin(θ + α) / (ρ S (C_d0 + C_d1 α²))     speed (0 where < 0)     (U)
    w = U sin(θ + α),   u = U cos(θ + α)                      vertical, horizontal   (W)

The wing's lift slope is Whicker & Fehlner's (1958) parametrisation
a_w = 2π A / (2 + sqrt(A² (1 + tan² Ω) + 4)) for aspect ratio A = 7 and sweep Ω = 43°, the
wetted area S = 0.1 m² and the hull compressibility ε = 5e-10 1/Pa (all as the peer; the
steady-state model has no thermal-expansion term). (A) is solved for the smallest root of
sign θ (the branch that continues from steep glides; shallow pitch has no steady glide at all
when C_d1 > a_h + a_w) by bracketing and bisection, not by a fixed-point iteration.

The vertical speed the model is calibrated against is the one from pressure,

    w_p = -(dp/dt) / (ρ_0 g)                                                        (P)

(central differences, ``numpy.gradient``, as the peer). Calibration is least squares
(``scipy.optimize.least_squares``, analytic Jacobian by implicit differentiation of (A)) of
w - w_p over the samples selected (by default 10-35 dbar, the range of the peer's examples),
optionally with U - U_m against a measured speed through water (an ADCP's), which fixes the
angle of attack and hence the lift slope; the σ of the estimates is the Gauss-Newton
covariance with the residuals' colour
(:func:`auvsid.kernels.covariance.gauss_newton_covariance`). docs/theory/glider.md derives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from auvsid._validation import InputError
from auvsid.kernels.covariance import gauss_newton_covariance

__all__ = [
    "FREE_NAMES",
    "G",
    "UNDETERMINED",
    "FlightPrediction",
    "GliderCalibration",
    "GliderParameters",
    "angle_of_attack",
    "calibrate_glider",
    "flight_jacobian",
    "net_buoyancy",
    "predict_flight",
    "pressure_window",
    "steady_flight",
    "vertical_speed_from_pressure",
    "wing_lift_slope",
]

#: gravitational acceleration, m/s² (the peer's value)
G = 9.81
#: parameters a calibration may free
FREE_NAMES = ("mg", "Vg", "Cd0", "ah", "Cd1", "epsilon")
#: a free coefficient is reported undetermined when its σ exceeds this fraction of its value
UNDETERMINED = 0.1


def wing_lift_slope(aspect_ratio: float = 7.0, sweep: float = 43.0 * math.pi / 180.0) -> float:
    """Lift slope of a swept wing, 1/rad (Whicker & Fehlner 1958).

    a_w = 2π A / (2 + sqrt(A² (1 + tan² Ω) + 4))

    Parameters
    ----------
    aspect_ratio : float
        A (the Slocum's wings: 7).
    sweep : float
        Ω, rad (the Slocum's wings: 43°).

    Returns
    -------
    float

    Examples
    --------
    >>> round(wing_lift_slope(), 4)
    3.7343
    """
    A = float(aspect_ratio)
    return 2.0 * math.pi * A / (2.0 + math.sqrt(A**2 * (1.0 + math.tan(sweep) ** 2) + 4.0))


@dataclass(frozen=True)
class GliderParameters:
    """The steady-state model's coefficients (SI units).

    Attributes
    ----------
    mg : float
        Mass, kg.
    Vg : float
        Volume at zero pressure and zero pumped volume, m^3.
    Cd0 : float
        Parasitic drag coefficient.
    ah : float
        Hull lift slope, 1/rad.
    Cd1 : float
        Induced drag coefficient, 1/rad².
    epsilon : float
        Hull compressibility, 1/Pa.
    S : float
        Reference (wetted) area, m².
    aw : float
        Wing lift slope, 1/rad (:func:`wing_lift_slope`).

    The defaults are the starting values of the peer's example for the Slocum record
    (m_g = 70 kg, V_g = 70/1004 m^3, C_d0 = 0.15, a_h = 3.8, C_d1 = 10.5) and its constants.
    """

    mg: float = 70.0
    Vg: float = 70.0 / 1004.0
    Cd0: float = 0.15
    ah: float = 3.8
    Cd1: float = 10.5
    epsilon: float = 5e-10
    S: float = 0.1
    aw: float = field(default_factory=wing_lift_slope)

    def with_values(self, **values) -> GliderParameters:
        """A copy with the named coefficients replaced."""
        return replace(self, **{k: float(v) for k, v in values.items()})

    def as_dict(self) -> dict:
        """All coefficients by name."""
        return {k: float(getattr(self, k)) for k in ("mg", "Vg", "Cd0", "ah", "Cd1", "epsilon",
                                                     "S", "aw")}


def vertical_speed_from_pressure(time, pressure_bar, rho0: float):
    """Vertical speed from pressure, m/s, positive up: w_p = -(dp/dt) / (ρ_0 g)  (P).

    Parameters
    ----------
    time : ndarray, shape (n,)
        s.
    pressure_bar : ndarray, shape (n,)
        bar.
    rho0 : float
        Density that converts pressure to depth, kg/m^3.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> w = vertical_speed_from_pressure([0.0, 1.0, 2.0], [1.0, 1.01, 1.02], 1000.0)
    >>> bool(np.allclose(w, -1e3 / (1000.0 * 9.81)))
    True
    """
    t = np.asarray(time, dtype=float)
    p = np.asarray(pressure_bar, dtype=float) * 1e5
    return -np.gradient(p) / np.gradient(t) / (float(rho0) * G)


def net_buoyancy(pressure_pa, density, vbp, params: GliderParameters):
    """Buoyancy less weight F_B - F_g, N  (B).

    Parameters
    ----------
    pressure_pa, density, vbp : ndarray, shape (n,)
        Pressure (Pa), in-situ density (kg/m^3), pumped volume (m^3).
    params : GliderParameters

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> p = GliderParameters(mg=70.0, Vg=0.07, epsilon=0.0)
    >>> float(net_buoyancy(np.zeros(1), np.full(1, 1000.0), np.zeros(1), p)[0])
    0.0
    """
    return G * (density * (params.Vg * (1.0 - params.epsilon * pressure_pa) + vbp) - params.mg)


def _aoa_residual(alpha, theta, Cd0, Cd1, a):
    # (A) times a tan(θ + α): zero at the angle of attack, Cd0 > 0 at α = 0
    return Cd0 + Cd1 * alpha**2 - a * alpha * np.tan(theta + alpha)


def angle_of_attack(pitch, Cd0: float, Cd1: float, a: float, *, n_grid: int = 64,
                    n_bisect: int = 52):
    """Angle of attack from pitch: the smallest root of (A) with the sign of θ.

    For θ > 0 the residual f(α) = C_d0 + C_d1 α² - a α tan(θ + α) is C_d0 > 0 at α = 0 and
    tends to -∞ as α → π/2 - θ; the first sign change on a grid of ``n_grid`` points brackets
    the smallest root, which bisection refines to machine precision. θ < 0 mirrors θ > 0
    (α(-θ) = -α(θ)); θ = 0 gives α = 0 (no glide).

    Parameters
    ----------
    pitch : ndarray, shape (n,)
        rad, |θ| < π/2.
    Cd0, Cd1, a : float
        Parasitic drag, induced drag, total lift slope a_h + a_w (C_d0 > 0, a > 0).
    n_grid, n_bisect : int
        Bracketing grid and bisection steps.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> a = 3.8 + wing_lift_slope()
    >>> alpha = angle_of_attack(np.array([0.4, -0.4]), 0.15, 10.5, a)
    >>> f = _aoa_residual(alpha, np.array([0.4, -0.4]), 0.15, 10.5, a)
    >>> bool(np.all(np.abs(f) < 1e-12)), bool(alpha[0] == -alpha[1]), round(float(alpha[0]), 4)
    (True, True, 0.0481)
    """
    theta = np.asarray(pitch, dtype=float)
    th = np.abs(theta).reshape(-1)
    out = np.zeros_like(th)
    on = th > 0
    if np.any(on):
        t = th[on]
        top = 0.5 * np.pi - t
        frac = np.arange(1, n_grid + 1) / (n_grid + 1.0)
        grid = top[:, None] * frac[None, :]
        f = _aoa_residual(grid, t[:, None], Cd0, Cd1, a)
        neg = f <= 0
        # the last grid point is below the pole: f < 0 there for every t the grid resolves;
        # where it does not (f > 0 up to the pole's cell), the pole end brackets the root
        k = np.where(neg.any(axis=1), neg.argmax(axis=1), n_grid)
        lo = np.where(k > 0, top * np.take(np.r_[0.0, frac], k), 0.0)
        hi = np.where(k < n_grid, top * np.take(np.r_[frac, 1.0], k), top * (1 - 1e-15))
        for _ in range(int(n_bisect)):
            mid = 0.5 * (lo + hi)
            pos = _aoa_residual(mid, t, Cd0, Cd1, a) > 0
            lo = np.where(pos, mid, lo)
            hi = np.where(pos, hi, mid)
        out[on] = 0.5 * (lo + hi)
    return (np.sign(theta).reshape(-1) * out).reshape(theta.shape)


@dataclass(frozen=True)
class FlightPrediction:
    """The steady-state model's flight, shape (n,) each: angle of attack ``alpha`` (rad),
    incident speed ``U``, vertical ``w`` (up positive) and horizontal ``u`` speed through water
    (m/s), net buoyancy ``buoyancy`` F_B - F_g (N)."""

    alpha: np.ndarray
    U: np.ndarray
    w: np.ndarray
    u: np.ndarray
    buoyancy: np.ndarray


def steady_flight(pitch, pressure_pa, density, vbp, params: GliderParameters) -> FlightPrediction:
    """Solve the steady-state model (A), (U), (W) sample by sample.

    Parameters
    ----------
    pitch, pressure_pa, density, vbp : ndarray, shape (n,)
        rad, Pa, kg/m^3, m^3.
    params : GliderParameters

    Returns
    -------
    FlightPrediction

    Examples
    --------
    Neutral buoyancy: no speed, whatever the pitch.

    >>> p = GliderParameters(mg=70.0, Vg=0.07, epsilon=0.0)
    >>> fl = steady_flight(np.array([0.4]), np.zeros(1), np.full(1, 1000.0), np.zeros(1), p)
    >>> float(fl.w[0]), float(fl.U[0])
    (0.0, 0.0)
    """
    a = params.ah + params.aw
    alpha = angle_of_attack(pitch, params.Cd0, params.Cd1, a)
    B = net_buoyancy(pressure_pa, density, vbp, params)
    s = np.sin(pitch + alpha)
    U2 = 2.0 * B * s / (density * params.S * (params.Cd0 + params.Cd1 * alpha**2))  # (U)
    U = np.sqrt(np.maximum(U2, 0.0))
    return FlightPrediction(alpha=alpha, U=U, w=U * s, u=U * np.cos(pitch + alpha),  # (W)
                            buoyancy=B)


def flight_jacobian(pitch, pressure_pa, density, vbp, params: GliderParameters, free, *,
                    speed: bool = False):
    """dw/dθ_j of the vertical speed (or dU/dθ_j of the incident speed), shape (n, len(free)),
    by implicit differentiation of (A).

    With F(α) the residual of (A), dα/dp = -F_p / F_α (F_α = 2 C_d1 α - a tan(θ+α)
    - a α sec²(θ+α); F_Cd0 = 1, F_Cd1 = α², F_a = -α tan(θ+α)), and from (U), (W)

        dU/dp = U [B_p / (2 B) + cos(θ+α) α_p / (2 sin(θ+α)) - C_p / (2 C)],
        dw/dp = w B_p / (2 B) + U [3/2 cos(θ+α) α_p - sin(θ+α) C_p / (2 C)],

    C = C_d0 + C_d1 α², C_p its total derivative, B = F_B - F_g (B_mg = -g,
    B_Vg = g ρ (1 - ε p), B_ε = -g ρ V_g p). Zero where the model's U is 0.

    Parameters
    ----------
    pitch, pressure_pa, density, vbp : ndarray, shape (n,)
    params : GliderParameters
    free : sequence of str
        Names of :data:`FREE_NAMES`.
    speed : bool
        Differentiate U instead of w.

    Returns
    -------
    J : ndarray, shape (n, len(free))
    flight : FlightPrediction
    """
    fl = steady_flight(pitch, pressure_pa, density, vbp, params)
    al, U, w, B = fl.alpha, fl.U, fl.w, fl.buoyancy
    a = params.ah + params.aw
    ga = pitch + al
    s, c, tg = np.sin(ga), np.cos(ga), np.tan(ga)
    C = params.Cd0 + params.Cd1 * al**2
    F_al = 2 * params.Cd1 * al - a * tg - a * al / c**2
    ok = U > 0
    F_al = np.where(ok & (F_al != 0), F_al, 1.0)
    Bs = np.where(ok, B, 1.0)
    J = np.zeros((np.size(pitch), len(free)))
    for j, name in enumerate(free):
        if name in ("mg", "Vg", "epsilon"):
            Bp = {"mg": -G + 0 * density,
                  "Vg": G * density * (1.0 - params.epsilon * pressure_pa),
                  "epsilon": -G * density * params.Vg * pressure_pa}[name]
            col = (U if speed else w) * Bp / (2 * Bs)
        else:
            F_p = {"Cd0": 1.0 + 0 * al, "Cd1": al**2, "ah": -al * tg}[name]
            a_p = -F_p / F_al
            C_p = (1.0 if name == "Cd0" else al**2 if name == "Cd1" else 0.0) \
                + 2 * params.Cd1 * al * a_p
            col = (U * (0.5 * c * a_p / np.where(ok, s, 1.0) - C_p / (2 * C)) if speed
                   else U * (1.5 * c * a_p - s * C_p / (2 * C)))
        J[:, j] = np.where(ok, col, 0.0)
    return J, fl


def _arrays(record, names=("time", "pressure", "pitch", "buoyancy_drive", "density")):
    """The record's channels as float arrays of one shape (n,), checked."""
    out = []
    for name in names:
        try:
            x = getattr(record, name) if not isinstance(record, dict) else record[name]
        except (AttributeError, KeyError):
            raise InputError(f"glider record: no channel {name!r} (needs {', '.join(names)})") \
                from None
        x = np.asarray(x, dtype=float)
        if x.ndim != 1:
            raise InputError(f"glider record: {name} must have shape (n,), got {x.shape}")
        if out and x.shape != out[0].shape:
            raise InputError(f"glider record: {name} has shape {x.shape}, {names[0]} has "
                             f"{out[0].shape}")
        if not np.all(np.isfinite(x)):
            j = int(np.flatnonzero(~np.isfinite(x))[0])
            raise InputError(f"glider record: {name} contains NaN or inf (first at sample {j})")
        out.append(x)
    if out[0].size < 3:
        raise InputError(f"glider record: {out[0].size} samples, need at least 3")
    if np.any(np.diff(out[0]) <= 0):
        raise InputError("glider record: time is not strictly increasing")
    return out


def _rho0(density, rho0):
    return float(np.mean(density)) if rho0 is None else float(rho0)


def pressure_window(pressure_bar, dbar=(10.0, 35.0)):
    """Samples between two pressures (inclusive), shape (n,) bool; ``dbar`` in dbar (1 bar =
    10 dbar), default the 10-35 dbar of the peer's examples."""
    p = np.asarray(pressure_bar, dtype=float) * 10.0
    return (p >= dbar[0]) & (p <= dbar[1])


def predict_flight(record, params: GliderParameters, *, rho0=None):
    """The model's flight on a record and the measured vertical speed from pressure.

    Parameters
    ----------
    record : object or dict
        Channels ``time`` (s), ``pressure`` (bar), ``pitch`` (rad), ``buoyancy_drive`` (cc),
        ``density`` (kg/m^3), shape (n,) each (e.g. a
        :class:`~auvsid.datasets.slocum.SlocumRecord`).
    params : GliderParameters
    rho0 : float, optional
        Density of (P), kg/m^3 (default the record's mean in-situ density).

    Returns
    -------
    flight : FlightPrediction
    w_pressure : ndarray, shape (n,)
        (P), m/s.
    """
    t, P, pitch, vb, rho = _arrays(record)
    fl = steady_flight(pitch, P * 1e5, rho, vb * 1e-6, params)
    return fl, vertical_speed_from_pressure(t, P, _rho0(rho, rho0))


@dataclass(frozen=True)
class GliderCalibration:
    """Result of :func:`calibrate_glider`.

    Attributes
    ----------
    parameters : GliderParameters
        The prior with the free coefficients at their estimates.
    free : tuple of str
    values, sigma : dict
        Estimate and standard deviation per free name.
    covariance, correlation : ndarray, shape (len(free), len(free))
    rms : float
        Root-mean-square of w - w_p over the samples fitted, m/s.
    rms_speed : float or None
        Root-mean-square of U - U_measured where that was fitted, m/s.
    n_samples : int
        Samples of w fitted.
    undetermined : tuple of str
        Free coefficients whose σ exceeds 10 % of their value (:data:`UNDETERMINED`) or that
        lie in the null space of the Jacobian (σ = inf): the record does not fix them (hold
        them, or add a measurement that does).
    covariance_info : dict
        ``method`` ("white" or "sandwich"), ``lags``, ``rank``, ``variance_inflation``.
    nfev : int
    message : str
    """

    parameters: GliderParameters
    free: tuple
    values: dict
    sigma: dict
    covariance: np.ndarray
    correlation: np.ndarray
    rms: float
    rms_speed: float | None
    n_samples: int
    undetermined: tuple
    covariance_info: dict
    nfev: int
    message: str


def calibrate_glider(record, *, free=("Cd0", "mg"), prior: GliderParameters | None = None,
                     select=None, dbar=(10.0, 35.0), rho0=None, w_measured=None,
                     U_measured=None, U_weight: float = 1.0, xtol: float = 1e-12):
    """Least-squares calibration of the steady-state model against w_p (P).

    Minimises Σ (w(θ) - w_p)² (+ λ² Σ (U(θ) - U_m)² with a measured speed through water)
    over the samples of ``select`` in the pressure window (``scipy.optimize.least_squares``,
    trust-region reflective, analytic Jacobian :func:`flight_jacobian`, coefficients scaled by
    their prior values); w_p is computed on the whole record before the selection (so a
    held-out neighbour does not change it).

    Parameters
    ----------
    record : object or dict
        See :func:`predict_flight`.
    free : sequence of str
        Coefficients to estimate, of :data:`FREE_NAMES` (m_g and V_g together are determined
        only by the density's variation: free one of them unless the record spans a wide
        density range).
    prior : GliderParameters, optional
        Starting values and the fixed coefficients (default :class:`GliderParameters`).
    select : ndarray of bool, shape (n,), optional
        Samples that may be fitted (e.g. the training dives); default all.
    dbar : (float, float)
        Pressure window, dbar.
    rho0 : float, optional
        Density of (P) (default the record's mean in-situ density).
    w_measured : ndarray, shape (n,), optional
        The vertical speed to fit, m/s, up positive (default w_p of (P) from the record's
        pressure); NaN samples are left out.
    U_measured : ndarray, shape (n,), optional
        A measured speed through water (e.g. the ADCP's), m/s, NaN where not available: fitted
        along with w where finite, with weight ``U_weight`` (λ) on its residuals. It fixes
        the angle of attack (w / U = sin(θ + α)) and hence the lift slope, which w alone
        does not determine.
    U_weight : float
        λ.
    xtol : float
        Step tolerance of the optimiser (relative, on the scaled coefficients).

    Returns
    -------
    GliderCalibration

    Examples
    --------
    Noise-free data made by the model itself: the coefficients come back.

    >>> rng = np.random.default_rng(0)
    >>> n = 400
    >>> pitch = np.where(np.arange(n) % 200 < 100, -0.4, 0.4) + 0.05 * rng.standard_normal(n)
    >>> rec = {"time": np.arange(n, dtype=float), "pitch": pitch,
    ...        "density": 1005.0 + rng.random(n), "pressure": 2.0 + rng.random(n),
    ...        "buoyancy_drive": np.sign(pitch) * (150.0 + 100 * rng.random(n))}
    >>> true = GliderParameters(mg=70.05, Cd0=0.17)
    >>> w = predict_flight(rec, true)[0].w
    >>> cal = calibrate_glider(rec, w_measured=w)
    >>> round(cal.values["Cd0"], 9), round(cal.values["mg"], 9), cal.rms < 1e-12
    (0.17, 70.05, True)
    """
    prior = GliderParameters() if prior is None else prior
    free = tuple(free)
    if not free:
        raise InputError("calibrate_glider: free is empty (name at least one coefficient)")
    bad = [f for f in free if f not in FREE_NAMES]
    if bad or len(set(free)) != len(free):
        raise InputError(f"calibrate_glider: free must be distinct names of "
                         f"{', '.join(FREE_NAMES)}; got {list(free)}")
    t, P, pitch, vb, rho = _arrays(record)
    if w_measured is None:
        w_p = vertical_speed_from_pressure(t, P, _rho0(rho, rho0))
    else:
        w_p = np.asarray(w_measured, dtype=float)
        if w_p.shape != t.shape:
            raise InputError(f"calibrate_glider: w_measured must have shape {t.shape}, got "
                             f"{w_p.shape}")
    use = pressure_window(P, dbar) & np.isfinite(w_p)
    if select is not None:
        sel = np.asarray(select)
        if sel.shape != t.shape or sel.dtype != bool:
            raise InputError(f"calibrate_glider: select must be a bool array of shape "
                             f"{t.shape}, got {sel.dtype} {sel.shape}")
        use &= sel
    if U_measured is not None:
        U_m = np.asarray(U_measured, dtype=float)
        if U_m.shape != t.shape:
            raise InputError(f"calibrate_glider: U_measured must have shape {t.shape}, got "
                             f"{U_m.shape}")
        if not float(U_weight) > 0:
            raise InputError(f"calibrate_glider: U_weight must be positive, got {U_weight}")
    n_use = int(use.sum())
    if n_use <= len(free):
        raise InputError(f"calibrate_glider: {n_use} samples in {dbar[0]:g}-{dbar[1]:g} dbar "
                         f"of the selection, need more than {len(free)}")
    args = (pitch[use], P[use] * 1e5, rho[use], vb[use] * 1e-6)
    target = w_p[use]
    if U_measured is None:
        has_U = np.zeros(n_use, bool)
    else:
        has_U = np.isfinite(U_m[use])
        U_target = U_m[use][has_U]
    lam = float(U_weight)
    ref = np.array([getattr(prior, f) for f in free], dtype=float)
    if np.any(ref == 0):
        raise InputError("calibrate_glider: a free coefficient's prior is 0 (it sets the scale)")

    def params_of(x):
        return prior.with_values(**dict(zip(free, x * ref, strict=True)))

    def residual(x):
        fl = steady_flight(*args, params_of(x))
        if not has_U.any():
            return fl.w - target
        return np.r_[fl.w - target, lam * (fl.U[has_U] - U_target)]

    def jac(x):
        p = params_of(x)
        J = flight_jacobian(*args, p, free)[0]
        if has_U.any():
            JU = flight_jacobian(*(a[has_U] for a in args), p, free, speed=True)[0]
            J = np.r_[J, lam * JU]
        return J * ref

    from scipy.optimize import least_squares

    sol = least_squares(residual, np.ones(len(free)), jac=jac, method="trf", xtol=xtol,
                        ftol=1e-15, gtol=1e-15, max_nfev=200)
    est = params_of(sol.x)
    J, fl = flight_jacobian(*args, est, free)
    r = fl.w - target
    Js = J * ref
    if not np.any(Js):
        raise InputError("calibrate_glider: the model predicts no flight on the selected "
                         "samples (check the signs of pitch and buoyancy drive)")
    rms_U = None
    if has_U.any():
        # two channels on the fitted samples, the speed's residual and Jacobian zero where it
        # is not measured (they add nothing to J^T J there)
        JU = np.zeros_like(J)
        JU[has_U] = lam * flight_jacobian(*(a[has_U] for a in args), est, free, speed=True)[0]
        rU = np.zeros_like(r)
        rU[has_U] = lam * (fl.U[has_U] - U_target)
        rms_U = float(np.sqrt(np.mean((rU[has_U] / lam) ** 2)))
        Js = np.stack([Js, JU * ref], axis=1)  # (N, 2, p)
        r = np.c_[r, rU]
    cov_s, info = gauss_newton_covariance(Js, r, n_params=len(free))
    r = fl.w - target
    cov = cov_s * ref[:, None] * ref[None, :]
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    # a coefficient with a part in the null space of the scaled Jacobian is not determined at
    # all (the covariance is zero along the null space, not small): σ = inf
    null = info["null_space"]
    if null.size:
        sd = np.where(np.linalg.norm(null, axis=1) > 1e-3, np.inf, sd)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / sd[:, None] / sd[None, :]
    est_v = [float(getattr(est, f)) for f in free]
    return GliderCalibration(
        parameters=est, free=free,
        values={f: float(getattr(est, f)) for f in free},
        sigma={f: float(s) for f, s in zip(free, sd, strict=True)},
        covariance=cov, correlation=corr, rms=float(np.sqrt(np.mean(r**2))), rms_speed=rms_U,
        n_samples=n_use,
        undetermined=tuple(f for f, v, e in zip(free, est_v, sd, strict=True)
                           if not e <= UNDETERMINED * abs(v)),
        covariance_info={k: info[k] for k in ("method", "lags", "rank", "variance_inflation")},
        nfev=int(sol.nfev), message=str(sol.message))
