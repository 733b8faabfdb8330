"""The robustness benchmark behind ``nsppc bench --robustness``: every controller under faults of the plant.

Each scenario (a shipped config) is run by every controller of the benchmark (``nsppc.bench.compare``: PPC at its
defaults, ``ppc_config`` with the config's gains where they differ, and every baseline) under one fault at a
time, each applied to the parsed :class:`~nsppc.config.ExperimentConfig` with :func:`dataclasses.replace`:

* ``model``: the plant's link masses and inertias scaled by 0.8, 0.9, 1.1 and 1.2, and one random per-link
  perturbation within ±20 % (seeded); the controller keeps the nominal model;
* ``noise``: Gaussian noise on the measured ``q`` [rad] and ``v`` [rad/s] (seeded);
* ``saturation``: the applied torque clipped at a limit (the URDF's effort limits, or a given limit);
* ``period``: control periods of 2 and 5 ms with the physics step kept at 0.25 ms;
* ``disturbance``: every disturbance's torque and force scaled ×2, ×5, ×10, and a short impulsive push (10× the
  scenario's disturbance for 20 ms at the start of the second hold, on top of it);
* ``delay``: the controller is given the state of one control step earlier.

The nominal run (no fault) is the first row of every table. Each finished run is kept on disk as it goes
(``runs/<scenario>/<fault>/<controller>/log.npz`` and ``metrics.json``), so ``--resume`` skips the runs already
done; a diverged run writes its partial log and its metrics (``diverged: true``). ``summary.json`` and
``summary.md`` (one table per scenario and fault family) are written at the end. The metrics are those of
``nsppc.metrics``, computed from the true (logged) state and judged by the scenario's funnel.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nsppc.atomic import atomic_write_bytes
from nsppc.bench.compare import CONFIGS, labels, scenario_config
from nsppc.config import DisturbanceConfig, ExperimentConfig, load_config
from nsppc.experiment import build_robot, run_experiment
from nsppc.sim.simlog import DIAG_PREFIX

__all__ = [
    "DEFAULT_SEED",
    "EXTRA_SCENARIOS",
    "FAMILIES",
    "SCENARIOS",
    "Fault",
    "RobustnessRun",
    "RobustnessScenario",
    "faults",
    "run_robustness",
]

#: Seed of the noise and of the random per-link mass factors.
DEFAULT_SEED = 0
#: Factors of the plant's masses and inertias (the controller keeps the nominal model) [-].
MASS_SCALES: tuple[float, ...] = (0.8, 0.9, 1.1, 1.2)
#: Half-width of the random per-link mass factors [-].
MASS_PERTURBATION = 0.2
#: Standard deviations of the measurement noise: (σ_q [rad], σ_v [rad/s]).
NOISE_LEVELS: tuple[tuple[float, float], ...] = ((1e-5, 1e-4), (1e-4, 1e-3), (1e-3, 1e-2))
#: Control periods besides the nominal 1 ms [s].
PERIODS: tuple[float, ...] = (0.002, 0.005)
#: Physics step of every run of the period family [s].
PHYSICS_DT = 0.00025
#: Factors on every disturbance's torque and force [-].
DISTURBANCE_SCALES: tuple[float, ...] = (2.0, 5.0, 10.0)
#: The impulsive push: factor on the scenario's disturbance [-] and duration [s].
IMPULSE_SCALE = 10.0
IMPULSE_DURATION = 0.02
#: Measurement delays [control steps].
DELAYS: tuple[int, ...] = (1,)

#: The fault families, in table order: key -> title.
FAMILIES: dict[str, str] = {
    "model": "Model error: the plant's link masses and inertias",
    "noise": "Measurement noise on q and v",
    "saturation": "Torque saturation",
    "period": "Control period (physics at 0.25 ms)",
    "disturbance": "Disturbance magnitude",
    "delay": "Measurement delay",
}
NOMINAL = "nominal"

TorqueLimit = str | tuple[float, ...]


@dataclass(frozen=True)
class RobustnessScenario:
    """A scenario of the robustness benchmark.

    Attributes:
        name: The scenario's name (the folder under ``runs/``).
        path: Its config file.
        torque_limits: The saturation levels: (key, row label, ``"urdf"`` or one limit per joint [N m]); the key
            names the runs' folder, so a changed level must get a new key.
    """

    name: str
    path: Path
    torque_limits: tuple[tuple[str, str, TorqueLimit], ...]


#: The Panda's tight saturation level: about 1.15 times the largest |g(q) + τ_d| of each joint along the nominal
#: path (3.3, 6.3, 5.8, 23.2, 1.3, 2.8 and 0.01 N m), so the arm can still hold every set point against the push.
#: (A quarter of the URDF limits, 21.75 / 3 N m, cannot: every controller drops the arm.)
_PANDA_TIGHT = (4.0, 7.5, 7.0, 27.0, 1.5, 3.5, 0.5)
#: The planar arm's saturation levels: the brief's 300 N m on every joint, and a tight per-joint limit that still
#: holds the arm statically (the largest |g(q) + τ_d| along the nominal path is 210, 65 and 7 N m) but clips the
#: transients (PPC's nominal peaks: 239, 91 and 14 N m).
_PLANAR_LIMITS: tuple[tuple[str, str, TorqueLimit], ...] = (
    ("limits_300", "300 N m", (300.0,) * 3),
    ("limits_tight", "[220, 75, 10] N m", (220.0, 75.0, 10.0)),
)

#: The scenarios run by default: the paper's planar arm (minimum-jerk moves) and the Panda's mid-link push.
SCENARIOS: tuple[RobustnessScenario, ...] = (
    RobustnessScenario("paper_planar_minjerk", CONFIGS / "paper_planar_minjerk.yaml", _PLANAR_LIMITS),
    RobustnessScenario(
        "panda_push",
        CONFIGS / "panda_push.yaml",
        (
            ("limits_urdf", "URDF (87 / 12 N m)", "urdf"),
            ("limits_tight", "[4, 7.5, 7, 27, 1.5, 3.5, 0.5] N m", _PANDA_TIGHT),
        ),
    ),
)
#: Optional scenarios (``--step``): the paper's step changes of the set point.
EXTRA_SCENARIOS: tuple[RobustnessScenario, ...] = (
    RobustnessScenario("paper_planar_step", CONFIGS / "paper_planar_step.yaml", _PLANAR_LIMITS),
)


@dataclass(frozen=True)
class Fault:
    """One fault level: a change of the experiment's configuration.

    Attributes:
        family: The family (a key of :data:`FAMILIES`, or ``"nominal"``).
        key: A name unique within a scenario (the run's folder).
        level: The table's row label.
        apply: Returns the faulty configuration (a picklable function, so that runs can go to other processes).
    """

    family: str
    key: str
    level: str
    apply: Callable[[ExperimentConfig], ExperimentConfig]


@dataclass(frozen=True)
class RobustnessRun:
    """One finished run.

    Attributes:
        scenario: The scenario's name.
        fault: The fault.
        controller: The benchmark's label of the controller.
        folder: Where its ``log.npz`` and ``metrics.json`` are.
        dt: Its control period [s].
        metrics: Its metrics, as written in ``metrics.json``.
        controller_saturated: Steps at which the controller clipped its own command to the torque limits it was
            told (PPC's ``saturated`` diagnostic; the simulator then sees nothing to clip), or ``None`` for a
            controller without that diagnostic.
    """

    scenario: str
    fault: Fault
    controller: str
    folder: Path
    dt: float
    metrics: dict[str, Any]
    controller_saturated: int | None = None


# ------------------------------------------------------------------------------------------------ the faults


def _unchanged(config: ExperimentConfig) -> ExperimentConfig:
    return config


def _simulation(config: ExperimentConfig, **changes: Any) -> ExperimentConfig:
    """The config with fields of its ``simulation`` section replaced."""
    return dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, **changes))


def _scaled(d: DisturbanceConfig, factor: float) -> DisturbanceConfig:
    torque = None if d.torque is None else tuple(factor * x for x in d.torque)
    return dataclasses.replace(d, torque=torque, force=tuple(factor * x for x in d.force))


def _scale_disturbances(config: ExperimentConfig, factor: float) -> ExperimentConfig:
    """The config with every disturbance's torque and force multiplied by ``factor``."""
    return dataclasses.replace(config, disturbances=tuple(_scaled(d, factor) for d in config.disturbances))


def impulse_start(config: ExperimentConfig) -> float:
    """Start of the second hold (of the only one, with one set point) [s]: where the impulse acts."""
    reference = config.reference
    index = min(1, len(reference.points) - 1)
    return index * (reference.move_time + reference.hold_time) + reference.move_time


def _add_impulse(config: ExperimentConfig, factor: float, duration: float) -> ExperimentConfig:
    """The config with, for every disturbance, a ``factor`` times stronger copy acting for ``duration`` [s]."""
    start = impulse_start(config)
    pulses = tuple(
        dataclasses.replace(_scaled(d, factor), during=None, start=start, stop=start + duration, ramp=0.0)
        for d in config.disturbances
    )
    return dataclasses.replace(config, disturbances=(*config.disturbances, *pulses))


def _number(value: float) -> str:
    return f"{value:g}"


def faults(scenario: RobustnessScenario, seed: int = DEFAULT_SEED) -> tuple[Fault, ...]:
    """Every fault level of a scenario, the nominal run first, then family by family (:data:`FAMILIES`)."""
    out = [Fault(NOMINAL, NOMINAL, "nominal (no fault)", _unchanged)]
    for scale in MASS_SCALES:
        out.append(
            Fault(
                "model",
                f"mass_x{_number(scale)}",
                f"masses ×{_number(scale)}",
                functools.partial(_simulation, plant_mass_scale=scale),
            )
        )
    out.append(
        Fault(
            "model",
            "mass_random",
            f"per link ±{MASS_PERTURBATION * 100:g} % (seed {seed})",
            functools.partial(_simulation, plant_mass_perturbation=MASS_PERTURBATION, seed=seed),
        )
    )
    for i, (sigma_q, sigma_v) in enumerate(NOISE_LEVELS):
        out.append(
            Fault(
                "noise",
                f"noise_{i + 1}",
                f"σ_q = {sigma_q:g} rad, σ_v = {sigma_v:g} rad/s",
                functools.partial(_simulation, measurement_noise=(sigma_q, sigma_v), seed=seed),
            )
        )
    for key, label, limits in scenario.torque_limits:
        out.append(Fault("saturation", key, label, functools.partial(_simulation, torque_limits=limits)))
    for period in PERIODS:
        out.append(
            Fault(
                "period",
                f"dt_{_number(period * 1e3)}ms",
                f"{_number(period * 1e3)} ms",
                functools.partial(_simulation, dt=period, physics_dt=PHYSICS_DT),
            )
        )
    for factor in DISTURBANCE_SCALES:
        out.append(
            Fault(
                "disturbance",
                f"dist_x{_number(factor)}",
                f"×{_number(factor)}",
                functools.partial(_scale_disturbances, factor=factor),
            )
        )
    out.append(
        Fault(
            "disturbance",
            "impulse",
            f"×1 + impulse ×{_number(IMPULSE_SCALE)} for {_number(IMPULSE_DURATION * 1e3)} ms at hold 2",
            functools.partial(_add_impulse, factor=IMPULSE_SCALE, duration=IMPULSE_DURATION),
        )
    )
    for delay in DELAYS:
        out.append(
            Fault(
                "delay",
                f"delay_{delay}",
                f"{delay} step{'s' if delay > 1 else ''}",
                functools.partial(_simulation, measurement_delay=delay),
            )
        )
    return tuple(out)


# ------------------------------------------------------------------------------------------------------ runs


def variant_config(
    scenario: RobustnessScenario, fault: Fault, controller: str, setpoints: int | None
) -> ExperimentConfig:
    """The configuration of one run: the benchmark's config of ``controller`` on the scenario, with the fault."""
    config = fault.apply(scenario_config(scenario.path, controller, setpoints))
    return dataclasses.replace(config, name=f"{scenario.name}-{fault.key}")


def _done(folder: Path) -> bool:
    return (folder / "metrics.json").is_file() and (folder / "log.npz").is_file()


def _run_one(task: tuple[RobustnessScenario, Fault, str, Path, int | None]) -> tuple[float, dict[str, Any]]:
    """Run one variant (in this or another process); returns its control period [s] and its metrics."""
    scenario, fault, controller, folder, setpoints = task
    config = variant_config(scenario, fault, controller, setpoints)
    result = run_experiment(config, folder, plots=False, html=False)
    metrics: dict[str, Any] = json.loads((folder / "metrics.json").read_text())
    m = result.metrics
    print(
        f"  {scenario.name} / {fault.key} / {controller}: {_cell(metrics, config.simulation.dt)} "
        f"(max |tau| {m.max_torque:.1f} N m, {m.wall_time_s:.1f} s)",
        file=sys.stderr,
        flush=True,
    )
    return config.simulation.dt, metrics


# --------------------------------------------------------------------------------------------------- summary


def _mm(value: float) -> str:
    millimetres = value * 1e3
    return f"{millimetres:.0f}" if millimetres >= 100 else f"{millimetres:.3g}"


def _cell(metrics: dict[str, Any], dt: float) -> str:
    """``"violations / peak hold error"``, or ``"DIV t"`` with the time the run stopped."""
    if metrics.get("diverged"):
        return f"DIV {metrics['steps'] * dt:.2f} s"
    peak = metrics.get("peak_hold_error")
    return f"{metrics['funnel_violations']} / {'–' if peak is None else _mm(peak) + ' mm'}"


def _effort_cell(run: RobustnessRun) -> str:
    torque = run.metrics.get("max_torque")
    text = "–" if torque is None else f"{torque:.3g}" if torque < 100 else f"{torque:.0f}"
    cell = f"{text} / {run.metrics.get('saturated_steps', 0)}"
    return cell + (f", c: {run.controller_saturated}" if run.controller_saturated else "")


def _controller_saturated(folder: Path) -> int | None:
    """Steps of a run's log at which the controller clipped its own command (``diag_saturated``), or ``None``."""
    with np.load(folder / "log.npz") as data:
        key = DIAG_PREFIX + "saturated"
        if key not in data.files:
            return None
        flags = np.asarray(data[key])
    return int(np.count_nonzero(flags.reshape(len(flags), -1).any(axis=1))) if flags.size else 0


def _summary_markdown(
    runs: list[RobustnessRun], command: str, seed: int, setpoints: int | None, factors: dict[str, list[float]]
) -> str:
    lines = [
        "# Robustness benchmark",
        "",
        f"Generated by `{command}`. Seed {seed} (measurement noise and the random per-link mass factors); "
        + (
            "every set point of each scenario."
            if setpoints is None
            else f"the first {setpoints} set point{'s' if setpoints != 1 else ''} of each scenario."
        )
        + " See `benchmarks/ROBUSTNESS.md` for the faults and `benchmarks/README.md` for the metrics.",
        "",
        "Cells: funnel violations (control steps outside the scenario's funnel) / peak hold error, or `DIV t` when the "
        "run diverged at time t. The metrics are computed from the true state; every controller is judged by the "
        "scenario's funnel. Every controller runs at its own documented default gains; `ppc_config` is PPC with the "
        "scenario config's gains (the paper's on the planar arm).",
        "",
    ]
    for scenario in dict.fromkeys(r.scenario for r in runs):
        rows = [r for r in runs if r.scenario == scenario]
        controllers = list(dict.fromkeys(r.controller for r in rows))
        cells = {(r.fault.key, r.controller): r for r in rows}
        fault_list = list({r.fault.key: r.fault for r in rows}.values())
        nominal = [f for f in fault_list if f.family == NOMINAL]
        lines += [f"## {scenario}", ""]
        if scenario in factors:
            shown = ", ".join(f"{x:.3f}" for x in factors[scenario])
            lines += [f"Random per-link mass factors (seed {seed}): {shown}.", ""]
        header = "| fault | " + " | ".join(controllers) + " |"
        rule = "|---|" + "---|" * len(controllers)
        for family, title in FAMILIES.items():
            members = [f for f in fault_list if f.family == family]
            if not members:
                continue
            lines += [f"### {title}", "", header, rule]
            for fault in nominal + members:
                values = [_cell(c.metrics, c.dt) if (c := cells.get((fault.key, name))) else "" for name in controllers]
                lines.append(f"| {fault.level} | " + " | ".join(values) + " |")
            lines.append("")
        lines += [
            "### Effort: max applied torque [N m] / saturated steps",
            "",
            "Saturated steps: steps at which the simulator clipped the command; `c: n`: steps at which the "
            "controller clipped its own command to the limits it was told (PPC, whose adaptive observer stops "
            "integrating while clipped).",
            "",
            header,
            rule,
        ]
        for fault in fault_list:
            label = fault.level if fault.family == NOMINAL else f"{fault.family}: {fault.level}"
            values = [_effort_cell(c) if (c := cells.get((fault.key, name))) else "" for name in controllers]
            lines.append(f"| {label} | " + " | ".join(values) + " |")
        lines.append("")
    return "\n".join(lines)


def _mass_factors(scenario: RobustnessScenario, seed: int) -> list[float] | None:
    config = load_config(scenario.path)
    simulation = dataclasses.replace(config.simulation, plant_mass_perturbation=MASS_PERTURBATION, seed=seed)
    robot = build_robot(config)
    drawn = simulation.plant_mass_scales(robot.model.njoints - 1)
    return None if drawn is None else list(drawn)


def source_digest() -> str:
    """SHA-256 of the package's source files (``nsppc/**/*.py``, sorted by path): which code produced a summary."""
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]
    for file in sorted(package.rglob("*.py")):
        digest.update(file.relative_to(package).as_posix().encode() + b"\0" + file.read_bytes() + b"\0")
    return digest.hexdigest()


def run_robustness(
    out: Path,
    quick: bool = False,
    resume: bool = False,
    setpoints: int | None = None,
    scenarios: Sequence[RobustnessScenario] = SCENARIOS,
    families: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    seed: int = DEFAULT_SEED,
    jobs: int = 1,
) -> int:
    """Run every controller on every scenario under every fault, and write ``summary.json`` and ``summary.md``.

    Args:
        out: Output folder.
        quick: Visit only the first two set points of each scenario.
        resume: Skip runs whose log and metrics are already in ``out``.
        setpoints: Visit only this many set points (overrides ``quick``).
        scenarios: The scenarios.
        families: Run only these fault families (keys of :data:`FAMILIES`); the nominal run always runs.
        controllers: Run only these of the benchmark's labels (default: all of ``nsppc.bench.compare.labels``).
        seed: Seed of the noise and of the random mass factors (>= 0).
        jobs: Number of runs simulated at the same time, in separate processes (>= 1).

    Returns:
        The exit status: 0.

    Raises:
        ValueError: Unknown family, or ``jobs`` < 1.
    """
    if setpoints is None and quick:
        setpoints = 2
    if families is not None:
        unknown = sorted(set(families) - set(FAMILIES))
        if unknown:
            raise ValueError(f"unknown fault families {unknown}; choose from {sorted(FAMILIES)}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    out.mkdir(parents=True, exist_ok=True)
    digest = source_digest()  # of the code imported now (runs kept by --resume may come from older code)

    planned: list[tuple[RobustnessScenario, Fault, str, Path]] = []
    for scenario in scenarios:
        names = labels(load_config(scenario.path))
        if controllers is not None:
            names = tuple(name for name in names if name in controllers)
        for fault in faults(scenario, seed):
            if families is not None and fault.family != NOMINAL and fault.family not in families:
                continue
            for name in names:
                planned.append((scenario, fault, name, out / "runs" / scenario.name / fault.key / name))

    results: dict[Path, tuple[float, dict[str, Any]]] = {}
    todo: list[tuple[RobustnessScenario, Fault, str, Path, int | None]] = []
    for scenario, fault, name, folder in planned:
        if resume and _done(folder):
            dt = variant_config(scenario, fault, name, setpoints).simulation.dt
            results[folder] = (dt, json.loads((folder / "metrics.json").read_text()))
            print(f"  {scenario.name} / {fault.key} / {name}: done before, skipped (--resume)", file=sys.stderr)
        else:
            todo.append((scenario, fault, name, folder, setpoints))
    print(f"robustness: {len(todo)} runs to do, {len(results)} done before", file=sys.stderr, flush=True)
    if jobs == 1 or len(todo) <= 1:
        for task in todo:
            results[task[3]] = _run_one(task)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for task, result in zip(todo, pool.map(_run_one, todo), strict=True):
                results[task[3]] = result

    runs = [
        RobustnessRun(scenario.name, fault, name, folder, *results[folder], _controller_saturated(folder))
        for scenario, fault, name, folder in planned
    ]
    factors: dict[str, list[float]] = {}
    if families is None or "model" in families:
        for scenario in scenarios:
            drawn = _mass_factors(scenario, seed)
            if drawn is not None:
                factors[scenario.name] = drawn
    command = "nsppc bench --robustness" + (" --quick" if setpoints == 2 and quick else "")
    if setpoints is not None and not (quick and setpoints == 2):
        command += f" (first {setpoints} set point{'s' if setpoints != 1 else ''})"
    summary = {
        "seed": seed,
        "setpoints": setpoints,
        "source_sha256": digest,
        "scenarios": [s.name for s in scenarios],
        "mass_factors": factors,
        "runs": [
            {
                "scenario": r.scenario,
                "family": r.fault.family,
                "fault": r.fault.key,
                "level": r.fault.level,
                "controller": r.controller,
                "dt": r.dt,
                "controller_saturated_steps": r.controller_saturated,
                **r.metrics,
            }
            for r in runs
        ],
    }
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=2, allow_nan=False) + "\n").encode())
    markdown = _summary_markdown(runs, command, seed, setpoints, factors)
    atomic_write_bytes(out / "summary.md", markdown.encode())
    print(f"wrote {out / 'summary.md'} and {out / 'summary.json'} ({len(runs)} runs)", file=sys.stderr)
    return 0
