"""Null-space prescribed-performance control (PPC) with a disturbance observer.

The controller of the paper, derived again and checked (``docs/derivation.md``). Per control step, for the
measured state ``(q, q̇)``:

1. task error ``e``, ``ė`` against the reference, and the funnel ``ρ`` (eq. 19), ``ξ = L(e/ρ)`` (eqs. 22–23);
2. desired error velocity ``ė_d = e ρ̇/ρ − k1 ρ ξ`` (eq. 28, sign of ``k1`` corrected) and ``z = ė − ė_d`` (eq. 25);
3. task acceleration ``ë_c = ė̇_d − Mx⁻¹((Cx + Kp) z + L̇ P ξ/ρ) + J M⁻¹ τ̂`` (eq. 26 with the ``L̇ξ/ρ`` sign and
   the observer term corrected, ``Cx = ½ Ṁx``);
4. null-space acceleration ``λ̇_c = −Mλ⁻¹((Cλ + Kλ) λ + Zᵀ Kv q̃)`` (eq. 32 corrected, ``Cλ = ½ Ṁλ``, λ_d = 0);
5. ``q̈_c = J#(ë_c − b) + Z(λ̇_c − Ż# q̇)`` (eq. 17) and ``τ = M q̈_c + C q̇ + g`` (eq. 11 without ``τ_d``).

The closed loop is ``Mx ż = −(½Ṁx + Kp) z − L̇Pξ/ρ + J#ᵀ τ̃`` and ``ξ̇ = L̇ z/ρ − k1 L̇ ξ``, with Lyapunov function
``V = ½ ξᵀPξ + ½ zᵀ Mx z + ½ τ̃ᵀ Γ τ̃`` and ``V̇ = −zᵀ Kp z − k1 ξᵀ P L̇ ξ`` for a constant ``τ_d``. The
weights ``P`` (diagonal, constant between resets) generalise the paper's ``V1 = ½ ξᵀξ`` (eq. 34, ``P = I``) so
that the barrier's stiffness can follow the task inertia: with ``P = I`` an arm with a light wrist gets a barrier
stiffer than a 1 ms loop can hold on its orientation rows (the Panda's pose task diverges within 0.1 s).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nsppc.control import law as law
from nsppc.control.funnel import Funnel, FunnelSpec
from nsppc.control.nullspace import NullSpaceBasis, SingularityDamping
from nsppc.control.observers import OBSERVERS, AdaptiveObserver, DisturbanceObserver, MomentumObserver, NoObserver
from nsppc.control.protocol import Command, Diagnostics, check_measured_state, register_controller
from nsppc.control.reference import Plan, Reference, RefSample
from nsppc.control.task import check_reference, error_of
from nsppc.errors import ControllerError, NsppcWarning, list_choices
from nsppc.model.robot import Robot

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
FUNNEL_RECOVERIES: tuple[str, ...] = ("widen", "clamp")
#: ``ω · dt`` above which a mode of the sampled loop is reported as too fast for the control period.
SAMPLE_TIME_LIMIT = 0.15
Gain = float | tuple[float, ...] | tuple[tuple[float, ...], ...]
_NO_ROTATION = np.eye(3)
_new_tuple = tuple.__new__


def _memory_block(memory: FloatArray, layout: dict[str, tuple[int, int]], name: str) -> FloatArray:
    """The block ``name`` of the kernel's memory (a view; :func:`nsppc.control.law.memory_layout`)."""
    start, size = layout[name]
    return memory[start : start + size]


