"""Errors-in-variables noise of the seed paper's eq. (2): d(k), v(k), omega(k).

- **Process noise d(k)**: a white generalized-force disturbance (N, N, N, N m, N m, N m),
  i.i.d. Gaussian between steps, added to tau and held constant over step k (zero-order
  hold). It enters the dynamics and so the clean logged states too.
- **Input-measurement noise v(k)**: white, added to the *applied* actuator values
  [n (rpm), delta_r, delta_s (rad)]: ``u_meas = u_applied + v``.
- **Output-measurement noise omega(k)**: white, added to the logged velocities
  [u v w (m/s), p q r (rad/s)]: ``nu_meas = nu + omega``.

Each is given per channel (a scalar applies to all channels) either as a standard deviation
or as a signal-to-noise ratio in dB. The SNR is relative to the clean signal's variance over
the run, per channel: ``std_noise = std(clean) * 10**(-snr_db / 20)`` (population std,
ddof = 0). The clean signal is ``u_applied`` for v, ``nu`` for omega, and for d the
actuator generalized force tau_act(k) (propeller and fins) of a noise-free run with the
same current. A channel whose clean signal is constant gets no noise at a finite SNR.

Every signal draws from its own seeded stream (:func:`make_streams`), so adding or
removing one kind of noise does not change the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsid._validation import InputError

__all__ = ["NoiseSpec", "NoiseStreams", "apply_measurement_noise", "make_streams"]

_WIDTH = {"process": 6, "input": 3, "output": 6}


@dataclass(frozen=True)
class NoiseStreams:
    """Independent generators for process, input and output noise and the current."""

    process: np.random.Generator
    input: np.random.Generator
    output: np.random.Generator
    current: np.random.Generator


def make_streams(seed) -> NoiseStreams:
    """Four independent streams from ``numpy.random.SeedSequence(seed).spawn(4)``.

    ``seed`` is an int, a ``SeedSequence``, or None (fresh entropy).
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    children = ss.spawn(4)
    return NoiseStreams(*(np.random.default_rng(c) for c in children))


