"""The point-force timing compares a scenario with the same scenario without its point forces (no timing asserted)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from nsppc.bench.force_timing import (
    FORCE_SCENARIOS,
    ForceTiming,
    force_table,
    time_force_scenario,
    without_point_forces,
)
from nsppc.config import load_config
from nsppc.experiment import build_scenario

CONFIGS = Path(__file__).parents[1] / "configs"


@pytest.mark.parametrize("name", FORCE_SCENARIOS)
def test_force_scenarios_are_ppc_rk4_at_a_quarter_millisecond_with_a_point_force(name: str) -> None:
    config = load_config(CONFIGS / f"{name}.yaml")
    assert config.controller.type == "ppc"
    assert config.simulation.integrator == "rk4" and config.simulation.physics_dt == pytest.approx(2.5e-4)
    assert any(d.type == "force" for d in config.disturbances)


def test_without_point_forces_drops_only_the_point_forces() -> None:
    config = load_config(CONFIGS / "panda_push.yaml")
    torque = dataclasses.replace(config.disturbances[0], type="joint_torque", torque=(1.0,) * 7, link=None)
    mixed = dataclasses.replace(config, disturbances=(*config.disturbances, torque))
    free = without_point_forces(mixed)
    assert free.disturbances == (torque,)
    assert dataclasses.replace(free, disturbances=mixed.disturbances) == mixed
    assert build_scenario(mixed).simulator.disturbances.has_forces
    assert not build_scenario(free).simulator.disturbances.has_forces


def test_without_point_forces_needs_a_point_force() -> None:
    with pytest.raises(ValueError, match="no point force"):
        without_point_forces(load_config(CONFIGS / "paper_planar_step.yaml"))


def test_time_force_scenario_fills_both_rows_and_the_ratio() -> None:
    timing = time_force_scenario("panda_push", repeats=1, duration=0.02)
    assert isinstance(timing, ForceTiming) and timing.scenario == "panda_push" and timing.nv == 7
    assert timing.periods == 20 and timing.repeats == 1 and timing.integrator == "rk4"
    for value in (timing.with_force_us, timing.without_force_us, timing.with_force_min_us, timing.without_force_min_us):
        assert math.isfinite(value) and value > 0
    assert timing.ratio == timing.with_force_us / timing.without_force_us
    table = force_table([timing])
    assert "| panda_push | panda | xyz | 7 | rk4 0.25 ms |" in table
    assert "without_force_us | with_force_us | ratio |" in table


def test_time_force_scenario_needs_a_repeat() -> None:
    with pytest.raises(ValueError, match="repeats must be >= 1, got 0"):
        time_force_scenario("panda_push", repeats=0)
