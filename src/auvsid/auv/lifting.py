"""The lifted regressors of the AUV-aware model (steps 1, 3 and 4 of ``docs/theory/auv-model.md``).

Physics-based ingredients on top of the seed's Hammerstein-with-feedback lifting:

* **command lags** (step 1): the known first-order actuator lags applied to the commands
  before any nonlinearity, ũ_j(k) = a_j ũ_j(k−1) + (1 − a_j) u_j(k−1), a_j = exp(−dt/T_j);
* **u²-scheduled fin basis** (step 4.2): ū(k)² · [δ̃r, δ̃s, trig(δ̃r), trig(δ̃s)] (REMUS 100;
  every fin command of the layout in general), fin forces scale with the square of the
  speed;
* **thrust features** (with the layout's ``thrust_features``): ñ|ñ| of every thrust command
  in ξ and ñ·ū in ζ (propeller thrust ∝ n|n| with its advance-speed term ∝ n u);
* **attitude restoring terms** (step 4.4): [φ̂, θ̂, sin θ̂, cos θ̂, cos θ̂ sin φ̂] from the
  Euler-kinematics reconstruction of :mod:`auvsid.auv.attitude`.

Feature layout, for a :class:`~auvsid.auv.layout.VehicleLayout` with m commands (f of them
fins, t thrust commands) and l outputs (REMUS 100: m = 3, f = 2, t = 1, l = 6).
ξ(k) = [ũ(k) (m, linear, not clipped), trig(ũ_j; Hu) j = 1..m, thrust ñ_j|ñ_j| (t, with the
layout's thrust features)] (m + 2 m Hu [+ t]);
ζ(k) = [part 1 deflated: trig(y_i; Hy) i = 1..l (2 l Hy), sched block ū²·[δ̃ (f),
trig(δ̃_j; Hs) (2 f Hs)], coupling ū·y_i (l − 1, optional), thrust ñ_j·ū (t, with the thrust
features and u an output)] then the attitude block (5, submerged layouts with p, q, r).
trig(x; H) = [cos kπs, sin kπs]_{k=1..H}, s = (clip(x) − (hi + lo)/2)/((hi − lo)/2)
(step 4).  Deflation (step 4.3; the deflated basis of ``docs/theory/hammerstein.md``):
F⊥ = F − [1, clip(y)] T with T fitted by least squares on the identification window.
Every ξ and ζ column is standardised with the identification-window mean and std (step 4.5).

The row kernels (:func:`xi_row`, :func:`zeta_row`) are pure and numba-compiled, with the
layout as index arrays (fin and thrust commands, positions of u, p, q, r); the batch
feature matrices, the model's free run and the recursive estimators all call them, so the
features are the same function in identification, simulation and online use.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import ClassVar, NamedTuple

import numpy as np

from auvsid._numba import njit
from auvsid._params import Integral, Interval, Real, SequenceOf, StrOptions, validate_params
from auvsid._validation import InputError, as_matrix, check_positive
from auvsid.auv.layout import REMUS_LAYOUT, VehicleLayout
from auvsid.kernels.basis import deflate_row, trig_channel

__all__ = [
    "DEFAULT_LAGS",
    "AUVLifting",
    "LiftingArrays",
    "LiftingSpec",
    "command_lags",
    "lift_commands",
    "data_ranges",
    "lag_coefficients",
    "lifted_row",
    "xi_row",
    "zeta_row",
]

#: actuator time constants (rpm, rudder, stern plane) in s, the REMUS values (step 1)
DEFAULT_LAGS = REMUS_LAYOUT.lags
#: number of attitude-block columns (step 4.4)
N_ATT = 5
#: REMUS 100's input channels [n_cmd, δr_cmd, δs_cmd] and outputs [u v w p q r] (the default
#: layout; any other is a :class:`~auvsid.auv.layout.VehicleLayout`)
N_IN = REMUS_LAYOUT.n_in
N_OUT = REMUS_LAYOUT.n_out
#: the ``lags`` default: the layout's own time constants
LAYOUT_LAGS = "layout"


@dataclass(frozen=True)
class LiftingSpec:
    """Options of the lifted AUV model (``docs/theory/auv-model.md``; the search over them:
    ``docs/theory/selection.md``).

    Parameters
    ----------
    hu : int
        Input-basis harmonics Hu (ξ has m + 2 m Hu columns for m commands, plus one per
        thrust command with the layout's thrust features).
    hy : int
        Output-feedback harmonics Hy (0: no output trig block).
    hs : int
        Harmonics of the u²-scheduled fin block Hs.
    margin : float
        Range margin m: lo = min − m (max − min), hi = max + m (max − min) (step 3).
    lags : tuple of m (float or None), None or "layout"
        Actuator time constants (s), one per command of the layout ([rpm, δr, δs] for
        REMUS 100); None entries (or ``lags=None``): no lag. "layout" (the default): the
        layout's own time constants, (1.0, 0.1, 0.1) for REMUS 100.
    attitude : bool
        Include the attitude restoring block (step 4.4); it exists only where the layout
        is submerged and has p, q, r among its outputs, and is off otherwise.
    sched : bool
        Include the u²-scheduled fin block (step 4.2) over every fin command of the layout
        (none without fins); with fins it needs the surge speed u among the outputs.
    deflate : bool
        Deflate the output-feedback block on [1, clip(y)] (step 4.3).
    roll_leak : float or None
        Roll-integration leak time constant τ_φ (s), noise mode (step 2).
    coupling : bool
        Add the speed-scheduled velocity terms ū·[v w p q r] to the deflated block (hull lift
        and damping ∝ U·ν).  Off by default (no generic Coriolis products by default).
    kinematics : {"midpoint", "euler"}
        Sub-step rule of the attitude reconstruction: the explicit midpoint rule (default) or
        the literal forward Euler of step 2.  Forward Euler drifts in roll by as much as the
        roll signal itself when the vehicle barely rolls, and its free run can diverge; the
        midpoint rule is much more accurate (the ablation ``bench/auv_lifting.py``, results in
        ``bench/results/auv_lifting.json``).
    ridge : float
        Ridge weight λ of step 5 (penalty λ N on the feature columns).
    siv : {"gated", True, False}
        Simulated-output IV refinement (step 6): always, never, or kept only when
        validation accepts it (score ≥ LS score − 0.5, ``docs/theory/selection.md``).
    symmetric : bool
        Make the ranges of the fins, v, w, p, q, r and the attitude symmetric about zero
        (lo = −hi = −max(|lo|, |hi|) after the margin): a turn or dive the other way stays
        inside the bases. For models learned online on a short window (the fault detector,
        ``auvsid.missions.diagnosis``): a circle entered turning one way leaves a window
        whose rudder and yaw-rate ranges hold one sign only. Off by default.
    layout : VehicleLayout
        The commands (kind, lag) and outputs (:mod:`auvsid.auv.layout`); default
        :data:`~auvsid.auv.layout.REMUS_LAYOUT`.
    products : bool
        Add the velocity products of the outputs to the deflated block: clip(y_i) clip(y_j)
        for i < j (the rigid-body and added-mass Coriolis and centripetal terms C(ν)ν) and
        |clip(y_i)| clip(y_i) (quadratic damping D(ν)ν; Fossen 2021, §§6.3, 6.4), l(l + 1)/2
        columns.  For vehicles that turn at low speed (an ROV), whose Coriolis terms the
        speed-scheduled ones do not carry.  Off by default.
    wash : bool
        Add the propeller-wash fin block ñ_t|ñ_t| · [δ̃_f, trig(δ̃_f; Hs)] for every thrust
        command t and fin f: a rudder in the slipstream sees the inflow speed of the wake,
        u_R² ≈ a u² + b n|n| (the MMG rudder model, Yasukawa & Yoshimura 2015), so its
        force has a part that scales with the propeller's n|n| besides the u² part.  Off by
        default.
    crossflow : bool
        With ``products``: add the cross-flow terms |clip(y_i)| clip(y_j), i ≠ j, of the
        outputs, l(l − 1) columns.  Strip-theory cross-flow drag on a slender hull,
        ∫ x^k |v + x r| (v + x r) dx (Fossen 2021, §6.4), is not a sum of |v| v, |r| r and
        v r: its expansion carries |v| r and |r| v, which these columns hold.  Off by default.
    prefilter : float or None
        Identification only: a zero-phase low-pass filter (4th-order Butterworth run forward
        and backward, :func:`prefilter_records`) at this fraction of the Nyquist frequency,
        applied to the commands and the outputs before everything else.  Under
        errors-in-variables noise the one-step regression's bias grows with the noise power
        in y(k) relative to the change y(k+1) − y(k); a vehicle whose dynamics are far below
        the Nyquist frequency (a ship logged at 10 Hz) loses most of that noise and nothing
        of its motion.  The model and its free run are unchanged (they run on the commands
        as logged).  None (the default): no filter.
    attitude_filter : float or None
        Identification only, with the attitude block: the crossover time constant τ (s) of
        the complementary attitude estimate of :func:`auvsid.auv.attitude.
        complementary_attitude`.  The attitude integrated from noisy measured rates random-
        walks (errors-in-variables noise), so the regression's attitude is instead the
        high-pass (τ) of the measured-rate attitude plus the low-pass of the attitude of the
        model's own free run, refitted :data:`ATTITUDE_PASSES` times from a first fit at a
        low prefilter cutoff with the roll leaked at τ (``docs/theory/auv-model.md``, step
        2b).  The model itself integrates its rates without leak.  Excludes ``roll_leak``.
        None (the default): the attitude is the measured rates' integral.

    Examples
    --------
    >>> LiftingSpec().n_xi, LiftingSpec().n_zeta
    (27, 43)
    >>> LiftingSpec.from_dict(LiftingSpec(hu=3).to_dict()) == LiftingSpec(hu=3)
    True
    >>> ship = VehicleLayout((("delta", "fin", None), ("n", "thrust", 2.0)), ("u", "v", "r"),
    ...                      submerged=False, thrust_features=True)
    >>> s = LiftingSpec(layout=ship)
    >>> s.lags, s.attitude, s.n_xi, s.n_zeta
    ((None, 2.0), False, 19, 20)
    """

    hu: int = 4
    hy: int = 2
    hs: int = 3
    margin: float = 0.1
    lags: tuple | str | None = LAYOUT_LAGS
    attitude: bool = True
    sched: bool = True
    deflate: bool = True
    roll_leak: float | None = None
    coupling: bool = False
    kinematics: str = "midpoint"
    ridge: float = 1e-3
    siv: object = "gated"
    symmetric: bool = False
    layout: VehicleLayout = REMUS_LAYOUT
    products: bool = False
    wash: bool = False
    crossflow: bool = False
    prefilter: float | None = None
    attitude_filter: float | None = None

    #: what each option may be (:mod:`auvsid._params`); :class:`~auvsid.auv.AUVLifted`
    #: declares its parameters from this table
    _parameter_constraints: ClassVar[dict] = {
        "hu": [Interval(Integral, 0, None)],
        "hy": [Interval(Integral, 0, None)],
        "hs": [Interval(Integral, 1, None)],
        "margin": [Interval(Real, 0, None)],
        # one time constant per command of the layout; None or 0: no lag
        "lags": [SequenceOf([Interval(Real, 0, None), None]), StrOptions({LAYOUT_LAGS}), None],
        "attitude": ["boolean"],
        "sched": ["boolean"],
        "deflate": ["boolean"],
        "roll_leak": [Interval(Real, 0, None, closed="neither"), None],
        "coupling": ["boolean"],
        "kinematics": [StrOptions({"midpoint", "euler"})],
        "ridge": [Interval(Real, 0, None)],
        "siv": [StrOptions({"gated"}), "boolean"],
        "symmetric": ["boolean"],
        "layout": [VehicleLayout],
        "products": ["boolean"],
        "wash": ["boolean"],
        "crossflow": ["boolean"],
        "prefilter": [Interval(Real, 0, 1, closed="neither"), None],
        "attitude_filter": [Interval(Real, 0, None, closed="neither"), None],
    }

    def __post_init__(self):
        validate_params(self, params={f.name: getattr(self, f.name) for f in fields(self)})
        lay = self.layout
        if isinstance(self.lags, str):  # "layout": the layout's own time constants
            object.__setattr__(self, "lags", lay.lags)
        elif self.lags is not None and len(self.lags) != lay.n_in:
            raise InputError(f"lags must hold one time constant per command ({lay.n_in}: "
                             f"{', '.join(lay.command_names)}), got {len(self.lags)}")
        for name in ("hu", "hy", "hs"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("margin", "ridge"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if self.lags is not None:
            object.__setattr__(self, "lags", tuple(None if t is None or t == 0 else float(t)
                                                   for t in self.lags))
        if self.roll_leak is not None:
            object.__setattr__(self, "roll_leak", float(self.roll_leak))
        if self.prefilter is not None:
            object.__setattr__(self, "prefilter", float(self.prefilter))
        if self.attitude_filter is not None:
            object.__setattr__(self, "attitude_filter", float(self.attitude_filter))
            if self.roll_leak is not None:
                raise InputError("attitude_filter replaces the roll leak: set roll_leak=None")
        if self.siv != "gated":
            object.__setattr__(self, "siv", bool(self.siv))
        for name in ("attitude", "sched", "deflate", "coupling", "symmetric", "products",
                     "wash", "crossflow"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        if self.crossflow and not self.products:
            raise InputError("crossflow=True extends the velocity products: set products=True")
        if not lay.has_attitude:  # no restoring block without submergence and p, q, r
            object.__setattr__(self, "attitude", False)
        if not self.attitude:  # nothing to estimate without the attitude block
            object.__setattr__(self, "attitude_filter", None)
        if lay.index("u") < 0:
            if self.sched and lay.fins:
                raise InputError("the u²-scheduled fin block needs the surge speed u among the "
                                 f"outputs (the layout has {' '.join(lay.outputs)}): set "
                                 "sched=False")
            if self.coupling:
                raise InputError("the coupling terms ū·y need the surge speed u among the "
                                 f"outputs (the layout has {' '.join(lay.outputs)})")

    @property
    def n_xi(self) -> int:
        """Columns of ξ: m linear + 2 m Hu trigonometric (+ t thrust features)."""
        lay = self.layout
        return (lay.n_in + 2 * lay.n_in * self.hu
                + (len(lay.thrusters) if lay.thrust_features else 0))

    @property
    def n_sched(self) -> int:
        """Columns of the u²-scheduled fin block: f (1 + 2 Hs) for f fins (0 when off)."""
        return len(self.layout.fins) * (1 + 2 * self.hs) if self.sched else 0

    @property
    def n_thrust_zeta(self) -> int:
        """Columns ñ_j·ū of the thrust commands in ζ (thrust features with u an output)."""
        lay = self.layout
        return len(lay.thrusters) if lay.thrust_features and lay.index("u") >= 0 else 0

    @property
    def n_part1(self) -> int:
        """Columns of the deflated part of ζ: 2 l Hy output trig + the scheduled block
        (+ l − 1 coupling terms, + the thrust terms)."""
        l = self.layout.n_out
        return (2 * l * self.hy + self.n_sched + (l - 1 if self.coupling else 0)
                + self.n_thrust_zeta + (l * (l + 1) // 2 if self.products else 0)
                + (l * (l - 1) if self.crossflow else 0) + self.n_wash)

    @property
    def n_wash(self) -> int:
        """Columns of the propeller-wash fin block: t f (1 + 2 Hs)."""
        lay = self.layout
        return len(lay.thrusters) * len(lay.fins) * (1 + 2 * self.hs) if self.wash else 0

    @property
    def n_zeta(self) -> int:
        """Columns of ζ: the deflated part plus the attitude block."""
        return self.n_part1 + (N_ATT if self.attitude else 0)

    def replace(self, **changes) -> LiftingSpec:
        """A copy with some options changed (validated again)."""
        d = self.to_dict()
        d.update(changes)
        return LiftingSpec.from_dict(d)

    def to_dict(self) -> dict:
        """Plain-JSON options (every option recorded in the model file)."""
        d = asdict(self)
        d["lags"] = None if self.lags is None else list(self.lags)
        d["layout"] = self.layout.to_dict()
        if self.attitude_filter is None:  # the descriptions written before the option
            del d["attitude_filter"]
        return d

    @classmethod
    def from_dict(cls, d) -> LiftingSpec:
        """Inverse of :meth:`to_dict`; unknown keys raise ``InputError``; a description
        without ``layout`` (written before layouts existed) is REMUS 100's."""
        if not isinstance(d, dict):
            raise InputError(f"a LiftingSpec description must be a dict, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        bad = set(d) - names
        if bad:
            raise InputError(f"unknown lifting option(s) {sorted(bad)}; valid: {sorted(names)}")
        d = dict(d)
        if d.get("lags") is not None and not isinstance(d["lags"], str):
            d["lags"] = tuple(d["lags"])
        if "layout" in d:
            d["layout"] = VehicleLayout.from_dict(d["layout"])
        return cls(**d)

    def label(self) -> str:
        """Short human-readable summary, e.g. for provenance and tables."""
        lag = "none" if self.lags is None else "/".join("-" if t is None else f"{t:g}"
                                                         for t in self.lags)
        text = (f"Hu={self.hu} Hy={self.hy} Hs={self.hs if self.sched else '-'} lags={lag} "
                f"att={'phys' if self.attitude else 'none'} sched={'u2' if self.sched else 'none'}"
                f" leak={self.roll_leak or 'none'} ridge={self.ridge:g}")
        if self.products:
            text += " products"
        if self.wash:
            text += " wash"
        if self.crossflow:
            text += " crossflow"
        if self.prefilter is not None:
            text += f" prefilter={self.prefilter:g}"
        if self.attitude_filter is not None:
            text += f" attfilter={self.attitude_filter:g}"
        if self.layout != REMUS_LAYOUT:
            text += f" layout=[{self.layout.label()}]"
        return text


def prefilter_records(u, y, fraction):
    """Zero-phase low-pass of commands and outputs (``LiftingSpec.prefilter``).

    A 4th-order Butterworth filter with its cutoff at ``fraction`` of the Nyquist frequency,
    run forward and backward (``scipy.signal.sosfiltfilt``, odd padding), on every column;
    a list of experiments is filtered experiment by experiment.

    Parameters
    ----------
    u : ndarray, shape (n_samples, m), or a list of them
    y : ndarray, shape (n_samples, l), or a list of them
    fraction : float
        Cutoff / Nyquist frequency, in (0, 1).

    Returns
    -------
    (u, y)
        Filtered, of the same shapes (lists for lists).

    >>> import numpy as np
    >>> u = np.ones((200, 2)); y = np.linspace(0, 1, 200)[:, None]
    >>> uf, yf = prefilter_records(u, y, 0.2)
    >>> bool(np.allclose(uf, 1.0)), bool(np.allclose(yf, y, atol=1e-3))
    (True, True)
    """
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, float(fraction), output="sos")
    if isinstance(u, (list, tuple)):
        pairs = [prefilter_records(a, b, fraction) for a, b in zip(u, y, strict=True)]
        return [p[0] for p in pairs], [p[1] for p in pairs]
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    return sosfiltfilt(sos, u, axis=0), sosfiltfilt(sos, y, axis=0)


# ---------------------------------------------------------------------- step 1: lags
def lag_coefficients(dt: float, lags, n_in: int | None = None) -> np.ndarray:
    """Per-channel a_j = exp(−dt/T_j), shape (m,) (m = len(lags), or ``n_in`` for
    ``lags=None``, default 3); NaN marks a channel without lag (ũ_j(k) = u_j(k)).

    >>> lag_coefficients(0.1, (1.0, None, 0.1)).round(6).tolist()
    [0.904837, nan, 0.367879]
    """
    a = np.full(N_IN if lags is None and n_in is None else
                (n_in if lags is None else len(lags)), np.nan)
    if lags is None:
        return a
    for j, T in enumerate(lags):
        if T is not None:
            a[j] = math.exp(-dt / T)  # a_j = exp(−dt/T_j), step 1
    return a


@njit
def _lags_series(u, a, out):
    n, m = u.shape
    for j in range(m):
        if np.isnan(a[j]):
            for k in range(n):
                out[k, j] = u[k, j]  # no lag on this channel
        else:
            s = 0.0  # ũ_j(0) = 0 (the record starts at rest)
            for k in range(n):
                out[k, j] = s
                s = a[j] * s + (1.0 - a[j]) * u[k, j]  # ũ(k+1) = a ũ(k) + (1 − a) u(k)


def command_lags(u, dt, lags=DEFAULT_LAGS):
    """Commands passed through the known first-order actuator lags (step 1).

    ũ_j(0) = 0, ũ_j(k) = a_j ũ_j(k−1) + (1 − a_j) u_j(k−1), a_j = exp(−dt/T_j); a channel
    with T_j None is passed through unchanged.

    Parameters
    ----------
    u : array_like, shape (n_samples, m)
        Commands ([n_cmd, δr_cmd, δs_cmd] for REMUS 100).
    dt : float
    lags : tuple of m (float or None) or None
        None: no lags (any m).

    Returns
    -------
    ndarray, shape (n_samples, m)

    Examples
    --------
    >>> import numpy as np
    >>> command_lags(np.ones((3, 3)), 0.1, (0.1, None, None))[:, 0].round(6).tolist()
    [0.0, 0.632121, 0.864665]
    """
    u = as_matrix("u", u, None if lags is None else len(lags))
    dt = check_positive("dt", dt)
    out = np.empty_like(u)
    _lags_series(np.ascontiguousarray(u), lag_coefficients(dt, lags, u.shape[1]), out)
    return out


def lift_commands(u, dt, spec):
    """ũ of step 1 for a :class:`LiftingSpec`: the commands relative to the layout's rest
    (``u − neutral``) through the spec's lags, shape (n_samples, m)."""
    return command_lags(spec.layout.centre(np.asarray(u, dtype=float)), dt, spec.lags)


# ---------------------------------------------------------------------- step 3: ranges
def data_ranges(x, margin):
    """Per-column range with margin: lo = min − m·span, hi = max + m·span (step 3).

    >>> data_ranges(np.array([[0.0], [2.0]]), 0.1)
    (array([-0.2]), array([2.2]))
    """
    lo, hi = np.min(x, axis=0), np.max(x, axis=0)
    span = hi - lo
    return lo - margin * span, hi + margin * span


# ---------------------------------------------------------------------- step 4: row kernels
@njit
def _trig_into(x, lo, hi, H, out, j0):
    """trig(x; H) = [cos kπs, sin kπs]_{k=1..H}, s = (clip(x) − mid)/half (step 4).

    The package's one trigonometric kernel (:func:`auvsid.kernels.basis.trig_channel`) on
    the clipped value.
    """
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    return trig_channel(x, lo, hi, H, False, out, j0)


@njit
def xi_row(ut, lo, hi, hu, thr, thrust, xm, xs, out):
    """Standardised input block ξ(k) = [ũ, trig(ũ_j; Hu), ñ|ñ|] (steps 4.1, 4.5).

    ``ut`` (m,) the lagged commands; ``lo``/``hi`` the m + l + 2 ranges [ũ (m), y (l), φ̂,
    θ̂]; ``thr`` (int64) the thrust commands, whose ñ|ñ| columns follow with ``thrust``;
    ``xm``/``xs`` the column stats.
    """
    m = ut.shape[0]
    for j in range(m):
        out[j] = ut[j]  # linear columns, not clipped (step 3 note)
    c = m
    for j in range(m):
        c = _trig_into(ut[j], lo[j], hi[j], hu, out, c)
    if thrust:
        for t in thr:  # propeller/thruster thrust ∝ n|n| (Fossen 2021, §9.3), not clipped
            out[c] = ut[t] * abs(ut[t])
            c += 1
    for i in range(c):
        out[i] = (out[i] - xm[i]) / xs[i]


@njit
def zeta_row(y, phi, theta, ut, lo, hi, hy, hs, sched, att, coup, T, zm, zs, fins, thr, thrust,
             iu, prod, wash, out):
    """Standardised feedback block ζ(k) = [F⊥(y, ũ), attitude] (steps 4.2-4.5).

    Parameters (all arrays float64 unless said): ``y`` (l,) outputs, ``phi``/``theta`` the
    reconstructed attitude, ``ut`` (m,) lagged commands, ``lo``/``hi`` (m + l + 2,) ranges,
    ``T`` (l + 1, n1) deflation (no rows: none), ``zm``/``zs`` column stats, ``fins`` and
    ``thr`` (int64) the fin and thrust commands, ``thrust`` the thrust features, ``iu`` the
    position of u among the outputs (−1: none), ``prod`` the velocity products (0 none,
    1 products, 3 products and cross-flow terms; a bool is 0 or 1), ``wash`` the
    propeller-wash fin block, ``out`` (n_zeta,).
    """
    m = ut.shape[0]
    l = y.shape[0]
    c = 0
    for i in range(l):
        c = _trig_into(y[i], lo[m + i], hi[m + i], hy, out, c)
    if sched and fins.shape[0] > 0:
        ub = min(max(y[iu], lo[m + iu]), hi[m + iu])  # ū: the clipped surge output
        u2 = ub * ub  # fin forces scale with u²
        for f in fins:
            out[c] = u2 * ut[f]  # δ̃ linear columns, not clipped (step 3 note)
            c += 1
        c0 = c
        for f in fins:
            c = _trig_into(ut[f], lo[f], hi[f], hs, out, c)
        for i in range(c0, c):
            out[i] *= u2
    if coup:  # speed-scheduled velocity terms ū·y_i, i ≠ u (lift/damping ∝ U·ν)
        ub = min(max(y[iu], lo[m + iu]), hi[m + iu])
        for i in range(l):
            if i != iu:
                out[c] = ub * min(max(y[i], lo[m + i]), hi[m + i])
                c += 1
    if thrust and iu >= 0:  # advance-speed term of the thrust ∝ n u (Fossen 2021, §9.3)
        ub = min(max(y[iu], lo[m + iu]), hi[m + iu])
        for t in thr:
            out[c] = ut[t] * ub
            c += 1
    if prod:  # C(ν)ν and D(ν)ν: y_i y_j (i < j), |y_i| y_i on the clipped outputs
        for i in range(l):
            yi = min(max(y[i], lo[m + i]), hi[m + i])
            out[c] = abs(yi) * yi
            c += 1
            for j in range(i + 1, l):
                out[c] = yi * min(max(y[j], lo[m + j]), hi[m + j])
                c += 1
    if prod >= 2:  # cross-flow |y_i| y_j, i ≠ j (strip-theory cross-flow drag)
        for i in range(l):
            ai = abs(min(max(y[i], lo[m + i]), hi[m + i]))
            for j in range(l):
                if j != i:
                    out[c] = ai * min(max(y[j], lo[m + j]), hi[m + j])
                    c += 1
    if wash:  # rudder in the slipstream: ñ|ñ| · [δ̃, trig(δ̃)] (MMG rudder inflow)
        for t in thr:
            n2 = ut[t] * abs(ut[t])
            for f in fins:
                out[c] = n2 * ut[f]
                c0 = c + 1
                c = _trig_into(ut[f], lo[f], hi[f], hs, out, c0)
                for i in range(c0, c):
                    out[i] *= n2
    if T.shape[0] == l + 1:  # F⊥ = F − [1, clip(y)] T on the c = n_part1 columns so far
        yc = np.empty(l)
        for i in range(l):
            yc[i] = min(max(y[i], lo[m + i]), hi[m + i])
        deflate_row(out, yc, T)  # T has the n_part1 columns
    if att:
        ia = m + l
        ph = min(max(phi, lo[ia]), hi[ia])  # clipped angles (step 4.4)
        th = min(max(theta, lo[ia + 1]), hi[ia + 1])
        out[c] = ph
        out[c + 1] = th
        out[c + 2] = math.sin(th)
        out[c + 3] = math.cos(th)
        out[c + 4] = math.cos(th) * math.sin(ph)  # roll restoring ∝ cos θ sin φ
        c += 5
    for i in range(c):
        out[i] = (out[i] - zm[i]) / zs[i]


class LiftingArrays(NamedTuple):
    """A fitted :class:`AUVLifting` as plain arrays and scalars: the one argument the
    compiled row kernels take for it (from :meth:`AUVLifting.arrays`).

    Attributes
    ----------
    lo, hi : ndarray, shape (m + l + 2,)
        Ranges of [ũ (m), y (l), φ̂, θ̂] (REMUS 100: 11).
    hu, hy, hs : int
        Harmonics of the input, output-feedback and scheduled fin blocks.
    sched, attitude, coupling : bool
        Which blocks ζ holds (:class:`LiftingSpec`).
    T : ndarray, shape (l + 1, n_part1) or (0, n_part1)
        Deflation of the output-feedback block, C-contiguous (no rows: none).
    xm, xs : ndarray, shape (n_xi,)
    zm, zs : ndarray, shape (n_zeta,)
        Column statistics of ξ and ζ.
    fins, thr : ndarray of int64
        The fin and thrust commands of the layout.
    thrust : bool
        The layout's thrust features.
    prod : bool or int
        The velocity products: 0/False none, 1/True products, 3 products and cross-flow
        terms (:class:`LiftingSpec` ``products``, ``crossflow``).
    wash : bool
        The propeller-wash block (:class:`LiftingSpec`).
    iu, ip, iq, ir : int
        Positions of u, p, q, r among the outputs (−1: not an output).
    ia : int
        Index of φ̂'s range (m + l; θ̂'s is ia + 1).
    """

    lo: np.ndarray
    hi: np.ndarray
    hu: int
    hy: int
    hs: int
    sched: bool
    attitude: bool
    coupling: bool
    T: np.ndarray
    xm: np.ndarray
    xs: np.ndarray
    zm: np.ndarray
    zs: np.ndarray
    fins: np.ndarray
    thr: np.ndarray
    thrust: bool
    iu: int
    prod: bool | int
    wash: bool
    ip: int
    iq: int
    ir: int
    ia: int


@njit(inline="always")
def xi_of(ut, L, xi):
    """ξ(k) into ``xi`` (``L``: :class:`LiftingArrays`)."""
    xi_row(ut, L.lo, L.hi, L.hu, L.thr, L.thrust, L.xm, L.xs, xi)


@njit(inline="always")
def zeta_of(y, phi, theta, ut, L, zeta):
    """ζ(k) into ``zeta`` (``L``: :class:`LiftingArrays`)."""
    zeta_row(y, phi, theta, ut, L.lo, L.hi, L.hy, L.hs, L.sched, L.attitude, L.coupling, L.T,
             L.zm, L.zs, L.fins, L.thr, L.thrust, L.iu, L.prod, L.wash, zeta)


@njit(inline="always")
def rate(y, i):
    """Output i of y, 0 when i < 0 (a rate the layout does not have)."""
    return y[i] if i >= 0 else 0.0


@njit
def lifted_row(y, phi, theta, ut, L, xi, zeta):
    """ξ(k) into ``xi`` and ζ(k) into ``zeta`` for one sample (``L``: :class:`LiftingArrays`)."""
    xi_of(ut, L, xi)
    zeta_of(y, phi, theta, ut, L, zeta)


@njit
def _features(ut, y, att_path, L, X, Z):
    n = ut.shape[0]
    for k in range(n):
        lifted_row(y[k], att_path[k, 0], att_path[k, 1], ut[k], L, X[k], Z[k])


class AUVLifting:
    """The fitted lifting: ranges, deflation and standardisation of steps 3-4.

    Parameters
    ----------
    spec : LiftingSpec

    Attributes (after :meth:`fit`)
    ------------------------------
    lo_, hi_ : ndarray, shape (m + l + 2,)
        Ranges of [ũ (m), y (l), φ̂, θ̂] with margin (REMUS 100: 11).
    T_ : ndarray, shape (l + 1, n_part1) or (0, n_part1)
        Deflation of the output-feedback block (empty when ``spec.deflate`` is False).
    xm_, xs_ : ndarray, shape (n_xi,)
    zm_, zs_ : ndarray, shape (n_zeta,)

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> ut, y, att = rng.normal(size=(200, 3)), rng.normal(size=(200, 6)), rng.normal(size=(200, 2))
    >>> lift = AUVLifting(LiftingSpec()).fit(ut, y, att)
    >>> X, Z = lift.features(ut, y, att)
    >>> X.shape, Z.shape, bool(np.allclose(Z.mean(axis=0), 0) and np.allclose(X.std(axis=0), 1))
    ((200, 27), (200, 43), True)
    """

    def __init__(self, spec: LiftingSpec):
        if not isinstance(spec, LiftingSpec):
            raise InputError(f"spec must be a LiftingSpec, got {type(spec).__name__}")
        self.spec = spec
        self.lo_ = self.hi_ = self.T_ = None
        self.xm_ = self.xs_ = self.zm_ = self.zs_ = None

    @property
    def is_fitted(self) -> bool:
        return self.lo_ is not None

    def _check(self, ut, y, att):
        lay = self.spec.layout
        ut = as_matrix("lagged commands", ut, lay.n_in)
        y = as_matrix("y", y, lay.n_out)
        att = as_matrix("attitude", att, 2)
        if not ut.shape[0] == y.shape[0] == att.shape[0]:
            raise InputError(f"commands, outputs and attitude must have the same number of "
                             f"samples, got {ut.shape[0]}, {y.shape[0]}, {att.shape[0]}")
        return ut, y, att

    def fit(self, ut, y, att):
        """Ranges, deflation T and column statistics from the identification window.

        Parameters
        ----------
        ut : array_like, shape (n_samples, m)
            Lagged commands ũ.
        y : array_like, shape (n_samples, l)
        att : array_like, shape (n_samples, 2)
            Reconstructed [φ̂, θ̂].
        """
        ut, y, att = self._check(ut, y, att)
        sp = self.spec
        lay = sp.layout
        lo, hi = data_ranges(np.hstack([ut, y, att]), sp.margin)
        if sp.symmetric:  # fins, outputs but u, φ̂, θ̂ (not thrust commands and surge u)
            sym = lay.symmetric_ranges
            a = np.maximum(np.abs(lo[sym]), np.abs(hi[sym]))
            lo[sym], hi[sym] = -a, a
        names = self._range_names()
        ia = lay.n_in + lay.n_out
        used = list(range(ia)) + ([ia, ia + 1] if sp.attitude else [])
        flat = [names[j] for j in used if not hi[j] > lo[j]]
        if flat:
            raise InputError(f"channel(s) {flat} are constant over the identification window: "
                             "their range (and basis) is undefined")
        if not sp.attitude:  # unused ranges: any valid interval
            lo[ia:], hi[ia:] = -1.0, 1.0
        self.lo_, self.hi_ = lo, hi
        n1 = sp.n_part1
        # part-1 columns without deflation and without standardisation
        self.T_ = np.zeros((0, n1))
        self.xm_, self.xs_ = np.zeros(sp.n_xi), np.ones(sp.n_xi)
        self.zm_, self.zs_ = np.zeros(sp.n_zeta), np.ones(sp.n_zeta)
        X, Z = self.features(ut, y, att)
        if sp.deflate and n1:
            yc = np.clip(y, lo[lay.n_in:ia], hi[lay.n_in:ia])  # deflation on the clipped outputs
            R = np.hstack([np.ones((y.shape[0], 1)), yc])
            self.T_ = np.linalg.lstsq(R, Z[:, :n1], rcond=None)[0]  # F⊥ = F − [1, clip y] T
            Z[:, :n1] -= R @ self.T_
        xs, zs = X.std(axis=0), Z.std(axis=0)
        dead = [f"ξ{j}" for j in np.flatnonzero(~(xs > 1e-12 * (1 + np.abs(X).max(axis=0))))]
        dead += [f"ζ{j}" for j in np.flatnonzero(~(zs > 1e-12 * (1 + np.abs(Z).max(axis=0))))]
        if dead:
            raise InputError(f"lifted column(s) {dead} are constant over the identification "
                             "window: the data do not excite the lifted model")
        self.xm_, self.xs_ = X.mean(axis=0), xs  # standardisation (step 4.5)
        self.zm_, self.zs_ = Z.mean(axis=0), zs
        return self

    def _range_names(self) -> list:
        lay = self.spec.layout
        if lay == REMUS_LAYOUT:
            cmds = ["ũ_rpm", "ũ_δr", "ũ_δs"]
        else:
            cmds = [f"ũ_{n}" for n in lay.command_names]
        return cmds + list(lay.outputs) + ["φ̂", "θ̂"]

    def kernel_args(self):
        """The arrays and flags :func:`zeta_row` takes, in its order (after the signals)."""
        if not self.is_fitted:
            raise InputError("the lifting is not fitted (call fit first)")
        L = self.arrays()
        return (L.lo, L.hi, L.hy, L.hs, L.sched, L.attitude, L.coupling, L.T, L.zm, L.zs,
                L.fins, L.thr, L.thrust, L.iu, L.prod, L.wash)

    def features(self, ut, y, att):
        """ξ (n_samples, n_xi) and ζ (n_samples, n_zeta) of step 4 for given signals."""
        ut, y, att = self._check(ut, y, att)
        if self.lo_ is None:
            raise InputError("the lifting is not fitted (call fit first)")
        sp = self.spec
        n = ut.shape[0]
        X, Z = np.empty((n, sp.n_xi)), np.empty((n, sp.n_zeta))
        _features(np.ascontiguousarray(ut), np.ascontiguousarray(y), np.ascontiguousarray(att),
                  self.arrays(), X, Z)
        return X, Z

    def arrays(self) -> LiftingArrays:
        """The fitted lifting as the kernels take it (:class:`LiftingArrays`).

        Built once per fitted state (recursive estimators call it every sample): the
        result is kept while the fitted arrays are the same objects.
        """
        if self.lo_ is None:
            raise InputError("the lifting is not fitted (call fit first)")
        state = (self.spec, self.lo_, self.hi_, self.T_, self.xm_, self.xs_, self.zm_, self.zs_)
        memo = getattr(self, "_arrays", None)
        if memo is not None and all(a is b for a, b in zip(memo[0], state, strict=True)):
            return memo[1]
        sp = self.spec
        lay = sp.layout
        T = self.T_ if self.T_.shape[0] == lay.n_out + 1 else np.zeros((0, sp.n_part1))
        fins, thr, iu, ip, iq, ir = lay.kernel_indices()
        arrays = LiftingArrays(self.lo_, self.hi_, int(sp.hu), int(sp.hy), int(sp.hs),
                               bool(sp.sched), bool(sp.attitude), bool(sp.coupling),
                               np.ascontiguousarray(T), self.xm_, self.xs_, self.zm_, self.zs_,
                               fins, thr, bool(lay.thrust_features), int(iu),
                               (3 if sp.crossflow else 1) if sp.products else False,
                               bool(sp.wash), int(ip), int(iq), int(ir),
                               int(lay.n_in + lay.n_out))
        self._arrays = (state, arrays)
        return arrays

    def feature_names(self) -> tuple[list[str], list[str]]:
        """Names of the ξ and ζ columns."""
        sp = self.spec
        lay = sp.layout
        uc = ["rpm", "dr", "ds"] if lay == REMUS_LAYOUT else list(lay.command_names)
        yc = list(lay.outputs)

        def trig(name, H):
            return [f"{name}_{f}{k}" for k in range(1, H + 1) for f in ("cos", "sin")]

        xi = [f"{c}~" for c in uc] + [n for c in uc for n in trig(c + "~", sp.hu)]
        if lay.thrust_features:
            xi += [f"{uc[t]}~|{uc[t]}~|" for t in lay.thrusters]
        zeta = [n for c in yc for n in trig(c, sp.hy)]
        if sp.sched and lay.fins:
            fins = [uc[f] + "~" for f in lay.fins]
            zeta += [f"u2*{c}" for c in fins] + ["u2*" + n for c in fins
                                                 for n in trig(c, sp.hs)]
        if sp.coupling:
            zeta += [f"u*{c}" for c in yc if c != "u"]
        if sp.n_thrust_zeta:
            zeta += [f"{uc[t]}~*u" for t in lay.thrusters]
        if sp.products:
            for i, a in enumerate(yc):
                zeta += [f"|{a}|{a}"] + [f"{a}*{b}" for b in yc[i + 1:]]
        if sp.crossflow:
            zeta += [f"|{a}|{b}" for a in yc for b in yc if b != a]
        if sp.wash:
            for t in lay.thrusters:
                w = f"{uc[t]}~|{uc[t]}~|*"
                for f in lay.fins:
                    zeta += [w + uc[f] + "~"] + [w + n for n in trig(uc[f] + "~", sp.hs)]
        if sp.attitude:
            zeta += ["phi", "theta", "sin(theta)", "cos(theta)", "cos(theta)sin(phi)"]
        return xi, zeta

    def to_dict(self) -> dict:
        """Plain-JSON state (spec and every fitted array)."""
        out = {"spec": self.spec.to_dict()}
        for k in ("lo_", "hi_", "T_", "xm_", "xs_", "zm_", "zs_"):
            v = getattr(self, k)
            out[k] = None if v is None else np.asarray(v).tolist()
        return out

    @classmethod
    def from_dict(cls, d) -> AUVLifting:
        """Inverse of :meth:`to_dict`."""
        try:
            obj = cls(LiftingSpec.from_dict(d["spec"]))
            if d.get("lo_") is not None:
                sp = obj.spec
                obj.lo_ = np.asarray(d["lo_"], float).reshape(sp.layout.n_ranges)
                obj.hi_ = np.asarray(d["hi_"], float).reshape(sp.layout.n_ranges)
                obj.T_ = np.asarray(d["T_"], float).reshape(-1, sp.n_part1)
                obj.xm_ = np.asarray(d["xm_"], float).reshape(sp.n_xi)
                obj.xs_ = np.asarray(d["xs_"], float).reshape(sp.n_xi)
                obj.zm_ = np.asarray(d["zm_"], float).reshape(sp.n_zeta)
                obj.zs_ = np.asarray(d["zs_"], float).reshape(sp.n_zeta)
        except (KeyError, ValueError, TypeError) as exc:
            raise InputError(f"invalid lifting description ({exc})") from None
        return obj
