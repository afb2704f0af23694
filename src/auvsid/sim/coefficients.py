"""A vehicle's coefficients by name: read, change (through the loader) and write them back.

Every numeric coefficient of a vehicle file has a *dotted name*, its TOML path, with list
entries as ``[i]`` (0-based) and the entries of the ``[[actuators]]`` list by their ``name``:

``"damping.linear[4]"``, ``"added_mass.diagonal[1]"``, ``"added_mass.Y_vdot"``,
``"hydrodynamics.N_r|r|"``, ``"lift_drag.C_d"``, ``"cross_flow.C_d2D"``,
``"rigid_body.r_g[2]"``, ``"actuators.delta_r.C_L_delta"``,
``"actuators.delta_r.time_constant_s"``, ``"actuators.n.map.K_T0"``,
``"actuators.delta_r.coefficients.Y"``, ``"actuators.t1.map.thrust_N[3]"``.

:func:`with_coefficients` changes numbers in a copy of the file's parsed dictionary
(:attr:`auvsid.sim.Vehicle.source_dict`) and builds the vehicle again through the loader, so
every derived kernel entry (M, M^-1, the fins' force and moment per q delta, the shaft
map's constants, ...) follows, and a value the loader refuses is refused with the loader's
message. :func:`write_vehicle_toml` writes a vehicle file that :func:`auvsid.sim.load_vehicle`
reads back to the same kernel parameters bit for bit, with the sigma and the provenance of
calibrated numbers in a ``[calibration]`` section (``docs/theory/vehicle-export.md``).

Numbers of a file that are *not* coefficients, and why (asking for one names the reason):

* ``[vehicle]``: the name, description and source (and an MMG ship's ``model`` and
  ``scale``): labels, not physics.
* ``[hull]``: the box the actuators must lie in (a check of the file, no term of the model).
  For an MMG ship ``hull.length``, ``hull.breadth`` and ``hull.draft`` are the reference
  dimensions every non-dimensional coefficient is scaled with; changing one rescales all
  of them, so they are not free coefficients.
* ``[limits]``, an actuator's ``limit``, ``limit_deg`` and ``neutral``, the legacy
  ``actuators.n_max_rpm`` / ``delta_r_max_deg`` / ``delta_s_max_deg``, an MMG rudder's
  ``limit_deg`` and ``rate_deg_s``: operating limits set by the vehicle's hardware and
  autopilot, not estimated from its motion.
* ``[conventions] rudder_sign`` and a fin's ``native_sign``: signs (+1 or -1) of the source's
  convention.
* an actuator's ``direction`` and ``axis``: unit vectors the loader checks for unit norm;
  changing one component alone would break it.
* ``added_mass.coriolis_zero`` and ``cross_flow.n_intervals``: integers of the model's
  structure (which C_A entries vanish, how many strips).
* ``[calibration]``: the sigma and provenance themselves.

A table map's breakpoints ``actuators.NAME.map.command[i]`` are coefficients beside the
thrusts ``map.thrust_N[i]`` at them (the edges of a thruster's dead zone are two of them);
the loader refuses a grid that is not strictly increasing, which a calibration meets as a
refused step.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import numbers
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from auvsid._validation import InputError
from auvsid.sim.params import _thaw

__all__ = [
    "check_calibration",
    "coefficient_names",
    "coefficient_values",
    "source_data",
    "with_coefficients",
    "write_vehicle_toml",
]

_LIMIT = "an operating limit (hardware and autopilot), not a coefficient estimated from motion"
_SIGN = "a sign (+1 or -1) of the source's convention, not a coefficient"
_UNIT = "a unit vector the loader checks for unit norm: one component cannot change alone"
#: excluded paths of a 6-DOF vehicle file; "*" is any actuator of the list
_EXCLUDED_6DOF = {
    ("vehicle",): "a label of the file (name, description, source), not physics",
    ("conventions",): _SIGN,
    ("hull",): "the box the actuators must lie in: a check of the file, no term of the model",
    ("limits",): _LIMIT,
    ("calibration",): "the calibration record (sigma, provenance), not a coefficient",
    ("added_mass", "coriolis_zero"): "integers of the model's structure (the C_A entries set "
                                     "to zero)",
    ("cross_flow", "n_intervals"): "an integer of the model's structure (the number of strips)",
    ("actuators", "*", "limit"): _LIMIT,
    ("actuators", "*", "limit_deg"): _LIMIT,
    ("actuators", "*", "neutral"): _LIMIT,
    ("actuators", "*", "direction"): _UNIT,
    ("actuators", "*", "axis"): _UNIT,
    ("actuators", "*", "native_sign"): _SIGN,
    # the earlier fixed format: [actuators] is a table of limits and lags
    ("actuators", "n_max_rpm"): _LIMIT,
    ("actuators", "delta_r_max_deg"): _LIMIT,
    ("actuators", "delta_s_max_deg"): _LIMIT,
}
_EXCLUDED_MMG = {
    ("vehicle",): "a label of the file (name, model, scale), not physics",
    ("calibration",): "the calibration record (sigma, provenance), not a coefficient",
    ("hull", "length"): "a reference dimension of every non-dimensional coefficient",
    ("hull", "breadth"): "a reference dimension of the ship",
    ("hull", "draft"): "a reference dimension of every non-dimensional coefficient",
    ("rudder", "limit_deg"): _LIMIT,
    ("rudder", "rate_deg_s"): _LIMIT,
}
_CAL_KEYS = ("sigma", "provenance", "note")
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


# --------------------------------------------------------------------------- source dict


def _is_mmg(vehicle) -> bool:
    from auvsid.sim.mmg import MMGShip

    return isinstance(vehicle, MMGShip)


def source_data(vehicle) -> dict:
    """A mutable deep copy of the parsed vehicle file a vehicle was built from.

    Parameters
    ----------
    vehicle : Vehicle or MMGShip

    Returns
    -------
    dict
        Tables as dicts, arrays as lists; changing it does not change the vehicle.
    """
    if _is_mmg(vehicle):
        return copy.deepcopy(dict(vehicle.coefficients))
    return _thaw(_source(vehicle))


def _source(vehicle) -> Mapping:
    """The read-only source dict of a 6-DOF vehicle (checked)."""
    from auvsid.sim.params import Vehicle

    if not isinstance(vehicle, Vehicle):
        raise InputError(f"expected a Vehicle (auvsid.sim.load_vehicle) or an MMG ship, got "
                         f"{type(vehicle).__name__}")
    if not vehicle.source_dict:
        raise InputError(f"vehicle {vehicle.name!r} carries no source dictionary (build it "
                         "with auvsid.sim.load_vehicle)")
    return vehicle.source_dict


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _walk(data: Mapping, excluded: dict) -> tuple[dict, dict]:
    """Every coefficient of a parsed file: ``{name: access path}`` in file order, and the
    excluded numeric names with their reason ``{name: reason}``."""
    names: dict[str, tuple] = {}
    skipped: dict[str, str] = {}

    def reason(pattern: tuple) -> str | None:
        for n in range(1, len(pattern) + 1):
            why = excluded.get(pattern[:n])
            if why is not None:
                return why
        return None

    def visit(node, name: str, access: tuple, pattern: tuple) -> None:
        why = reason(pattern)
        if isinstance(node, Mapping):
            for k, v in node.items():
                visit(v, f"{name}.{k}" if name else str(k), (*access, k), (*pattern, k))
        elif isinstance(node, list | tuple) and node and all(isinstance(x, Mapping)
                                                             for x in node):
            for i, entry in enumerate(node):  # an array of tables: entries by their name
                label = entry.get("name")
                label = label if isinstance(label, str) else str(i)
                visit(entry, f"{name}.{label}", (*access, i), (*pattern, "*"))
        elif isinstance(node, list | tuple):
            for i, x in enumerate(node):
                if _is_number(x) and not why:
                    names[f"{name}[{i}]"] = (*access, i)
                elif _is_number(x) or (isinstance(x, list | tuple) and why):
                    skipped[f"{name}[{i}]"] = why
        elif _is_number(node):
            if why:
                skipped[name] = why
            else:
                names[name] = access

    visit(data, "", (), ())
    return names, skipped


def _index(data: Mapping) -> tuple[dict, dict]:
    mmg = isinstance(data.get("vehicle"), Mapping) and data["vehicle"].get("model") == "mmg3"
    return _walk(data, _EXCLUDED_MMG if mmg else _EXCLUDED_6DOF)


_INDEX_CACHE: dict[int, tuple] = {}


def _index_of(vehicle) -> tuple[dict, dict]:
    """:func:`_index` of a vehicle's file, cached on its read-only source dict (every
    vehicle :func:`with_coefficients` builds from one prior shares the prior's names)."""
    if _is_mmg(vehicle):  # its dict is the loader's own, mutable: not cached
        return _index(vehicle.coefficients)
    src = _source(vehicle)
    hit = _INDEX_CACHE.get(id(src))
    if hit is not None and hit[0] is src:
        return hit[1]
    res = _index(src)
    if len(_INDEX_CACHE) >= 64:
        _INDEX_CACHE.clear()
    _INDEX_CACHE[id(src)] = (src, res)
    return res


