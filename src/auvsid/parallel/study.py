"""A Monte Carlo study: a TOML file validated into a :class:`Study`, and its list of runs.

A study is a grid of cells (input-noise level σ_u × data length N × method) with M runs per
cell.  Every run carries its own seed: the :class:`numpy.random.SeedSequence` of root entropy
``seed`` and spawn key (i_σ, i_N, r), i.e. the child
``SeedSequence(seed).spawn(n_σ)[i_σ].spawn(n_N)[i_N].spawn(M)[r]``.  Hence

* results do not depend on the order in which runs are scheduled;
* the methods of one cell see the same data (common random numbers), so their difference
  is not blurred by independent noise;
* a larger ``--runs`` keeps the seeds of the runs already done (a rerun resumes).

TOML layout (every table optional except ``[study]``; defaults are those of the EIV
consistency study of ``docs/benchmarks.md``)::

    [study]     name, seed, runs
    [system]    name = "lti-6.1", order = 3, horizon = 4
    [excitation] kind = "coloured", pole = 0.7
    [noise]     process_std = 0.05, input_std = [0.1, 0.3, 0.5], output_std = 0.2
                (a vehicle: input_snr_db = [40, 30, 20], output_snr_db = 30)
    [data]      n_samples = [2000, 6000, 20000, 60000]
    [methods]   names = ["moesp", "po-moesp", "eiv"]
    [compute]   scheduler, n_workers, retries
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from auvsid._validation import InputError

__all__ = ["Study", "example_path", "load_study", "study_from_dict"]

#: runs per cell must stay below this (it spaces the run indices of the cells)
_MAX_RUNS = 10**6

_SCHEMA = {
    "study": {"name": str, "seed": int, "runs": int},
    "system": {"name": str, "order": int, "horizon": int},
    "excitation": {"kind": str, "pole": float},
    "noise": {"process_std": float, "input_std": list, "output_std": float,
              "input_snr_db": list, "output_snr_db": float},
    "data": {"n_samples": list},
    "methods": {"names": list},
    "compute": {"scheduler": str, "n_workers": int, "retries": int},
}


@dataclass(frozen=True)
class Study:
    """A validated Monte Carlo study (see the module docstring for the TOML layout).

    Parameters
    ----------
    name : str
    seed : int
        Root entropy of the per-run seed sequences (0 <= seed < 2**63).
    runs : int
        M, the runs per cell.
    methods : tuple of str
        Keys of :data:`auvsid.parallel.systems.METHODS`.
    n_samples : tuple of int
        Data lengths N.
    input_std : tuple of float
        Input-noise levels σ_u.
    output_std, process_std : float
    input_snr_db : tuple of float
        A vehicle study's noise levels: input-measurement SNRs, dB (replace σ_u).
    output_snr_db : float
        A vehicle study's output-measurement SNR, dB.
    system : str
        Key of :data:`auvsid.parallel.systems.SYSTEMS`, or a vehicle name of
        :func:`auvsid.sim.load_vehicle` (a vehicle study, see
        :func:`auvsid.parallel.systems.run_vehicle`).
    order, horizon : int
        Model order and subspace horizon s = f = p.
    pole : float
        Pole of the coloured input filter (1 - pole q^-1)^-1.
    compute : dict
        ``[compute]`` defaults of the file (scheduler, n_workers, retries).

    Examples
    --------
    >>> st = Study(name="t", seed=1, runs=2, methods=("eiv",), n_samples=(500,),
    ...            input_std=(0.1, 0.5))
    >>> [t["run_id"] for t in st.tasks()]
    ['eiv/N500/su0.1/r0000', 'eiv/N500/su0.1/r0001', 'eiv/N500/su0.5/r0000', \
'eiv/N500/su0.5/r0001']
    >>> st.tasks()[3]["spawn_key"]
    (1, 0, 1)
    """

    name: str
    seed: int
    runs: int
    methods: tuple = ("moesp", "po-moesp", "eiv")
    n_samples: tuple = (2000, 6000, 20000, 60000)
    input_std: tuple = (0.1, 0.3, 0.5)
    output_std: float = 0.2
    process_std: float = 0.05
    system: str = "lti-6.1"
    order: int = 3
    horizon: int = 4
    pole: float = 0.7
    input_snr_db: tuple = ()
    output_snr_db: float = 30.0
    compute: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        from auvsid.parallel.systems import METHODS, SYSTEMS, VEHICLE_METHODS

        if not isinstance(self.seed, int) or isinstance(self.seed, bool) \
                or not 0 <= self.seed < 2**63:
            raise InputError(f"[study] seed must be an integer in [0, 2**63), got {self.seed!r}")
        if not isinstance(self.runs, int) or isinstance(self.runs, bool) \
                or not 1 <= self.runs < _MAX_RUNS:
            raise InputError(f"[study] runs must be an integer in [1, {_MAX_RUNS}), got "
                             f"{self.runs!r}")
        if self.system not in SYSTEMS:
            from auvsid.sim import load_vehicle

            try:
                load_vehicle(self.system)
            except (InputError, FileNotFoundError, KeyError, ValueError):
                raise InputError(f"[system] name {self.system!r}: neither a system "
                                 f"({', '.join(sorted(SYSTEMS))}) nor a vehicle") from None
            if not self.input_snr_db:
                raise InputError("[noise] input_snr_db: a vehicle study needs its input "
                                 "SNRs (dB), e.g. [40, 30, 20]")
        elif self.input_snr_db:
            raise InputError(f"[noise] input_snr_db is for vehicle studies; {self.system} "
                             "takes input_std")
        known = METHODS if not self.is_vehicle else VEHICLE_METHODS
        if not self.methods:
            raise InputError("[methods] names is empty")
        for m in self.methods:
            if m not in known:
                raise InputError(f"[methods] {m!r} is not a method; known: "
                                 f"{', '.join(sorted(known))}")
        if len(set(self.methods)) != len(self.methods):
            raise InputError("[methods] names lists a method twice")
        for n in self.n_samples:
            if not isinstance(n, int) or isinstance(n, bool) or n < 100:
                raise InputError(f"[data] n_samples must be integers >= 100, got {n!r}")
        for what, vals in (("n_samples", self.n_samples), ("input_std", self.input_std)) + (
                (("input_snr_db", self.input_snr_db),) if self.is_vehicle else ()):
            if not vals:
                raise InputError(f"[{_table(what)}] {what} is empty")
            if len(set(vals)) != len(vals):
                raise InputError(f"[{_table(what)}] {what} lists a value twice")
        for what, v in [("input_snr_db", s) for s in self.input_snr_db] + [
                ("output_snr_db", self.output_snr_db)]:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"[noise] {what} must be a finite number of dB, got {v!r}")
        for what, v in [("input_std", s) for s in self.input_std] + [
                ("output_std", self.output_std), ("process_std", self.process_std)]:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise InputError(f"[noise] {what} must be finite and >= 0, got {v!r}")
        if not (isinstance(self.pole, (int, float)) and -1 < self.pole < 1):
            raise InputError(f"[excitation] pole must be in (-1, 1), got {self.pole!r}")
        if self.order < 1 or self.horizon < 2:
            raise InputError(f"[system] order {self.order} / horizon {self.horizon}: need "
                             "order >= 1 and horizon >= 2")

    # ------------------------------------------------------------------ derived
    @property
    def is_vehicle(self) -> bool:
        """True for a vehicle study (noise levels are input SNRs)."""
        from auvsid.parallel.systems import SYSTEMS

        return self.system not in SYSTEMS

    @property
    def noise_levels(self) -> tuple:
        """The noise axis: σ_u, or a vehicle study's input SNRs (dB)."""
        return self.input_snr_db if self.is_vehicle else self.input_std

    @property
    def n_cells(self) -> int:
        """Number of cells noise level × N × method."""
        return len(self.noise_levels) * len(self.n_samples) * len(self.methods)

    def fingerprint(self) -> str:
        """sha256 of everything that defines the runs except M (so ``--runs`` may grow)."""
        d = asdict(self)
        d.pop("runs")
        d.pop("compute")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def with_runs(self, runs: int | None) -> Study:
        """The same study with M = ``runs`` (None: unchanged)."""
        if runs is None:
            return self
        d = asdict(self)
        d["runs"] = runs
        return Study(**d)

    def tasks(self) -> list[dict]:
        """One task dict per run, in (σ_u, N, method, replicate) order.

        Returns
        -------
        list of dict
            ``run_index``, ``run_id``, ``method``, ``n_samples``, ``input_std``,
            ``replicate``, ``seed`` (root entropy), ``spawn_key`` (i_σ, i_N, r) and the
            fixed parameters of the system.  Plain data: safe to pickle to any worker.
        """
        out = []
        veh = self.is_vehicle
        for i_s, su in enumerate(self.noise_levels):
            for i_n, n in enumerate(self.n_samples):
                for i_m, meth in enumerate(self.methods):
                    for r in range(self.runs):
                        level = {"input_snr_db": float(su), "input_std": None} if veh else \
                            {"input_std": float(su), "input_snr_db": None}
                        out.append({
                            # rank by the key, not by M, so that a larger --runs resumes
                            "run_index": ((i_s * len(self.n_samples) + i_n) * len(self.methods)
                                          + i_m) * _MAX_RUNS + r,
                            "run_id": f"{meth}/N{n}/{'snr' if veh else 'su'}{su:g}/r{r:04d}",
                            "method": meth, "n_samples": int(n), **level,
                            "replicate": r, "seed": self.seed, "spawn_key": (i_s, i_n, r),
                            "output_std": float(self.output_std),
                            "output_snr_db": float(self.output_snr_db),
                            "process_std": float(self.process_std), "pole": float(self.pole),
                            "order": self.order, "horizon": self.horizon,
                            "system": self.system,
                        })
        return out


