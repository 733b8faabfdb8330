"""Disturbance observers: the paper's adaptive law (eq. 31) and the generalized-momentum observer.

Both estimate ``τ_d`` in the paper's convention ``M q̈ + C q̇ + g + τ_d = τ`` (eq. 1). The controller uses only the
estimate's effect on the task, ``J M⁻¹ τ̂`` (eq. 26 corrected), so the null-space part of the disturbance is left
to the null-space spring: the body stays compliant.

Each observer keeps its state in a record of named arrays (:data:`OBSERVER_STATE`) that the control step advances
with :func:`update_kernel` (:func:`nsppc.control.ppc.law.observe`); the classes own that state and the observer's
gains.
"""

from __future__ import annotations

from typing import Any, Literal, Protocol

import numpy as np
from numba import types
from numba.experimental import structref

from nsppc.model.robot import Terms
from nsppc.numerics.linalg import inline_kernel, kernel
from nsppc.numerics.records import COMPILED, Field, schema_record, tuple_record, vector

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
ObserverName = Literal["adaptive", "momentum", "none"]
OBSERVERS: tuple[str, ...] = ("adaptive", "momentum", "none")


class DisturbanceObserver(Protocol):
    """An estimator of the disturbance torque ``τ_d``."""

    @property
    def estimate(self) -> FloatArray:
        """The current estimate ``τ̂_d`` ``(n,)`` [N m]."""

    def reset(self, terms: Terms) -> None:
        """Start from the measured state's terms with a zero estimate."""

    @property
    def kind(self) -> int:
        """Which law :func:`update_kernel` applies: :data:`NONE`, :data:`ADAPTIVE` or :data:`MOMENTUM`."""

    @property
    def state(self) -> Any:
        """The observer's state (:data:`ObserverState`), its arrays updated in place by :func:`update_kernel`."""

    @property
    def gain_matrix(self) -> FloatArray:
        """``Γ⁻¹`` of the adaptive law ``(n, n)`` (zeros for the others)."""

    @property
    def rate(self) -> float:
        """The momentum observer's rate ``K_O`` [1/s] (0 for the others)."""


#: Observer kinds of :func:`update_kernel`.
NONE, ADAPTIVE, MOMENTUM = 0, 1, 2

#: An observer's state, each ``(n,)``: the adaptive law's and the momentum observer's (an observer leaves the
#: other's at zero).
OBSERVER_STATE: dict[str, Field] = {
    "tau_hat": Field(vector, "adaptive: the estimate τ̂ [N m]"),
    "before": Field(vector, "adaptive: τ̂ before the last update, for the anti-windup's undo [N m]"),
    "J_sharp_z": Field(vector, "adaptive: J# z of the last update (its scratch, so that the step allocates nothing)"),
    "residual": Field(vector, "momentum: the residual r = −τ̂ [N m]"),
    "integral": Field(vector, "momentum: ∫(τ + Cᵀq̇ − g + r) dt [N m s]"),
    "p0": Field(vector, "momentum: the momentum p(0) it started from [N m s]"),
    "drift": Field(vector, "momentum: Cᵀq̇ − g of the previous update [N m]"),
}
#: The state's Python form: a named tuple of :data:`OBSERVER_STATE`'s arrays (:func:`new_observer_state` hands the
#: same arrays to compiled code).
ObserverState = tuple_record("ObserverState", OBSERVER_STATE, __name__)

if COMPILED:

    @structref.register
    class _ObserverStateType(types.StructRef):
        pass

    class _CompiledObserverState(structref.StructRefProxy):
        """A compiled observer state (made by :func:`new_observer_state`)."""

    OBSERVER_STATE_TYPE = schema_record(_ObserverStateType, _CompiledObserverState, OBSERVER_STATE)
else:
    OBSERVER_STATE_TYPE = None
    _CompiledObserverState = ObserverState  # type: ignore[misc]  # uncompiled, the tuple is the record


@kernel
def new_observer_state(state: Any) -> Any:
    """The compiled record of an :data:`ObserverState` tuple, on the same arrays (for the control step's state)."""
    return _CompiledObserverState(*state)  # type: ignore[no-untyped-call]  # the schema's order on both sides


