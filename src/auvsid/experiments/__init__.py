"""Reproduction of the seed's three experiments (Yan et al. 2014, §4): open loop without
noise (Case 1), with errors-in-variables noise and recursive identification (Case 2), and
the closed-loop circle with trajectory prediction (Case 3).

Each case is callable from Python and returns a
:class:`~auvsid.experiments.common.CaseResult`; :func:`reproduce` runs all three and writes
``metrics.json``, the figures and a self-contained ``report.html``.
"""

from __future__ import annotations

from auvsid.experiments.case1 import run_case1
from auvsid.experiments.case2 import run_case2
from auvsid.experiments.case3 import run_case3
from auvsid.experiments.reproduce import reproduce

__all__ = ["reproduce", "run_case1", "run_case2", "run_case3"]
