"""``Record``: one simulated identification experiment at the identification rate.

The one container the simulated experiments return (the reproduction's
:func:`auvsid.experiments.data.open_loop_record` and the §10 records of
:func:`auvsid.auv.remus_record`): the measured signals the identification sees beside the
noise-free ones and the true pose, for checks.

>>> import numpy as np
>>> rec = Record(np.arange(10) * 0.1, np.zeros((10, 3)), np.zeros((10, 6)),
...              np.zeros((10, 3)), np.zeros((10, 6)), np.zeros((10, 6)), 0.1)
>>> rec.split(), rec.split(0.75)
(6, 8)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Record"]


@dataclass(frozen=True)
class Record:
    """One experiment: measured and clean signals at the identification rate.

    Attributes
    ----------
    t : ndarray, shape (n_samples,)
        Time (s).
    u, y : ndarray, shape (n_samples, 3) and (n_samples, 6)
        Measured commands [n_rpm, δr, δs] and body velocities [u v w p q r].
    u_clean, y_clean : ndarray, shape (n_samples, 3) and (n_samples, 6)
        The same without measurement noise.
    eta : ndarray, shape (n_samples, 6)
        True pose [x y z φ θ ψ].
    dt : float
        Sample time (s).
    meta : dict
        Vehicle, seed, design and noise of the experiment.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    u_clean: np.ndarray
    y_clean: np.ndarray
    eta: np.ndarray
    dt: float
    meta: dict = field(default_factory=dict)

    def split(self, frac: float = 0.6) -> int:
        """Index of the first validation sample when the first ``frac`` identifies."""
        return int(round(frac * self.t.size))
