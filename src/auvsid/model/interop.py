"""Exports of a model's linear part to SciPy, python-control and MATLAB.

The linear part of every model of the package is x(k+1) = A x + M e, y = C x + N e on the
lifted signal e(k) (names in ``model.lifted_names``). For a model with static
nonlinearities that drops the nonlinearities and the feedback loop, and a warning says so;
``linearize_at=u0`` exports instead the small-signal model in the physical inputs around the
equilibrium for u0 (models that provide ``linearize``).
"""

from __future__ import annotations

import json
import warnings

import numpy as np

from auvsid._validation import InputError

__all__ = ["to_control", "to_mat", "to_scipy"]


def _linearized(model, u0):
    lin = getattr(model, "linearize", None)
    if lin is None:
        raise InputError(f"{type(model).__name__} has no linearisation: export its linear "
                         "part (linearize_at=None) instead")
    return lin(u0)


def _own_export(model, linearize_at) -> bool:
    """An input-output model (no lifted A, M, C, N: :class:`auvsid.model.PolynomialModel`)
    exports its own state-space realisation; it is linear, so there is nothing to linearise."""
    if not hasattr(model, "state_space"):
        return False
    if linearize_at is not None:
        raise InputError(f"{type(model).__name__} is linear: export it without linearize_at")
    return True


def _warn_linear_part(model, what):
    if not model.is_linear:
        warnings.warn(
            f"{what}: exporting the linear part only; its inputs are the lifted signals "
            "e(k) (names in lifted_names), the static nonlinearities and the feedback loop "
            "are not part of the exported system",
            UserWarning,
            stacklevel=4,
        )


def to_scipy(model, linearize_at=None):
    """Linear part as ``scipy.signal.StateSpace(A, M, C, N, dt=dt)`` (inputs: e(k)).

    Examples
    --------
    >>> from auvsid.model import HammersteinModel
    >>> m = HammersteinModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)
    >>> to_scipy(m).dt
    0.1
    """
    from scipy import signal

    if _own_export(model, linearize_at):
        return model.to_scipy()
    if linearize_at is not None:
        return signal.StateSpace(*_linearized(model, linearize_at), dt=model.dt)
    _warn_linear_part(model, "to_scipy")
    return signal.StateSpace(model.A, model.M, model.C, model.N, dt=model.dt)


def to_control(model, linearize_at=None):
    """Linear part as a python-control ``StateSpace`` with named signals (discrete, dt).

    python-control is optional (``pip install control``) and never stored in the model.
    """
    if _own_export(model, linearize_at):
        return model.to_control()
    try:
        import control
    except ImportError:
        raise ImportError("to_control() needs python-control: pip install control") from None
    states = [f"x{i}" for i in range(model.n_states)]
    if linearize_at is not None:
        return control.ss(*_linearized(model, linearize_at), model.dt,
                          inputs=list(model.u_names), outputs=list(model.y_names),
                          states=states)
    _warn_linear_part(model, "to_control")
    return control.ss(model.A, model.M, model.C, model.N, model.dt,
                      inputs=list(model.lifted_names), outputs=list(model.y_names),
                      states=states)


def _mat_clean(v):
    if v is None:
        return np.zeros((0, 0))
    if isinstance(v, dict):
        return {k: _mat_clean(x) for k, x in v.items()}
    if isinstance(v, list) and v and all(isinstance(s, str) for s in v):
        return np.array(v, dtype=object)
    if isinstance(v, bool):
        return int(v)
    return v


def to_mat(model, path):
    """MATLAB v5 file: A, B (= M), C, D (= N), Ts, InputName, OutputName, bases, JSON.

    Names follow MATLAB ``idss`` (``ss(A, B, C, D, Ts)``); the exact model is also stored as
    the JSON string ``model_json`` (read it back with ``model_from_dict(json.loads(...))``).
    """
    from scipy.io import savemat

    from auvsid.model.io import FORMAT_VERSION

    if _own_export(model, None):
        model.to_mat(path)
        return
    d = model.to_dict()
    data = {
        "A": model.A, "B": model.M, "C": model.C, "D": model.N, "Ts": model.dt,
        "InputName": np.array(model.lifted_names, dtype=object),
        "OutputName": np.array(model.y_names, dtype=object),
        "StateName": np.array([f"x{i}" for i in range(model.n_states)], dtype=object),
        "u_offset": model.u_offset, "y_offset": model.y_offset,
        "u_names": np.array(model.u_names, dtype=object),
        "format_version": FORMAT_VERSION,
        "model_type": d["type"],
        "model_json": json.dumps(d, allow_nan=False),
    }
    for key in ("input_basis", "feedback_basis"):
        if d.get(key) is not None:
            data[key] = _mat_clean(d[key])
    if d.get("b") is not None:
        data["b"] = np.asarray(d["b"])
    if getattr(model, "K", None) is not None:
        data["K"] = model.K
    savemat(str(path), data, do_compression=True)
