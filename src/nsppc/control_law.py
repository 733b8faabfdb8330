"""The PPC control step as one compiled kernel on the arrays it is handed (see :mod:`nsppc.ppc`).

:func:`control_step` runs everything after the Pinocchio passes: the task error, the funnel, the null-space basis,
the decomposition, the observer, the torque and the diagnostics. It is the only implementation of the control law
(``docs/derivation.md`` §12 derives the form used here); :class:`nsppc.ppc.PPCController` owns the state and calls it.

The null space is handled in joint space, without r × r matrices. With ``Q₁`` an orthonormal basis of the row space
of ``J_e`` (from the QR factorization that also gives ``Z``), the null-space projected inverse inertia is

    ``N = Z Mλ⁻¹ Zᵀ = M⁻¹ − M⁻¹ Q₁ (Q₁ᵀ M⁻¹ Q₁)⁻¹ Q₁ᵀ M⁻¹``,

finite at a singular ``J`` (``Q₁`` stays orthonormal), and every r-space product of eq. (32) becomes an n-vector:
``Z λ = N M q̇``, ``Z Mλ⁻¹ Zᵀ y = N y``, ``Ṁλ λ = Zᵀ w`` with ``w = −J̇ᵀ J⁺ᵀ M Zλ + M Ż λ + Ṁ Zλ`` and
``Ż λ = −J⁺ J̇ Zλ``. The cost is O(n² m) instead of O(n² r + n r² + r³).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .funnel import bounds_kernel, rho_kernel, transform_kernel
from .linalg import (
    cholesky,
    cholesky_solve,
    kernel,
    smallest_singular_value,
    spd_inverse,
    symmetric_eig,
    t_times,
    times,
)
from .nullspace import basis_kernel, damping_kernel
from .observers import estimate_kernel, undo_kernel, update_kernel
from .task import error_kernel

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: :func:`control_step` returns: the torque is in ``tau``.
DONE = 0
#: :func:`control_step` returns: the error left the funnel and the recovery is ``"widen"``; nothing was updated.
OUTSIDE = 1

# Entries of the ``scalars`` argument of control_step.
(T, DT, T0, DECAY, DELTA, CLAMP, FOLLOW, K1, KP_RATE, FIXED_KP, NULL_RATE, FIXED_KLAM, THRESHOLD, MAX_DAMPING,
 OBSERVER, OBSERVER_RATE, SEGMENT, WIDENINGS) = range(18)  # fmt: skip
N_SCALARS = 18


def diagnostics_layout(n: int, m: int) -> dict[str, tuple[int, int]]:
    """Where each diagnostic of :class:`nsppc.ppc.PPCController` lies in the flat vector: name → (start, size).

    A size of 0 marks a scalar (one entry, read as a float).
    """
    r = n - m
    sizes = [
        ("e", m), ("rho", m), ("lower", m), ("upper", m), ("xi", m), ("z", m), ("lam", r), ("tau_hat", n),
        ("task_force_hat", m), ("margin", 0), ("inside", 0), ("V", 0), ("V_null", 0), ("sigma_min", 0),
        ("singular", 0), ("segment", 0), ("widenings", 0), ("saturated", 0),
    ]  # fmt: skip
    layout, start = {}, 0
    for name, size in sizes:
        layout[name] = (start, size)
        start += max(size, 1)
    return layout


def diagnostics_size(n: int, m: int) -> int:
    """Length of the flat diagnostics vector."""
    start, size = list(diagnostics_layout(n, m).values())[-1]
    return start + max(size, 1)


@kernel
def _symmetric_times(C: FloatArray, y: FloatArray, out: FloatArray) -> None:
    """``out = Ṁ y = (C + Cᵀ) y``."""
    n = y.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += (C[i, j] + C[j, i]) * y[j]
        out[i] = s


@kernel
def _null_projected(Minv: FloatArray, Y1: FloatArray, Ls: FloatArray, y: FloatArray) -> FloatArray:
    """``N y = M⁻¹ y − Y₁ S⁻¹ Y₁ᵀ y`` with ``Y₁ = M⁻¹ Q₁`` and ``S = Q₁ᵀ M⁻¹ Q₁ = Ls Lsᵀ``."""
    out = times(Minv, y)
    c = t_times(Y1, y)
    cholesky_solve(Ls, c, c)
    for i in range(out.shape[0]):
        for a in range(c.shape[0]):
            out[i] -= Y1[i, a] * c[a]
    return out


@kernel
def control_step(
    M: FloatArray,
    Minv: FloatArray,
    C: FloatArray,
    nle: FloatArray,
    J6: FloatArray,
    J6dot: FloatArray,
    position: FloatArray,
    rotation: FloatArray,
    v: FloatArray,
    q_tilde: FloatArray,
    x_d: FloatArray,
    xdot_d: FloatArray,
    xddot_d: FloatArray,
    R_d: FloatArray,
    w_d: FloatArray,
    wdot_d: FloatArray,
    scalars: FloatArray,
    funnel: FloatArray,
    gains: FloatArray,
    Gamma_inv: FloatArray,
    Kv: FloatArray,
    observer: FloatArray,
    tau_previous: FloatArray,
    Z: FloatArray,
    tau: FloatArray,
    diagnostics: FloatArray,
) -> int:
    """One PPC step: the torque into ``tau`` and the diagnostics into ``diagnostics``.

    Args:
        M: Joint inertia ``(n, n)`` [kg m²].
        Minv: Its inverse.
        C: The Coriolis matrix (``Ṁ = C + Cᵀ``).
        nle: ``C q̇ + g`` ``(n,)`` [N m].
        J6: The end-effector frame's world-aligned Jacobian ``(6, n)``; the task uses its first m rows.
        J6dot: Its time variation.
        position: End-effector position ``(3,)`` [m].
        rotation: End-effector orientation ``(3, 3)``.
        v: Measured joint velocity ``(n,)`` [rad/s].
        q_tilde: Posture error ``q ⊖ q_d`` ``(n,)`` [rad].
        x_d: Reference position rows ``(k,)`` [m].
        xdot_d: Its velocity [m/s].
        xddot_d: Its acceleration [m/s²].
        R_d: Reference orientation ``(3, 3)`` (pose task; anything otherwise).
        w_d: Reference angular velocity ``(3,)`` [rad/s].
        wdot_d: Reference angular acceleration ``(3,)`` [rad/s²].
        scalars: Time, gains and flags, indexed by :data:`T` … :data:`WIDENINGS`.
        funnel: Rows ``ρ0``, ``ρ∞``, branch sign of the active funnel ``(3, m)``.
        gains: ``P`` (m), ``Kp`` (m × m, used if ``FIXED_KP``), ``Klam`` (r × r, used if ``FIXED_KLAM``), torque
            limits (n; ``inf`` for none), flat.
        Gamma_inv: ``Γ⁻¹`` of the adaptive observer ``(n, n)``.
        Kv: The posture stiffness ``(n, n)`` [N m/rad].
        observer: The observer's state rows, advanced in place (see :mod:`nsppc.observers`).
        tau_previous: The torque applied since the previous step ``(n,)`` [N m]; overwritten with ``tau``.
        Z: In: the previous null-space basis (read if ``FOLLOW``); out: the new one ``(n, r)``.
        tau: Out: the torque ``(n,)`` [N m].
        diagnostics: Out: see :func:`diagnostics_layout`.

    Returns:
        :data:`DONE`, or :data:`OUTSIDE` when the error left the funnel and ``CLAMP`` is off (nothing updated).
    """
    n = v.shape[0]
    m = funnel.shape[1]
    r = n - m
    t, dt = scalars[T], scalars[DT]
    J, Jdot = J6[:m], J6dot[:m]

    # Task error (task.error_kernel), funnel (eq. 19) and transformed error (eqs. 22-24)
    e, edot, bias = np.empty(m), np.empty(m), np.empty(m)
    Je, Jedot = np.empty((m, n)), np.empty((m, n))
    error_kernel(J, Jdot, position, rotation, v, x_d, xdot_d, xddot_d, R_d, w_d, wdot_d, e, edot, Je, Jedot, bias)
    rho, rho_dot, rho_ddot = np.empty(m), np.empty(m), np.empty(m)
    rho_kernel(t, scalars[T0], funnel[0], funnel[1], scalars[DECAY], rho, rho_dot, rho_ddot)
    xi, slope, margin = np.empty(m), np.empty(m), np.empty(m)
    inside = transform_kernel(e, rho, funnel[2], scalars[DELTA], xi, slope, margin)
    if not inside and scalars[CLAMP] == 0.0:
        diagnostics[7 * m + r + n] = np.min(margin)  # the "margin" entry: how far outside, for the caller
        return OUTSIDE
    k1 = scalars[K1]
    z, target = np.empty(m), np.empty(m)  # target: ë_d − b, the task acceleration wanted before feedback
    for i in range(m):
        ratio = rho_dot[i] / rho[i]
        edot_d = e[i] * ratio - k1 * rho[i] * xi[i]  # eq. (28) with −k1
        xi_dot = slope[i] * (edot[i] - e[i] * ratio) / rho[i]  # eq. (24)
        edot_d_dot = edot[i] * ratio + e[i] * (rho_ddot[i] / rho[i] - ratio * ratio)
        edot_d_dot -= k1 * rho_dot[i] * xi[i] + k1 * rho[i] * xi_dot
        z[i] = edot[i] - edot_d  # eq. (25)
        target[i] = edot_d_dot - bias[i]

    # Null-space basis (aligned to the previous one) and the decomposition (eqs. 6-10)
    Q, R = np.empty((n, n)), np.empty((m, m))
    basis_kernel(Je, Z, scalars[FOLLOW] != 0.0, Q, R)
    sigma_min = smallest_singular_value(R, np.empty((m, m)))
    mu2 = damping_kernel(sigma_min, scalars[THRESHOLD], scalars[MAX_DAMPING])
    Y = np.zeros((n, m))  # M⁻¹ J_eᵀ
    Y1 = np.zeros((n, m))  # M⁻¹ Q₁
    for i in range(n):
        for a in range(m):
            s, s1 = 0.0, 0.0
            for j in range(n):
                s += Minv[i, j] * Je[a, j]
                s1 += Minv[i, j] * Q[j, a]
            Y[i, a], Y1[i, a] = s, s1
    A = np.zeros((m, m))  # J M⁻¹ Jᵀ (+ damping), S = Q₁ᵀ M⁻¹ Q₁, G = J Jᵀ + μ²
    S = np.zeros((m, m))
    G = np.zeros((m, m))
    for a in range(m):
        for b in range(m):
            sa, ss, sg = 0.0, 0.0, 0.0
            for j in range(n):
                sa += Je[a, j] * Y[j, b]
                ss += Q[j, a] * Y1[j, b]
                sg += Je[a, j] * Je[b, j]
            A[a, b], S[a, b], G[a, b] = sa, ss, sg
    if mu2 > 0.0:
        # ‖M⁻¹‖₂ scales the damping to the inertia, as in nullspace.NullSpaceBasis.decompose
        values, vectors, work = np.empty(n), np.empty((n, n)), np.empty((n, n))
        symmetric_eig(Minv, values, vectors, work)
        for a in range(m):
            A[a, a] += mu2 * np.max(values)
            G[a, a] += mu2
    La, Ls, Lg = np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m))
    cholesky(A, La)
    cholesky(S, Ls)
    cholesky(G, Lg)
    Mx = np.empty((m, m))
    spd_inverse(La, Mx, np.empty(m))
    Jsharp = np.zeros((n, m))  # J# = M⁻¹ Jᵀ Mx (eq. 9)
    for i in range(n):
        for b in range(m):
            s = 0.0
            for a in range(m):
                s += Y[i, a] * Mx[a, b]
            Jsharp[i, b] = s

    # Observer (eq. 31 or the momentum residual), on the torque of the previous step (the last observer row)
    kind = int(scalars[OBSERVER])
    Mv = times(M, v)
    drift = t_times(C, v)  # Cᵀ q̇ − g = Cᵀ q̇ − (nle − C q̇)
    Cv = times(C, v)
    for i in range(n):
        drift[i] -= nle[i] - Cv[i]
    update_kernel(kind, observer, Gamma_inv, scalars[OBSERVER_RATE], dt, Jsharp, z, Mv, drift, tau_previous)
    tau_hat = np.empty(n)
    estimate_kernel(kind, observer, tau_hat)
    task_force_hat = t_times(Jsharp, tau_hat)  # J#ᵀ τ̂ = Mx J M⁻¹ τ̂

    # Task force Mx (ë_c − b), eq. (26) corrected: Mx(ë_d − b) − (½Ṁx + Kp) z − L̇Pξ/ρ + J#ᵀτ̂
    P = gains[:m]
    Mxz = times(Mx, z)
    YMxz = times(Y, Mxz)
    Mdot_y = np.empty(n)
    _symmetric_times(C, YMxz, Mdot_y)
    A_dot_Mxz = times(Jedot, YMxz)  # Ȧ Mx z with Ȧ = d/dt(J M⁻¹ Jᵀ) = J̇Y + (J̇Y)ᵀ − Yᵀ Ṁ Y, Y = M⁻¹Jᵀ
    JdtMxz = t_times(Jedot, Mxz)
    second = t_times(Y, JdtMxz)
    third = t_times(Y, Mdot_y)
    for a in range(m):
        A_dot_Mxz[a] += second[a] - third[a]
    minus_Mx_dot_z = times(Mx, A_dot_Mxz)  # −Ṁx z = Mx Ȧ Mx z
    fixed_kp = scalars[FIXED_KP] != 0.0
    Kp_z = times(gains[m : m + m * m].reshape((m, m)), z) if fixed_kp else scalars[KP_RATE] * Mxz
    Mx_target = times(Mx, target)
    force = np.empty(m)
    for a in range(m):
        barrier = slope[a] * P[a] * xi[a] / rho[a]
        force[a] = Mx_target[a] + 0.5 * minus_Mx_dot_z[a] - Kp_z[a] - barrier + task_force_hat[a]

    # Null space, eq. (32) corrected, in joint space: Z λ̇_c − Z Ż# q̇ = −N y − 2ζω Zλ (module docstring)
    u = _null_projected(Minv, Y1, Ls, Mv)  # Z λ = N M q̇
    Mu = times(M, u)
    Jdu = times(Jedot, u)
    cholesky_solve(Lg, Jdu, Jdu)
    Zdot_lam = t_times(Je, Jdu)  # Ż λ = −J⁺ J̇ Zλ, J⁺ = Jᵀ (J Jᵀ + μ²)⁻¹
    for i in range(n):
        Zdot_lam[i] = -Zdot_lam[i]
    JMu = times(Je, Mu)
    cholesky_solve(Lg, JMu, JMu)  # J⁺ᵀ M Zλ
    JMv = times(Je, Mv)
    cholesky_solve(Lg, JMv, JMv)  # J⁺ᵀ M q̇
    w = times(M, Zdot_lam)  # w = −J̇ᵀ J⁺ᵀ M Zλ + M Ż λ + Ṁ Zλ, so that Ṁλ λ = Zᵀ w
    Jd_JMu = t_times(Jedot, JMu)
    Mdot_u = np.empty(n)
    _symmetric_times(C, u, Mdot_u)
    for i in range(n):
        w[i] += Mdot_u[i] - Jd_JMu[i]
    y = times(Kv, q_tilde)  # y = Kv q̃ − ½ w − J̇ᵀ J⁺ᵀ M q̇ + Ṁ q̇ (+ Z Kλ λ for a fixed Kλ)
    Jd_JMv = t_times(Jedot, JMv)
    Mdot_v = np.empty(n)
    _symmetric_times(C, v, Mdot_v)
    for i in range(n):
        y[i] += -0.5 * w[i] - Jd_JMv[i] + Mdot_v[i]
    lam = t_times(Z, u)  # λ = Zᵀ Zλ
    limits = gains[m + m * m + r * r : m + m * m + r * r + n]
    if scalars[FIXED_KLAM] != 0.0:
        Klam_lam = times(gains[m + m * m : m + m * m + r * r].reshape((r, r)), lam)
        ZKl = times(Z, Klam_lam)
        for i in range(n):
            y[i] += ZKl[i]
        null_rate = 0.0
    else:
        null_rate = scalars[NULL_RATE]  # Kλ = 2ζω Mλ: Z Mλ⁻¹ Kλ λ = 2ζω Zλ
    Ny = _null_projected(Minv, Y1, Ls, y)
    null_acceleration = np.empty(n)
    for i in range(n):
        null_acceleration[i] = -Ny[i] - null_rate * u[i]

    # τ = Jᵀ Mx(ë_c − b) + M (Z λ̇_c − Z Ż# q̇) + C q̇ + g (eqs. 11, 17; M J# = Jᵀ Mx)
    torque = times(M, null_acceleration)
    Jt_force = t_times(Je, force)
    for i in range(n):
        tau[i] = Jt_force[i] + torque[i] + nle[i]
    saturated = False
    for i in range(n):
        if tau[i] > limits[i] or tau[i] < -limits[i]:
            saturated = True
    if saturated:
        # Conditional-integration anti-windup: do not learn from a step whose torque is clipped.
        undo_kernel(kind, observer)
        estimate_kernel(kind, observer, tau_hat)
        new_force_hat = t_times(Jsharp, tau_hat)
        correction = np.empty(m)
        for a in range(m):
            correction[a] = new_force_hat[a] - task_force_hat[a]
            task_force_hat[a] = new_force_hat[a]
        Jt_correction = t_times(Je, correction)
        for i in range(n):
            tau[i] = min(max(tau[i] + Jt_correction[i], -limits[i]), limits[i])
    for i in range(n):
        tau_previous[i] = tau[i]

    # Diagnostics (layout of diagnostics_layout)
    V = 0.0
    for a in range(m):
        V += 0.5 * P[a] * xi[a] * xi[a] + 0.5 * z[a] * Mxz[a]
    Kq = times(Kv, q_tilde)
    V_null = 0.0
    for i in range(n):
        V_null += 0.5 * u[i] * Mu[i] + 0.5 * q_tilde[i] * Kq[i]
    lower, upper = np.empty((1, m)), np.empty((1, m))
    bounds_kernel(funnel[2], scalars[DELTA], rho.reshape((1, m)), lower, upper)
    for a in range(m):
        diagnostics[a] = e[a]
        diagnostics[m + a] = rho[a]
        diagnostics[2 * m + a] = lower[0, a]
        diagnostics[3 * m + a] = upper[0, a]
        diagnostics[4 * m + a] = xi[a]
        diagnostics[5 * m + a] = z[a]
    o = 6 * m
    for c in range(r):
        diagnostics[o + c] = lam[c]
    o += r
    for i in range(n):
        diagnostics[o + i] = tau_hat[i]
    o += n
    for a in range(m):
        diagnostics[o + a] = task_force_hat[a]
    o += m
    smallest_margin = np.inf
    for a in range(m):
        smallest_margin = min(smallest_margin, margin[a])
    diagnostics[o] = smallest_margin
    diagnostics[o + 1] = 1.0 if inside else 0.0
    diagnostics[o + 2] = V
    diagnostics[o + 3] = V_null
    diagnostics[o + 4] = sigma_min
    diagnostics[o + 5] = 1.0 if mu2 > 0.0 else 0.0
    diagnostics[o + 6] = scalars[SEGMENT]
    diagnostics[o + 7] = scalars[WIDENINGS]
    diagnostics[o + 8] = 1.0 if saturated else 0.0
    return DONE
