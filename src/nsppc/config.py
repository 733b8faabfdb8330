"""Experiment configurations: one YAML file parsed, in this module only, into frozen and validated objects.

The file has the top-level sections ``robot``, ``controller``, ``funnel``, ``reference``, ``disturbances``,
``simulation`` and ``output`` (all but ``robot`` and ``reference`` optional), and an optional ``name``.
Every key, its unit and its default are documented in ``configs/README.md``. Unknown keys are errors that name
the key path and suggest the closest valid key; values of the wrong type or out of range are errors that name
the key path, the value and what is allowed. YAML is read with the safe loader: tags that would construct
Python objects are refused.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

import numpy as np
import yaml

from nsppc.control.funnel import FunnelSpec
from nsppc.control.protocol import controller_type, controller_types
from nsppc.control.reference import PROFILES
from nsppc.errors import ConfigError, NsppcError, did_you_mean, list_choices
from nsppc.model.robot import TASKS
from nsppc.sim.simulator import INTEGRATORS

# ---------------------------------------------------------------------------------------------------- the objects


@dataclass(frozen=True)
class RobotConfig:
    """The ``robot`` section.

    Attributes:
        urdf: URDF file (resolved against the config file's folder), or ``None`` when ``example`` is given.
        example: An example-robot-data name (for example ``"panda"``), or ``None``.
        ee_frame: End-effector frame; ``None`` takes the example's default.
        task: ``"xy"``, ``"xyz"`` or ``"pose"``.
        locked_joints: Joints removed from the model; ``None`` takes the example's default.
        gravity: Gravity vector [m/s²]; ``None`` keeps ``(0, 0, -9.81)``.
        q0: Initial configuration [rad]; ``None`` solves it by IK from ``x0``.
        x0: Initial task position [m], solved by IK from ``q_guess`` when ``q0`` is not given.
        q_guess: Start of the IK for ``x0`` and the set points [rad]; default: the neutral configuration.
    """

    urdf: Path | None = None
    example: str | None = None
    ee_frame: str | None = None
    task: str = "xyz"
    locked_joints: tuple[str, ...] | None = None
    gravity: tuple[float, ...] | None = None
    q0: tuple[float, ...] | None = None
    x0: tuple[float, ...] | None = None
    q_guess: tuple[float, ...] | None = None


@dataclass(frozen=True)
class ControllerConfig:
    """The ``controller`` section: a registered type and its params (an instance of its params dataclass)."""

    type: str
    params: Any


@dataclass(frozen=True)
class ReferenceConfig:
    """The ``reference`` section.

    Attributes:
        points: Set points ``(k, d)`` [m] (from ``setpoints`` or ``circle``).
        orientations: Rotation vectors ``(k, 3)`` [rad] for the pose task, or ``None``.
        move_time: Time of each move [s].
        hold_time: Time of each hold [s].
        profile: ``"step"`` or ``"minjerk"``.
    """

    points: tuple[tuple[float, ...], ...]
    orientations: tuple[tuple[float, ...], ...] | None = None
    move_time: float = 3.0
    hold_time: float = 2.0
    profile: str = "step"


@dataclass(frozen=True)
class DisturbanceConfig:
    """One entry of ``disturbances``.

    Attributes:
        type: ``"joint_torque"`` (a torque τ_d in the paper's convention) or ``"force"`` (a physical push).
        torque: For ``joint_torque``: τ_d per joint [N m]; for ``force``: a pure torque, world frame [N m].
        link: For ``force``: the link pushed.
        point: For ``force``: the point of application in the link's frame [m].
        force: For ``force``: the force in the world frame [N].
        during: ``"holds"`` (during every hold), ``"always"``, or ``None`` with ``start``/``stop``.
        start: Start of the window [s].
        stop: End of the window [s] (``inf``: never).
        ramp: Duration of the smooth rise and fall [s].
    """

    type: str
    torque: tuple[float, ...] | None = None
    link: str | None = None
    point: tuple[float, ...] = (0.0, 0.0, 0.0)
    force: tuple[float, ...] = (0.0, 0.0, 0.0)
    during: str | None = None
    start: float = 0.0
    stop: float = math.inf
    ramp: float = 0.0


@dataclass(frozen=True)
class SimulationConfig:
    """The ``simulation`` section.

    Attributes:
        dt: Control period [s].
        physics_dt: Physics step [s]; ``None`` uses ``dt``.
        integrator: ``"rk4"`` or ``"euler"``.
        duration: Simulated time [s]; ``None`` ("auto") runs until the last hold ends.
        torque_limits: ``None``, ``"urdf"`` or one limit per joint [N m].
        plant_mass_scale: Factor on the plant's link masses and inertias (the controller keeps the nominal model).
        plant_mass_perturbation: Half-width ``p`` ∈ [0, 1) of the random per-link factors: each joint body's
            mass and inertia is further scaled by a factor drawn uniformly in ``[1 − p, 1 + p]`` (from ``seed``).
        max_speed: Joint speed beyond which the run is declared diverged [rad/s].
        measurement_noise: Standard deviations ``(σ_q, σ_v)`` of the Gaussian noise on the measured
            configuration [rad] and velocity [rad/s] that the controller is given.
        measurement_delay: Delay of the measurement given to the controller [control steps].
        seed: Seed of the measurement noise and of the per-link mass factors (>= 0).
    """

    dt: float = 1e-3
    physics_dt: float | None = None
    integrator: str = "rk4"
    duration: float | None = None
    torque_limits: str | tuple[float, ...] | None = None
    plant_mass_scale: float = 1.0
    max_speed: float = 1e3
    plant_mass_perturbation: float = 0.0
    measurement_noise: tuple[float, float] = (0.0, 0.0)
    measurement_delay: int = 0
    seed: int = 0

    def plant_mass_scales(self, bodies: int) -> tuple[float, ...] | None:
        """The random per-link factors of the plant's masses and inertias, or ``None`` without a perturbation.

        The factors are drawn uniformly in ``[1 − p, 1 + p]`` (``p`` = :attr:`plant_mass_perturbation`) from a
        generator seeded by :attr:`seed` on a stream of its own (``SeedSequence(seed, spawn_key=(1,))``), so
        they do not depend on the measurement noise and are the same for every run with the same seed. They
        apply on top of :attr:`plant_mass_scale`.

        Args:
            bodies: Number of joint bodies (``model.njoints − 1``).

        Returns:
            One factor per joint body [-], or ``None`` when ``plant_mass_perturbation`` is 0.
        """
        p = self.plant_mass_perturbation
        if p == 0.0:
            return None
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(_MASS_STREAM,)))
        return tuple(float(f) for f in rng.uniform(1.0 - p, 1.0 + p, size=bodies))


#: Spawn key of the random stream that draws the per-link mass factors (the noise uses the seed itself).
_MASS_STREAM = 1


@dataclass(frozen=True)
class OutputConfig:
    """The ``output`` section.

    Attributes:
        plots: Write the PNG plots.
        html: Write ``replay.html``.
        fps: Frame rate of the replay [1/s].
    """

    plots: bool = True
    html: bool = True
    fps: float = 30.0


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole experiment.

    Attributes:
        name: Name of the experiment (default: the file's stem).
        source: The file it was read from (``None`` for a mapping).
        robot: The robot section.
        controller: The controller section.
        funnel: The scenario's funnel: PPC's funnel, and the bound every controller's metrics are judged by.
        orientation_rho_inf: ρ∞ of the pose task's orientation rows [rad].
        reference: The reference section.
        disturbances: The disturbances.
        simulation: The simulation section.
        output: The output section.
    """

    name: str
    source: Path | None
    robot: RobotConfig
    controller: ControllerConfig
    funnel: FunnelSpec
    orientation_rho_inf: float
    reference: ReferenceConfig
    disturbances: tuple[DisturbanceConfig, ...] = ()
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    output: OutputConfig = field(default_factory=OutputConfig)


# ------------------------------------------------------------------------------------------------------ reading


class _Section:
    """A mapping being read; remembers which keys were used so that the rest can be reported as unknown."""

    def __init__(self, data: object, path: str) -> None:
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path or 'config'}: expected a mapping of keys to values, got {_show(data)}")
        for key in data:
            if not isinstance(key, str):
                raise ConfigError(f"{path or 'config'}: keys must be strings, got {key!r}")
        self.data: Mapping[str, Any] = data
        self.path = path
        self.used: set[str] = set()

    def key_path(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def take(self, key: str, hint: Any, default: Any) -> Any:
        self.used.add(key)
        if key not in self.data:
            return default
        return convert(self.data[key], hint, self.key_path(key))

    def finish(self, valid: Sequence[str]) -> None:
        for key in self.data:
            if key not in valid:
                raise ConfigError(
                    f"{self.key_path(key)}: unknown key{did_you_mean(key, valid)}; "
                    f"valid keys here: {list_choices(sorted(valid), 40)}"
                )


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(hint: Any) -> str:
    origin = get_origin(hint)
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is str:
        return "a string"
    if hint is bool:
        return "true or false"
    if hint is type(None):
        return "null"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(hint))
    if origin is tuple:
        return "a list of " + _describe(get_args(hint)[0]).replace("a ", "").replace("an ", "") + "s"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(hint))
    if dataclasses.is_dataclass(hint):
        return "a mapping"
    return str(hint)


