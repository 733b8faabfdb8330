"""A rigid-body simulator for a torque-controlled arm: Pinocchio's ABA, a fixed-step integrator, disturbances.

The plant follows the paper's convention ``M q̈ + C q̇ + g + τ_d = τ``. A :class:`Simulator` runs a controller
at a fixed control period ``dt``: at each step it measures ``(q, v)``, asks the controller for a torque,
saturates it to the torque limits, holds it constant (zero-order hold) and integrates the physics over the
period in ``dt / physics_dt`` sub-steps with semi-implicit Euler or RK4 on the configuration manifold.

The controller can be given an imperfect measurement: the state of ``measurement_delay`` control steps earlier,
with seeded Gaussian noise of standard deviations ``measurement_noise = (σ_q, σ_v)`` added. The log always
holds the true state.

>>> bump = JointTorque([5.0, 0.0, 0.0], Window(1.0, 2.0))                     # doctest: +SKIP
>>> sim = Simulator(robot, dt=1e-3, disturbances=[bump])                     # doctest: +SKIP
>>> log = sim.run(controller, q0, v0, duration=5.0)                          # doctest: +SKIP
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, get_args

import numpy as np
import pinocchio as pin

from nsppc.control.linalg import kernel
from nsppc.control.protocol import Controller, Diagnostics
from nsppc.errors import SimulationDiverged, SimulationError
from nsppc.model.robot import Robot
from nsppc.sim.disturbances import BoundDisturbances, Disturbance, bind_disturbances
from nsppc.sim.simlog import MetaValue, SimLog

__all__ = ["INTEGRATORS", "IntegratorName", "Simulator"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]
IntegratorName = Literal["rk4", "euler"]
#: One control period of physics: ``(q, v, tau, tau_net, t, positions, row, q_out, v_out) -> state code`` (see
#: :meth:`Simulator._rk4_physics`).
_Physics = Callable[
    [FloatArray, FloatArray, FloatArray, "FloatArray | None", float, "FloatArray | None", int, FloatArray, FloatArray],
    int,
]
INTEGRATORS: tuple[str, ...] = get_args(IntegratorName)

#: Relative tolerance on ``dt / physics_dt`` being an integer.
_RATIO_TOL = 1e-9
#: Number of progress reports over a run (at most).
_PROGRESS_REPORTS = 100
#: Pinocchio's convention for ``aba``: the world one gives the same accelerations (to 1e-12 relative) 7 to 15 %
#: faster than the default local one on the planar arm, the Panda and 20- and 50-joint chains (measured).
_WORLD = pin.Convention.WORLD
#: Keys of the diagnostics store that hold the row table of :class:`Diagnostics` and its layout (not logged).
_TABLE, _LAYOUT = "\0table", "\0layout"


@kernel
def _saturate_kernel(tau: FloatArray, limits: FloatArray, out: FloatArray) -> int:
    """Clip ``tau`` to ``±limits`` into ``out``: −1 if ``tau`` is not finite, 1 if an entry was clipped, else 0."""
    clipped = 0
    for i in range(tau.shape[0]):
        value = tau[i]
        if not math.isfinite(value):
            return -1
        if value > limits[i]:
            value, clipped = limits[i], 1
        elif value < -limits[i]:
            value, clipped = -limits[i], 1
        out[i] = value
    return clipped


@kernel
def _state_kernel(q: FloatArray, v: FloatArray, max_speed: float) -> int:
    """0 for a finite state within ``max_speed``; 1 if ``q``, 2 if ``v`` is not finite; 3 if too fast."""
    for i in range(q.shape[0]):
        if not math.isfinite(q[i]):
            return 1
    fast = False
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return 2
        if abs(v[i]) > max_speed:
            fast = True
    return 3 if fast else 0


@kernel
def _log_step(
    k: int,
    q: FloatArray,
    v: FloatArray,
    tau_cmd: FloatArray,
    disturbance: FloatArray,
    log_q: FloatArray,
    log_joint: FloatArray,
    log_saturated: BoolArray,
    table: FloatArray,
    row: FloatArray,
    torques: FloatArray,
) -> int:
    """Write row ``k`` of a run's log, and the torques of the period for the physics.

    One compiled call instead of seven NumPy row assignments (about 0.18 µs each) and a subtraction (about
    0.4 µs); the arrays come in blocks, as each array argument costs about 0.07 µs of dispatch.

    Args:
        k: The row.
        q: Configuration.
        v: Velocity.
        tau_cmd: Commanded torque [N m].
        disturbance: Disturbance torque [N m].
        log_q: The configurations ``(steps, nq)``.
        log_joint: The velocities, commanded torques, disturbances and saturated torques ``(4, steps, nv)``.
        log_saturated: The saturation flags ``(steps,)``.
        table: The controller's diagnostics ``(steps, w)``; receives ``row`` in row ``k`` (``w = 0``: nothing).
        row: The step's diagnostics ``(w,)``.
        torques: ``(3, nv)``: the torque limits (in; ``inf`` for none), the saturated torque (out) and the
            saturated torque minus ``disturbance`` (out; with joint-torque disturbances, the torque the physics'
            first ``aba`` is given) [N m].

    Returns:
        The :func:`_saturate_kernel` code of the command (−1: not finite; the torque rows are then incomplete), or
        −2 if ``row`` does not have the width of ``table`` (nothing written).
    """
    if row.shape[0] != table.shape[1]:
        return -2
    for i in range(q.shape[0]):
        log_q[k, i] = q[i]
    for i in range(row.shape[0]):
        table[k, i] = row[i]
    applied = torques[1]
    clipped = _saturate_kernel(tau_cmd, torques[0], applied)
    for i in range(v.shape[0]):
        log_joint[0, k, i] = v[i]
        log_joint[1, k, i] = tau_cmd[i]
        log_joint[2, k, i] = disturbance[i]
        log_joint[3, k, i] = applied[i]
        torques[2, i] = applied[i] - disturbance[i]
    log_saturated[k] = clipped == 1
    return clipped


@kernel
def _point_position(
    rotation: FloatArray, translation: FloatArray, offset: FloatArray, positions: FloatArray, row: int
) -> None:
    """A point fixed in a joint, in the world, into row ``row`` of ``positions`` [m].

    The row is the first columns of ``rotation · offset + translation`` (the joint's world placement and the
    point's offset in the joint).
    """
    for a in range(positions.shape[1]):
        s = translation[a]
        for b in range(3):
            s += rotation[a, b] * offset[b]
        positions[row, a] = s


@kernel
def _euler_step(
    q: FloatArray, v: FloatArray, a: FloatArray, h: float, max_speed: float, q_out: FloatArray, v_out: FloatArray
) -> int:
    """A semi-implicit Euler step on a vector space: ``v ← v + h a``, then ``q ← q + h v``.

    Returns:
        The new state's :func:`_state_kernel` code (0: finite and within ``max_speed``).
    """
    for i in range(q.shape[0]):
        v_out[i] = v[i] + h * a[i]
        q_out[i] = q[i] + h * v_out[i]
    return _state_kernel(q_out, v_out, max_speed)


@kernel
def _rk4_stage(stages: FloatArray, acceleration: FloatArray, stage: int, h: float) -> None:
    """The state of RK4 stage ``stage + 1`` on a vector space, from stage ``stage``'s velocity and acceleration.

    ``stages`` holds the rows ``q, v`` (the start of the step: stage 1), then the stage states ``q₂, v₂, q₃, v₃,
    q₄, v₄``, then the weighted sum of the stage accelerations so far (``a₁ + 2a₂ + 2a₃`` after stage 3, for
    :func:`_rk4_combine`). Stages 2 and 3 are half a step ``h`` [s] from ``(q, v)``, stage 4 a whole step. The
    kernels of the step take the start state from ``stages`` (one array argument instead of two: about 0.07 µs
    less per call and per array).
    """
    row = 2 * stage  # where the new stage's q goes; its v goes in the next row
    step = h if stage == 3 else 0.5 * h
    for i in range(stages.shape[1]):
        stages[row, i] = stages[0, i] + step * stages[row - 1, i]
        stages[row + 1, i] = stages[1, i] + step * acceleration[i]
        stages[8, i] = acceleration[i] if stage == 1 else stages[8, i] + 2.0 * acceleration[i]


@kernel
def _rk4_start(q: FloatArray, v: FloatArray, stages: FloatArray, acceleration: FloatArray, h: float) -> None:
    """Stage 1 of an RK4 step on a vector space: ``(q, v)`` into the first rows of ``stages``, then stage 2."""
    for i in range(q.shape[0]):
        stages[0, i] = q[i]
        stages[1, i] = v[i]
    _rk4_stage(stages, acceleration, 1, h)


@kernel
def _rk4_start_with_position(
    q: FloatArray,
    v: FloatArray,
    stages: FloatArray,
    acceleration: FloatArray,
    h: float,
    rotation: FloatArray,
    translation: FloatArray,
    offset: FloatArray,
    positions: FloatArray,
    row: int,
) -> None:
    """:func:`_rk4_start` and :func:`_point_position` in one call (one dispatch less per period)."""
    _rk4_start(q, v, stages, acceleration, h)
    _point_position(rotation, translation, offset, positions, row)


@kernel
def _rk4_combine(
    stages: FloatArray, a4: FloatArray, h: float, max_speed: float, q_out: FloatArray, v_out: FloatArray
) -> int:
    """The RK4 step on a vector space from the rows of :func:`_rk4_stage` and the last acceleration.

    Returns:
        The new state's :func:`_state_kernel` code (0: finite and within ``max_speed``).
    """
    for i in range(stages.shape[1]):
        q_out[i] = stages[0, i] + (h / 6.0) * (stages[1, i] + 2.0 * stages[3, i] + 2.0 * stages[5, i] + stages[7, i])
        v_out[i] = stages[1, i] + (h / 6.0) * (stages[8, i] + a4[i])
    return _state_kernel(q_out, v_out, max_speed)


def _positive_time(value: object, name: str) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SimulationError(f"{name} must be a positive number of seconds, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise SimulationError(f"{name} must be a positive, finite number of seconds, got {number}")
    return number


class Simulator:
    """Simulates a robot arm under a controller, with disturbances and torque limits.

    The simulator keeps its own copy of the plant (model and data), so the controller's robot and the plant
    can differ (a controller built on a nominal model, a plant with scaled masses) and the simulator never
    disturbs the data of the robot it was given. The settings below are fixed at construction (setting one raises
    ``AttributeError``): the physics is bound to them once.

    Attributes:
        plant: The simulator's private copy of the robot.
        model: The plant's Pinocchio model.
        data: The plant's Pinocchio data (used for the physics and the log).
        dt: Control period [s].
        physics_dt: Physics step [s]; divides ``dt``.
        substeps: ``dt / physics_dt``.
        integrator: ``"rk4"`` or ``"euler"`` (semi-implicit).
        disturbances: The disturbances, checked against the plant.
        torque_limits: Per-joint torque limits ``(nv,)`` [N m] (``inf``: none), or ``None`` for no limits.
        max_speed: A run stops with :class:`SimulationDiverged` when any ``|v_i|`` exceeds this
            [rad/s or m/s].
        measurement_noise: Standard deviations ``(σ_q, σ_v)`` of the Gaussian noise on the measured
            configuration [rad] and velocity [rad/s] given to the controller.
        measurement_delay: Delay of the measurement [control steps].
        seed: Seed of the noise generator (each run starts a new ``numpy.random.Generator`` from it).
    """

    def __init__(
        self,
        plant: Robot,
        dt: float,
        physics_dt: float | None = None,
        integrator: IntegratorName = "rk4",
        disturbances: Sequence[Disturbance] = (),
        torque_limits: Literal["urdf"] | FloatArray | Sequence[float] | None = None,
        max_speed: float = 1e3,
        measurement_noise: tuple[float, float] | Sequence[float] = (0.0, 0.0),
        measurement_delay: int = 0,
        seed: int = 0,
    ) -> None:
        """Set up a simulation.

        Args:
            plant: The simulated robot; the simulator works on ``plant.copy()``.
            dt: Control period [s]: the controller is called and the torque updated every ``dt``.
            physics_dt: Physics step [s] (default ``dt``); ``dt / physics_dt`` must be an integer.
            integrator: ``"rk4"`` (classic Runge-Kutta on the manifold) or ``"euler"`` (semi-implicit:
                ``v⁺ = v + h a``, ``q⁺ = q ⊕ h v⁺``).
            disturbances: :class:`~nsppc.sim.disturbances.JointTorque` and
                :class:`~nsppc.sim.disturbances.PointForce` objects.
            torque_limits: ``None`` (no limits), ``"urdf"`` (the plant's effort limits) or one limit per joint
                [N m] (``inf`` for none). Commanded torques are clipped to ``±limit``.
            max_speed: Largest joint speed before the run is declared diverged [rad/s or m/s].
            measurement_noise: ``(σ_q, σ_v)``: standard deviations of the zero-mean Gaussian noise added, at
                every control step, to the configuration [rad] (through ``pin.integrate``, so on the manifold)
                and to the velocity [rad/s] that the controller is given (and reset with). ``(0, 0)``: none.
            measurement_delay: The controller at step ``k`` is given the state of step ``k − delay`` (the
                first ``delay`` steps get the initial state) [control steps, >= 0].
            seed: Seed of the measurement noise (>= 0); a run draws from ``numpy.random.default_rng(seed)``,
                so two runs with the same seed see the same noise.

        Raises:
            SimulationError: A step size is not positive and finite, ``physics_dt`` does not divide ``dt``,
                the integrator is unknown, a torque limit is not positive (or has the wrong length), a
                disturbance does not fit the plant, a noise level is negative or not finite, or the delay or
                the seed is not an integer >= 0.
        """
        self.plant = plant.copy()
        self.model = self.plant.model
        self.data = self.plant.data
        self.dt = _positive_time(dt, "dt")
        self.physics_dt = self.dt if physics_dt is None else _positive_time(physics_dt, "physics_dt")
        ratio = self.dt / self.physics_dt
        substeps = round(ratio)
        if substeps < 1 or abs(ratio - substeps) > _RATIO_TOL * max(1.0, ratio):
            raise SimulationError(
                f"physics_dt ({self.physics_dt} s) must divide dt ({self.dt} s) a whole number of times; "
                f"dt / physics_dt = {ratio!r}"
            )
        self.substeps: int = substeps
        self._h = self.dt / substeps
        if integrator not in INTEGRATORS:
            raise SimulationError(f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
        self.integrator: IntegratorName = integrator
        self.disturbances: BoundDisturbances = bind_disturbances(disturbances, self.plant)
        self.torque_limits, self._limits_name = self._check_limits(torque_limits)
        self._no_limits = np.full(self.plant.nv, np.inf)
        self._vector_space = self.plant.is_vector_space
        self._stages = np.empty((9, self.plant.nv))  # RK4 on a vector space: q, v, q₂, v₂, q₃, v₃, q₄, v₄, Σ w a
        try:
            max_speed = float(max_speed)
        except (TypeError, ValueError):
            raise SimulationError(f"max_speed must be a positive number, got {max_speed!r}") from None
        if not max_speed > 0:  # inf is allowed: no speed check, only finiteness
            raise SimulationError(f"max_speed must be positive [rad/s], got {max_speed}")
        self.max_speed = max_speed
        self.measurement_noise = self._check_noise(measurement_noise)
        self.measurement_delay = self._check_count(measurement_delay, "measurement_delay", "[control steps]")
        self.seed = self._check_count(seed, "seed", "")
        self._nv = int(self.model.nv)
        self._nq = int(self.model.nq)
        self._bind()

    #: The settings, fixed at construction: the physics is bound to them (:meth:`_bind`).
    _SETTINGS = frozenset(
        ("plant", "model", "data", "dt", "physics_dt", "substeps", "integrator", "disturbances", "torque_limits",
         "max_speed", "measurement_noise", "measurement_delay", "seed")
    )  # fmt: skip

    def __setattr__(self, name: str, value: Any) -> None:
        """Set an attribute, except a setting once set (:attr:`_SETTINGS`).

        Raises:
            AttributeError: ``name`` is a setting that was already set.
        """
        if name in self._SETTINGS and name in self.__dict__:
            raise AttributeError(
                f"Simulator.{name} is fixed at construction (the physics is bound to it); make a new Simulator "
                "to change it"
            )
        super().__setattr__(name, value)

    @staticmethod
    def _check_noise(noise: tuple[float, float] | Sequence[float]) -> tuple[float, float]:
        try:
            values = tuple(float(x) for x in noise)
        except (TypeError, ValueError):
            raise SimulationError(
                f"measurement_noise must be two numbers (std of q [rad], std of v [rad/s]), got {noise!r}"
            ) from None
        if len(values) != 2:
            raise SimulationError(
                f"measurement_noise must be two numbers (std of q [rad], std of v [rad/s]), got {len(values)}"
            )
        if not all(math.isfinite(x) and x >= 0 for x in values):
            raise SimulationError(f"measurement_noise must be finite and >= 0 [rad, rad/s], got {list(values)}")
        return values[0], values[1]

    @staticmethod
    def _check_count(value: object, name: str, unit: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise SimulationError(f"{name} must be an integer >= 0{' ' + unit if unit else ''}, got {value!r}")
        return int(value)

    def _check_limits(
        self, torque_limits: Literal["urdf"] | FloatArray | Sequence[float] | None
    ) -> tuple[FloatArray | None, str]:
        nv = int(self.model.nv)
        if torque_limits is None:
            return None, "none"
        if isinstance(torque_limits, str):
            if torque_limits != "urdf":
                raise SimulationError(f"torque_limits must be None, 'urdf' or {nv} limits, got {torque_limits!r}")
            limits = self.plant.effort_limits
            bad = [name for name, limit in zip(self.plant.joint_names, limits, strict=True) if not limit > 0]
            if bad:
                raise SimulationError(
                    f"torque_limits='urdf' but {self.plant.name}'s URDF gives no positive effort limit for "
                    f"joints {', '.join(bad)} (limits {limits.tolist()})"
                )
            return limits, "urdf"
        try:
            limits = np.array(torque_limits, dtype=float)
        except (TypeError, ValueError):
            raise SimulationError(f"torque_limits must be None, 'urdf' or {nv} limits, got {torque_limits!r}") from None
        if limits.shape != (nv,):
            raise SimulationError(
                f"torque_limits must have {nv} entries (one per joint of {self.plant.name}) [N m], "
                f"got shape {limits.shape}"
            )
        if not np.all(limits > 0):  # also rejects NaN
            raise SimulationError(f"torque_limits must be positive (inf for none) [N m], got {limits.tolist()}")
        return limits, "custom"

    # ------------------------------------------------------------------ physics

    def _acceleration(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float) -> FloatArray:
        """Joint acceleration under the applied torque ``tau`` and the disturbances at ``(q, t)``."""
        model, data, bound = self.model, self.data, self.disturbances
        if not bound.active:
            return pin.aba(model, data, q, v, tau, _WORLD)  # a new array
        if not bound.has_forces:
            return pin.aba(model, data, q, v, tau - bound.joint_torque(t), _WORLD)
        pin.forwardKinematics(model, data, q)
        tau_joint, fext = bound.terms(data, t)
        if fext is None:
            return pin.aba(model, data, q, v, tau - tau_joint, _WORLD)  # a new array
        return pin.aba(model, data, q, v, tau - tau_joint, fext, _WORLD)

    _DERIVED = ("_physics", "_stage_rows", "_frame_point")

    def _bind(self) -> None:
        """What the physics works through, derived from the rest (at construction, and again after a copy).

        The physics chosen for the plant and integrator, the rows of the RK4 stage array (views), and the frame's
        parent joint placement (live views into the plant's ``Data``) with the frame's offset in that joint.
        """
        self._stage_rows = tuple(self._stages[2:8])
        self._frame_point = (*self.plant.frame_views()[2:], self.plant.frame_in_parent[3].copy())
        self._physics: _Physics = self._select_physics()

    def __getstate__(self) -> dict[str, Any]:
        """The simulator without its views (for ``copy.deepcopy`` and pickle; :meth:`__setstate__` remakes them)."""
        return {key: value for key, value in self.__dict__.items() if key not in self._DERIVED}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a copied or unpickled simulator and remake its views into its own arrays and plant."""
        self.__dict__.update(state)
        self._bind()

    def _select_physics(self) -> _Physics:
        """The physics of one control period for this plant, integrator and disturbances, chosen once."""
        if not self._vector_space:
            return self._manifold_physics
        if self.integrator == "euler":
            return self._euler_physics
        return self._rk4_physics if self.disturbances.has_forces else self._direct_rk4()

    def _rk4_physics(
        self,
        q: FloatArray,
        v: FloatArray,
        tau: FloatArray,
        tau_net: FloatArray | None,
        t: float,
        positions: FloatArray | None,
        row: int,
        q_out: FloatArray,
        v_out: FloatArray,
    ) -> int:
        """Integrate one control period under the held torque ``tau`` (no saturation) with RK4 on a vector space.

        On a configuration space that is a vector space (every joint revolute or prismatic: ``pin.integrate`` is
        ``q + dq``, checked at construction) the stage arithmetic runs in one compiled call per stage, writing
        into preallocated arrays, instead of NumPy operations (about 0.6 µs each on small arrays) and
        ``pin.integrate`` calls; the result is the same (``tests/test_simulator.py``). Each stage's acceleration
        comes from :meth:`_acceleration` (with point forces: forward kinematics, their wrenches and ``aba``);
        without point forces the physics is :meth:`_direct_rk4`, the same steps with ``aba`` called directly.

        ``aba`` in the world convention leaves the joint placements of the state it was called at in ``Data``: the
        task position at ``q`` is read there after the first stage, from live views of the frame's parent joint
        placement, in the first stage's kernel (about 0.4 µs less than a call of its own, and 1 µs less than
        forward kinematics and a row assignment on the planar arm).

        Args:
            q: Configuration at ``t``.
            v: Velocity at ``t``.
            tau: Applied torque [N m].
            tau_net: ``tau`` minus the joint-torque disturbance at ``t`` [N m] if a run formed it, else ``None``
                (read by :meth:`_direct_rk4` and :meth:`_euler_physics` only).
            t: Time [s].
            positions: If given, receives the task position at ``q`` in row ``row`` [m].
            row: The row of ``positions``.
            q_out: Receives the configuration at ``t + dt`` (also the sub-steps' state; may be ``q``).
            v_out: Receives the velocity at ``t + dt``.

        Returns:
            The :func:`_state_kernel` code of the new state (0: finite and within ``max_speed``).
        """
        h, accel, stages, status = self._h, self._acceleration, self._stages, 0
        half = 0.5 * h
        q2, v2, q3, v3, q4, v4 = self._stage_rows  # read by aba at once, free again after the call
        for i in range(self.substeps):
            ts = t + i * h
            a1 = accel(q, v, tau, ts)
            if i == 0 and positions is not None:
                _rk4_start_with_position(q, v, stages, a1, h, *self._frame_point, positions, row)
            else:
                _rk4_start(q, v, stages, a1, h)
            _rk4_stage(stages, accel(q2, v2, tau, ts + half), 2, h)
            _rk4_stage(stages, accel(q3, v3, tau, ts + half), 3, h)
            status = _rk4_combine(stages, accel(q4, v4, tau, ts + h), h, self.max_speed, q_out, v_out)
            q, v = q_out, v_out
        return status

    def _direct_rk4(self) -> _Physics:
        """:meth:`_rk4_physics` without point forces, as a closure over what it works with (made by :meth:`_bind`).

        ``aba`` is called directly, with the torques of the stage times formed once per sub-step (the same array
        while the joint-torque disturbance is steady; a run hands in the first one, formed in its log kernel).
        The closure reads no attribute and, with one sub-step per period, runs no loop: on the planar arm about
        0.7 µs less per period than the method did, 0.4 µs of it the loop (measured).
        """
        model, data, h, substeps, max_speed = self.model, self.data, self._h, self.substeps, self.max_speed
        active, joint_torques, aba, world = self.disturbances.active, self.disturbances.joint_torques, pin.aba, _WORLD
        stages = self._stages
        q2, v2, q3, v3, q4, v4 = self._stage_rows  # read by aba at once, free again after the call
        rotation, translation, offset = self._frame_point

        def substep(
            q: FloatArray,
            v: FloatArray,
            tau: FloatArray,
            tau_net: FloatArray | None,
            t: float,
            positions: FloatArray | None,
            row: int,
            q_out: FloatArray,
            v_out: FloatArray,
        ) -> int:
            tau_start = tau_mid = tau_end = tau
            if active:
                d_start, d_mid, d_end = joint_torques(t, h)
                tau_start = tau - d_start if tau_net is None else tau_net
                tau_mid = tau_start if d_mid is d_start else tau - d_mid  # the same array while it is steady
                tau_end = tau_mid if d_end is d_mid else tau - d_end
            a1 = aba(model, data, q, v, tau_start, world)
            if positions is None:
                _rk4_start(q, v, stages, a1, h)
            else:
                _rk4_start_with_position(q, v, stages, a1, h, rotation, translation, offset, positions, row)
            _rk4_stage(stages, aba(model, data, q2, v2, tau_mid, world), 2, h)
            _rk4_stage(stages, aba(model, data, q3, v3, tau_mid, world), 3, h)
            return _rk4_combine(stages, aba(model, data, q4, v4, tau_end, world), h, max_speed, q_out, v_out)

        if substeps == 1:
            return substep

        def substeps_rk4(
            q: FloatArray,
            v: FloatArray,
            tau: FloatArray,
            tau_net: FloatArray | None,
            t: float,
            positions: FloatArray | None,
            row: int,
            q_out: FloatArray,
            v_out: FloatArray,
        ) -> int:
            status = substep(q, v, tau, tau_net, t, positions, row, q_out, v_out)
            for i in range(1, substeps):
                status = substep(q_out, v_out, tau, None, t + i * h, None, 0, q_out, v_out)
            return status

        return substeps_rk4

    def _euler_physics(
        self,
        q: FloatArray,
        v: FloatArray,
        tau: FloatArray,
        tau_net: FloatArray | None,
        t: float,
        positions: FloatArray | None,
        row: int,
        q_out: FloatArray,
        v_out: FloatArray,
    ) -> int:
        """:meth:`_rk4_physics` with semi-implicit Euler: one compiled call per sub-step."""
        bound, h, status = self.disturbances, self._h, 0
        for i in range(self.substeps):
            if bound.has_forces:
                a = self._acceleration(q, v, tau, t + i * h)
            else:
                if not bound.active:
                    net = tau
                elif i == 0 and tau_net is not None:
                    net = tau_net
                else:
                    net = tau - bound.joint_torque(t + i * h)
                a = pin.aba(self.model, self.data, q, v, net, _WORLD)
            if i == 0 and positions is not None:
                _point_position(*self._frame_point, positions, row)
            status = _euler_step(q, v, a, h, self.max_speed, q_out, v_out)  # elementwise: may alias q, v
            q, v = q_out, v_out
        return status

    def _manifold_physics(
        self,
        q: FloatArray,
        v: FloatArray,
        tau: FloatArray,
        tau_net: FloatArray | None,
        t: float,
        positions: FloatArray | None,
        row: int,
        q_out: FloatArray,
        v_out: FloatArray,
    ) -> int:
        """:meth:`_rk4_physics` or :meth:`_euler_physics` on a configuration manifold: ``pin.integrate`` steps.

        ``tau_net`` is not read: every stage forms its torque in :meth:`_acceleration`.
        """
        model, h, accel = self.model, self._h, self._acceleration
        if self.integrator == "euler":
            for i in range(self.substeps):
                a = accel(q, v, tau, t + i * h)
                if i == 0 and positions is not None:
                    _point_position(*self._frame_point, positions, row)
                v = v + h * a
                q = pin.integrate(model, q, h * v)
        else:
            half = 0.5 * h
            for i in range(self.substeps):
                ts = t + i * h
                v1 = v
                a1 = accel(q, v1, tau, ts)
                if i == 0 and positions is not None:
                    _point_position(*self._frame_point, positions, row)
                v2 = v + half * a1
                a2 = accel(pin.integrate(model, q, half * v1), v2, tau, ts + half)
                v3 = v + half * a2
                a3 = accel(pin.integrate(model, q, half * v2), v3, tau, ts + half)
                v4 = v + h * a3
                a4 = accel(pin.integrate(model, q, h * v3), v4, tau, ts + h)
                q = pin.integrate(model, q, (h / 6.0) * (v1 + 2.0 * v2 + 2.0 * v3 + v4))
                v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q_out[:] = q
        v_out[:] = v
        return _state_kernel(q_out, v_out, self.max_speed)

    def saturate(self, tau: FloatArray) -> tuple[FloatArray, bool]:
        """Clip a torque to the torque limits.

        Args:
            tau: Commanded torque ``(nv,)`` [N m].

        Returns:
            The applied torque (a new array) and whether any entry was clipped.
        """
        limits = self.torque_limits
        if limits is None:
            return np.array(tau, dtype=float), False
        clipped = np.clip(tau, -limits, limits)
        return clipped, bool(np.any(clipped != tau))

    def _bounds(self) -> FloatArray:
        """The torque limits with ``inf`` for none (for :func:`_saturate_kernel`)."""
        limits = self.torque_limits
        return self._no_limits if limits is None else np.asarray(limits, dtype=float)

    def step(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float = 0.0) -> tuple[FloatArray, FloatArray]:
        """Advance the physics by one control period ``dt`` under a constant torque, without a controller.

        Args:
            q: Configuration ``(nq,)``.
            v: Velocity ``(nv,)``.
            tau: Commanded torque ``(nv,)`` [N m]; saturated to the torque limits, then held over the period.
            t: Time at the start of the period [s] (for the disturbances' windows).

        Returns:
            ``(q, v)`` at ``t + dt`` (new arrays; may be non-finite if the state blows up).
        """
        tau_array = np.asarray(tau, dtype=float)
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        if q.shape != (self._nq,) or v.shape != (self._nv,):
            self.plant.check_state(q, v)  # raises with the expected shapes
        if tau_array.shape != (self._nv,):
            raise SimulationError(f"tau must have shape ({self._nv},), got {tau_array.shape}")
        applied = tau_array
        if self.torque_limits is not None:
            applied = np.empty(self._nv)
            if _saturate_kernel(tau_array, self._bounds(), applied) < 0:
                applied = np.clip(tau_array, -self._bounds(), self._bounds())  # NaN stays NaN: the state blows up
        q_out, v_out = np.empty(self._nq), np.empty(self._nv)
        self._physics(q, v, applied, None, float(t), None, 0, q_out, v_out)
        return q_out, v_out

    def acceleration(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float = 0.0) -> FloatArray:
        """The plant's joint acceleration ``q̈`` at ``(q, v)`` under ``tau`` (unsaturated) and disturbances.

        Args:
            q: Configuration ``(nq,)``.
            v: Velocity ``(nv,)``.
            tau: Applied torque ``(nv,)`` [N m].
            t: Time [s].

        Returns:
            ``q̈``, shape ``(nv,)``.
        """
        self.plant.check_state(q, v)
        return self._acceleration(
            np.asarray(q, dtype=float), np.asarray(v, dtype=float), np.asarray(tau, dtype=float), float(t)
        )

    def disturbance_torque(self, q: FloatArray, t: float) -> FloatArray:
        """The total disturbance at ``(q, t)`` as a joint torque in the paper's convention.

        Args:
            q: Configuration ``(nq,)``.
            t: Time [s].

        Returns:
            ``τ_d = τ_joint − Σ J_pᵀF − Σ J_ωᵀN``, shape ``(nv,)`` [N m].
        """
        return self.disturbances.equivalent_torque(self.model, self.data, np.asarray(q, dtype=float), float(t))

    # ------------------------------------------------------------------ runs

    def _divergence(self, q: FloatArray, v: FloatArray, t: float) -> tuple[str, str] | None:
        """The diverged quantity (``"q"`` or ``"v"``) and a message naming the time and cause, or ``None``."""
        if not np.all(np.isfinite(q)):
            return "q", f"q not finite at t={t:.6g} s"
        if not np.all(np.isfinite(v)):
            return "v", f"v not finite at t={t:.6g} s"
        speed = float(np.max(np.abs(v))) if v.size else 0.0
        if speed > self.max_speed:
            joint = int(np.argmax(np.abs(v)))
            return "v", (
                f"v exceeds max_speed at t={t:.6g} s: |v[{joint}]| = {speed:.6g} > {self.max_speed:.6g} "
                f"(joint {self.plant.joint_names[joint]})"
            )
        return None

    def run(
        self,
        controller: Controller,
        q0: FloatArray,
        v0: FloatArray,
        duration: float,
        t0: float = 0.0,
        progress: Callable[[float], None] | None = None,
    ) -> SimLog:
        """Simulate the plant under a controller.

        The controller is reset with the measurement of ``(q0, v0)``; then at each of ``round(duration / dt)``
        control steps it computes a torque from the measurement of the current state (the true state, or with
        :attr:`measurement_delay` and :attr:`measurement_noise` a delayed and noisy one), which is saturated,
        logged with the true state, and held while the physics advances by ``dt``.

        Args:
            controller: The controller (see :class:`~nsppc.control.protocol.Controller`).
            q0: Initial configuration ``(nq,)``.
            v0: Initial velocity ``(nv,)``.
            duration: Simulated time [s].
            t0: Initial time [s].
            progress: Called now and then with the fraction done, in ``[0, 1]`` (last call: ``1.0``).

        Returns:
            The log, one row per control step.

        Raises:
            SimulationError: Bad initial state, duration or time, or the controller returned a torque of the
                wrong shape or diagnostics whose keys or shapes change between steps.
            SimulationDiverged: The state became non-finite or faster than ``max_speed`` (quantity ``"q"`` or
                ``"v"``), or the controller returned a non-finite torque (quantity ``"tau"``); its ``log``
                holds the steps up to the last finite one.
        """
        nq, nv = self._nq, self._nv
        q = np.array(q0, dtype=float)
        v = np.array(v0, dtype=float)
        if q.shape != (nq,) or v.shape != (nv,):
            raise SimulationError(
                f"q0 must have shape ({nq},) and v0 shape ({nv},) for {self.plant.name}, got {q.shape} and {v.shape}"
            )
        for name, value in (("q0", q), ("v0", v)):
            if not np.all(np.isfinite(value)):
                raise SimulationError(f"{name} must be finite, got {value.tolist()}")
        if not math.isfinite(t0):
            raise SimulationError(f"t0 must be finite [s], got {t0}")
        try:
            duration = float(duration)
        except (TypeError, ValueError):
            raise SimulationError(f"duration must be a number of seconds, got {duration!r}") from None
        if not (math.isfinite(duration) and duration >= 0):
            raise SimulationError(f"duration must be a finite number of seconds >= 0, got {duration}")
        steps = round(duration / self.dt)
        m = int(self.plant.task_position(q).shape[0])

        log_t = t0 + self.dt * np.arange(steps, dtype=float)
        log_q = np.empty((steps, nq))
        log_joint = np.empty((4, steps, nv))  # one block for _log_step
        log_v, log_cmd, log_d, log_tau = log_joint
        log_x = np.empty((steps, m))
        log_sat = np.zeros(steps, dtype=bool)
        diagnostics: dict[str, Any] = {}  # arrays by key, and the row table of Diagnostics (see _record)
        name = str(getattr(controller, "name", type(controller).__name__))
        meta: dict[str, MetaValue] = {
            "robot": self.plant.name,
            "robot_source": self.plant.source,
            "task": self.plant.task,
            "ee_frame": self.plant.ee_frame,
            "nq": nq,
            "nv": nv,
            "controller": name,
            "dt": self.dt,
            "physics_dt": self._h,
            "substeps": self.substeps,
            "integrator": self.integrator,
            "t0": float(t0),
            "duration": steps * self.dt,
            "steps": steps,
            "max_speed": self.max_speed,
            "torque_limits": self._limits_name,
            "disturbances": len(self.disturbances),
            "measurement_noise_q": self.measurement_noise[0],
            "measurement_noise_v": self.measurement_noise[1],
            "measurement_delay": self.measurement_delay,
            "seed": self.seed,
        }

        def make_log(rows: int, diverged: str | None) -> SimLog:
            def cut(array: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
                return array if rows == steps else array[:rows].copy()

            return SimLog(
                t=cut(log_t),
                q=cut(log_q),
                v=cut(log_v),
                tau=cut(log_tau),
                tau_cmd=cut(log_cmd),
                tau_d=cut(log_d),
                x=cut(log_x),
                saturated=cut(log_sat),
                diagnostics={key: cut(value) for key, value in diagnostics.items() if key not in (_TABLE, _LAYOUT)},
                meta={**meta, "steps": rows, "diverged": diverged is not None},
                diverged=diverged,
            )

        measure = self._measurement(q, v)
        measured = measure(q, v)
        controller.reset(float(t0), measured[0].copy(), measured[1].copy())
        every = max(1, steps // _PROGRESS_REPORTS)
        if progress is not None:
            progress(0.0)
        bound, zero = self.disturbances, np.zeros(nv)
        has_forces, active, physics, dt = bound.has_forces, bound.active, self._physics, self.dt
        exact = self.measurement_delay == 0 and self.measurement_noise == (0.0, 0.0)  # the controller sees (q, v)
        times = log_t.tolist()  # the same floats, read faster
        # The state alternates between two pairs of arrays: the physics writes the next state while reading this one.
        states = ((np.empty(nq), np.empty(nv)), (np.empty(nq), np.empty(nv)))
        torques = np.empty((3, nv))  # the limits, and the applied and net torques of the period (_log_step)
        torques[0] = self._bounds()
        applied, tau_net = torques[1], torques[2]
        no_table, no_row = np.empty((0, 0)), np.empty(0)
        table: np.ndarray[Any, Any] | None = None  # the diagnostics' row table, when they come as Diagnostics
        layout = None
        for k in range(steps):
            t = times[k]
            if k > 0:  # step 0 uses the measurement the controller was reset with
                measured = (q, v) if exact else measure(q, v)
            command = controller.compute(t, measured[0].copy(), measured[1].copy())
            tau_cmd = np.asarray(command.tau, dtype=float)
            if tau_cmd.shape != (nv,):
                raise SimulationError(
                    f"controller {name} returned tau of shape {tau_cmd.shape} at t={t:.6g} s; expected ({nv},)"
                )
            if has_forces:
                disturbance = bound.equivalent_torque(self.model, self.data, q, t)
            else:
                disturbance = bound.joint_torque(t) if active else zero
            values = command.diagnostics
            if table is not None and type(values) is Diagnostics and values.layout is layout:
                rows, row = table, values.vector  # copied by _log_step
            else:
                self._record(diagnostics, values, k, steps, t, name)
                table, layout = diagnostics.get(_TABLE), diagnostics.get(_LAYOUT)
                rows, row = no_table, no_row
            code = _log_step(k, q, v, tau_cmd, disturbance, log_q, log_joint, log_sat, rows, row, torques)
            if code < 0:
                if code == -2:
                    raise SimulationError(
                        f"controller {name} returned {row.shape[0]} diagnostics at t={t:.6g} s, "
                        f"{rows.shape[1]} at the first step (same layout)"
                    )
                message = f"tau not finite at t={t:.6g} s (controller {name}: {tau_cmd.tolist()})"
                raise SimulationDiverged(message, time=t, quantity="tau", log=make_log(k, message))

            q_next, v_next = states[k & 1]
            state = physics(q, v, applied, tau_net, t, log_x, k, q_next, v_next)
            q, v = q_next, v_next
            found = None if state == 0 else self._divergence(q, v, t + dt)
            if found is not None:
                quantity, message = found
                raise SimulationDiverged(message, time=t + dt, quantity=quantity, log=make_log(k + 1, message))
            if progress is not None and (k + 1) % every == 0 and k + 1 < steps:
                progress((k + 1) / steps)
        if progress is not None:
            progress(1.0)
        return make_log(steps, None)

    def _measurement(
        self, q0: FloatArray, v0: FloatArray
    ) -> Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """A fresh measurement function for one run: true state in, delayed and noisy state out.

        Call it once per control step, in order, with the true state; the first ``measurement_delay`` calls
        return (a noisy copy of) the initial state ``(q0, v0)``.
        """
        delay = self.measurement_delay
        sigma_q, sigma_v = self.measurement_noise
        noisy = sigma_q > 0 or sigma_v > 0
        rng = np.random.default_rng(self.seed)
        model, nv = self.model, self._nv
        past: deque[tuple[FloatArray, FloatArray]] = deque(((q0, v0),) * delay, maxlen=delay + 1)

        def measure(q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
            past.append((q.copy(), v.copy()) if delay else (q, v))  # a run reuses its state arrays
            q_seen, v_seen = past[0]
            if not noisy:
                return q_seen, v_seen
            dq = sigma_q * rng.standard_normal(nv)
            dv = sigma_v * rng.standard_normal(nv)
            return np.array(pin.integrate(model, q_seen, dq)), v_seen + dv

        return measure

    @staticmethod
    def _record(
        store: dict[str, Any],
        values: Mapping[str, FloatArray | float],
        k: int,
        steps: int,
        t: float,
        controller: str,
    ) -> None:
        """Copy one step's diagnostics into the preallocated arrays (created at the first step).

        :class:`~nsppc.control.protocol.Diagnostics` with the first step's layout are copied as one row of a table whose
        column blocks are the stored arrays; other mappings key by key.
        """
        if k == 0:
            if isinstance(values, Diagnostics):
                table = np.empty((steps, len(values.vector)))
                store[_TABLE] = table
                store[_LAYOUT] = values.layout
                for key, (start, size) in values.layout.items():
                    store[key] = table[:, start] if size == 0 else table[:, start : start + size]
            else:
                for key, value in values.items():
                    array = np.asarray(value)
                    dtype = bool if array.dtype == np.bool_ else float
                    store[key] = np.empty((steps, *array.shape), dtype=dtype)
        if isinstance(values, Diagnostics) and store.get(_LAYOUT) is values.layout:
            store[_TABLE][k] = values.vector
            return
        keys = [key for key in store if key not in (_TABLE, _LAYOUT)]
        if len(values) != len(keys) or any(key not in store for key in values):
            added = sorted(set(values) - set(keys))
            removed = sorted(set(keys) - set(values))
            raise SimulationError(
                f"controller {controller} changed its diagnostics keys at t={t:.6g} s "
                f"(new: {added}, missing: {removed})"
            )
        for key, value in values.items():
            target = store[key]
            array = np.asarray(value)
            if array.shape != target.shape[1:]:
                raise SimulationError(
                    f"controller {controller}: diagnostic {key!r} has shape {array.shape} at t={t:.6g} s, "
                    f"was {target.shape[1:]} at the first step"
                )
            target[k] = array

    def __repr__(self) -> str:
        return (
            f"Simulator({self.plant.name!r}, dt={self.dt}, physics_dt={self._h}, "
            f"integrator={self.integrator!r}, "
            f"disturbances={len(self.disturbances)}, torque_limits={self._limits_name!r}, "
            f"measurement_noise={self.measurement_noise}, measurement_delay={self.measurement_delay}, "
            f"seed={self.seed})"
        )