def _unknown(name, names: dict, skipped: dict, what: str = "coefficient") -> InputError:
    if not isinstance(name, str):
        return InputError(f"{what} name must be a string, got {name!r}")
    if name in skipped:
        return InputError(f"{name!r} is not a {what}: {skipped[name]}")
    close = difflib.get_close_matches(name, list(names), n=3, cutoff=0.6)
    hint = f"; close matches: {', '.join(close)}" if close else ""
    return InputError(f"unknown {what} {name!r}{hint} (coefficient_names(vehicle) lists them)")


def _get(data, access: tuple):
    for k in access:
        data = data[k]
    return data


# --------------------------------------------------------------------------- public API


def coefficient_names(vehicle) -> list[str]:
    """Every numeric coefficient of the vehicle's file, by dotted name, in file order.

    Parameters
    ----------
    vehicle : Vehicle or MMGShip

    Returns
    -------
    list of str
        ``["environment.rho", ..., "damping.linear[4]", ..., "actuators.n.map.K_T0", ...]``;
        the numbers that are not coefficients are listed in the module docstring.

    Examples
    --------
    >>> from auvsid.sim import load_vehicle, coefficient_names
    >>> names = coefficient_names(load_vehicle("remus100-fossen"))
    >>> "actuators.delta_r.C_L_delta" in names, "hull.length" in names
    (True, False)
    """
    return list(_index_of(vehicle)[0])


