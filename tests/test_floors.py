"""The Pinocchio references of the step timing make the calls they claim (no timing is asserted)."""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from nsppc import Robot
from nsppc.bench.floors import floor_calls, physics_aba_calls, pinocchio_calls
from nsppc.bench.speed import PANDA_READY
from nsppc.control.ppc import PPCController, PPCParams
from nsppc.control.reference import Setpoints
from nsppc.errors import NsppcWarning
from nsppc.sim.disturbances import JointTorque
from nsppc.sim.simulator import Simulator

PLANAR = Path(__file__).parents[1] / "urdf/planar3/planar3.urdf"


def _planar() -> tuple[Robot, np.ndarray[Any, Any]]:
    robot = Robot.from_urdf(PLANAR, "ee", "xy", gravity=[0.0, -9.81, 0.0])
    return robot, robot.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])


def _panda_xyz() -> tuple[Robot, np.ndarray[Any, Any]]:
    return Robot.from_example("panda", task="xyz"), np.array(PANDA_READY)


def _panda_pose() -> tuple[Robot, np.ndarray[Any, Any]]:
    return Robot.from_example("panda", task="pose"), np.array(PANDA_READY)


CASES = {"planar": _planar, "xyz": _panda_xyz, "pose": _panda_pose}


def _count_calls(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """Replace every function of the ``pinocchio`` module by one that counts its calls.

    A call is counted by the function's name, followed by the convention (``aba[WORLD]``) when one is passed.
    """
    counts: Counter[str] = Counter()
    function = type(pin.aba)

    def counting(name: str, wrapped: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            conventions = [str(a).rsplit(".", 1)[-1] for a in args if isinstance(a, pin.Convention)]
            counts[f"{name}[{conventions[0]}]" if conventions else name] += 1
            return wrapped(*args, **kwargs)

        return call

    for name in dir(pin):
        value = getattr(pin, name)
        if isinstance(value, function):
            monkeypatch.setattr(pin, name, counting(name, value))
    return counts


@pytest.mark.parametrize(
    ("case", "integrator", "physics_dt"),
    [("planar", "euler", None), ("xyz", "euler", None), ("pose", "euler", None), ("planar", "rk4", 5e-4)],
)
def test_pinocchio_calls_are_exactly_those_of_a_control_and_a_physics_step(
    monkeypatch: pytest.MonkeyPatch, case: str, integrator: str, physics_dt: float | None
) -> None:
    robot, q = CASES[case]()
    h = 1e-3
    counts = _count_calls(monkeypatch)  # before the simulator binds its physics
    reference = Setpoints(np.array([robot.task_position(q) + 0.01]), move_time=1e6, hold_time=1.0)
    controller = PPCController(robot, reference, PPCParams(control_period=h))
    simulator = Simulator(robot, h, physics_dt, integrator=integrator)  # type: ignore[arg-type]
    v = np.full(robot.nv, 0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NsppcWarning)
        controller.reset(0.0, q, v)
    state = (q, v)
    for k in range(3):  # the calls of the third step, after any first-step work
        counts.clear()
        tau = controller.compute(k * h, *state).tau
        state = simulator.step(*state, tau, k * h)
    step_calls = dict(counts)
    reference_calls = pinocchio_calls(robot, simulator, q, v)
    counts.clear()
    reference_calls()
    assert dict(counts) == step_calls
    n_aba = physics_aba_calls(simulator)
    assert n_aba == (1 if integrator == "euler" else 8)
    assert step_calls == {
        "computeCoriolisMatrix": 1,
        "crba[WORLD]": 1,
        "computeGeneralizedGravity": 1,
        "aba[WORLD]": n_aba,
    }


def test_pinocchio_calls_compute_the_step_s_terms() -> None:
    robot, q = _panda_pose()
    simulator = Simulator(robot, 1e-3, integrator="euler")
    v = np.linspace(-0.2, 0.2, robot.nv)
    M, C, g, a = pinocchio_calls(robot, simulator, q, v)()
    M_ref, C_ref, g_ref = robot.dynamics_terms(q, v)
    np.testing.assert_allclose(M, M_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(C, C_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a, simulator.acceleration(q, v, np.zeros(robot.nv)), rtol=1e-12, atol=1e-12)


def test_floor_calls_keep_their_definition(monkeypatch: pytest.MonkeyPatch) -> None:
    robot, q = _planar()
    floor = floor_calls(robot, q, np.zeros(robot.nv), 1e-3)
    counts = _count_calls(monkeypatch)
    floor()
    assert dict(counts) == {
        name: 1
        for name in (
            "computeAllTerms",
            "getFrameJacobian",
            "getFrameClassicalAcceleration",
            "computeMinverse",
            "aba",
            "integrate",
        )
    }


def test_pinocchio_calls_refuse_a_simulator_with_disturbances() -> None:
    robot, _ = _planar()
    simulator = Simulator(robot, 1e-3, disturbances=[JointTorque([1.0, 0.0, 0.0])])
    with pytest.raises(ValueError, match="no disturbances"):
        physics_aba_calls(simulator)
