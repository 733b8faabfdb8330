"""``nsppc check``: the joint torques a configuration demands, predicted before any simulation.

The demand of the reference, the funnel and the disturbances is judged against ``simulation.torque_limits``
and ``torque_rate_limit``
(:mod:`~nsppc.check.demand`: the prediction; :mod:`~nsppc.check.verdict`: the verdict, the table, and the
funnel adapted to the limits with ``funnel.adapt_to_limits``). ``docs/check.md`` derives the prediction.
"""

from nsppc.check.demand import Demand, ReferencePath, predict, reference_path
from nsppc.check.verdict import CheckReport, JointRow, adapted_config, check_config, fit_decay, table

__all__ = [
    "CheckReport",
    "Demand",
    "JointRow",
    "ReferencePath",
    "adapted_config",
    "check_config",
    "fit_decay",
    "predict",
    "reference_path",
    "table",
]
