"""The PPC-vs-baselines benchmark behind ``nsppc bench``.

Every controller runs every scenario (a shipped config); each run is judged by the same metrics and the same
funnel (the scenario's), see ``benchmarks/README.md``. Each finished run is kept on disk as it goes
(``runs/<scenario>/<controller>/log.npz`` and ``metrics.json``), so ``--resume`` skips the runs already done.
The summary (``summary.json``, ``summary.md``) and one comparison plot per scenario are written at the end.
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
from nsppc.bench.cells import cell as _cell
from nsppc.config import ControllerConfig, ExperimentConfig, ReferenceConfig, load_config
from nsppc.control.protocol import controller_type
from nsppc.experiment import build_scenario, run_experiment
from nsppc.sim.simlog import SimLog

#: The shipped configs (the checkout's ``configs/``, or the copy installed with the package).
CONFIGS = configs_dir()

#: The scenarios: (name, config file). Every controller of CONTROLLERS runs each of them.
SCENARIOS: tuple[tuple[str, str], ...] = (
    ("paper_planar_step", "paper_planar_step.yaml"),
    ("paper_planar_minjerk", "paper_planar_minjerk.yaml"),
    ("paper_planar_force", "paper_planar_force.yaml"),
    ("panda_torque", "panda_torque.yaml"),
    ("panda_push", "panda_push.yaml"),
    ("panda_pose", "panda_pose.yaml"),
    ("panda_realistic", "panda_realistic.yaml"),
)
CONTROLLERS: tuple[str, ...] = ("ppc", "pid_task", "pid_joint", "impedance")
#: Label of the extra PPC run with the scenario config's own gains (the paper's, for the planar scenarios); it
#: runs only where those differ from PPC's defaults.
PPC_CONFIG = "ppc_config"


def labels(config: ExperimentConfig) -> tuple[str, ...]:
    """The runs of a scenario: every controller at its defaults, plus PPC with the config's gains if they differ."""
    from nsppc.control.ppc import PPCParams

    params = config.controller.params
    if config.controller.type == "ppc" and dataclasses.replace(params, funnel=PPCParams().funnel) != PPCParams():
        return (*CONTROLLERS, PPC_CONFIG)
    return CONTROLLERS


@dataclass(frozen=True)
class BenchRun:
    """One finished run of the benchmark: its scenario, controller, folder and metrics (as written)."""

    scenario: str
    controller: str
    folder: Path
    metrics: dict[str, Any]


def scenario_config(path: Path, label: str, setpoints: int | None) -> ExperimentConfig:
    """The scenario's config run by ``label``: a controller type at its default gains, or :data:`PPC_CONFIG`.

    Every controller runs at its own documented defaults (none tuned to this scenario); :data:`PPC_CONFIG` keeps
    the config's PPC gains. The funnel is always the scenario's. With ``setpoints``, only that many of the first
    set points are visited.
    """
    config = load_config(path)
    if label != PPC_CONFIG:
        params = controller_type(label).params_type()
        config = dataclasses.replace(config, controller=ControllerConfig(label, params))
    if setpoints is not None:
        reference: ReferenceConfig = config.reference
        orientations = None if reference.orientations is None else reference.orientations[:setpoints]
        config = dataclasses.replace(
            config,
            reference=dataclasses.replace(reference, points=reference.points[:setpoints], orientations=orientations),
        )
    return dataclasses.replace(config, output=dataclasses.replace(config.output, plots=False, html=False))


def _run_one(scenario: str, controller: str, path: Path, folder: Path, setpoints: int | None, resume: bool) -> BenchRun:
    metrics_path, stamp = folder / "metrics.json", folder / "bench_run.json"
    wanted = {"setpoints": setpoints}  # what the run was: --resume keeps it only for the same benchmark
    if resume and metrics_path.is_file() and (folder / "log.npz").is_file():
        done = json.loads(stamp.read_text()) if stamp.is_file() else None
        if done == wanted:
            print(f"  {scenario} / {controller}: done before, skipped (--resume)", file=sys.stderr)
            return BenchRun(scenario, controller, folder, json.loads(metrics_path.read_text()))
        before = "an older version" if done is None else f"setpoints {done.get('setpoints')}"
        print(f"  {scenario} / {controller}: done before by {before}, run again (--resume)", file=sys.stderr)
    config = scenario_config(path, controller, setpoints)
    result = run_experiment(config, folder)
    atomic_write_bytes(stamp, (json.dumps(wanted) + "\n").encode())
    m = result.metrics
    print(
        f"  {scenario} / {controller}: peak hold error {_cell(m.peak_hold_error, 1e3)} mm, "
        f"funnel violations {m.funnel_violations}{', DIVERGED' if m.diverged else ''}",
        file=sys.stderr,
    )
    return BenchRun(scenario, controller, folder, json.loads(metrics_path.read_text()))


def _run_task(task: tuple[str, str, Path, Path, int | None, bool]) -> BenchRun:
    """:func:`_run_one` of one task tuple (what a Dask worker is handed)."""
    return _run_one(*task)


