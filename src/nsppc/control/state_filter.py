"""A model-based state filter: the joint state a controller should act on, estimated from noisy measurements.

Why a controller needs one (``docs/derivation.md`` §11.1): the funnel's barrier is a spring whose stiffness grows
as ``1/ρ²``, so a measured error one noise sample from a bound asks for a torque the bound, not the arm, sets. A
low-pass filter of the measurement cuts the noise but lags, and near a bound lag is as bad as noise. The model
knows how the arm moves between two samples: ``M(q) q̈ + C q̇ + g = τ + (what the model misses)``. Predicting
with it and correcting with the measurement is a Kalman filter; what it must still learn from the measurement is
only what the model misses, which moves far more slowly than the noise.

Per joint ``i`` the filter keeps ``x_i = (q_i, v_i, d_i)`` with ``d_i`` [rad/s²] the acceleration the model
misses (a disturbance, a mass error), modelled as a random walk driven by white jerk (the constant-acceleration
model of tracking). Over one period ``dt``, with the model's acceleration ``a = M(q̂)⁻¹(τ − C(q̂, v̂) v̂ − g(q̂))``
held constant (the torque is held too):

    q⁺ = q + v dt + ½ (a + d) dt²,   v⁺ = v + (a + d) dt,   d⁺ = d + w,   E[w wᵀ] ∝ jerk intensity,

and the measurement is ``(q, v)`` with noise ``(σ_q, σ_v)`` (``σ_v = inf``: the velocity is not measured, only
``q``). The joints are coupled only through ``a``, which uses the estimate, so each joint has the same 3 × 2
steady-state Kalman gain, computed once from the discrete Riccati equation. The configuration is updated on its
manifold (:meth:`~nsppc.model.robot.Robot.integrate`, :meth:`~nsppc.model.robot.Robot.difference`).

The jerk intensity is given as a bandwidth ``f_d`` [Hz]: ``s = (2π f_d)⁶ σ_q² dt``, the intensity at which a
filter of ``q`` alone would follow ``q`` with its three poles at about ``2π f_d`` (for the triple integrator the
steady-state Kalman filter's poles have magnitude ``(s / (σ_q² dt))^(1/6)``: at 5 Hz and 1 ms, real parts of 31 and
16 rad/s, computed). Measuring ``v`` as well moves them (at 2 Hz with ``σ_v / σ_q = 10`` 1/s, all three have real
parts of about 9 rad/s). The gain depends only on the bandwidth, ``dt`` and ``σ_v / σ_q``. A higher bandwidth
follows an unmodelled push sooner and passes more noise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg

from nsppc.control.protocol import Command, Controller
from nsppc.errors import ControllerError

__all__ = ["DEFAULT_BANDWIDTH_HZ", "Filtered", "StateFilter", "kalman_gain"]

#: The default bandwidth [Hz]: on the paper's planar arm under noise it was the highest that kept the peak torque
#: within twice the noiseless run's (``docs/derivation.md`` §11.1); 1 Hz lagged behind the disturbances.
DEFAULT_BANDWIDTH_HZ = 2.0

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


def kalman_gain(dt: float, sigma_q: float, sigma_v: float, bandwidth_hz: float) -> FloatArray:
    """The steady-state Kalman gain ``K`` (3 × 2) of one joint's ``(q, v, d)`` filter (module docstring).

    Args:
        dt: Sampling period [s] (> 0).
        sigma_q: Standard deviation of the noise on the measured position [rad] (> 0).
        sigma_v: Standard deviation of the noise on the measured velocity [rad/s] (> 0; ``inf``: not measured).
        bandwidth_hz: The bandwidth that sets the jerk intensity [Hz] (> 0).

    Returns:
        ``K`` with ``x⁺ = x⁻ + K (y − H x⁻)``; its second column is zero when ``sigma_v`` is infinite.

    Raises:
        ControllerError: A value out of range.
    """
    for name, value in (("dt", dt), ("sigma_q", sigma_q), ("bandwidth_hz", bandwidth_hz)):
        if not (math.isfinite(value) and value > 0):
            raise ControllerError(f"state filter: {name} must be a finite number > 0, got {value!r}")
    if not sigma_v > 0:
        raise ControllerError(f"state filter: sigma_v must be > 0 [rad/s] (inf: not measured), got {sigma_v!r}")
    A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])  # (q, v, d) over one period
    s = (2.0 * math.pi * bandwidth_hz) ** 6 * sigma_q**2 * dt  # white-jerk intensity [rad²/s⁵]
    Q = s * np.array(  # the discretised white-jerk process noise
        [[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2], [dt**3 / 6, dt**2 / 2, dt]]
    )
    measured_v = math.isfinite(sigma_v)
    H = np.eye(3)[:2] if measured_v else np.eye(3)[:1]
    R = np.diag([sigma_q**2, sigma_v**2]) if measured_v else np.array([[sigma_q**2]])
    P = scipy.linalg.solve_discrete_are(A.T, H.T, Q, R)  # the prior covariance of the steady state
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return K if measured_v else np.hstack([K, np.zeros((3, 1))])


class StateFilter:
    """The state estimate of one run: call :meth:`update` once per control period, in order (module docstring).

    Attributes:
        dt: Sampling period [s].
        gain: The Kalman gain ``K`` (3 × 2), the same for every joint.
    """

    def __init__(self, robot: Any, dt: float, noise: tuple[float, float], bandwidth_hz: float) -> None:
        """Make a filter for ``robot``'s joints.

        Args:
            robot: The controller's :class:`~nsppc.model.robot.Robot` (the filter computes its dynamics on a copy,
                so the controller's own ``Data`` is left alone).
            dt: Sampling period [s]: the control period.
            noise: ``(σ_q, σ_v)`` of the measurement [rad, rad/s]; ``σ_v = inf`` when the velocity is not measured.
            bandwidth_hz: Sets how fast the unmodelled acceleration may change [Hz] (module docstring).

        Raises:
            ControllerError: A value out of range.
        """
        self.dt = float(dt)
        self.gain = kalman_gain(self.dt, float(noise[0]), float(noise[1]), float(bandwidth_hz))
        self._robot = robot.copy()
        nv = int(robot.nv)
        self._q: FloatArray = np.zeros(int(robot.nq))
        self._v: FloatArray = np.zeros(nv)
        self._d: FloatArray = np.zeros(nv)
        self._a: FloatArray = np.zeros(nv)

    def reset(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Start from a known state (the run's first measurement): no unmodelled acceleration yet.

        Returns:
            The estimate ``(q, v)`` (copies).
        """
        self._q, self._v = np.array(q, dtype=float), np.array(v, dtype=float)
        self._d[:] = 0.0
        self._a[:] = 0.0
        return self._q.copy(), self._v.copy()

    def update(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Predict over the last period with the model, correct with this period's measurement.

        Args:
            q: The measured configuration ``(nq,)`` [rad or m].
            v: The measured velocity ``(nv,)`` [rad/s or m/s] (ignored when the filter was told it is not measured).

        Returns:
            The estimate ``(q̂, v̂)`` (new arrays).
        """
        dt, K = self.dt, self.gain
        acceleration = self._a + self._d  # held over the period, as the torque was
        q_pred = self._robot.integrate(self._q, self._v * dt + 0.5 * dt * dt * acceleration)
        v_pred = self._v + acceleration * dt
        dq = self._robot.difference(q_pred, q)  # the innovations
        dv = v - v_pred if K[0, 1] != 0.0 or K[1, 1] != 0.0 else np.zeros_like(v_pred)
        self._q = self._robot.integrate(q_pred, K[0, 0] * dq + K[0, 1] * dv)
        self._v = v_pred + K[1, 0] * dq + K[1, 1] * dv
        self._d = self._d + K[2, 0] * dq + K[2, 1] * dv
        return self._q.copy(), self._v.copy()

    def applied(self, tau: FloatArray) -> None:
        """The torque applied until the next sample [N m]: the model's acceleration ``a = M⁻¹(τ − C v̂ − g)``."""
        M, C, g = self._robot.dynamics_terms(self._q, self._v)
        self._a = np.linalg.solve(M, np.asarray(tau, dtype=float) - C @ self._v - g)


class Filtered:
    """A controller acting on a :class:`StateFilter`'s estimate instead of the raw measurement.

    It is what one runs on a real arm with noisy encoders: each period the filter takes the measurement, the
    controller computes from the estimate, and the filter is told the torque the actuators will apply (the
    command clipped to the actuators' torque and rate limits, as the simulator clips it).

    Attributes:
        name: The controller's name.
        controller: The controller being fed.
        state_filter: The filter.
    """

    def __init__(
        self,
        controller: Controller,
        state_filter: StateFilter,
        torque_limits: FloatArray | None = None,
        rate_limits: FloatArray | None = None,
    ) -> None:
        """Feed ``controller`` from ``state_filter``.

        Args:
            controller: The controller.
            state_filter: The filter, for the same robot and control period.
            torque_limits: The actuators' torque limits ``(nv,)`` [N m] (``None``: none).
            rate_limits: The actuators' torque-rate limits ``(nv,)`` [N m/s] (``None``: none).
        """
        self.name = controller.name
        self.controller, self.state_filter = controller, state_filter
        self._limits = None if torque_limits is None else np.asarray(torque_limits, dtype=float)
        self._rates = None if rate_limits is None else np.asarray(rate_limits, dtype=float) * state_filter.dt
        self._applied: FloatArray | None = None

    @property
    def warnings(self) -> list[str]:
        """The controller's warnings (for example PPC's sample-time check)."""
        return list(getattr(self.controller, "warnings", []))

    def reset(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start the filter from this measurement and reset the controller with its estimate."""
        self._applied = None
        self.controller.reset(t, *self.state_filter.reset(q, v))

    def compute(self, t: float, q: FloatArray, v: FloatArray) -> Command:
        """The controller's command computed from the filtered state."""
        command = self.controller.compute(t, *self.state_filter.update(q, v))
        tau = np.asarray(command.tau, dtype=float)
        if self._limits is not None:  # in the simulator's order (nsppc.sim.actuators.limit_kernel)
            tau = np.clip(tau, -self._limits, self._limits)
        if self._rates is not None and self._applied is not None:
            tau = np.clip(tau, self._applied - self._rates, self._applied + self._rates)
        self._applied = tau
        self.state_filter.applied(tau)
        return command