def _table(key: str) -> str:
    for table, keys in _SCHEMA.items():
        if key in keys:
            return table
    return "?"


def _check(section: str, key: str, value, want):
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, want) or (want is not bool and isinstance(value, bool)):
        raise InputError(f"[{section}] {key} = {value!r}: expected a {want.__name__}")
    return value


def study_from_dict(cfg: dict, source: str = "study") -> Study:
    """Validate the parsed TOML of a study (unknown tables or keys are errors).

    Examples
    --------
    >>> study_from_dict({"study": {"name": "x", "seed": 3, "runs": 4},
    ...                  "methods": {"names": ["eiv"]}}).methods
    ('eiv',)
    """
    if "study" not in cfg:
        raise InputError(f"{source}: no [study] table (name, seed, runs)")
    unknown = sorted(set(cfg) - set(_SCHEMA))
    if unknown:
        raise InputError(f"{source}: unknown table(s) {', '.join(unknown)}; known: "
                         f"{', '.join(_SCHEMA)}")
    kw: dict = {}
    rename = {("system", "name"): "system", ("methods", "names"): "methods",
              ("excitation", "kind"): None, ("compute", "scheduler"): None,
              ("compute", "n_workers"): None, ("compute", "retries"): None}
    compute: dict = {}
    for section, keys in _SCHEMA.items():
        given = cfg.get(section, {})
        if not isinstance(given, dict):
            raise InputError(f"{source}: [{section}] must be a table")
        bad = sorted(set(given) - set(keys))
        if bad:
            raise InputError(f"{source}: [{section}] unknown key(s) {', '.join(bad)}; known: "
                             f"{', '.join(keys)}")
        for key, value in given.items():
            value = _check(section, key, value, keys[key])
            if section == "compute":
                compute[key] = value
                continue
            if (section, key) == ("excitation", "kind"):
                if value != "coloured":
                    raise InputError(f"{source}: [excitation] kind {value!r}: only "
                                     "'coloured' ((1 - pole q^-1)^-1 white) is implemented")
                continue
            name = rename.get((section, key), key)
            if isinstance(value, list):
                value = tuple(value)
            kw[name] = value
    for key in ("name", "seed", "runs"):
        if key not in kw:
            raise InputError(f"{source}: [study] {key} is missing")
    for key in ("input_std", "input_snr_db"):
        if key in kw:
            kw[key] = tuple(float(v) if isinstance(v, int) and not isinstance(v, bool)
                            else v for v in kw[key])
    return Study(**kw, compute=compute)


def load_study(path) -> Study:
    """Read and validate a study TOML file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Study

    Examples
    --------
    >>> st = load_study(example_path("eiv_consistency"))
    >>> st.methods, st.n_samples, st.input_std, st.runs
    (('moesp', 'po-moesp', 'eiv'), (2000, 6000, 20000, 60000), (0.1, 0.3, 0.5), 50)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such study file")
    try:
        with p.open("rb") as fh:
            cfg = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML ({exc})") from None
    return study_from_dict(cfg, str(p))


def example_path(name: str) -> Path:
    """Path of a shipped example study (``eiv_consistency`` or ``quick``).

    Examples
    --------
    >>> example_path("quick").name
    'quick.toml'
    """
    p = Path(__file__).parent / "examples" / f"{name}.toml"
    if not p.is_file():
        known = sorted(q.stem for q in p.parent.glob("*.toml"))
        raise InputError(f"no example study {name!r}; shipped: {', '.join(known)}")
    return p