def convert(value: Any, hint: Any, path: str) -> Any:
    """Convert a YAML value to the type ``hint`` (numbers, strings, lists as tuples, nested dataclasses).

    Raises:
        ConfigError: The value does not fit; the message names ``path``, the value and what was expected.
    """
    origin = get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = get_args(hint)
        if value is None and type(None) in options:
            return None
        for option in options:
            if option is type(None):
                continue
            try:
                return convert(value, option, path)
            except ConfigError:
                continue
        raise ConfigError(f"{path}: expected {_describe(hint)}, got {_show(value)}")
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return parse_dataclass(hint, value, path)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path}: expected a number, got {_show(value)}")
        number = float(value)
        if math.isnan(number):
            raise ConfigError(f"{path}: expected a number, got NaN")
        return number
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {_show(value)}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {_show(value)}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {_show(value)}")
        return value
    if origin is Literal:
        if value not in get_args(hint):
            raise ConfigError(f"{path}: expected {_describe(hint)}, got {_show(value)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{path}: expected {_describe(hint)}, got {_show(value)}")
        item = get_args(hint)[0]
        return tuple(convert(v, item, f"{path}[{i}]") for i, v in enumerate(value))
    if hint is Any:
        return value
    raise ConfigError(f"{path}: cannot read a value of type {hint}")  # a programming error in a params class


