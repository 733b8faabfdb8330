"""The recorder: rows written by its kernel, the task position read at the next row, diagnostics and cuts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsppc.control.protocol import Diagnostics
from nsppc.errors import SimulationError
from nsppc.sim.recorder import Recorder


def recorder(steps: int = 4, limits: tuple[float, ...] = (1.0, math.inf)) -> tuple[Recorder, list[np.ndarray]]:
    rotation, translation, offset = np.eye(3), np.zeros(3), np.array([0.5, 0.0, 0.0])
    rec = Recorder(steps, 2, 2, 2, 1.0, 0.1, np.array(limits), (rotation, translation, offset), "test")
    return rec, [rotation, translation, offset]


def test_rows_torques_and_the_task_position_of_each_row() -> None:
    rec, (_, translation, _) = recorder()
    positions = []
    for k in range(4):
        code = rec.record(k, np.full(2, k), np.full(2, -k), np.array([3.0, -4.0]), np.array([0.5, 0.5]), {"e": k})
        translation[:] = [k, 2.0 * k, 0.0]  # the physics of row k leaves the placements of its start state
        assert code == 1  # the first entry is clipped to 1 N m
        np.testing.assert_array_equal(rec.torques[1], [1.0, -4.0])
        np.testing.assert_array_equal(rec.torques[2], [0.5, -4.5])
        positions.append([k + 0.5, 2.0 * k])
    log = rec.log(4, {"robot": "test"}, None)
    np.testing.assert_array_equal(log.x, positions)
    np.testing.assert_allclose(log.t, 1.0 + 0.1 * np.arange(4))
    np.testing.assert_array_equal(log.q[:, 0], np.arange(4.0))
    np.testing.assert_array_equal(log.tau, np.tile([1.0, -4.0], (4, 1)))
    np.testing.assert_array_equal(log.tau_cmd, np.tile([3.0, -4.0], (4, 1)))
    np.testing.assert_array_equal(log.tau_d, np.full((4, 2), 0.5))
    assert log.saturated.all() and log.meta["steps"] == 4 and log.meta["diverged"] is False
    np.testing.assert_array_equal(log.diagnostics["e"], np.arange(4.0))


def test_a_cut_log_is_a_copy_and_a_non_finite_command_is_reported() -> None:
    rec, (_, translation, _) = recorder(5)
    rec.record(0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), {})
    translation[:] = [7.0, 0.0, 0.0]
    rec.record(1, np.ones(2), np.zeros(2), np.zeros(2), np.zeros(2), {})
    assert rec.record(2, np.ones(2), np.zeros(2), np.array([0.0, math.nan]), np.zeros(2), {}) == -1
    log = rec.log(2, {}, "tau not finite")
    assert len(log) == 2 and log.diverged == "tau not finite" and log.meta["diverged"] is True
    np.testing.assert_array_equal(log.x[:, 0], [7.5, 7.5])  # row 0 read at row 1's call, row 1 by log()


def test_diagnostics_rows_and_their_checks() -> None:
    layout = {"a": (0, 2), "b": (2, 0)}
    rec, _ = recorder(3)
    for k in range(3):
        rec.record(
            k, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), Diagnostics(np.array([k, 2.0 * k, -1.0]), layout)
        )
    log = rec.log(3, {}, None)
    np.testing.assert_array_equal(log.diagnostics["a"], [[0, 0], [1, 2], [2, 4]])
    np.testing.assert_array_equal(log.diagnostics["b"], [-1.0] * 3)
    rec, _ = recorder(3)
    rec.record(0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), Diagnostics(np.zeros(3), layout))
    with pytest.raises(SimulationError, match=r"controller test returned 4 diagnostics at t=1.1 s, 3 at the first"):
        rec.record(1, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), Diagnostics(np.zeros(4), layout))
    rec, _ = recorder(3)
    rec.record(0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), {"a": 1.0})
    with pytest.raises(SimulationError, match=r"changed its diagnostics keys at t=1.1 s"):
        rec.record(1, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), {"b": 1.0})
