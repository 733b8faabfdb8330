"""The gains and funnel of :class:`nsppc.control.ppc.PPCController`, validated when they are made.

Gains that multiply an inertia are given as rates or natural frequencies and turned into matrices from the
robot's inertias at reset (``docs/derivation.md`` §1), so one default serves arms whose inertias differ by orders
of magnitude.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from nsppc.control.nullspace import SingularityDamping
from nsppc.control.ppc.funnel import FunnelSpec
from nsppc.control.ppc.observers import OBSERVERS
from nsppc.control.ppc.reaction import REACTIONS
from nsppc.errors import ControllerError, list_choices

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
FUNNEL_RECOVERIES: tuple[str, ...] = ("widen", "clamp")
Gain = float | tuple[float, ...] | tuple[tuple[float, ...], ...]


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


def diagonal_gain(value: Gain, size: int, name: str) -> FloatArray:
    """Positive weights from one value or ``size`` values (a diagonal gain kept as a vector)."""
    array = np.asarray(value, dtype=float)
    if array.ndim > 1:
        raise ControllerError(f"{name} must be one value or {size} values (a diagonal), got shape {array.shape}")
    return np.diag(gain_matrix(array, size, name)).copy()


def per_joint_limits(
    limits: Sequence[float] | None, rates: float | Sequence[float] | None, n: int
) -> tuple[FloatArray | None, FloatArray]:
    """The torque limits ``(n,)`` [N m] (``None``: none) and the rate limits ``(n,)`` [N m/s] (``inf``: none).

    Raises:
        ControllerError: Torque limits that are not ``n`` values, or rate limits neither 1 nor ``n``.
    """
    torque = None if limits is None else np.asarray(limits, dtype=float)
    if torque is not None and torque.shape != (n,):
        raise ControllerError(f"torque_limits must have {n} entries (one per joint), got {torque.size}")
    if rates is not None and np.size(rates) not in (1, n):
        raise ControllerError(f"torque_rate_limit must have 1 or {n} entries (one per joint), got {np.size(rates)}")
    return torque, np.broadcast_to(np.asarray(np.inf if rates is None else rates, dtype=float), (n,)).copy()


def law_gain(default: float, unit: str) -> Any:
    """A :class:`PPCParams` field that the control step reads as it is, a number > 0 in ``unit`` (e.g. ``"[1/s]"``).

    Such a field is one of the step's ``gains`` (:data:`nsppc.control.ppc.law_data.GAINS_SCHEMA`) under its own name and
    is checked when the params are made: adding one to :class:`PPCParams` and reading it in the law as
    ``gains.<name>`` is all a new gain of that kind needs.
    """
    return field(default=default, metadata={"law_gain_unit": unit})


def law_gain_names() -> tuple[str, ...]:
    """The :class:`PPCParams` fields made by :func:`law_gain`, in their order."""
    return tuple(f.name for f in fields(PPCParams) if "law_gain_unit" in f.metadata)


def _positive(value: float, name: str, unit: str) -> None:
    if not (np.isfinite(value) and value > 0):
        finite = "" if np.isfinite(value) or np.isnan(value) else "finite and "  # inf is > 0: say what is wrong
        raise ControllerError(f"{name} must be {finite}> 0 {unit}, got {value}")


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
        observer: ``"momentum"`` (generalized momentum, the default: it held tightest on every scenario and arm
            of ``benchmarks/OBSERVERS.md``), ``"adaptive"`` (the paper's eq. 31, which held worse than no observer
            on the paper's step scenario) or ``"none"``.
        gamma: The adaptive observer's ``Γ`` (eq. 31) as scalar, diagonal or matrix; ``None`` uses
            ``Γ⁻¹ = observer_rate · M(q0)`` at reset.
        observer_rate: Rate of the inertia-scaled adaptive observer [1/s].
        momentum_gain: Rate ``K_O`` of the momentum observer [1/s].
        armature_memory: With the momentum observer, the controller identifies the rotor inertia its model lacks
            from the observer's residual and adds it to its model (``docs/derivation.md`` §5.1); this is the fit's
            forgetting time [s]. ``None``: no identification (the model's inertia is used as it is).
        armature_max: The largest rotor inertia the identification gives a joint [kg m² or kg].
        null_frequency: Natural frequency of the null-space posture spring [rad/s]: ``Kv = ω² M(q_d)``, with
            the floor :attr:`kv_floor` on its diagonal.
        kv_floor: Least posture stiffness of a revolute joint [N m/rad] (the diagonal of ``Kv`` is raised to it;
            ``docs/derivation.md`` §6.1). An inertia-scaled spring alone is far too soft on light arms.
        kv_floor_prismatic: Least posture stiffness of a prismatic joint [N/m].
        max_null_step: Largest ``sqrt(kv_floor / M_ii) · control_period`` the floor may give a joint [-]: on a
            very light joint the floor is lowered to what the sampled loop holds (no cap without a
            ``control_period``); at each step the floor is scaled so that no mode of the null-space inertia
            ``Mλ`` is faster (``docs/derivation.md`` §6.1).
        estimate_bandwidth_hz: The bandwidth of the state estimate the controller acts on [Hz] (a model-based
            state filter's; ``nsppc run`` sets it from ``simulation.state_filter``), or ``None`` for a measured
            state. It caps the floor's modes at ``floor_estimate_ratio · 2π · estimate_bandwidth_hz`` in the
            model's inertia too: through a filter that predicts with the model, a floor faster than that loses
            a joint whose real inertia is a few times the model's (a rotor inertia the URDF lacks; §6.1).
        floor_estimate_ratio: That cap over the estimate's bandwidth [-] (0.6 was the stability boundary for
            any rotor inertia on the Panda's last joint; §6.1).
        floor_deflection: With :attr:`torque_limits`, the floor of each joint is at most its limit divided by this
            deflection [rad or m], so that the floor spring alone asks no more than the actuator gives until the
            body is turned this far (on a Panda with 0.5 N m on its last joint the 50 N m/rad floor saturated it
            at once and PPC lost the arm, measured).
        joint_limit_margin: Margin ``β`` of the joint-limit potential as a fraction of each joint's range [-]
            (§6.1): within ``β`` of a limit a spring of stiffness ``joint_limit_gain · Kv_ii`` pushes the joint
            back, in the null space. 0 turns the potential off.
        joint_limit_gain: The potential's stiffness over the posture stiffness ``Kv_ii`` [-].
        null_damping: Damping ratio of the null space: ``Kλ = 2 ζ ω Mλ(q)``.
        kv: Joint stiffness ``Kv`` (eq. 32) [N m/rad] overriding :attr:`null_frequency`.
        klam: Null-space damping ``Kλ`` (eq. 32) overriding :attr:`null_damping` (r×r).
        posture: Desired posture ``q_d`` of the null-space spring: ``nq`` numbers, or one angle per joint (``nv``)
            for an arm with continuous joints; ``None`` uses the configuration at reset.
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
        torque_rate_limit: Largest change of the commanded torque per second [N m/s], one value or one per
            joint: each command stays within ``rate · dt`` of the previous one (a Franka arm refuses commands
            changing faster than 1000 N m/s), with the same anti-windup as :attr:`torque_limits`. ``None``: none.
        reaction: What PPC does on a collision with its body (beyond the paper; :mod:`nsppc.control.ppc.reaction`,
            ``docs/derivation.md`` §13): ``"none"`` (no detection), ``"yield"`` (the posture stiffness goes to
            its floor while in contact) or ``"retract"`` (and the posture target moves away along the contact's
            push). Needs the momentum observer.
        collision_threshold: The detector's threshold on the null-space share of the observer's estimate, less
            its slow baseline [N m].
        retract_distance: How far ``"retract"`` moves the posture target [rad].
    """

    funnel: FunnelSpec = field(default_factory=FunnelSpec)
    orientation_rho_inf: float = 0.05
    k1: float = law_gain(10.0, "[1/s]")
    barrier_weight: Gain | None = None
    barrier_frequency: float = 100.0
    kp: Gain | None = None
    kp_rate: float = law_gain(20.0, "[1/s]")
    observer: str = "momentum"
    gamma: Gain | None = None
    observer_rate: float = 1000.0
    momentum_gain: float = 50.0
    armature_memory: float | None = 2.0
    armature_max: float = 5.0
    null_frequency: float = 8.0
    null_damping: float = 1.0
    kv_floor: float = 50.0
    kv_floor_prismatic: float = 500.0
    max_null_step: float = 0.1
    estimate_bandwidth_hz: float | None = None
    floor_estimate_ratio: float = 0.5
    floor_deflection: float = 1.0
    joint_limit_margin: float = 0.1
    joint_limit_gain: float = 10.0
    kv: Gain | None = None
    klam: Gain | None = None
    posture: tuple[float, ...] | None = None
    singularity: SingularityDamping = field(default_factory=SingularityDamping)
    control_period: float | None = None
    max_barrier_step: float = 0.1
    funnel_recovery: str = "widen"
    widen_factor: float = 2.0
    torque_limits: tuple[float, ...] | None = None
    torque_rate_limit: float | tuple[float, ...] | None = None
    reaction: str = "none"
    collision_threshold: float = 5.0
    retract_distance: float = 0.1

    def __post_init__(self) -> None:
        for gain in fields(self):
            if "law_gain_unit" in gain.metadata:
                _positive(getattr(self, gain.name), gain.name, gain.metadata["law_gain_unit"])
        _positive(self.max_barrier_step, "max_barrier_step", "[-]")
        if not (np.isfinite(self.widen_factor) and self.widen_factor >= 1.0):
            raise ControllerError(f"widen_factor must be >= 1, got {self.widen_factor}")
        if self.control_period is not None:
            _positive(self.control_period, "control_period", "[s]")
        if self.funnel_recovery not in FUNNEL_RECOVERIES:
            raise ControllerError(
                f"unknown funnel_recovery {self.funnel_recovery!r}; choose one of {list_choices(FUNNEL_RECOVERIES)}"
            )
        for name, unit in (("torque_limits", "[N m]"), ("torque_rate_limit", "[N m/s]")):
            values = getattr(self, name)
            try:
                array = np.atleast_1d(np.asarray(() if values is None else values, dtype=float))
            except (TypeError, ValueError):
                raise ControllerError(f"{name} must be numbers {unit}, got {values!r}") from None
            for i, value in enumerate(array):
                if not value > 0:  # inf: no limit on that joint
                    raise ControllerError(f"{name}[{i}] must be > 0 {unit} (inf for none), got {value}")
        _positive(self.barrier_frequency, "barrier_frequency", "[rad/s]")
        _positive(self.observer_rate, "observer_rate", "[1/s]")
        _positive(self.momentum_gain, "momentum_gain", "[1/s]")
        _positive(self.armature_max, "armature_max", "[kg m²]")
        if self.armature_memory is not None:
            _positive(self.armature_memory, "armature_memory", "[s]")
        _positive(self.null_frequency, "null_frequency", "[rad/s]")
        _positive(self.null_damping, "null_damping", "[-]")
        _positive(self.max_null_step, "max_null_step", "[-]")
        if self.estimate_bandwidth_hz is not None:
            _positive(self.estimate_bandwidth_hz, "estimate_bandwidth_hz", "[Hz]")
        _positive(self.floor_estimate_ratio, "floor_estimate_ratio", "[-]")
        _positive(self.floor_deflection, "floor_deflection", "[rad or m]")
        for name, unit in (("kv_floor", "[N m/rad]"), ("kv_floor_prismatic", "[N/m]"), ("joint_limit_gain", "[-]")):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ControllerError(f"{name} must be a number >= 0 {unit}, got {value!r}")
        if not (np.isfinite(self.joint_limit_margin) and 0 <= self.joint_limit_margin < 0.5):
            raise ControllerError(
                "joint_limit_margin must be in [0, 0.5) (a fraction of each joint's range), "
                f"got {self.joint_limit_margin}"
            )
        _positive(self.orientation_rho_inf, "orientation_rho_inf", "[rad]")
        for name in ("kp", "gamma", "kv", "klam", "barrier_weight"):
            check_gain(getattr(self, name), name)
        if self.barrier_weight is not None and np.ndim(self.barrier_weight) > 1:
            raise ControllerError("barrier_weight must be one value or one per task row (a diagonal)")
        if self.observer not in OBSERVERS:
            raise ControllerError(f"unknown observer {self.observer!r}; choose one of {list_choices(OBSERVERS)}")
        if self.reaction not in REACTIONS:
            raise ControllerError(f"unknown reaction {self.reaction!r}; choose one of {list_choices(REACTIONS)}")
        if self.reaction != "none" and self.observer != "momentum":
            raise ControllerError(
                f"reaction {self.reaction!r} detects collisions from the momentum observer's estimate; "
                f"observer is {self.observer!r}"
            )
        _positive(self.collision_threshold, "collision_threshold", "[N m]")
        if not (np.isfinite(self.retract_distance) and self.retract_distance >= 0):
            raise ControllerError(f"retract_distance must be a number >= 0 [rad], got {self.retract_distance}")
