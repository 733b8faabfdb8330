"""Experiment configurations: one YAML file parsed, in this package only, into frozen and validated objects.

The file has the top-level sections ``robot``, ``controller``, ``funnel``, ``reference``, ``disturbances``,
``simulation`` and ``output`` (all but ``robot`` and ``reference`` optional), and an optional ``name``.
Every key, its unit and its default are documented in ``configs/README.md``. Unknown keys are errors that name
the key path and suggest the closest valid key; values of the wrong type or out of range are errors that name
the key path, the value and what is allowed. YAML is read with the safe loader: tags that would construct
Python objects are refused.

* :mod:`~nsppc.config.schema`: the frozen objects (:class:`ExperimentConfig` and its sections);
* :mod:`~nsppc.config.values`: the converter from YAML values to typed values, with the key-path messages;
* :mod:`~nsppc.config.sections`: one parser per section;
* :mod:`~nsppc.config.load`: :func:`load_config` and :func:`parse_config`, the one path from a file to an
  :class:`ExperimentConfig`.
"""

from nsppc.config.load import load_config, parse_config
from nsppc.config.schema import (
    ControllerConfig,
    DisturbanceConfig,
    ExperimentConfig,
    OutputConfig,
    ReferenceConfig,
    RobotConfig,
    SimulationConfig,
)
from nsppc.config.values import convert, parse_dataclass

__all__ = [
    "ControllerConfig",
    "DisturbanceConfig",
    "ExperimentConfig",
    "OutputConfig",
    "ReferenceConfig",
    "RobotConfig",
    "SimulationConfig",
    "convert",
    "load_config",
    "parse_config",
    "parse_dataclass",
]