def _summary_row(run: BenchRun) -> dict[str, Any]:
    """A run's record in ``summary.json``: its metrics under its benchmark label.

    ``controller`` is the label (for example ``ppc_config``); the metrics' own controller type is kept as
    ``controller_type``.
    """
    metrics = {key: value for key, value in run.metrics.items() if key != "controller"}
    head = {"scenario": run.scenario, "controller": run.controller, "controller_type": run.metrics.get("controller")}
    return {**head, **metrics}


def _summary_markdown(runs: list[BenchRun], command: str) -> str:
    lines = [
        "# Benchmark: PPC against the baselines",
        "",
        f"Generated by `{command}`. Metrics are defined in `benchmarks/README.md`; "
        "every controller is judged by the scenario's funnel. `ratio` is the PPC peak hold error divided by the "
        "controller's (below 1: PPC holds tighter). Every controller runs at its own documented default gains; "
        f"`{PPC_CONFIG}` is PPC with the scenario config's gains (the paper's Kp, k1, Γ on the planar scenarios).",
        "",
    ]
    for scenario in dict.fromkeys(r.scenario for r in runs):
        rows = [r for r in runs if r.scenario == scenario]
        ppc = next((r for r in rows if r.controller == "ppc"), None)
        lines += [
            f"## {scenario}",
            "",
            "| controller | diverged | funnel violations | min margin | peak hold error [mm] | mean final hold error "
            "[mm] | max null deflection [rad] | max torque [N m] | ratio |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            m = r.metrics
            holds = m.get("holds", [])
            finals = [h["final_error"] for h in holds if h.get("final_error") is not None]
            deflections = [h["null_deflection"] for h in holds if h.get("null_deflection") is not None]
            ratio = None
            if ppc is not None and m.get("peak_hold_error"):
                ratio = ppc.metrics["peak_hold_error"] / m["peak_hold_error"]
            lines.append(
                f"| {r.controller} | {_cell(m['diverged'])} | {_cell(m['funnel_violations'])} | "
                f"{_cell(m.get('min_funnel_margin'))} | {_cell(m.get('peak_hold_error'), 1e3)} | "
                f"{_cell(sum(finals) / len(finals) if finals else None, 1e3)} | "
                f"{_cell(max(deflections) if deflections else None, digits=4)} | "
                f"{_cell(m.get('max_torque'), digits=1)} | "
                f"{_cell(ratio, digits=2)} |"
            )
        lines += ["", f"![{scenario}](plots/{scenario}.png)", ""]
    return "\n".join(lines) + "\n"


def run_benchmark(
    out: Path,
    quick: bool = False,
    resume: bool = False,
    setpoints: int | None = None,
    scenarios: tuple[tuple[str, str], ...] = SCENARIOS,
    jobs: int = 1,
    scheduler: str | None = None,
) -> int:
    """Run every controller on every scenario and write the summary.

    Args:
        out: Output folder.
        quick: Visit only the first two set points of each scenario.
        resume: Skip runs whose log and metrics are already in ``out``.
        setpoints: Visit only this many set points (overrides ``quick``).
        scenarios: The (name, config file in ``configs/``) pairs to run.
        jobs: Runs simulated at once: above 1, on a local Dask cluster of that many workers (the sweep engine,
            :mod:`nsppc.sweep.engine`); 1 runs them one by one in this process.
        scheduler: Address of an existing Dask scheduler to run on instead (its workers see the same files).

    Returns:
        The exit status: 0.
    """
    if setpoints is None and quick:
        setpoints = 2
    from nsppc.viz.plots import plot_comparison

    out.mkdir(parents=True, exist_ok=True)
    tasks = [
        (scenario, label, CONFIGS / file, out / "runs" / scenario / label, setpoints, resume)
        for scenario, file in scenarios
        for label in labels(load_config(CONFIGS / file))
    ]
    if scheduler is None and jobs == 1:
        runs = [_run_one(*task) for task in tasks]
    else:  # on the sweep engine's Dask cluster: a local one of `jobs` workers, or the one at `scheduler`
        from nsppc.sweep.engine import dask_client

        with dask_client(scheduler, None if scheduler is not None else jobs) as client:
            runs = client.gather(client.map(_run_task, tasks, pure=False, retries=2))
    for scenario, file in scenarios:
        path = CONFIGS / file
        logs = {}
        built = build_scenario(scenario_config(path, "ppc", setpoints))  # the plan and funnel are the same for all
        for r in runs:
            if r.scenario == scenario:
                logs[r.controller] = (built.robot, built.plan, SimLog.load(r.folder / "log.npz"))
        plot_comparison(logs, built.funnel, out / "plots" / f"{scenario}.png", title=scenario)
    command = "nsppc bench" + (f" (first {setpoints} set points of each scenario)" if setpoints is not None else "")
    summary = {
        "setpoints": setpoints,
        "runs": [_summary_row(r) for r in runs],
    }
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=2, allow_nan=False) + "\n").encode())
    atomic_write_bytes(out / "summary.md", _summary_markdown(runs, command).encode())
    print(f"wrote {out / 'summary.md'}, {out / 'summary.json'} and {len(scenarios)} plots", file=sys.stderr)
    return 0
