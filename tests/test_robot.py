"""Robot loading, validation errors, and the dynamics terms against finite differences and a closed form."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import PANDA_READY, PLANAR_URDF
from nsppc import Robot, RobotModelError, URDFError

LENGTHS = np.array([1.6, 1.3, 0.7])
MASSES = np.array([10.0, 8.0, 2.0])
COM = np.array([0.8, 0.65, 0.35])
INERTIA = np.array([50.0, 50.0, 50.0])
GRAVITY = 9.81


def planar_closed_form(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q), g(q) and the end-effector position of the paper's arm (Table I), from the textbook model."""
    theta = np.cumsum(q)
    M = np.zeros((3, 3))
    g = np.zeros(3)
    for i in range(3):
        Jc = np.zeros((2, 3))  # Jacobian of link i's centre of mass
        for j in range(i + 1):
            reach = sum(LENGTHS[k] * np.array([-np.sin(theta[k]), np.cos(theta[k])]) for k in range(j, i))
            reach = reach + COM[i] * np.array([-np.sin(theta[i]), np.cos(theta[i])])
            Jc[:, j] = reach
        Jw = np.array([1.0 if j <= i else 0.0 for j in range(3)])
        M += MASSES[i] * Jc.T @ Jc + INERTIA[i] * np.outer(Jw, Jw)
        g += MASSES[i] * GRAVITY * Jc[1]  # potential m g y, gravity along −y
    tip = np.array([np.sum(LENGTHS * np.cos(theta)), np.sum(LENGTHS * np.sin(theta))])
    return M, g, tip


def christoffel_coriolis_times_v(q: np.ndarray, v: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """C(q, v) v from the Christoffel symbols of the closed-form M (derivatives by central differences)."""
    dM = np.zeros((3, 3, 3))
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        dM[:, :, k] = (planar_closed_form(q + step)[0] - planar_closed_form(q - step)[0]) / (2 * h)
    out = np.zeros(3)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                out[i] += 0.5 * (dM[i, j, k] + dM[i, k, j] - dM[j, k, i]) * v[j] * v[k]
    return out


def random_states(robot: Robot, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-2.0, 2.0, robot.nq), rng.normal(size=robot.nv)) for _ in range(count)]


