"""The protocol every controller shares, and the registry the baselines plug into.

A controller is reset once with the measured state at the start, then asked for a torque at each control step:

>>> controller.reset(t0, q0, v0)          # doctest: +SKIP
>>> command = controller.compute(t, q, v)  # doctest: +SKIP
>>> command.tau                            # joint torque [N m]  # doctest: +SKIP

It needs no simulator: the same object drives our simulator, another one, or a real robot.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from nsppc.errors import ControllerError, did_you_mean, list_choices

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


class Diagnostics(Mapping[str, "FloatArray | float"]):
    """A step's diagnostics stored as one flat vector with a fixed layout (a read-only mapping).

    A simulator logging many steps copies :attr:`vector` in one operation when the layout is the same object at
    every step; reading a key gives a view into the vector (a float for a scalar entry).

    Args:
        vector: The values, flat ``(size,)``; owned by this object.
        layout: Name → ``(start, size)``; size 0 marks a scalar (one entry). Shared by all steps.
    """

    __slots__ = ("layout", "vector")

    def __init__(self, vector: FloatArray, layout: Mapping[str, tuple[int, int]]) -> None:
        self.vector = vector
        self.layout = layout

    def __getitem__(self, key: str) -> FloatArray | float:
        start, size = self.layout[key]
        if size == 0:
            return float(self.vector[start])
        return self.vector[start : start + size]

    def __iter__(self) -> Iterator[str]:
        return iter(self.layout)

    def __len__(self) -> int:
        return len(self.layout)


class Command(NamedTuple):
    """What a controller returns for one measured state (an immutable record).

    A named tuple rather than a frozen dataclass: it is built at every control step, and is the cheaper to build.

    Attributes:
        tau: Joint torque to apply, shape ``(nv,)`` [N m].
        diagnostics: The step's internals by name (arrays or floats); the keys are the same at every step of
            one controller, so a simulator can log them.
    """

    tau: FloatArray
    diagnostics: Mapping[str, FloatArray | float] = MappingProxyType({})


@runtime_checkable
class Controller(Protocol):
    """A joint-torque controller for one robot and one reference."""

    name: str

    def reset(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Start (or restart) the controller at time ``t`` [s] from the measured state ``(q, v)``."""

    def compute(self, t: float, q: FloatArray, v: FloatArray) -> Command:
        """The torque for the measured state ``(q, v)`` at time ``t`` [s]."""


ControllerFactory = Callable[[Any, Any, Any], Controller]
"""``factory(robot, reference, params) -> Controller``; ``params`` is an instance of the registered params type."""


@dataclass(frozen=True)
class ControllerType:
    """A registered controller type.

    Attributes:
        name: The type's name in configs (``controller.type``).
        factory: Builds the controller from ``(robot, reference, params)``.
        params_type: The frozen dataclass of its gains; configs are parsed into it field by field.
    """

    name: str
    factory: ControllerFactory
    params_type: type


_REGISTRY: dict[str, ControllerType] = {}


def register_controller(name: str, params_type: type) -> Callable[[ControllerFactory], ControllerFactory]:
    """Decorator registering a controller factory under ``name`` with its params dataclass."""

    def decorate(factory: ControllerFactory) -> ControllerFactory:
        if name in _REGISTRY:
            raise ValueError(f"controller type {name!r} is registered twice")
        _REGISTRY[name] = ControllerType(name, factory, params_type)
        return factory

    return decorate


def controller_types() -> list[str]:
    """The registered controller type names.

    Each controller module registers itself when it is imported; :mod:`nsppc.control` imports PPC and the
    baselines.
    """
    return sorted(_REGISTRY)


def controller_type(name: str) -> ControllerType:
    """The controller type registered under ``name``.

    Raises:
        ControllerError: No controller type has that name (the message lists the registered ones).
    """
    names = controller_types()
    if name not in _REGISTRY:
        raise ControllerError(
            f"unknown controller type {name!r}{did_you_mean(name, names)}; choose one of {list_choices(names)}"
        )
    return _REGISTRY[name]


def check_measured_state(q: FloatArray, v: FloatArray, t: float) -> None:
    """Raise :class:`ControllerError` at once if a measured state is not finite.

    Args:
        q: Measured configuration.
        v: Measured velocity.
        t: Time of the measurement [s], for the message.
    """
    for name, value in (("q", q), ("v", v)):
        if not np.all(np.isfinite(value)):
            bad = np.flatnonzero(~np.isfinite(np.asarray(value)))
            raise ControllerError(f"measured {name} is not finite at t={t:.6g} s (entries {bad.tolist()})")
    if not np.isfinite(t):
        raise ControllerError(f"measured time is not finite: {t}")


def measured_state(robot: Any, q: Any, v: Any, t: float) -> tuple[FloatArray, FloatArray]:
    """A measured state as float arrays of the robot's sizes, checked to be finite.

    Args:
        robot: The controller's :class:`~nsppc.Robot` (its ``nq``, ``nv`` and ``name``).
        q: Measured configuration, any sequence of ``nq`` numbers [rad or m].
        v: Measured velocity, any sequence of ``nv`` numbers [rad/s or m/s].
        t: Time of the measurement [s], for the message.

    Returns:
        ``(q, v)`` as float64 arrays of shapes ``(nq,)`` and ``(nv,)``.

    Raises:
        ControllerError: Not numbers, a shape that is not the robot's (naming the expected and the given shape),
            or a value that is not finite.
    """
    try:
        q, v = np.asarray(q, dtype=np.float64), np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ControllerError(f"measured q and v must be numbers [rad, rad/s] for {robot.name}: {error}") from None
    for name, value, size in (("q", q, robot.nq), ("v", v, robot.nv)):
        if value.shape != (size,):
            raise ControllerError(f"measured {name} must have shape ({size},) for {robot.name}, got {value.shape}")
    check_measured_state(q, v, t)
    return q, v


def float_state(
    robot: Any, q: Any, v: Any, t: float, shapes: tuple[tuple[int], tuple[int]]
) -> tuple[FloatArray, FloatArray]:
    """``(q, v)`` as float arrays on the common path of a control period; :func:`measured_state`'s errors otherwise.

    Args:
        robot: The controller's robot.
        q: Measured configuration [rad or m].
        v: Measured velocity [rad/s or m/s].
        t: Time of the measurement [s].
        shapes: ``((nq,), (nv,))``.

    Raises:
        ControllerError: As :func:`measured_state` (finiteness is the caller's to check).
    """
    try:
        q_array, v_array = np.asarray(q, dtype=np.float64), np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        measured_state(robot, q, v, t)  # raises, naming what is not a number
        raise
    if q_array.shape != shapes[0] or v_array.shape != shapes[1]:  # one tuple comparison each period
        measured_state(robot, q_array, v_array, t)  # raises, naming the expected and the given shapes
    return q_array, v_array
