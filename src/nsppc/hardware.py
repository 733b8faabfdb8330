"""What a controller is told of its hardware: the control period, the actuators' limits, and its sensors' noise.

:func:`hardware_params` fills the fields of a controller's params class that the ``simulation`` section knows
(``control_period``, ``torque_limits``, ``torque_rate_limit``), each only if the class has that field and the
controller's section left it unset, so that a controller meant for a real arm can respect its actuators itself.
:func:`with_state_filter` puts the model-based state filter of ``simulation.state_filter`` in front of the
controller, told the sensors' noise (``measurement_noise``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from nsppc.config import ExperimentConfig
from nsppc.control.protocol import Controller
from nsppc.control.state_filter import Filtered, StateFilter
from nsppc.errors import ConfigError
from nsppc.model.robot import Robot

__all__ = ["NOISE_FLOOR", "hardware_params", "rate_limits", "with_state_filter"]

#: The noise the state filter assumes for a measurement configured without any [rad, rad/s]: a Kalman gain needs a
#: positive variance. The filter's dynamics depend on its bandwidth and on the ratio ``σ_v / σ_q`` only, so a
#: noiseless velocity beside a noisy q is trusted to rounding, and with both noiseless the filter follows q at its
#: bandwidth, as with equal noise on both.
NOISE_FLOOR = 1e-9


def rate_limits(config: ExperimentConfig, nv: int) -> tuple[float, ...] | None:
    """``simulation.torque_rate_limit`` as one limit per joint [N m/s] (``inf``: none), or ``None``.

    Raises:
        ConfigError: A list of limits whose length is not ``nv``.
    """
    rates = config.simulation.torque_rate_limit
    if rates is None:
        return None
    if isinstance(rates, tuple):
        if len(rates) != nv:
            raise ConfigError(
                f"simulation.torque_rate_limit: expected one number or {nv} (one per joint) [N m/s], "
                f"got {len(rates)}: {list(rates)}"
            )
        return tuple(float(r) for r in rates)
    return (float(rates),) * nv


def hardware_params(config: ExperimentConfig, robot: Robot, params: Any) -> Any:
    """``params`` (a controller's frozen params dataclass) told the control period and the actuators' limits.

    Args:
        config: The experiment.
        robot: The controller's robot (for the URDF's effort limits and the number of joints).
        params: The controller's params; a field it does not have, or has already set, is left alone.

    Returns:
        The params, replaced where told.

    Raises:
        ConfigError: ``torque_limits`` or ``torque_rate_limit`` lists a number of limits other than ``robot.nv``.
    """
    names = {f.name for f in dataclasses.fields(params)}
    sc = config.simulation
    if "control_period" in names and params.control_period is None:  # PPC's sample-time check and barrier cap
        params = dataclasses.replace(params, control_period=sc.dt)
    actuator_limits = sc.torque_limits
    if isinstance(actuator_limits, tuple) and len(actuator_limits) != robot.nv:
        raise ConfigError(f"simulation.torque_limits: expected {robot.nv} values, got {len(actuator_limits)}")
    if "torque_limits" in names and params.torque_limits is None and actuator_limits is not None:  # anti-windup
        values = robot.effort_limits if actuator_limits == "urdf" else np.asarray(actuator_limits, dtype=float)
        params = dataclasses.replace(params, torque_limits=tuple(float(x) for x in values))
    rates = rate_limits(config, robot.nv)
    if "torque_rate_limit" in names and params.torque_rate_limit is None and rates is not None:
        params = dataclasses.replace(params, torque_rate_limit=rates)
    return params


def with_state_filter(config: ExperimentConfig, robot: Robot, controller: Controller) -> Controller:
    """``controller`` fed through the state filter of ``simulation.state_filter`` (unchanged without one).

    The filter is told the measurement's noise ``(σ_q, σ_v)`` (a zero raised to :data:`NOISE_FLOOR`); with a
    ``velocity_estimate`` the velocity the controller is given is not a measurement, so the filter uses ``q``
    alone (``σ_v = inf``), and its own velocity replaces the estimator's. It is told the actuators' limits, so that
    its model integrates the torque the actuators apply.

    Raises:
        ConfigError: ``torque_limits`` or ``torque_rate_limit`` lists a number of limits other than ``robot.nv``.
    """
    sc = config.simulation
    if sc.state_filter_hz is None:
        return controller
    sigma_q, sigma_v = (max(x, NOISE_FLOOR) for x in sc.measurement_noise)
    if sc.velocity_cutoff_hz is not None:
        sigma_v = float("inf")
    limits = sc.torque_limits
    if isinstance(limits, tuple) and len(limits) != robot.nv:
        raise ConfigError(f"simulation.torque_limits: expected {robot.nv} values, got {len(limits)}")
    torque = None if limits is None else robot.effort_limits if limits == "urdf" else np.asarray(limits, dtype=float)
    rates = rate_limits(config, robot.nv)
    state_filter = StateFilter(robot, sc.dt, (sigma_q, sigma_v), sc.state_filter_hz)
    return Filtered(controller, state_filter, torque, None if rates is None else np.asarray(rates))
