"""The physics of one control period: RK4 and semi-implicit Euler, on vector spaces and on manifolds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from nsppc.model.robot import Robot
from nsppc.sim.disturbances import Disturbance, JointTorque, PointForce, bind_disturbances
from nsppc.sim.integrators import Physics, state_code

PLANAR_URDF = Path(__file__).resolve().parents[1] / "urdf" / "planar3" / "planar3.urdf"


@pytest.fixture(scope="module")
def planar() -> Robot:
    return Robot.from_urdf(PLANAR_URDF, ee_frame="ee", task="xy")


def continuous(tmp_path: Path) -> Robot:
    """The planar arm with its first joint continuous: ``nq = nv + 1``, not a vector space."""
    urdf = PLANAR_URDF.read_text()
    first = urdf.index('type="revolute"')
    path = tmp_path / "continuous.urdf"
    path.write_text(urdf[:first] + 'type="continuous"' + urdf[first + len('type="revolute"') :])
    return Robot.from_urdf(path, "ee", "xy", gravity=[0.0, -9.81, 0.0])


def physics(robot: Robot, integrator: str, h: float, substeps: int = 1, push: bool = True) -> Physics:
    disturbances: list[Disturbance] = [JointTorque(np.array([2.0, -1.0, 0.5]))]
    if push:
        disturbances.append(PointForce("link3", [0.3, 0.0, 0.0], [0.0, 30.0, 0.0], torque=[0.0, 0.0, 4.0]))
    bound = bind_disturbances(disturbances, robot)
    data = robot.model.createData()
    return Physics(robot.model, data, integrator, h, substeps, math.inf, bound, robot.is_vector_space)


def final_state(robot: Robot, integrator: str, h: float, duration: float = 0.4, push: bool = True) -> np.ndarray:
    """The state after ``duration`` [s] in steps of ``h``, from a fixed start, under a fixed torque."""
    sim = physics(robot, integrator, h, push=push)
    q = robot.integrate(pin.neutral(robot.model), np.array([0.2, -0.4, 0.6]))
    v, tau = np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
    q_out, v_out = np.empty(robot.nq), np.empty(robot.nv)
    for k in range(round(duration / h)):
        assert sim.period(q, v, tau, None, k * h, q_out, v_out) == 0
        q, v = q_out.copy(), v_out.copy()
    return np.concatenate([q, v])


@pytest.mark.parametrize("push", [False, True])
def test_rk4_is_fourth_order(planar: Robot, push: bool) -> None:
    reference = final_state(planar, "rk4", 0.001, duration=0.8, push=push)
    errors = [np.abs(final_state(planar, "rk4", h, 0.8, push) - reference).max() for h in (0.08, 0.04, 0.02)]
    assert errors[0] > 1e-9  # the coarse step is measurably off
    assert errors[0] / errors[1] > 12.0 and errors[1] / errors[2] > 12.0  # 16 for a fourth-order method


def test_semi_implicit_euler_is_first_order(planar: Robot) -> None:
    reference = final_state(planar, "rk4", 0.4 / 512)
    errors = [np.abs(final_state(planar, "euler", h) - reference).max() for h in (0.004, 0.002, 0.001)]
    assert all(1.6 < errors[i] / errors[i + 1] < 2.5 for i in range(2))


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_the_manifold_path_converges_like_the_vector_space_path(tmp_path: Path, integrator: str) -> None:
    # pin.integrate position updates (q ⊕ Δq) in the same path: the same order on a continuous joint.
    robot = continuous(tmp_path)
    assert not robot.is_vector_space
    reference = final_state(robot, "rk4", 0.4 / 512)
    steps = (0.01, 0.005) if integrator == "rk4" else (0.002, 0.001)
    errors = [np.abs(final_state(robot, integrator, h) - reference).max() for h in steps]
    assert errors[0] / errors[1] > (12.0 if integrator == "rk4" else 1.6)


def test_manifold_updates_equal_vector_space_updates_on_revolute_joints(planar: Robot) -> None:
    for integrator in ("rk4", "euler"):
        fast = physics(planar, integrator, 0.005, substeps=2)
        general = Physics(
            planar.model, planar.model.createData(), integrator, 0.005, 2, math.inf,
            bind_disturbances([JointTorque(np.array([2.0, -1.0, 0.5])),
                               PointForce("link3", [0.3, 0.0, 0.0], [0.0, 30.0, 0.0], torque=[0.0, 0.0, 4.0])], planar),
            vector_space=False,
        )  # fmt: skip
        q, v, tau = np.array([0.2, -0.4, 0.6]), np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
        outs = [(np.empty(3), np.empty(3)) for _ in range(2)]
        for sim, (q_out, v_out) in zip((fast, general), outs, strict=True):
            sim.period(q, v, tau, None, 0.0, q_out, v_out)
        np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(outs[0][1], outs[1][1], rtol=0, atol=1e-13)


def test_substeps_equal_periods_of_one_step(planar: Robot) -> None:
    q, v, tau = np.array([0.2, -0.4, 0.6]), np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
    for integrator in ("rk4", "euler"):
        four = physics(planar, integrator, 0.0025, substeps=4)
        one = physics(planar, integrator, 0.0025)
        q4, v4 = np.empty(3), np.empty(3)
        four.period(q, v, tau, None, 0.1, q4, v4)
        q1, v1 = q.copy(), v.copy()
        for i in range(4):
            one.period(q1, v1, tau, None, 0.1 + i * 0.0025, q1, v1)  # in place: q_out may be q
        np.testing.assert_array_equal(q4, q1)
        np.testing.assert_array_equal(v4, v1)


def test_the_start_data_holds_the_placements_of_the_start_state(planar: Robot) -> None:
    q, v, tau = np.array([0.2, -0.4, 0.6]), np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
    reference = planar.model.createData()
    pin.forwardKinematics(planar.model, reference, q)
    for integrator in ("rk4", "euler"):
        sim = physics(planar, integrator, 0.001, substeps=3)
        q_out, v_out = np.empty(3), np.empty(3)
        sim.period(q, v, tau, None, 0.0, q_out, v_out)
        assert np.abs(q_out - q).max() > 1e-4
        for joint in range(1, planar.model.njoints):
            np.testing.assert_allclose(
                sim.start_data.oMi[joint].homogeneous, reference.oMi[joint].homogeneous, atol=1e-14
            )


def test_a_given_first_stage_torque_replaces_the_joint_torque(planar: Robot) -> None:
    sim = physics(planar, "rk4", 0.001, push=False)
    q, v, tau = np.array([0.2, -0.4, 0.6]), np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
    formed, given = (np.empty(3), np.empty(3)), (np.empty(3), np.empty(3))
    sim.period(q, v, tau, None, 0.0, *formed)
    sim.period(q, v, tau, tau - np.array([2.0, -1.0, 0.5]), 0.0, *given)
    np.testing.assert_array_equal(formed[0], given[0])
    np.testing.assert_array_equal(formed[1], given[1])
    sim.period(q, v, tau, tau, 0.0, *given)  # a different first-stage torque: a different step
    assert np.abs(formed[1] - given[1]).max() > 1e-6


def test_acceleration_is_aba_under_the_net_torque(planar: Robot) -> None:
    sim = physics(planar, "rk4", 0.001, push=False)
    q, v, tau = np.array([0.2, -0.4, 0.6]), np.array([1.0, 0.5, -1.0]), np.array([5.0, -3.0, 1.0])
    expected = pin.aba(planar.model, planar.model.createData(), q, v, tau - np.array([2.0, -1.0, 0.5]))
    np.testing.assert_allclose(sim.acceleration(q, v, tau, 0.0), expected, rtol=1e-12, atol=1e-12)


def test_state_codes() -> None:
    assert state_code(np.zeros(2), np.array([1.0, -2.0]), 5.0) == 0
    assert state_code(np.array([0.0, math.nan]), np.zeros(2), 5.0) == 1
    assert state_code(np.zeros(2), np.array([math.inf, 0.0]), 5.0) == 2
    assert state_code(np.zeros(2), np.array([0.0, -6.0]), 5.0) == 3
    assert state_code(np.zeros(2), np.array([0.0, -6.0]), math.inf) == 0
