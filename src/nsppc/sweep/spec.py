"""The sweep file: what ``nsppc sweep SPEC`` reads, checked for its own structure (``docs/sweep.md``).

.. code-block:: yaml

    base: ../configs/paper_planar_step.yaml    # relative to this file
    grid:                                      # every combination of these values
      controller.k1: [5, 10, 20]
      simulation.plant.mass_scale: [0.8, 1.0, 1.2]
    random:                                    # `samples` draws, combined with every grid point
      funnel.decay: {uniform: [1.0, 4.0]}
      controller.observer: {choice: [adaptive, momentum]}
    samples: 4
    seed: 0
    controllers: [ppc, pid_task]               # each experiment for each controller type

Whether the key paths exist in the config schema, and whether their values are valid, is checked afterwards
against the base config (:mod:`nsppc.sweep.expand`). Every problem is one line of a :class:`SweepSpecError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nsppc.config.load import read_yaml
from nsppc.errors import ConfigError, did_you_mean, list_choices

__all__ = ["RandomDraw", "SweepSpec", "SweepSpecError", "load_spec"]

_TOP_KEYS = ("base", "grid", "random", "samples", "seed", "controllers")
_DRAWS = ("uniform", "choice")


class SweepSpecError(ConfigError):
    """A sweep file (or the experiments it expands to) has one or more problems, one line each.

    Attributes:
        lines: One message per problem, each naming its key path.
    """

    def __init__(self, lines: list[str]) -> None:
        super().__init__("\n".join(lines))
        self.lines = lines


@dataclass(frozen=True)
class RandomDraw:
    """How one key is drawn: ``uniform`` between two numbers, or a ``choice`` among values.

    Attributes:
        kind: ``"uniform"`` or ``"choice"``.
        values: ``(lo, hi)`` for ``uniform``; the candidates for ``choice``.
    """

    kind: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    Attributes:
        source: The sweep file.
        base: The base config file (resolved).
        base_data: The base config's mapping, as loaded from YAML.
        grid: Key path → the values it takes (in order).
        random: Key path → its draw.
        samples: Random draws per grid point (1 without ``random``).
        seed: Seed of the random draws.
        controllers: Controller types each experiment runs with, or ``None`` for the base config's.
    """

    source: Path
    base: Path
    base_data: dict[str, Any]
    grid: dict[str, tuple[Any, ...]]
    random: dict[str, RandomDraw]
    samples: int
    seed: int
    controllers: tuple[str, ...] | None

    @property
    def keys(self) -> tuple[str, ...]:
        """Every swept key path: the grid's, then the random ones."""
        return (*self.grid, *self.random)


def _read_yaml(path: Path, what: str) -> Any:
    """A sweep file or base config as YAML 1.2 (``1e-3`` is a number; a duplicate key is an error), as configs are.

    Raises:
        SweepSpecError: The file is missing, a directory or unreadable, or :func:`nsppc.config.load.read_yaml`
            refuses it (invalid YAML, a tag that would build an object, a duplicate key).
    """
    if path.is_dir():
        raise SweepSpecError([f"{what} {path} is a directory, expected a YAML file"])
    if not path.is_file():
        raise SweepSpecError([f"{what} not found: {path}"])
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        first = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise SweepSpecError([f"{path}: cannot read {what}: {first}"]) from None
    try:
        return read_yaml(text, path)
    except ConfigError as error:
        raise SweepSpecError([str(error)]) from None


def _grid(raw: Any, errors: list[str]) -> dict[str, tuple[Any, ...]]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        errors.append("grid: expected a mapping of key paths to lists of values, e.g. controller.k1: [5, 10]")
        return {}
    grid: dict[str, tuple[Any, ...]] = {}
    for key, values in raw.items():
        if not isinstance(values, list) or not values:
            errors.append(f"grid.{key}: expected a non-empty list of values, got {values!r}")
            continue
        grid[str(key)] = tuple(values)
    return grid


