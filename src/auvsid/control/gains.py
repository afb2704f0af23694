"""Autopilot and guidance gains per vehicle parameter set, stored as TOML next to this module.

Each file ``gains/<vehicle name>.toml`` holds the speed, heading, depth and guidance gains and
the plan limits (turning radius) of one parameter set, each number with its provenance.

>>> from auvsid.control.gains import load_gains
>>> g = load_gains("remus100-fossen")
>>> g.heading.K_nomoto, g.depth.Kp_theta
(0.25, 5.0)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from auvsid._validation import InputError

__all__ = [
    "SpeedGains",
    "HeadingGains",
    "DepthGains",
    "GuidanceGains",
    "PlanLimits",
    "AutopilotGains",
    "load_gains",
    "available_gains",
]

GAINS_DIR = Path(__file__).with_name("gains")


@dataclass(frozen=True)
class SpeedGains:
    """Propeller-speed loop: cruise rpm, speed-to-rpm feed-forward, PI gains."""

    rpm: float
    rpm_per_mps: float
    Kp: float
    Ki: float


@dataclass(frozen=True)
class HeadingGains:
    """Heading loop: integral SMC (Fossen 2021 eq. 16.479) or PID, and the reference model."""

    law: str
    K_nomoto: float
    T_nomoto: float
    lam: float
    K_d: float
    K_sigma: float
    phi_b: float
    Kp: float
    Ki: float
    Kd: float
    ref_wn: float
    ref_zeta: float
    r_max_deg: float


@dataclass(frozen=True)
class DepthGains:
    """Depth by successive loops: set-point filter, depth->pitch PI, pitch->stern-plane PID."""

    ref_wn: float
    Kp_z: float
    T_z: float
    Kp_theta: float
    Kd_theta: float
    Ki_theta: float
    K_w: float
    theta_max_deg: float


@dataclass(frozen=True)
class GuidanceGains:
    """Path following: law ("los", "ilos", "alos"), look-ahead, integral/adaptive gains, and
    the heading reference-model frequency used while following a path (``ref_wn``)."""

    law: str
    delta: float
    kappa: float
    gamma: float
    acceptance_radius: float
    ref_wn: float


@dataclass(frozen=True)
class PlanLimits:
    """Limits the plan check uses beyond the vehicle's own (turning radius at full rudder)."""

    turning_radius_m: float


@dataclass(frozen=True)
class AutopilotGains:
    """All gains of one vehicle parameter set, as read from its TOML file."""

    vehicle: str
    speed: SpeedGains
    heading: HeadingGains
    depth: DepthGains
    guidance: GuidanceGains
    plan: PlanLimits
    source: str = ""


_SECTIONS = {
    "speed": SpeedGains,
    "heading": HeadingGains,
    "depth": DepthGains,
    "guidance": GuidanceGains,
    "plan": PlanLimits,
}


def available_gains() -> list[str]:
    """Names of the vehicle parameter sets that ship gains."""
    return sorted(p.stem for p in GAINS_DIR.glob("*.toml"))


def _section(cls, name: str, table: dict, src: str):
    if not isinstance(table, dict):
        raise InputError(f"gains file {src}: section [{name}] is missing")
    kwargs = {}
    for f in fields(cls):
        if f.name not in table:
            raise InputError(f"gains file {src}: [{name}] lacks '{f.name}'")
        v = table[f.name]
        if f.type == "str":
            kwargs[f.name] = str(v)
            continue
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise InputError(f"gains file {src}: [{name}] {f.name} must be a number") from None
        if not math.isfinite(v) or v < 0:
            raise InputError(f"gains file {src}: [{name}] {f.name} must be finite and >= 0")
        kwargs[f.name] = v
    return cls(**kwargs)


def load_gains(vehicle) -> AutopilotGains:
    """Load the gains of a vehicle parameter set.

    Parameters
    ----------
    vehicle : str, path or vehicle object
        A parameter-set name (``"remus100-fossen"``, ``"remus100-prestero"``), a path to a
        gains TOML file, or any object with a ``name`` attribute (``auvsid.sim`` vehicles).

    Returns
    -------
    AutopilotGains

    Examples
    --------
    >>> load_gains("remus100-prestero").speed.rpm
    1500.0
    """
    name = getattr(vehicle, "name", vehicle)
    path = Path(str(name))
    if path.suffix != ".toml":
        path = GAINS_DIR / f"{name}.toml"
    if not path.is_file():
        raise InputError(
            f"no autopilot gains for vehicle {name!r}; available: {', '.join(available_gains())}"
        )
    with path.open("rb") as fh:
        try:
            raw = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"gains file {path}: {exc}") from None
    src = str(path)
    parts = {k: _section(cls, k, raw.get(k), src) for k, cls in _SECTIONS.items()}
    if parts["heading"].law not in ("ismc", "pid"):
        raise InputError(f"gains file {src}: heading law must be 'ismc' or 'pid'")
    if parts["guidance"].law not in ("los", "ilos", "alos"):
        raise InputError(f"gains file {src}: guidance law must be 'los', 'ilos' or 'alos'")
    for sec, key in (("heading", "K_nomoto"), ("heading", "phi_b"), ("depth", "T_z"),
                     ("guidance", "delta"), ("guidance", "ref_wn")):
        if getattr(parts[sec], key) <= 0:
            raise InputError(f"gains file {src}: [{sec}] {key} must be > 0")
    return AutopilotGains(vehicle=str(raw.get("vehicle", name)), source=src, **parts)
