"""The observer comparison (nsppc bench --observers): its scenarios, its verdicts and its tables, from a tiny run."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from nsppc.bench import observers as bench_observers
from nsppc.bench.observers import OBSERVERS, observer_config, observer_scenarios, run_observers
from nsppc.bench.observers_table import CSV_COLUMNS, verdicts
from nsppc.cli import main
from nsppc.config import load_config
from nsppc.errors import ConfigError

CHECKOUT = Path(__file__).resolve().parents[1]


def test_the_scenarios_are_every_ppc_config_and_the_extra_arms() -> None:
    scenarios = observer_scenarios()
    configs = [load_config(p) for p in (CHECKOUT / "configs").glob("*.yaml")]
    shipped = {config.name for config in configs}
    ppc = {config.name for config in configs if config.controller.type == "ppc"}
    names = {s.name for s in scenarios if s.source == "configs"}
    assert names == ppc and "pid_planar" in shipped - names and "paper_planar_step" in names
    arms = {s.name for s in scenarios if s.source == "arms"}
    assert {"planar5_light", "xarm7_push", "slider_push"} <= arms


def test_only_the_observer_changes() -> None:
    scenario = next(s for s in observer_scenarios() if s.name == "paper_planar_step")
    base = observer_config(scenario, "adaptive", None)
    for observer in OBSERVERS:
        config = observer_config(scenario, observer, None)
        assert config.controller.params.observer == observer
        same = dataclasses.replace(config.controller.params, observer="adaptive")
        assert same == base.controller.params  # the paper's gains stay: only the observer differs
        assert config.disturbances == base.disturbances and config.funnel == base.funnel
    with pytest.raises(ConfigError, match=r"kalman.*paper_planar_step"):
        observer_config(scenario, "kalman", None)


def _row(scenario: str, observer: str, peak: float, violations: int = 0, diverged: bool = False) -> dict[str, Any]:
    return {
        "scenario": scenario,
        "source": "configs",
        "observer": observer,
        "diverged": diverged,
        "funnel_violations": violations,
        "min_funnel_margin": 0.5,
        "peak_hold_error": peak,
        "mean_final_hold_error": 0.0,
        "max_torque": 1.0,
        "max_null_deflection": 0.1,
        "holds": 1,
    }


def test_verdicts_rank_the_funnel_before_the_error_and_allow_one_percent() -> None:
    rows = [
        _row("a", "adaptive", 1.0e-3, violations=3),  # tightest, but leaves the funnel: not best, worse than none
        _row("a", "momentum", 2.0e-3),
        _row("a", "none", 1.99e-3),  # momentum is 0.5 % above: not worse
        _row("b", "adaptive", 5.0e-3),
        _row("b", "momentum", 0.4e-3),
        _row("b", "none", 2.6e-3),
    ]
    judged = verdicts(rows)
    assert judged["best"] == {"a": "none", "b": "momentum"}
    flags = {(r["scenario"], r["observer"]): r["worse_than_none"] for r in judged["runs"]}
    assert flags == {
        ("a", "adaptive"): True,
        ("a", "momentum"): False,
        ("a", "none"): None,
        ("b", "adaptive"): True,
        ("b", "momentum"): False,
        ("b", "none"): None,
    }
    totals = judged["totals"]
    assert totals["adaptive"]["worse_than_none_in"] == ["a", "b"] and totals["momentum"]["best_in"] == 1
    assert totals["adaptive"]["max_ratio_to_none"] == pytest.approx(5.0 / 2.6)


def test_a_tiny_run_writes_the_tables_and_momentum_beats_none_on_the_light_arm(tmp_path: Path) -> None:
    light = tuple(s for s in observer_scenarios() if s.name == "planar5_light")
    published = tmp_path / "OBSERVERS.md"
    assert run_observers(tmp_path / "out", setpoints=1, scenarios=light, publish=published) == 0
    summary = json.loads((tmp_path / "out" / "observers.json").read_text())
    runs = {r["observer"]: r for r in summary["runs"]}
    assert set(runs) == set(OBSERVERS) and all(r["holds"] == 1 and not r["diverged"] for r in runs.values())
    # a constant joint torque during the hold: the momentum observer removes it, no observer cannot
    assert runs["momentum"]["peak_hold_error"] < runs["none"]["peak_hold_error"]
    assert summary["best"]["planar5_light"] == min(runs.values(), key=lambda r: r["peak_hold_error"])["observer"]
    with (tmp_path / "out" / "observers.csv").open() as file:
        table = list(csv.DictReader(file))
    assert tuple(table[0]) == CSV_COLUMNS and len(table) == len(OBSERVERS)
    momentum = next(r for r in table if r["observer"] == "momentum")
    assert float(momentum["peak_hold_error_mm"]) == pytest.approx(runs["momentum"]["peak_hold_error"] * 1e3)
    text = (tmp_path / "out" / "observers.md").read_text()
    assert published.read_text() == text
    assert "nsppc bench --observers (first 1 set point of each scenario)" in text
    assert text.count("| planar5_light |") == 1 + len(OBSERVERS)  # the matrix row and one row per run


def test_the_command_line_dispatches_and_rejects_what_does_not_belong(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[dict[str, Any]] = []

    def fake(out: Path, quick: bool, jobs: int, scheduler: str | None, publish: Path | None) -> int:
        calls.append({"out": out, "quick": quick, "jobs": jobs, "publish": publish})
        return 0

    monkeypatch.setattr(bench_observers, "run_observers", fake)
    assert main(["bench", "--observers", "--quick", "--jobs", "2", "--out", str(tmp_path / "o")]) == 0
    assert calls == [{"out": tmp_path / "o", "quick": True, "jobs": 2, "publish": None}]  # --quick publishes nothing
    assert main(["bench", "--observers", "--out", str(tmp_path / "o")]) == 0
    assert calls[-1]["publish"] == CHECKOUT / "benchmarks" / "OBSERVERS.md"
    assert main(["bench", "--observers", "--resume", "--out", str(tmp_path / "o")]) == 1
    assert "--observers takes" in capsys.readouterr().err
