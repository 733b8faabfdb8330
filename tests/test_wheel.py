"""Installed from a wheel (``pip install .``, not editable), the commands find the shipped configs and URDFs.

The wheel is built from a copy of the checkout (so that the build leaves nothing in the repository), installed
with ``pip install --target`` and imported from a temporary folder with ``PYTHONPATH`` pointing at it, which comes
before the editable install. It only locates and loads the files the benchmarks need: it runs no benchmark.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from conftest import ROOT

_CHECK = """
import sys
from pathlib import Path
import nsppc
from nsppc.assets import configs_dir, urdf_dir
from nsppc.bench import compare, engine_timing, force_timing, robustness_scenarios
from nsppc.config import load_config

target = Path(sys.argv[1]).resolve()
assert Path(nsppc.__file__).resolve().is_relative_to(target), nsppc.__file__
assert configs_dir().is_relative_to(target), configs_dir()
assert (urdf_dir() / "planar3" / "planar3.urdf").is_file(), urdf_dir()
paths = [compare.CONFIGS / file for _, file in compare.SCENARIOS]
paths += [s.path for s in robustness_scenarios.SCENARIOS + robustness_scenarios.EXTRA_SCENARIOS]
names = force_timing.FORCE_SCENARIOS + engine_timing.ENGINE_SCENARIOS + ("paper_planar_step",)
paths += [configs_dir() / f"{name}.yaml" for name in names]
for path in paths:
    assert path.is_relative_to(target), path
    load_config(path)
planar = load_config(configs_dir() / "paper_planar_step.yaml")
from nsppc.assets import shipped
for name in ("paper_planar_step", "paper_planar_step.yaml", "configs/paper_planar_step.yaml"):
    assert shipped(name) == configs_dir() / "paper_planar_step.yaml", (name, shipped(name))  # issue 27, item 3
assert shipped("configs/sweeps/paper_gains.yaml", sweeps=True) == configs_dir() / "sweeps" / "paper_gains.yaml"
print("ok", planar.robot.urdf)
"""


def _copy_checkout(destination: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, destination / name)
    for name in ("src", "configs", "urdf"):
        shutil.copytree(ROOT / name, destination / name, ignore=ignore)


def _files(folder: Path) -> set[str]:
    return {
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"
    }


def test_wheel_ships_the_configs_and_urdfs_the_commands_need(tmp_path: Path) -> None:
    source = tmp_path / "source"
    source.mkdir()
    _copy_checkout(source)
    wheels = tmp_path / "wheels"
    # Build isolation: the build needs setuptools>=77 (pyproject.toml), newer than a virtualenv's own.
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(source)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    (wheel,) = wheels.glob("nsppc-*.whl")

    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"nsppc/{name}" for name in _files(ROOT / "src" / "nsppc")}
    expected |= {f"nsppc/_assets/configs/{name}" for name in _files(ROOT / "configs")}
    expected |= {f"nsppc/_assets/urdf/{name}" for name in _files(ROOT / "urdf")}
    assert sorted(expected - names) == []

    target = tmp_path / "target"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target), str(wheel)],
        check=True,
        timeout=300,
        capture_output=True,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    environment = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-c", _CHECK, str(target)],
        cwd=elsewhere,
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    urdf = Path(result.stdout.split()[-1])
    assert urdf.is_relative_to(target.resolve()) and urdf.name == "planar3.urdf"
