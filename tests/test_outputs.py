"""The run's files: the log saved in a thread, the figures in a forked process beside the replay; errors raised in
the parent, nothing left running."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from nsppc.config import load_config
from nsppc.errors import NsppcError
from nsppc.experiment import Scenario, build_scenario
from nsppc.metrics_series import task_errors
from nsppc.sim.simlog import SimLog
from nsppc.viz import figure_process
from nsppc.viz.errors import ReplayError
from nsppc.viz.figure_process import FigureProcess
from nsppc.viz.outputs import write_outputs
from nsppc.viz.plots import PLOT_FILES


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return build_scenario(load_config(ROOT / "configs/paper_planar_step.yaml"))


def hand_log(scenario: Scenario, steps: int = 400) -> SimLog:
    rng = np.random.default_rng(0)
    n = scenario.robot.nv
    q = scenario.q0 + np.cumsum(1e-3 * rng.standard_normal((steps, n)), axis=0)
    zeros = np.zeros((steps, n))
    return SimLog(
        t=0.01 * np.arange(steps),
        q=q,
        v=zeros,
        tau=rng.standard_normal((steps, n)),
        tau_cmd=zeros,
        tau_d=zeros,
        x=np.array([scenario.robot.task_position(qk) for qk in q]),
        saturated=np.zeros(steps, dtype=bool),
        diagnostics={"tau_hat": zeros + 1.0, "e": zeros},
        meta={"dt": 0.01, "controller": "hand"},
    )


def children() -> set[int]:
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2 :].split()
        if int(fields[1]) == os.getpid() and fields[0] != "Z":
            found.add(int(stat.parent.name))
    return found


def test_every_file_is_written_and_no_child_is_left(scenario: Scenario, tmp_path: Path) -> None:
    before = children()
    log = hand_log(scenario)
    errors = task_errors(scenario.robot, scenario.plan, log)
    files, timings = write_outputs(
        scenario, tmp_path / "out", log, errors, plots=True, html=True, fps=10.0, title="hand"
    )
    assert [p.name for p in files] == ["log.npz", *PLOT_FILES, "replay.html"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(p.name for p in files)
    np.testing.assert_array_equal(SimLog.load(tmp_path / "out" / "log.npz").q, log.q)
    assert "<title>hand" in (tmp_path / "out" / "replay.html").read_text(encoding="utf-8")
    assert set(timings) == {"save", "plots", "replay", "outputs"}
    assert children() == before


def test_a_failing_replay_is_raised_in_the_parent(scenario: Scenario, tmp_path: Path) -> None:
    before = children()
    log = hand_log(scenario, 50)
    q = log.q.copy()
    q[30] = np.nan
    broken = SimLog(**{**log.__dict__, "q": q})
    errors = task_errors(scenario.robot, scenario.plan, broken)
    with pytest.raises(ReplayError, match="not finite"):
        write_outputs(scenario, tmp_path, broken, errors, plots=False, html=True)
    assert not (tmp_path / "replay.html").exists()
    assert (tmp_path / "log.npz").exists()  # the log is saved all the same
    assert children() == before


def test_figures_drawn_in_the_forked_process_are_the_figures_drawn_here(scenario: Scenario, tmp_path: Path) -> None:
    before = children()
    log = hand_log(scenario)
    errors = task_errors(scenario.robot, scenario.plan, log)
    figures = FigureProcess.start(scenario)
    assert figures is not None  # Linux forks
    files, timings = write_outputs(
        scenario, tmp_path / "forked", log, errors, plots=True, html=False, title="hand", figures=figures
    )
    here, _ = write_outputs(scenario, tmp_path / "here", log, errors, plots=True, html=False, title="hand")
    assert [p.name for p in files] == [p.name for p in here] == ["log.npz", *PLOT_FILES]
    assert timings["plots"] > 0.0
    for name in PLOT_FILES:  # the same drawing, pixel for pixel
        assert (tmp_path / "forked" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()
    assert children() == before


def test_an_error_in_the_figure_process_is_raised_in_the_parent(scenario: Scenario, tmp_path: Path) -> None:
    before = children()
    log = hand_log(scenario, 50)
    figures = FigureProcess.start(scenario)
    assert figures is not None
    bad_errors = np.zeros((3, 1))  # neither the log's length nor the task's rows: NumPy refuses it in the child
    with pytest.raises(ValueError, match="could not broadcast"):
        write_outputs(scenario, tmp_path, log, bad_errors, plots=True, html=False, figures=figures)
    assert (tmp_path / "log.npz").exists()  # the log is saved all the same
    assert children() == before


def test_an_exception_that_does_not_pickle_still_reaches_the_parent(
    scenario: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class LocalError(Exception):  # defined in a function: pickle cannot find it by name
        pass

    def failing(*args: object) -> list[Path]:
        raise LocalError("the figure broke")

    monkeypatch.setattr(figure_process, "draw_figures", failing)  # the fork inherits it
    figures = FigureProcess.start(scenario)
    assert figures is not None
    log = hand_log(scenario, 50)
    figures.draw(tmp_path, log, task_errors(scenario.robot, scenario.plan, log), "t")
    with pytest.raises(NsppcError, match="drawing the figures failed: LocalError: the figure broke"):
        figures.result()


def test_a_figure_process_that_dies_is_one_clear_error(scenario: Scenario, tmp_path: Path) -> None:
    before = children()
    figures = FigureProcess.start(scenario)
    assert figures is not None
    figures._process.kill()  # what an out-of-memory kill does
    figures._process.join()
    log = hand_log(scenario, 50)
    errors = task_errors(scenario.robot, scenario.plan, log)
    with pytest.raises(NsppcError, match=r"ended without drawing them \(exit code -9\)"):
        write_outputs(scenario, tmp_path, log, errors, plots=True, html=False, figures=figures)
    assert children() == before


def test_a_figure_process_never_sent_a_log_ends_on_close(scenario: Scenario) -> None:
    before = children()
    figures = FigureProcess.start(scenario)
    assert figures is not None
    figures.close()
    figures.close()  # twice is fine
    assert children() == before


def test_a_figure_process_ends_when_its_parent_is_killed(tmp_path: Path) -> None:
    script = (
        "import os, signal, sys; sys.path.insert(0, sys.argv[1]); from test_outputs import *; "
        "from nsppc.config import load_config; from nsppc.experiment import build_scenario; "
        "s = build_scenario(load_config(ROOT / 'configs/paper_planar_step.yaml')); "
        "f = FigureProcess.start(s); print(f._process.pid, flush=True); os.kill(os.getpid(), signal.SIGKILL)"
    )
    result = subprocess.run(
        [sys.executable, "-c", script, str(ROOT / "tests")], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == -signal.SIGKILL
    child = int(result.stdout.split()[0])
    deadline = time.monotonic() + 20.0
    while Path(f"/proc/{child}").exists() and time.monotonic() < deadline:
        stat = Path(f"/proc/{child}/stat").read_text() if Path(f"/proc/{child}/stat").exists() else ""
        if stat and stat[stat.rindex(")") + 2] == "Z":
            break  # a zombie has ended; only its entry waits for a reaper
        time.sleep(0.1)
    stat_path = Path(f"/proc/{child}/stat")
    outlived = stat_path.exists() and stat_path.read_text().split(")")[-1].split()[0] != "Z"
    if outlived:
        os.kill(child, signal.SIGKILL)  # leave nothing running, then fail
    assert not outlived, "the figure process outlived its killed parent"
