"""The engine timing runs one scenario on Pinocchio and on MuJoCo (no timing asserted)."""

from __future__ import annotations

import math

import pytest

from nsppc.bench.engine_timing import ENGINE_SCENARIOS, EngineTiming, engine_table, time_engines


def test_both_engines_are_timed_on_the_same_scenario() -> None:
    timing = time_engines("paper_planar_force", repeats=1, duration=0.05)
    assert timing.scenario == "paper_planar_force" and timing.robot == "planar3"
    assert timing.physics == "rk4 0.25 ms" and timing.simulated_s == pytest.approx(0.05)
    for value in (timing.pinocchio_us, timing.mujoco_us):
        assert math.isfinite(value) and value > 0.0
    assert timing.ratio == pytest.approx(timing.mujoco_us / timing.pinocchio_us)
    table = engine_table([timing])
    assert "| paper_planar_force | planar3 | rk4 0.25 ms | 0.05 |" in table


def test_engine_timing_refuses_no_repeats() -> None:
    with pytest.raises(ValueError, match="repeats must be >= 1"):
        time_engines("panda_push", repeats=0)


def test_the_engine_scenarios_are_shipped_configs() -> None:
    assert set(ENGINE_SCENARIOS) == {"panda_push", "paper_planar_force"}
    assert EngineTiming.__dataclass_fields__.keys() >= {"pinocchio_us", "mujoco_us", "ratio"}
