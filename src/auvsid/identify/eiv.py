"""EIV-MOESP: the Chou-Verhaegen errors-in-variables subspace method (Chou & Verhaegen 1997;
docs/theory/eiv.md).

Past inputs and outputs are the instruments; the products with them are read from the same
PO-ordered R factor as PO-MOESP (:func:`auvsid.kernels.subspace.eiv_statistics`), then
compressed again (Delft ``dordeiv``).  B/D by the null-space route with the IV-based H_hat
(Chou & Verhaegen 1997).  Consistent with white input, output and process noise, in open or
closed loop, provided the noise-free input is *coloured*; a white input triggers a warning.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvsid._params import ArrayLike, Interval, Real
from auvsid._validation import InputError
from auvsid.identify._base import IdentificationWarning, is_experiment_list
from auvsid.identify.moesp import _SubspaceEstimator
from auvsid.kernels.basis import deattenuate
from auvsid.kernels.qr import DEFAULT_CHUNK
from auvsid.kernels.subspace import eiv_statistics

__all__ = ["EIVMOESP"]

#: largest canonical correlation between future inputs and past instruments below which the
#: input is called white: for a white input E_f Z_p^T -> 0, so the correlations are only
#: sampling noise; the test is max(WHITE_TOL, twice the null level, see _statistics).
WHITE_TOL = 0.1
#: sigma_min/sigma_max of R11 above which the instruments are strong enough for route 1
STRONG_INSTRUMENTS = 0.05


class EIVMOESP(_SubspaceEstimator):
    """Chou-Verhaegen EIV subspace identification with past input/output instruments.

    Parameters
    ----------
    order, horizon, past, harmonics, feedback_harmonics, seed_literal, basis_kind, margin,
    input_limits, output_limits, feedthrough, ac, stable, max_order, scale, chunk, kalman
        As in :class:`~auvsid.identify.MOESP` (``kalman``: the gain is that of the output
        and process noise given the measured inputs; input noise makes it approximate).
    bd : {"auto", "nullspace", "output_error"}
        "nullspace": route 1 with the IV-based H_hat (consistent under input
        noise when the instruments are strong).  "output_error": route 2 (biased under EIV,
        docs/theory/eiv.md, but well-posed).  "auto": route 1 if sigma_min/sigma_max of
        R11 >= 0.05, else
        route 2 (reason in the provenance; see ``_auto_route``).
    input_noise_std : float or array_like (m,), optional
        Std of the input measurement noise; with an input basis, the attenuation of the
        trigonometric regressors is undone, M1 <- M1_hat diag(rho) (docs/theory/hammerstein.md,
        "Attenuation under errors-in-variables noise").

    Attributes
    ----------
    model_, singular_values_, order_, order_reason_, horizon_, past_
    input_rank_ratio_ : float
        sigma_min/sigma_max of R11.
    input_predictability_ : float
        Largest canonical correlation between future inputs and past instruments, the
        coloured-input check (a white input gives about N^-1/2 and a warning).

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(0)
    >>> u = lfilter([1.0], [1.0, -0.7], rng.standard_normal((2000, 1)), axis=0)
    >>> x = 0.0; y = np.empty((2000, 1))
    >>> for k in range(2000):
    ...     y[k] = x; x = 0.8 * x + u[k, 0]
    >>> est = EIVMOESP(order=1, horizon=4).fit(u, y)
    >>> np.round(est.model_.eigenvalues().real, 8)
    array([0.8])
    """

    _default_route = "auto-eiv"

    _parameter_constraints: dict = {
        **_SubspaceEstimator._parameter_constraints,
        "input_noise_std": [Interval(Real, 0, None), ArrayLike(nonnegative=True, ndim=1), None],
    }

    def _auto_route(self, st):
        """Route 1 when the instruments are strong, else Route 2 (reason returned).

        Route 1 multiplies the error of U_n^perp by Gamma X_f Z_p^T (E_f Z_p^T)^+, which
        blows up when E_f Z_p^T is near rank-deficient (weak instruments, e.g. a first-order
        coloured input whose future is predictable from the past in m directions only);
        Route 2 is then the better-posed estimate (docs/theory/eiv.md, "Bias against
        variance").
        """
        ratio = st["input_rank_ratio"]
        if ratio >= STRONG_INSTRUMENTS:
            return "nullspace", (f"instruments strong (sigma_min/sigma_max of R11 = {ratio:.2g}"
                                 f" >= {STRONG_INSTRUMENTS}): null-space route")
        return "output_error", (f"weak instruments (sigma_min/sigma_max of R11 = {ratio:.2g} < "
                                f"{STRONG_INSTRUMENTS}): the null-space route is ill-posed, "
                                "output-error route used (slightly biased under input noise)")

    def __init__(self, order=None, *, horizon=None, past=None, harmonics=None,
                 feedback_harmonics=None, seed_literal=False, basis_kind="fourier", margin=0.2,
                 input_limits=None, output_limits=None, feedthrough="auto", bd="auto", ac="ls",
                 stable=False,
                 input_noise_std=None, max_order=None, scale=True, center=True,
                 chunk=DEFAULT_CHUNK, kalman=False):
        self.order = order
        self.horizon = horizon
        self.past = past
        self.harmonics = harmonics
        self.feedback_harmonics = feedback_harmonics
        self.seed_literal = seed_literal
        self.basis_kind = basis_kind
        self.margin = margin
        self.input_limits = input_limits
        self.output_limits = output_limits
        self.feedthrough = feedthrough
        self.bd = bd
        self.ac = ac
        self.stable = stable
        self.input_noise_std = input_noise_std
        self.max_order = max_order
        self.scale = scale
        self.center = center
        self.chunk = chunk
        self.kalman = kalman

    def _variant(self) -> str:
        return "po"

    def _statistics(self, R, r, l, f, p, nc):
        st = eiv_statistics(R, r, l, f, p, nc)  # instrument products, compressed again
        self.input_rank_ratio_ = st["input_rank_ratio"]
        self.input_predictability_ = st["input_predictability"]
        # null level: the largest sample canonical correlation of independent blocks of
        # dimensions a, b is about (sqrt(a) + sqrt(b)) / sqrt(N_c) (random-matrix edge)
        null = (np.sqrt(r * f) + np.sqrt((r + l) * p)) / np.sqrt(max(nc, 1))
        # the check has power only while the null level is well below 1: with many lifted
        # input channels and few samples every correlation is near 1 and proves nothing
        if 2.0 * null < 0.9 and st["input_predictability"] < max(WHITE_TOL, 2.0 * null):
            warnings.warn(
                f"EIVMOESP: the future inputs are not predictable from the past (largest "
                f"canonical correlation {st['input_predictability']:.2g}): the input looks "
                "white, and the Chou-Verhaegen method needs a coloured noise-free input "
                "(docs/theory/eiv.md); use MOESP(variant='po') for white inputs",
                IdentificationWarning, stacklevel=4)
        if p * (r + l) < r * f:
            raise InputError(f"past horizon {p} too short for the EIV instruments: need "
                             f"past*(r+l) >= r*horizon + order, r={r}, l={l}")
        return st

    def _reference_signal(self, reference, bounds):
        """The standardised reference (pooled mean and std), concatenated over the
        experiments, shape (N, q); the caller forms its future and past instrument blocks
        (dordeiv) experiment by experiment."""
        from auvsid._validation import as_matrix

        lengths = np.diff(bounds)
        if len(lengths) > 1:
            if not is_experiment_list(reference) or len(reference) != len(lengths):
                raise InputError(f"reference must be a list of {len(lengths)} arrays, one per "
                                 "experiment, like u and y")
            parts = [as_matrix(f"reference of experiment {i}", x, allow_1d=True)
                     for i, x in enumerate(reference)]
            for i, (x, n_i) in enumerate(zip(parts, lengths, strict=True)):
                if x.shape[0] != n_i or x.shape[1] != parts[0].shape[1]:
                    raise InputError(f"reference of experiment {i} has shape {x.shape}; it "
                                     f"needs {n_i} samples and the channels of experiment 0")
            ref = np.concatenate(parts)
        else:
            N = int(lengths[0])
            if is_experiment_list(reference) and len(reference) == 1:
                reference = reference[0]
            ref = as_matrix("reference", reference, allow_1d=True)
            if ref.shape[0] != N:
                raise InputError(f"reference must have {N} samples like u and y, got "
                                 f"{ref.shape[0]}")
        sd = ref.std(axis=0)
        if np.any(sd == 0):
            raise InputError("reference has a constant channel: it is no instrument")
        return (ref - ref.mean(axis=0)) / sd

    def _post_bd(self, ctx, B, D):
        ib = ctx["input_basis"]
        if self.input_noise_std is None or ib is None:
            return B, D
        # E cos(k(x + v)) = rho_k E cos(kx) for Gaussian v: the regressors' attenuation
        rho = np.asarray(ib.attenuation(self.input_noise_std), float)
        B, D = deattenuate(B, rho), deattenuate(D, rho)  # M1 = M1_hat diag(rho)
        return B, D

    def _extra_provenance(self, st) -> dict:
        return {"input_rank_ratio": float(st["input_rank_ratio"]),
                "input_predictability": float(st["input_predictability"]),
                "deattenuated": self.input_noise_std is not None and self.harmonics is not None}