def _channels(name: str, value, width: int) -> np.ndarray | None:
    if value is None:
        return None
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"NoiseSpec {name} must be a number or a sequence, got {value!r}"
                         ) from None
    if a.ndim == 0:
        a = np.full(width, float(a))
    if a.shape != (width,):
        raise InputError(f"NoiseSpec {name} needs 1 or {width} values, got shape {a.shape}")
    if name.endswith("_std"):
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise InputError(f"NoiseSpec {name} must be finite and >= 0, got {a.tolist()}")
    elif np.any(np.isnan(a)) or np.any(a == -np.inf):
        raise InputError(f"NoiseSpec {name} must be a number of dB or +inf, got {a.tolist()}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class NoiseSpec:
    """Process, input- and output-measurement noise by standard deviation or SNR (dB).

    Parameters
    ----------
    process_std : float or sequence of 6, optional
        Std of d(k) (N, N, N, N m, N m, N m).
    input_std : float or sequence of 3, optional
        Std of v(k) on [n (rpm), delta_r (rad), delta_s (rad)].
    output_std : float or sequence of 6, optional
        Std of omega(k) on [u v w (m/s), p q r (rad/s)].
    process_snr_db, input_snr_db, output_snr_db : float or sequence, optional
        The same as SNRs in dB (module docstring); ``inf`` means no noise on that channel.
        Give a signal either by std or by SNR, not both.

    Examples
    --------
    >>> from auvsid.sim import NoiseSpec
    >>> spec = NoiseSpec(input_snr_db=30, output_std=[0.01, 0.01, 0.01, 1e-3, 1e-3, 1e-3])
    >>> spec.output_std.shape
    (6,)
    """

    process_std: object = None
    input_std: object = None
    output_std: object = None
    process_snr_db: object = None
    input_snr_db: object = None
    output_snr_db: object = None

    def __post_init__(self):
        for sig, w in _WIDTH.items():
            std = _channels(f"{sig}_std", getattr(self, f"{sig}_std"), w)
            snr = _channels(f"{sig}_snr_db", getattr(self, f"{sig}_snr_db"), w)
            if std is not None and snr is not None:
                raise InputError(f"NoiseSpec: give {sig} noise as {sig}_std or {sig}_snr_db, "
                                 "not both")
            object.__setattr__(self, f"{sig}_std", std)
            object.__setattr__(self, f"{sig}_snr_db", snr)

    @classmethod
    def from_snr(cls, process=None, input=None, output=None) -> NoiseSpec:  # noqa: A002
        """``NoiseSpec(process_snr_db=process, input_snr_db=input, output_snr_db=output)``."""
        return cls(process_snr_db=process, input_snr_db=input, output_snr_db=output)

    def has(self, signal: str) -> bool:
        """Whether ``signal`` ("process", "input", "output") is specified at all."""
        return (getattr(self, f"{signal}_std") is not None
                or getattr(self, f"{signal}_snr_db") is not None)

    def std(self, signal: str, reference: np.ndarray | None = None) -> np.ndarray:
        """Per-channel noise std of ``signal``; SNR specs need the clean ``reference`` (N, k).

        Returns zeros when the signal has no noise.
        """
        if signal not in _WIDTH:
            raise InputError(f"noise signal must be one of {tuple(_WIDTH)}, got {signal!r}")
        std = getattr(self, f"{signal}_std")
        if std is not None:
            return np.array(std)
        snr = getattr(self, f"{signal}_snr_db")
        if snr is None:
            return np.zeros(_WIDTH[signal])
        if reference is None:
            raise InputError(f"{signal} noise given as SNR needs the clean signal to scale it")
        ref = np.asarray(reference, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != _WIDTH[signal]:
            raise InputError(f"{signal} SNR reference must have shape (n, {_WIDTH[signal]}), "
                             f"got {ref.shape}")
        # std_noise = std(clean) 10^(-SNR/20), SNR = 10 log10(var(clean) / var(noise))
        return ref.std(axis=0) * np.power(10.0, -snr / 20.0)

    def sample(self, rng: np.random.Generator, n_steps: int, signal: str,
               reference: np.ndarray | None = None) -> np.ndarray:
        """White Gaussian noise of ``signal`` for ``n_steps`` steps, shape ``(n_steps, k)``.

        Draws ``n_steps * k`` standard normals from ``rng`` in C order (also for channels of
        zero std), exactly what :meth:`Simulator.run <auvsid.sim.Simulator.run>` draws from
        the same stream; ``reference`` is the clean signal for SNR specs.
        """
        s = self.std(signal, reference)
        return rng.standard_normal((int(n_steps), s.shape[0])) * s

    def as_dict(self) -> dict:
        out = {}
        for sig in _WIDTH:
            for kind in ("std", "snr_db"):
                v = getattr(self, f"{sig}_{kind}")
                if v is not None:
                    out[f"{sig}_{kind}"] = [x if math.isfinite(x) else "inf" for x in v.tolist()]
        return out


def apply_measurement_noise(noise: NoiseSpec | None, u_applied: np.ndarray, nu: np.ndarray,
                            streams: NoiseStreams):
    """``(u_meas, nu_meas, info)``: the measured signals of a clean log (module docstring).

    Without input/output noise the measured arrays are the clean arrays themselves. ``info``
    holds the per-channel stds used.
    """
    info = {}
    u_meas, nu_meas = u_applied, nu
    if noise is not None and noise.has("input"):
        v = noise.sample(streams.input, u_applied.shape[0], "input", u_applied)
        u_meas = u_applied + v
        info["input_std_used"] = noise.std("input", u_applied).tolist()
    if noise is not None and noise.has("output"):
        w = noise.sample(streams.output, nu.shape[0], "output", nu)
        nu_meas = nu + w
        info["output_std_used"] = noise.std("output", nu).tolist()
    return u_meas, nu_meas, info
