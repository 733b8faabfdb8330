"""The files of a run besides its metrics: ``log.npz``, the figures and ``replay.html``.

:func:`write_outputs` saves the log in a thread (NumPy's zip compression runs outside the GIL, so it overlaps
the drawing), launches the loopback meshcat server before drawing the figures (its start, a process of its
own, overlaps them too), then writes the replay through it.

>>> files, timings = write_outputs(scenario, out_dir, log, errors, plots=True, html=True)   # doctest: +SKIP
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nsppc.sim.simlog import SimLog

if TYPE_CHECKING:
    from nsppc.experiment import Scenario
    from nsppc.viz.meshcat_client import LoopbackServer

__all__ = ["write_outputs"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


class _Saver(threading.Thread):
    """Saves a log in the background; :meth:`finish` waits and re-raises its error."""

    def __init__(self, log: SimLog, path: Path) -> None:
        super().__init__(name="save-log")
        self.log, self.path = log, path
        self.seconds = 0.0
        self.error: BaseException | None = None

    def run(self) -> None:
        start = time.perf_counter()
        try:
            self.log.save(self.path)
        except BaseException as error:  # re-raised by finish(), in the caller's thread
            self.error = error
        self.seconds = time.perf_counter() - start

    def finish(self) -> None:
        self.join()
        if self.error is not None:
            raise self.error


def _contact_figure(scenario: Scenario, log: SimLog, out_dir: Path, title: str) -> list[Path]:
    """``contact.png`` when the simulator has obstacles (:mod:`nsppc.viz.contact_plot`), else nothing."""
    if not scenario.simulator.obstacles:
        return []
    from nsppc.sim.contacts import contact_record
    from nsppc.viz.contact_plot import plot_contact

    record = contact_record(scenario.simulator, log)
    assert record is not None
    head = f"{title}: " if title else ""
    return [plot_contact(record, scenario.plan, out_dir / "contact.png", f"{head}contact with the obstacles")]


def write_outputs(
    scenario: Scenario,
    out_dir: Path,
    log: SimLog,
    errors: FloatArray,
    *,
    plots: bool,
    html: bool,
    fps: float = 30.0,
    title: str = "",
) -> tuple[list[Path], dict[str, float]]:
    """Write ``log.npz``, the figures and the replay of a finished run (see the module docstring).

    Args:
        scenario: The run's scenario.
        out_dir: The output folder (created).
        log: The run's log.
        errors: Its task errors ``(K, m)`` (:func:`nsppc.metrics_series.task_errors`) [m, rad].
        plots: Write the figures (:func:`nsppc.viz.plots.plot_run`, and ``contact.png`` with obstacles).
        html: Write ``replay.html`` (:func:`nsppc.viz.replay.export_html`).
        fps: Frame rate of the replay [1/s].
        title: Title of the figures and the replay.

    Returns:
        The files written (``log.npz``, the figures, ``replay.html``) and the time of each piece [s]: ``save``
        (in its thread, overlapping the others), ``plots`` and ``replay`` (imports included), and ``outputs``,
        the wall time of all of them.

    Raises:
        NsppcError: A figure or the replay failed (e.g. a log the replay refuses); the log is saved all the same.
        OSError: A file cannot be written.
    """
    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    saver = _Saver(log, out_dir / "log.npz")
    saver.start()
    files: list[Path] = [saver.path]
    timings: dict[str, float] = {}
    server: LoopbackServer | None = None
    try:
        if html:
            from nsppc.viz.meshcat_client import LoopbackServer

            server = LoopbackServer.launch()
        if plots:
            began = time.perf_counter()
            from nsppc.viz.plots import plot_run

            files += plot_run(scenario.robot, scenario.plan, log, scenario.funnel, out_dir, title=title, errors=errors)
            files += _contact_figure(scenario, log, out_dir, title)
            timings["plots"] = time.perf_counter() - began
        if server is not None:
            began = time.perf_counter()
            from nsppc.viz.replay import export_html

            reference = scenario.reference
            path = out_dir / "replay.html"
            forces = scenario.forces
            files.append(
                export_html(
                    scenario.robot,
                    log,
                    path,
                    setpoints=reference.points,
                    forces=forces,
                    fps=fps,
                    title=title,
                    server=server,
                    obstacles=scenario.simulator.obstacles,
                )
            )
            timings["replay"] = time.perf_counter() - began
    finally:
        try:
            if server is not None:
                server.stop()
        finally:
            saver.finish()
    timings["save"] = saver.seconds
    timings["outputs"] = time.perf_counter() - start
    return files, timings
