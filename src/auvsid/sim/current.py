"""Ocean current: constant, or first-order Gauss-Markov in speed and direction.

The current is horizontal, with speed V_c (m/s) and direction beta_c (rad), the direction
*towards which* it flows, measured like psi (``docs/theory/vehicle-models.md``,
"Conventions"). It is held constant over each integration step. The Gauss-Markov model
(Fossen 2021 §10.3; UUV Simulator) is the exact discretisation of
dx/dt = -(x - mean)/tau + white noise:

    x_{k+1} = mean + phi (x_k - mean) + sigma sqrt(1 - phi^2) xi_k,   phi = exp(-dt / tau)

so ``sigma`` is the stationary standard deviation; the path starts at the mean and the
speed is clipped to ``[speed_min, speed_max]``. The draws come from the simulator's own
"current" random stream (:func:`auvsid.sim.noise.make_streams`), so a closed-loop stepping
run and an open-loop run with the same seed see the same current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsid._numba import njit
from auvsid._validation import InputError, check_positive

__all__ = ["Current", "as_current"]


@njit
def _gm_next(x, mean, phi, s, xi, lo, hi):
    """One Gauss-Markov step, clipped to [lo, hi] (module docstring)."""
    y = mean + phi * (x - mean) + s * xi
    if y < lo:
        return lo
    if y > hi:
        return hi
    return y


@njit
def _gm_path(n, m0, phi0, s0, lo0, hi0, m1, phi1, s1, xi, out):
    out[0, 0] = m0
    out[0, 1] = m1
    for k in range(n - 1):
        out[k + 1, 0] = _gm_next(out[k, 0], m0, phi0, s0, xi[k, 0], lo0, hi0)
        out[k + 1, 1] = _gm_next(out[k, 1], m1, phi1, s1, xi[k, 1], -np.inf, np.inf)


@dataclass(frozen=True)
class Current:
    """Horizontal ocean current, constant or Gauss-Markov.

    Parameters
    ----------
    speed : float
        Mean speed V_c (m/s), >= 0.
    direction : float
        Mean direction beta_c (rad) towards which the water flows (0: north, pi/2: east).
    speed_std, direction_std : float
        Stationary standard deviations of the Gauss-Markov speed (m/s) and direction (rad);
        0 (default) keeps that component constant.
    speed_tau, direction_tau : float
        Correlation times (s) of the Gauss-Markov components.
    speed_min, speed_max : float
        Bounds on the speed (m/s).

    Examples
    --------
    >>> from auvsid.sim import Current
    >>> Current(0.2, 1.57).is_random
    False
    >>> Current.gauss_markov(0.3, 0.0, speed_std=0.05, speed_tau=60.0).is_random
    True
    """

    speed: float = 0.0
    direction: float = 0.0
    speed_std: float = 0.0
    direction_std: float = 0.0
    speed_tau: float = 100.0
    direction_tau: float = 100.0
    speed_min: float = 0.0
    speed_max: float = math.inf

    def __post_init__(self):
        check_positive("current speed", self.speed, allow_zero=True)
        if not math.isfinite(float(self.direction)):
            raise InputError(f"current direction must be finite, got {self.direction!r}")
        check_positive("current speed_std", self.speed_std, allow_zero=True)
        check_positive("current direction_std", self.direction_std, allow_zero=True)
        check_positive("current speed_tau", self.speed_tau)
        check_positive("current direction_tau", self.direction_tau)
        if not (0.0 <= self.speed_min <= self.speed <= self.speed_max):
            raise InputError(
                f"current needs 0 <= speed_min <= speed <= speed_max, got {self.speed_min}, "
                f"{self.speed}, {self.speed_max}")

    @classmethod
    def constant(cls, speed: float, direction: float = 0.0) -> Current:
        """A constant current of ``speed`` m/s flowing towards ``direction`` rad."""
        return cls(float(speed), float(direction))

    @classmethod
    def gauss_markov(cls, speed: float, direction: float = 0.0, **kw) -> Current:
        """A first-order Gauss-Markov current around the given means (see class docs)."""
        return cls(float(speed), float(direction), **kw)

    @property
    def is_random(self) -> bool:
        return self.speed_std > 0.0 or self.direction_std > 0.0

    def _coefs(self, dt: float):
        phi0 = math.exp(-dt / self.speed_tau)
        phi1 = math.exp(-dt / self.direction_tau)
        return (phi0, self.speed_std * math.sqrt(1.0 - phi0 * phi0),
                phi1, self.direction_std * math.sqrt(1.0 - phi1 * phi1))

    def path(self, n_steps: int, dt: float, rng: np.random.Generator | None) -> np.ndarray:
        """The current over ``n_steps`` steps, shape ``(n_steps, 2)`` = [V_c, beta_c].

        A random current draws ``(n_steps, 2)`` standard normals from ``rng``.
        """
        out = np.empty((n_steps, 2))
        if not self.is_random:
            out[:, 0] = self.speed
            out[:, 1] = self.direction
            return out
        xi = rng.standard_normal((n_steps, 2))
        phi0, s0, phi1, s1 = self._coefs(dt)
        _gm_path(n_steps, self.speed, phi0, s0, self.speed_min, self.speed_max,
                 self.direction, phi1, s1, xi, out)
        return out

    def initial(self) -> np.ndarray:
        """The current of the first step, ``(2,)``."""
        return np.array([self.speed, self.direction])

    def advance(self, value: np.ndarray, dt: float, rng: np.random.Generator | None) -> np.ndarray:
        """The current of the next step after ``value`` (2,), drawing 2 normals if random."""
        if not self.is_random:
            return value
        xi = rng.standard_normal(2)
        phi0, s0, phi1, s1 = self._coefs(dt)
        return np.array([
            _gm_next(value[0], self.speed, phi0, s0, xi[0], self.speed_min, self.speed_max),
            _gm_next(value[1], self.direction, phi1, s1, xi[1], -np.inf, np.inf),
        ])

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def as_current(current) -> Current | None:
    """``None``, a :class:`Current`, or a ``(speed, direction)`` pair -> Current or None."""
    if current is None or isinstance(current, Current):
        return current
    try:
        vals = [float(v) for v in current]
    except (TypeError, ValueError):
        raise InputError(
            f"current must be None, a Current or (speed m/s, direction rad), got {current!r}"
        ) from None
    if len(vals) != 2:
        raise InputError(f"current must be (speed m/s, direction rad), got {current!r}")
    return Current.constant(vals[0], vals[1])
