"""Null-space prescribed-performance control (PPC) with a disturbance observer.

The controller of the paper, derived again and checked (``docs/derivation.md``). Per control step, for the
measured state ``(q, q̇)``:

1. task error ``e``, ``ė`` against the reference, and the funnel ``ρ`` (eq. 19), ``ξ = L(e/ρ)`` (eqs. 22–23);
2. desired error velocity ``ė_d = e ρ̇/ρ − k1 ρ ξ`` (eq. 28, sign of ``k1`` corrected) and ``z = ė − ė_d`` (eq. 25);
3. task acceleration ``ë_c = ė̇_d − Mx⁻¹((Cx + Kp) z + L̇ P ξ/ρ) + J M⁻¹ τ̂`` (eq. 26 with the ``L̇ξ/ρ`` sign and
   the observer term corrected, ``Cx = ½ Ṁx``);
4. null-space acceleration ``λ̇_c = −Mλ⁻¹((Cλ + Kλ) λ + Zᵀ (Kv q̃ + ∂U/∂q))`` (eq. 32 corrected, ``Cλ = ½ Ṁλ``,
   λ_d = 0; ``Kv`` floored, ``U`` the joint-limit potential: §6.1, not in the paper);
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
from typing import Any

import numpy as np

from nsppc.control.ppc import law, law_data
from nsppc.control.ppc.armature import ArmatureEstimator
from nsppc.control.ppc.funnel import Funnel, FunnelSpec
from nsppc.control.ppc.hold import hold_message, hold_torque, restart_estimates, restart_memory
from nsppc.control.ppc.law_data import diagnostics_layout
from nsppc.control.ppc.law_work import new_work
from nsppc.control.ppc.observers import DisturbanceObserver, NoObserver, make_observer
from nsppc.control.ppc.params import PPCParams, diagonal_gain, gain_matrix, per_joint_limits
from nsppc.control.ppc.posture import PostureGains, posture_gains
from nsppc.control.ppc.reaction import LivePosture, Reacting
from nsppc.control.ppc.sample_time import SAMPLE_TIME_LIMIT, barrier_frequencies, loop_rates, sample_time_warnings
from nsppc.control.protocol import (
    Command,
    Diagnostics,
    check_measured_state,
    float_state,
    measured_state,
    register_controller,
)
from nsppc.control.reference import Plan, Reference, RefSample, Segments
from nsppc.control.task import check_reference
from nsppc.errors import ControllerError, NsppcWarning
from nsppc.model.configuration import as_configuration
from nsppc.model.robot import Robot

__all__ = ["SAMPLE_TIME_LIMIT", "PPCController", "PPCParams", "diagnostics_layout"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
_new_tuple = tuple.__new__


class PPCController:
    """Null-space prescribed-performance controller (a :class:`nsppc.control.protocol.Controller`).

    Args:
        robot: The controller's model of the robot (its own ``Data`` is used for the terms).
        reference: Set points or a trajectory for the end effector.
        params: Gains and funnel.

    Diagnostics of each step: those of :data:`nsppc.control.ppc.law_data.DIAGNOSTICS` (names, sizes and
    meanings; ``e``, ``rho``, ``xi``, ``z``, ``tau_hat``, ``margin``, ``inside``, ``V``, ``saturated``, …).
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
            None if p.barrier_weight is None else diagonal_gain(p.barrier_weight, m, "barrier_weight")
        )
        self.P = np.ones(m)
        self._kv_fixed = None if p.kv is None else gain_matrix(p.kv, n, "kv")
        self._klam = None if p.klam is None else gain_matrix(p.klam, n - m, "klam")
        self._gamma_inv_fixed: FloatArray | None = (
            None if p.gamma is None else np.array(np.linalg.inv(gain_matrix(p.gamma, n, "gamma")), dtype=np.float64)
        )
        #: The desired posture q_d (nq numbers; the params may give one angle per joint), or None: q at reset.
        self._posture_d = None if p.posture is None else as_configuration(robot, p.posture, "posture", ControllerError)
        self.plan: Plan | None = None
        self.funnel: Funnel | None = None
        self.observer: DisturbanceObserver = NoObserver(n)
        #: With the momentum observer: the estimate of the rotor inertia the model lacks (docs/derivation.md §5.1).
        self.armature = None if p.observer != "momentum" or p.armature_memory is None else ArmatureEstimator(
            robot, p.momentum_gain, p.armature_memory, p.armature_max)
        self.Gamma_inv: FloatArray | None = None
        self.Kv = np.zeros((n, n))
        #: The posture terms of the null space (Kv, its floor's damping, the joint-limit potential), set at reset.
        self.posture_gains: PostureGains | None = None
        self.posture = np.zeros(robot.nq)
        self._q_shape, self._v_shape = (robot.nq,), (robot.nv,)
        self._segments = Segments(())  # which set point the reference is at (eq. 19 restarts), set at reset
        self._t_previous: float | None = None
        self._limits, self._rate_limits = per_joint_limits(p.torque_limits, p.torque_rate_limit, n)
        self._row_inertia, self._rho_inf, self._slope0 = np.ones(m), np.ones(m), 1.0
        self.widenings, self._rho_inf_scale, self.held_steps, self._restarting = 0, 1.0, 0, False  # _hold: §11.2
        #: Messages of the sample-time check (also issued as :class:`nsppc.errors.NsppcWarning`).
        self.warnings: list[str] = []
        self._checked_period = False

    def barrier_frequencies(self) -> FloatArray:
        """Each task row's barrier frequency [rad/s] (:func:`nsppc.control.ppc.sample_time.barrier_frequencies`)."""
        return barrier_frequencies(self.P, self._row_inertia, self._slope0, self._rho_inf)

    def sample_time_warnings(self, dt: float) -> list[str]:
        """What the control period ``dt`` [s] cannot hold (:mod:`nsppc.control.ppc.sample_time`)."""
        rates = loop_rates(self.params, self._kp, self._row_inertia, self._slope0)
        return sample_time_warnings(self.barrier_frequencies(), rates, dt)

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
        q, v = measured_state(self.robot, q, v, t)
        p = self.params
        if self.armature is not None:
            self.armature.reset(self.robot, v)  # the model's inertia as given, before any estimate
        terms = self.robot.terms(q, v)
        rotation = terms.rotation if self.robot.task == "pose" else None
        self.plan = self.reference.plan(t, terms.x, rotation)
        self.posture = np.array(self._posture_d if self._posture_d is not None else q, dtype=float)
        # Kv (ω² M(q_d), floored), the floor's damping and the joint-limit potential (docs/derivation.md §6.1)
        self.posture_gains = posture_gains(self.robot, self.posture, p, self._kv_fixed)
        self.Kv = self.posture_gains.Kv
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
        if p.observer == "adaptive":
            fixed = self._gamma_inv_fixed
            self.Gamma_inv = fixed if fixed is not None else np.array(p.observer_rate * terms.M, dtype=np.float64)
        self.observer = make_observer(p.observer, self.robot.nv, p.momentum_gain, self.Gamma_inv)
        self.observer.reset(terms)
        self.funnel = None
        self._segments = Segments(self.plan.restarts)
        self._t_previous = None
        self.widenings, self.held_steps, self._restarting = 0, 0, False
        self._rho_inf_scale = 1.0
        self._prepare_kernel()

    def _prepare_kernel(self) -> None:
        """The arrays the control step reads and writes, made once per reset (:mod:`nsppc.control.ppc.law_data`)."""
        p = self.params
        n, m = self.robot.nv, self.robot.task_dim
        r = n - m
        assert self.posture_gains is not None  # made by reset, before this
        self._gains = law_data.gains_record(  # and the params' law gains: k1, kp_rate (params.law_gain)
            p,
            P=np.array(self.P, dtype=float),
            Kp=np.eye(m) if self._kp is None else np.array(self._kp, dtype=float),
            fixed_kp=self._kp is not None,
            **dataclasses.asdict(self.posture_gains),  # Kv, D_floor and the joint-limit potential (§6.1)
            Klam=np.zeros((r, r)) if self._klam is None else np.array(self._klam, dtype=float),
            fixed_klam=self._klam is not None,
            null_rate=2.0 * p.null_damping * p.null_frequency,  # Kλ = 2ζω Mλ (docs/derivation.md §1)
            Gamma_inv=self.observer.gain_matrix,
            observer=self.observer.kind,
            observer_rate=self.observer.rate,
            limits=np.full(n, np.inf) if self._limits is None else np.array(self._limits, dtype=float),
            rate_limits=self._rate_limits.copy(),  # [N m/s], inf for none
            threshold=p.singularity.threshold,
            max_damping=p.singularity.max_damping,
            decay=self.funnel_spec.decay,
            delta=self.funnel_spec.delta,
        )
        self._state: dict[str, Any] = {
            "rho0": np.zeros(m),
            "rho_inf": np.zeros(m),
            "sign": np.ones(m),
            "Zt": np.zeros((r, n)),  # the null-space basis as rows Zᵀ
            "V_sigma": np.eye(m),  # σ_min's warm start
            "observer": self.observer.state,
            "tau_previous": np.zeros(n),
        }
        self._layout = diagnostics_layout(n, m)
        self._diagnostics = np.zeros(sum(max(size, 1) for _, size in self._layout.values()))
        self._tau, self._tau_sent = np.zeros(n), np.zeros(n)  # the step's output; the last command sent
        self._tau_null = np.zeros(n)
        self._position_rows = self.robot.position_rows
        self._vector_space = self.robot.is_vector_space
        self._followed = False
        self._clamps = p.funnel_recovery == "clamp"  # else the step reports OUTSIDE and the funnel widens
        self._bind()

    def _bind(self) -> None:
        """The compiled records of the step (:func:`nsppc.control.ppc.law_data.new_law`) on this controller's arrays.

        Made at each reset, and again when a copy or an unpickled controller is restored (:meth:`__setstate__`):
        the model's arrays are live views into this robot's Pinocchio ``Data``.
        """
        joint_J, joint_Jdot, parent_rotation, parent_translation = self.robot.frame_views()
        data, n = self.robot.data, self.robot.nv
        posture = self.posture if self.robot.is_vector_space else np.zeros(n)  # else q̃ comes from pin.difference
        model = law_data.new_model(
            M=data.M.T, C_T=data.C.T, g=data.g, joint_J=joint_J, joint_Jdot=joint_Jdot, parent_rotation=parent_rotation,
            parent_translation=parent_translation, frame_in_parent=np.ascontiguousarray(self.robot.frame_in_parent),
            support=self.robot.frame_support, posture=np.ascontiguousarray(posture, dtype=float),
            vector_space=self.robot.is_vector_space,
        )  # fmt: skip
        self._out = law_data.outputs_record(self._tau, self._tau_null, self._diagnostics, n, self.robot.task_dim)
        self._law_state = law_data.new_state(**self._state, clamp=self._clamps, follow=self._followed)
        work = new_work(n, self.robot.task_dim)
        gains, out = law_data.new_gains(self._gains), law_data.new_outputs(self._out)
        self._law = law_data.new_law(gains, model, self._law_state, out, work)
        if self.funnel is not None:  # a restored controller goes on with its funnel
            self._restart(self.funnel)
            law_data.set_recovery(self._law_state, self._clamps, float(self.widenings))
        self._reference_sample: RefSample | None = None
        self._reference: Any = None

    _RECORDS = ("_law", "_law_state", "_out", "_reference", "_reference_sample")  # compiled: remade, not copied

    def __getstate__(self) -> dict[str, Any]:
        """The controller without its compiled records (for ``copy.deepcopy`` and pickle; :meth:`__setstate__`)."""
        return {key: value for key, value in self.__dict__.items() if key not in self._RECORDS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a copied or unpickled controller and remake its records on its own arrays and robot."""
        self.__dict__.update(state)
        if "_state" in state:
            self._bind()

    @property
    def null_space_basis(self) -> FloatArray | None:
        """The orthonormal null-space basis ``Z`` ``(n, r)`` of the last step (a copy), ``None`` before one."""
        return np.array(self._state["Zt"].T) if getattr(self, "_followed", False) else None

    def live_posture(self) -> LivePosture:
        """The posture arrays the next step reads, to be changed in place (:mod:`nsppc.control.ppc.reaction`)."""
        g = self._gains  # the arrays the step's records hold (made at reset)
        return LivePosture(self.posture, g.Kv, g.limit_low, g.limit_high, g.K_floor.copy())

    @property
    def null_space_torque(self) -> FloatArray:
        """The last step's null-space torque ``M Z (λ̇_c − Ż# q̇)`` ``(n,)`` [N m] (a copy; eq. 32, §6)."""
        return self._tau_null.copy()

    def _restart(self, funnel: Funnel) -> None:
        """Hand the funnel (eq. 19) to the step."""
        state, segment = self._law_state, float(self._segments.segment)
        law_data.restart_funnel(state, funnel.t0, funnel.rho0, funnel.rho_inf, funnel.sign, segment)

    def _start_funnel(self, funnel: Funnel) -> None:
        self.funnel = funnel
        self._restart(funnel)

    def _step_reference(self, ref: RefSample) -> Any:
        """The reference record of a sample (the same record while the sample is the same, at rest)."""
        if ref is not self._reference_sample:
            if ref.rotation is None:  # a position task: no orientation, and the step compiled without its rows
                self._reference = law_data.new_position_reference(ref.position, ref.velocity, ref.acceleration)
            else:
                self._reference = law_data.new_reference(ref.position, ref.velocity, ref.acceleration, ref.rotation,
                                                ref.angular_velocity, ref.angular_acceleration)  # fmt: skip
            self._reference_sample = ref
        return self._reference

    def compute(self, t: float, q: FloatArray, v: FloatArray) -> Command:
        """The torque for the measured state ``(q, v)`` at time ``t`` [s].

        Raises:
            ControllerError: Not reset, the measured state is not finite, or the reference does not fit the task.
        """
        if self.plan is None:
            raise ControllerError("PPCController.compute called before reset")
        if not math.isfinite(t):
            raise ControllerError(f"measured time is not finite: {t}")
        q, v = float_state(self.robot, q, v, t, (self._q_shape, self._v_shape))  # the step takes float arrays
        ref = self.plan.sample(t)
        if self._restarting:  # the step after a hold starts as the first after a reset, from this state (§11.2)
            restart_estimates(self.robot, self.observer, self.armature, q, v)
        elif self.armature is not None and self._t_previous is not None:  # the model's M + Â (§5.1)
            self.armature.step(self.robot, self.observer, v, t - self._t_previous, ref)
        self.robot.dynamics_terms(q, v)  # the passes leave M, C, g and the joint Jacobians in the step's model
        if self._segments.advance(t):  # eq. (19) restarts at each new set point
            check_measured_state(q, v, t)
            check_reference(self._position_rows, self.robot.task_dim, ref)
            self._start_funnel(self._active_spec().start(t, self._error(q, v, ref)))
        if self.funnel is None:
            raise ControllerError(
                f"compute at t={t:.6g} s is before the reference starts at {self.plan.restarts[0]:.6g} s"
            )
        t_previous = self._t_previous
        if t_previous is not None and t < t_previous:
            raise ControllerError(f"measured time went backwards: t={t:.9g} s after {t_previous:.9g} s")
        if not self._checked_period and t_previous is not None and t > t_previous:
            self._report(self.sample_time_warnings(t - t_previous))
        q_or_error = q if self._vector_space else self.robot.difference(self.posture, q)  # q̃ formed in the step
        reference = self._step_reference(ref)
        dt = 0.0 if t_previous is None else t - t_previous  # 0: nothing to integrate yet (after a hold: the box)
        self._restarting = False
        status = law.control_step(self._law, reference, v, q_or_error, t, dt)
        if status != law.DONE:  # one comparison on the common path
            if status == law.OUTSIDE:
                status = self._widen(t, q, v, ref, reference, q_or_error, dt)
            if status == law.NOT_FINITE:
                check_measured_state(q, v, t)  # a non-finite measurement makes everything non-finite
                self._hold(t, q, v, dt)  # a finite state whose terms overflow (§11.2)
        self._followed, self._t_previous = status != law.NOT_FINITE, t  # after a hold: a basis afresh
        self._tau_sent[:] = self._tau  # the step writes τ_prev with what it computed, NaN too: a hold's rate box
        # Command is a named tuple: built from its fields without its Python-level __new__
        return _new_tuple(Command, (self._tau.copy(), Diagnostics(self._diagnostics.copy(), self._layout)))

    def _widen(
        self, t: float, q: FloatArray, v: FloatArray, ref: RefSample, reference: Any, q_or_error: FloatArray, dt: float
    ) -> int:
        """Degrade gracefully when the error left the funnel (``docs/derivation.md`` §11).

        The funnel restarts around the error instead of pushing on a clamped barrier, and ρ∞ widens for the rest
        of the run: the barrier's stiffness goes as 1/ρ², so a loop that overshot it gets one it can hold. The
        step is reported against the funnel it violated.
        """
        check_measured_state(q, v, t)
        out = self._out  # the step's diagnostics, by name
        self.widenings += 1
        self._rho_inf_scale *= self.params.widen_factor
        e = self._error(q, v, ref)
        self._start_funnel(dataclasses.replace(self._active_spec(), rho0=None).start(t, e))
        law_data.set_recovery(self._law_state, True, float(self.widenings))  # the restarted funnel holds the error
        margin = float(out.margin[0])
        status = int(law.control_step(self._law, reference, v, q_or_error, t, dt))
        law_data.set_recovery(self._law_state, self._clamps, float(self.widenings))
        out.margin[0], out.inside[0] = margin, 0.0
        return status

    def _hold(self, t: float, q: FloatArray, v: FloatArray, dt: float) -> None:
        """No finite torque from a finite state: hold the arm and start the step's memory again (§11.2)."""
        g = self.robot.terms(q, np.zeros(self.robot.nv)).g  # [N m]; of q only
        self._tau[:] = hold_torque(g, self._limits, self._rate_limits, self._tau_sent, dt)
        restart_memory(self._state, self._tau)
        self._followed, self._restarting, self.held_steps = False, True, self.held_steps + 1  # _bind: no basis
        self._bind()  # the step's records again
        if self.held_steps == 1:
            self.warnings.append(message := hold_message(t, v))
            warnings.warn(f"PPCController: {message}", NsppcWarning, stacklevel=3)

    def _error(self, q: FloatArray, v: FloatArray, ref: RefSample) -> FloatArray:
        """The task error ``e`` of the state against a reference sample (where a funnel starts; rare).

        The step's own first part (:func:`nsppc.control.ppc.law.task_error`), on the terms of ``(q, v)`` that
        :meth:`compute` left in the model.
        """
        q_or_error = q if self._vector_space else self.robot.difference(self.posture, q)
        e = np.empty(self.robot.task_dim)
        law.task_error_into(self._law, self._step_reference(ref), v, q_or_error, e)
        return e


@register_controller("ppc", PPCParams)
def make_ppc(robot: Robot, reference: Reference, params: PPCParams | None = None) -> PPCController | Reacting:
    """Registry factory of :class:`PPCController`, in a collision reaction when ``params.reaction`` asks for one."""
    ppc, p = PPCController(robot, reference, params), params or PPCParams()
    return ppc if p.reaction == "none" else Reacting(ppc, p.reaction, p.collision_threshold, p.retract_distance)
