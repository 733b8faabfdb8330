"""SO(3) maps used by the pose task's orientation error."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nsppc.control.so3 import exp3, hat, inv_left_jacobian, inv_left_jacobian_dot, log3

vectors = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=100, deadline=None)
@given(phi=vectors)
def test_log_inverts_exp(phi: np.ndarray) -> None:
    if np.linalg.norm(phi) > 3.1:
        return
    R = exp3(phi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(log3(R), phi, atol=1e-9)


def test_log_near_pi() -> None:
    phi = np.array([0.0, 0.0, np.pi - 1e-6])
    np.testing.assert_allclose(log3(exp3(phi)), phi, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(phi=vectors, w=vectors)
def test_inverse_left_jacobian_maps_angular_velocity_to_phi_dot(phi: np.ndarray, w: np.ndarray) -> None:
    if np.linalg.norm(phi) > 2.5:
        return
    h = 1e-6
    R = exp3(phi)
    phi_plus = log3(exp3(h * w) @ R)  # rotating with world angular velocity w for time h
    phi_minus = log3(exp3(-h * w) @ R)
    np.testing.assert_allclose((phi_plus - phi_minus) / (2 * h), inv_left_jacobian(phi) @ w, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(phi=vectors, phi_dot=vectors)
def test_inverse_left_jacobian_dot_matches_finite_differences(phi: np.ndarray, phi_dot: np.ndarray) -> None:
    if np.linalg.norm(phi) > 2.5:
        return
    h = 1e-6
    fd = (inv_left_jacobian(phi + h * phi_dot) - inv_left_jacobian(phi - h * phi_dot)) / (2 * h)
    np.testing.assert_allclose(inv_left_jacobian_dot(phi, phi_dot), fd, atol=1e-6)


def test_hat_is_the_cross_product() -> None:
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.1, -1.0])
    np.testing.assert_allclose(hat(a) @ b, np.cross(a, b))
