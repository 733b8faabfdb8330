"""The baseline controllers: registry, holding a set point, the closed loops they are built to give, params."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import nsppc
from conftest import PANDA_READY
from nsppc import ControllerError, Robot, Setpoints, Trajectory
from nsppc.control.baselines import (
    ImpedanceController,
    ImpedanceParams,
    PIDJointController,
    PIDJointParams,
    PIDTaskController,
    PIDTaskParams,
)
from nsppc.control.protocol import Controller
from nsppc.control.so3 import log3
from nsppc.control.task import task_error
from nsppc.sim.disturbances import JointTorque
from nsppc.sim.simulator import Simulator

BASELINES: dict[str, tuple[type, type]] = {
    "pid_task": (PIDTaskController, PIDTaskParams),
    "pid_joint": (PIDJointController, PIDJointParams),
    "impedance": (ImpedanceController, ImpedanceParams),
}


def planar_start(planar: Robot) -> np.ndarray:
    return planar.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])


def build(name: str, robot: Robot, reference: Any, params: Any = None) -> Controller:
    controller = nsppc.controller_type(name).factory(robot, reference, params)
    assert isinstance(controller, Controller)
    assert controller.name == name
    return controller


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_baseline_is_registered(name: str) -> None:
    assert name in nsppc.controller_types()
    assert "ppc" in nsppc.controller_types()
    assert nsppc.controller_type(name).params_type is BASELINES[name][1]


def end_error(robot: Robot, q0: np.ndarray, goal: np.ndarray, name: str) -> tuple[float, dict[str, np.ndarray]]:
    reference = Setpoints(np.array([goal]), move_time=1.5, hold_time=0.5, profile="minjerk")
    log = Simulator(robot, dt=1e-3, integrator="rk4").run(build(name, robot, reference), q0, np.zeros(robot.nv), 2.0)
    assert log.diverged is None
    assert log.diagnostics["e"].shape == (len(log), robot.task_dim)
    assert np.all(log.diagnostics["segment"] == 0.0)
    # the logged e is the task error against the reference; at the end of the hold the reference is the goal
    assert np.allclose(log.diagnostics["e"][-1], robot.task_position(log.q[-1]) - goal, atol=1e-12)
    return float(np.linalg.norm(log.diagnostics["e"][-1])), log.diagnostics


# Measured end errors (2 s, dt 1 ms, rk4): planar pid_task/pid_joint 0.077 mm, impedance < 1e-6 mm;
# Panda pid_task 0.036 mm, pid_joint 0.025 mm, impedance < 1e-6 mm. The bounds leave a wide margin.
@pytest.mark.parametrize("name", sorted(BASELINES))
def test_holds_the_planar_arm_at_a_set_point(planar: Robot, name: str) -> None:
    error, diagnostics = end_error(planar, planar_start(planar), np.array([0.3, 2.1]), name)
    assert error < 1e-3
    assert np.max(np.linalg.norm(diagnostics["e"], axis=1)) < 5e-3  # tracks the 14 cm minimum-jerk move


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_holds_the_panda_at_a_set_point(panda: Robot, name: str) -> None:
    goal = panda.task_position(PANDA_READY) + np.array([0.05, 0.0, 0.0])
    error, _ = end_error(panda, PANDA_READY, goal, name)
    assert error < 1e-3


def test_impedance_gives_the_prescribed_task_dynamics(panda_pose: Robot) -> None:
    """On the exact plant without disturbance, ë = J q̈ + b = −ω² e − 2ζω ė, orientation rows included."""
    rng = np.random.default_rng(3)
    robot = panda_pose
    R0 = robot.ee_pose(PANDA_READY)[1]
    goal = robot.task_position(PANDA_READY) + np.array([0.05, -0.03, 0.02])
    orientation = log3(R0) + np.array([0.1, -0.2, 0.05])
    reference = Setpoints(np.array([goal]), 1.0, 1.0, "minjerk", np.array([orientation]))
    params = ImpedanceParams(frequency=17.0, damping=0.7)
    controller = ImpedanceController(robot, reference, params)
    controller.reset(0.0, PANDA_READY, np.zeros(robot.nv))
    t = 0.3  # mid-move: reference velocity and acceleration are not zero
    q = robot.integrate(PANDA_READY, 0.05 * rng.standard_normal(robot.nv))
    v = 0.3 * rng.standard_normal(robot.nv)
    tau = controller.compute(t, q, v).tau
    terms = robot.terms(q, v)
    qdd = np.linalg.solve(terms.M, tau - terms.C @ v - terms.g)
    assert controller.plan is not None
    err = task_error(terms, controller.plan.sample(t))
    assert np.linalg.norm(err.e[3:]) > 0.05  # the orientation rows take part
    edd = err.J @ qdd + err.bias
    expected = -(params.frequency**2) * err.e - 2.0 * params.damping * params.frequency * err.edot
    assert np.linalg.norm(edd - expected) < 1e-8 * np.linalg.norm(expected)


@pytest.mark.parametrize("name", ["pid_task", "impedance"])
def test_null_space_term_produces_no_task_acceleration(panda: Robot, name: str) -> None:
    rng = np.random.default_rng(5)
    goal = panda.task_position(PANDA_READY) + np.array([0.0, 0.05, 0.0])
    controller = build(name, panda, Setpoints(np.array([goal])))
    controller.reset(0.0, PANDA_READY, np.zeros(panda.nv))
    q = panda.integrate(PANDA_READY, 0.2 * rng.standard_normal(panda.nv))
    v = 0.5 * rng.standard_normal(panda.nv)
    command = controller.compute(0.1, q, v)
    tau_null = np.asarray(command.diagnostics["tau_null"])
    terms = panda.terms(q, v)
    joint_acceleration = terms.Minv @ tau_null
    assert np.linalg.norm(joint_acceleration) > 1.0  # the posture term is at work
    assert np.linalg.norm(terms.J @ joint_acceleration) < 1e-9 * np.linalg.norm(joint_acceleration)


def test_pid_task_integral_removes_a_constant_disturbance(planar: Robot) -> None:
    q0 = planar_start(planar)
    reference = Setpoints(np.array([planar.task_position(q0)]), move_time=0.5, hold_time=2.5, profile="minjerk")
    bump = JointTorque([30.0, 20.0, 10.0])
    errors = {}
    for integral_time in (0.3, math.inf):
        controller = PIDTaskController(planar, reference, PIDTaskParams(integral_time=integral_time))
        log = Simulator(planar, dt=1e-3, disturbances=[bump]).run(controller, q0, np.zeros(3), 3.0)
        errors[integral_time] = float(np.linalg.norm(log.diagnostics["e"][-1]))
    # measured: 1.5e-10 m with the integral, 0.48 mm without (the proportional droop Kp⁻¹ J#ᵀ τ_d)
    assert errors[math.inf] > 2e-4
    assert errors[0.3] < 1e-2 * errors[math.inf]


def test_pid_task_integral_restarts_at_each_set_point(planar: Robot) -> None:
    q0 = planar_start(planar)
    reference = Setpoints(np.array([[0.3, 2.1], [0.4, 2.0]]), move_time=0.3, hold_time=0.2, profile="step")
    log = Simulator(planar, dt=1e-3).run(PIDTaskController(planar, reference), q0, np.zeros(3), 1.0)
    integral, segment = log.diagnostics["integral"], log.diagnostics["segment"]
    assert segment[0] == 0.0 and segment[499] == 0.0 and segment[500] == 1.0
    assert np.linalg.norm(integral[499]) > 1e-3
    assert np.all(integral[500] == 0.0)


def test_pid_joint_follows_ik_targets(planar: Robot) -> None:
    q0 = planar_start(planar)
    goals = np.array([[0.3, 2.1], [0.5, 1.9]])
    controller = PIDJointController(planar, Setpoints(goals, move_time=1.0, hold_time=0.5, profile="minjerk"))
    controller.reset(0.0, q0, np.zeros(3))
    for target, goal in zip(controller.targets, goals, strict=True):
        assert np.allclose(planar.task_position(target), goal, atol=1e-9)
    q_ref, v_ref = controller.joint_reference(0.5, 0)  # halfway through the first minimum-jerk move
    assert np.allclose(q_ref, q0 + 0.5 * (controller.targets[0] - q0))
    assert np.allclose(v_ref, 1.875 * (controller.targets[0] - q0))  # s'(½) = 15/8, move_time 1 s


def test_pid_joint_needs_set_points(planar: Robot) -> None:
    x0 = planar.task_position(planar_start(planar))

    def hold(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return x0, np.zeros(2), np.zeros(2)

    with pytest.raises(ControllerError, match="pid_joint needs set points"):
        build("pid_joint", planar, Trajectory(hold))


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_compute_before_reset_raises(planar: Robot, name: str) -> None:
    controller = build(name, planar, Setpoints(np.array([[0.3, 2.1]])))
    with pytest.raises(ControllerError, match="before reset"):
        controller.compute(0.0, planar_start(planar), np.zeros(3))
    controller.reset(0.0, planar_start(planar), np.zeros(3))
    with pytest.raises(ControllerError, match="not finite"):
        controller.compute(0.0, np.full(3, np.nan), np.zeros(3))


@pytest.mark.parametrize(
    ("params_type", "field", "value"),
    [
        (PIDTaskParams, "frequency", 0.0),
        (PIDTaskParams, "damping", -1.0),
        (PIDTaskParams, "integral_time", 0.0),
        (PIDTaskParams, "null_frequency", math.nan),
        (PIDTaskParams, "null_damping", math.inf),
        (PIDJointParams, "frequency", -5.0),
        (PIDJointParams, "damping", 0.0),
        (PIDJointParams, "integral_time", -0.1),
        (ImpedanceParams, "frequency", math.inf),
        (ImpedanceParams, "damping", 0.0),
        (ImpedanceParams, "null_frequency", -8.0),
        (ImpedanceParams, "null_damping", math.nan),
    ],
)
def test_invalid_params_name_the_field(params_type: type, field: str, value: float) -> None:
    with pytest.raises(ControllerError, match=rf"^{field} must be > 0"):
        params_type(**{field: value})


def test_posture_of_the_wrong_length_is_refused(planar: Robot) -> None:
    with pytest.raises(ControllerError, match=r"^posture: expected 3 values for planar3, got 2$"):
        PIDTaskController(planar, Setpoints(np.array([[0.3, 2.1]])), PIDTaskParams(posture=(0.0, 1.0)))


@pytest.mark.parametrize("name", ["ppc", *sorted(BASELINES)])
def test_reset_takes_lists_and_names_the_shapes(planar: Robot, name: str) -> None:
    controller = build(name, planar, Setpoints(np.array([[0.3, 2.1]])))
    q = planar_start(planar).tolist()
    with pytest.raises(ControllerError, match=r"measured q must have shape \(3,\) for planar3, got \(2,\)"):
        controller.reset(0.0, q[:2], [0.0] * 3)
    with pytest.raises(ControllerError, match=r"measured v must have shape \(3,\) for planar3, got \(3, 1\)"):
        controller.reset(0.0, q, [[0.0]] * 3)
    controller.reset(0.0, q, [0.0] * 3)
    tau = controller.compute(0.001, np.array(q), np.zeros(3)).tau
    assert tau.shape == (3,) and np.all(np.isfinite(tau))


def test_ppc_compute_names_the_shapes(planar: Robot) -> None:
    controller = build("ppc", planar, Setpoints(np.array([[0.3, 2.1]])))
    q = planar_start(planar)
    controller.reset(0.0, q, np.zeros(3))
    controller.compute(0.0, q, np.zeros(3))
    with pytest.raises(ControllerError, match=r"measured q must have shape \(3,\) for planar3, got \(4,\)"):
        controller.compute(0.001, np.append(q, 0.0), np.zeros(3))
    with pytest.raises(ControllerError, match=r"measured v must have shape \(3,\) for planar3, got \(2,\)"):
        controller.compute(0.001, q, np.zeros(2))
    assert np.all(np.isfinite(controller.compute(0.001, list(q), [0.0, 0.0, 0.0]).tau))


@pytest.mark.parametrize("name", ["ppc", *sorted(BASELINES)])
def test_compute_takes_lists_and_names_the_shapes(planar: Robot, name: str) -> None:
    q = planar_start(planar)
    as_lists, as_arrays = (build(name, planar, Setpoints(np.array([[0.3, 2.1]]))) for _ in range(2))
    for controller in (as_lists, as_arrays):
        controller.reset(0.0, q, np.zeros(3))
    for t in (0.0, 0.001, 0.002):
        tau = as_lists.compute(t, q.tolist(), [0.1, 0.0, -0.1]).tau
        assert np.array_equal(tau, as_arrays.compute(t, q, np.array([0.1, 0.0, -0.1])).tau)
    with pytest.raises(ControllerError, match=r"measured q must have shape \(3,\) for planar3, got \(2,\)"):
        as_lists.compute(0.003, q.tolist()[:2], [0.0] * 3)
    with pytest.raises(ControllerError, match=r"measured v must have shape \(3,\) for planar3, got \(4,\)"):
        as_lists.compute(0.003, q.tolist(), [0.0] * 4)
