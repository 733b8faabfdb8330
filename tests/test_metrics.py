"""Metrics of a run: definitions checked on hand-made logs with known answers, and against the PPC's diagnostics."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from conftest import PANDA_READY
from nsppc import FunnelSpec, PPCController, PPCParams, Robot, Setpoints
from nsppc.control.reference import SetpointPlan
from nsppc.control.so3 import exp3, log3
from nsppc.metrics import (
    compute_metrics,
    funnel_bounds,
    funnel_margins,
    hold_indices,
    task_errors,
    task_funnel,
)
from nsppc.sim.simlog import SimLog
from nsppc.sim.simulator import Simulator

DT = 0.01
STEPS = 40
# rho = rho0 = 0.02 for ever (decay 0); delta = 0.5: bounds (-0.01, 0.02) for a non-negative start, else (-0.02, 0.01)
FUNNEL = FunnelSpec(rho_inf=0.01, decay=0.0, delta=0.5, rho0=0.02)


def make_log(
    robot: Robot,
    q: np.ndarray,
    *,
    tau: np.ndarray | None = None,
    tau_d: np.ndarray | None = None,
    saturated: np.ndarray | None = None,
    diagnostics: dict[str, np.ndarray] | None = None,
    diverged: str | None = None,
    t0: float = 0.0,
) -> SimLog:
    K, n = q.shape
    return SimLog(
        t=t0 + DT * np.arange(K, dtype=float),
        q=q,
        v=np.zeros((K, n)),
        tau=np.zeros((K, n)) if tau is None else tau,
        tau_cmd=np.zeros((K, n)) if tau is None else tau,
        tau_d=np.zeros((K, n)) if tau_d is None else tau_d,
        x=np.array([robot.task_position(qk) for qk in q]),
        saturated=np.zeros(K, dtype=bool) if saturated is None else saturated,
        diagnostics=diagnostics or {},
        meta={"dt": DT},
        diverged=diverged,
    )


def truncate(log: SimLog, rows: int, diverged: str) -> SimLog:
    return SimLog(
        t=log.t[:rows],
        q=log.q[:rows],
        v=log.v[:rows],
        tau=log.tau[:rows],
        tau_cmd=log.tau_cmd[:rows],
        tau_d=log.tau_d[:rows],
        x=log.x[:rows],
        saturated=log.saturated[:rows],
        diagnostics={key: value[:rows] for key, value in log.diagnostics.items()},
        meta=dict(log.meta),
        diverged=diverged,
    )


@dataclass
class Scenario:
    """Two set points, 0.1 s move + 0.1 s hold each, and a q trajectory whose errors are known.

    Steps (dt = 0.01 s): segment 0 is steps 0–19 (hold 1: 10–19), segment 1 is steps 20–39 (hold 2: 30–39).
    """

    robot: Robot
    plan: SetpointPlan
    q: np.ndarray
    offsets: np.ndarray  # the error e_k by construction


@pytest.fixture(scope="module")
def scenario(planar: Robot) -> Scenario:
    q_start = np.array([0.4, 0.7, 0.5])
    q1 = np.array([0.6, 0.5, 0.4])
    q2 = np.array([0.3, 0.9, 0.2])
    p1, p2 = planar.task_position(q1), planar.task_position(q2)
    plan = Setpoints([p1, p2], move_time=0.1, hold_time=0.1).plan(0.0, planar.task_position(q_start), None)
    offsets = np.zeros((STEPS, 2))
    offsets[0:10] = [0.008, -0.006]  # |e| = 0.01, inside (margin 0.6)
    offsets[10:20] = 0.0  # hold 1 on the set point
    offsets[20:30] = [0.012, 0.004]  # restart here: both rows non-negative, bounds (-0.01, 0.02)
    offsets[25:28] = [0.025, 0.0]  # 3 steps outside the upper bound (margin -0.25)
    offsets[30:35] = [0.003, -0.004]  # |e| = 0.005
    offsets[35:40] = [0.0003, 0.0004]  # |e| = 0.0005, settled
    q = np.empty((STEPS, 3))
    q1_other = planar.solve_ik(p1, q1 + [0.3, -0.4, 0.2])  # same end-effector position, other posture
    for k in range(STEPS):
        goal, guess = (p1, q1) if k < 20 else (p2, q2)
        if 15 <= k < 20:
            guess = q1_other
        if k >= 35:
            guess = q2 + [0.1, -0.1, 0.05]
        q[k] = planar.solve_ik(goal + offsets[k], guess)
    return Scenario(planar, plan, q, offsets)


def test_task_errors_are_recomputed_from_the_state(scenario: Scenario) -> None:
    log = make_log(scenario.robot, scenario.q)
    e = task_errors(scenario.robot, scenario.plan, log)
    assert e.shape == (STEPS, 2)
    np.testing.assert_allclose(e, scenario.offsets, atol=1e-9)


def test_hold_metrics_have_the_known_values(scenario: Scenario) -> None:
    robot, q = scenario.robot, scenario.q
    tau = np.zeros((STEPS, 3))
    tau[7, 1] = -42.0
    tau[12] = [10.0, -20.0, 30.0]
    saturated = np.zeros(STEPS, dtype=bool)
    saturated[[3, 4, 30]] = True
    log = make_log(robot, q, tau=tau, saturated=saturated)
    metrics = compute_metrics(robot, scenario.plan, log, FUNNEL, controller="hand", wall_time_s=1.5)

    assert (metrics.controller, metrics.robot, metrics.task) == ("hand", "planar3", "xy")
    assert metrics.steps == STEPS and metrics.wall_time_s == 1.5
    assert metrics.diverged is False and metrics.diverged_cause is None
    assert metrics.max_torque == 42.0
    assert metrics.saturated_steps == 3
    assert metrics.funnel_steps == STEPS
    assert metrics.funnel_violations == 3
    assert metrics.min_funnel_margin == pytest.approx(-0.25, abs=1e-6)

    assert len(metrics.holds) == 2
    first, second = metrics.holds
    assert (first.index, first.start, first.stop, first.steps, first.complete) == (0, 0.1, 0.2, 10, True)
    assert first.max_error == pytest.approx(0.0, abs=1e-9)
    assert first.rms_error == pytest.approx(0.0, abs=1e-9)
    assert first.final_error == pytest.approx(0.0, abs=1e-9)
    assert first.max_orientation_error is None
    assert first.null_deflection == pytest.approx(float(np.linalg.norm(q[15] - q[10])), rel=1e-12)
    assert first.null_deflection > 0.1
    assert first.settle_time == pytest.approx(0.1)  # steps 0–9 are 1 cm off, settled from step 10 (t = 0.1 s)
    assert first.observer_error is None

    assert (second.index, second.steps, second.complete) == (1, 10, True)
    assert (second.start, second.stop) == (pytest.approx(0.3), pytest.approx(0.4))
    assert second.max_error == pytest.approx(0.005, rel=1e-6)
    assert second.rms_error == pytest.approx(math.sqrt((5 * 0.005**2 + 5 * 0.0005**2) / 10), rel=1e-6)
    assert second.final_error == pytest.approx(0.0005, rel=1e-6)
    deflection = max(float(np.linalg.norm(q[k] - q[30])) for k in range(30, 40))
    assert second.null_deflection == pytest.approx(deflection, rel=1e-12)
    assert second.settle_time == pytest.approx(0.15)  # below 1 mm from step 35 (t = 0.35 s), move from 0.2 s
    assert metrics.peak_hold_error == pytest.approx(0.005, rel=1e-6)
    assert metrics.peak_hold_orientation_error is None


def test_saturated_steps_count_every_clip_whoever_clipped_and_the_torque_rate_is_measured(scenario: Scenario) -> None:
    robot, q = scenario.robot, scenario.q
    tau = np.zeros((STEPS, 3))
    tau[5] = [0.0, 0.5, 0.0]
    tau[6] = [0.0, -0.7, 0.2]  # the largest change: 1.2 N m in one period of 0.01 s
    simulator_clipped = np.zeros(STEPS, dtype=bool)
    simulator_clipped[[3, 4, 30]] = True
    own = np.zeros(STEPS)
    own[[4, 20, 21]] = 1.0  # the controller's own "saturated" diagnostic (step 4: both clipped)
    log = make_log(robot, q, tau=tau, saturated=simulator_clipped, diagnostics={"saturated": own})
    log.meta["rate_limited_steps"] = 2
    metrics = compute_metrics(robot, scenario.plan, log, FUNNEL, controller="c", wall_time_s=0.0)
    assert metrics.saturated_steps == 5  # steps 3, 4, 20, 21, 30
    assert metrics.rate_limited_steps == 2
    assert metrics.max_torque_rate == pytest.approx(1.2 / DT, rel=1e-12)  # [N m/s]
    record = metrics.to_json_dict()
    assert (record["saturated_steps"], record["rate_limited_steps"]) == (5, 2)
    assert record["max_torque_rate"] == pytest.approx(120.0)
    # without the diagnostic and the meta key: the simulator's flags only, no rate-limited step
    plain = make_log(robot, q, tau=tau, saturated=simulator_clipped)
    metrics = compute_metrics(robot, scenario.plan, plain, FUNNEL, controller="c", wall_time_s=0.0)
    assert (metrics.saturated_steps, metrics.rate_limited_steps) == (3, 0)
    one = compute_metrics(robot, scenario.plan, truncate(plain, 1, ""), FUNNEL, controller="c", wall_time_s=0.0)
    assert one.max_torque_rate == 0.0  # one step: no change to measure


def test_ppc_clipping_its_own_command_counts_as_saturated(planar: Robot) -> None:
    reference = Setpoints([[0.6, 1.9]], move_time=0.05, hold_time=0.15)
    limits = (120.0, 120.0, 120.0)  # below what the step of the set point asks for
    params = PPCParams(funnel=FunnelSpec(rho_inf=0.01, decay=2.0), torque_limits=limits)
    controller = PPCController(planar, reference, params)
    q0 = planar.solve_ik([0.4, 2.0], np.array([0.5, 1.3, 1.3]))
    log = Simulator(planar, dt=1e-3).run(controller, q0, np.zeros(3), 0.2)  # the simulator clips nothing
    own = int(np.count_nonzero(log.diagnostics["saturated"] > 0))
    assert not log.saturated.any() and own > 0
    plan = reference.plan(0.0, planar.task_position(q0), None)
    metrics = compute_metrics(planar, plan, log, params.funnel, controller="ppc", wall_time_s=0.0)
    assert metrics.saturated_steps == own
    assert metrics.max_torque <= 120.0


def test_settle_time_is_none_when_the_segment_ends_outside_the_tolerance(scenario: Scenario) -> None:
    log = make_log(scenario.robot, scenario.q)
    strict = compute_metrics(
        scenario.robot, scenario.plan, log, FUNNEL, controller="c", wall_time_s=0.0, settle_tolerance=1e-4
    )
    assert strict.holds[0].settle_time == pytest.approx(0.1)
    assert strict.holds[1].settle_time is None  # 0.5 mm at the end of the hold
    loose = compute_metrics(
        scenario.robot, scenario.plan, log, FUNNEL, controller="c", wall_time_s=0.0, settle_tolerance=0.1
    )
    assert loose.holds[0].settle_time == 0.0 and loose.holds[1].settle_time == 0.0


def test_funnel_bounds_restart_from_the_runs_error(scenario: Scenario) -> None:
    t = DT * np.arange(STEPS)
    lower, upper, rho = funnel_bounds(scenario.plan, t, scenario.offsets, FUNNEL)
    np.testing.assert_allclose(rho, 0.02)
    # segment 0 starts at e = (0.008, -0.006): row 0 non-negative, row 1 negative
    np.testing.assert_allclose(lower[:20], np.tile([-0.01, -0.02], (20, 1)))
    np.testing.assert_allclose(upper[:20], np.tile([0.02, 0.01], (20, 1)))
    # segment 1 restarts at e = (0.012, 0.004): both non-negative
    np.testing.assert_allclose(lower[20:], -0.01)
    np.testing.assert_allclose(upper[20:], 0.02)


def test_funnel_is_nan_before_the_first_restart_and_starts_at_the_first_step_after_it(planar: Robot) -> None:
    x0 = planar.task_position(np.array([0.4, 0.7, 0.5]))
    plan = Setpoints([x0], move_time=0.1, hold_time=0.1).plan(0.045, x0, None)  # restart between steps 4 and 5
    t = DT * np.arange(10)
    e = np.zeros((10, 2))
    e[5] = [0.1, -0.2]  # the error at the first step at or after the restart
    spec = FunnelSpec(rho_inf=0.01, decay=2.0, delta=0.8)
    lower, upper, rho = funnel_bounds(plan, t, e, spec)
    assert np.all(np.isnan(lower[:5])) and np.all(np.isnan(upper[:5])) and np.all(np.isnan(rho[:5]))
    rho0 = 0.01 + 1.5 * np.abs(e[5])
    np.testing.assert_allclose(rho[5], rho0)
    np.testing.assert_allclose(rho[9], (rho0 - 0.01) * np.exp(-2.0 * (t[9] - t[5])) + 0.01)
    np.testing.assert_allclose(lower[9], [-0.8 * rho[9, 0], -rho[9, 1]])
    np.testing.assert_allclose(upper[9], [rho[9, 0], 0.8 * rho[9, 1]])
    margins = funnel_margins(e, lower, upper, rho)
    assert np.all(np.isnan(margins[:5])) and np.all(np.isfinite(margins[5:]))


def test_a_bound_counts_as_outside_and_a_fixed_rho0_below_the_error_is_a_violation(planar: Robot) -> None:
    lower = np.array([[-0.5, -1.0], [-0.5, -1.0]])
    upper = np.array([[1.0, 0.5], [1.0, 0.5]])
    rho = np.ones((2, 2))
    e = np.array([[1.0, 0.0], [0.99, 0.0]])  # on the upper bound, then just inside
    margins = funnel_margins(e, lower, upper, rho)
    assert margins[0] == 0.0 and margins[1] == pytest.approx(0.01)

    x0 = planar.task_position(np.array([0.4, 0.7, 0.5]))
    plan = Setpoints([x0 + [0.05, 0.0]], move_time=0.1, hold_time=0.1).plan(0.0, x0, None)
    q = np.tile([0.4, 0.7, 0.5], (20, 1))  # 5 cm from the set point, above the fixed rho0 = 2 cm
    log = make_log(planar, q)
    metrics = compute_metrics(planar, plan, log, FUNNEL, controller="c", wall_time_s=0.0)
    assert metrics.funnel_violations == 20
    assert metrics.min_funnel_margin == pytest.approx((0.02 - 0.05) / 0.02, abs=1e-9)
    assert metrics.holds[0].max_error == pytest.approx(0.05, abs=1e-12)


def test_observer_error_is_the_task_space_estimate_error(scenario: Scenario) -> None:
    robot = scenario.robot
    rng = np.random.default_rng(3)
    tau_d = rng.standard_normal((STEPS, 3))
    exact = make_log(robot, scenario.q, tau_d=tau_d, diagnostics={"tau_hat": tau_d.copy()})
    metrics = compute_metrics(robot, scenario.plan, exact, FUNNEL, controller="c", wall_time_s=0.0)
    assert [h.observer_error for h in metrics.holds] == [pytest.approx(0.0, abs=1e-12)] * 2

    # an estimate off by Jᵀ f at a hold's last step is off by exactly f in task space (J#ᵀ Jᵀ = I)
    f = np.array([3.0, -4.0])
    tau_hat = tau_d.copy()
    tau_hat[19] += robot.terms(scenario.q[19], np.zeros(3)).J.T @ f
    tau_hat[20] += 100.0  # not the last step of a hold: ignored
    biased = make_log(robot, scenario.q, tau_d=tau_d, diagnostics={"tau_hat": tau_hat})
    metrics = compute_metrics(robot, scenario.plan, biased, FUNNEL, controller="c", wall_time_s=0.0)
    assert metrics.holds[0].observer_error == pytest.approx(5.0, rel=1e-9)
    assert metrics.holds[1].observer_error == pytest.approx(0.0, abs=1e-12)


def test_holds_beyond_a_diverged_logs_end_are_omitted(scenario: Scenario) -> None:
    full = make_log(scenario.robot, scenario.q)
    cause = "v not finite at t=0.25 s"
    short = truncate(full, 25, cause)
    metrics = compute_metrics(scenario.robot, scenario.plan, short, FUNNEL, controller="c", wall_time_s=0.1)
    assert metrics.diverged is True and metrics.diverged_cause == cause
    assert metrics.steps == 25
    assert [h.index for h in metrics.holds] == [0]
    assert metrics.funnel_violations == 0  # the outside steps 25–27 are not in the log
    assert metrics.peak_hold_error == pytest.approx(0.0, abs=1e-9)

    partial = compute_metrics(
        scenario.robot, scenario.plan, truncate(full, 33, cause), FUNNEL, controller="c", wall_time_s=0.1
    )
    assert [h.index for h in partial.holds] == [0, 1]
    assert partial.holds[0].complete and not partial.holds[1].complete
    assert partial.holds[1].steps == 3
    assert partial.holds[1].final_error == pytest.approx(0.005, rel=1e-6)
    assert partial.holds[1].settle_time is None


def test_an_empty_log_has_no_holds_and_no_margin(scenario: Scenario) -> None:
    empty = truncate(make_log(scenario.robot, scenario.q), 0, "tau not finite at t=0 s")
    metrics = compute_metrics(scenario.robot, scenario.plan, empty, FUNNEL, controller="c", wall_time_s=0.0)
    assert metrics.steps == 0 and metrics.holds == ()
    assert metrics.funnel_steps == 0 and metrics.funnel_violations == 0
    assert metrics.min_funnel_margin is None and metrics.peak_hold_error is None
    assert metrics.max_torque == 0.0
    assert hold_indices(scenario.plan, empty.t) == [(0, 0), (0, 0)]


def test_json_dict_is_plain_and_strict_json(scenario: Scenario) -> None:
    log = make_log(scenario.robot, scenario.q, diagnostics={"tau_hat": np.zeros((STEPS, 3))})
    metrics = compute_metrics(scenario.robot, scenario.plan, log, FUNNEL, controller="c", wall_time_s=0.25)
    data = metrics.to_json_dict()
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text) == data
    assert isinstance(data["holds"], list) and isinstance(data["holds"][0], dict)

    def plain(value: Any) -> bool:
        if isinstance(value, dict):
            return all(isinstance(k, str) and plain(v) for k, v in value.items())
        if isinstance(value, list):
            return all(plain(v) for v in value)
        return value is None or type(value) in (bool, int, float, str)

    assert plain(data)
    assert data["holds"][1]["settle_time"] == pytest.approx(0.15)


def test_metrics_reproduce_the_ppc_diagnostics(planar: Robot) -> None:
    q0 = np.array([0.4, 0.7, 0.5])
    x0 = planar.task_position(q0)
    params = PPCParams()
    reference = Setpoints([x0 + [0.05, -0.03], x0 + [0.0, 0.04]], move_time=0.15, hold_time=0.1)
    controller = PPCController(planar, reference, params)
    log = Simulator(planar, dt=1e-3).run(controller, q0, np.zeros(3), duration=0.5)
    assert controller.plan is not None
    e = task_errors(planar, controller.plan, log)
    np.testing.assert_allclose(e, log.diagnostics["e"], atol=1e-12)
    lower, upper, rho = funnel_bounds(controller.plan, log.t, e, params.funnel)
    np.testing.assert_allclose(lower, log.diagnostics["lower"], atol=1e-12)
    np.testing.assert_allclose(upper, log.diagnostics["upper"], atol=1e-12)
    np.testing.assert_allclose(rho, log.diagnostics["rho"], atol=1e-12)
    metrics = compute_metrics(planar, controller.plan, log, params.funnel, controller="ppc", wall_time_s=0.0)
    assert metrics.min_funnel_margin == pytest.approx(float(np.min(log.diagnostics["margin"])), abs=1e-12)
    assert metrics.funnel_violations == int(np.count_nonzero(log.diagnostics["inside"] == 0.0))
    assert len(metrics.holds) == 2 and all(h.observer_error is not None for h in metrics.holds)


def test_pose_task_uses_position_rows_and_reports_the_orientation_error(panda_pose: Robot) -> None:
    robot = panda_pose
    x0, R0 = robot.ee_pose(PANDA_READY)
    tilt = np.array([0.05, 0.0, 0.0])
    goal = log3(exp3(tilt) @ R0)  # R_d = exp(tilt) R0, so log(R0 R_dᵀ) = −tilt
    reference = Setpoints([x0 + [0.02, 0.0, -0.01]], move_time=0.05, hold_time=0.05, orientations=[goal])
    plan = reference.plan(0.0, x0, R0)
    log = make_log(robot, np.tile(PANDA_READY, (10, 1)))
    e = task_errors(robot, plan, log)
    assert e.shape == (10, 6)
    np.testing.assert_allclose(e, np.tile([-0.02, 0.0, 0.01, -0.05, 0.0, 0.0], (10, 1)), atol=1e-12)
    funnel = FunnelSpec(rho_inf=0.01, rho0=(0.05, 0.05, 0.05, 0.1, 0.1, 0.1))
    spec = task_funnel(robot, funnel)
    assert np.size(spec.rho_inf) == 6
    metrics = compute_metrics(robot, plan, log, funnel, controller="c", wall_time_s=0.0)
    assert metrics.task == "pose"
    (hold,) = metrics.holds
    assert hold.steps == 5
    assert hold.max_error == pytest.approx(math.sqrt(5e-4), rel=1e-9)
    assert hold.max_orientation_error == pytest.approx(0.05, rel=1e-9)
    assert metrics.peak_hold_orientation_error == hold.max_orientation_error
    assert hold.null_deflection == 0.0
    assert metrics.funnel_violations == 0