def coefficient_values(vehicle, names: Iterable[str]) -> np.ndarray:
    """The values of the named coefficients, as written in the vehicle's file.

    Parameters
    ----------
    vehicle : Vehicle or MMGShip
    names : iterable of str
        Dotted names (:func:`coefficient_names`).

    Returns
    -------
    ndarray (len(names),)

    Raises
    ------
    InputError
        An unknown name (named, with its close matches) or a number that is not a
        coefficient (with the reason).
    """
    if isinstance(names, str):
        names = [names]
    data = source_data(vehicle)
    index, skipped = _index_of(vehicle)
    out = []
    for nm in names:
        if nm not in index:
            raise _unknown(nm, index, skipped)
        out.append(float(_get(data, index[nm])))
    return np.array(out, dtype=float)


def _as_value(name: str, value) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"with_coefficients: {name!r} must be a real number, got {value!r}")
    return float(value)


def _rebuild(vehicle, data: dict, path: str):
    if _is_mmg(vehicle):
        from auvsid.sim.mmg import _build as build_mmg

        return build_mmg(data, path)
    from auvsid.sim.params import _build

    return _build(data, path)


def with_coefficients(vehicle, mapping: Mapping[str, float]):
    """The vehicle with some coefficients changed, rebuilt through the loader.

    Parameters
    ----------
    vehicle : Vehicle or MMGShip
    mapping : Mapping[str, float]
        New values by dotted name (:func:`coefficient_names`).

    Returns
    -------
    Vehicle or MMGShip
        Built by the loader from a copy of the vehicle's file with those values, so every
        derived kernel entry follows (M, M^-1, a fin's force per q delta, ...). Entries of
        its ``[calibration]`` section for a changed name are dropped (they describe the old
        value). Its ``path`` is the original's.

    Raises
    ------
    InputError
        An unknown name (named, with its close matches), a number that is not a coefficient
        (with the reason), a value that is not a real number, or a value the loader refuses
        (the loader's message: a negative mass, a mass matrix that is not positive
        definite, ...).

    Examples
    --------
    >>> from auvsid.sim import load_vehicle, with_coefficients
    >>> veh = load_vehicle("remus100-fossen")
    >>> slow = with_coefficients(veh, {"actuators.delta_r.time_constant_s": 0.2})
    >>> slow.time_constants
    (1.0, 0.2, 0.1)
    """
    if not isinstance(mapping, Mapping):
        raise InputError(f"with_coefficients: expected a mapping {{name: value}}, got "
                         f"{type(mapping).__name__}")
    data = source_data(vehicle)
    index, skipped = _index_of(vehicle)
    for nm, value in mapping.items():
        if nm not in index:
            raise _unknown(nm, index, skipped)
        *head, last = index[nm]
        _get(data, tuple(head))[last] = _as_value(nm, value)
    cal = data.get("calibration")
    if mapping and isinstance(cal, dict):
        for sec in ("sigma", "provenance"):
            if isinstance(cal.get(sec), dict):
                for nm in mapping:
                    cal[sec].pop(nm, None)
                if not cal[sec]:
                    del cal[sec]
        if not cal:
            del data["calibration"]
    return _rebuild(vehicle, data, vehicle.path)