def parse_dataclass(cls: type, data: object, path: str) -> Any:
    """Build the frozen dataclass ``cls`` from a mapping, field by field, with its own validation.

    Raises:
        ConfigError: Unknown key, wrong type, or a value the dataclass rejects (its message, prefixed by ``path``).
    """
    section = _Section(data, path)
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    names = [f.name for f in dataclasses.fields(cls)]
    for name in names:
        if section.has(name):
            kwargs[name] = section.take(name, hints[name], None)
    section.finish(names)
    try:
        return cls(**kwargs)
    except NsppcError as error:
        raise ConfigError(f"{path}: {error}") from None


def _vector(section: _Section, key: str, default: tuple[float, ...] | None = None) -> tuple[float, ...] | None:
    value = section.take(key, tuple[float, ...] | None, default)
    return None if value is None else tuple(value)


def _choice(section: _Section, key: str, choices: Sequence[str], default: str) -> str:
    value = section.take(key, str, default)
    if value not in choices:
        raise ConfigError(
            f"{section.key_path(key)}: {value!r} is not one of {list_choices(choices)}{did_you_mean(value, choices)}"
        )
    return str(value)


def _positive(section: _Section, key: str, default: float, unit: str, allow_zero: bool = False) -> float:
    value = float(section.take(key, float, default))
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{section.key_path(key)}: must be {bound} {unit}, got {value}")
    return value


