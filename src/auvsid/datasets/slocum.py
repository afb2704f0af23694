"""The Slocum glider record "comet" (Baltic Sea, 22 June 2016): a real underwater vehicle's
field data, with its dive/climb segmentation.

The record is the one shipped with the examples of the ``gliderflight`` package and analysed by
L. Merckelbach, A. Berger, G. Krahmann, M. Dengler and J. R. Carpenter, "A dynamic flight
model for Slocum gliders and implications for turbulence microstructure measurements",
*J. Atmos. Oceanic Technol.* 36 (2019) 281-296. One file, ``gliderflight_data.npy``: a float
array (6, n), about 1 Hz, rows

    time (unix s), pressure (bar), pitch (rad, already corrected by the data's authors),
    buoyancy drive (cc of pumped ballast), in-situ density (kg/m^3),
    U_adcp (speed through water from a Kalman-filtered ADCP, m/s; NaN where not available).

auvsid keeps the file's units (pressure in bar, buoyancy drive in cc), as the flight-model
literature quotes them; :mod:`auvsid.calibrate.glider` converts to SI where it computes.

**Profiles.** The glider dives with the buoyancy pump at negative displacement and climbs at
positive displacement; each maximal run of samples with one sign of the buoyancy drive is one
profile: ``direction`` -1 (dive) or +1 (climb); a climb includes the surface interval after it
(the pump stays positive there). Profiles are numbered in time order; a *cycle* is a dive and
the climb after it (samples before the first dive belong to cycle 0). Splits that hold out
whole dives select samples by profile or cycle (:meth:`SlocumRecord.select`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvsid._validation import InputError
from auvsid.datasets._locate import DatasetNotFoundError, dataset_folder

__all__ = ["SLOCUM_FILES", "SlocumRecord", "read_slocum", "segment_profiles", "slocum_glider"]

#: the file the loader reads from the data set's folder
SLOCUM_FILES = ("gliderflight_data.npy",)
#: row order of the file
_ROWS = ("time", "pressure", "pitch", "buoyancy_drive", "density", "U_adcp")


@dataclass(frozen=True)
class SlocumRecord:
    """A glider record: samples of shape (n,) each, with their profile labels.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Unix time, s (strictly increasing).
    pressure : ndarray, shape (n,)
        Pressure, bar (1 bar = 10 dbar, about 10 m of water).
    pitch : ndarray, shape (n,)
        Pitch angle, rad (nose up positive).
    buoyancy_drive : ndarray, shape (n,)
        Pumped ballast, cc (positive: buoyant).
    density : ndarray, shape (n,)
        In-situ density, kg/m^3.
    U_adcp : ndarray, shape (n,)
        Speed through water from the ADCP, m/s; NaN where not available.
    profile : ndarray of int, shape (n,)
        Profile number 0, 1, ... in time order (see the module text).
    direction : ndarray of int, shape (n,)
        -1 on a dive, +1 on a climb.
    meta : dict
        ``source`` (the file read) and ``units``.
    """

    time: np.ndarray
    pressure: np.ndarray
    pitch: np.ndarray
    buoyancy_drive: np.ndarray
    density: np.ndarray
    U_adcp: np.ndarray
    profile: np.ndarray
    direction: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def n_profiles(self) -> int:
        """Number of profiles (dives and climbs)."""
        return int(self.profile.max()) + 1 if self.profile.size else 0

    @property
    def cycle(self) -> np.ndarray:
        """Cycle number per sample, shape (n,): a dive and the climb that follows it share one
        (a climb before the first dive is cycle 0 with it)."""
        starts = np.r_[self.direction[:1] < 0,
                       (self.direction[1:] < 0) & (self.direction[:-1] > 0)]
        return np.maximum(np.cumsum(starts) - 1, 0)

    def select(self, *, profiles=None, cycles=None) -> np.ndarray:
        """Boolean mask, shape (n,), of the samples of the given profiles or cycles.

        Parameters
        ----------
        profiles, cycles : sequence of int, optional
            Exactly one of them.

        Returns
        -------
        ndarray of bool, shape (n,)
        """
        if (profiles is None) == (cycles is None):
            raise InputError("select: give exactly one of profiles= or cycles=")
        labels = self.profile if cycles is None else self.cycle
        wanted = np.atleast_1d(np.asarray(profiles if cycles is None else cycles))
        top = int(labels.max())
        if wanted.size == 0 or wanted.min() < 0 or wanted.max() > top:
            raise InputError(f"select: {'profiles' if cycles is None else 'cycles'} must lie in "
                             f"0..{top}, got {wanted.tolist()}")
        return np.isin(labels, wanted)


def segment_profiles(time, buoyancy_drive, *, max_gap: float | None = None):
    """Dive/climb segmentation by the sign of the buoyancy drive.

    Parameters
    ----------
    time : array_like, shape (n,)
        s, strictly increasing.
    buoyancy_drive : array_like, shape (n,)
        Pumped ballast (any unit): negative on a dive, positive on a climb (0 counts as the
        previous sample's sign).
    max_gap : float, optional
        A time step longer than this (s) also starts a new profile (default: only a sign
        change does).

    Returns
    -------
    profile : ndarray of int, shape (n,)
    direction : ndarray of int, shape (n,)
        -1 (dive) or +1 (climb).

    Examples
    --------
    >>> p, d = segment_profiles([0, 1, 2, 3, 4, 5], [-5, -5, 3, 3, -2, -2])
    >>> p.tolist(), d.tolist()
    ([0, 0, 1, 1, 2, 2], [-1, -1, 1, 1, -1, -1])
    """
    t = np.asarray(time, dtype=float)
    b = np.asarray(buoyancy_drive, dtype=float)
    if t.ndim != 1 or b.shape != t.shape:
        raise InputError(f"segment_profiles: time and buoyancy_drive must have one shape (n,), "
                         f"got {t.shape} and {b.shape}")
    if t.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(b))):
        raise InputError("segment_profiles: time or buoyancy_drive contains NaN or inf")
    s = np.sign(b)
    # carry the last nonzero sign forward (a zero reading keeps the profile it is in)
    nz = np.flatnonzero(s != 0)
    if nz.size == 0:
        raise InputError("segment_profiles: the buoyancy drive is zero throughout")
    idx = np.maximum.accumulate(np.where(s != 0, np.arange(s.size), 0))
    s = np.where(s[idx] != 0, s[idx], s[nz[0]])
    new = np.r_[False, s[1:] != s[:-1]]
    if max_gap is not None:
        new[1:] |= np.diff(t) > float(max_gap)
    return np.cumsum(new).astype(int), s.astype(int)


def read_slocum(path, *, max_gap: float | None = None) -> SlocumRecord:
    """Read ``gliderflight_data.npy`` into a :class:`SlocumRecord`.

    Parameters
    ----------
    path : path-like
        The ``.npy`` file.
    max_gap : float, optional
        See :func:`segment_profiles`.

    Returns
    -------
    SlocumRecord

    Raises
    ------
    DatasetNotFoundError
        No such file.
    InputError
        Not a (6, n) float array, NaN in a row other than U_adcp, or time not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetNotFoundError(f"{path}: no such file (data set 'slocum_glider')")
    try:
        d = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: not a NumPy array file ({exc})") from None
    if d.ndim != 2 or d.shape[0] != len(_ROWS) or d.shape[1] < 2 or d.dtype.kind != "f":
        raise InputError(f"{path}: expected a float array of shape (6, n), got {d.dtype} "
                         f"{d.shape}")
    for name, row in zip(_ROWS[:-1], d[:-1], strict=True):
        if not np.all(np.isfinite(row)):
            j = int(np.flatnonzero(~np.isfinite(row))[0])
            raise InputError(f"{path}: {name} contains NaN or inf (first at sample {j})")
    if np.any(np.diff(d[0]) <= 0):
        j = int(np.flatnonzero(np.diff(d[0]) <= 0)[0]) + 1
        raise InputError(f"{path}: time is not strictly increasing (at sample {j})")
    profile, direction = segment_profiles(d[0], d[3], max_gap=max_gap)
    cols = {n: np.ascontiguousarray(d[i]) for i, n in enumerate(_ROWS)}
    units = {"time": "s", "pressure": "bar", "pitch": "rad", "buoyancy_drive": "cc",
             "density": "kg/m^3", "U_adcp": "m/s"}
    return SlocumRecord(**cols, profile=profile, direction=direction,
                        meta={"source": str(path), "units": units, "max_gap_s": max_gap})


def slocum_glider(root=None, *, max_gap: float | None = None) -> SlocumRecord:
    """The Slocum glider record, read where it lies.

    Parameters
    ----------
    root : path-like, optional
        The data-set collection's folder (holding ``slocum_glider/``) or the data set's own
        folder; default ``$AUVSID_DATASETS``.
    max_gap : float, optional
        See :func:`segment_profiles`.

    Returns
    -------
    SlocumRecord

    Examples
    --------
    >>> try:
    ...     slocum_glider("/no/such/folder")
    ... except DatasetNotFoundError as exc:
    ...     print(exc)
    /no/such/folder: no such data-set folder
    """
    folder = dataset_folder(root, "slocum_glider", SLOCUM_FILES)
    return read_slocum(folder / SLOCUM_FILES[0], max_gap=max_gap)
