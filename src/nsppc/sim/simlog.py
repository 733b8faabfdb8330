"""The record of one simulation run, saved to and loaded from a ``.npz`` file.

A :class:`SimLog` has one row per control step: the state at which the controller computed its command, the
torque it asked for, the torque actually applied after saturation, the disturbance and the task position, and
the controller's diagnostics stacked per step. It is what metrics, plots and replays read.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nsppc.atomic import atomic_open
from nsppc.errors import SimulationError

__all__ = ["DIAG_PREFIX", "FORMAT_VERSION", "MetaValue", "SimLog"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]
MetaValue = str | float | int | bool

#: Prefix of the diagnostics' keys in the ``.npz`` file.
DIAG_PREFIX = "diag_"
#: Version of the ``.npz`` layout written by :meth:`SimLog.save`.
FORMAT_VERSION = 1

_ARRAYS: tuple[str, ...] = ("t", "q", "v", "tau", "tau_cmd", "tau_d", "x", "saturated")


@dataclass(frozen=True, eq=False)
class SimLog:
    """One simulation run, one row per control step.

    The dynamics follow the paper's convention ``M q̈ + C q̇ + g + τ_d = τ``: ``tau_d`` is the disturbance
    torque that *subtracts* from the applied torque (a physical force ``F`` at a point gives
    ``τ_d = −J_pᵀF``); :attr:`tau_ext` is the same in the "external torque" sign.

    Attributes:
        t: Time of each row [s], shape ``(K,)``.
        q: Configuration at which the command was computed, ``(K, nq)`` [rad or m].
        v: Velocity at which the command was computed, ``(K, nv)`` [rad/s or m/s].
        tau: Applied torque (after saturation), held over the control period, ``(K, nv)`` [N m].
        tau_cmd: Torque the controller asked for (before saturation), ``(K, nv)`` [N m].
        tau_d: Total disturbance torque at ``(q, t)``, joint-space equivalent, ``(K, nv)`` [N m].
        x: Task position at ``q``, ``(K, m)`` [m].
        saturated: Whether any joint's torque was clipped at that step, ``(K,)``.
        diagnostics: The controller's ``Command.diagnostics`` stacked per step, each ``(K, ...)``.
        meta: Scalars describing the run (robot, task, ``dt``, ``physics_dt``, integrator, controller, ...).
        diverged: ``None``, or why the run stopped early (for example ``"v not finite at t=1.234 s"``).
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau: FloatArray
    tau_cmd: FloatArray
    tau_d: FloatArray
    x: FloatArray
    saturated: BoolArray
    diagnostics: dict[str, np.ndarray[Any, Any]] = field(default_factory=dict)
    meta: dict[str, MetaValue] = field(default_factory=dict)
    diverged: str | None = None

    def __post_init__(self) -> None:
        """Check that every array has one row per step and that meta holds only scalars."""
        rows = np.shape(self.t)
        if len(rows) != 1:
            raise SimulationError(f"SimLog.t must be one-dimensional, got shape {rows}")
        steps = rows[0]
        for name in _ARRAYS[1:]:
            shape = np.shape(getattr(self, name))
            expected_dims = 1 if name == "saturated" else 2
            if len(shape) != expected_dims or shape[0] != steps:
                raise SimulationError(
                    f"SimLog.{name} must have {steps} rows and {expected_dims} dimensions, got shape {shape}"
                )
        for key, value in self.diagnostics.items():
            shape = np.shape(value)
            if len(shape) < 1 or shape[0] != steps:
                raise SimulationError(f"SimLog diagnostic {key!r} must have {steps} rows, got shape {shape}")
        for key, meta_value in self.meta.items():
            if not isinstance(meta_value, str | float | int | bool):
                raise SimulationError(
                    f"SimLog meta {key!r} must be a str, float, int or bool, got {type(meta_value).__name__}"
                )

    # ------------------------------------------------------------------ views

    def __len__(self) -> int:
        """Number of rows (control steps)."""
        return int(self.t.shape[0])

    @property
    def tau_ext(self) -> FloatArray:
        """The disturbance as an external torque, ``−tau_d``, ``(K, nv)`` [N m]."""
        return -self.tau_d

    # ------------------------------------------------------------------ files

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the log to a ``.npz`` file atomically (the old file survives a failed write).

        Arrays keep their names; diagnostics are stored under ``diag_<key>``; ``meta`` and ``diverged`` are
        JSON in 0-d string arrays, so the file loads without pickle. The file is not compressed: zip's
        compression made it a third smaller (7.4 against 10.8 MB for a 30 s run) for 40 times the time (0.3 s).

        Args:
            path: The file; used as given (no suffix is added). Its folder must exist.

        Raises:
            SimulationError: An array (a diagnostic, say) holds Python objects, which load would refuse.
        """
        arrays: dict[str, np.ndarray[Any, Any]] = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        for key, value in self.diagnostics.items():
            arrays[DIAG_PREFIX + key] = np.asarray(value)
        arrays["meta"] = np.array(json.dumps(self.meta))
        arrays["diverged"] = np.array(json.dumps(self.diverged))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        for key, array in arrays.items():
            if array.dtype.hasobject:
                raise SimulationError(
                    f"SimLog {key!r} holds Python objects (dtype {array.dtype}); only numeric, bool and "
                    "string arrays can be saved"
                )
        with atomic_open(path, "wb") as file:
            np.savez(file, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimLog:
        """Read a log written by :meth:`save`.

        Args:
            path: The ``.npz`` file.

        Returns:
            The log, equal array for array to the one saved.

        Raises:
            SimulationError: The file is not a log of a known format (a key is missing or the version is new).
        """
        with np.load(path, allow_pickle=False) as content:
            files: Mapping[str, np.ndarray[Any, Any]] = {key: content[key] for key in content.files}
        missing = [key for key in (*_ARRAYS, "meta", "diverged") if key not in files]
        if missing:
            raise SimulationError(f"{os.fspath(path)} is not a SimLog file: missing {', '.join(missing)}")
        version = int(files["format_version"]) if "format_version" in files else 1
        if version > FORMAT_VERSION:
            raise SimulationError(
                f"{os.fspath(path)} has SimLog format {version}; this nsppc reads up to {FORMAT_VERSION}"
            )
        diagnostics = {key[len(DIAG_PREFIX) :]: value for key, value in files.items() if key.startswith(DIAG_PREFIX)}
        meta = json.loads(str(files["meta"]))
        diverged = json.loads(str(files["diverged"]))
        return cls(
            t=files["t"],
            q=files["q"],
            v=files["v"],
            tau=files["tau"],
            tau_cmd=files["tau_cmd"],
            tau_d=files["tau_d"],
            x=files["x"],
            saturated=files["saturated"],
            diagnostics=diagnostics,
            meta=meta,
            diverged=diverged,
        )