def gain_matrix(value: Gain | FloatArray, size: int, name: str) -> FloatArray:
    """A symmetric positive definite gain matrix from a scalar, a diagonal or a full matrix.

    Raises:
        ControllerError: Wrong size, not finite, not symmetric or not positive definite.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        matrix = float(array) * np.eye(size)
    elif array.shape == (size,):
        matrix = np.diag(array)
    elif array.shape == (size, size):
        matrix = array
    else:
        raise ControllerError(f"{name} must be a scalar, {size} diagonal entries or {size}x{size}, got {array.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ControllerError(f"{name} must be finite, got {matrix.tolist()}")
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-12):
        raise ControllerError(f"{name} must be symmetric, got {matrix.tolist()}")
    eigenvalues = np.linalg.eigvalsh(matrix)
    if eigenvalues[0] <= 0:
        raise ControllerError(f"{name} must be positive definite, its eigenvalues are {eigenvalues.tolist()}")
    return matrix


def check_gain(value: Gain | None, name: str) -> None:
    """Check a gain whose size is only known with the robot: a positive scalar, positive diagonal, or SPD matrix.

    Raises:
        ControllerError: Not finite, not positive, not square, not symmetric or not positive definite.
    """
    if value is None:
        return
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a number, a list of numbers or a matrix, got {value!r}") from None
    if array.ndim > 2 or (array.ndim == 2 and array.shape[0] != array.shape[1]):
        raise ControllerError(f"{name} must be a scalar, a diagonal or a square matrix, got shape {array.shape}")
    size = 1 if array.ndim == 0 else array.shape[0]
    gain_matrix(array, size, name)


def _diagonal_gain(value: Gain, size: int, name: str) -> FloatArray:
    """Positive weights from one value or ``size`` values (a diagonal gain kept as a vector)."""
    array = np.asarray(value, dtype=float)
    if array.ndim > 1:
        raise ControllerError(f"{name} must be one value or {size} values (a diagonal), got shape {array.shape}")
    return np.diag(gain_matrix(array, size, name)).copy()


def _positive(value: float, name: str, unit: str) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ControllerError(f"{name} must be > 0 {unit}, got {value}")


@dataclass(frozen=True)
class PPCParams:
    """Gains and funnel of :class:`PPCController`. Defaults work on the planar arm and the Panda.

    Gains that multiply an inertia are given as rates or natural frequencies and turned into matrices from the
    robot's inertias at run time, so one default serves arms whose inertias differ by orders of magnitude.

    Attributes:
        funnel: The task funnel. Its ``rho_inf`` and ``rho0`` apply to position rows [m]; for the pose task give
            6 entries, or one entry for the position rows and :attr:`orientation_rho_inf` for the rotation rows.
        orientation_rho_inf: ρ∞ of the orientation rows of the pose task when ``funnel.rho_inf`` is one value
            [rad].
        k1: Convergence rate of the transformed error (eq. 28) [1/s].
        barrier_weight: Weights ``P`` (one per task row, or one value) of ``V1 = ½ ξᵀ P ξ`` (eq. 34 has ``P = I``),
            which scale the funnel's barrier force ``L̇ P ξ / ρ`` [N m or N m rad]; ``None`` chooses
            ``P_i = (barrier_frequency · ρ∞_i / L̇(0))² / (J M⁻¹ Jᵀ)_ii`` at ``q0``, so that the barrier's stiffness
            near zero error at ``ρ = ρ∞`` is ``barrier_frequency²`` times the task inertia on every arm.
        barrier_frequency: Natural frequency of the inertia-scaled barrier [rad/s].
        kp: Task damping ``Kp`` (eq. 26) as a scalar, diagonal or matrix [N s/m]; ``None`` uses
            ``Kp = kp_rate · Mx(q)`` at each step.
        kp_rate: Rate of the inertia-scaled ``Kp`` [1/s].
        observer: ``"adaptive"`` (eq. 31), ``"momentum"`` (generalized momentum) or ``"none"``.
        gamma: The adaptive observer's ``Γ`` (eq. 31) as scalar, diagonal or matrix; ``None`` uses
            ``Γ⁻¹ = observer_rate · M(q0)`` at reset.
        observer_rate: Rate of the inertia-scaled adaptive observer [1/s].
        momentum_gain: Rate ``K_O`` of the momentum observer [1/s].
        null_frequency: Natural frequency of the null-space posture spring [rad/s]: ``Kv = ω² M(q_d)``.
        null_damping: Damping ratio of the null space: ``Kλ = 2 ζ ω Mλ(q)``.
        kv: Joint stiffness ``Kv`` (eq. 32) [N m/rad] overriding :attr:`null_frequency`.
        klam: Null-space damping ``Kλ`` (eq. 32) overriding :attr:`null_damping` (r×r).
        posture: Desired posture ``q_d`` of the null-space spring; ``None`` uses the configuration at reset.
        singularity: Damping of the inverses near singular configurations.
        control_period: The control period the controller will run at [s], if known in advance. It caps the
            inertia-scaled barrier at ``max_barrier_step / control_period`` and runs the sample-time check at
            reset; otherwise the check runs on the first measured period.
        max_barrier_step: Largest ``barrier_frequency · control_period`` the inertia-scaled barrier is allowed
            [-]; the Panda's pose task diverged at 0.2 and held at 0.1 (1 ms, measured).
        funnel_recovery: What happens when the error reaches a funnel bound (the sampled loop can overshoot a
            barrier that is too stiff for its period): ``"widen"`` restarts the funnel around the current error
            (ρ0 = ρ∞ + rho0_margin·|e|) with ρ∞ multiplied by ``widen_factor`` for the rest of the run, counted
            in the ``widenings`` diagnostic; ``"clamp"`` keeps the funnel
            and clamps the transformed error just inside the bound (flagged by ``inside`` = 0).
        widen_factor: Factor (>= 1) on ρ∞ at each widening [-].
        torque_limits: Actuator limits per joint [N m]; the torque is clipped to them and, while a joint is
            clipped, the adaptive observer stops integrating (conditional-integration anti-windup). ``None``:
            no limits.
    """

    funnel: FunnelSpec = field(default_factory=FunnelSpec)
    orientation_rho_inf: float = 0.05
    k1: float = 10.0
    barrier_weight: Gain | None = None
    barrier_frequency: float = 100.0
    kp: Gain | None = None
    kp_rate: float = 20.0
    observer: str = "adaptive"
    gamma: Gain | None = None
    observer_rate: float = 1000.0
    momentum_gain: float = 50.0
    null_frequency: float = 8.0
    null_damping: float = 1.0
    kv: Gain | None = None
    klam: Gain | None = None
    posture: tuple[float, ...] | None = None
    singularity: SingularityDamping = field(default_factory=SingularityDamping)
    control_period: float | None = None
    max_barrier_step: float = 0.1
    funnel_recovery: str = "widen"
    widen_factor: float = 2.0
    torque_limits: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _positive(self.k1, "k1", "[1/s]")
        _positive(self.max_barrier_step, "max_barrier_step", "[-]")
        if not (np.isfinite(self.widen_factor) and self.widen_factor >= 1.0):
            raise ControllerError(f"widen_factor must be >= 1, got {self.widen_factor}")
        if self.control_period is not None:
            _positive(self.control_period, "control_period", "[s]")
        if self.funnel_recovery not in FUNNEL_RECOVERIES:
            raise ControllerError(
                f"unknown funnel_recovery {self.funnel_recovery!r}; choose one of {list_choices(FUNNEL_RECOVERIES)}"
            )
        if self.torque_limits is not None:
            for i, limit in enumerate(self.torque_limits):
                _positive(limit, f"torque_limits[{i}]", "[N m]")
        _positive(self.kp_rate, "kp_rate", "[1/s]")
        _positive(self.barrier_frequency, "barrier_frequency", "[rad/s]")
        _positive(self.observer_rate, "observer_rate", "[1/s]")
        _positive(self.momentum_gain, "momentum_gain", "[1/s]")
        _positive(self.null_frequency, "null_frequency", "[rad/s]")
        _positive(self.null_damping, "null_damping", "[-]")
        _positive(self.orientation_rho_inf, "orientation_rho_inf", "[rad]")
        for name in ("kp", "gamma", "kv", "klam", "barrier_weight"):
            check_gain(getattr(self, name), name)
        if self.barrier_weight is not None and np.ndim(self.barrier_weight) > 1:
            raise ControllerError("barrier_weight must be one value or one per task row (a diagonal)")
        if self.observer not in OBSERVERS:
            raise ControllerError(f"unknown observer {self.observer!r}; choose one of {list_choices(OBSERVERS)}")


class PPCController:
    """Null-space prescribed-performance controller (a :class:`nsppc.control.protocol.Controller`).

    Args:
        robot: The controller's model of the robot (its own ``Data`` is used for the terms).
        reference: Set points or a trajectory for the end effector.
        params: Gains and funnel.

    Diagnostics of each step: ``e``, ``rho``, ``lower``, ``upper``, ``xi``, ``z``, ``lam``, ``tau_hat`` (the
    observer's ``τ̂_d``), ``task_force_hat`` (``J#ᵀ τ̂``, the estimate's task-space force), ``margin`` (smallest
    distance to a funnel bound divided by ρ), ``inside`` (1.0 or 0.0), ``V`` (``½ξᵀPξ + ½zᵀMx z``, the task
    Lyapunov terms the controller can compute; add ``½ τ̃ᵀ Γ τ̃`` with the true ``τ_d`` for the full function),
    ``V_null`` (``½λᵀMλλ + ½q̃ᵀKv q̃``), ``sigma_min`` (of ``J``), ``singular`` (1.0 when the inverses are damped),
    ``segment`` (index of the current set point), ``widenings`` (how many times the funnel was widened so
    far), ``saturated`` (1.0 when the torque was clipped to ``torque_limits``).
    """

    name = "ppc"

    def __init__(self, robot: Robot, reference: Reference, params: PPCParams | None = None) -> None:
        self.robot = robot
        self.reference = reference
        self.params = params or PPCParams()
        p = self.params
        n, m = robot.nv, robot.task_dim
        self.funnel_spec = p.funnel.for_task(robot.task_dim, p.orientation_rho_inf)
        self._kp = None if p.kp is None else gain_matrix(p.kp, m, "kp")
        self._barrier_fixed = (
            None if p.barrier_weight is None else _diagonal_gain(p.barrier_weight, m, "barrier_weight")
        )
        self.P = np.ones(m)
        self._kv_fixed = None if p.kv is None else gain_matrix(p.kv, n, "kv")
        self._klam = None if p.klam is None else gain_matrix(p.klam, n - m, "klam")
        self._gamma_inv_fixed: FloatArray | None = (
            None if p.gamma is None else np.array(np.linalg.inv(gain_matrix(p.gamma, n, "gamma")), dtype=np.float64)
        )
        if p.posture is not None and len(p.posture) != robot.nq:
            raise ControllerError(f"posture must have {robot.nq} entries, got {len(p.posture)}")
        self.basis = NullSpaceBasis(p.singularity)
        self.plan: Plan | None = None
        self.funnel: Funnel | None = None
        self.observer: DisturbanceObserver = NoObserver(n)
        self.Gamma_inv: FloatArray | None = None
        self.Kv = np.zeros((n, n))
        self.posture = np.zeros(robot.nq)
        self._next_restart = 0
        self._restart_at = -math.inf  # the next restart time (less a tolerance): the first compute starts a funnel
        self._segment = -1
        self._t_previous: float | None = None
        self._limits = None if p.torque_limits is None else np.asarray(p.torque_limits, dtype=float)
        if self._limits is not None and self._limits.shape != (n,):
            raise ControllerError(f"torque_limits must have {n} entries (one per joint), got {self._limits.size}")
        self._row_inertia = np.ones(m)
        self._rho_inf = np.ones(m)
        self._slope0 = 1.0
        self.widenings = 0
        self._rho_inf_scale = 1.0
        #: Messages of the sample-time check (also issued as :class:`nsppc.errors.NsppcWarning`).
        self.warnings: list[str] = []
        self._checked_period = False

    def barrier_frequencies(self) -> FloatArray:
        """Natural frequency of the funnel barrier of each task row near zero error at ρ = ρ∞ [rad/s].

        The barrier acts as a spring ``P_i L̇(0)² / ρ∞_i²`` on the row's inertia ``1/(J M⁻¹ Jᵀ)_ii`` at reset.
        """
        return np.sqrt(self.P / self._row_inertia) * self._slope0 / self._rho_inf

    def sample_time_warnings(self, dt: float) -> list[str]:
        """What the control period ``dt`` [s] cannot hold: modes with ``ω · dt`` beyond :data:`SAMPLE_TIME_LIMIT`.

        The discrete-time limit depends on the task inertia through the barrier (a light wrist makes the same
        ``P`` much stiffer), so it is checked per task row. The ``kp``, ``k1`` and null-space rates are checked
        against ``rate · dt <= 0.5``.
        """
        p = self.params
        messages = []
        for i, omega in enumerate(self.barrier_frequencies()):
            if omega * dt > SAMPLE_TIME_LIMIT:
                messages.append(
                    f"task row {i}: the funnel barrier's natural frequency is {omega:.3g} rad/s; at a control period "
                    f"of {dt:.3g} s (omega*dt = {omega * dt:.2f} > {SAMPLE_TIME_LIMIT}) the sampled loop can leave "
                    "the funnel or diverge: lower barrier_weight or barrier_frequency, raise rho_inf, or shorten "
                    "the period"
                )
        kp_rate = p.kp_rate if self._kp is None else float(np.max(np.linalg.eigvals(self._kp / self._row_inertia).real))
        for name, rate in (
            ("kp", kp_rate),
            ("k1", p.k1 * self._slope0),
            ("null space", 2 * p.null_damping * p.null_frequency),
        ):
            if rate * dt > 0.5:
                messages.append(
                    f"{name}: its rate {rate:.3g} 1/s is too fast for a control period of {dt:.3g} s "
                    f"(rate*dt = {rate * dt:.2f} > 0.5)"
                )
        return messages

    def _active_spec(self) -> FunnelSpec:
        """The funnel spec in force: the task's, with ρ∞ widened after each recovery."""
        if self._rho_inf_scale == 1.0:
            return self.funnel_spec
        rho_inf = tuple(float(r) * self._rho_inf_scale for r in np.atleast_1d(self.funnel_spec.rho_inf))
        return dataclasses.replace(self.funnel_spec, rho_inf=rho_inf if len(rho_inf) > 1 else rho_inf[0])

    def _report(self, messages: list[str]) -> None:
        self._checked_period = True
        self.warnings = messages
        for message in messages:
            warnings.warn(f"PPCController: {message}", NsppcWarning, stacklevel=3)

    def reset(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start at time ``t`` [s] from the measured state: plans the reference from the current pose."""
        check_measured_state(q, v, t)
        self.robot.check_state(q, v)
        p = self.params
        terms = self.robot.terms(q, v)
        rotation = terms.rotation if self.robot.task == "pose" else None
        self.plan = self.reference.plan(t, terms.x, rotation)
        self.posture = np.array(p.posture if p.posture is not None else q, dtype=float)
        if self._kv_fixed is not None:
            self.Kv = self._kv_fixed
        else:
            M_posture = self.robot.terms(self.posture, np.zeros(self.robot.nv)).M
            self.Kv = p.null_frequency**2 * M_posture
        # 1 / (J M⁻¹ Jᵀ)_ii is the inertia felt along task row i when the other rows are free (<= Mx_ii); damped
        # like the inverses near a singularity, so that a singular start gives finite weights.
        sigma_min = float(np.linalg.svd(terms.J, compute_uv=False)[-1])
        damping = p.singularity.mu2(sigma_min) * float(np.linalg.norm(terms.Minv, 2))
        self._row_inertia = 1.0 / (np.diag(terms.J @ terms.Minv @ terms.J.T) + damping)
        self._rho_inf = np.broadcast_to(np.asarray(self.funnel_spec.rho_inf, dtype=float), (self.robot.task_dim,))
        self._slope0 = (1.0 + self.funnel_spec.delta) / self.funnel_spec.delta
        if self._barrier_fixed is not None:
            self.P = self._barrier_fixed
        else:
            frequency = p.barrier_frequency
            if p.control_period is not None:  # the sampled loop cannot hold a stiffer barrier (docs/derivation.md)
                frequency = min(frequency, p.max_barrier_step / p.control_period)
            self.P = self._row_inertia * (frequency * self._rho_inf / self._slope0) ** 2
        self.warnings = []
        self._checked_period = False
        if p.control_period is not None:
            self._report(self.sample_time_warnings(p.control_period))
        self.basis.reset()
        if p.observer == "adaptive":
            Gamma_inv: FloatArray = (
                self._gamma_inv_fixed
                if self._gamma_inv_fixed is not None
                else np.array(p.observer_rate * terms.M, dtype=np.float64)
            )
            self.Gamma_inv = Gamma_inv
            self.observer = AdaptiveObserver(Gamma_inv)
        elif p.observer == "momentum":
            self.observer = MomentumObserver(p.momentum_gain, self.robot.nv)
        else:
            self.observer = NoObserver(self.robot.nv)
        self.observer.reset(terms)
        self.funnel = None
        self._next_restart = 0
        self._restart_at = -math.inf  # the next restart time (less a tolerance): the first compute starts a funnel
        self._segment = -1
        self._t_previous = None
        self.widenings = 0
        self._rho_inf_scale = 1.0
        self._prepare_kernel()

    def _prepare_kernel(self) -> None:
        """The memory :func:`nsppc.control.law.control_step` reads and writes, built once per reset.

        The attributes below are views into its blocks (:func:`nsppc.control.law.memory_layout`).
        """
        p = self.params
        n, m = self.robot.nv, self.robot.task_dim
        r = n - m
        layout = law.memory_layout(n, m)
        memory = np.zeros(sum(size for _, size in layout.values()))

        def block(name: str, *shape: int) -> FloatArray:
            return _memory_block(memory, layout, name).reshape(shape or (layout[name][1],))

        narrow = block("narrow", layout["narrow"][1] // m, m)
        wide = block("wide", layout["wide"][1] // n, n)
        block("P")[:] = self.P
        if self._kp is not None:
            narrow[law.KP_ROW : law.KP_ROW + m] = self._kp
        narrow[law.KP_ROW + m : law.KP_ROW + 2 * m] = np.eye(m)  # σ_min's warm start
        if self._klam is not None:
            block("Klam")[:] = self._klam.ravel()
        block("limits")[:] = np.inf if self._limits is None else self._limits
        wide[law.GAMMA_ROW : law.GAMMA_ROW + n] = self.observer.gain_matrix
        wide[n : 2 * n] = self.Kv
        wide[2 * n + r] = self.posture if self.robot.is_vector_space else 0.0
        wide[2 * n + r + 1] = self.robot.frame_support
        wide[2 * n + r + 2 : 2 * n + r + 6, :3] = self.robot.frame_in_parent
        scalars = block("scalars")
        scalars[law.DECAY] = self.funnel_spec.decay
        scalars[law.DELTA] = self.funnel_spec.delta
        scalars[law.CLAMP] = 1.0 if p.funnel_recovery == "clamp" else 0.0
        scalars[law.K1] = p.k1
        scalars[law.KP_RATE] = p.kp_rate
        scalars[law.FIXED_KP] = 0.0 if self._kp is None else 1.0
        scalars[law.NULL_RATE] = 2.0 * p.null_damping * p.null_frequency
        scalars[law.FIXED_KLAM] = 0.0 if self._klam is None else 1.0
        scalars[law.THRESHOLD] = p.singularity.threshold
        scalars[law.MAX_DAMPING] = p.singularity.max_damping
        scalars[law.OBSERVER] = self.observer.kind
        scalars[law.OBSERVER_RATE] = self.observer.rate
        scalars[law.TASK_DIM] = m
        scalars[law.VECTOR_SPACE] = 1.0 if self.robot.is_vector_space else 0.0
        self._memory = memory
        self._bind()
        self._layout = law.diagnostics_layout(n, m)
        self._position_rows = self.robot.position_rows
        self._vector_space = self.robot.is_vector_space
        self._margin_index = self._layout["margin"][0]
        self._inside_index = self._layout["inside"][0]
        self._observer_state = self.observer.state

    def _bind(self) -> None:
        """The views the step works through: into the kernel's memory, and into the robot's ``Data``.

        Made at each reset, and again when a copy or an unpickled controller is restored (:meth:`__setstate__`):
        a copied view would no longer alias what it views.
        """
        n, m = self.robot.nv, self.robot.task_dim
        layout, memory = law.memory_layout(n, m), self._memory
        narrow = _memory_block(memory, layout, "narrow").reshape(-1, m)
        wide = _memory_block(memory, layout, "wide").reshape(-1, n)
        self._scalars = _memory_block(memory, layout, "scalars")
        self._funnel_rows = narrow[law.FUNNEL_ROWS : law.FUNNEL_ROWS + 3]
        self._Z = wide[2 * n : 2 * n + n - m].T  # the kernel keeps the basis as rows
        self._diagnostics = _memory_block(memory, layout, "diagnostics")
        self._tau = _memory_block(memory, layout, "tau")
        # the step reads the frame's terms where Robot.dynamics_terms leaves them (live views into its Data)
        self._joint_J, self._joint_Jdot, self._parent_rotation, self._parent_translation = self.robot.frame_views()
        if self.basis._previous is not None:
            self.basis._previous = self._Z

    _VIEWS = ("_scalars", "_funnel_rows", "_Z", "_diagnostics", "_tau", "_joint_J", "_joint_Jdot",
              "_parent_rotation", "_parent_translation")  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        """The controller without its views (for ``copy.deepcopy`` and pickle; :meth:`__setstate__` remakes them)."""
        return {key: value for key, value in self.__dict__.items() if key not in self._VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a copied or unpickled controller and remake its views into its own memory and robot."""
        self.__dict__.update(state)
        if "_memory" in state:
            self._bind()

    def _start_funnel(self, funnel: Funnel) -> None:
        self.funnel = funnel
        self._funnel_rows[0] = funnel.rho0
        self._funnel_rows[1] = funnel.rho_inf
        self._funnel_rows[2] = funnel.sign
        self._scalars[law.T0] = funnel.t0

    def compute(self, t: float, q: FloatArray, v: FloatArray) -> Command:
        """The torque for the measured state ``(q, v)`` at time ``t`` [s].

        Raises:
            ControllerError: Not reset, the measured state is not finite, or the reference does not fit the task.
        """
        if self.plan is None:
            raise ControllerError("PPCController.compute called before reset")
        if not math.isfinite(t):
            raise ControllerError(f"measured time is not finite: {t}")
        q, v = np.asarray(q, dtype=np.float64), np.asarray(v, dtype=np.float64)  # the kernel takes float arrays
        M, C, g = self.robot.dynamics_terms(q, v)
        ref = self.plan.sample(t)
        if t >= self._restart_at:
            restarts = self.plan.restarts
            reached = self._next_restart
            while self._next_restart < len(restarts) and t >= restarts[self._next_restart] - 1e-9:
                self._segment = self._next_restart
                self._next_restart += 1
            self._restart_at = restarts[self._next_restart] - 1e-9 if self._next_restart < len(restarts) else math.inf
            if self._next_restart > reached:  # eq. (19) restarts at each new set point
                check_measured_state(q, v, t)
                check_reference(self._position_rows, self.robot.task_dim, ref)
                self._start_funnel(self._active_spec().start(t, self._error(q, v, ref)))
        if self.funnel is None:
            raise ControllerError(
                f"compute at t={t:.6g} s is before the reference starts at {self.plan.restarts[0]:.6g} s"
            )
        t_previous = self._t_previous
        if not self._checked_period and t_previous is not None and t > t_previous:
            self._report(self.sample_time_warnings(t - t_previous))
        rotation_d = _NO_ROTATION if ref.rotation is None else ref.rotation
        q_or_error = q if self._vector_space else self.robot.difference(self.posture, q)  # q̃ formed in the step
        arguments = (M, C, g, self._joint_J, self._joint_Jdot, self._parent_rotation, self._parent_translation,
                     v, q_or_error, ref.position, ref.velocity, ref.acceleration, rotation_d, ref.angular_velocity,
                     ref.angular_acceleration, self._observer_state, self._memory, t,
                     0.0 if t_previous is None else t - t_previous, self.basis._previous is not None,
                     float(self._segment))  # fmt: skip
        status = law.control_step(*arguments)
        if status != law.DONE:  # one comparison on the common path
            if status == law.OUTSIDE:
                # Degrade gracefully: restart the funnel around the error instead of pushing on a clamped
                # barrier, and widen ρ∞ for the rest of the run: the barrier's stiffness goes as 1/ρ², so a loop
                # that overshot it gets one it can hold (a sampled loop too slow for its barrier widens until it
                # holds).
                diagnostics = self._diagnostics
                check_measured_state(q, v, t)
                self.widenings += 1
                self._rho_inf_scale *= self.params.widen_factor
                e = self._error(q, v, ref)
                self._start_funnel(dataclasses.replace(self._active_spec(), rho0=None).start(t, e))
                scalars = self._scalars
                scalars[law.WIDENINGS] = self.widenings
                scalars[law.CLAMP] = 1.0  # the restarted funnel holds the error; never recurse
                margin = diagnostics[self._margin_index]
                status = law.control_step(*arguments)
                scalars[law.CLAMP] = 0.0
                # the step is reported against the funnel it violated
                diagnostics[self._margin_index] = margin
                diagnostics[self._inside_index] = 0.0
            if status == law.NOT_FINITE:
                check_measured_state(q, v, t)  # a non-finite measurement makes everything non-finite
        self.basis._previous = self._Z
        self._t_previous = t
        # Command is a named tuple: built from its fields without its Python-level __new__ (0.1 µs less)
        return _new_tuple(Command, (self._tau.copy(), Diagnostics(self._diagnostics.copy(), self._layout)))

    def _error(self, q: FloatArray, v: FloatArray, ref: RefSample) -> FloatArray:
        """The task error ``e`` of the state against a reference sample (where a funnel starts; rare)."""
        m = self.robot.task_dim
        _, _, _, J6, J6dot, placement = self.robot.pinocchio_terms(q, v)  # after it, the step's views hold again
        return error_of(J6[:m], J6dot[:m], placement[:3, 3], placement[:3, :3], v, ref).e


@register_controller("ppc", PPCParams)
def make_ppc(robot: Robot, reference: Reference, params: PPCParams | None = None) -> PPCController:
    """Registry factory of :class:`PPCController`."""
    return PPCController(robot, reference, params)
