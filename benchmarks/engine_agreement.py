"""Run shipped scenarios on both physics engines and compare them (issue 19).

For each config: the whole run (``duration: auto``) with ``simulation.engine`` set to ``pinocchio`` and to
``mujoco``, each run twice in this process (the faster one's simulation time is reported, so that the first
run's kernel compilation is not counted); then the largest end-effector path difference [m], the largest
difference of any number in the holds' metrics, and the simulation cost per control period [µs] of each engine.

    .venv/bin/python benchmarks/engine_agreement.py [configs/paper_planar_force.yaml configs/panda_push.yaml]
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

from nsppc.config import load_config
from nsppc.experiment import RunResult, build_scenario, run_scenario

DEFAULT = ("configs/paper_planar_force.yaml", "configs/panda_push.yaml")


def run(path: str, engine: str) -> tuple[RunResult, float]:
    """The run of ``path`` on ``engine`` and its best simulation time of two [s]."""
    config = load_config(path)
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, engine=engine))
    results = [run_scenario(build_scenario(config)) for _ in range(2)]
    return results[-1], min(r.timings["simulation"] for r in results)


def hold_numbers(result: RunResult) -> np.ndarray:
    """Every number of every hold's metrics, in order."""
    values = [
        float(value)
        for hold in result.metrics.to_json_dict()["holds"]
        for value in hold.values()
        if isinstance(value, (int, float)) and not isinstance(value, bool)
    ]
    return np.array(values)


def main(paths: list[str]) -> None:
    """Print one comparison per config."""
    for path in paths or DEFAULT:
        (pin_run, pin_time), (mj_run, mj_time) = run(path, "pinocchio"), run(path, "mujoco")
        steps = len(pin_run.log.t)
        path_diff = float(np.max(np.linalg.norm(pin_run.log.x - mj_run.log.x, axis=1)))
        hold_diff = float(np.max(np.abs(hold_numbers(pin_run) - hold_numbers(mj_run))))
        print(
            f"{path}: {steps} control periods, {pin_run.scenario.simulator.substeps} RK4 steps each; "
            f"end-effector path max difference {path_diff:.3g} m, hold metrics max difference {hold_diff:.3g}; "
            f"per period: pinocchio {1e6 * pin_time / steps:.0f} µs, mujoco {1e6 * mj_time / steps:.0f} µs",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:])