def _draw(key: str, raw: Any, errors: list[str]) -> RandomDraw | None:
    if not isinstance(raw, dict) or len(raw) != 1:
        errors.append(f"random.{key}: expected {{uniform: [lo, hi]}} or {{choice: [a, b, ...]}}, got {raw!r}")
        return None
    ((kind, values),) = raw.items()
    if kind not in _DRAWS:
        errors.append(f"random.{key}.{kind}: unknown draw{did_you_mean(str(kind), _DRAWS)}; choices: uniform, choice")
        return None
    if kind == "choice":
        if not isinstance(values, list) or not values:
            errors.append(f"random.{key}.choice: expected a non-empty list of values, got {values!r}")
            return None
        return RandomDraw("choice", tuple(values))
    numbers = isinstance(values, list) and len(values) == 2
    numbers = numbers and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if not numbers or not all(math.isfinite(v) for v in values) or values[0] > values[1]:
        errors.append(f"random.{key}.uniform: expected [lo, hi], two finite numbers with lo <= hi, got {values!r}")
        return None
    return RandomDraw("uniform", (float(values[0]), float(values[1])))


def _integer(top: dict[str, Any], key: str, default: int, least: int, errors: list[str]) -> int:
    value = top.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        errors.append(f"{key}: expected an integer >= {least}, got {value!r}")
        return default
    return value


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep file and check its structure (not yet the key paths: see :func:`nsppc.sweep.expand`).

    Args:
        path: The sweep file.

    Raises:
        SweepSpecError: Every structural problem, one line each.
    """
    source = Path(path)
    top = _read_yaml(source, "sweep file")
    if not isinstance(top, dict):
        raise SweepSpecError([f"{source}: expected a mapping with base, grid, random, samples, seed, controllers"])
    errors = [
        f"{key}: unknown key{did_you_mean(str(key), _TOP_KEYS)}; valid keys here: {list_choices(_TOP_KEYS)}"
        for key in top
        if key not in _TOP_KEYS
    ]
    base_text = top.get("base")
    if not isinstance(base_text, str):
        errors.append(f"base: required, the base config file (relative to the sweep file), got {base_text!r}")
        raise SweepSpecError(errors)
    base = (source.parent / base_text).resolve()
    base_data = _read_yaml(base, "base config")
    if not isinstance(base_data, dict):
        raise SweepSpecError([*errors, f"base: {base} is not a config mapping"])
    grid = _grid(top.get("grid"), errors)
    raw_random = top.get("random") or {}
    random: dict[str, RandomDraw] = {}
    if not isinstance(raw_random, dict):
        errors.append("random: expected a mapping of key paths to {uniform: [lo, hi]} or {choice: [...]}")
    else:
        for key, raw in raw_random.items():
            if str(key) in grid:
                errors.append(f"random.{key}: also in grid (a key is swept one way only)")
            draw = _draw(str(key), raw, errors)
            if draw is not None:
                random[str(key)] = draw
    samples = _integer(top, "samples", 1, 1, errors)
    if "samples" in top and not raw_random:
        errors.append("samples: only with random (it is the number of random draws per grid point)")
    seed = _integer(top, "seed", 0, 0, errors)
    controllers = top.get("controllers")
    if controllers is not None:
        if not isinstance(controllers, list) or not controllers or not all(isinstance(c, str) for c in controllers):
            errors.append(f"controllers: expected a non-empty list of controller types, got {controllers!r}")
            controllers = None
        elif len(set(controllers)) != len(controllers):
            errors.append(f"controllers: a type is listed twice in {controllers}")
    if errors:
        raise SweepSpecError(errors)
    return SweepSpec(
        source=source,
        base=base,
        base_data=base_data,
        grid=grid,
        random=random,
        samples=samples,
        seed=seed,
        controllers=None if controllers is None else tuple(controllers),
    )
