"""Throughput of ``nsppc sweep`` on this machine (issue 18): a 40-run sweep of the paper scenario.

Runs the same 40 experiments (``configs/paper_planar_step.yaml``, ``controller.k1`` × ``simulation.plant.mass_scale``,
8 × 5) three ways and prints a Markdown table for ``benchmarks/SWEEP.md``:

* a plain loop in this process over the task function (:func:`nsppc.sweep.task.run_task`: build, simulate,
  measure, the row), after one untimed run that loads the kernels;
* ``run_sweep`` on a local cluster of 1 worker, then of 2 workers (cluster start and stop, report included).

For each: the wall time, rollouts per minute over the whole command, and over the steady state (from the first
row to the last: ``(n - 1) / (t_last - t_first)``, which leaves out starting the cluster, each worker's imports
and kernel loading, and the report); the per-task overhead of the engine against the loop; the peak resident
memory per worker (``ru_maxrss`` of the worker process, from the rows).

Usage: ``.venv/bin/python benchmarks/sweep_timing.py [--duration SECONDS]`` (default: the scenario's own 30 s).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from nsppc.sweep import prepare, run_sweep
from nsppc.sweep.task import run_task

ROOT = Path(__file__).resolve().parents[1]
K1 = [4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0]
MASS = [0.8, 0.9, 1.0, 1.1, 1.2]


def write_spec(folder: Path, duration: float | None) -> Path:
    base = yaml.safe_load((ROOT / "configs" / "paper_planar_step.yaml").read_text())
    base["robot"]["urdf"] = str(ROOT / "urdf" / "planar3" / "planar3.urdf")
    if duration is not None:
        base["simulation"]["duration"] = duration
    (folder / "base.yaml").write_text(yaml.safe_dump(base))
    spec = folder / "sweep.yaml"
    spec.write_text(
        yaml.safe_dump({"base": "base.yaml", "grid": {"controller.k1": K1, "simulation.plant.mass_scale": MASS}})
    )
    return spec


def plain_loop(spec: Path) -> dict[str, Any]:
    load = os.getloadavg()[0]
    _, experiments = prepare(spec)
    run_task(experiments[0].id, experiments[0].config)  # load the kernels (untimed)
    start = time.perf_counter()
    stamps, rows = [], []
    for experiment in experiments:
        rows.append(run_task(experiment.id, experiment.config))
        stamps.append(time.perf_counter())
    wall = stamps[-1] - start
    n = len(experiments)
    return {
        "label": "plain loop",
        "n": n,
        "wall": wall,
        "steady": wall / n,
        "task": wall / n,
        "cpu": statistics.median(float(row["task_cpu_s"]) for row in rows),
        "rss": None,
        "load": load,
    }


def sweep(spec: Path, out: Path, workers: int) -> dict[str, Any]:
    stamps: list[float] = []
    load = os.getloadavg()[0]
    start = time.perf_counter()
    result = run_sweep(spec, out, workers=workers, on_row=lambda row: stamps.append(time.perf_counter()))
    wall = time.perf_counter() - start
    n = len(result.rows)
    assert all(row["status"] == "ok" for row in result.rows), [row["message"] for row in result.rows]
    steady = (stamps[-1] - stamps[0]) / (n - 1) * workers  # wall per task and worker [s]
    rss = max(float(row["worker_peak_rss_mb"]) for row in result.rows)
    task = statistics.median(float(row["task_wall_s"]) for row in result.rows)
    cpu = statistics.median(float(row["task_cpu_s"]) for row in result.rows)
    return {
        "label": f"sweep, {workers} worker{'s' if workers > 1 else ''}",
        "n": n,
        "wall": wall,
        "steady": steady,
        "rss": rss,
        "task": task,
        "cpu": cpu,
        "load": load,
        "workers": workers,
        "first_row": stamps[0] - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="simulated time per run [s] (default 30)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec = write_spec(folder, args.duration)
        loop = plain_loop(spec)
        one = sweep(spec, folder / "w1", 1)
        two = sweep(spec, folder / "w2", 2)
    print(
        "| how | runs | load before | wall [s] | rollouts/min (whole command) | rollouts/min (steady) | "
        "s per task and worker (steady) | s inside the task (median) | CPU s per task (median) | first row after [s] | "
        "peak RSS per worker [MB] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in (loop, one, two):
        workers = r.get("workers", 1)
        steady_rate = 60.0 * workers / r["steady"]
        first = f"{r['first_row']:.1f}" if "first_row" in r else "–"
        rss = f"{r['rss']:.0f}" if r["rss"] is not None else "–"
        print(
            f"| {r['label']} | {r['n']} | {r['load']:.1f} | {r['wall']:.1f} | {60.0 * r['n'] / r['wall']:.1f} | "
            f"{steady_rate:.1f} | "
            f"{r['steady']:.3f} | {r['task']:.3f} | {r['cpu']:.3f} | {first} | {rss} |"
        )
    print()
    print(f"scaling efficiency at 2 workers (whole command): {one['wall'] / (2 * two['wall']):.2f}")
    print(f"scaling efficiency at 2 workers (steady): {one['steady'] / two['steady']:.2f}")
    print(
        f"per-task overhead of the engine against the loop (steady, 1 worker): "
        f"{(one['steady'] - loop['steady']) * 1e3:.0f} ms"
    )
    print(f"engine time outside the task (steady − inside, 1 worker): {(one['steady'] - one['task']) * 1e3:.0f} ms")
    print(f"fixed cost of the 1-worker sweep (whole − steady × runs): {one['wall'] - one['steady'] * one['n']:.1f} s")


if __name__ == "__main__":
    main()
