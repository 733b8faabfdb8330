"""nsppc sweep without a cluster: the sweep file, key paths, expansion and ids, the table, the Pareto front, the
report's choices, and a bad key path that stops the command before any cluster starts."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
import yaml

from conftest import PLANAR_CONFIG, ROOT
from nsppc.cli import main
from nsppc.errors import ConfigError
from nsppc.sweep import SweepSpecError, load_spec, prepare
from nsppc.sweep import runner as sweep_runner
from nsppc.sweep.expand import experiment_id
from nsppc.sweep.keypath import parse_key_path, set_key
from nsppc.sweep.pareto import pareto_front
from nsppc.sweep.report import best_settings
from nsppc.sweep.table import ResultTable, build_schema
from nsppc.sweep.task import hold_columns, metric_scalars


def write_sweep(folder: Path, **spec: Any) -> Path:
    """A base config (the short planar experiment of conftest) and a sweep file over it; returns the sweep file."""
    base = copy.deepcopy(PLANAR_CONFIG)
    base["reference"] = {"setpoints": [[0.3, 2.1]], "move_time": 0.3, "hold_time": 0.3}
    (folder / "base.yaml").write_text(yaml.safe_dump(base))
    file = folder / "sweep.yaml"
    file.write_text(yaml.safe_dump({"base": "base.yaml", **spec}))
    return file


def test_key_paths_are_written_into_a_copy() -> None:
    torque = {"type": "joint_torque", "torque": [1, 2, 3]}
    data: dict[str, Any] = {"controller": {"type": "ppc"}, "disturbances": [torque]}
    assert parse_key_path("disturbances[0].torque") == ("disturbances", 0, "torque")
    new = set_key(data, "simulation.seed", 3)
    new = set_key(new, "disturbances[0].torque", [4, 5, 6])
    assert new["simulation"] == {"seed": 3} and new["disturbances"][0]["torque"] == [4, 5, 6]
    assert data["disturbances"][0]["torque"] == [1, 2, 3] and "simulation" not in data
    with pytest.raises(ConfigError, match=r"disturbances\[2\].*has 1 entries"):
        set_key(data, "disturbances[2].torque", [0, 0, 0])
    with pytest.raises(ConfigError, match="not a key path"):
        parse_key_path("controller..k1")


def test_a_grid_expands_to_every_combination_with_distinct_stable_ids(tmp_path: Path) -> None:
    file = write_sweep(
        tmp_path,
        grid={"controller.k1": [5, 10, 20], "simulation.plant.mass_scale": [0.9, 1.1]},
        controllers=["ppc", "pid_task"],
    )
    with pytest.raises(SweepSpecError, match=r"controller\.k1: unknown key.*\(with controller pid_task\)"):
        prepare(file)  # k1 is PPC's gain: the PID has none
    file = write_sweep(tmp_path, grid={"controller.null_frequency": [4.0, 8.0], "simulation.plant.mass_scale": [1, 2]})
    _, experiments = prepare(file)
    assert [e.values for e in experiments] == [
        {"controller.null_frequency": a, "simulation.plant.mass_scale": b} for a in (4.0, 8.0) for b in (1, 2)
    ]
    assert [e.config.simulation.plant.mass_scale for e in experiments] == [1.0, 2.0, 1.0, 2.0]
    assert len({e.id for e in experiments}) == 4
    assert [e.id for e in prepare(file)[1]] == [e.id for e in experiments]
    data = {"controller": {"type": "ppc"}}
    assert experiment_id(data, "0.1.0") != experiment_id(data, "0.1.1")


def test_random_draws_follow_the_seed_and_stay_in_their_range(tmp_path: Path) -> None:
    spec = {
        "grid": {"controller.k1": [5, 10]},
        "random": {"funnel.decay": {"uniform": [1.0, 3.0]}, "controller.observer": {"choice": ["adaptive", "none"]}},
        "samples": 3,
        "seed": 7,
    }
    first = prepare(write_sweep(tmp_path, **spec))[1]
    assert len(first) == 6
    assert all(1.0 <= e.config.funnel.decay <= 3.0 for e in first)
    assert {e.values["controller.observer"] for e in first} <= {"adaptive", "none"}
    assert [e.values for e in prepare(write_sweep(tmp_path, **spec))[1]] == [e.values for e in first]
    other = prepare(write_sweep(tmp_path, **{**spec, "seed": 8}))[1]
    assert [e.values for e in other] != [e.values for e in first]


def test_every_bad_key_path_and_value_is_one_line_with_the_loaders_hint(tmp_path: Path) -> None:
    file = write_sweep(
        tmp_path,
        grid={"controller.k11": [5], "simulation.plant.mass_scale": [-1.0, 1.0]},
        random={"funnel.decay": {"uniform": [3.0, 1.0]}},
        samples=2,
        controllers=["ppc", "pid_tsk"],
        extra=1,
    )
    with pytest.raises(SweepSpecError) as structural:
        load_spec(file)
    assert [line.split(":")[0] for line in structural.value.lines] == ["extra", "random.funnel.decay.uniform"]
    file = write_sweep(tmp_path, grid={"controller.k11": [5], "simulation.plant.mass_scale": [-1.0, 1.0]})
    with pytest.raises(SweepSpecError) as bad:
        prepare(file)
    assert bad.value.lines[0].startswith("controller.k11: unknown key (did you mean 'k1'?)")
    assert bad.value.lines[1] == "simulation.plant.mass_scale: must be > 0 [-], got -1.0"
    assert len(bad.value.lines) == 2


def test_sweep_and_base_files_are_read_as_yaml_1_2_with_unique_keys(tmp_path: Path) -> None:
    write_sweep(tmp_path)
    base = tmp_path / "base.yaml"
    base.write_text(base.read_text() + "simulation:\n  dt: 1e-3\n")  # YAML 1.1 (PyYAML) reads 1e-3 as a string
    file = tmp_path / "sweep.yaml"
    file.write_text("base: base.yaml\ngrid:\n  simulation.physics_dt: [1e-4, 2.5e-4]\n")
    spec, experiments = prepare(file)
    assert spec.grid == {"simulation.physics_dt": (1e-4, 2.5e-4)}
    assert [e.config.simulation.physics_dt for e in experiments] == [1e-4, 2.5e-4]
    assert all(e.config.simulation.dt == 1e-3 for e in experiments)
    file.write_text("base: base.yaml\nseed: 1\ngrid:\n  controller.k1: [5, 10]\nseed: 2\n")
    with pytest.raises(SweepSpecError, match=r"sweep\.yaml: duplicate key 'seed' at line 5 \(first at line 2\)"):
        load_spec(file)
    file.write_text("base: base.yaml\ngrid:\n  controller.k1: [5, 10]\n")
    base.write_text(base.read_text() + "simulation:\n  seed: 3\n")
    with pytest.raises(SweepSpecError, match=r"base\.yaml: duplicate key 'simulation'"):
        load_spec(file)


def test_the_cli_stops_on_a_bad_key_before_any_cluster_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_cluster(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_runner, "dask_client", no_cluster)
    file = write_sweep(tmp_path, grid={"controler.k1": [5, 10]})
    assert main(["sweep", str(file), "--out", str(tmp_path / "out")]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [lines[0]] and lines[0].startswith("nsppc: error: controler: unknown key")
    assert "did you mean 'controller'?" in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_base_config_that_cannot_be_built_stops_the_cli_before_any_cluster_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_cluster(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep_runner, "dask_client", no_cluster)
    file = write_sweep(tmp_path, grid={"controller.k1": [5, 10]})
    base = yaml.safe_load((tmp_path / "base.yaml").read_text())
    base["robot"]["q_guess"] = [0.5, 1.3]  # 2 values for 3 joints: only the built robot can tell
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    assert main(["sweep", str(file), "--out", str(tmp_path / "out")]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nsppc: error: experiment ")
    assert lines[0].endswith("(ppc, controller.k1 = 5): robot.q_guess: expected 3 values for planar3, got 2")
    assert not (tmp_path / "out").exists()  # the folder it had made is removed


def test_the_table_keeps_rows_across_flushes_and_loads_them_back(tmp_path: Path) -> None:
    path = tmp_path / "results.parquet"
    schema = build_schema({"controller.k1": [5, 10], "disturbances[0].torque": [[1, 2, 3]]})
    assert schema.field("controller.k1").type == "int64" and schema.field("disturbances[0].torque").type == "string"
    table = ResultTable(path, schema, flush_interval=0.0)
    table.add({"id": "b", "index": 1, "status": "ok", "controller.k1": 10, "funnel_violations": 0})
    table.add({"id": "a", "index": 0, "status": "error", "message": "boom"})
    assert pq.read_table(path).column("id").to_pylist() == ["a", "b"]
    again = ResultTable(path, schema)
    assert again.load() == {"b"}  # the ids that are done: a failed row is run again by --resume
    assert again.rows[1]["controller.k1"] == 10 and again.rows[0]["message"] == "boom"  # but kept until then


def test_metric_scalars_and_the_hold_summary() -> None:
    holds = [
        {"rms_error": 0.002, "final_error": 0.001, "null_deflection": 0.1, "settle_time": 0.5, "observer_error": None},
        {"rms_error": 0.004, "final_error": 0.003, "null_deflection": 0.3, "settle_time": None, "observer_error": None},
    ]
    row = hold_columns(holds)
    assert row["peak_hold_rms_error"] == 0.004 and row["mean_hold_rms_error"] == pytest.approx(0.003)
    assert row["peak_settle_time"] == 0.5 and row["unsettled_holds"] == 1 and row["peak_observer_error"] is None
    assert metric_scalars({"steps": 3, "holds": holds, "diverged": False}) == {"steps": 3, "diverged": False}


def test_pareto_front_and_best_settings() -> None:
    points = [(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (4.0, 1.0), (2.0, 4.0)]
    assert pareto_front(points) == [0, 1, 3]
    rows = [
        {"id": "a", "status": "ok", "funnel_violations": 3, "peak_hold_error": 0.001, "max_torque": 5.0},
        {"id": "b", "status": "ok", "funnel_violations": 0, "peak_hold_error": 0.002, "max_torque": 9.0},
        {"id": "c", "status": "ok", "funnel_violations": 0, "peak_hold_error": 0.003, "max_torque": 7.0},
        {"id": "d", "status": "diverged", "funnel_violations": 0, "peak_hold_error": 0.0, "max_torque": 1.0},
    ]
    best = best_settings(rows)
    assert best["peak_hold_error"]["id"] == "b" and best["max_torque"]["id"] == "c"


@pytest.mark.parametrize("file", sorted((ROOT / "configs" / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_shipped_sweep_files_expand(file: Path) -> None:
    spec, experiments = prepare(file)
    assert experiments and len({e.id for e in experiments}) == len(experiments)
    assert all(set(e.values) == set(spec.keys) for e in experiments)
