"""The controller's online estimate of the rotor inertia its model lacks (docs/derivation.md §5.1; issue 25, item 5)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ROOT
from nsppc.config import parse_config
from nsppc.control.ppc import PPCController
from nsppc.control.ppc.armature import ArmatureEstimator, rls_kernel
from nsppc.control.ppc.observers import MomentumObserver, momentum_residual
from nsppc.control.reference import RefSample
from nsppc.experiment import build_scenario, run_scenario
from nsppc.model.robot import Robot

#: A reference at rest: nothing is fitted.
AT_REST = RefSample(np.zeros(3), np.zeros(3), np.zeros(3))


@settings(max_examples=25, deadline=None)
@given(A=st.floats(0.0, 2.0), D=st.floats(0.0, 50.0), c=st.floats(-5.0, 5.0), seed=st.integers(0, 2**16))
def test_the_fit_recovers_inertia_damping_and_rest_from_exciting_data(A: float, D: float, c: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    P0 = np.array([1.0, 100.0, 1.0e4])
    theta, P = np.zeros((1, 3)), np.diag(P0)[None].copy()
    for _ in range(3000):
        phi = np.array([[rng.normal(0.0, 3.0), rng.normal(0.0, 1.0), 1.0]])
        rls_kernel(theta, P, phi, phi @ np.array([A, D, c]), 0.999, P0)
    np.testing.assert_allclose(theta[0], [A, D, c], atol=1e-4 * (1 + abs(D) + abs(c)))  # the prior, forgotten
    assert np.trace(P[0]) <= P0.sum() + 1e-9


def test_without_excitation_the_covariance_stays_bounded_and_the_estimate_still() -> None:
    theta, P0 = np.array([[0.3, 2.0, 1.0]]), np.array([1.0, 100.0, 1.0e4])
    P = np.diag(P0)[None].copy()
    for _ in range(100_000):  # 100 s of holding still: the regressors are [0, 0, 1], the rest does not change
        rls_kernel(theta, P, np.array([[0.0, 0.0, 1.0]]), np.array([1.0]), 0.9995, P0)
    np.testing.assert_allclose(theta[0], [0.3, 2.0, 1.0])
    assert np.all(np.isfinite(P)) and np.trace(P[0]) <= P0.sum() + 1e-9


def test_a_changed_estimate_moves_the_observers_momentum_not_its_residual(panda: Robot) -> None:
    robot = panda.copy()
    estimator = ArmatureEstimator(robot, 50.0, 2.0, 5.0)
    observer = MomentumObserver(50.0, robot.nv)
    q, v = np.zeros(robot.nv), np.linspace(-1.0, 1.0, robot.nv)
    observer.reset(robot.terms(q, v))
    estimator.reset(robot, v)
    estimator.theta[:, 0] = 0.4  # as a fit would have it
    before = momentum_residual(observer).copy()
    p0 = observer.state.p0.copy()
    estimator.step(robot, observer, v, 1e-3, AT_REST)
    np.testing.assert_allclose(robot.model.armature, 0.4)
    np.testing.assert_allclose(observer.state.p0 - p0, 0.4 * v)  # p(0) moved by ΔÂ q̇: p − p(0) unchanged
    np.testing.assert_array_equal(momentum_residual(observer), before)
    estimator.theta[:, 0] = [-1.0, 9.0, 0.1, 0.1, 0.1, 0.1, 0.1]
    estimator.step(robot, observer, v, 1e-3, AT_REST)
    np.testing.assert_allclose(robot.model.armature, [0.0, 5.0, 0.1, 0.1, 0.1, 0.1, 0.1])  # within [0, A_max]
    estimator.reset(robot, v)
    assert np.all(robot.model.armature == 0.0)


def panda_push(plant: dict[str, Any], duration: float, **controller: Any) -> Any:
    data = yaml.safe_load((ROOT / "configs" / "panda_push.yaml").read_text())
    data["simulation"].update(plant=plant, duration=duration)
    data["controller"].update(controller)
    return build_scenario(parse_config(data, ROOT / "configs", "test"))


def test_ppc_identifies_the_rotor_inertia_of_its_plant_and_holds() -> None:
    # The plant of issue 25's first finding: rotor inertia 0.1 kg m² and damping 1 N m s/rad on every joint. Two
    # moves and holds (8 s): the default holds inside its funnel and has put most of the inertia in its model.
    scenario = panda_push({"armature": 0.1, "damping": 1.0}, 8.0)
    result = run_scenario(scenario)
    assert result.metrics.funnel_violations == 0 and not result.metrics.diverged
    assert result.metrics.peak_hold_error < 3e-4
    assert result.metrics.max_torque < 100.0
    controller = scenario.controller
    assert isinstance(controller, PPCController) and controller.armature is not None
    estimate = controller.armature.estimate
    assert np.all(estimate >= 0.0) and np.all(estimate <= 5.0)
    assert 0.05 < float(np.median(estimate)) < 0.2  # within a factor 2 of 0.1 on most joints
    np.testing.assert_allclose(scenario.robot.model.armature, estimate)  # the law's M is M + Â


@pytest.mark.parametrize("memory", [None, 2.0])
def test_on_a_plant_equal_to_the_model_the_estimate_adds_nothing_worth_having(memory: float | None) -> None:
    scenario = panda_push({}, 8.0, armature_memory=memory)
    result = run_scenario(scenario)
    assert result.metrics.funnel_violations == 0 and result.metrics.peak_hold_error < 6e-5
    controller = scenario.controller
    assert isinstance(controller, PPCController)
    if memory is None:
        assert controller.armature is None and np.all(scenario.robot.model.armature == 0.0)
    else:
        assert controller.armature is not None and np.max(controller.armature.estimate) < 0.02