def _parse_robot(data: object, base: Path) -> RobotConfig:
    s = _Section(data, "robot")
    urdf_text = s.take("urdf", str | None, None)
    example = s.take("example", str | None, None)
    if (urdf_text is None) == (example is None):
        raise ConfigError("robot: give exactly one of 'urdf' (a file) or 'example' (an example-robot-data name)")
    urdf = None
    if urdf_text is not None:
        urdf = (base / urdf_text).resolve()
        if not urdf.is_file():
            raise ConfigError(f"robot.urdf: file not found: {urdf_text} (looked at {urdf})")
    locked = s.take("locked_joints", tuple[str, ...] | None, None)
    gravity = _vector(s, "gravity")
    if gravity is not None and len(gravity) != 3:
        raise ConfigError(f"robot.gravity: expected 3 numbers [m/s²], got {len(gravity)}")
    config = RobotConfig(
        urdf=urdf,
        example=example,
        ee_frame=s.take("ee_frame", str | None, None),
        task=_choice(s, "task", TASKS, "xyz"),
        locked_joints=locked,
        gravity=gravity,
        q0=_vector(s, "q0"),
        x0=_vector(s, "x0"),
        q_guess=_vector(s, "q_guess"),
    )
    if config.urdf is not None and config.ee_frame is None:
        raise ConfigError("robot.ee_frame: required with 'urdf' (the end-effector frame's name)")
    if config.q0 is not None and config.x0 is not None:
        raise ConfigError("robot: give q0 or x0, not both")
    s.finish(["urdf", "example", "ee_frame", "task", "locked_joints", "gravity", "q0", "x0", "q_guess"])
    return config


def _parse_controller(data: object) -> ControllerConfig:
    s = _Section(data, "controller")
    name = _choice(s, "type", controller_types(), "ppc")
    kind = controller_type(name)
    rest = {k: v for k, v in s.data.items() if k != "type"}
    if "funnel" in rest:
        raise ConfigError("controller.funnel: the funnel is a top-level section ('funnel:'), shared by all controllers")
    params = parse_dataclass(kind.params_type, rest, "controller")
    return ControllerConfig(type=name, params=params)


def _parse_funnel(data: object) -> tuple[FunnelSpec, float]:
    s = _Section(data, "funnel")
    orientation_rho_inf = _positive(s, "orientation_rho_inf", 0.05, "[rad]")
    rest = {k: v for k, v in s.data.items() if k != "orientation_rho_inf"}
    return parse_dataclass(FunnelSpec, rest, "funnel"), orientation_rho_inf


def _parse_reference(data: object) -> ReferenceConfig:
    s = _Section(data, "reference")
    if s.has("setpoints") == s.has("circle"):
        raise ConfigError("reference: give exactly one of 'setpoints' (a list of points) or 'circle'")
    if s.has("setpoints"):
        points = s.take("setpoints", tuple[tuple[float, ...], ...], ())
        if not points or len({len(p) for p in points}) != 1 or len(points[0]) not in (2, 3):
            raise ConfigError(f"reference.setpoints: expected a list of [x, y] or [x, y, z] points, got {points}")
    else:
        c = _Section(s.raw("circle"), "reference.circle")
        center = _vector(c, "center")
        if center is None or len(center) not in (2, 3):
            raise ConfigError("reference.circle.center: required, [x, y] or [x, y, z] [m]")
        radius = _positive(c, "radius", 0.0, "[m]") if c.has("radius") else None
        if radius is None:
            raise ConfigError("reference.circle.radius: required [m]")
        count = c.take("count", int, 6)
        if count < 1:
            raise ConfigError(f"reference.circle.count: must be >= 1, got {count}")
        start = float(c.take("start_angle", float, 0.0))
        c.finish(["center", "radius", "count", "start_angle"])
        angles = start + 2.0 * np.pi * np.arange(count) / count
        pts = np.tile(np.array(center), (count, 1))
        pts[:, 0] += radius * np.cos(angles)
        pts[:, 1] += radius * np.sin(angles)
        points = tuple(tuple(float(v) for v in p) for p in pts)
    orientations = s.take("orientations", tuple[tuple[float, ...], ...] | None, None)
    if orientations is not None and (len(orientations) != len(points) or any(len(o) != 3 for o in orientations)):
        raise ConfigError(
            f"reference.orientations: expected {len(points)} rotation vectors of 3 numbers [rad], got {orientations}"
        )
    config = ReferenceConfig(
        points=points,
        orientations=orientations,
        move_time=_positive(s, "move_time", 3.0, "[s]"),
        hold_time=_positive(s, "hold_time", 2.0, "[s]", allow_zero=True),
        profile=_choice(s, "profile", PROFILES, "step"),
    )
    s.finish(["setpoints", "circle", "orientations", "move_time", "hold_time", "profile"])
    return config


