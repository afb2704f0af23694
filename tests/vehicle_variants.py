"""Vehicle files derived from the shipped ones for tests: every change is written here.

- :func:`quadratic_thruster_vehicle` -- the BlueROV2 Heavy with its eight T200 tables
  replaced by quadratic maps (k_forward 1.6e-4, k_reverse 1.2e-4 N/us^2, torque ratio 0.03),
  with the dead zone [1490, 1510] us or without one.
"""

from __future__ import annotations

import re
from pathlib import Path

from auvsid.sim import load_vehicle


def quadratic_thruster_vehicle(tmp_path, dead_zone=True):
    """The BlueROV2 Heavy with its T200 tables replaced by quadratic maps, with a dead zone
    or without (the quadratic map of docs/theory/vehicle-file.md; no shipped vehicle uses
    it)."""
    import auvsid.sim.params as params_module

    src = (Path(params_module.__file__).with_name("vehicles")
           / "bluerov2-heavy.toml").read_text(encoding="utf-8")
    block = re.compile(r"\[actuators\.map\]\n(?:[^\[\n].*\n|\n)*")
    new = ('torque_ratio = 0.03\n[actuators.map]\nmodel = "quadratic"\nk_forward = 1.6e-4\n'
           'k_reverse = 1.2e-4\n' + ('dead_zone = [1490.0, 1510.0]\n' if dead_zone else '')
           + '\n')
    text, n = block.subn(new, src)
    assert n == 8
    path = tmp_path / f"bluerov2-quadratic{'' if dead_zone else '-plain'}.toml"
    path.write_text(text, encoding="utf-8")
    return load_vehicle(path)
