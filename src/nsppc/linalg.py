"""Small dense linear algebra compiled with Numba: the kernels the control step is built from.

The control law works on matrices of a few rows (a task of at most 6 dimensions, an arm of tens of joints). At
these sizes NumPy's per-call overhead (about a microsecond per product, more for ``svd`` and ``inv``) dominates the
arithmetic, so the step is one compiled function made of the loops below; none calls BLAS or LAPACK.

Every function writes into arrays it is handed (``out`` arguments) or returns a scalar or a small new
vector. All are compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: Numba's ``njit`` as used throughout the package: cached on disk, no Python objects inside.
kernel = numba.njit(cache=True, nogil=True)

#: Off-diagonal size, relative to the diagonal, below which a Jacobi rotation is skipped.
_JACOBI_TOLERANCE = 1e-15
_JACOBI_SWEEPS = 60


@kernel
def times(A: FloatArray, y: FloatArray) -> FloatArray:
    """``A y`` (a new array)."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * y[j]
        out[i] = s
    return out


@kernel
def t_times(A: FloatArray, y: FloatArray) -> FloatArray:
    """``Aᵀ y`` (a new array)."""
    out = np.zeros(A.shape[1])
    for i in range(A.shape[0]):
        yi = y[i]
        for j in range(A.shape[1]):
            out[j] += A[i, j] * yi
    return out


@kernel
def cholesky(A: FloatArray, L: FloatArray) -> bool:
    """Lower Cholesky factor ``L`` of the symmetric matrix ``A`` (only its lower triangle is read).

    Returns:
        ``False`` (and ``L`` unfinished) if ``A`` is not numerically positive definite.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel
def cholesky_solve(L: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """``out = (L Lᵀ)⁻¹ b`` for a lower Cholesky factor ``L`` (``out`` may be ``b``)."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@kernel
def spd_inverse(L: FloatArray, out: FloatArray, column: FloatArray) -> None:
    """``out = (L Lᵀ)⁻¹``, exactly symmetric, from a lower Cholesky factor; ``column`` is scratch ``(n,)``."""
    n = L.shape[0]
    for j in range(n):
        for i in range(n):
            column[i] = 1.0 if i == j else 0.0
        cholesky_solve(L, column, column)
        for i in range(j, n):
            out[i, j] = column[i]
    for j in range(n):
        for i in range(j):
            out[i, j] = out[j, i]


@kernel
def householder_qr(A: FloatArray, Q: FloatArray, R: FloatArray, work: FloatArray) -> None:
    """Full QR factorization ``A = Q [R; 0]`` of a tall matrix ``A`` (n × m, n >= m) by Householder reflections.

    ``Q`` (n × n) is orthogonal: its first ``m`` columns span the columns of ``A`` when ``A`` has full rank, and its
    last ``n − m`` columns are orthogonal to every column of ``A`` whatever its rank. ``R`` is ``m × m``, upper
    triangular. ``work`` is scratch of shape ``(n, m)``.
    """
    n, m = A.shape
    for i in range(n):
        for j in range(m):
            work[i, j] = A[i, j]
    for i in range(n):
        for j in range(n):
            Q[i, j] = 1.0 if i == j else 0.0
    for k in range(m):
        norm = 0.0
        for i in range(k, n):
            norm += work[i, k] * work[i, k]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue  # a zero column: no reflection, R[k, k] = 0
        alpha = -norm if work[k, k] >= 0.0 else norm
        # Householder vector u = x − alpha e_k stored in work[k:, k]; H = I − 2 u uᵀ / (uᵀu)
        work[k, k] -= alpha
        uu = 0.0
        for i in range(k, n):
            uu += work[i, k] * work[i, k]
        for j in range(k + 1, m):
            s = 0.0
            for i in range(k, n):
                s += work[i, k] * work[i, j]
            s *= 2.0 / uu
            for i in range(k, n):
                work[i, j] -= s * work[i, k]
        # Q ← Q H (accumulate the reflections on the right)
        for r in range(n):
            s = 0.0
            for i in range(k, n):
                s += Q[r, i] * work[i, k]
            s *= 2.0 / uu
            for i in range(k, n):
                Q[r, i] -= s * work[i, k]
        work[k, k] = alpha
        for i in range(k + 1, n):
            work[i, k] = 0.0
    for i in range(m):
        for j in range(m):
            R[i, j] = work[i, j] if j >= i else 0.0


@kernel
def symmetric_eig(A: FloatArray, values: FloatArray, vectors: FloatArray, work: FloatArray) -> None:
    """Eigenvalues and eigenvectors of the symmetric matrix ``A`` by cyclic Jacobi rotations.

    Args:
        A: Symmetric ``(n, n)``; not modified.
        values: Out: the eigenvalues, unsorted ``(n,)``.
        vectors: Out: orthonormal eigenvectors as columns, ``A = V diag(values) Vᵀ``, ``(n, n)``.
        work: Scratch ``(n, n)``.
    """
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = A[i, j]
            vectors[i, j] = 1.0 if i == j else 0.0
    for _ in range(_JACOBI_SWEEPS):
        off = 0.0
        scale = 0.0
        for i in range(n):
            scale += work[i, i] * work[i, i]
            for j in range(i + 1, n):
                off += work[i, j] * work[i, j]
        if off <= (_JACOBI_TOLERANCE * _JACOBI_TOLERANCE) * scale or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = work[p, q]
                if apq == 0.0:
                    continue
                theta = (work[q, q] - work[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = work[k, p], work[k, q]
                    work[k, p] = c * akp - s * akq
                    work[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = work[p, k], work[q, k]
                    work[p, k] = c * apk - s * aqk
                    work[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = vectors[k, p], vectors[k, q]
                    vectors[k, p] = c * vkp - s * vkq
                    vectors[k, q] = s * vkp + c * vkq
    for i in range(n):
        values[i] = work[i, i]


@kernel
def smallest_singular_value(R: FloatArray, work: FloatArray) -> float:
    """Smallest singular value of a square matrix ``R`` by one-sided Jacobi (accurate near zero).

    The columns of a copy of ``R`` are rotated pairwise until orthogonal; their norms are then the singular
    values. Unlike ``sqrt(λ_min(RᵀR))`` this does not square the conditioning: a rank-deficient ``R`` gives a
    value of the order of the rounding error of ``R``, not of its square root. ``work`` is scratch like ``R``.
    """
    n = R.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = R[i, j]
    for _ in range(_JACOBI_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = beta = gamma = 0.0
                for k in range(n):
                    alpha += work[k, p] * work[k, p]
                    beta += work[k, q] * work[k, q]
                    gamma += work[k, p] * work[k, q]
                if gamma == 0.0 or abs(gamma) <= _JACOBI_TOLERANCE * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(n):
                    wp, wq = work[k, p], work[k, q]
                    work[k, p] = c * wp - s * wq
                    work[k, q] = s * wp + c * wq
        if not rotated:
            break
    smallest = math.inf
    for j in range(n):
        norm = 0.0
        for k in range(n):
            norm += work[k, j] * work[k, j]
        smallest = min(smallest, math.sqrt(norm))
    return smallest
