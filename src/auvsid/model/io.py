"""Model files: versioned JSON, the model-type registry, ``load_model``.

Every model writes a plain-JSON dict led by a header
``{"format_version": FORMAT_VERSION, "type": <class name>, "library_version": ...}``.

Format history (every version still loads):

- 1 (release 0.1.0): the same layout with the version under ``"schema_version"``;
- 2: the version under ``"format_version"``.

:func:`load_model` and :func:`model_from_dict` dispatch on ``type`` through the registry
(:func:`register_model_type`); types whose module registers them on import are imported on
demand, so a file loads without a prior import.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

from auvsid._validation import InputError

__all__ = [
    "FORMAT_VERSION",
    "SCHEMA_VERSION",
    "check_header",
    "header",
    "load_model",
    "model_from_dict",
    "model_types",
    "register_model_type",
    "save_model",
]

#: Version of the JSON layout written by ``to_dict`` (see the module docstring).
FORMAT_VERSION = 2
#: Former name of :data:`FORMAT_VERSION` (release 0.1.0).
SCHEMA_VERSION = FORMAT_VERSION

#: JSON ``type`` -> class of every registered model type (see :func:`register_model_type`)
_MODEL_TYPES: dict[str, type] = {}
#: types whose module registers them on import (so a file loads without importing it first)
_LAZY_TYPES = {"AUVLiftedModel": "auvsid.auv.model", "NARXModel": "auvsid.model.narx",
               "PolynomialModel": "auvsid.model.polynomial", "PNLSSModel": "auvsid.model.pnlss"}


def header(type_name: str) -> dict:
    """The leading keys of every model description (format version, type, library)."""
    from auvsid import __version__

    return {"format_version": FORMAT_VERSION, "type": type_name,
            "library_version": __version__}


def check_header(d, type_name: str) -> dict:
    """Check ``d`` describes a ``type_name`` of a known format; return it in the current one.

    Examples
    --------
    >>> check_header({"type": "M", "schema_version": 1, "A": 1}, "M")["format_version"]
    2
    """
    if not isinstance(d, dict) or d.get("type") != type_name:
        raise InputError(f"not a {type_name} description (type "
                         f"{d.get('type') if isinstance(d, dict) else None!r})")
    if "format_version" in d:
        ver = d["format_version"]
    else:
        ver = d.get("schema_version")  # release 0.1.0 wrote format 1 under this key
        if ver != 1:
            raise InputError(f"unsupported schema_version {ver!r} (files without "
                             "format_version are format 1)")
    if isinstance(ver, bool) or not isinstance(ver, int) or not 1 <= ver <= FORMAT_VERSION:
        raise InputError(f"unsupported format_version {ver!r} (this library reads "
                         f"1..{FORMAT_VERSION})")
    out = {k: v for k, v in d.items() if k != "schema_version"}
    out["format_version"] = FORMAT_VERSION  # 1 -> 2: only the key of the version changed
    return out


def register_model_type(name: str, cls: type) -> type:
    """Register a model class under its JSON ``type``; returns ``cls``.

    The class must provide ``to_dict()`` and the classmethod ``from_dict(d)``;
    :func:`load_model` and :func:`model_from_dict` then restore files of that type.
    """
    if not (isinstance(cls, type) and callable(getattr(cls, "from_dict", None))
            and callable(getattr(cls, "to_dict", None))):
        raise InputError(f"{cls!r} is not a model class (needs to_dict and from_dict)")
    _MODEL_TYPES[str(name)] = cls
    return cls


def model_types() -> dict[str, type]:
    """The registered model types (``type`` field -> class), ``HammersteinModel`` included."""
    from auvsid.model.hammerstein import HammersteinModel

    return {"HammersteinModel": HammersteinModel, **_MODEL_TYPES}


def model_from_dict(d):
    """Rebuild any registered model type from its ``to_dict`` description.

    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> type(model_from_dict(m.to_dict())).__name__
    'HammersteinModel'
    """
    if not isinstance(d, dict) or "type" not in d:
        raise InputError("not a model description (missing type)")
    kind = d["type"]
    if kind not in model_types() and kind in _LAZY_TYPES:
        importlib.import_module(_LAZY_TYPES[kind])
    cls = model_types().get(kind)
    if cls is None:
        raise InputError(f"unknown model type {kind!r}; known: {sorted(model_types())}")
    return cls.from_dict(d)


def save_model(model, path) -> Path:
    """Write ``model.to_dict()`` as JSON (no NaN literals) to ``path``; returns the path."""
    p = Path(path)
    p.write_text(json.dumps(model.to_dict(), indent=1, allow_nan=False))
    return p


def load_model(path):
    """Read a model written by ``model.save`` (any format version, any registered type).

    Examples
    --------
    >>> import tempfile, os, numpy as np
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    >>> p = os.path.join(tempfile.mkdtemp(), "m.json"); m.save(p)
    >>> load_model(p).A.tolist()
    [[0.5]]
    """
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"no model file at {p}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{p} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return model_from_dict(d)
