"""Test systems with every parameter written here, and where each comes from.

- :func:`pbsid3` -- PBSID-toolbox examples ex10-ex13 (A0, B0, C0, D0, F0, G0 of the toolbox's
  examples; ``docs/benchmarks.md``).
- :func:`pbsid4` -- PBSIDopt ex01 (A, B, K, C, D = 0, closed-loop
  F = diag(0.25, 0.25), e scaled by 0.7).
- :func:`hammerstein65` -- auvsid's own: A = diag(0.95, 0.9), C = I, D = 0,
  f_j = tanh(1.5 u), B1 = 0.1 I, g_j = -0.3 y|y|, B2 = 0.1 I, input in [-1, 1].
- :func:`peers_mimo` -- the synthetic MIMO benchmark of ``docs/benchmarks.md``: n = 6, m = 3,
  l = 6, D = 0, pole pairs of modulus 0.93, 0.97, 0.99 at angles 0.55, 0.20, 0.06 rad/sample,
  random similarity (seed 20240607), 2nd-order Butterworth (0.5 Nyquist) filtered Gaussian
  input of unit variance.

Simulation helpers are plain loops (independent of the library, so they serve as oracles).
"""

from __future__ import annotations

import numpy as np
from scipy import signal


def pbsid3(D_nonzero: bool = False):
    """docs/benchmarks.md 3rd-order 2x2 system (A0, B0, C0, D0); D0 = 0 in the note.

    ``D_nonzero=True`` adds the feedthrough D = [[0.3, 0], [0.1, -0.2]] (ours, to exercise the
    D estimate of both B/D routes, docs/benchmarks.md "Markov parameters and D").
    """
    A = np.array([[0.8, -0.4, 0.2], [0.0, 0.3, -0.5], [0.0, 0.0, 0.5]])
    B = np.array([[0.0, 0.0], [0.0, -0.6], [0.5, 0.0]])
    C = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    D = np.array([[0.3, 0.0], [0.1, -0.2]]) if D_nonzero else np.zeros((2, 2))
    F = np.array([0.055, 0.04, 0.045])  # process-noise direction F0
    G = np.array([0.025, 0.03])  # output-noise direction G0
    return A, B, C, D, F, G


def pbsid4():
    """docs/benchmarks.md PBSIDopt ex01 4th-order 2x2 innovation-form system (A, B, K, C, D = 0)."""
    A = np.array(
        [
            [0.67, 0.67, 0.0, 0.0],
            [-0.67, 0.67, 0.0, 0.0],
            [0.0, 0.0, -0.67, -0.67],
            [0.0, 0.0, 0.67, -0.67],
        ]
    )
    B = np.array([[0.6598, -0.5256], [1.9698, 0.4845], [4.3171, -0.4879], [-2.6436, -0.3416]])
    K = np.array([[-0.6968, -0.1474], [0.1722, 0.5646], [0.6484, -0.4660], [-0.9400, 0.1032]])
    C = np.array([[-0.3749, 0.0751, -0.5225, 0.5830], [-0.8977, 0.7543, 0.1159, 0.0982]])
    D = np.zeros((2, 2))
    return A, B, C, D, K


