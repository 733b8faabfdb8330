"""The PPC control step as one compiled kernel on the arrays it is handed (see :mod:`nsppc.control.ppc`).

:func:`control_step` runs everything after the Pinocchio passes: the end-effector frame's terms
(:mod:`nsppc.control.frame`), the task error, the funnel, the null-space basis, the decomposition, the observer, the torque
and the diagnostics. It is the only implementation of the control law (``docs/derivation.md`` §12 derives the form
used here); :class:`nsppc.control.ppc.PPCController` owns the state and calls it.

The null space is handled in joint space, without r × r matrices. With ``Q₁`` an orthonormal basis of the row space
of ``J_e`` (from the QR factorization ``J_eᵀ = Q₁ R`` that also gives ``Z``), the null-space projected inverse
inertia is

    ``N = Z Mλ⁻¹ Zᵀ = M⁻¹ − Y₁ S⁻¹ Y₁ᵀ``,  ``Y₁ = M⁻¹ Q₁``,  ``S = Q₁ᵀ M⁻¹ Q₁``,

finite at a singular ``J`` (``Q₁`` stays orthonormal), and every r-space product of eq. (32) becomes an n-vector:
``Z λ = N M q̇``, ``Z Mλ⁻¹ Zᵀ y = N y``, ``Ṁλ λ = Zᵀ w`` with ``w = −J̇ᵀ J⁺ᵀ M Zλ + M Ż λ + Ṁ Zλ`` and
``Ż λ = −J⁺ J̇ Zλ``. Since ``M Y₁ = Q₁`` and ``Y₁ᵀ M q̇ = Q₁ᵀ q̇``, no product with ``M⁻¹`` is left in them:

    ``Z λ = q̇ − Y₁ S⁻¹ Q₁ᵀ q̇``,  ``M Z λ = M q̇ − Q₁ S⁻¹ Q₁ᵀ q̇``,  ``M N y = y − Q₁ S⁻¹ Y₁ᵀ y``;

and the task terms follow from the same factors: ``M⁻¹ J_eᵀ = Y₁ R``, ``J M⁻¹ Jᵀ = Rᵀ S R``, ``J Jᵀ = Rᵀ R``. So
``M`` is only factorized (Cholesky, for the m columns of ``Y₁``), never inverted: no ``computeMinverse``. The cost
is O(n² m) instead of O(n² r + n r² + r³). All matrices and vectors live in one preallocated ``memory`` vector,
in rows of width m and n (:func:`memory_layout`): the step allocates only the adaptive observer's one vector.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nsppc.control.frame import frame_kernel
from nsppc.control.funnel import bounds_kernel, rho_kernel, transform_kernel
from nsppc.control.linalg import (
    cholesky,
    cholesky_solve,
    inline_kernel,
    kernel,
    spd_inverse,
    symmetric_eig,
    untracked,
    warm_smallest_singular_value,
)
from nsppc.control.nullspace import damping_kernel, null_basis
from nsppc.control.observers import estimate_kernel, undo_kernel, update_kernel
from nsppc.control.task import ERROR_SCRATCH_ROWS, error_kernel

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: :func:`control_step` returns: the torque is in ``tau``.
DONE = 0
#: :func:`control_step` returns: the error left the funnel and the recovery is ``"widen"``; nothing was updated.
OUTSIDE = 1
#: :func:`control_step` returns: the torque is in ``tau`` but the step's Lyapunov value is not finite (a non-finite
#: measurement or reference makes everything non-finite).
NOT_FINITE = 2

# Entries of the ``scalars`` block of the memory.
(T0, DECAY, DELTA, CLAMP, K1, KP_RATE, FIXED_KP, NULL_RATE, FIXED_KLAM, THRESHOLD, MAX_DAMPING, OBSERVER,
 OBSERVER_RATE, WIDENINGS, TASK_DIM, VECTOR_SPACE) = range(16)  # fmt: skip
N_SCALARS = 16

#: The blocks of the memory :func:`control_step` reads and writes, in order (see :func:`memory_layout`).
MEMORY_BLOCKS: tuple[str, ...] = (
    "scalars",
    "P",
    "limits",
    "Klam",
    "tau_previous",
    "tau",
    "diagnostics",
    "narrow",
    "wide",
)
#: Rows of the ``narrow`` block (width m) and of the ``wide`` block (width n) that hold state; the rest is scratch.
FUNNEL_ROWS, KP_ROW = 0, 3  # then the m rows of σ_min's warm start (identity at reset)
# Γ⁻¹ in wide rows [0, n), Kv in [n, 2n), Zᵀ in [2n, 2n + r), the posture q_d in row 2n + r, the frame's support
# (Robot.frame_support) in row 2n + r + 1 and its placement in its parent joint (Robot.frame_in_parent, first three
# columns) in rows [2n + r + 2, 2n + r + 6).
GAMMA_ROW = 0


def diagnostics_layout(n: int, m: int) -> dict[str, tuple[int, int]]:
    """Where each diagnostic of :class:`nsppc.control.ppc.PPCController` lies in the flat vector: name → (start, size).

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
def memory_sizes(n: int, m: int) -> tuple[int, int, int, int, int, int, int, int, int]:
    """Sizes of the blocks of :data:`MEMORY_BLOCKS` for ``n`` joints and a task of dimension ``m``.

    The vectors come first; ``narrow`` (rows of width ``m``: the funnel rows, ``Kp``, then scratch) and ``wide``
    (rows of width ``n``: ``Γ⁻¹``, ``Kv``, the basis ``Zᵀ``, then scratch) are given in entries.
    """
    r = n - m
    diagnostics = 7 * m + r + n + 9  # diagnostics_layout, checked by memory_layout
    narrow_rows = 3 + 2 * m + 27 + 9 * m + 4 * m + 2
    wide_rows = 2 * n + r + 2 + 5 + 7 * m + 4 * n + 20 + 16 + 3 * m + 1 + ERROR_SCRATCH_ROWS
    return (N_SCALARS, m, n, r * r, n, n, diagnostics, narrow_rows * m, wide_rows * n)