_DISTURBANCE_KEYS = {
    "joint_torque": ["type", "torque", "during", "start", "stop", "ramp"],
    "force": ["type", "link", "point", "force", "torque", "during", "start", "stop", "ramp"],
}


def _parse_disturbance(data: object, path: str) -> DisturbanceConfig:
    s = _Section(data, path)
    kind = _choice(s, "type", sorted(_DISTURBANCE_KEYS), "joint_torque")
    during = s.take("during", str | None, None)
    if during is not None and during not in ("holds", "always"):
        raise ConfigError(f"{path}.during: {during!r} is not one of holds, always")
    if during is not None and (s.has("start") or s.has("stop")):
        raise ConfigError(f"{path}: give 'during' or 'start'/'stop', not both")
    start = float(s.take("start", float, 0.0))
    stop_raw = s.raw("stop", math.inf)
    stop = math.inf if stop_raw == "inf" else float(convert(stop_raw, float, f"{path}.stop"))
    if stop <= start:
        raise ConfigError(f"{path}: stop ({stop} s) must be after start ({start} s)")
    ramp = _positive(s, "ramp", 0.0, "[s]", allow_zero=True)
    torque = _vector(s, "torque")
    if kind == "joint_torque":
        if torque is None:
            raise ConfigError(f"{path}.torque: required for a joint_torque disturbance (one value per joint) [N m]")
        config = DisturbanceConfig("joint_torque", torque=torque, during=during, start=start, stop=stop, ramp=ramp)
    else:
        link = s.take("link", str | None, None)
        if link is None:
            raise ConfigError(f"{path}.link: required for a force disturbance (the link pushed)")
        point = _vector(s, "point", (0.0, 0.0, 0.0))
        force = _vector(s, "force")
        if force is None:
            raise ConfigError(f"{path}.force: required for a force disturbance, [fx, fy, fz] in the world frame [N]")
        for key, vec in (("point", point), ("force", force), ("torque", torque)):
            if vec is not None and len(vec) != 3:
                raise ConfigError(f"{path}.{key}: expected 3 numbers, got {len(vec)}")
        assert point is not None
        config = DisturbanceConfig(
            "force",
            torque=torque,
            link=link,
            point=point,
            force=force,
            during=during,
            start=start,
            stop=stop,
            ramp=ramp,
        )
    s.finish(_DISTURBANCE_KEYS[kind])
    return config


