"""Inertia-weighted task / null-space decomposition (paper eqs. 6–10) and its time derivatives, in plain NumPy.

For a task Jacobian ``J`` (m × n, n > m) and inertia ``M``:

* ``Z`` is an orthonormal basis of ``ker J`` (n × r, r = n − m) from the SVD of ``J``;
* ``Z# = (Zᵀ M Z)⁻¹ Zᵀ M`` (eq. 7), ``J# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹`` (eq. 9), ``Mx = (J M⁻¹ Jᵀ)⁻¹``;
* ``Mλ = Zᵀ M Z``, the null-space inertia (the paper's text writes its inverse);
* ``[J; Z#]⁻¹ = [J#, Z]`` (eq. 9), so ``q̇ = J# ẋ + Z λ`` with ``λ = Z# q̇`` (eq. 10).

The SVD basis is not continuous in time: its columns can flip sign or rotate inside ``ker J`` from one call to
the next. :class:`NullSpaceBasis` keeps it continuous by aligning each new basis to the previous one (orthogonal
Procrustes), which to second order per step is the basis carried by ``Ż = −J⁺ J̇ Z`` (it keeps ``J Z = 0`` and
``ZᵀŻ = 0``). ``Ż`` is taken from that formula, never from differencing.

Near a singular ``J`` the inverses are damped (damped least squares on the singular values) so that nothing
becomes infinite; :attr:`Decomposition.damping` reports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


@dataclass(frozen=True)
class SingularityDamping:
    """Damped least squares used when the smallest singular value of ``J`` falls below a threshold.

    Attributes:
        threshold: Singular value of ``J`` below which damping starts [units of J].
        max_damping: Damping ``μ`` added at a singular value of zero [units of J]; the damping grows smoothly
            as ``μ² = (1 − (σ/threshold)²) max_damping²`` below the threshold.
    """

    threshold: float = 1e-2
    max_damping: float = 1e-2

    def mu2(self, sigma_min: float) -> float:
        """Squared damping for the smallest singular value ``sigma_min``."""
        if sigma_min >= self.threshold:
            return 0.0
        return (1.0 - (sigma_min / self.threshold) ** 2) * self.max_damping**2


@dataclass(frozen=True, eq=False)
class Decomposition:
    """The decomposition of one state, with the time derivatives the control law needs.

    Attributes:
        Z: Orthonormal null-space basis, ``(n, r)``.
        Zdot: Its time derivative ``−J⁺ J̇ Z``, ``(n, r)``.
        Zsharp: ``Z#``, ``(r, n)``.
        Zsharp_dot_v: ``Ż# q̇``, ``(r,)``.
        Jsharp: ``J#``, ``(n, m)``.
        Mx: Task inertia ``(J M⁻¹ Jᵀ)⁻¹``, ``(m, m)``.
        Mx_dot: Its time derivative, ``(m, m)``.
        Mlam: Null-space inertia ``Zᵀ M Z``, ``(r, r)``.
        Mlam_inv: Its inverse, ``(r, r)``.
        Mlam_dot: Its time derivative, ``(r, r)``.
        lam: Null-space velocity ``λ = Z# q̇``, ``(r,)``.
        sigma_min: Smallest singular value of ``J``.
        damping: Squared damping ``μ²`` applied (0 away from singularities).
    """

    Z: FloatArray
    Zdot: FloatArray
    Zsharp: FloatArray
    Zsharp_dot_v: FloatArray
    Jsharp: FloatArray
    Mx: FloatArray
    Mx_dot: FloatArray
    Mlam: FloatArray
    Mlam_inv: FloatArray
    Mlam_dot: FloatArray
    lam: FloatArray
    sigma_min: float
    damping: float


def align_basis(Z: FloatArray, Z_previous: FloatArray | None) -> FloatArray:
    """Rotate the basis ``Z`` inside its span to be as close as possible to ``Z_previous``.

    Solves ``min ‖Z Q − Z_previous‖`` over orthogonal ``Q`` (orthogonal Procrustes); ``Z Q`` spans the same
    space as ``Z``.
    """
    if Z_previous is None:
        return Z
    if Z.shape[1] == 1:
        return Z if float(Z[:, 0] @ Z_previous[:, 0]) >= 0.0 else -Z
    U, _, Vt = np.linalg.svd(Z.T @ Z_previous)
    return Z @ (U @ Vt)


class NullSpaceBasis:
    """A null-space basis of ``J`` kept continuous from call to call.

    Args:
        damping: Damping used near singular configurations.
    """

    def __init__(self, damping: SingularityDamping | None = None) -> None:
        self.damping = damping or SingularityDamping()
        self._previous: FloatArray | None = None

    def reset(self) -> None:
        """Forget the previous basis (the next call starts a new continuous branch)."""
        self._previous = None

    def decompose(
        self,
        M: FloatArray,
        Minv: FloatArray,
        Mdot: FloatArray,
        J: FloatArray,
        Jdot: FloatArray,
        v: FloatArray,
    ) -> Decomposition:
        """Decompose one state.

        Args:
            M: Inertia ``(n, n)``.
            Minv: Its inverse.
            Mdot: Its time derivative ``C + Cᵀ``.
            J: Task Jacobian ``(m, n)``.
            Jdot: Its time derivative ``(m, n)``.
            v: Joint velocity ``q̇``, ``(n,)``.

        Returns:
            The decomposition; the basis is aligned to the one of the previous call.
        """
        m = J.shape[0]
        U, sigma, Vt = np.linalg.svd(J)
        Z = align_basis(Vt[m:].T, self._previous)
        self._previous = Z
        sigma_min = float(sigma[-1])
        mu2 = self.damping.mu2(sigma_min)

        # J⁺ = V Σ⁺ Uᵀ (damped near a singularity); Ż = −J⁺ J̇ Z keeps J Z = 0 and Zᵀ Ż = 0.
        pinv = Vt[:m].T @ ((sigma / (sigma**2 + mu2))[:, None] * U.T)
        Zdot = -pinv @ (Jdot @ Z)

        A = J @ Minv @ J.T
        if mu2 > 0.0:
            A = A + mu2 * np.linalg.norm(Minv, 2) * np.eye(m)
        Mx = _spd_inverse(A)
        MinvJt = Minv @ J.T
        Jsharp = MinvJt @ Mx
        # d/dt (J M⁻¹ Jᵀ) with d/dt M⁻¹ = −M⁻¹ Ṁ M⁻¹
        JdMinvJt = Jdot @ MinvJt
        A_dot = JdMinvJt + JdMinvJt.T - MinvJt.T @ Mdot @ MinvJt
        Mx_dot = -Mx @ A_dot @ Mx

        MZ = M @ Z
        Mlam = Z.T @ MZ
        Mlam = 0.5 * (Mlam + Mlam.T)
        Mlam_inv = _spd_inverse(Mlam)
        ZdtMZ = Zdot.T @ MZ
        Mlam_dot = ZdtMZ + ZdtMZ.T + Z.T @ Mdot @ Z
        Zsharp = Mlam_inv @ MZ.T
        lam = Zsharp @ v
        # Ż# q̇ = Mλ⁻¹ [(Żᵀ M + Zᵀ Ṁ) q̇ − Ṁλ λ]
        Zsharp_dot_v = Mlam_inv @ (Zdot.T @ (M @ v) + Z.T @ (Mdot @ v) - Mlam_dot @ lam)
        return Decomposition(
            Z=Z,
            Zdot=Zdot,
            Zsharp=Zsharp,
            Zsharp_dot_v=Zsharp_dot_v,
            Jsharp=Jsharp,
            Mx=Mx,
            Mx_dot=Mx_dot,
            Mlam=Mlam,
            Mlam_inv=Mlam_inv,
            Mlam_dot=Mlam_dot,
            lam=lam,
            sigma_min=sigma_min,
            damping=mu2,
        )


def _spd_inverse(A: FloatArray) -> FloatArray:
    """Inverse of a symmetric positive definite matrix, symmetrised."""
    inverse = np.linalg.inv(A)
    return 0.5 * (inverse + inverse.T)