def check_calibration(data: Mapping, where: str) -> None:
    """Check the ``[calibration]`` section of a parsed vehicle file (the loaders call this).

    ``sigma`` is a table of standard deviations (finite, >= 0, in the coefficient's unit) and
    ``provenance`` a table of strings, both keyed by coefficient name; ``note`` a string.

    Raises
    ------
    InputError
        Not a table, an unknown key, a sigma that is not a finite number >= 0, a provenance
        that is not a string, or a name that is not a coefficient of the file.
    """
    cal = data["calibration"]
    head = f"vehicle {where!r}: [calibration]"
    if not isinstance(cal, Mapping):
        raise InputError(f"{head} must be a table")
    for k in cal:
        if k not in _CAL_KEYS:
            raise InputError(f"{head}: unknown key {k!r} (expected {', '.join(_CAL_KEYS)})")
    if "note" in cal and not isinstance(cal["note"], str):
        raise InputError(f"{head}: 'note' must be a string, got {cal['note']!r}")
    index, skipped = _index(data)
    for sec in ("sigma", "provenance"):
        tab = cal.get(sec, {})
        if not isinstance(tab, Mapping):
            raise InputError(f"{head}: '{sec}' must be a table {{coefficient name = value}}")
        for nm, v in tab.items():
            if nm not in index:
                raise InputError(f"{head}.{sec}: {_unknown(nm, index, skipped)}")
            if sec == "sigma" and (not _is_number(v) or not math.isfinite(v) or v < 0):
                raise InputError(f"{head}.sigma: {nm!r} must be a finite number >= 0, got {v!r}")
            if sec == "provenance" and not isinstance(v, str):
                raise InputError(f"{head}.provenance: {nm!r} must be a string, got {v!r}")


# --------------------------------------------------------------------------- TOML writer


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest repr: parses back to the same double (inf, nan are TOML)
    if isinstance(v, str):
        return json.dumps(v)  # JSON's escapes are TOML basic-string escapes
    if isinstance(v, list | tuple):
        items = [_value(x) for x in v]
        if len(items) <= 8:
            return "[" + ", ".join(items) + "]"
        rows = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
        return "[\n    " + ",\n    ".join(rows) + ",\n]"
    raise InputError(f"write_vehicle_toml: cannot write {v!r} ({type(v).__name__}) as TOML")


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(d: dict, path: tuple, label: str, sigma: Mapping, out: list[str]) -> None:
    """Key-values of the table ``d`` (at TOML ``path``; coefficient names start ``label``),
    then its sub-tables and arrays of tables."""
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_array(v):
            continue
        name = f"{label}.{k}" if label else k
        line = f"{_key(k)} = {_value(v)}"
        if isinstance(v, list):
            marks = [f"[{i}] {sigma[f'{name}[{i}]']!r}" for i in range(len(v))
                     if f"{name}[{i}]" in sigma]
            if marks:
                line += "  # sigma: " + ", ".join(marks)
        elif name in sigma:
            line += f"  # sigma {sigma[name]!r}"
        out.append(line)
    for k, v in d.items():
        name = f"{label}.{k}" if label else k
        if isinstance(v, dict):
            out.append("")
            out.append("[" + ".".join(_key(x) for x in (*path, k)) + "]")
            _emit(v, (*path, k), name, sigma, out)
        elif _is_table_array(v):
            for i, entry in enumerate(v):
                lab = entry.get("name") if isinstance(entry.get("name"), str) else str(i)
                out.append("")
                out.append("[[" + ".".join(_key(x) for x in (*path, k)) + "]]")
                _emit(entry, (*path, k), f"{name}.{lab}", sigma, out)


def _dumps(data: dict, header: list[str]) -> str:
    cal = data.get("calibration", {})
    sigma = cal.get("sigma", {}) if isinstance(cal, dict) else {}
    out = [f"# {line}" if line else "#" for line in header]
    _emit(data, (), "", sigma, out)
    return "\n".join(out).lstrip("\n") + "\n"


