"""The commands of a vehicle described by an ordered list of actuators.

A vehicle's commands are its actuators' commands, named and ordered by its file (see
``docs/theory/vehicle-file.md``).  :class:`ActuatorCommands` derives the command names,
units and neutral values from ``self.actuators`` once, for every kind of vehicle auvsid
loads: the 6-DOF vehicles of :mod:`auvsid.sim` and the MMG ship of
:mod:`auvsid.control.drivers`, which sit in sibling layers and share it from here.

Examples
--------
>>> from types import SimpleNamespace
>>> class Two(ActuatorCommands):
...     actuators = (SimpleNamespace(name="n", log_unit="rpm", neutral=0.0, time_constant=1.0),
...                  SimpleNamespace(name="delta", log_unit="rad", neutral=0.0,
...                                  time_constant=0.1))
>>> Two().command_names, Two().command_units, Two().n_act
(('n', 'delta'), ('rpm', 'rad'), 2)
"""

from __future__ import annotations

import numpy as np

__all__ = ["ActuatorCommands"]


class ActuatorCommands:
    """Mixin: command names, units, neutral values and lags from ``self.actuators``.

    Each actuator has ``name``, ``log_unit`` (the log columns' unit), ``neutral`` (the
    command at rest, the lag's initial state) and ``time_constant`` (s).
    """

    actuators: tuple

    @property
    def n_act(self) -> int:
        """Number of actuators (= commands)."""
        return len(self.actuators)

    @property
    def command_names(self) -> tuple[str, ...]:
        """The commands' names, in order (``('n', 'delta_r', 'delta_s')`` for REMUS 100)."""
        return tuple(a.name for a in self.actuators)

    @property
    def command_units(self) -> tuple[str, ...]:
        """The commands' log units (``rpm``, ``us``, ``rad``), in order."""
        return tuple(a.log_unit for a in self.actuators)

    @property
    def neutral(self) -> np.ndarray:
        """Commands at rest (n_act,): the actuator lags' initial state."""
        return np.array([a.neutral for a in self.actuators])
