"""Conversion of NumPy-bearing values to plain JSON types: the one helper every writer uses.

JSON has no NaN or infinity and no arrays; each writer states what a non-finite float
becomes (``nonfinite``) and what happens to a value of any other type (``unknown``).
Nothing here imports from the rest of :mod:`auvsid`.
"""

from __future__ import annotations

import math
from pathlib import PurePath

import numpy as np

__all__ = ["NONFINITE", "UNKNOWN", "jsonable"]

#: what a non-finite float becomes: "string" -> "nan"/"inf"/"-inf", "null" -> None,
#: "keep" -> the float itself (for ``json.dumps(default=...)`` hooks that keep NaN literals)
NONFINITE = ("string", "null", "keep")
#: what a value of another type becomes: "raise" -> TypeError, "str" -> str(value),
#: "keep" -> the value itself
UNKNOWN = ("raise", "str", "keep")


def jsonable(obj, *, nonfinite: str = "string", unknown: str = "raise", where: str = "value"):
    """``obj`` with numpy scalars/arrays, tuples and paths turned into plain JSON types.

    Parameters
    ----------
    obj : object
        None, bool, int, float, str, numpy scalar or array, path, or dicts/lists/tuples of
        those (dict keys become strings).
    nonfinite : {"string", "null", "keep"}
        What a NaN or infinite float becomes (see :data:`NONFINITE`).
    unknown : {"raise", "str", "keep"}
        What a value of any other type becomes (see :data:`UNKNOWN`).
    where : str
        Name of the value in the error message.

    Returns
    -------
    object
        Built from dict, list, str, int, float, bool and None only (floats finite unless
        ``nonfinite="keep"``).

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"a": np.arange(2), "b": np.float64("nan"), 3: (1.5, None)})
    {'a': [0, 1], 'b': 'nan', '3': [1.5, None]}
    >>> jsonable([np.inf], nonfinite="null")
    [None]
    """
    if nonfinite not in NONFINITE:
        raise ValueError(f"nonfinite must be one of {NONFINITE}, got {nonfinite!r}")
    if unknown not in UNKNOWN:
        raise ValueError(f"unknown must be one of {UNKNOWN}, got {unknown!r}")
    return _convert(obj, nonfinite, unknown, where)


def _convert(obj, nonfinite, unknown, where):
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isfinite(v) or nonfinite == "keep":
            return v
        return str(v) if nonfinite == "string" else None
    if isinstance(obj, np.generic):
        return _convert(obj.item(), nonfinite, unknown, where)
    if isinstance(obj, np.ndarray):
        return _convert(obj.tolist(), nonfinite, unknown, where)
    if isinstance(obj, dict):
        return {str(k): _convert(v, nonfinite, unknown, where) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_convert(v, nonfinite, unknown, where) for v in obj]
    if isinstance(obj, PurePath):
        return str(obj)
    if unknown == "raise":
        raise TypeError(f"{where} must hold only JSON types (numbers, strings, lists, dicts), "
                        f"got {type(obj).__name__}")
    return str(obj) if unknown == "str" else obj