def peers_mimo(seed: int = 20240607):
    """The synthetic MIMO benchmark system (n = 6, m = 3, l = 6, D = 0)."""
    rng = np.random.default_rng(seed)
    blocks = []
    for rho, ang in [(0.93, 0.55), (0.97, 0.20), (0.99, 0.06)]:
        c, s = rho * np.cos(ang), rho * np.sin(ang)
        blocks.append(np.array([[c, -s], [s, c]]))
    Am = np.zeros((6, 6))
    for i, b in enumerate(blocks):
        Am[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = b
    # random well-conditioned similarity: orthogonal times diag in [0.5, 2]
    Q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    T = Q @ np.diag(rng.uniform(0.5, 2.0, 6))
    A = T @ Am @ np.linalg.inv(T)
    B = rng.standard_normal((6, 3))
    C = rng.standard_normal((6, 6))
    D = np.zeros((6, 3))
    return A, B, C, D


def lowpass_input(rng, N: int, m: int, cutoff: float = 0.5, order: int = 2) -> np.ndarray:
    """Butterworth low-pass filtered Gaussian noise, unit variance per channel."""
    b, a = signal.butter(order, cutoff)
    w = rng.standard_normal((N + 200, m))
    u = signal.lfilter(b, a, w, axis=0)[200:]
    return u / u.std(axis=0)


def coloured_input(rng, N: int, m: int, pole: float = 0.7) -> np.ndarray:
    """u0 = (1 - 0.7 q^-1)^-1 white (the EIV consistency study of docs/benchmarks.md)."""
    w = rng.standard_normal((N + 100, m))
    return signal.lfilter([1.0], [1.0, -pole], w, axis=0)[100:]


def simulate_lti(A, B, C, D, u, x0=None, w=None, v=None):
    """x(k+1) = A x + B u + w(k), y = C x + D u + v(k); w (N, n), v (N, l) optional."""
    N = u.shape[0]
    n = A.shape[0]
    x = np.zeros(n) if x0 is None else np.array(x0, float)
    y = np.empty((N, C.shape[0]))
    for k in range(N):
        y[k] = C @ x + D @ u[k] + (0.0 if v is None else v[k])
        x = A @ x + B @ u[k] + (0.0 if w is None else w[k])
    return y


def simulate_innovation(A, B, C, D, K, u, e):
    """Innovation form x+ = A x + B u + K e, y = C x + D u + e (docs/benchmarks.md)."""
    N = u.shape[0]
    x = np.zeros(A.shape[0])
    y = np.empty((N, C.shape[0]))
    for k in range(N):
        y[k] = C @ x + D @ u[k] + e[k]
        x = A @ x + B @ u[k] + K @ e[k]
    return y


def closed_loop_pbsid4(rng, N: int = 4000, noise: float = 0.7, Fgain: float = 0.25):
    """docs/benchmarks.md closed loop: u = r - F y with F = diag(0.25, 0.25), e scaled by 0.7.

    Returns (u, y, r) with the reference r ~ randn.
    """
    A, B, C, D, K = pbsid4()
    F = Fgain * np.eye(2)
    r = rng.standard_normal((N, 2))
    e = noise * rng.standard_normal((N, 2))
    x = np.zeros(4)
    u = np.empty((N, 2))
    y = np.empty((N, 2))
    for k in range(N):
        y[k] = C @ x + e[k]  # D = 0, so y(k) does not depend on u(k)
        u[k] = r[k] - F @ y[k]
        x = A @ x + B @ u[k] + K @ e[k]
    return u, y, r


def markov(A, B, C, D, k: int = 20) -> np.ndarray:
    """[D, CB, CAB, ..., CA^{k-2}B] stacked, shape (k, l, m)."""
    out = [D]
    Ak = np.eye(A.shape[0])
    for _ in range(k - 1):
        out.append(C @ Ak @ B)
        Ak = A @ Ak
    return np.array(out)


def eig_error(est, true) -> float:
    """Max |lambda - lambda_hat| after optimal (Hungarian) matching (Kuhn 1955)."""
    from scipy.optimize import linear_sum_assignment

    est = np.asarray(est)
    true = np.asarray(true)
    cost = np.abs(est[:, None] - true[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


# ---------------------------------------------------------------- docs/benchmarks.md Hammerstein
# (ours)

HAMM_A = np.diag([0.95, 0.9])
HAMM_B1 = 0.1 * np.eye(2)
HAMM_B2 = 0.1 * np.eye(2)


def hamm_f(u):
    """f_j(u_j) = tanh(1.5 u_j), saturating actuators (docs/benchmarks.md)."""
    return np.tanh(1.5 * u)


def hamm_g(y):
    """g_j(y_j) = -0.3 y_j |y_j|, quadratic damping (docs/benchmarks.md)."""
    return -0.3 * y * np.abs(y)


def hammerstein65(u, x0=None):
    """Noise-free docs/benchmarks.md system: x+ = A x + B1 f(u) + B2 g(y), y = x (C = I, D = 0)."""
    N = u.shape[0]
    x = np.zeros(2) if x0 is None else np.array(x0, float)
    y = np.empty((N, 2))
    for k in range(N):
        y[k] = x
        x = HAMM_A @ x + HAMM_B1 @ hamm_f(u[k]) + HAMM_B2 @ hamm_g(y[k])
    return y


def multilevel_input(rng, N: int, m: int, hold: int = 8, lo: float = -1.0, hi: float = 1.0):
    """Coloured multi-level input in [lo, hi]: uniform levels held ``hold`` samples, then a
    first-order smoothing (pole 0.5) -- docs/benchmarks.md 'coloured multi-level input in [-1,
    1]'."""
    n_lev = N // hold + 2
    lev = rng.uniform(lo, hi, (n_lev, m))
    u = np.repeat(lev, hold, axis=0)[:N]
    return signal.lfilter([0.5], [1.0, -0.5], u, axis=0)


# ------------------- docs/benchmarks.md variant with curves inside the basis span (ours, exact
# tests)

#: input range of the in-span curves and of the identification basis (docs/benchmarks.md: [-1.3,
#: 1.3])
SPAN_U = (-1.3, 1.3)
#: output range of the in-span feedback curves (ours; the outputs stay inside +-1.7)
SPAN_Y = (-2.0, 2.0)


def _trig(x, lo, hi, k):
    th = k * np.pi * (x - (hi + lo) / 2) / ((hi - lo) / 2)  # docs/theory/hammerstein.md
    return np.cos(th), np.sin(th)


def span_f(u):
    """In-span input curves (N_h = 4 on SPAN_U): f1 = sin t1 + 0.3 cos t2 - 0.2 sin t3,
    f2 = 0.8 sin t1 - 0.25 cos t1 + 0.1 sin t4 (t_k = k pi u / 1.3)."""
    u = np.atleast_2d(u)
    c1, s1 = _trig(u, *SPAN_U, 1)
    c2, _ = _trig(u, *SPAN_U, 2)
    _, s3 = _trig(u, *SPAN_U, 3)
    _, s4 = _trig(u, *SPAN_U, 4)
    return np.column_stack([
        s1[:, 0] + 0.3 * c2[:, 0] - 0.2 * s3[:, 0],
        0.8 * s1[:, 1] - 0.25 * c1[:, 1] + 0.1 * s4[:, 1],
    ])


def span_g(y):
    """In-span feedback curves (N_h = 2 on SPAN_Y): g1 = -0.5 sin t1 + 0.2 cos t2,
    g2 = -0.4 sin t1 - 0.1 sin t2 (t_k = k pi y / 2)."""
    y = np.atleast_2d(y)
    _, s1 = _trig(y, *SPAN_Y, 1)
    c2, s2 = _trig(y, *SPAN_Y, 2)
    return np.column_stack([-0.5 * s1[:, 0] + 0.2 * c2[:, 0], -0.4 * s1[:, 1] - 0.1 * s2[:, 1]])


def hammerstein_span(u, feedback=True):
    """x+ = A x + B1 span_f(u) + B2 span_g(y), y = x, with A, B1, B2 of docs/benchmarks.md."""
    N = u.shape[0]
    x = np.zeros(2)
    y = np.empty((N, 2))
    for k in range(N):
        y[k] = x
        g = span_g(x[None])[0] if feedback else np.zeros(2)
        x = HAMM_A @ x + HAMM_B1 @ span_f(u[k][None])[0] + HAMM_B2 @ g
    return y