def _name_map(vehicle, arg, what: str, index: dict, skipped: dict) -> dict:
    if arg is None:
        return {}
    if not isinstance(arg, Mapping):
        raise InputError(f"write_vehicle_toml: {what} must be a mapping {{coefficient name: "
                         f"value}}, got {type(arg).__name__}")
    out = {}
    for nm, v in arg.items():
        if nm not in index:
            raise InputError(f"write_vehicle_toml: {what}: {_unknown(nm, index, skipped)}")
        if what == "sigma":
            if isinstance(v, np.ndarray) and v.ndim == 0:
                v = v.item()
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (
                    math.isfinite(float(v)) and float(v) >= 0):
                raise InputError(f"write_vehicle_toml: sigma of {nm!r} must be a finite "
                                 f"number >= 0, got {v!r}")
            out[nm] = float(v)
        else:
            if not isinstance(v, str):
                raise InputError(f"write_vehicle_toml: provenance of {nm!r} must be a string, "
                                 f"got {v!r}")
            out[nm] = v
    return out


def write_vehicle_toml(vehicle, path, *, sigma: Mapping[str, float] | None = None,
                       provenance: Mapping[str, str] | None = None, name: str | None = None,
                       overwrite: bool = False, note: str | None = None) -> Path:
    """Write a vehicle as a TOML vehicle file that the loader reads back bit for bit.

    Parameters
    ----------
    vehicle : Vehicle or MMGShip
    path : str or Path
        The file to write (``.toml``).
    sigma : Mapping[str, float], optional
        Standard deviation of coefficients by dotted name (the coefficient's unit).
    provenance : Mapping[str, str], optional
        Where each number comes from, by dotted name.
    name : str, optional
        A new ``[vehicle] name`` (the name recorded in logs).
    overwrite : bool
        Replace an existing file (refused otherwise).
    note : str, optional
        A free-text ``[calibration] note`` (method, logs, date).

    Returns
    -------
    Path
        The file written. ``load_vehicle(path).params`` equals ``vehicle.params`` bitwise
        (checked after writing; an MMG ship is read back by ``load_mmg``).

    Notes
    -----
    Given ``sigma``, ``provenance`` or ``note``, the file's ``[calibration]`` section holds
    them (replacing the vehicle's own); else the vehicle's section, if any, is kept. A
    sigma is also written as a comment on its coefficient's line. The source file's
    comments are not carried (the header names the file they are in).

    Raises
    ------
    InputError
        The file exists (without ``overwrite``), the suffix is not ``.toml``, a name in
        ``sigma`` or ``provenance`` is not a coefficient, a sigma is not a finite number
        >= 0, or the new name is refused by the loader. Nothing is written then.
    """
    path = Path(path)
    if path.suffix != ".toml":
        raise InputError(f"write_vehicle_toml: {str(path)!r} must end in .toml (load_vehicle "
                         "reads a path by that suffix)")
    if path.exists() and not overwrite:
        raise InputError(f"write_vehicle_toml: {str(path)!r} exists (pass overwrite=True to "
                         "replace it)")
    data = source_data(vehicle)
    index, skipped = _index(data)
    sig = _name_map(vehicle, sigma, "sigma", index, skipped)
    prov = _name_map(vehicle, provenance, "provenance", index, skipped)
    if note is not None and not isinstance(note, str):
        raise InputError(f"write_vehicle_toml: note must be a string, got {note!r}")
    if sigma is not None or provenance is not None or note is not None:
        cal: dict[str, Any] = {}
        if note is not None:
            cal["note"] = note
        if sig:
            cal["sigma"] = sig
        if prov:
            cal["provenance"] = prov
        data.pop("calibration", None)
        if cal:
            data["calibration"] = cal
    if name is not None:
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"write_vehicle_toml: name must be a non-empty string, got {name!r}")
        data["vehicle"]["name"] = name
    rebuilt = _rebuild(vehicle, data, str(path))  # the loader's checks, before writing
    header = [
        f"{rebuilt.name}: written by auvsid.sim.coefficients.write_vehicle_toml",
        f"from the vehicle loaded from {vehicle.path}",
        "(where each original number comes from is told by that file's comments).",
        "Coefficient names and the [calibration] section: docs/theory/vehicle-export.md.",
        "",
    ]
    path.write_text(_dumps(data, header), encoding="utf-8")
    if _is_mmg(vehicle):
        from auvsid.sim.mmg import load_mmg as load
    else:
        from auvsid.sim.params import load_vehicle as load
    back = load(path)
    if back.params.shape != vehicle.params.shape or not np.array_equal(
            back.params.view(np.uint64), np.asarray(vehicle.params).view(np.uint64)):
        path.unlink()
        raise InputError(f"write_vehicle_toml: {str(path)!r} did not read back to the same "
                         "parameters; nothing written")
    return path
