"""Figures: every file is written atomically as a valid PNG, for full, diverged and empty logs and every task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import PANDA_READY
from nsppc import FunnelSpec, Robot, Setpoints
from nsppc.control.reference import SetpointPlan
from nsppc.sim.simlog import SimLog
from nsppc.viz.plots import PLOT_FILES, plot_comparison, plot_run

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DT = 0.01


def make_log(
    robot: Robot, plan: SetpointPlan, steps: int, *, tau_hat: bool, diverged: str | None = None, seed: int = 0
) -> SimLog:
    """A log that drifts from the start towards each set point's IK solution, with a little null motion."""
    rng = np.random.default_rng(seed)
    n = robot.nv
    t = DT * np.arange(steps, dtype=float)
    q = np.empty((steps, robot.nq))
    guess = PANDA_READY.copy() if robot.nv == 7 else np.array([0.4, 0.7, 0.5])
    current = guess.copy()
    for k, tk in enumerate(t):
        target = plan.sample(float(tk))
        goal = robot.solve_ik(target.position, current, target.rotation)
        current = current + 0.2 * (goal - current) + 1e-4 * rng.standard_normal(n)
        q[k] = current
    tau_d = np.tile(rng.standard_normal(n), (steps, 1))
    diagnostics = {"tau_hat": tau_d + 0.1 * rng.standard_normal((steps, n))} if tau_hat else {}
    tau = rng.standard_normal((steps, n))
    return SimLog(
        t=t,
        q=q,
        v=np.zeros((steps, n)),
        tau=tau,
        tau_cmd=tau,
        tau_d=tau_d,
        x=np.array([robot.task_position(qk) for qk in q]).reshape(steps, len(robot.task_position(guess))),
        saturated=rng.random(steps) < 0.05,
        diagnostics=diagnostics,
        meta={"dt": DT},
        diverged=diverged,
    )


def planar_plan(robot: Robot) -> SetpointPlan:
    x0 = robot.task_position(np.array([0.4, 0.7, 0.5]))
    points = [x0 + [0.1, -0.05], x0 + [-0.05, 0.1], x0]
    return Setpoints(points, move_time=0.2, hold_time=0.2).plan(0.0, x0, None)


def check_pngs(out: Path, expected: list[str], paths: list[Path]) -> None:
    assert [p.name for p in paths] == expected
    assert sorted(p.name for p in out.iterdir()) == sorted(expected)  # nothing else: no temporary files
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE), path
        assert len(data) > 5000, path


def test_plot_run_writes_every_figure(planar: Robot, tmp_path: Path) -> None:
    plan = planar_plan(planar)
    log = make_log(planar, plan, 120, tau_hat=True)
    out = tmp_path / "figures" / "run"  # created if missing
    paths = plot_run(planar, plan, log, FunnelSpec(), out, title="hand-made")
    check_pngs(out, list(PLOT_FILES), paths)
    again = plot_run(planar, plan, log, FunnelSpec(), out)  # overwriting leaves no temporary file either
    check_pngs(out, list(PLOT_FILES), again)


def test_plot_run_without_an_observer_skips_its_figure(planar: Robot, tmp_path: Path) -> None:
    plan = planar_plan(planar)
    paths = plot_run(planar, plan, make_log(planar, plan, 120, tau_hat=False), FunnelSpec(), tmp_path)
    check_pngs(tmp_path, [name for name in PLOT_FILES if name != "observer.png"], paths)


@pytest.mark.parametrize("steps", [50, 1, 0])
def test_plot_run_handles_diverged_and_empty_logs(planar: Robot, tmp_path: Path, steps: int) -> None:
    plan = planar_plan(planar)
    log = make_log(planar, plan, steps, tau_hat=True, diverged="v not finite at t=0.5 s")
    paths = plot_run(planar, plan, log, FunnelSpec(), tmp_path, title="diverged")
    check_pngs(tmp_path, list(PLOT_FILES), paths)


def test_plot_run_handles_the_pose_task(panda_pose: Robot, tmp_path: Path) -> None:
    x0, R0 = panda_pose.ee_pose(PANDA_READY)
    reference = Setpoints([x0 + [0.03, 0.0, -0.02]], move_time=0.1, hold_time=0.1, orientations=[[3.0, 0.1, 0.0]])
    plan = reference.plan(0.0, x0, R0)
    log = make_log(panda_pose, plan, 20, tau_hat=True)
    paths = plot_run(panda_pose, plan, log, FunnelSpec(rho_inf=0.01), tmp_path)
    check_pngs(tmp_path, list(PLOT_FILES), paths)


def test_plot_comparison_writes_one_png(planar: Robot, tmp_path: Path) -> None:
    plan = planar_plan(planar)
    runs = {
        "ppc": (planar, plan, make_log(planar, plan, 120, tau_hat=True, seed=1)),
        "baseline": (planar, plan, make_log(planar, plan, 120, tau_hat=False, seed=2)),
        "diverged": (planar, plan, make_log(planar, plan, 50, tau_hat=False, diverged="tau not finite", seed=3)),
    }
    out = tmp_path / "cmp" / "holds.png"
    path = plot_comparison(runs, FunnelSpec(), out, title="comparison")
    assert path == out
    check_pngs(out.parent, ["holds.png"], [path])


def test_plot_run_draws_the_errors_it_is_given(planar: Robot, tmp_path: Path) -> None:
    from nsppc.metrics_series import task_errors

    plan = planar_plan(planar)
    log = make_log(planar, plan, 120, tau_hat=False)
    errors = task_errors(planar, plan, log)
    plot_run(planar, plan, log, FunnelSpec(), tmp_path / "own")
    plot_run(planar, plan, log, FunnelSpec(), tmp_path / "given", errors=errors)
    plot_run(planar, plan, log, FunnelSpec(), tmp_path / "shifted", errors=errors + 0.01)
    own, given, shifted = ((tmp_path / d / "errors.png").read_bytes() for d in ("own", "given", "shifted"))
    assert own == given
    assert shifted != own