def memory_layout(n: int, m: int) -> dict[str, tuple[int, int]]:
    """Where each block of :data:`MEMORY_BLOCKS` lies in the memory vector: name → (start, size)."""
    sizes = memory_sizes(n, m)
    if sizes[MEMORY_BLOCKS.index("diagnostics")] != diagnostics_size(n, m):
        raise RuntimeError("control_law: memory_sizes and diagnostics_layout disagree on the diagnostics")
    layout, start = {}, 0
    for name, size in zip(MEMORY_BLOCKS, sizes, strict=True):
        layout[name] = (start, size)
        start += size
    return layout


@inline_kernel
def _rows(A: FloatArray, start: int, count: int) -> tuple[FloatArray, int]:
    """Rows ``start … start + count − 1`` of ``A`` (a view) and the next free row."""
    return A[start : start + count], start + count


@inline_kernel
def _row(A: FloatArray, start: int) -> tuple[FloatArray, int]:
    """Row ``start`` of ``A`` (a view) and the next free row."""
    return A[start], start + 1


@inline_kernel
def _sym_times(A: FloatArray, y: FloatArray, out: FloatArray) -> None:
    """``out = A y`` for a symmetric ``A``, read by columns (contiguous for Pinocchio's column-major matrices)."""
    n = y.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[j, i] * y[j]
        out[i] = s


@inline_kernel
def _rows_times(A: FloatArray, y: FloatArray, out: FloatArray) -> None:
    """``out = A y`` along the rows of ``A``."""
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * y[j]
        out[i] = s


@inline_kernel
def _rows_t_times(A: FloatArray, y: FloatArray, out: FloatArray) -> None:
    """``out = Aᵀ y`` along the rows of ``A``."""
    for j in range(A.shape[1]):
        out[j] = 0.0
    for i in range(A.shape[0]):
        yi = y[i]
        for j in range(A.shape[1]):
            out[j] += A[i, j] * yi


