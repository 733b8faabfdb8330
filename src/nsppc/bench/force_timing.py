"""What a point force on a link costs a whole run (``nsppc bench --speed``): the same scenario with and without it.

For each scenario of :data:`FORCE_SCENARIOS` (PPC, RK4 at 0.25 ms, a point force on a link during the holds), the
full simulation loop (:meth:`nsppc.sim.simulator.Simulator.run` with the scenario's controller) runs on the
scenario as configured and on a copy without its point forces (:func:`without_point_forces`), alternately, a new
scenario each time; each run's wall time is divided by its number of control periods. By default a run covers
the plan's first move and first hold (the force acts during the holds, so the run has the share of force of the
whole scenario). The ratio is that of the medians (issue 14's target: with the force at most 1.5× without).
Timings are measurements for this machine, never asserted by tests.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from nsppc.assets import configs_dir
from nsppc.config import ExperimentConfig, load_config
from nsppc.experiment import Scenario, build_scenario

__all__ = [
    "FORCE_SCENARIOS",
    "ForceTiming",
    "first_cycle",
    "force_table",
    "run_seconds",
    "time_force_scenario",
    "without_point_forces",
]

#: The shipped PPC scenarios with a point force on a link (configs/<name>.yaml).
FORCE_SCENARIOS = ("panda_push", "panda_pose", "paper_planar_force")
#: Control periods simulated before the timed runs (loads the compiled kernels the runs use).
_WARM_UP_PERIODS = 100


@dataclass(frozen=True)
class ForceTiming:
    """One scenario with and without its point forces (the entries of ``point_force_runs`` in the JSON).

    Attributes:
        scenario: The configuration's name.
        robot: The robot's name.
        task: The task.
        nv: Number of joints.
        physics_dt: Physics step [s].
        integrator: The integrator.
        simulated_s: Simulated time of each run [s].
        periods: Control periods of each run.
        repeats: Timed runs of each variant.
        with_force_us: Median wall time per control period with the point forces [µs].
        without_force_us: The same without them [µs].
        ratio: ``with_force_us / without_force_us``.
        with_force_min_us: Fastest run with the point forces [µs per control period].
        without_force_min_us: Fastest run without them [µs per control period].
    """

    scenario: str
    robot: str
    task: str
    nv: int
    physics_dt: float
    integrator: str
    simulated_s: float
    periods: int
    repeats: int
    with_force_us: float
    without_force_us: float
    ratio: float
    with_force_min_us: float
    without_force_min_us: float


def without_point_forces(config: ExperimentConfig) -> ExperimentConfig:
    """A copy of ``config`` without its point forces (``type: force``); other disturbances stay.

    Raises:
        ValueError: ``config`` has no point force (the comparison would be of two identical runs).
    """
    kept = tuple(d for d in config.disturbances if d.type != "force")
    if len(kept) == len(config.disturbances):
        raise ValueError(f"{config.name}: the configuration has no point force")
    return dataclasses.replace(config, disturbances=kept)


def run_seconds(config: ExperimentConfig, duration: float) -> float:
    """Wall time of :meth:`Simulator.run` of a new scenario of ``config`` over ``duration`` [s] (building excluded)."""
    scenario = build_scenario(config)
    start = time.perf_counter()
    scenario.simulator.run(scenario.controller, scenario.q0, scenario.v0, duration)
    return time.perf_counter() - start


def first_cycle(scenario: Scenario) -> float:
    """The end of the plan's first hold [s] (the whole scenario if it has no hold)."""
    holds = scenario.plan.holds
    return float(holds[0][1]) if holds else scenario.duration


def time_force_scenario(name: str, repeats: int = 3, duration: float | None = None) -> ForceTiming:
    """Time the full simulation loop of ``configs/<name>.yaml`` with and without its point forces.

    Args:
        name: The configuration's stem in ``configs/``.
        repeats: Timed runs of each variant, alternating (>= 1).
        duration: Simulated time of each run [s]; ``None``: up to the end of the plan's first hold.

    Returns:
        The per-control-period costs of both variants and their ratio.

    Raises:
        ValueError: ``repeats`` is below 1, or the configuration has no point force.
    """
    if repeats < 1:
        raise ValueError(f"time_force_scenario: repeats must be >= 1, got {repeats}")
    config = load_config(configs_dir() / f"{name}.yaml")
    free = without_point_forces(config)
    scenario = build_scenario(config)
    simulator = scenario.simulator
    simulated = first_cycle(scenario) if duration is None else float(duration)
    periods = round(simulated / simulator.dt)
    warm_up = min(simulated, _WARM_UP_PERIODS * simulator.dt)
    for variant in (free, config):
        run_seconds(variant, warm_up)
    with_force: list[float] = []
    without_force: list[float] = []
    for _ in range(repeats):  # alternating, so that a slow spell of a shared machine slows both alike
        without_force.append(run_seconds(free, simulated))
        with_force.append(run_seconds(config, simulated))
    per_period = 1e6 / periods
    median_with = float(np.median(with_force)) * per_period
    median_without = float(np.median(without_force)) * per_period
    return ForceTiming(
        scenario=config.name,
        robot=scenario.robot.name,
        task=scenario.robot.task,
        nv=scenario.robot.nv,
        physics_dt=simulator.physics_dt,
        integrator=simulator.integrator,
        simulated_s=simulated,
        periods=periods,
        repeats=repeats,
        with_force_us=median_with,
        without_force_us=median_without,
        ratio=median_with / median_without,
        with_force_min_us=min(with_force) * per_period,
        without_force_min_us=min(without_force) * per_period,
    )


def force_table(timings: list[ForceTiming]) -> str:
    """The Markdown table of the point-force scenarios."""
    lines = [
        "Point force on a link: the full simulation loop (`Simulator.run`, PPC) per control period, with and "
        "without the force (medians [µs]).",
        "",
        "| scenario | robot | task | nv | physics | simulated_s | without_force_us | with_force_us | ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for t in timings:
        lines.append(
            f"| {t.scenario} | {t.robot} | {t.task} | {t.nv} | {t.integrator} {1e3 * t.physics_dt:g} ms "
            f"| {t.simulated_s:g} | {t.without_force_us:.1f} | {t.with_force_us:.1f} | {t.ratio:.2f} |"
        )
    return "\n".join(lines) + "\n"
