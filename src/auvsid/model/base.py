"""The model protocol shared by every identified model, and the parts its members share.

:class:`Model` is the small protocol the free functions of :mod:`auvsid.model.simulation`
(``simulate``, ``predict``, ``estimate_x0``), the JSON layer (:mod:`auvsid.model.io`) and the
exports (:mod:`auvsid.model.interop`) rely on. :class:`~auvsid.model.HammersteinModel` and
:class:`~auvsid.auv.model.AUVLiftedModel` are siblings that implement it; both keep their
linear part as ``x(k+1) = A x + M e(k)``, ``y = C x + N e(k)`` on a lifted signal e(k), the
part :class:`LiftedLinearPart` holds (Yan et al. 2014, eq. 8; docs/theory/hammerstein.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from auvsid._validation import InputError, as_matrix
from auvsid.kernels.jsonable import jsonable

__all__ = [
    "DIVERGENCE_FACTOR",
    "DivergenceWarning",
    "LiftedLinearPart",
    "Model",
    "Response",
    "SignalModel",
    "StabilityWarning",
]

#: Free-run divergence guard: |y - centre| > DIVERGENCE_FACTOR * (hi - lo) stops the run.
DIVERGENCE_FACTOR = 5.0


class StabilityWarning(UserWarning):
    """The model's A has an eigenvalue on or outside the unit circle."""


class DivergenceWarning(UserWarning):
    """A free run left the model's domain and was stopped (the rest of the run is NaN)."""