@kernel
def control_step(
    M: FloatArray,
    C: FloatArray,
    g: FloatArray,
    joint_J: FloatArray,
    joint_Jdot: FloatArray,
    parent_rotation: FloatArray,
    parent_translation: FloatArray,
    v: FloatArray,
    q_or_error: FloatArray,
    x_d: FloatArray,
    xdot_d: FloatArray,
    xddot_d: FloatArray,
    R_d: FloatArray,
    w_d: FloatArray,
    wdot_d: FloatArray,
    observer: FloatArray,
    memory: FloatArray,
    t: float,
    dt: float,
    follow: bool,
    segment: float,
) -> int:
    """One PPC step: the torque into the ``tau`` block of ``memory`` and the diagnostics into its ``diagnostics``.

    Args:
        M: Joint inertia ``(n, n)`` [kg m²].
        C: The Coriolis matrix (``Ṁ = C + Cᵀ``).
        g: Gravity torque ``(n,)`` [N m] (the step adds ``C q̇``: cheaper than Pinocchio's ``nle`` on long arms).
        joint_J: The joints' world-convention Jacobians ``(6, n)`` (``data.J``); the step forms the end-effector
            frame's world-aligned Jacobian from them (:func:`nsppc.control.frame.frame_kernel`) and uses its first m rows.
        joint_Jdot: Their time variation (``data.dJ``).
        parent_rotation: World rotation ``(3, 3)`` of the frame's parent joint.
        parent_translation: Its world position ``(3,)`` [m].
        v: Measured joint velocity ``(n,)`` [rad/s].
        q_or_error: With ``VECTOR_SPACE`` set, the measured configuration ``q`` ``(n,)`` [rad] (the step forms the
            posture error ``q̃ = q − q_d``); otherwise the posture error ``q ⊖ q_d`` from ``pin.difference``.
        x_d: Reference position rows ``(k,)`` [m].
        xdot_d: Its velocity [m/s].
        xddot_d: Its acceleration [m/s²].
        R_d: Reference orientation ``(3, 3)`` (pose task; anything otherwise).
        w_d: Reference angular velocity ``(3,)`` [rad/s].
        wdot_d: Reference angular acceleration ``(3,)`` [rad/s²].
        observer: The observer's state rows, advanced in place (see :mod:`nsppc.control.observers`).
        memory: The blocks of :data:`MEMORY_BLOCKS` (:func:`memory_layout`), in and out:

            * ``scalars``: time, gains and flags, indexed by :data:`T0` … :data:`TASK_DIM` (the task dimension m);
            * ``P`` (m), ``limits`` (n torque limits, ``inf`` for none), ``Klam`` (r × r row-major, used if
              ``FIXED_KLAM``);
            * ``tau_previous``: the torque applied since the previous step ``(n,)`` [N m]; overwritten with ``tau``;
            * ``tau`` (out): the torque ``(n,)`` [N m]; ``diagnostics`` (out): see :func:`diagnostics_layout`;
            * ``narrow`` (rows of width m): the funnel rows ``ρ0``, ``ρ∞``, branch sign, then ``Kp`` (m × m, used
              if ``FIXED_KP``), then scratch;
            * ``wide`` (rows of width n): ``Γ⁻¹`` of the adaptive observer ``(n, n)``, the posture stiffness ``Kv``
              ``(n, n)`` [N m/rad], the null-space basis as rows ``Zᵀ`` ``(r, n)`` (in: the previous one, read if
              ``follow``; out: the new one), the posture ``q_d``, the frame's support and its placement in its
              parent joint (rows ``2n + r + 1`` to ``2n + r + 5``), then scratch.
        t: Time of the measurement [s].
        dt: Time since the previous step [s] (0 at the first).
        follow: Align the null-space basis to the previous one (else take a fresh one).
        segment: Index of the current set point (reported in the diagnostics).

    Returns:
        :data:`DONE`; :data:`OUTSIDE` when the error left the funnel and ``CLAMP`` is off (nothing updated);
        :data:`NOT_FINITE` when the step's ``V`` is not finite.
    """
    # No reference counting on the arrays' views and on the arrays handed to the kernels called below (about 100
    # views of the memory alone): the planar arm's step went from 3.46 to 1.44 µs in-kernel (linalg.untracked).
    memory, observer = untracked(memory), untracked(observer)
    M, C, g, joint_J, joint_Jdot = untracked(M), untracked(C), untracked(g), untracked(joint_J), untracked(joint_Jdot)
    parent_rotation, parent_translation = untracked(parent_rotation), untracked(parent_translation)
    v, q_or_error = untracked(v), untracked(q_or_error)
    x_d, xdot_d, xddot_d = untracked(x_d), untracked(xdot_d), untracked(xddot_d)
    R_d, w_d, wdot_d = untracked(R_d), untracked(w_d), untracked(wdot_d)
    n = v.shape[0]
    m = int(memory[TASK_DIM])  # the scalars block comes first
    r = n - m
    sizes = memory_sizes(n, m)
    total = 0
    for size in sizes:
        total += size
    if total != memory.shape[0]:
        raise ValueError("control_step: memory does not have the size of memory_layout")
    o = 0
    scalars = memory[o : o + sizes[0]]
    o += sizes[0]
    P = memory[o : o + m]
    o += m
    limits = memory[o : o + n]
    o += n
    Klam = memory[o : o + r * r]  # row-major r × r
    o += r * r
    tau_previous = memory[o : o + n]
    o += n
    tau = memory[o : o + n]
    o += n
    diagnostics = memory[o : o + sizes[6]]
    o += sizes[6]
    narrow = memory[o : o + sizes[7]].reshape((sizes[7] // m, m))
    o += sizes[7]
    wide = memory[o : o + sizes[8]].reshape((sizes[8] // n, n))

    # Views: state rows, then scratch rows (row slices cost nothing; the counts are those of memory_sizes)
    funnel, k = _rows(narrow, FUNNEL_ROWS, 3)
    Kp, k = _rows(narrow, KP_ROW, m)
    V_sv, k = _rows(narrow, k, m)  # the right rotation of the previous step's σ_min(R) (state)
    e, k = _row(narrow, k)
    edot, k = _row(narrow, k)
    bias, k = _row(narrow, k)
    rho_row, k = _rows(narrow, k, 1)
    rho = rho_row[0]
    rho_dot, k = _row(narrow, k)
    rho_ddot, k = _row(narrow, k)
    xi, k = _row(narrow, k)
    slope, k = _row(narrow, k)
    margin, k = _row(narrow, k)
    z, k = _row(narrow, k)
    target, k = _row(narrow, k)  # ë_d − b, the task acceleration wanted before feedback
    column, k = _row(narrow, k)
    Mxz, k = _row(narrow, k)
    c_v, k = _row(narrow, k)
    task_force_hat, k = _row(narrow, k)
    A_dot_Mxz, k = _row(narrow, k)
    minus_Mx_dot_z, k = _row(narrow, k)
    Kp_z, k = _row(narrow, k)
    Mx_target, k = _row(narrow, k)
    force, k = _row(narrow, k)
    g_m, k = _row(narrow, k)
    JMu, k = _row(narrow, k)
    JMv, k = _row(narrow, k)
    c_y, k = _row(narrow, k)
    correction, k = _row(narrow, k)
    lower, k = _rows(narrow, k, 1)
    upper, k = _rows(narrow, k, 1)
    R, k = _rows(narrow, k, m)
    R_work, k = _rows(narrow, k, m)
    S, k = _rows(narrow, k, m)  # Q₁ᵀ M⁻¹ Q₁
    A, k = _rows(narrow, k, m)  # J M⁻¹ Jᵀ (+ damping)
    G, k = _rows(narrow, k, m)  # J Jᵀ + μ²
    La, k = _rows(narrow, k, m)
    Ls, k = _rows(narrow, k, m)
    Lg, k = _rows(narrow, k, m)
    Mx, k = _rows(narrow, k, m)
    basis_narrow, k = _rows(narrow, k, 4 * m + 2)
    Gamma_inv, k2 = _rows(wide, GAMMA_ROW, n)
    Kv, k2 = _rows(wide, k2, n)
    Zt, k2 = _rows(wide, k2, r)
    posture, k2 = _row(wide, k2)
    support, k2 = _row(wide, k2)
    frame_in_parent, k2 = _rows(wide, k2, 4)
    q_tilde, k2 = _row(wide, k2)
    Je, k2 = _rows(wide, k2, m)
    Jedot, k2 = _rows(wide, k2, m)
    U, k2 = _rows(wide, k2, m)
    Q1t, k2 = _rows(wide, k2, m)
    Y1t, k2 = _rows(wide, k2, m)  # rows: M⁻¹ q_a
    Yt, k2 = _rows(wide, k2, m)  # rows: M⁻¹ J_eᵀ e_a
    Jst, k2 = _rows(wide, k2, m)  # J#ᵀ
    L, k2 = _rows(wide, k2, n)  # Cholesky factor of M
    Mdot, k2 = _rows(wide, k2, n)
    vectors, k2 = _rows(wide, k2, n)
    eig_work, k2 = _rows(wide, k2, n)
    values, k2 = _row(wide, k2)
    Mv, k2 = _row(wide, k2)
    s_vec, k2 = _row(wide, k2)
    u, k2 = _row(wide, k2)  # Z λ
    Mu, k2 = _row(wide, k2)
    Mdot_v, k2 = _row(wide, k2)
    Mdot_u, k2 = _row(wide, k2)
    Mdot_s, k2 = _row(wide, k2)
    drift, k2 = _row(wide, k2)
    tau_hat, k2 = _row(wide, k2)
    inner, k2 = _row(wide, k2)
    Zdot_lam, k2 = _row(wide, k2)
    w_vec, k2 = _row(wide, k2)
    Jd_JM, k2 = _row(wide, k2)
    Kq, k2 = _row(wide, k2)
    y, k2 = _row(wide, k2)
    Jt_force, k2 = _row(wide, k2)
    lam_row, k2 = _row(wide, k2)
    lam = lam_row[:r]
    Klam_row, k2 = _row(wide, k2)
    Klam_lam = Klam_row[:r]
    nle, k2 = _row(wide, k2)  # C q̇ + g
    J6, k2 = _rows(wide, k2, 6)  # the frame's world-aligned Jacobian (frame_kernel)
    J6dot, k2 = _rows(wide, k2, 6)
    pose, k2 = _rows(wide, k2, 4)  # the frame's world rotation (rows 0-2) and position (row 3), first 3 columns
    basis_wide, k2 = _rows(wide, k2, 3 * m + 1)
    error_rows, k2 = _rows(wide, k2, ERROR_SCRATCH_ROWS)  # n > m >= 2: at least 3 columns
    error_scratch = error_rows[:, :3]
    if k > narrow.shape[0] or k2 > wide.shape[0]:
        raise ValueError("control_step: memory_sizes gives too few scratch rows")

    frame_kernel(joint_J, joint_Jdot, parent_rotation, parent_translation, frame_in_parent, support, v, J6, J6dot, pose)
    J, Jdot = J6[:m], J6dot[:m]
    position, rotation = pose[3, :3], pose[:3, :3]
    vector_space = scalars[VECTOR_SPACE] != 0.0
    for i in range(n):
        q_tilde[i] = q_or_error[i] - posture[i] if vector_space else q_or_error[i]

    # Task error (task.error_kernel), funnel (eq. 19) and transformed error (eqs. 22-24)
    error_kernel(
        J, Jdot, position, rotation, v, x_d, xdot_d, xddot_d, R_d, w_d, wdot_d, e, edot, Je, Jedot, bias,
        error_scratch,
    )  # fmt: skip
    rho_kernel(t, scalars[T0], funnel[0], funnel[1], scalars[DECAY], rho, rho_dot, rho_ddot)
    inside = transform_kernel(e, rho, funnel[2], scalars[DELTA], xi, slope, margin)
    if not inside and scalars[CLAMP] == 0.0:
        diagnostics[7 * m + r + n] = np.min(margin)  # the "margin" entry: how far outside, for the caller
        return OUTSIDE
    k1 = scalars[K1]
    for i in range(m):
        ratio = rho_dot[i] / rho[i]
        edot_d = e[i] * ratio - k1 * rho[i] * xi[i]  # eq. (28) with −k1
        xi_dot = slope[i] * (edot[i] - e[i] * ratio) / rho[i]  # eq. (24)
        edot_d_dot = edot[i] * ratio + e[i] * (rho_ddot[i] / rho[i] - ratio * ratio)
        edot_d_dot -= k1 * rho_dot[i] * xi[i] + k1 * rho[i] * xi_dot
        z[i] = edot[i] - edot_d  # eq. (25)
        target[i] = edot_d_dot - bias[i]

    # Null-space basis (aligned to the previous one): J_eᵀ = Q₁ R, so J_e = Rᵀ Q₁ᵀ (nullspace.null_basis)
    null_basis(Je, Zt, follow, U, R, Q1t, basis_wide, basis_narrow)
    sigma_min = warm_smallest_singular_value(R, R_work, V_sv)
    mu2 = damping_kernel(sigma_min, scalars[THRESHOLD], scalars[MAX_DAMPING])

    # The decomposition (eqs. 6-10) from M = L Lᵀ: Y₁ = M⁻¹Q₁, Y = M⁻¹J_eᵀ = Y₁R, S = Q₁ᵀM⁻¹Q₁, J M⁻¹Jᵀ = RᵀSR
    cholesky(M, L)
    for a in range(m):
        cholesky_solve(L, Q1t[a], Y1t[a])
    for a in range(m):
        for i in range(n):
            Yt[a, i] = 0.0
        for b in range(a + 1):
            rba = R[b, a]
            for i in range(n):
                Yt[a, i] += rba * Y1t[b, i]
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for i in range(n):
                s += Y1t[a, i] * Q1t[b, i]
            S[a, b] = s
            S[b, a] = s
    for a in range(m):
        for b in range(a + 1):
            sa, sg = 0.0, 0.0
            for c in range(b + 1):  # R is upper triangular: (RᵀSR)_ab = Σ_cd R_ca S_cd R_db
                sg += R[c, a] * R[c, b]
            for c in range(a + 1):
                for d in range(b + 1):
                    sa += R[c, a] * S[c, d] * R[d, b]
            A[a, b], A[b, a], G[a, b], G[b, a] = sa, sa, sg, sg
    if mu2 > 0.0:
        # ‖M⁻¹‖₂ = 1/λ_min(M) scales the damping to the inertia, as in nullspace.NullSpaceBasis.decompose
        symmetric_eig(M, values, vectors, eig_work)
        for a in range(m):
            A[a, a] += mu2 / np.min(values)
            G[a, a] += mu2
    cholesky(A, La)
    cholesky(S, Ls)
    cholesky(G, Lg)
    spd_inverse(La, Mx, column)
    for a in range(m):
        for i in range(n):
            Jst[a, i] = 0.0
        for b in range(m):
            mab = Mx[a, b]
            for i in range(n):
                Jst[a, i] += mab * Yt[b, i]

    # Ṁ = C + Cᵀ, and the velocities it multiplies: q̇, s = M⁻¹Jᵀ Mx z and Zλ = N M q̇ = q̇ − Y₁ S⁻¹ Q₁ᵀ q̇
    _sym_times(M, v, Mv)
    _rows_times(Mx, z, Mxz)
    _rows_t_times(Yt, Mxz, s_vec)
    _rows_times(Q1t, v, c_v)
    cholesky_solve(Ls, c_v, c_v)
    for i in range(n):
        u[i] = v[i]
        Mu[i] = Mv[i]
    for a in range(m):
        ca = c_v[a]
        for i in range(n):
            u[i] -= Y1t[a, i] * ca
            Mu[i] -= Q1t[a, i] * ca
    for i in range(n):
        s = g[i]
        for j in range(n):
            Mdot[i, j] = C[i, j] + C[j, i]
            s += C[i, j] * v[j]
        nle[i] = s
    for i in range(n):
        sv, su, ss = 0.0, 0.0, 0.0
        for j in range(n):
            mij = Mdot[i, j]
            sv += mij * v[j]
            su += mij * u[j]
            ss += mij * s_vec[j]
        Mdot_v[i], Mdot_u[i], Mdot_s[i] = sv, su, ss

    # Observer (eq. 31 or the momentum residual), on the torque of the previous step (the last observer row)
    kind = int(scalars[OBSERVER])
    for i in range(n):
        drift[i] = Mdot_v[i] - nle[i]
    update_kernel(kind, observer, Gamma_inv, scalars[OBSERVER_RATE], dt, Jst.T, z, Mv, drift, tau_previous)
    estimate_kernel(kind, observer, tau_hat)
    _rows_times(Jst, tau_hat, task_force_hat)  # J#ᵀ τ̂ = Mx J M⁻¹ τ̂

    # Task force Mx (ë_c − b), eq. (26) corrected: Mx(ë_d − b) − (½Ṁx + Kp) z − L̇Pξ/ρ + J#ᵀτ̂
    # Ȧ Mx z = J̇ s + Y (J̇ᵀ Mx z − Ṁ s) with Ȧ = d/dt(J M⁻¹ Jᵀ), Y = M⁻¹Jᵀ, s = Y Mx z; −Ṁx z = Mx Ȧ Mx z
    _rows_t_times(Jedot, Mxz, inner)
    for i in range(n):
        inner[i] -= Mdot_s[i]
    for a in range(m):
        sj, sy = 0.0, 0.0
        for i in range(n):
            sj += Jedot[a, i] * s_vec[i]
            sy += Yt[a, i] * inner[i]
        A_dot_Mxz[a] = sj + sy
    _rows_times(Mx, A_dot_Mxz, minus_Mx_dot_z)
    fixed_kp = scalars[FIXED_KP] != 0.0
    if fixed_kp:
        _rows_times(Kp, z, Kp_z)
    else:
        for a in range(m):
            Kp_z[a] = scalars[KP_RATE] * Mxz[a]
    _rows_times(Mx, target, Mx_target)
    for a in range(m):
        barrier = slope[a] * P[a] * xi[a] / rho[a]
        force[a] = Mx_target[a] + 0.5 * minus_Mx_dot_z[a] - Kp_z[a] - barrier + task_force_hat[a]

    # Null space, eq. (32) corrected, in joint space (module docstring): with N = Z Mλ⁻¹ Zᵀ,
    # M (Z λ̇_c − Z Ż# q̇) = −M N y − 2ζω M Zλ, and M N y = y − Q₁ S⁻¹ Y₁ᵀ y (as M Y₁ = Q₁).
    _rows_times(Jedot, u, g_m)
    cholesky_solve(Lg, g_m, g_m)
    _rows_t_times(Je, g_m, Zdot_lam)
    for i in range(n):
        Zdot_lam[i] = -Zdot_lam[i]
    _rows_times(Je, Mu, JMu)
    cholesky_solve(Lg, JMu, JMu)  # J⁺ᵀ M Zλ
    _rows_times(Je, Mv, JMv)
    cholesky_solve(Lg, JMv, JMv)  # J⁺ᵀ M q̇
    _sym_times(M, Zdot_lam, w_vec)
    _rows_t_times(Jedot, JMu, Jd_JM)
    for i in range(n):
        w_vec[i] += Mdot_u[i] - Jd_JM[i]
    _rows_times(Kv, q_tilde, Kq)
    _rows_t_times(Jedot, JMv, Jd_JM)
    for i in range(n):
        y[i] = Kq[i] - 0.5 * w_vec[i] - Jd_JM[i] + Mdot_v[i]
    _rows_times(Zt, u, lam)
    if scalars[FIXED_KLAM] != 0.0:
        for c in range(r):
            s = 0.0
            for d in range(r):
                s += Klam[c * r + d] * lam[d]
            Klam_lam[c] = s
        for c in range(r):
            kc = Klam_lam[c]
            for i in range(n):
                y[i] += Zt[c, i] * kc
        null_rate = 0.0
    else:
        null_rate = scalars[NULL_RATE]  # Kλ = 2ζω Mλ: Z Mλ⁻¹ Kλ λ = 2ζω Zλ
    _rows_times(Y1t, y, c_y)
    cholesky_solve(Ls, c_y, c_y)

    # τ = Jᵀ Mx(ë_c − b) + M (Z λ̇_c − Z Ż# q̇) + C q̇ + g (eqs. 11, 17; M J# = Jᵀ Mx)
    _rows_t_times(Je, force, Jt_force)
    for i in range(n):
        tau[i] = Jt_force[i] - y[i] - null_rate * Mu[i] + nle[i]
    for a in range(m):
        ca = c_y[a]
        for i in range(n):
            tau[i] += Q1t[a, i] * ca
    saturated = False
    for i in range(n):
        if tau[i] > limits[i] or tau[i] < -limits[i]:
            saturated = True
    if saturated:
        # Conditional-integration anti-windup: do not learn from a step whose torque is clipped.
        undo_kernel(kind, observer)
        estimate_kernel(kind, observer, tau_hat)
        _rows_times(Jst, tau_hat, correction)
        for a in range(m):
            new_force_hat = correction[a]
            correction[a] = new_force_hat - task_force_hat[a]
            task_force_hat[a] = new_force_hat
        _rows_t_times(Je, correction, Jt_force)
        for i in range(n):
            tau[i] = min(max(tau[i] + Jt_force[i], -limits[i]), limits[i])
    for i in range(n):
        tau_previous[i] = tau[i]

    # Diagnostics (layout of diagnostics_layout)
    V = 0.0
    for a in range(m):
        V += 0.5 * P[a] * xi[a] * xi[a] + 0.5 * z[a] * Mxz[a]
    V_null = 0.0
    for i in range(n):
        V_null += 0.5 * u[i] * Mu[i] + 0.5 * q_tilde[i] * Kq[i]
    bounds_kernel(funnel[2], scalars[DELTA], rho_row, lower, upper)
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
    diagnostics[o + 6] = segment
    diagnostics[o + 7] = scalars[WIDENINGS]
    diagnostics[o + 8] = 1.0 if saturated else 0.0
    return DONE if math.isfinite(V) else NOT_FINITE