def test_many_holds_are_drawn_as_the_twelve_largest(planar: Robot, tmp_path: Path) -> None:
    from PIL import Image

    x0 = planar.task_position(np.array([0.4, 0.7, 0.5]))
    points = [x0 + [0.02 * np.cos(a), 0.02 * np.sin(a)] for a in np.linspace(0.0, 6.0, 20)]
    plan = Setpoints(points, move_time=0.05, hold_time=0.05).plan(0.0, x0, None)
    log = make_log(planar, plan, 200, tau_hat=False)
    paths = plot_run(planar, plan, log, FunnelSpec(), tmp_path)
    check_pngs(tmp_path, [name for name in PLOT_FILES if name != "observer.png"], paths)
    width, _ = Image.open(tmp_path / "hold_errors.png").size
    assert width == round((1.0 + 2.6 * 12) * 110)


def test_holds_and_set_points_are_numbered_from_0_as_in_metrics(
    planar: Robot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.text import Text

    from nsppc.viz import plots

    texts: set[str] = set()
    save = plots._save

    def keep_texts(fig: object, path: Path) -> Path:
        texts.update(t.get_text() for t in fig.findobj(Text))  # type: ignore[attr-defined]
        return save(fig, path)  # type: ignore[arg-type]

    monkeypatch.setattr(plots, "_save", keep_texts)
    plan = planar_plan(planar)
    log = make_log(planar, plan, 120, tau_hat=True)
    plot_run(planar, plan, log, FunnelSpec(), tmp_path)
    plot_comparison({"ppc": (planar, plan, log)}, FunnelSpec(), tmp_path / "cmp.png", title="c")
    holds = {t.split(" (")[0] for t in texts if t.startswith("hold ")}
    assert holds == {"hold 0", "hold 1", "hold 2"}, sorted(texts)
    assert {"0", "1", "2"} <= texts and "3" not in texts  # the set points' labels on the path


def test_a_prismatic_joint_effort_is_labelled_in_newtons(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from matplotlib.text import Text

    from nsppc.viz import plots

    robot = Robot.from_example("panda", task="xyz", locked_joints=[])  # the two fingers are prismatic
    q = np.append(PANDA_READY, [0.02, 0.02])
    steps, n = 20, robot.nv
    qs = q + np.outer(np.linspace(0.0, 0.05, steps), np.ones(n))  # a small move, so that every axis has a range
    x = np.array([robot.task_position(qk) for qk in qs])
    zeros = np.zeros((steps, n))
    log = SimLog(
        t=DT * np.arange(steps, dtype=float), q=qs, v=zeros, tau=zeros, tau_cmd=zeros,
        tau_d=zeros, x=x, saturated=np.zeros(steps, dtype=bool), diagnostics={}, meta={"dt": DT}, diverged=None,
    )  # fmt: skip
    plan = Setpoints([x[-1]], move_time=0.05, hold_time=0.1).plan(0.0, x[0], None)
    texts: set[str] = set()
    save = plots._save

    def keep_texts(fig: object, path: Path) -> Path:
        texts.update(t.get_text() for t in fig.findobj(Text))  # type: ignore[attr-defined]
        return save(fig, path)  # type: ignore[arg-type]

    monkeypatch.setattr(plots, "_save", keep_texts)
    plot_run(robot, plan, log, FunnelSpec(), tmp_path)
    assert "τ panda_joint1 [N m]" in texts and "τ panda_finger_joint1 [N]" in texts, sorted(texts)


def test_a_3d_path_is_drawn_in_three_planes(
    planar: Robot, panda: Robot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from nsppc.viz import plots

    labels: dict[str, list[str]] = {}
    save = plots._save

    def keep_labels(fig: object, path: Path) -> Path:
        axes = fig.axes  # type: ignore[attr-defined]
        labels[path.parent.name + "/" + path.name] = [f"{ax.get_xlabel()}-{ax.get_ylabel()}" for ax in axes]
        return save(fig, path)  # type: ignore[arg-type]

    monkeypatch.setattr(plots, "_save", keep_labels)
    x0 = panda.task_position(PANDA_READY)
    plan = Setpoints([x0 + [0.02, 0.0, 0.03]], move_time=0.2, hold_time=0.2).plan(0.0, x0, None)
    plot_run(panda, plan, make_log(panda, plan, 60, tau_hat=False), FunnelSpec(), tmp_path / "panda")
    plot_run(planar, planar_plan(planar), make_log(planar, planar_plan(planar), 60, tau_hat=False), FunnelSpec(),
             tmp_path / "planar")  # fmt: skip
    assert labels["panda/phase.png"] == ["x [m]-y [m]", "x [m]-z [m]", "y [m]-z [m]"]
    assert labels["planar/phase.png"] == ["x [m]-y [m]"]


def test_the_observer_figure_says_what_its_estimate_should_match(
    planar: Robot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from nsppc.viz import plots

    titles: dict[str, str] = {}
    save = plots._save

    def keep_titles(fig: object, path: Path) -> Path:
        titles[path.name] = fig.axes[0].get_title()  # type: ignore[attr-defined]
        return save(fig, path)  # type: ignore[arg-type]

    monkeypatch.setattr(plots, "_save", keep_titles)
    plan = planar_plan(planar)
    plot_run(planar, plan, make_log(planar, plan, 60, tau_hat=True), FunnelSpec(), tmp_path)
    assert "task-space effect" in titles["observer.png"] and "null-space part" in titles["observer.png"]
