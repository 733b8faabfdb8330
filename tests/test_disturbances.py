"""Disturbances: time windows, validation, and the point force against its Jacobian-transpose equivalent."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsppc.errors import SimulationError
from nsppc.model.robot import Robot
from nsppc.sim.disturbances import JointTorque, PointForce, Window, Windows, bind_disturbances

PLANAR_URDF = Path(__file__).resolve().parents[1] / "urdf" / "planar3" / "planar3.urdf"


@pytest.fixture(scope="module")
def planar() -> Robot:
    return Robot.from_urdf(PLANAR_URDF, ee_frame="ee", task="xy")


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.from_example("panda", task="xyz")


# ---------------------------------------------------------------------- windows


def test_window_step_profile() -> None:
    window = Window(1.0, 2.0)
    assert window.scale(0.999) == 0.0
    assert window.scale(1.0) == 1.0
    assert window.scale(1.5) == 1.0
    assert window.scale(2.0) == 0.0  # half-open interval
    assert Window().scale(0.0) == 1.0
    assert Window().scale(1e9) == 1.0
    assert Window().scale(-1e-9) == 0.0


def test_window_ramp_is_smooth_and_symmetric() -> None:
    window = Window(1.0, 3.0, ramp=0.5)
    assert window.scale(1.0) == 0.0
    assert window.scale(1.25) == pytest.approx(0.5)
    assert window.scale(1.5) == 1.0
    assert window.scale(2.0) == 1.0
    assert window.scale(2.75) == pytest.approx(0.5)
    assert window.scale(2.999999) == pytest.approx(0.0, abs=1e-10)
    rise = [window.scale(t) for t in np.linspace(1.0, 1.5, 51)]
    assert np.all(np.diff(rise) >= 0)
    # C1 ramp: the slope vanishes at both ends of the ramp
    eps = 1e-6
    assert window.scale(1.0 + eps) / eps < 1e-4
    assert (1.0 - window.scale(1.5 - eps)) / eps < 1e-4


def test_window_shorter_than_two_ramps_peaks_below_one() -> None:
    window = Window(0.0, 1.0, ramp=1.0)
    assert max(window.scale(t) for t in np.linspace(0, 1, 101)) == pytest.approx(0.5)


@settings(max_examples=200, deadline=None)
@given(
    start=st.floats(-10, 10),
    length=st.floats(0, 10),
    ramp=st.floats(0, 5),
    t=st.floats(-30, 30),
)
def test_window_scale_in_unit_interval(start: float, length: float, ramp: float, t: float) -> None:
    window = Window(start, start + length, ramp)
    value = window.scale(t)
    assert 0.0 <= value <= 1.0
    if not (start <= t < start + length):
        assert value == 0.0


def test_windows_take_the_largest_scale_and_normalise_intervals() -> None:
    windows = Windows([[0.0, 1.0], (2.0, 3.0)], ramp=0.2)  # type: ignore[arg-type]
    assert windows.intervals == ((0.0, 1.0), (2.0, 3.0))
    assert windows.scale(0.5) == 1.0
    assert windows.scale(1.5) == 0.0
    assert windows.scale(2.1) == pytest.approx(0.5)
    assert windows.scale(2.5) == 1.0
    assert Windows(()).scale(0.0) == 0.0
    assert Windows(((0.0, 1.0),)) == Windows(((0.0, 1.0),))


_PROFILES = (
    Window(1.0, 2.0),
    Window(1.0, 3.0, ramp=0.5),
    Window(1.0, 1.6, ramp=0.5),  # the edges meet: no plateau
    Window(0.5),
    Windows(((0.0, 1.0), (0.5, 2.0), (3.0, 4.0))),
    Windows(((0.0, 1.0), (2.0, 3.0)), ramp=0.2),
    Windows(()),
)


@pytest.mark.parametrize("profile", _PROFILES)
def test_steady_span_holds_the_scale_of_its_time(profile: Window | Windows) -> None:
    rng = np.random.default_rng(3)
    edges = [0.0, 0.5, 1.0, 1.2, 1.5, 1.6, 2.0, 2.5, 2.8, 3.0, 4.0]
    for t in [*rng.uniform(-1.0, 5.0, 300), *edges, *(np.nextafter(e, -math.inf) for e in edges)]:
        lo, hi = profile.steady_span(float(t))
        if lo == hi:
            assert lo == t  # on a ramp: steady only at t
            continue
        assert lo <= t < hi
        inside = np.linspace(max(lo, -10.0), min(hi, 10.0), 41)[:-1]
        assert all(profile.scale(float(s)) == profile.scale(float(t)) for s in inside)


def test_kept_joint_torque_equals_a_fresh_evaluation_in_any_order(planar: Robot) -> None:
    disturbances = [JointTorque([1.0, 2.0, 3.0], Windows(((0.5, 1.5), (2.0, 3.0)))),
                    JointTorque([0.0, -4.0, 1.0], Window(1.0, 2.5, ramp=0.3))]  # fmt: skip
    bound = bind_disturbances(disturbances, planar)
    times = np.random.default_rng(5).uniform(0.0, 3.5, 400)
    times = np.concatenate([times, np.sort(times), np.arange(0.0, 3.5, 0.25)])
    for t in times:
        expected = sum(d.torque * d.window.scale(float(t)) for d in disturbances)
        np.testing.assert_array_equal(bound.joint_torque(float(t)), expected)


def test_joint_torques_are_those_of_the_three_stage_times(planar: Robot) -> None:
    # One call for an RK4 step's stage times; the same array for all three while the torque holds over the step.
    disturbances = [JointTorque([1.0, 2.0, 3.0], Windows(((0.5, 1.5), (2.0, 3.0)))),
                    JointTorque([0.0, -4.0, 1.0], Window(1.0, 2.5, ramp=0.3))]  # fmt: skip
    bound, fresh = bind_disturbances(disturbances, planar), bind_disturbances(disturbances, planar)
    h, shared = 0.01, 0
    for t in np.arange(0.0, 3.5, h / 3):
        torques = bound.joint_torques(float(t), h)
        for torque, s in zip(torques, (t, t + 0.5 * h, t + h), strict=True):
            np.testing.assert_array_equal(torque, fresh.joint_torque(float(s)))
        if torques[0] is torques[2]:
            shared += 1
            np.testing.assert_array_equal(torques[0], fresh.joint_torque(float(t + 0.3 * h)))
    assert 0.5 * len(np.arange(0.0, 3.5, h / 3)) < shared < len(np.arange(0.0, 3.5, h / 3))  # held, not always


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"start": 2.0, "stop": 1.0}, r"stop \(1.0 s\) is before start \(2.0 s\)"),
        ({"ramp": -0.1}, r"ramp must be >= 0"),
        ({"start": math.nan}, r"start must be finite"),
        ({"start": -math.inf}, r"start must be finite"),
        ({"stop": math.nan}, r"stop must be finite or \+inf"),
        ({"ramp": math.inf}, r"ramp must be finite"),
        ({"start": "0"}, r"start must be a number"),
    ],
)
def test_window_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(SimulationError, match=match):
        Window(**kwargs)  # type: ignore[arg-type]


def test_windows_validation() -> None:
    with pytest.raises(SimulationError, match=r"interval 1: .*stop \(0.5 s\) is before start"):
        Windows(((0.0, 1.0), (1.0, 0.5)))
    with pytest.raises(SimulationError, match=r"interval 0 must be a \(start, stop\) pair"):
        Windows(((0.0, 1.0, 2.0),))  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match=r"intervals must be \(start, stop\) pairs"):
        Windows(3.0)  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match=r"ramp must be >= 0"):
        Windows(((0.0, 1.0),), ramp=-1.0)


# ---------------------------------------------------------------------- validation of disturbances


def test_disturbance_validation_without_robot() -> None:
    with pytest.raises(SimulationError, match=r"JointTorque: torque must be finite"):
        JointTorque([1.0, math.nan])
    with pytest.raises(SimulationError, match=r"JointTorque: torque must have a one-dimensional vector"):
        JointTorque(np.zeros((2, 2)))
    with pytest.raises(SimulationError, match=r"JointTorque: torque must be a vector of numbers"):
        JointTorque(["a", "b"])  # type: ignore[list-item]
    with pytest.raises(SimulationError, match=r"JointTorque: window must be a Window or Windows"):
        JointTorque([1.0], window=(0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match=r"PointForce: point must have 3 entries \[m\], got shape \(2,\)"):
        PointForce("link1", [0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(SimulationError, match=r"PointForce: force must have 3 entries \[N\]"):
        PointForce("link1", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(SimulationError, match=r"PointForce: torque must have 3 entries \[N m\]"):
        PointForce("link1", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], torque=[1.0])
    with pytest.raises(SimulationError, match=r"PointForce: force must be finite"):
        PointForce("link1", [0.0, 0.0, 0.0], [math.inf, 0.0, 0.0])
    with pytest.raises(SimulationError, match=r"PointForce: link must be a link name"):
        PointForce("", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


def test_stored_vectors_are_read_only_copies() -> None:
    torque = np.ones(3)
    disturbance = JointTorque(torque)
    torque[0] = 5.0
    assert np.array_equal(disturbance.torque, np.ones(3))
    with pytest.raises(ValueError, match="read-only"):
        disturbance.torque[0] = 2.0  # type: ignore[index]


def test_bind_validation(planar: Robot) -> None:
    with pytest.raises(SimulationError, match=r"unknown link 'link9' in planar3; links: base, link1, link2, link3, ee"):
        bind_disturbances([PointForce("link9", [0, 0, 0], [1, 0, 0])], planar)
    with pytest.raises(SimulationError, match=r"disturbance 1 \(JointTorque\): torque has 2 entries but planar3 has 3"):
        bind_disturbances([JointTorque([0, 0, 0]), JointTorque([0, 0])], planar)
    with pytest.raises(SimulationError, match=r"disturbance 0 must be a JointTorque or PointForce, got str"):
        bind_disturbances(["push"], planar)  # type: ignore[list-item]
    # a joint name is not a link
    with pytest.raises(SimulationError, match=r"unknown link 'joint2'"):
        bind_disturbances([PointForce("joint2", [0, 0, 0], [1, 0, 0])], planar)


# ---------------------------------------------------------------------- the point force's physics


def _point_jacobian(robot: Robot, q: np.ndarray, link: str, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-aligned linear Jacobian of a point fixed on a link, and the link's angular Jacobian."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(link, pin.FrameType.BODY)
    jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    placement = data.oMf[fid]
    offset = placement.rotation @ point  # from the frame origin to the point, world-aligned
    J_lin = jac[:3] - pin.skew(offset) @ jac[3:]
    return J_lin, jac[3:].copy()


def _point_position(robot: Robot, q: np.ndarray, link: str, point: np.ndarray) -> np.ndarray:
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(link, pin.FrameType.BODY)
    pin.framesForwardKinematics(model, data, q)
    return np.asarray(data.oMf[fid].act(point))


CASES = [
    ("planar", "ee", (0.1, 0.2, 0.05)),
    ("planar", "link2", (0.7, -0.1, 0.0)),
    ("panda", "panda_hand", (0.02, -0.03, 0.05)),  # body frame placed away from its joint
    ("panda", "panda_link4", (0.0, 0.1, 0.0)),
]


@pytest.mark.parametrize(("which", "link", "point"), CASES)
def test_point_jacobian_matches_finite_differences(
    request: pytest.FixtureRequest, which: str, link: str, point: tuple[float, float, float]
) -> None:
    robot: Robot = request.getfixturevalue(which)
    rng = np.random.default_rng(1)
    p = np.array(point)
    q = rng.uniform(-1.0, 1.0, robot.nq)
    J_lin, _ = _point_jacobian(robot, q, link, p)
    eps = 1e-6
    numeric = np.zeros((3, robot.nv))
    for i in range(robot.nv):
        step = np.zeros(robot.nv)
        step[i] = eps
        plus = _point_position(robot, pin.integrate(robot.model, q, step), link, p)
        minus = _point_position(robot, pin.integrate(robot.model, q, -step), link, p)
        numeric[:, i] = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(J_lin, numeric, atol=1e-8)


@pytest.mark.parametrize(("which", "link", "point"), CASES)
def test_point_force_equals_jacobian_transpose_torque(
    request: pytest.FixtureRequest, which: str, link: str, point: tuple[float, float, float]
) -> None:
    robot: Robot = request.getfixturevalue(which)
    rng = np.random.default_rng(7)
    p = np.array(point)
    force = rng.normal(size=3) * 20.0
    torque = rng.normal(size=3) * 3.0
    bound = bind_disturbances([PointForce(link, p, force, torque)], robot)
    model, data = robot.model, robot.model.createData()
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.nq)
        v = rng.normal(size=robot.nv)
        tau = rng.normal(size=robot.nv) * 5.0
        pin.forwardKinematics(model, data, q)
        tau_joint, fext = bound.terms(data, 0.0)
        assert fext is not None and len(fext) == model.njoints
        assert np.array_equal(tau_joint, np.zeros(robot.nv))
        a_fext = np.array(pin.aba(model, data, q, v, tau, fext))
        J_lin, J_ang = _point_jacobian(robot, q, link, p)
        tau_ext = J_lin.T @ force + J_ang.T @ torque
        a_equiv = np.array(pin.aba(model, data, q, v, tau + tau_ext))
        np.testing.assert_allclose(a_fext, a_equiv, rtol=1e-9, atol=1e-9)
        # the equivalent torque in the paper's convention is the negative
        tau_d = bound.equivalent_torque(model, data, q, 0.0)
        np.testing.assert_allclose(tau_d, -tau_ext, rtol=1e-10, atol=1e-10)


def test_point_force_pushes_the_point_along_the_force(planar: Robot) -> None:
    robot = planar.copy()
    robot.model.gravity.linear[:] = 0.0
    force = np.array([0.0, 30.0, 0.0])
    bound = bind_disturbances([PointForce("ee", [0.0, 0.0, 0.0], force)], robot)
    model, data = robot.model, robot.model.createData()
    q = np.array([0.3, 0.4, -0.2])
    v = np.zeros(3)
    pin.forwardKinematics(model, data, q)
    _, fext = bound.terms(data, 0.0)
    a = np.array(pin.aba(model, data, q, v, np.zeros(3), fext))
    J_lin, _ = _point_jacobian(robot, q, "ee", np.zeros(3))
    assert (J_lin @ a) @ force > 0.0


def test_scaled_and_summed_disturbances(planar: Robot) -> None:
    window = Window(1.0, 2.0, ramp=0.4)
    bound = bind_disturbances(
        [
            JointTorque([1.0, 2.0, 3.0], window),
            JointTorque([10.0, 0.0, 0.0]),
            PointForce("link3", [0.3, 0, 0], [0, 5.0, 0], window=Windows(((0.0, 0.5),))),
            PointForce("link3", [0.3, 0, 0], [0, 7.0, 0], window=Window(0.0, 0.5)),
        ],
        planar,
    )
    assert len(bound) == 4 and bound.has_forces
    np.testing.assert_allclose(bound.joint_torque(0.0), [10.0, 0.0, 0.0])
    np.testing.assert_allclose(bound.joint_torque(1.2), [10.5, 1.0, 1.5])
    model, data = planar.model, planar.model.createData()
    q = np.array([0.1, 0.2, 0.3])
    pin.forwardKinematics(model, data, q)
    assert bound.external_forces(data, 0.7) is None  # both forces off
    wrenches = bound.local_wrenches(data, 0.2)
    assert wrenches is not None
    single = bind_disturbances([PointForce("link3", [0.3, 0, 0], [0, 12.0, 0])], planar).local_wrenches(data, 0.2)
    assert single is not None
    np.testing.assert_allclose(wrenches, single, atol=1e-12)


def test_force_on_a_link_fixed_to_the_world_does_nothing(planar: Robot) -> None:
    bound = bind_disturbances([PointForce("base", [0, 0, 0], [100.0, 0, 0])], planar)
    model, data = planar.model, planar.model.createData()
    q = np.array([0.1, 0.2, 0.3])
    pin.forwardKinematics(model, data, q)
    assert bound.external_forces(data, 0.0) is None
    assert np.array_equal(bound.equivalent_torque(model, data, q, 0.0), np.zeros(3))
