"""The step-timing benchmark measures what it says (no timing is asserted: timings are benchmarks)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from nsppc import Robot
from nsppc.bench.speed import StepTiming, chain_urdf, markdown_table, time_robot


def test_generated_chain_is_a_valid_redundant_arm(tmp_path: Path) -> None:
    path = tmp_path / "chain20.urdf"
    path.write_text(chain_urdf(20))
    robot = Robot.from_urdf(path, "ee", "pose")
    assert robot.nv == 20 and robot.task_dim == 6
    np.testing.assert_allclose(robot.task_position(np.zeros(20)), [0.0, 0.0, 20 * 0.2], atol=1e-12)


def test_time_robot_fills_every_field(tmp_path: Path) -> None:
    robot = Robot.from_urdf(Path(__file__).parents[1] / "urdf/planar3/planar3.urdf", "ee", "xy")
    timing = time_robot("planar3", robot, robot.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3]), repetitions=50)
    assert isinstance(timing, StepTiming) and timing.nv == 3 and timing.task == "xy"
    for value in (timing.floor_us, timing.control_us, timing.step_us):
        assert np.isfinite(value) and value > 0
    assert timing.ratio == timing.step_us / timing.floor_us
    assert timing.control.min <= timing.control.median <= timing.control.p90
    table = markdown_table([timing], "test machine")
    assert "| planar3 | xy | 3 |" in table and "test machine" in table


def test_time_robot_reports_the_step_s_own_pinocchio_calls() -> None:
    robot = Robot.from_urdf(Path(__file__).parents[1] / "urdf/planar3/planar3.urdf", "ee", "xy")
    timing = time_robot("planar3", robot, robot.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3]), repetitions=50)
    for value in (timing.pinocchio_us, timing.ratio_pinocchio):
        assert np.isfinite(value) and value > 0
    assert timing.pinocchio_us == timing.pinocchio.median
    assert timing.ratio_pinocchio == timing.step_us / timing.pinocchio_us
    assert timing.pinocchio.min <= timing.pinocchio.median <= timing.pinocchio.p90
    record = asdict(timing)
    assert {"floor_us", "pinocchio_us", "ratio", "ratio_pinocchio", "pinocchio"} <= record.keys()
    table = markdown_table([timing], "test machine")
    assert "| floor_us | pinocchio_us | control_us | step_us | ratio | ratio_pinocchio |" in table
    assert table.splitlines()[-1].count("|") == 10


def test_paper_run_timing_reports_every_phase_and_the_median_simulation() -> None:
    from nsppc.bench.speed import time_paper_run

    record = time_paper_run(repeats=2)
    for phase in ("simulation", "metrics", "plots", "replay"):
        assert record[f"{phase}_s"] > 0, phase
    assert record["simulated_s"] == pytest.approx(30.0) and record["simulation_repeats"] == 2
    assert 0 < record["simulation_min_s"] <= record["simulation_median_s"]
    assert record["real_time_factor"] == record["simulated_s"] / record["simulation_median_s"]


def test_paper_run_timing_needs_a_repeat() -> None:
    from nsppc.bench.speed import time_paper_run

    with pytest.raises(ValueError, match="repeats must be >= 1, got 0"):
        time_paper_run(repeats=0)
