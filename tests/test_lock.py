"""The locks (``requirements/*.txt``) against pyproject.toml, and ``scripts/setup.sh`` installing exactly them.

The locks are read from ``NSPPC_LOCKS`` when it is set (``scripts/upgrade.sh`` checks its candidate locks so),
else from ``requirements/``. The dependency graph is read from the installed distributions' own metadata.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path
from types import ModuleType

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement

from conftest import ROOT

LOCKS = Path(os.environ.get("NSPPC_LOCKS", ROOT / "requirements"))
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _locks_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("locks", ROOT / "scripts" / "locks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


locks = _locks_module()


def _requirements(lines: list[str]) -> list[Requirement]:
    return [Requirement(line) for line in lines]


def _installer() -> list[Requirement]:
    text = (ROOT / "requirements" / "installer.in").read_text()
    return _requirements([line for line in text.splitlines() if line.strip() and not line.startswith("#")])


MAIN_ROOTS = _requirements(PYPROJECT["project"]["dependencies"]) + _installer()
TEST_ROOTS = MAIN_ROOTS + _requirements(PYPROJECT["project"]["optional-dependencies"]["test"])


def _closure(roots: list[Requirement]) -> set[str]:
    """Every distribution that ``roots`` need, through the installed distributions' requirements and extras."""
    seen: set[str] = set()
    todo = [(requirement, frozenset(requirement.extras)) for requirement in roots]
    done: set[tuple[str, frozenset[str]]] = set()
    while todo:
        requirement, extras = todo.pop()
        name = locks.canonical(requirement.name)
        if (name, extras) in done:
            continue
        done.add((name, extras))
        seen.add(name)
        for text in metadata.requires(requirement.name) or []:
            needed = Requirement(text)
            wanted = [""] + sorted(extras)
            if needed.marker is None or any(
                needed.marker.evaluate({**default_environment(), "extra": extra}) for extra in wanted
            ):
                todo.append((needed, frozenset(needed.extras)))
    return seen


@pytest.mark.parametrize(("lock", "roots"), [("main", MAIN_ROOTS), ("test", TEST_ROOTS)])
def test_every_declared_dependency_is_locked_within_its_range(lock: str, roots: list[Requirement]) -> None:
    pins = locks.pins(LOCKS / f"{lock}.txt")
    for requirement in roots:
        name = locks.canonical(requirement.name)
        assert name in pins, f"{requirement} is declared but not in {lock}.txt"
        assert requirement.specifier.contains(pins[name], prereleases=True), f"{lock}.txt: {name}=={pins[name]}"


@pytest.mark.parametrize(("lock", "roots"), [("main", MAIN_ROOTS), ("test", TEST_ROOTS)])
def test_nothing_is_locked_that_nothing_needs(lock: str, roots: list[Requirement]) -> None:
    assert set(locks.pins(LOCKS / f"{lock}.txt")) == _closure(roots)


def test_the_main_lock_pins_the_test_locks_versions_less_the_test_tools() -> None:
    main, test = locks.pins(LOCKS / "main.txt"), locks.pins(LOCKS / "test.txt")
    assert main == {name: version for name, version in test.items() if name in main}
    assert set(test) - set(main) == _closure(TEST_ROOTS) - _closure(MAIN_ROOTS)


def test_every_pin_carries_hashes() -> None:
    for lock in ("main", "test", "upgrade"):
        text = (LOCKS / f"{lock}.txt").read_text()
        for block in re.split(r"\n(?=\S)", text):
            if "==" in block.split("\n", 1)[0]:
                assert "--hash=sha256:" in block, f"{lock}.txt: {block.splitlines()[0]}"


def test_the_installer_builds_nsppc_with_the_build_system_it_declares() -> None:
    build = {locks.canonical(r.name): r.specifier for r in _requirements(PYPROJECT["build-system"]["requires"])}
    installer = {locks.canonical(r.name): r.specifier for r in _installer()}
    assert build == {name: installer[name] for name in build}


def test_pip_check_is_clean_here() -> None:
    result = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_lock_diff_names_each_changed_package() -> None:
    old = {"numpy": "2.4.5", "mypy": "2.4.1", "gone": "1.0"}
    new = {"numpy": "2.4.6", "mypy": "2.4.1", "added": "0.1"}
    assert locks.changes(old, new) == ["added - -> 0.1", "gone 1.0 -> -", "numpy 2.4.5 -> 2.4.6"]
    assert locks.changes(old, old) == []


def _setup(venv: Path, *args: str, root: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NSPPC_VENV": str(venv), "NSPPC_LOCKS": str(LOCKS), "PYTHON": sys._base_executable}
    return subprocess.run(
        ["bash", str(root / "scripts" / "setup.sh"), *args], capture_output=True, text=True, timeout=1200, env=env
    )


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder`` with its size and modification time [ns]."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


@pytest.fixture(scope="module")
def fresh_main(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An environment that ``scripts/setup.sh main`` made in an empty folder (from the pip cache or the index)."""
    venv = tmp_path_factory.mktemp("fresh") / "venv"
    result = _setup(venv, "main")
    assert result.returncode == 0, result.stdout + result.stderr
    return venv


def _installed(venv: Path) -> dict[str, str]:
    listed = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "list", "--format", "freeze", "--exclude", "nsppc"],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout
    return {locks.canonical(name): version for name, version in (line.split("==") for line in listed.split())}


def test_a_fresh_setup_installs_exactly_the_lock_and_a_second_call_does_nothing(fresh_main: Path) -> None:
    assert _installed(fresh_main) == locks.pins(LOCKS / "main.txt")
    assert subprocess.run([str(fresh_main / "bin" / "nsppc"), "info"], capture_output=True, timeout=300).returncode == 0
    before = _files(fresh_main)
    second = _setup(fresh_main, "main")
    assert second.returncode == 0, second.stderr
    assert second.stdout.startswith("environment up to date")
    assert _files(fresh_main) == before


def test_setup_removes_what_the_lock_does_not_name(fresh_main: Path) -> None:
    # A distribution the lock does not name (as an upgrade that drops a package leaves one behind), and the stamp
    # removed as a changed lock would make it stale: the next set-up takes the distribution out.
    site = next((fresh_main / "lib").glob("python3.*/site-packages"))
    (site / "stray_module.py").write_text("")
    info = site / "stray_package-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: stray-package\nVersion: 1.0\n")
    (info / "RECORD").write_text("stray_module.py,,\nstray_package-1.0.dist-info/METADATA,,\n"
                                 "stray_package-1.0.dist-info/RECORD,,\n")
    (fresh_main / ".nsppc-lock").unlink()
    again = _setup(fresh_main, "main")
    assert again.returncode == 0, again.stderr
    assert "removing what main.txt does not name: stray-package" in again.stdout
    assert not (site / "stray_module.py").exists() and not info.exists()
    assert _installed(fresh_main) == locks.pins(LOCKS / "main.txt")


def test_an_unsupported_interpreter_is_named_in_one_line_before_anything_is_created(tmp_path: Path) -> None:
    root = tmp_path / "checkout"
    (root / "scripts").mkdir(parents=True)
    shutil.copy(ROOT / "scripts" / "setup.sh", root / "scripts")
    text = (ROOT / "pyproject.toml").read_text()
    (root / "pyproject.toml").write_text(re.sub(r'requires-python = "[^"]+"', 'requires-python = ">=3.11,<3.11"', text))
    result = _setup(tmp_path / "venv", root=root)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs Python >=3.11,<3.11" in lines[0] and "install Python 3.11" in lines[0]
    assert not (tmp_path / "venv").exists()
