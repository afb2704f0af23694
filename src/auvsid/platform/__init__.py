"""The seed's platform (§4.1, Figs. 2-3) as one running system a person can watch and steer.

Components (:mod:`~auvsid.platform.components`): the model computer with motion and mission
control (:class:`~auvsid.platform.components.VehicleComputer`, a
:class:`auvsid.missions.MissionSession` with fault diagnosis) and the online identifier
(:class:`~auvsid.platform.components.Identifier`, recursive PM-EIV on the measured signals).
They talk only through messages (:mod:`~auvsid.platform.messages`), in one process or one
process each. The surface interface (:class:`~auvsid.platform.runtime.Platform`) validates
the operator's commands, runs the clock and keeps the state the web page
(:mod:`~auvsid.platform.app`, ``auvsid platform serve``) shows.

>>> from auvsid.platform import message
>>> message("tick", 0.0, {"seconds": 0.5})["payload"]
{'seconds': 0.5}
"""

from __future__ import annotations

from auvsid.platform.messages import LocalBus, ProcessBus, check_message, make_bus, message

__all__ = ["message", "check_message", "LocalBus", "ProcessBus", "make_bus", "Platform",
           "create_app"]


def __getattr__(name):
    # the runtime and the app import the simulator and Starlette: load them on first use
    if name == "Platform":
        from auvsid.platform.runtime import Platform

        return Platform
    if name == "create_app":
        from auvsid.platform.app import create_app

        return create_app
    raise AttributeError(f"module 'auvsid.platform' has no attribute {name!r}")
