"""The named records the control step (:func:`nsppc.control.ppc.law.control_step`) reads and writes.

The step works on five records, each a set of named arrays and numbers, gathered in one :data:`Law`:

* ``gains``: what :class:`nsppc.control.ppc.PPCController` fixes at reset (``P``, ``Kp``, ``Kv``, ``Γ⁻¹``, …), a
  named tuple of the fields :data:`RESET_GAINS` declares and the :class:`nsppc.control.ppc.PPCParams` fields that
  the step reads as they are (:func:`nsppc.control.ppc.params.law_gain`: ``k1``, ``kp_rate``);
* ``model``: the robot's terms of the current state, as live views into its Pinocchio ``Data`` (``M``, ``C``,
  ``g``, the joint Jacobians) and the end-effector frame's fixed placement in its parent joint;
* ``state``: what carries from one step to the next (the funnel, the null-space basis, the observer, the torque);
* ``out``: the torque, the null-space torque and the diagnostics (:data:`DIAGNOSTICS`), a named tuple of views
  into the arrays the controller returns;
* ``work``: the step's intermediate quantities, by name (:data:`WORK_FIELDS`), so that the step allocates nothing.

The reference of each step is a record too (:func:`new_reference`; :func:`new_position_reference`, without an
orientation, for a position task). The two records the step only reads (``gains``; ``out``, whose arrays it
writes into) are named tuples made in Python from their schema (:class:`nsppc.numerics.records.Field`), which also
gives their Numba type and their docs. The others are Numba ``StructRef`` records (mutable structs handed by
reference, so the step's call passes one object instead of tens of arrays) made by compiled constructors; with
``NUMBA_DISABLE_JIT=1`` those return plain Python objects with the same attributes, and the same source of the step
runs on them uncompiled.
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.experimental import structref

from nsppc.control.ppc.law_work import WORK
from nsppc.control.ppc.observers import OBSERVER_STATE_TYPE, new_observer_state
from nsppc.control.ppc.params import PPCParams, law_gain_names
from nsppc.errors import ControllerError
from nsppc.numerics.linalg import kernel
from nsppc.numerics.records import (
    COMPILED,
    Field,
    Record,
    any_matrix,
    any_vector,
    matrix,
    new,
    record_type,
    schema_record,
    tuple_record,
    tuple_value,
    vector,
)

FloatArray = Any  # the records' fields are NumPy arrays; Numba types them below

#: The diagnostics of a PPC step, in the order of their flat vector (:class:`nsppc.control.protocol.Diagnostics`):
#: name → size (``"m"`` a task row each, ``"n"`` a joint each, ``"r"`` a null-space coordinate each, ``""`` a scalar)
#: and meaning. The step writes each into the ``out`` record's field of the same name (:func:`outputs_record`).
DIAGNOSTICS: dict[str, tuple[str, str]] = {
    "e": ("m", "the task error [m, rad]"),
    "rho": ("m", "the funnel ρ (eq. 19) [m, rad]"),
    "lower": ("m", "the funnel's lower bound on e (eq. 20) [m, rad]"),
    "upper": ("m", "its upper bound [m, rad]"),
    "xi": ("m", "the transformed error ξ (eqs. 22-23)"),
    "z": ("m", "the residual velocity z = ė − ė_d (eq. 25)"),
    "lam": ("r", "the null-space velocity λ = Z# q̇"),
    "tau_hat": ("n", "the observer's estimate τ̂_d [N m]"),
    "task_force_hat": ("m", "its task-space force J#ᵀτ̂ [N, N m]"),
    "margin": ("", "the smallest distance to a funnel bound over ρ"),
    "inside": ("", "1.0 inside the funnel, 0.0 outside"),
    "V": ("", "½ξᵀPξ + ½zᵀMx z, the task Lyapunov terms the controller can compute (§7.1)"),
    "V_null": ("", "½λᵀMλλ + ½q̃ᵀKv q̃ + U, the null space's"),
    "sigma_min": ("", "the smallest singular value of J"),
    "singular": ("", "1.0: the inverses were damped (§8)"),
    "segment": ("", "the set point's index"),
    "widenings": ("", "funnel widenings so far (§11)"),
    "saturated": ("", "1.0: the torque was clipped"),
}


def diagnostics_layout(n: int, m: int) -> dict[str, tuple[int, int]]:
    """Where each diagnostic of :data:`DIAGNOSTICS` lies in the flat vector of the step's diagnostics.

    Returns:
        Name → ``(start, size)``; a size of 0 marks a scalar (one entry, read as a float).
    """
    sizes = {"m": m, "n": n, "r": n - m, "": 0}
    layout, start = {}, 0
    for name, (size_name, _) in DIAGNOSTICS.items():
        size = sizes[size_name]
        layout[name] = (start, size)
        start += max(size, 1)
    return layout


#: The ``gains`` the controller works out at reset from the params and the robot (name → type and meaning). The
#: record's other fields are :func:`nsppc.control.ppc.params.law_gain` fields of the params, each a float.
RESET_GAINS: dict[str, Field] = {
    "P": Field(vector, "barrier weights of V1 = ½ ξᵀ P ξ (m,) (docs/derivation.md §4)"),
    "Kp": Field(matrix, "fixed task damping (m, m) [N s/m], used if fixed_kp"),
    "fixed_kp": Field(types.boolean, "use Kp; else Kp = kp_rate · Mx(q) at each step"),
    "Kv": Field(matrix, "posture stiffness (n, n) [N m/rad] (eq. 32), floored (PostureGains)"),
    "Klam": Field(matrix, "fixed null-space damping Kλ (r, r), used if fixed_klam"),
    "fixed_klam": Field(types.boolean, "use Klam; else Kλ = null_rate · Mλ(q)"),
    "null_rate": Field(types.float64, "2 ζ ω of the default Kλ [1/s]"),
    "Gamma_inv": Field(matrix, "Γ⁻¹ of the adaptive observer (n, n) (eq. 31)"),
    "observer": Field(types.int64, "the observer's kind (nsppc.control.ppc.observers.ADAPTIVE, ...)"),
    "observer_rate": Field(types.float64, "the momentum observer's rate K_O [1/s]"),
    "limits": Field(vector, "torque limits (n,) [N m] (inf for none)"),
    "rate_limits": Field(vector, "torque-rate limits (n,) [N m/s] (inf for none)"),
    "threshold": Field(types.float64, "σ_min(J) below which the inverses are damped (§8)"),
    "max_damping": Field(types.float64, "the damping μ at σ_min = 0 (§8)"),
    "decay": Field(types.float64, "the funnel's decay rate a (eq. 19) [1/s]"),
    "delta": Field(types.float64, "the funnel's asymmetry δ (eq. 20)"),
    # the joint-limit potential and the stiffness floor (docs/derivation.md §6.1; PostureGains gives them)
    "K_floor": Field(vector, "the floor's share ΔK of the diagonal of Kv (n,) [N m/rad or N/m]"),
    "D_floor": Field(vector, "joint damping of the floor's share (n,) [N m s/rad or N s/m]"),
    "max_floor_frequency": Field(types.float64, "the fastest null-space mode ω_max of the floor [rad/s] (inf: none)"),
    "max_floor_rate": Field(types.float64, "the fastest damping rate c_max of its damping [1/s]"),
    "limit_low": Field(vector, "lower − q_d per joint (n,) [rad or m] (-inf for none)"),
    "limit_high": Field(vector, "upper − q_d per joint (n,) [rad or m] (inf for none)"),
    "limit_margin": Field(vector, "the joint-limit potential's margin β per joint (n,) [rad or m]"),
    "limit_stiffness": Field(vector, "its stiffness k per joint (n,) [N m/rad or N/m] (0: no potential)"),
}
#: The ``gains`` record's schema: the params' law gains (floats), then :data:`RESET_GAINS`.
GAINS_SCHEMA: dict[str, Field] = {
    name: Field(types.float64, f"PPCParams.{name}") for name in law_gain_names()
} | RESET_GAINS
#: The ``gains`` record: a named tuple (the step only reads it; the reaction writes into its posture arrays).
LawGains = tuple_record("LawGains", GAINS_SCHEMA, __name__)


def gains_record(params: PPCParams, **reset: Any) -> Any:
    """The ``gains`` record of a reset: the params' law gains, and ``reset`` for every name of :data:`RESET_GAINS`.

    Arrays already of float64 and C order are held, not copied (the reaction changes the posture's in place).

    Raises:
        ControllerError: ``reset`` misses a name of :data:`RESET_GAINS` or has one it does not declare.
    """
    if set(reset) != set(RESET_GAINS):
        missing, unknown = sorted(set(RESET_GAINS) - set(reset)), sorted(set(reset) - set(RESET_GAINS))
        raise ControllerError(f"gains_record: missing {missing}, not gains {unknown}")
    values = {name: getattr(params, name) for name in law_gain_names()} | reset
    return LawGains(**{name: tuple_value(field, values[name]) for name, field in GAINS_SCHEMA.items()})


#: The ``out`` record: the step's torque, its null-space share, and a view into the diagnostics vector for each of
#: :data:`DIAGNOSTICS` (a scalar's is one entry long).
OUTPUTS_SCHEMA: dict[str, Field] = {
    "tau": Field(vector, "the joint torque (n,) [N m]"),
    "tau_null": Field(vector, "its null-space share M Z (λ̇_c − Ż# q̇) (n,) [N m] (eq. 32)"),
} | {name: Field(vector, doc) for name, (_, doc) in DIAGNOSTICS.items()}
LawOutputs = tuple_record("LawOutputs", OUTPUTS_SCHEMA, __name__)


def outputs_record(tau: FloatArray, tau_null: FloatArray, diagnostics: FloatArray, n: int, m: int) -> Any:
    """The ``out`` record on the controller's torque, null-space torque and diagnostics vector (views, not copies).

    ``diagnostics`` is laid out as :func:`diagnostics_layout` gives for ``n`` joints and a task of dimension ``m``.
    """
    layout = diagnostics_layout(n, m)
    views = {name: diagnostics[start : start + max(size, 1)] for name, (start, size) in layout.items()}
    return LawOutputs(tau=tau, tau_null=tau_null, **views)


if COMPILED:

    @structref.register
    class _GainsType(types.StructRef):
        pass

    @structref.register
    class _OutputsType(types.StructRef):
        pass

    @structref.register
    class _ModelType(types.StructRef):
        pass

    @structref.register
    class _StateType(types.StructRef):
        pass

    @structref.register
    class _ReferenceType(types.StructRef):
        pass

    @structref.register
    class _LawType(types.StructRef):
        pass

    class Gains(structref.StructRefProxy):
        """A compiled ``gains`` record (made from a :data:`LawGains` tuple by :func:`new_gains`)."""

    class Outputs(structref.StructRefProxy):
        """A compiled ``out`` record (made from a :data:`LawOutputs` tuple by :func:`new_outputs`)."""

    class Model(structref.StructRefProxy):
        """A compiled ``model`` record."""

    class State(structref.StructRefProxy):
        """A compiled ``state`` record."""

    class Reference(structref.StructRefProxy):
        """A compiled reference record."""

    class Law(structref.StructRefProxy):
        """The compiled records of one controller: ``gains``, ``model``, ``state``, ``out``, ``work``."""

    for _type_class, _proxy in (
        (_ModelType, Model),
        (_StateType, State),
        (_ReferenceType, Reference),
        (_LawType, Law),
    ):
        structref.define_boxing(_type_class, _proxy)  # type: ignore[no-untyped-call]

    MODEL = record_type(
        _ModelType,
        M=matrix, C_T=matrix, g=any_vector, joint_J=any_matrix, joint_Jdot=any_matrix,
        parent_rotation=any_matrix, parent_translation=any_vector, frame_in_parent=matrix, support=vector,
        posture=vector, vector_space=types.boolean,
    )  # fmt: skip
    STATE = record_type(
        _StateType,
        t0=types.float64, rho0=vector, rho_inf=vector, sign=vector, clamp=types.boolean,
        Zt=matrix, follow=types.boolean, V_sigma=matrix, observer=OBSERVER_STATE_TYPE, tau_previous=vector,
        widenings=types.float64, segment=types.float64,
    )  # fmt: skip
    REFERENCE = record_type(
        _ReferenceType,
        x_d=any_vector, xdot_d=any_vector, xddot_d=any_vector, R_d=any_matrix, w_d=any_vector,
        wdot_d=any_vector,
    )  # fmt: skip
    #: A position task's reference: its orientation fields are ``None``, so that the step compiled for it leaves
    #: out the orientation rows of the task error (:func:`nsppc.control.task.error_kernel`).
    POSITION_REFERENCE = record_type(
        _ReferenceType,
        x_d=any_vector, xdot_d=any_vector, xddot_d=any_vector, R_d=types.none, w_d=types.none, wdot_d=types.none,
    )  # fmt: skip
    GAINS = schema_record(_GainsType, Gains, GAINS_SCHEMA)
    OUTPUTS = schema_record(_OutputsType, Outputs, OUTPUTS_SCHEMA)
    LAW = record_type(_LawType, gains=GAINS, model=MODEL, state=STATE, out=OUTPUTS, work=WORK)
    _new = structref.new
else:
    GAINS = MODEL = STATE = OUTPUTS = REFERENCE = POSITION_REFERENCE = LAW = None
    Model = State = Reference = Law = Record  # type: ignore[misc,assignment]
    Gains, Outputs = LawGains, LawOutputs  # type: ignore[misc]  # uncompiled, the tuples are the records


@kernel
def new_gains(gains: Any) -> Any:
    """The compiled ``gains`` record of a :data:`LawGains` tuple (:func:`gains_record`): its fields, by name."""
    return Gains(*gains)  # type: ignore[no-untyped-call]  # the schema's order on both sides (numerics.records.schema_record)


@kernel
def new_outputs(out: Any) -> Any:
    """The compiled ``out`` record of a :data:`LawOutputs` tuple (:func:`outputs_record`)."""
    return Outputs(*out)  # type: ignore[no-untyped-call]


@kernel
def new_model(
    M: FloatArray,
    C_T: FloatArray,
    g: FloatArray,
    joint_J: FloatArray,
    joint_Jdot: FloatArray,
    parent_rotation: FloatArray,
    parent_translation: FloatArray,
    frame_in_parent: FloatArray,
    support: FloatArray,
    posture: FloatArray,
    vector_space: bool,
) -> Any:
    """The ``model`` record (call with keywords).

    Args:
        M: Joint inertia ``(n, n)`` [kg m²], live in Pinocchio's ``Data`` (``crba``), C-ordered: Pinocchio's matrices
            are column-major, and ``M`` is symmetric, so its transposed view is ``M`` itself.
        C_T: The transposed Coriolis matrix ``Cᵀ`` ``(n, n)`` (``Ṁ = C + Cᵀ``; ``computeCoriolisMatrix``): the
            C-ordered view of Pinocchio's column-major ``C``.
        g: Gravity torque ``(n,)`` [N m] (``computeGeneralizedGravity``).
        joint_J: The joints' world-convention Jacobians ``(6, n)`` (``data.J``).
        joint_Jdot: Their time variation ``(6, n)`` (``data.dJ``).
        parent_rotation: World rotation ``(3, 3)`` of the end-effector frame's parent joint.
        parent_translation: Its world position ``(3,)`` [m].
        frame_in_parent: The frame in its parent joint ``(4, 3)``: the rotation's rows, then the position [m].
        support: ``(n,)``, 1.0 for the velocities that move the frame.
        posture: The posture ``q_d`` of the null-space spring ``(n,)`` [rad or m] (vector-space arms).
        vector_space: ``q̃ = q − q_d``; else the step is handed ``q ⊖ q_d`` from ``pin.difference``.
    """
    model = new(MODEL)
    model.M, model.C_T, model.g, model.joint_J, model.joint_Jdot = M, C_T, g, joint_J, joint_Jdot
    model.parent_rotation, model.parent_translation = parent_rotation, parent_translation
    model.frame_in_parent, model.support, model.posture, model.vector_space = (
        frame_in_parent, support, posture, vector_space
    )
    return model


@kernel
def new_state(
    rho0: FloatArray,
    rho_inf: FloatArray,
    sign: FloatArray,
    Zt: FloatArray,
    V_sigma: FloatArray,
    observer: Any,
    tau_previous: FloatArray,
    clamp: bool,
    follow: bool,
) -> Any:
    """The ``state`` record (call with keywords); at reset there is no funnel yet and no previous basis.

    Args:
        rho0: The funnel's ρ0 ``(m,)`` [m or rad], written at each restart (:func:`restart_funnel`).
        rho_inf: Its ρ∞ ``(m,)``.
        sign: Its branch per row, ±1 ``(m,)``.
        Zt: The null-space basis as rows ``Zᵀ`` ``(r, n)``, the previous step's (read once ``follow`` is set).
        V_sigma: The right rotation of the previous ``σ_min(R)`` ``(m, m)`` (identity at reset).
        observer: The observer's state (:data:`nsppc.control.ppc.observers.ObserverState`), compiled on its arrays
            here.
        tau_previous: The torque applied since the previous step ``(n,)`` [N m].
        clamp: Clamp ξ just inside a bound when the error leaves the funnel (``funnel_recovery: clamp``); else the
            step returns without a torque and the controller widens the funnel (§11).
        follow: ``Zt`` holds the previous step's basis (a copied controller's); ``False`` at reset.
    """
    state = new(STATE)
    state.t0, state.rho0, state.rho_inf, state.sign, state.clamp = 0.0, rho0, rho_inf, sign, clamp
    state.Zt, state.follow, state.V_sigma = Zt, follow, V_sigma
    state.observer = new_observer_state(observer)
    state.tau_previous, state.widenings, state.segment = tau_previous, 0.0, -1.0
    return state


@kernel
def new_reference(
    x_d: FloatArray,
    xdot_d: FloatArray,
    xddot_d: FloatArray,
    R_d: FloatArray,
    w_d: FloatArray,
    wdot_d: FloatArray,
) -> Any:
    """A pose task's reference record for one step (see :class:`nsppc.control.reference.RefSample`).

    Args:
        x_d: Desired position rows ``(k,)`` [m].
        xdot_d: Their velocity [m/s].
        xddot_d: Their acceleration [m/s²].
        R_d: Desired orientation ``(3, 3)``.
        w_d: Desired angular velocity ``(3,)`` [rad/s].
        wdot_d: Desired angular acceleration ``(3,)`` [rad/s²].
    """
    reference = new(REFERENCE)
    reference.x_d, reference.xdot_d, reference.xddot_d = x_d, xdot_d, xddot_d
    reference.R_d, reference.w_d, reference.wdot_d = R_d, w_d, wdot_d
    return reference


@kernel
def new_position_reference(x_d: FloatArray, xdot_d: FloatArray, xddot_d: FloatArray) -> Any:
    """A position task's reference record for one step: :func:`new_reference` without an orientation (``None``)."""
    reference = new(POSITION_REFERENCE)
    reference.x_d, reference.xdot_d, reference.xddot_d = x_d, xdot_d, xddot_d
    reference.R_d, reference.w_d, reference.wdot_d = None, None, None
    return reference


@kernel
def new_law(gains: Any, model: Any, state: Any, out: Any, work: Any) -> Any:
    """The records of one controller in one (see the module docstring)."""
    law = new(LAW)
    law.gains, law.model, law.state, law.out, law.work = gains, model, state, out, work
    return law


@kernel
def restart_funnel(
    state: Any, t0: float, rho0: FloatArray, rho_inf: FloatArray, sign: FloatArray, segment: float
) -> None:
    """Start the funnel of eq. (19) at ``t0`` [s] (at each new set point, or when it widens)."""
    state.t0 = t0
    state.segment = segment
    for i in range(rho0.shape[0]):
        state.rho0[i], state.rho_inf[i], state.sign[i] = rho0[i], rho_inf[i], sign[i]


@kernel
def set_recovery(state: Any, clamp: bool, widenings: float) -> None:
    """Whether the step clamps ξ at a bound instead of returning OUTSIDE, and the number of widenings so far.

    The clamp is on for the first step of a widened funnel (``docs/derivation.md`` §11).
    """
    state.clamp = clamp
    state.widenings = widenings
