"""The per-step series: the error from forward kinematics is the controller's task error of the full terms."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PANDA_READY
from nsppc import Robot, Setpoints
from nsppc.control.task import task_error
from nsppc.errors import ControllerError
from nsppc.metrics_series import (
    deflection,
    finite_rows,
    hold_indices,
    jsharp_transpose,
    restart_indices,
    task_errors,
    task_forces,
)
from nsppc.sim.simlog import SimLog


def random_log(robot: Robot, q0: np.ndarray, steps: int, seed: int, diagnostics: bool = False) -> SimLog:
    rng = np.random.default_rng(seed)
    n = robot.nv
    q = q0 + 0.2 * rng.standard_normal((steps, robot.nq))
    v = rng.standard_normal((steps, n))
    tau_d = rng.standard_normal((steps, n))
    return SimLog(
        t=0.01 * np.arange(steps),
        q=q,
        v=v,
        tau=np.zeros((steps, n)),
        tau_cmd=np.zeros((steps, n)),
        tau_d=tau_d,
        x=np.zeros((steps, robot.position_rows)),
        saturated=np.zeros(steps, dtype=bool),
        diagnostics={"tau_hat": tau_d + rng.standard_normal((steps, n))} if diagnostics else {},
    )


@pytest.mark.parametrize("which", ["planar", "panda_pose"])
def test_task_errors_equal_the_task_error_of_the_full_terms(which: str, request: pytest.FixtureRequest) -> None:
    robot: Robot = request.getfixturevalue(which)
    q0 = np.array([0.4, 0.7, 0.5]) if robot.nv == 3 else PANDA_READY
    x0, R0 = robot.ee_pose(q0)
    points = [x0[: robot.position_rows] + 0.05, x0[: robot.position_rows] - 0.03]
    orientations = [[3.0, 0.2, 0.1], [2.9, -0.1, 0.3]] if robot.task == "pose" else None
    reference = Setpoints(points, move_time=0.1, hold_time=0.05, profile="minjerk", orientations=orientations)
    plan = reference.plan(0.0, x0[: robot.position_rows], R0 if robot.task == "pose" else None)
    log = random_log(robot, q0, 30, seed=1)
    q = log.q.copy()
    q[7] = np.nan  # a non-finite state: a NaN row
    log = SimLog(**{**log.__dict__, "q": q})
    e = task_errors(robot, plan, log)
    assert np.all(np.isnan(e[7]))
    for k in (0, 5, 12, 29):
        expected = task_error(robot.terms(log.q[k], log.v[k]), plan.sample(float(log.t[k]))).e
        np.testing.assert_allclose(e[k], expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(task_errors(robot, plan, log, np.array([12, 5])), e[[12, 5]])


def test_a_plan_that_does_not_fit_the_task_is_refused(planar: Robot, panda_pose: Robot) -> None:
    x0 = panda_pose.ee_pose(PANDA_READY)[0]
    plan = Setpoints([x0], move_time=0.1, hold_time=0.1).plan(0.0, x0, None)  # no orientation
    with pytest.raises(ControllerError, match="orientation"):
        task_errors(panda_pose, plan, random_log(panda_pose, PANDA_READY, 3, seed=0))
    with pytest.raises(ControllerError, match="rows"):
        task_errors(planar, plan, random_log(planar, np.array([0.4, 0.7, 0.5]), 3, seed=0))


def test_task_forces_are_jsharp_transpose_of_the_torques(planar: Robot) -> None:
    log = random_log(planar, np.array([0.4, 0.7, 0.5]), 5, seed=2, diagnostics=True)
    plan = Setpoints([[2.0, 1.0]], move_time=0.1, hold_time=0.1).plan(0.0, np.array([2.0, 1.0]), None)
    estimate, truth = task_forces(planar, plan, log, np.array([3]))
    terms = planar.terms(log.q[3], log.v[3])
    jsharp_t = jsharp_transpose(terms.J, terms.Minv)
    np.testing.assert_allclose(jsharp_t @ terms.J.T, np.eye(2), atol=1e-9)  # J#ᵀ Jᵀ = I
    np.testing.assert_allclose(truth[0], jsharp_t @ log.tau_d[3], rtol=1e-12)
    np.testing.assert_allclose(estimate[0], jsharp_t @ log.diagnostics["tau_hat"][3], rtol=1e-12)
    bare = SimLog(**{**log.__dict__, "diagnostics": {}})
    assert np.all(np.isnan(task_forces(planar, plan, bare)[0]))


def test_indices_deflection_and_finite_rows(planar: Robot) -> None:
    plan = Setpoints([[2.0, 1.0], [2.1, 1.0]], move_time=0.1, hold_time=0.05).plan(0.02, np.array([2.0, 1.0]), None)
    t = 0.01 * np.arange(40)
    assert restart_indices(plan, t).tolist() == [2, 17]
    assert hold_indices(plan, t) == [(12, 17), (27, 32)]
    q = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(deflection(planar, q), [0.0, 5.0, 1.0])
    np.testing.assert_allclose(deflection(planar, q, q[2]), [1.0, np.sqrt(26.0), 0.0])
    log = random_log(planar, np.zeros(3), 4, seed=0)
    v = log.v.copy()
    v[2, 1] = np.inf
    assert finite_rows(SimLog(**{**log.__dict__, "v": v})).tolist() == [True, True, False, True]
