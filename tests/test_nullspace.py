"""Identities of the inertia-weighted decomposition (paper eqs. 6–10) and its analytic derivatives."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nsppc.control.nullspace import NullSpaceBasis, align_basis


def random_problem(seed: int, m: int, n: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(m, n))
    A = rng.normal(size=(n, n))
    M = A @ A.T + 0.5 * np.eye(n)
    B = rng.normal(size=(n, n))
    Mdot = B + B.T
    Jdot = rng.normal(size=(m, n))
    v = rng.normal(size=n)
    return J, M, Mdot, Jdot, v


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 6), extra=st.integers(1, 5))
def test_decomposition_identities(seed: int, m: int, extra: int) -> None:
    n = m + extra
    J, M, Mdot, Jdot, v = random_problem(seed, m, n)
    if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:  # keep to well-conditioned full-rank J
        return
    dec = NullSpaceBasis().decompose(M, np.linalg.inv(M), Mdot, J, Jdot, v)
    Z, Zs, Js = dec.Z, dec.Zsharp, dec.Jsharp
    r = n - m
    tol = 1e-8 * max(1.0, np.linalg.cond(M))
    assert Z.shape == (n, r)
    np.testing.assert_allclose(J @ Z, 0.0, atol=tol)
    np.testing.assert_allclose(Z.T @ Z, np.eye(r), atol=1e-10)
    np.testing.assert_allclose(J @ Js, np.eye(m), atol=tol)
    np.testing.assert_allclose(Zs @ Z, np.eye(r), atol=tol)
    np.testing.assert_allclose(Zs @ Js, 0.0, atol=tol)
    np.testing.assert_allclose(Js @ J + Z @ Zs, np.eye(n), atol=tol)
    np.testing.assert_allclose(dec.Mx, np.linalg.inv(J @ np.linalg.inv(M) @ J.T), rtol=1e-8, atol=tol)
    np.testing.assert_allclose(dec.Mlam, Z.T @ M @ Z, rtol=1e-10, atol=tol)
    # q̇ = J# ẋ + Z λ (eq. 10)
    np.testing.assert_allclose(Js @ (J @ v) + Z @ dec.lam, v, atol=tol)
    # Z stays orthogonal to its derivative and J Ż = −J̇ Z
    np.testing.assert_allclose(Z.T @ dec.Zdot, 0.0, atol=tol)
    np.testing.assert_allclose(J @ dec.Zdot, -Jdot @ Z, atol=tol)


def smooth_path(t: float, n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """J(t), J̇(t), M(t), Ṁ(t) along a smooth path (analytic derivatives)."""
    rng = np.random.default_rng(7)
    J0, J1 = rng.normal(size=(m, n)), rng.normal(size=(m, n))
    A0, A1 = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    J = J0 + np.sin(t) * J1
    Jdot = np.cos(t) * J1
    A = A0 + np.sin(2 * t) * A1
    Adot = 2 * np.cos(2 * t) * A1
    M = A @ A.T + np.eye(n)
    Mdot = Adot @ A.T + A @ Adot.T
    return J, Jdot, M, Mdot


def test_analytic_derivatives_match_finite_differences_along_a_path() -> None:
    n, m, h = 7, 3, 1e-5
    basis = NullSpaceBasis()
    v = np.linspace(-1.0, 1.0, n)
    decs = {}
    # walk the path with a small step so the basis stays continuous, then difference around t = 0.5
    times = 0.5 + h * np.arange(-2, 3)
    for t in np.linspace(0.0, times[0], 2001)[:-1]:
        J, Jdot, M, Mdot = smooth_path(t, n, m)
        basis.decompose(M, np.linalg.inv(M), Mdot, J, Jdot, v)
    for t in times:
        J, Jdot, M, Mdot = smooth_path(t, n, m)
        decs[t] = basis.decompose(M, np.linalg.inv(M), Mdot, J, Jdot, v)
    tm, t0, tp = times[1], times[2], times[3]
    d0 = decs[t0]

    def fd(name: str) -> np.ndarray:
        return (getattr(decs[tp], name) - getattr(decs[tm], name)) / (tp - tm)

    scale = np.linalg.norm(d0.Zdot)
    assert scale > 0.1  # the basis really moves along this path
    np.testing.assert_allclose(fd("Z"), d0.Zdot, atol=1e-5 * scale)
    np.testing.assert_allclose(fd("Mx"), d0.Mx_dot, rtol=1e-5, atol=1e-6 * np.linalg.norm(d0.Mx_dot))
    np.testing.assert_allclose(fd("Mlam"), d0.Mlam_dot, atol=1e-5 * np.linalg.norm(d0.Mlam_dot))
    np.testing.assert_allclose(fd("Zsharp") @ v, d0.Zsharp_dot_v, atol=1e-5 * np.linalg.norm(d0.Zsharp_dot_v))


def test_raw_svd_basis_is_not_continuous_but_the_aligned_one_is() -> None:
    n, m = 7, 3
    basis = NullSpaceBasis()
    v = np.zeros(n)
    previous_raw = previous = None
    raw_jumps = aligned_jumps = 0.0
    for t in np.linspace(0.0, 3.0, 3001):
        J, Jdot, M, Mdot = smooth_path(t, n, m)
        raw = np.linalg.svd(J)[2][m:].T
        Z = basis.decompose(M, np.linalg.inv(M), Mdot, J, Jdot, v).Z
        if previous is not None and previous_raw is not None:
            raw_jumps = max(raw_jumps, float(np.linalg.norm(raw - previous_raw)))
            aligned_jumps = max(aligned_jumps, float(np.linalg.norm(Z - previous)))
        previous_raw, previous = raw, Z
    assert raw_jumps > 0.5  # the SVD flips or rotates its basis somewhere on this path
    assert aligned_jumps < 0.01  # step 1 ms of path: the aligned basis moves by O(dt)


def test_align_basis_keeps_the_span_and_orthonormality() -> None:
    rng = np.random.default_rng(3)
    Z, _ = np.linalg.qr(rng.normal(size=(6, 3)))
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    target = Z @ Q
    aligned = align_basis(Z, target)
    np.testing.assert_allclose(aligned, target, atol=1e-12)
    np.testing.assert_allclose(aligned.T @ aligned, np.eye(3), atol=1e-12)


def test_singular_jacobian_gives_finite_damped_terms() -> None:
    J = np.array([[0.0, 0.0, 0.0], [3.6, 2.0, 0.7]])  # the planar arm stretched out along x
    M = np.diag([100.0, 50.0, 10.0])
    dec = NullSpaceBasis().decompose(M, np.linalg.inv(M), np.zeros((3, 3)), J, np.ones((2, 3)), np.ones(3))
    for name in ("Z", "Zdot", "Zsharp", "Jsharp", "Mx", "Mx_dot", "Mlam_inv", "Zsharp_dot_v"):
        assert np.all(np.isfinite(getattr(dec, name))), name
    assert dec.sigma_min < 1e-12
    assert dec.damping > 0
