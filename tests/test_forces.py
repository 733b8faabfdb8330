"""Point forces written in place as Pinocchio's fext, and their joint-torque equivalent, against references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from nsppc.model.robot import Robot
from nsppc.sim.disturbances import PointForce, Window, Windows, bind_disturbances

PLANAR_URDF = Path(__file__).resolve().parents[1] / "urdf" / "planar3" / "planar3.urdf"


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.from_example("panda", task="xyz")


def pushes() -> list[PointForce]:
    return [
        PointForce("panda_link4", [0.0, 0.1, 0.0], [0.0, 20.0, -5.0], torque=[1.0, 0.0, 2.0]),
        PointForce("panda_link4", [0.05, 0.0, 0.02], [3.0, 0.0, 1.0], window=Window(0.5, 1.0, ramp=0.2)),  # same joint
        PointForce("panda_hand", [0.02, -0.03, 0.05], [-4.0, 2.0, 8.0], window=Windows(((0.0, 0.3), (0.7, 2.0)))),
    ]


def test_fext_in_place_equals_the_numpy_wrenches(panda: Robot) -> None:
    bound = bind_disturbances(pushes(), panda)
    model, data, reference = panda.model, panda.model.createData(), panda.model.createData()
    terms = bound.point_force_terms(model, data)
    rng = np.random.default_rng(2)
    for t in (0.1, 0.4, 0.6, 0.75, 1.5, 0.2, 0.65):
        q = rng.uniform(-1.5, 1.5, model.nq)
        fext = terms.external_forces(q, t)
        assert fext is terms.fext and len(fext) == model.njoints
        pin.forwardKinematics(model, reference, q)
        wrenches = bound.local_wrenches(reference, t)
        assert wrenches is not None
        got = np.array([force.vector for force in fext])
        np.testing.assert_allclose(got, wrenches, rtol=1e-12, atol=1e-12)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
        np.testing.assert_allclose(
            pin.aba(model, data, q, v, tau, fext),
            pin.aba(model, reference, q, v, tau, bound.external_forces(reference, t)),
            rtol=1e-10,
            atol=1e-10,
        )


def test_no_fext_while_no_force_acts(panda: Robot) -> None:
    bound = bind_disturbances([PointForce("panda_link4", [0, 0, 0], [0, 20, 0], window=Window(1.0, 2.0))], panda)
    terms = bound.point_force_terms(panda.model, panda.model.createData())
    q = panda.neutral()
    assert terms.external_forces(q, 0.5) is None and not terms.active(0.5)
    assert terms.external_forces(q, 1.5) is not None and terms.active(1.5)
    tau_joint = np.arange(7.0)
    np.testing.assert_array_equal(terms.equivalent_torque(q, tau_joint, 2.5), tau_joint)


def test_equivalent_torque_equals_the_local_jacobian_transpose(panda: Robot) -> None:
    bound = bind_disturbances(pushes(), panda)
    model, data, reference = panda.model, panda.model.createData(), panda.model.createData()
    terms = bound.point_force_terms(model, data)
    rng = np.random.default_rng(8)
    for t in (0.1, 0.4, 0.6, 0.75, 1.5):
        q = rng.uniform(-1.5, 1.5, model.nq)
        tau_joint = rng.normal(size=model.nv)
        pin.computeJointJacobians(model, reference, q)
        wrenches = bound.local_wrenches(reference, t)
        assert wrenches is not None
        expected = tau_joint.copy()
        for joint in range(1, model.njoints):
            expected -= pin.getJointJacobian(model, reference, joint, pin.LOCAL).T @ wrenches[joint]
        got = terms.equivalent_torque(q, tau_joint, t)
        assert got is not tau_joint
        np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)