@dataclass(frozen=True)
class Response:
    """Result of :func:`auvsid.simulate`, after python-control's ``TimeResponseData``.

    Attributes
    ----------
    t : ndarray, shape (n_samples,)
        Sample times k dt (s).
    u : ndarray, shape (n_samples, m)
        The raw inputs.
    y : ndarray, shape (n_samples, l)
        Raw outputs; NaN from ``diverged_at`` on.
    x : ndarray, shape (n_samples, n_x), or None
        States x(k) (for the AUV model: [y, lagged commands, attitude]); None when
        ``simulate(..., states=False)``.
    diverged_at : int or None
        First sample where the divergence guard stopped the run.
    u_names, y_names : list of str
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    x: np.ndarray | None
    diverged_at: int | None = None
    u_names: list = field(default_factory=list)
    y_names: list = field(default_factory=list)

    @property
    def outputs(self) -> np.ndarray:
        """Alias of :attr:`y` (python-control's name)."""
        return self.y

    @property
    def states(self) -> np.ndarray:
        """Alias of :attr:`x` (python-control's name)."""
        return self.x

    def __iter__(self):
        """``t, y = response`` as with python-control."""
        return iter((self.t, self.y))


@runtime_checkable
class Model(Protocol):
    """What every identified model provides.

    Public part: ``dt``, ``u_names``, ``y_names``, ``n_inputs``, ``n_outputs``, ``n_states``,
    :meth:`step`, :meth:`simulate`, :meth:`predict`, :meth:`estimate_x0`, :meth:`to_dict`.
    The free functions of :mod:`auvsid.model.simulation` validate the signals, issue the
    warnings and call the model's kernels through the three hooks ``_free_run``,
    ``_predict`` and ``_estimate_x0`` (validated, raw-unit arrays in and out).
    ``simulate(u, y_init=...)`` needs nothing more: it starts from ``_estimate_x0`` on the
    window; a model whose free run has start values beyond ``x0`` may add the optional hook
    ``_start_options(u_init, y_init) -> dict`` of ``_free_run`` options.
    """

    dt: float
    u_names: list
    y_names: list

    @property
    def n_inputs(self) -> int: ...

    @property
    def n_outputs(self) -> int: ...

    @property
    def n_states(self) -> int: ...

    def step(self, x, u): ...

    def simulate(self, u, x0=None, *, y_init=None, **options): ...

    def predict(self, u, y, steps=1): ...

    def estimate_x0(self, u, y): ...

    def to_dict(self) -> dict: ...


def as_array(name, x, shape):
    """Float array of the given shape (None: any size), finite, or a one-line InputError."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array ({exc})") from None
    if a.ndim == 1 and len(shape) == 2 and shape[1] == 1:
        a = a[:, None]
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape,
                                                                              strict=True)):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf")
    return a


def signal_names(u_names, y_names, m: int, l: int) -> tuple[list[str], list[str]]:
    """The input and output names of a model with m inputs and l outputs: the given ones as
    str (None: ``u0..``, ``y0..``), refused in one line when their counts are wrong.

    Examples
    --------
    >>> signal_names(None, ["r"], 2, 1)
    (['u0', 'u1'], ['r'])
    """
    un = [f"u{j}" for j in range(m)] if u_names is None else [str(v) for v in u_names]
    yn = [f"y{j}" for j in range(l)] if y_names is None else [str(v) for v in y_names]
    if len(un) != m or len(yn) != l:
        raise InputError(f"u_names/y_names must have {m}/{l} entries, got {len(un)}/{len(yn)}")
    return un, yn


def uncertainty_from_dict(d: dict):
    """The :class:`~auvsid.model.uncertainty.ParameterUncertainty` a model file holds under
    ``"uncertainty"``, or None (files written without one).

    Examples
    --------
    >>> uncertainty_from_dict({"A": [[0.5]]}) is None
    True
    """
    if d.get("uncertainty") is None:
        return None
    from auvsid.model.uncertainty import ParameterUncertainty

    return ParameterUncertainty.from_dict(d["uncertainty"])


def json_safe(obj, where="provenance"):
    """Plain-JSON copy of ``obj`` (non-finite floats as "nan"/"inf"), or an InputError."""
    try:
        return jsonable(obj, nonfinite="string", unknown="raise", where=where)
    except TypeError as exc:
        raise InputError(str(exc)) from None


class SignalModel:
    """Input checks, free runs, predictions, initial states and files for every model class.

    The bodies live in :mod:`auvsid.model.simulation` and :mod:`auvsid.model.io`; a model
    class provides ``n_inputs``, ``n_outputs`` and the protocol hooks ``_free_run``,
    ``_predict`` and ``_estimate_x0`` (and optionally ``_start_options``) they call.

    ``uncertainty`` is the model's :class:`~auvsid.model.uncertainty.ParameterUncertainty`
    (None when unknown); the model's ``to_dict`` writes it when set.
    """

    uncertainty = None

    # ------------------------------------------------------------------ signals
    def _check_u(self, u):
        return as_matrix("u", u, self.n_inputs, allow_1d=self.n_inputs == 1)

    def _check_y(self, y, n_rows):
        y = as_matrix("y", y, self.n_outputs, allow_1d=self.n_outputs == 1)
        if y.shape[0] != n_rows:
            raise InputError(f"u and y must have the same number of samples, got {n_rows} "
                             f"and {y.shape[0]}")
        return y

    def simulate(self, u, x0=None, *, y_init=None, return_states=False,
                 divergence_limit=None, **options):
        """Free run (n_samples, l); see :func:`auvsid.model.simulation.simulate`.

        From rest, from ``x0``, or from the measured data ``y_init`` (n_init, l) over the
        first n_init samples of u (each model class starts from them its own way: a
        least-squares state, or the measured past). With ``return_states`` the states are
        returned too: ``(y, x)``.
        """
        from auvsid.model.simulation import simulate

        r = simulate(self, u, x0, y_init=y_init, divergence_limit=divergence_limit,
                     states=return_states, _stacklevel=3, **options)
        return (r.y, r.x) if return_states else r.y

    def predict(self, u, y, steps=1):
        """k-step-ahead prediction; see :func:`auvsid.model.simulation.predict`."""
        from auvsid.model.simulation import predict

        return predict(self, u, y, steps, _stacklevel=3)

    def estimate_x0(self, u, y):
        """Initial state from measured data; see :func:`auvsid.model.simulation.estimate_x0`."""
        from auvsid.model.simulation import estimate_x0

        return estimate_x0(self, u, y)

    def save(self, path):
        """Write the model as versioned JSON; read it back with :func:`auvsid.load_model`."""
        from auvsid.model.io import save_model

        save_model(self, Path(path))


class LiftedLinearPart(SignalModel):
    """The linear part x(k+1) = A x + M e, y = C x + N e shared by the model classes.

    Subclasses set ``A, M, C, N`` (arrays), ``_r1`` (columns of M belonging to the input
    part e1 = ξ(u); the rest, e2 = ζ(y, ...), is the feedback part), ``dt``, ``u_names``,
    ``y_names``, ``units``, ``provenance``, ``known_unstable`` and ``u_offset``/``y_offset``.
    """

    # ------------------------------------------------------------------ shape info
    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.u_offset.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def n_lifted(self) -> int:
        """r_e = dim e(k)."""
        return self.M.shape[1]

    @property
    def M1(self):
        return self.M[:, : self._r1]

    @property
    def M2(self):
        return self.M[:, self._r1:]

    @property
    def N1(self):
        return self.N[:, : self._r1]

    @property
    def N2(self):
        return self.N[:, self._r1:]

    def eigenvalues(self):
        """Eigenvalues of A, shape (n,), sorted by decreasing modulus."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A)))) if self.n_states else 0.0

    @property
    def is_stable(self) -> bool:
        """All eigenvalues of A strictly inside the unit circle."""
        return self.spectral_radius < 1.0

    def markov_parameters(self, k=20):
        """[N, CM, CAM, ..., C A^{k-2} M], shape (k, l, r_e) (see ``metrics.markov_parameters``)."""
        from auvsid.metrics import markov_parameters

        return markov_parameters(self.A, self.M, self.C, self.N, k)

    # ------------------------------------------------------------------ exports and files
    def to_scipy(self, linearize_at=None):
        """Linear part as ``scipy.signal.StateSpace``; see :func:`auvsid.model.interop.to_scipy`."""
        from auvsid.model.interop import to_scipy

        return to_scipy(self, linearize_at)

    def to_control(self, linearize_at=None):
        """Linear part as python-control ``StateSpace``; see :mod:`auvsid.model.interop`."""
        from auvsid.model.interop import to_control

        return to_control(self, linearize_at)

    def to_mat(self, path):
        """MATLAB v5 file (linear part, exact model as JSON); see :mod:`auvsid.model.interop`."""
        from auvsid.model.interop import to_mat

        to_mat(self, path)

    def plot_nonlinearities(self, ax=None, n_grid=200):
        """Plot the curves of ``nonlinearities()``; see :mod:`auvsid.model.plots`."""
        from auvsid.model.plots import plot_nonlinearities

        return plot_nonlinearities(self, ax=ax, n_grid=n_grid)
