"""Loading an experiment file: the one path from YAML to a validated :class:`ExperimentConfig`.

:func:`load_config` reads the file with YAML's safe loader (tags that would construct Python objects are
refused) and hands the mapping to :func:`parse_config`, which parses every section and checks the top-level keys.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from nsppc.config.schema import ExperimentConfig, OutputConfig
from nsppc.config.sections import (
    parse_controller,
    parse_disturbance,
    parse_funnel,
    parse_obstacle,
    parse_reference,
    parse_robot,
    parse_simulation,
)
from nsppc.config.values import Section, parse_dataclass, show
from nsppc.errors import ConfigError

__all__ = ["load_config", "parse_config"]

_TOP_KEYS = ["name", "robot", "controller", "funnel", "reference", "disturbances", "obstacles", "simulation", "output"]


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
    top = Section(data, "")
    if not top.has("robot"):
        raise ConfigError("robot: required section (urdf or example, ee_frame, task, ...)")
    if not top.has("reference"):
        raise ConfigError("reference: required section (setpoints or circle, move_time, hold_time, profile)")
    robot = parse_robot(top.raw("robot"), base)
    controller = parse_controller(top.raw("controller"))
    funnel, orientation_rho_inf = parse_funnel(top.raw("funnel"))
    reference = parse_reference(top.raw("reference"))
    entries = top.raw("disturbances", [])
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise ConfigError(f"disturbances: expected a list of disturbances, got {show(entries)}")
    disturbances = tuple(parse_disturbance(d, f"disturbances[{i}]") for i, d in enumerate(entries))
    obstacles = top.raw("obstacles", []) or []
    if not isinstance(obstacles, list):
        raise ConfigError(f"obstacles: expected a list of obstacles, got {show(obstacles)}")
    parsed = tuple(parse_obstacle(o, i) for i, o in enumerate(obstacles))
    if len({o.name for o in parsed}) != len(parsed):
        raise ConfigError(f"obstacles: names must differ, got {[o.name for o in parsed]}")
    simulation = parse_simulation(top.raw("simulation"))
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
        obstacles=parsed,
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
