"""The disturbance observers (nsppc.control.ppc.observers) against the laws of docs/derivation.md §5."""

from __future__ import annotations

import numpy as np

from nsppc.control.ppc.observers import (
    ADAPTIVE,
    MOMENTUM,
    NONE,
    AdaptiveObserver,
    MomentumObserver,
    NoObserver,
    estimate_kernel,
    undo_kernel,
    update_kernel,
)
from nsppc.model.robot import Robot


def test_the_adaptive_law_is_an_euler_step_of_eq_31_and_can_be_taken_back() -> None:
    rng = np.random.default_rng(1)
    n, m, dt = 4, 2, 1e-3
    A = rng.normal(size=(n, n))
    Gamma_inv = A @ A.T + np.eye(n)
    observer = AdaptiveObserver(Gamma_inv)
    state = observer.state
    J_sharp, z = rng.normal(size=(n, m)), rng.normal(size=m)
    before = rng.normal(size=n)
    state.tau_hat[:] = before
    unused = np.zeros(n)
    update_kernel(ADAPTIVE, state, Gamma_inv, 0.0, dt, J_sharp, z, unused, unused, unused)
    np.testing.assert_allclose(observer.estimate, before - dt * Gamma_inv @ J_sharp @ z, rtol=1e-13)  # eq. (31)
    undo_kernel(ADAPTIVE, state)
    np.testing.assert_array_equal(observer.estimate, before)


def test_the_momentum_residual_filters_a_constant_external_torque() -> None:
    """On the plant ``M q̈ + C q̇ + g + τ_d = τ``, the residual's estimate ``τ̂ = −r`` tends to ``τ_d`` at ``K_O``."""
    robot = Robot.from_example("panda", task="xyz")
    n, dt, K_O = robot.nv, 1e-4, 50.0
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    v = 0.1 * np.ones(n)
    tau_d = np.array([3.0, -2.0, 1.0, 0.5, -0.5, 0.2, 0.1])
    observer = MomentumObserver(K_O, n)
    observer.reset(robot.terms(q, v))
    tau = np.zeros(n)
    errors = []
    for k in range(4000):  # 0.4 s = 20 time constants
        terms = robot.terms(q, v)
        drift = terms.C.T @ v - terms.g  # Cᵀq̇ − g
        update_kernel(MOMENTUM, observer.state, np.zeros((n, n)), K_O, 0.0 if k == 0 else dt, np.zeros((n, 1)),
                      np.zeros(1), terms.M @ v, drift, tau)  # fmt: skip
        errors.append(np.linalg.norm(observer.estimate - tau_d))
        tau = terms.g + terms.C @ v - 2.0 * (v - 0.1)  # any applied torque: the observer sees it
        qdd = np.linalg.solve(terms.M, tau - terms.C @ v - terms.g - tau_d)
        v = v + dt * qdd
        q = robot.integrate(q, dt * v)
    assert errors[0] > 0.9 * np.linalg.norm(tau_d)
    # first order at K_O: after one time constant (200 steps) the error is about e^-1 of the start
    assert 0.3 < errors[200] / errors[0] < 0.45
    assert errors[-1] < 1e-3 * errors[0]
    kept = [array.copy() for array in observer.state]
    undo_kernel(MOMENTUM, observer.state)  # the momentum observer integrates the applied torque: nothing to undo
    for array, before_undo in zip(observer.state, kept, strict=True):
        np.testing.assert_array_equal(array, before_undo)


def test_no_observer_estimates_zero() -> None:
    observer = NoObserver(3)
    out = np.ones(3)
    estimate_kernel(NONE, observer.state, out)
    np.testing.assert_array_equal(out, 0.0)
    assert observer.kind == NONE and observer.rate == 0.0
    np.testing.assert_array_equal(observer.gain_matrix, 0.0)
