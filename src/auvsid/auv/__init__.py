"""The AUV-aware lifted model (``algorithms.md`` §10): command lags, attitude reconstruction,
u²-scheduled fin basis, ridge LS with SIV refinement, free run with divergence guard.

>>> from auvsid.auv import LiftingSpec
>>> LiftingSpec().label()
'Hu=4 Hy=2 Hs=3 lags=1/0.1/0.1 att=phys sched=u2 leak=none ridge=0.001'
"""

from __future__ import annotations

from auvsid.auv.attitude import euler_attitude
from auvsid.auv.data import AUVRecord, remus_record
from auvsid.auv.fit import AUVLifted, fit_lifted, free_run_score
from auvsid.auv.lifting import AUVLifting, LiftingSpec, command_lags
from auvsid.auv.model import AUVLiftedModel, load_model, model_from_dict, register_model_type
from auvsid.auv.recursive import FinEffectivenessRLS, LiftedRLS
from auvsid.auv.select import auv_strategy, check_auv_structure, register, select_auv
from auvsid.auv.subspace import LiftedSubspace, lifted_regressors

register()  # the §10.4 strategy of identify(u, y, dt)

__all__ = [
    "AUVLifted",
    "AUVLiftedModel",
    "AUVLifting",
    "AUVRecord",
    "FinEffectivenessRLS",
    "LiftedRLS",
    "LiftedSubspace",
    "LiftingSpec",
    "auv_strategy",
    "check_auv_structure",
    "command_lags",
    "euler_attitude",
    "fit_lifted",
    "lifted_regressors",
    "free_run_score",
    "load_model",
    "model_from_dict",
    "register_model_type",
    "remus_record",
    "select_auv",
]
