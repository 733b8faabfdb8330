"""From a sweep file to its experiments, every one parsed and validated before anything runs.

Each override is written into the base config's YAML mapping (:func:`nsppc.sweep.keypath.set_key`) and the result
is parsed by the config package (:func:`nsppc.config.parse_config`), so an unknown key path or a bad value is
reported with the loader's own message (key path, did-you-mean, valid keys). Every key path is checked with
every one of its values, for every controller of the sweep, and then every combination is parsed; all problems
are collected and raised together, one line each.

With ``controllers:``, an experiment of a controller type other than the base config's starts from that type's
documented defaults (the base config's gains belong to its own type), as in ``nsppc bench``; swept
``controller.*`` keys must then be parameters of every listed type.

An experiment's id is a hash of its resolved mapping (the base config with its overrides, and its controller)
and of the package version, so the same experiment has the same id in any sweep and on any machine.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import numpy as np

from nsppc.config import ExperimentConfig, parse_config
from nsppc.errors import ConfigError
from nsppc.sweep.keypath import set_key
from nsppc.sweep.spec import SweepSpec, SweepSpecError

__all__ = ["Experiment", "expand", "experiment_id", "package_version"]


@dataclass(frozen=True)
class Experiment:
    """One experiment of a sweep.

    Attributes:
        index: Its position in the sweep (grid order, then sample, then controller).
        id: Hash of the resolved mapping and the package version (16 hex digits).
        controller: Its controller type.
        values: Key path → the value it takes in this experiment (the swept keys only).
        config: The parsed configuration.
    """

    index: int
    id: str
    controller: str
    values: dict[str, Any]
    config: ExperimentConfig


def package_version() -> str:
    """The installed version of nsppc (``"unknown"`` when it is not installed)."""
    try:
        return metadata.version("nsppc")
    except metadata.PackageNotFoundError:
        return "unknown"


def experiment_id(data: dict[str, Any], version: str) -> str:
    """16 hex digits of the SHA-256 of the resolved config mapping (keys sorted) and the package version."""
    text = json.dumps({"config": data, "nsppc": version}, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _base_type(spec: SweepSpec) -> str:
    section = spec.base_data.get("controller")
    kind = section.get("type", "ppc") if isinstance(section, dict) else "ppc"
    return str(kind)


def _with_controller(spec: SweepSpec, controller: str) -> dict[str, Any]:
    """The base mapping run by ``controller``: the base's gains for its own type, the defaults for another."""
    if controller == _base_type(spec):
        return spec.base_data
    return {**spec.base_data, "controller": {"type": controller}}


def _parse(spec: SweepSpec, data: dict[str, Any]) -> ExperimentConfig:
    return parse_config(data, spec.base.parent, spec.base.stem, spec.base)


def _resolve(spec: SweepSpec, controller: str, values: dict[str, Any]) -> dict[str, Any]:
    data = _with_controller(spec, controller)
    for key, value in values.items():
        data = set_key(data, key, value)
    return data


def _first_line(error: ConfigError) -> str:
    return "; ".join(line.strip() for line in str(error).splitlines() if line.strip())


def _candidates(spec: SweepSpec) -> dict[str, tuple[Any, ...]]:
    """Every value each swept key can take: the grid's values, the bounds of a uniform draw, every choice."""
    values = dict(spec.grid)
    for key, draw in spec.random.items():
        values[key] = draw.values
    return values


def _check_keys(spec: SweepSpec, controllers: tuple[str, ...]) -> None:
    """Check each key path and each of its values alone, for every controller.

    Raises:
        SweepSpecError: Every problem, one line each (a message repeated for several values is given once).
    """
    problems: dict[str, None] = {}
    for controller in controllers:
        note = "" if controller == _base_type(spec) else f" (with controller {controller})"
        try:
            _parse(spec, _with_controller(spec, controller))
        except ConfigError as error:  # the base config itself, before any swept value: say which file
            problems[f"base config {spec.base}: {_first_line(error)}{note}"] = None
            continue
        for key, values in _candidates(spec).items():
            for value in values:
                try:
                    _parse(spec, _resolve(spec, controller, {key: value}))
                except ConfigError as error:
                    problems[_first_line(error) + note] = None
    if problems:
        raise SweepSpecError(list(problems))


def _samples(spec: SweepSpec) -> list[dict[str, Any]]:
    """The random draws: ``samples`` mappings of key path → value, the same for every grid point."""
    if not spec.random:
        return [{}]
    rng = np.random.default_rng(spec.seed)
    draws = []
    for _ in range(spec.samples):
        sample: dict[str, Any] = {}
        for key, draw in spec.random.items():
            if draw.kind == "uniform":
                sample[key] = float(rng.uniform(draw.values[0], draw.values[1]))
            else:
                sample[key] = draw.values[int(rng.integers(len(draw.values)))]
        draws.append(sample)
    return draws


#: The most runs a sweep expands unless told otherwise (``nsppc sweep --max-runs``): parsing one takes about a
#: millisecond and its row a few kB, so a grid beyond this is more likely a mistake than a plan.
MAX_RUNS = 10_000


def run_count(spec: SweepSpec, controllers: int) -> int:
    """How many runs ``spec`` expands to before duplicates are dropped: grid points × samples × controllers."""
    return math.prod(len(values) for values in spec.grid.values()) * spec.samples * controllers


def expand(spec: SweepSpec, max_runs: int = MAX_RUNS) -> list[Experiment]:
    """The experiments of a sweep, each parsed and validated; identical experiments are kept once.

    Args:
        spec: The parsed sweep file.
        max_runs: The most runs to expand; more is an error before anything is parsed.

    Returns:
        The experiments in order: grid points (last key fastest), then random samples, then controllers.

    Raises:
        SweepSpecError: More than ``max_runs`` runs, or every key path or value the config package rejects, one
            line each.
    """
    controllers = spec.controllers or (_base_type(spec),)
    count = run_count(spec, len(controllers))
    if count > max_runs:
        raise SweepSpecError([
            f"the sweep has {count:,} runs (grid points x samples x controllers), more than --max-runs {max_runs:,}; "
            "shrink the grid, or pass a larger --max-runs"
        ])  # fmt: skip
    _check_keys(spec, controllers)
    version = package_version()
    grid_keys = list(spec.grid)
    points = [dict(zip(grid_keys, combo, strict=True)) for combo in itertools.product(*spec.grid.values())]
    experiments: list[Experiment] = []
    seen: set[str] = set()
    problems: dict[str, None] = {}
    for point in points:
        for sample in _samples(spec):
            values = {**point, **sample}
            for controller in controllers:
                data = _resolve(spec, controller, values)
                try:
                    config = _parse(spec, data)
                except ConfigError as error:
                    problems[f"{_first_line(error)} (in the combination {values})"] = None
                    continue
                identity = experiment_id(data, version)
                if identity in seen:
                    continue
                seen.add(identity)
                experiments.append(Experiment(len(experiments), identity, controller, values, config))
    if problems:
        raise SweepSpecError(list(problems))
    return experiments