def test_planar_terms_match_the_closed_form_model(planar: Robot) -> None:
    for q, v in random_states(planar, 10, 0):
        terms = planar.terms(q, v)
        M, g, tip = planar_closed_form(q)
        np.testing.assert_allclose(terms.M, M, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(terms.g, g, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(terms.x, tip, atol=1e-12)
        np.testing.assert_allclose(terms.C @ v, christoffel_coriolis_times_v(q, v), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("robot_name", ["planar", "panda", "panda_pose"])
def test_terms_are_consistent_with_finite_differences(robot_name: str, request: pytest.FixtureRequest) -> None:
    robot: Robot = request.getfixturevalue(robot_name)
    h = 1e-6
    for q, v in random_states(robot, 4, 1):
        if robot.nv == 7:
            q = PANDA_READY + 0.3 * np.tanh(q[:7])
        terms = robot.terms(q, v)
        assert np.allclose(terms.M, terms.M.T) and np.linalg.eigvalsh(terms.M)[0] > 0
        np.testing.assert_allclose(terms.M @ terms.Minv, np.eye(robot.nv), atol=1e-9)
        plus = robot.terms(robot.integrate(q, h * v), v)
        minus = robot.terms(robot.integrate(q, -h * v), v)
        Mdot = (plus.M - minus.M) / (2 * h)
        scale = max(1.0, float(np.abs(Mdot).max()))
        np.testing.assert_allclose(terms.C + terms.C.T, Mdot, atol=1e-6 * scale)  # Ṁ = C + Cᵀ: Ṁ − 2C skew
        np.testing.assert_allclose((plus.J - minus.J) / (2 * h), terms.Jdot, atol=1e-6)
        np.testing.assert_allclose(terms.Jdot_v, terms.Jdot @ v, atol=1e-12)
        np.testing.assert_allclose((plus.x - minus.x) / (2 * h), terms.xdot[: len(terms.x)], atol=1e-7)
        np.testing.assert_allclose(terms.xdot, terms.J @ v, atol=1e-12)
        # J against finite differences of x along each joint
        for j in range(robot.nv):
            step = np.zeros(robot.nv)
            step[j] = h
            column = (
                robot.task_position(robot.integrate(q, step)) - robot.task_position(robot.integrate(q, -step))
            ) / (2 * h)
            np.testing.assert_allclose(column, terms.J[: len(terms.x), j], atol=1e-7)


@pytest.mark.parametrize("robot_name", ["planar", "panda_pose"])
def test_the_control_steps_passes_equal_compute_all_terms(robot_name: str, request: pytest.FixtureRequest) -> None:
    # pinocchio_terms runs computeCoriolisMatrix, crba and computeGeneralizedGravity instead of computeAllTerms
    # (cheaper): every term must be the same as after computeAllTerms, and C q̇ + g its nle.
    robot: Robot = request.getfixturevalue(robot_name)
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id
    LWA = pin.LOCAL_WORLD_ALIGNED
    for q, v in random_states(robot, 5, 2):
        M, C, g, J6, J6dot, placement = (np.array(a) for a in robot.pinocchio_terms(q, v))
        pin.computeAllTerms(model, data, q, v)
        np.testing.assert_allclose(M, data.M, atol=1e-12)
        np.testing.assert_allclose(g, data.g, atol=1e-12)
        np.testing.assert_allclose(C @ v + g, data.nle, atol=1e-12)
        np.testing.assert_allclose(C, pin.computeCoriolisMatrix(model, data, q, v), atol=1e-12)
        pin.computeAllTerms(model, data, q, v)
        np.testing.assert_allclose(J6, pin.getFrameJacobian(model, data, fid, LWA), atol=1e-12)
        np.testing.assert_allclose(J6dot, pin.getFrameJacobianTimeVariation(model, data, fid, LWA), atol=1e-12)
        np.testing.assert_allclose(placement, pin.updateFramePlacement(model, data, fid).homogeneous, atol=1e-12)


def test_panda_example_locks_the_fingers(panda: Robot) -> None:
    assert panda.nv == 7 and panda.ee_frame == "panda_hand_tcp" and panda.task_dim == 3
    assert "panda_finger_joint1" not in panda.joint_names
    assert panda.visual_model is not None


def test_terms_arrays_are_independent_of_later_calls(planar: Robot) -> None:
    first = planar.terms(np.zeros(3), np.ones(3))
    M = first.M.copy()
    planar.terms(np.ones(3), np.zeros(3))
    np.testing.assert_array_equal(first.M, M)


def test_copy_scales_masses_and_is_independent(planar: Robot) -> None:
    heavy = planar.copy(mass_scale=1.2)
    q = np.array([0.3, 0.2, -0.1])
    np.testing.assert_allclose(heavy.terms(q, np.zeros(3)).M, 1.2 * planar.terms(q, np.zeros(3)).M, rtol=1e-12)
    assert heavy.model is not planar.model


def test_solve_ik_reaches_a_target_and_refuses_an_unreachable_one(planar: Robot) -> None:
    q = planar.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])
    np.testing.assert_allclose(planar.task_position(q), [0.4, 2.0], atol=1e-9)
    with pytest.raises(RobotModelError, match=r"IK did not reach x=\[5.0, 0.0\].*out of reach"):
        planar.solve_ik([5.0, 0.0])


def test_unknown_frame_lists_the_frames() -> None:
    with pytest.raises(RobotModelError, match=r"unknown ee_frame 'tip' in planar3; frames: .*link3.*ee"):
        Robot.from_urdf(PLANAR_URDF, "tip", "xy")


def test_unknown_locked_joint_lists_the_joints() -> None:
    with pytest.raises(RobotModelError, match=r"unknown joint to lock 'elbow' in planar3; joints: joint1, joint2"):
        Robot.from_urdf(PLANAR_URDF, "ee", "xy", locked_joints=["elbow"])


def test_non_redundant_task_says_so() -> None:
    with pytest.raises(
        RobotModelError, match=r"task 'xyz' has dimension 3 but planar3 has only 3 joints.*not redundant"
    ):
        Robot.from_urdf(PLANAR_URDF, "ee", "xyz")
    with pytest.raises(RobotModelError, match="not redundant"):
        Robot.from_urdf(PLANAR_URDF, "ee", "xy", locked_joints=["joint3"])


def test_unknown_task_and_unknown_example() -> None:
    with pytest.raises(RobotModelError, match=r"unknown task 'xz'; choose one of xy, xyz, pose"):
        Robot.from_urdf(PLANAR_URDF, "ee", "xz")  # type: ignore[arg-type]
    with pytest.raises(
        RobotModelError, match=r"unknown example robot 'pandaa' \(did you mean 'panda'\?\); examples include: a1"
    ):
        Robot.from_example("pandaa")


def test_missing_urdf_is_a_urdf_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(URDFError, match="not found"):
        Robot.from_urdf(tmp_path / "nope.urdf", "ee", "xy")


def test_bad_gravity_vector() -> None:
    with pytest.raises(RobotModelError, match=r"gravity must have 3 entries"):
        Robot.from_urdf(PLANAR_URDF, "ee", "xy", gravity=[0.0, -9.81])


def test_kinematics_take_lists_and_name_the_shapes(planar: Robot) -> None:
    q = [0.5, 1.3, 1.3]
    assert np.allclose(planar.task_position(q), planar.task_position(np.array(q)))
    assert planar.ee_pose(q)[1].shape == (3, 3) and planar.task_jacobian(q).shape == (2, 3)
    for method in (planar.task_position, planar.ee_pose, planar.task_jacobian):
        with pytest.raises(RobotModelError, match=r"q must have shape \(3,\) for planar3, got \(2,\)"):
            method([0.5, 1.3])
