"""Key paths into a config mapping: ``controller.k1``, ``reference.circle.radius``, ``disturbances[0].torque``.

A key path names one value of an experiment's YAML mapping: mapping keys joined by dots, list entries by
``[index]``. :func:`set_key` writes a value at a path into a copy of the mapping, creating the mappings on the
way that the base config leaves out (``simulation.seed`` on a config without a ``simulation`` section). Whether
the key exists in the config schema is not decided here: the config package decides that when the result is
parsed, with its own messages (:func:`nsppc.config.parse_config`).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Any

from nsppc.errors import ConfigError

__all__ = ["parse_key_path", "set_key"]

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")


def parse_key_path(path: str) -> tuple[str | int, ...]:
    """Split a key path into mapping keys (``str``) and list indices (``int``).

    Args:
        path: For example ``"disturbances[0].torque"``.

    Returns:
        For example ``("disturbances", 0, "torque")``.

    Raises:
        ConfigError: Not a key path (empty part, stray character).
    """
    steps: list[str | int] = []
    for part in path.split("."):
        match = _PART.fullmatch(part)
        if match is None:
            raise ConfigError(
                f"{path}: not a key path (expected names joined by dots, list entries as [i], e.g. controller.k1)"
            )
        steps.append(match.group(1))
        steps += [int(i) for i in _INDEX.findall(match.group(2))]
    return tuple(steps)


def set_key(data: Mapping[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A deep copy of ``data`` with ``value`` at ``path``.

    Args:
        data: The config mapping (as loaded from YAML); left unchanged.
        path: The key path.
        value: The value to write (copied).

    Returns:
        The new mapping.

    Raises:
        ConfigError: The path is malformed, indexes a list entry the mapping does not have, or goes through a
            value that is neither a mapping nor a list.
    """
    steps = parse_key_path(path)
    root: dict[str, Any] = copy.deepcopy(dict(data))
    node: Any = root
    where = ""
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        if isinstance(step, int):
            if not isinstance(node, list):
                raise ConfigError(f"{path}: {where} is not a list in the base config")
            if step >= len(node):
                raise ConfigError(f"{path}: {where} has {len(node)} entries in the base config, no [{step}]")
            where += f"[{step}]"
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"{path}: {where} is not a mapping in the base config")
            where = f"{where}.{step}" if where else step
        if last:
            node[step] = copy.deepcopy(value)
            break
        child = node[step] if isinstance(step, int) else node.get(step)
        if child is None and isinstance(step, str):
            child = {}
            node[step] = child
        node = child
    return root
