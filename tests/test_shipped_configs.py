"""`nsppc run` on every shipped config (first set point only, to keep it short) completes and writes every file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from conftest import ROOT
from nsppc.cli import main

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_nsppc_run_writes_every_file(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = yaml.safe_load(path.read_text())
    if "urdf" in data["robot"]:
        data["robot"]["urdf"] = str((path.parent / data["robot"]["urdf"]).resolve())
    reference = data["reference"]
    if "circle" in reference:
        reference["circle"]["count"] = 1
    else:
        reference["setpoints"] = reference["setpoints"][:1]
    short = tmp_path / path.name
    short.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert main(["run", str(short), "--out", str(out)]) == 0, capsys.readouterr().err
    names = {p.name for p in out.iterdir()}
    expected = {"log.npz", "metrics.json", "replay.html", "phase.png", "errors.png", "hold_errors.png", "torques.png"}
    assert expected <= names, names
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["diverged"] is False and len(metrics["holds"]) == 1
    assert metrics["experiment"] == data["name"]
    if metrics["controller"] == "ppc":
        assert metrics["funnel_violations"] == 0