@kernel
def update_kernel(
    kind: int,
    state: Any,
    Gamma_inv: FloatArray,
    rate: float,
    dt: float,
    Jsharp: FloatArray,
    z: FloatArray,
    momentum: FloatArray,
    drift: FloatArray,
    tau: FloatArray,
) -> None:
    """Advance an observer's ``state`` by ``dt`` [s] (``docs/derivation.md`` §5).

    Args:
        kind: :data:`NONE`, :data:`ADAPTIVE` (eq. 31) or :data:`MOMENTUM`.
        state: The observer's state (:data:`OBSERVER_STATE`), updated in place.
        Gamma_inv: ``Γ⁻¹`` ``(n, n)`` (adaptive).
        rate: ``K_O`` [1/s] (momentum).
        dt: Time since the previous update [s].
        Jsharp: ``J#`` ``(n, m)`` (adaptive).
        z: The residual task velocity ``(m,)`` (adaptive).
        momentum: ``M q̇`` of the current state ``(n,)`` (momentum).
        drift: ``Cᵀq̇ − g`` of the current state ``(n,)`` [N m] (momentum).
        tau: Torque applied since the previous update ``(n,)`` [N m] (momentum).
    """
    if kind == ADAPTIVE:
        # dτ̂/dt = −Γ⁻¹ J# z (eq. 31), explicit Euler
        tau_hat, before, Jz = state.tau_hat, state.before, state.J_sharp_z
        n = tau_hat.shape[0]
        for i in range(n):
            Jz[i] = 0.0
            for a in range(z.shape[0]):
                Jz[i] += Jsharp[i, a] * z[a]
        for i in range(n):
            before[i] = tau_hat[i]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Gamma_inv[i, j] * Jz[j]
            tau_hat[i] -= dt * s
    elif kind == MOMENTUM:
        residual, integral, p0, previous_drift = state.residual, state.integral, state.p0, state.drift
        for i in range(residual.shape[0]):
            integral[i] += dt * (tau[i] + previous_drift[i] + residual[i])
            residual[i] = rate * (momentum[i] - p0[i] - integral[i])
            previous_drift[i] = drift[i]


@kernel
def estimate_kernel(kind: int, state: Any, out: FloatArray) -> None:
    """The estimate ``τ̂_d`` [N m] of an observer's ``state`` into ``out``."""
    tau_hat, residual = state.tau_hat, state.residual
    for i in range(out.shape[0]):
        if kind == ADAPTIVE:
            out[i] = tau_hat[i]
        elif kind == MOMENTUM:
            out[i] = -residual[i]
        else:
            out[i] = 0.0


@inline_kernel
def undo_kernel(kind: int, state: Any) -> None:
    """Take the last update back (adaptive only: the momentum residual integrates the torque applied)."""
    if kind == ADAPTIVE:
        tau_hat, before = state.tau_hat, state.before
        for i in range(tau_hat.shape[0]):
            tau_hat[i] = before[i]


class _Observer:
    """State and kernel calls shared by the observers."""

    kind = NONE

    def __init__(self, n: int, Gamma_inv: FloatArray | None = None, rate: float = 0.0) -> None:
        self._state = ObserverState(**{name: np.zeros(n) for name in OBSERVER_STATE})
        self._gain_matrix = np.zeros((n, n)) if Gamma_inv is None else np.ascontiguousarray(Gamma_inv, dtype=float)
        self._rate = float(rate)

    @property
    def state(self) -> Any:
        """The state (:data:`ObserverState`)."""
        return self._state

    @property
    def gain_matrix(self) -> FloatArray:
        """``Γ⁻¹`` (zeros unless adaptive)."""
        return self._gain_matrix

    @property
    def rate(self) -> float:
        """``K_O`` [1/s] (0 unless momentum)."""
        return self._rate

    @property
    def estimate(self) -> FloatArray:
        """``τ̂_d`` [N m] (a new array)."""
        out = np.empty(self._state.residual.shape[0])
        estimate_kernel(self.kind, new_observer_state(self._state), out)
        return out


