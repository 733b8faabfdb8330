"""What each physics engine costs a whole run (``nsppc bench --speed``): the same scenario on Pinocchio and MuJoCo.

For each scenario of :data:`ENGINE_SCENARIOS`, the full simulation loop (:meth:`nsppc.sim.simulator.Simulator.run`
with the scenario's controller) runs with ``simulation.engine: pinocchio`` and ``mujoco``, alternately, a new
scenario each time, over the plan's first move and first hold; each run's wall time is divided by its number of
control periods. The controller is the same in both (its own Pinocchio model); only the plant's engine changes.
Timings are measurements for this machine, never asserted by tests.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from nsppc.assets import configs_dir
from nsppc.bench.force_timing import first_cycle, run_seconds
from nsppc.config import load_config
from nsppc.experiment import build_scenario

__all__ = ["ENGINE_SCENARIOS", "EngineTiming", "engine_table", "time_engines"]

#: The shipped scenarios timed on both engines (configs/<name>.yaml): a point force, RK4 at 0.25 ms.
ENGINE_SCENARIOS = ("panda_push", "paper_planar_force")


@dataclass(frozen=True)
class EngineTiming:
    """One scenario on both engines (the entries of ``engine_runs`` in the JSON).

    Attributes:
        scenario: The configuration's name.
        robot: The robot's name.
        physics: The integrator and its step, e.g. ``"rk4 0.25 ms"``.
        simulated_s: Simulated time of each run [s].
        repeats: Timed runs of each engine.
        pinocchio_us: Median wall time per control period with the Pinocchio engine [µs].
        mujoco_us: The same with the MuJoCo engine [µs].
        ratio: ``mujoco_us / pinocchio_us``.
    """

    scenario: str
    robot: str
    physics: str
    simulated_s: float
    repeats: int
    pinocchio_us: float
    mujoco_us: float
    ratio: float


def time_engines(name: str, repeats: int = 3, duration: float | None = None) -> EngineTiming:
    """Time the full simulation loop of ``configs/<name>.yaml`` on each engine.

    Args:
        name: The configuration's stem in ``configs/``.
        repeats: Timed runs of each engine, alternating (>= 1).
        duration: Simulated time of each run [s]; ``None``: up to the end of the plan's first hold.

    Raises:
        ValueError: ``repeats`` is below 1.
    """
    if repeats < 1:
        raise ValueError(f"time_engines: repeats must be >= 1, got {repeats}")
    config = load_config(configs_dir() / f"{name}.yaml")
    configs = {
        engine: dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, engine=engine))
        for engine in ("pinocchio", "mujoco")
    }
    scenario = build_scenario(config)
    simulator = scenario.simulator
    simulated = first_cycle(scenario) if duration is None else float(duration)
    periods = round(simulated / simulator.dt)
    for variant in configs.values():  # loads the kernels and MuJoCo before the timed runs
        run_seconds(variant, min(simulated, 100 * simulator.dt))
    seconds: dict[str, list[float]] = {engine: [] for engine in configs}
    for _ in range(repeats):
        for engine, variant in configs.items():
            seconds[engine].append(run_seconds(variant, simulated))
    pinocchio_us, mujoco_us = (float(np.median(seconds[engine])) * 1e6 / periods for engine in configs)
    return EngineTiming(
        scenario=config.name,
        robot=scenario.robot.name,
        physics=f"{simulator.integrator} {1e3 * simulator.physics_dt:g} ms",
        simulated_s=simulated,
        repeats=repeats,
        pinocchio_us=pinocchio_us,
        mujoco_us=mujoco_us,
        ratio=mujoco_us / pinocchio_us,
    )


def engine_table(timings: list[EngineTiming]) -> str:
    """The Markdown table of the engine timings."""
    lines = [
        "Physics engines: the full simulation loop (`Simulator.run`, PPC) per control period on each engine "
        "(medians [µs]).",
        "",
        "| scenario | robot | physics | simulated_s | pinocchio_us | mujoco_us | ratio |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in timings:
        lines.append(
            f"| {t.scenario} | {t.robot} | {t.physics} | {t.simulated_s:g} | {t.pinocchio_us:.1f} "
            f"| {t.mujoco_us:.1f} | {t.ratio:.2f} |"
        )
    return "\n".join(lines) + "\n"