def _parse_simulation(data: object) -> SimulationConfig:
    s = _Section(data, "simulation")
    dt = _positive(s, "dt", 1e-3, "[s]")
    physics_dt = _positive(s, "physics_dt", dt, "[s]") if s.has("physics_dt") else None
    duration_raw = s.raw("duration", "auto")
    if duration_raw == "auto" or duration_raw is None:
        duration = None
    else:
        duration = _positive(s, "duration", 0.0, "[s] (or 'auto')")
    limits_raw = s.raw("torque_limits", "none")
    limits: str | tuple[float, ...] | None
    if limits_raw in ("none", None):
        limits = None
    elif limits_raw == "urdf":
        limits = "urdf"
    else:
        values: tuple[float, ...] = convert(limits_raw, tuple[float, ...], "simulation.torque_limits")
        if any(not (v > 0) for v in values):
            raise ConfigError(f"simulation.torque_limits: limits must be > 0 [N m], got {list(values)}")
        limits = values
    perturbation = float(s.take("plant_mass_perturbation", float, 0.0))
    if not 0.0 <= perturbation < 1.0:
        raise ConfigError(f"simulation.plant_mass_perturbation: must be in [0, 1) [-], got {perturbation}")
    noise = s.take("measurement_noise", tuple[float, ...], (0.0, 0.0))
    if len(noise) != 2:
        raise ConfigError(
            f"simulation.measurement_noise: expected 2 numbers [std of q in rad, std of v in rad/s], got {len(noise)}"
        )
    if not all(math.isfinite(x) and x >= 0 for x in noise):
        raise ConfigError(f"simulation.measurement_noise: must be finite and >= 0 [rad, rad/s], got {list(noise)}")
    config = SimulationConfig(
        dt=dt,
        physics_dt=physics_dt,
        integrator=_choice(s, "integrator", INTEGRATORS, "rk4"),
        duration=duration,
        torque_limits=limits,
        plant_mass_scale=_positive(s, "plant_mass_scale", 1.0, "[-]"),
        max_speed=_positive(s, "max_speed", 1e3, "[rad/s]"),
        plant_mass_perturbation=perturbation,
        measurement_noise=(float(noise[0]), float(noise[1])),
        measurement_delay=_count(s, "measurement_delay", "[control steps]"),
        seed=_count(s, "seed", "[-]"),
    )
    s.finish(_SIMULATION_KEYS)
    return config


_SIMULATION_KEYS = [
    "dt",
    "physics_dt",
    "integrator",
    "duration",
    "torque_limits",
    "plant_mass_scale",
    "plant_mass_perturbation",
    "max_speed",
    "measurement_noise",
    "measurement_delay",
    "seed",
]


def _count(section: _Section, key: str, unit: str) -> int:
    value = int(section.take(key, int, 0))
    if value < 0:
        raise ConfigError(f"{section.key_path(key)}: must be an integer >= 0 {unit}, got {value}")
    return value


_TOP_KEYS = ["name", "robot", "controller", "funnel", "reference", "disturbances", "simulation", "output"]


def parse_config(data: object, base: Path, name: str, source: Path | None = None) -> ExperimentConfig:
    """Parse an experiment from an already loaded mapping.

    Args:
        data: The mapping (as loaded from YAML).
        base: Folder that relative paths (``robot.urdf``) are resolved against.
        name: Default name of the experiment.
        source: The file it came from, for the record.

    Raises:
        ConfigError: Any problem, naming the key path.
    """
    top = _Section(data, "")
    if not top.has("robot"):
        raise ConfigError("robot: required section (urdf or example, ee_frame, task, ...)")
    if not top.has("reference"):
        raise ConfigError("reference: required section (setpoints or circle, move_time, hold_time, profile)")
    robot = _parse_robot(top.raw("robot"), base)
    controller = _parse_controller(top.raw("controller"))
    funnel, orientation_rho_inf = _parse_funnel(top.raw("funnel"))
    reference = _parse_reference(top.raw("reference"))
    entries = top.raw("disturbances", [])
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise ConfigError(f"disturbances: expected a list of disturbances, got {_show(entries)}")
    disturbances = tuple(_parse_disturbance(d, f"disturbances[{i}]") for i, d in enumerate(entries))
    simulation = _parse_simulation(top.raw("simulation"))
    output = parse_dataclass(OutputConfig, top.raw("output"), "output")
    experiment_name = top.take("name", str, name)
    top.finish(_TOP_KEYS)
    return ExperimentConfig(
        name=experiment_name,
        source=source,
        robot=robot,
        controller=controller,
        funnel=funnel,
        orientation_rho_inf=orientation_rho_inf,
        reference=reference,
        disturbances=disturbances,
        simulation=simulation,
        output=output,
    )


def load_config(path: str | Path) -> ExperimentConfig:
    """Read and parse an experiment file.

    Raises:
        ConfigError: Missing or unreadable file, invalid YAML (or a tag that would build an object), or any
            problem of :func:`parse_config`.
    """
    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"config file not found: {file}")
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"cannot read config file {file}: {error}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigError(f"{file}: invalid YAML{where}: {problem}") from None
    return parse_config(data, file.parent, file.stem, file)