class NoObserver(_Observer):
    """No estimate: ``τ̂_d = 0``."""

    kind = NONE

    def __init__(self, n: int) -> None:
        super().__init__(n)

    def reset(self, terms: Terms) -> None:
        """Nothing to reset."""


class AdaptiveObserver(_Observer):
    """The adaptive law ``dτ̂/dt = −Γ⁻¹ J# z`` (eq. 31), integrated with explicit Euler.

    With ``τ̃ = τ̂ − τ_d`` it cancels the cross term ``zᵀ J#ᵀ τ̃`` of the task Lyapunov function
    ``½ zᵀ Mx z + ½ τ̃ᵀ Γ τ̃`` for a constant ``τ_d``. It only learns the part of ``τ_d`` that reaches the task.

    Anti-windup (conditional integration): when the torque computed with the new estimate is clipped, the
    control step takes the update back (:func:`undo_kernel`), so that no step whose torque saturates is learned
    from. Under saturation ``z``
    grows because the actuators cannot follow, not because of a disturbance.

    Args:
        Gamma_inv: ``Γ⁻¹`` ``(n, n)``, symmetric positive definite [N m / rad].
    """

    kind = ADAPTIVE

    def __init__(self, Gamma_inv: FloatArray) -> None:
        super().__init__(Gamma_inv.shape[0], Gamma_inv=Gamma_inv)

    @property
    def Gamma_inv(self) -> FloatArray:
        """``Γ⁻¹``."""
        return self._gain_matrix

    def reset(self, terms: Terms) -> None:
        """Zero the estimate."""
        for array in self._state:
            array[:] = 0.0


class MomentumObserver(_Observer):
    """The generalized-momentum observer (residual-based external-torque estimator).

    With ``p = M q̇``, the dynamics give ``ṗ = τ + Cᵀ q̇ − g − τ_d``. The residual
    ``r = K_O (p − p(0) − ∫ (τ + Cᵀ q̇ − g + r) ds)`` obeys ``ṙ = K_O (−τ_d − r)``: a first-order filter of the
    external torque ``−τ_d`` with rate ``K_O``, needing no acceleration. The estimate is ``τ̂_d = −r``. The
    integral is explicit Euler over each period, and ``tau`` is the applied (clipped) torque, so saturation needs
    no special care (:func:`undo_kernel` leaves it alone).

    Args:
        gain: Observer rate ``K_O`` [1/s] (time constant ``1/K_O``).
        n: Number of joints.
    """

    kind = MOMENTUM

    def __init__(self, gain: float, n: int) -> None:
        super().__init__(n, rate=gain)
        self.gain = gain

    def reset(self, terms: Terms) -> None:
        """Start from the momentum of the measured state with a zero residual."""
        for array in self._state:
            array[:] = 0.0
        self._state.p0[:] = terms.M @ terms.v
        self._state.drift[:] = terms.C.T @ terms.v - terms.g


def make_observer(kind: str, n: int, momentum_gain: float, Gamma_inv: FloatArray | None) -> DisturbanceObserver:
    """The observer named ``kind`` (:data:`OBSERVERS`) for ``n`` joints; ``Γ⁻¹`` is the adaptive law's."""
    if kind == "adaptive":
        assert Gamma_inv is not None
        return AdaptiveObserver(Gamma_inv)
    return MomentumObserver(momentum_gain, n) if kind == "momentum" else NoObserver(n)


def momentum_reference(observer: DisturbanceObserver) -> FloatArray:
    """The momentum observer's ``p(0)`` ``(n,)`` [N m s] (a view, to move when the model's inertia changes).

    ``p = M q̇`` jumps by ``ΔM q̇`` when the model's inertia is changed while the arm moves
    (:class:`nsppc.control.ppc.armature.ArmatureEstimator`); the residual ``K_O (p − p(0) − ∫ ...)`` must not, so
    ``p(0)`` moves by as much.
    """
    assert observer.kind == MOMENTUM
    return observer.state.p0


def momentum_residual(observer: DisturbanceObserver) -> FloatArray:
    """The momentum observer's residual ``r = −τ̂_d`` after its last update ``(n,)`` [N m] (a view)."""
    assert observer.kind == MOMENTUM
    return observer.state.residual
