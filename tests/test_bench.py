"""The benchmark: every controller on every scenario (first set point of each), PPC inside its funnel and
holding tighter than every baseline; runs are kept on disk and skipped with --resume."""

from __future__ import annotations

import json
from pathlib import Path

from nsppc.bench.compare import CONTROLLERS, SCENARIOS, run_benchmark


def test_ppc_keeps_the_funnel_and_beats_every_baseline(tmp_path: Path) -> None:
    assert run_benchmark(tmp_path, setpoints=1) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    runs = summary["runs"]
    assert {(r["scenario"], r["controller"]) for r in runs} >= {(s, c) for s, _ in SCENARIOS for c in CONTROLLERS}
    for scenario, _ in SCENARIOS:
        rows = {r["controller"]: r for r in runs if r["scenario"] == scenario}
        ppc = rows["ppc"]
        assert not ppc["diverged"] and ppc["funnel_violations"] == 0, scenario
        for baseline in ("pid_task", "pid_joint", "impedance"):
            assert ppc["peak_hold_error"] < rows[baseline]["peak_hold_error"], (scenario, baseline)
        assert (tmp_path / "plots" / f"{scenario}.png").stat().st_size > 10_000
    text = (tmp_path / "summary.md").read_text()
    assert text.count("| ppc |") == len(SCENARIOS) and "ratio" in text

    # --resume: nothing is run again, the summary is rebuilt from the runs on disk
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("runs/*/*/metrics.json")}
    assert len(stamps) == len(runs)
    assert run_benchmark(tmp_path, setpoints=1, resume=True) == 0
    assert all(p.stat().st_mtime_ns == stamp for p, stamp in stamps.items())
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == runs


def test_labels_survive_in_the_summary_and_resume_reruns_another_benchmarks_runs(tmp_path: Path) -> None:
    planar = (("paper_planar_step", "paper_planar_step.yaml"),)  # its paper gains add the ppc_config run
    assert run_benchmark(tmp_path, setpoints=1, scenarios=planar) == 0
    runs = json.loads((tmp_path / "summary.json").read_text())["runs"]
    names = [r["controller"] for r in runs]
    assert sorted(names) == sorted({*CONTROLLERS, "ppc_config"}) and len(set(names)) == len(names)
    assert {r["controller"]: r["controller_type"] for r in runs}["ppc_config"] == "ppc"
    # a full (here: two set point) benchmark resumed in this folder runs everything again ...
    assert run_benchmark(tmp_path, setpoints=2, scenarios=planar, resume=True) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["setpoints"] == 2 and all(len(r["holds"]) == 2 for r in summary["runs"])
    # ... and resumed once more with the same set points, nothing
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("runs/*/*/metrics.json")}
    assert run_benchmark(tmp_path, setpoints=2, scenarios=planar, resume=True) == 0
    assert all(p.stat().st_mtime_ns == stamp for p, stamp in stamps.items())
