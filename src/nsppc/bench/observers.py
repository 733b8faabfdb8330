"""The observer comparison behind ``nsppc bench --observers``: PPC with each disturbance observer on every scenario.

Issue 16 asks for the default observer to be chosen by measurement. Each scenario is a config whose controller is
PPC: every shipped config of ``configs/`` with ``controller.type: ppc``, and the extra arms of
``benchmarks/arms/`` (a light 5-DOF planar arm, a second 7-DOF arm, an arm with a prismatic joint; in a
checkout only). Each runs once per observer of :data:`OBSERVERS` with everything else of its config kept (its
gains, its funnel, its disturbances): only ``controller.observer`` changes. The runs are simulated and measured
(:func:`nsppc.experiment.run_scenario`, no files per run), and the command writes ``observers.json``,
``observers.csv`` and ``observers.md`` into its output folder (the tables of :mod:`nsppc.bench.observers_table`);
a full run from a checkout also writes ``benchmarks/OBSERVERS.md``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nsppc.assets import configs_dir
from nsppc.atomic import atomic_write_bytes
from nsppc.bench.compare import PPC_CONFIG, scenario_config
from nsppc.bench.observers_table import csv_text, observers_markdown, verdicts
from nsppc.config import ControllerConfig, ExperimentConfig, load_config
from nsppc.errors import ConfigError

__all__ = [
    "OBSERVERS",
    "ObserverRun",
    "ObserverScenario",
    "arms_dir",
    "observer_config",
    "observer_scenarios",
    "published_table",
    "run_observers",
]

#: The observers compared (``PPCParams.observer``), in the tables' order; ``none`` is the reference.
OBSERVERS: tuple[str, ...] = ("adaptive", "momentum", "none")


@dataclass(frozen=True)
class ObserverScenario:
    """A scenario of the comparison.

    Attributes:
        name: Its name (the config's ``name``).
        path: Its config file.
        source: ``"configs"`` (a shipped config) or ``"arms"`` (``benchmarks/arms/``).
    """

    name: str
    path: Path
    source: str


@dataclass(frozen=True)
class ObserverRun:
    """One finished run: a scenario with one observer, and what it measured (SI units).

    Attributes:
        scenario: The scenario's name.
        source: ``"configs"`` or ``"arms"``.
        observer: The observer (one of :data:`OBSERVERS`).
        diverged: Whether the run stopped early.
        funnel_violations: Control steps with some error component outside the funnel.
        min_funnel_margin: The smallest distance to a bound divided by ρ, or ``None``.
        peak_hold_error: The largest end-effector position error during any hold [m], or ``None``.
        mean_final_hold_error: The error at the end of each hold, averaged over the holds [m], or ``None``.
        max_torque: The largest applied ``|τ_j|`` [N m] (or [N] at a prismatic joint).
        max_null_deflection: The largest ``‖q ⊖ q(hold start)‖`` during a hold [rad] (m at a prismatic joint), or
            ``None``.
        holds: Holds measured.
    """

    scenario: str
    source: str
    observer: str
    diverged: bool
    funnel_violations: int
    min_funnel_margin: float | None
    peak_hold_error: float | None
    mean_final_hold_error: float | None
    max_torque: float
    max_null_deflection: float | None
    holds: int


def arms_dir() -> Path | None:
    """The extra arms' configs (``benchmarks/arms/`` beside ``configs/`` in a checkout), or ``None`` if absent."""
    folder = configs_dir().parent / "benchmarks" / "arms"
    return folder if folder.is_dir() else None


def published_table() -> Path | None:
    """Where a full comparison publishes its table: the checkout's ``benchmarks/OBSERVERS.md``, else ``None``."""
    folder = configs_dir().parent / "benchmarks"
    return folder / "OBSERVERS.md" if (folder / "README.md").is_file() else None


def observer_scenarios(include_arms: bool = True) -> tuple[ObserverScenario, ...]:
    """The scenarios: every shipped config whose controller is PPC, then the extra arms (sorted by file name).

    Args:
        include_arms: Also take the configs of ``benchmarks/arms/`` (when the folder exists).

    Raises:
        ConfigError: A config cannot be read (its message names the file).
    """
    found: list[ObserverScenario] = []
    folders = [(configs_dir(), "configs")]
    arms = arms_dir()
    if include_arms and arms is not None:
        folders.append((arms, "arms"))
    for folder, source in folders:
        for path in sorted(folder.glob("*.yaml")):
            config = load_config(path)
            if config.controller.type == "ppc":
                found.append(ObserverScenario(config.name, path, source))
    return tuple(found)


def observer_config(scenario: ObserverScenario, observer: str, setpoints: int | None) -> ExperimentConfig:
    """The scenario's config with ``controller.observer`` set to ``observer`` and nothing else changed.

    Args:
        scenario: The scenario.
        observer: One of :data:`OBSERVERS`.
        setpoints: Visit only this many of the first set points (``None``: all of them).

    Raises:
        ConfigError: Unknown observer, or a config whose controller is not PPC (both named).
    """
    if observer not in OBSERVERS:
        raise ConfigError(f"unknown observer {observer!r} for {scenario.name}; choose one of {list(OBSERVERS)}")
    config = scenario_config(scenario.path, PPC_CONFIG, setpoints)  # the config's own PPC gains, no plots
    if config.controller.type != "ppc":
        raise ConfigError(f"{scenario.path}: controller.type is {config.controller.type!r}, the comparison needs ppc")
    params = dataclasses.replace(config.controller.params, observer=observer)
    return dataclasses.replace(config, name=f"{scenario.name}-{observer}", controller=ControllerConfig("ppc", params))


def _run_task(task: tuple[ObserverScenario, str, int | None]) -> ObserverRun:
    """Simulate and measure one scenario with one observer (in this process or on a Dask worker)."""
    from nsppc.experiment import build_scenario, run_scenario

    scenario, observer, setpoints = task
    metrics = run_scenario(build_scenario(observer_config(scenario, observer, setpoints))).metrics
    holds = metrics.holds
    finals = [h.final_error for h in holds]
    run = ObserverRun(
        scenario=scenario.name,
        source=scenario.source,
        observer=observer,
        diverged=metrics.diverged,
        funnel_violations=metrics.funnel_violations,
        min_funnel_margin=metrics.min_funnel_margin,
        peak_hold_error=metrics.peak_hold_error,
        mean_final_hold_error=sum(finals) / len(finals) if finals else None,
        max_torque=metrics.max_torque,
        max_null_deflection=max((h.null_deflection for h in holds), default=None),
        holds=len(holds),
    )
    peak = "–" if run.peak_hold_error is None else f"{run.peak_hold_error * 1e3:.3f} mm"
    print(
        f"  {scenario.name} / {observer}: peak hold error {peak}, funnel violations {run.funnel_violations}"
        f"{', DIVERGED' if run.diverged else ''}",
        file=sys.stderr,
        flush=True,
    )
    return run


def _command(quick: bool, setpoints: int | None) -> str:
    command = "nsppc bench --observers" + (" --quick" if quick else "")
    if setpoints is not None and not (quick and setpoints == 2):
        command += f" (first {setpoints} set point{'s' if setpoints != 1 else ''} of each scenario)"
    return command


def run_observers(
    out: Path,
    quick: bool = False,
    setpoints: int | None = None,
    scenarios: tuple[ObserverScenario, ...] | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    publish: Path | None = None,
) -> int:
    """Run PPC with every observer on every scenario; write ``observers.json``, ``observers.csv``, ``observers.md``.

    Args:
        out: Output folder (created).
        quick: Visit only the first two set points of each scenario.
        setpoints: Visit only this many set points (overrides ``quick``).
        scenarios: The scenarios (default: :func:`observer_scenarios`).
        jobs: Runs simulated at once: above 1, on a local Dask cluster of that many workers
            (:mod:`nsppc.sweep.engine`); 1 runs them one by one in this process.
        scheduler: Address of an existing Dask scheduler to run on instead.
        publish: Also write the Markdown table to this file (``benchmarks/OBSERVERS.md`` for a full run).

    Returns:
        The exit status: 0.

    Raises:
        ConfigError: No scenario, or a scenario's config cannot be read.
    """
    if setpoints is None and quick:
        setpoints = 2
    chosen = observer_scenarios() if scenarios is None else scenarios
    if not chosen:
        raise ConfigError("no scenario with controller.type ppc to compare the observers on")
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(scenario, observer, setpoints) for scenario in chosen for observer in OBSERVERS]
    print(f"observers: {len(tasks)} runs ({len(chosen)} scenarios x {len(OBSERVERS)} observers)", file=sys.stderr)
    if scheduler is None and jobs == 1:
        runs = [_run_task(task) for task in tasks]
    else:  # on the sweep engine's Dask cluster: a local one of `jobs` workers, or the one at `scheduler`
        from nsppc.sweep.engine import dask_client

        with dask_client(scheduler, None if scheduler is not None else jobs) as client:
            runs = list(client.gather(client.map(_run_task, tasks, pure=False, retries=2)))
    command = _command(quick, setpoints)
    rows = [dataclasses.asdict(run) for run in runs]
    judged = verdicts(rows)
    summary: dict[str, Any] = {
        "command": command,
        "setpoints": setpoints,
        "observers": list(OBSERVERS),
        "scenarios": [{"name": s.name, "source": s.source, "config": s.path.name} for s in chosen],
        "runs": judged["runs"],
        "best": judged["best"],
        "totals": judged["totals"],
    }
    atomic_write_bytes(out / "observers.json", (json.dumps(summary, indent=2, allow_nan=False) + "\n").encode())
    atomic_write_bytes(out / "observers.csv", csv_text(judged["runs"]).encode())
    markdown = observers_markdown(summary)
    atomic_write_bytes(out / "observers.md", markdown.encode())
    written = [out / "observers.md", out / "observers.csv", out / "observers.json"]
    if publish is not None:
        atomic_write_bytes(publish, markdown.encode())
        written.append(publish)
    print(f"wrote {', '.join(str(p) for p in written)}", file=sys.stderr)
    return 0
