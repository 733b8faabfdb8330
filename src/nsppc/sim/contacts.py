"""The contact between the arm's body and the obstacles over a run: when, where and how hard (MuJoCo engine).

The contact of a logged row is MuJoCo's at the row's state, time and applied torque: the first stage of the
physics period that starts there (:meth:`nsppc.sim.mujoco_plant.MujocoPhysics.contact_forces`), evaluated again
after the run on a plant built like the simulator's, as the metrics evaluate the dynamics of the log. A link is in
contact at a row when its normal contact force is positive.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from nsppc.sim.simlog import SimLog
from nsppc.sim.simulator import Simulator

__all__ = ["ContactRecord", "contact_json", "contact_record"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


@dataclass(frozen=True, eq=False)
class ContactRecord:
    """The normal contact force on each link that touched an obstacle, per logged row.

    Attributes:
        t: The rows' times ``(K,)`` [s].
        links: The links that touched an obstacle at some row.
        force: Their normal contact force at each row ``(K, len(links))`` [N].
    """

    t: FloatArray
    links: tuple[str, ...]
    force: FloatArray

    def to_json_dict(self) -> dict[str, Any]:
        """``steps_in_contact`` and ``peak_force_N`` over all links, and per link (for ``metrics.json``)."""
        touching = self.force > 0.0
        return {
            "steps_in_contact": int(np.count_nonzero(touching.any(axis=1))) if self.links else 0,
            "peak_force_N": float(self.force.max()) if self.force.size else 0.0,
            "links": {
                link: {
                    "steps_in_contact": int(np.count_nonzero(touching[:, i])),
                    "peak_force_N": float(self.force[:, i].max()),
                }
                for i, link in enumerate(self.links)
            },
        }


def contact_record(simulator: Simulator, log: SimLog) -> ContactRecord | None:
    """The contact of a run, or ``None`` when its simulator has no obstacles (the pinocchio engine has none)."""
    if not simulator.obstacles:
        return None
    from nsppc.sim.mujoco_plant import MujocoPhysics

    sim = simulator
    physics = MujocoPhysics(
        sim.plant, sim.integrator, sim.physics_dt, sim.substeps, sim.max_speed, sim.disturbances, sim.obstacles
    )
    mj_model = physics.mj_model
    rows = np.empty((len(log.t), mj_model.nbody))
    for k in range(len(log.t)):
        rows[k] = physics.contact_forces(log.q[k], log.v[k], log.tau[k], float(log.t[k]))
    touched = [body for body in range(mj_model.nbody) if rows[:, body].max() > 0.0]
    return ContactRecord(log.t.copy(), tuple(mj_model.body(b).name for b in touched), rows[:, touched].copy())


def contact_json(simulator: Simulator, log: SimLog) -> dict[str, Any]:
    """``{"contact": ...}`` for ``metrics.json`` (:meth:`ContactRecord.to_json_dict`), or ``{}`` without obstacles."""
    record = contact_record(simulator, log)
    return {} if record is None else {"contact": record.to_json_dict()}
