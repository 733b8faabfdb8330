"""The controller on the shipped scenarios: funnel kept, millimetre holds, a compliant body, V decreasing."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from nsppc import ControllerError, FunnelError, FunnelSpec, PPCController, PPCParams, Robot, Setpoints
from nsppc.config import load_config
from nsppc.experiment import RunResult, build_scenario, run_scenario
from nsppc.sim.disturbances import JointTorque, Window
from nsppc.sim.simulator import Simulator

CONFIGS = ROOT / "configs"
_cache: dict[str, RunResult] = {}


def run(name: str) -> RunResult:
    if name not in _cache:
        _cache[name] = run_scenario(build_scenario(load_config(CONFIGS / f"{name}.yaml")))
    return _cache[name]


@pytest.mark.parametrize("name", ["paper_planar_step", "paper_planar_minjerk"])
def test_paper_scenario_keeps_the_funnel_and_holds_to_the_millimetre(name: str) -> None:
    result = run(name)
    m = result.metrics
    assert not m.diverged
    assert m.funnel_violations == 0 and m.min_funnel_margin > 0.1
    assert len(m.holds) == 6
    for hold in m.holds:
        assert hold.max_error < 2e-3  # measured: up to 1.4 mm (step), 0.6 mm (minjerk)
        assert hold.null_deflection > 0.01  # the body yields: 0.02-0.04 rad measured
    # the controller's own funnel diagnostics agree with the metrics' reconstruction
    assert float(np.min(result.log.diagnostics["inside"])) == 1.0


def test_lyapunov_function_decreases_between_events() -> None:
    """V = ½ξᵀPξ + ½zᵀMx z + ½τ̃ᵀΓτ̃ (τ̃ = τ̂ − τ_d) is non-increasing between events on the exact model."""
    result = run("paper_planar_step")
    log, plan = result.log, result.scenario.plan
    gamma = 0.1  # the config's Γ = 0.1 I
    tau_tilde = log.diagnostics["tau_hat"] - log.tau_d
    V = log.diagnostics["V"] + 0.5 * gamma * np.sum(tau_tilde**2, axis=1)
    events = np.array(sorted({*plan.restarts, *(a for a, _ in plan.holds), *(b for _, b in plan.holds)}))
    segment = np.searchsorted(events, log.t + 1e-9, side="right")
    same = segment[1:] == segment[:-1]
    dV = np.diff(V)[same]
    assert same.sum() > 29_000
    assert np.all(dV <= 1e-9 * np.max(V)), float(dV.max())  # measured: every step decreases
    # at an event V may jump (the funnel restarts with a new error, the disturbance switches)
    assert np.any(np.diff(V)[~same] > 0)


def test_minjerk_lyapunov_increase_is_only_the_discretisation_floor() -> None:
    result = run("paper_planar_minjerk")
    log, plan = result.log, result.scenario.plan
    tau_tilde = log.diagnostics["tau_hat"] - log.tau_d
    V = log.diagnostics["V"] + 0.05 * np.sum(tau_tilde**2, axis=1)
    events = np.array(sorted({*plan.restarts, *(a for a, _ in plan.holds), *(b for _, b in plan.holds)}))
    segment = np.searchsorted(events, log.t + 1e-9, side="right")
    same = segment[1:] == segment[:-1]
    # a minimum-jerk move starting from zero error adds O(dt) errors from the zero-order hold: V stays below 1e-8
    # there (measured 1.6e-9), while after each hold V falls monotonically from its jump
    assert np.max(np.diff(V)[same]) < 1e-9
    for start in plan.holds:
        i = int(np.searchsorted(log.t, start[0]))
        window = V[i + 1 : i + 1500]
        assert np.all(np.diff(window) <= 0)


@pytest.mark.parametrize("name", ["panda_torque", "panda_push", "panda_pose"])
def test_panda_scenarios_keep_the_funnel(name: str) -> None:
    m = run(name).metrics
    assert not m.diverged and m.funnel_violations == 0
    for hold in m.holds:
        assert hold.max_error < 3e-3
    if name != "panda_torque":
        assert max(h.null_deflection for h in m.holds) > 0.1  # the elbow yields to the 20 N push
    if name == "panda_pose":
        assert m.peak_hold_orientation_error is not None and m.peak_hold_orientation_error < 0.01


def test_adaptive_observer_learns_the_task_space_disturbance() -> None:
    result = run("panda_torque")  # smooth references, inertia-scaled Γ
    robot, log = result.scenario.robot, result.log

    def task_error_of_estimate(i: int) -> tuple[float, float]:
        terms = robot.terms(log.q[i], log.v[i])
        Jsharp_T = np.linalg.solve(terms.J @ terms.Minv @ terms.J.T, terms.J @ terms.Minv)  # J#ᵀ = Mx J M⁻¹
        truth = Jsharp_T @ log.tau_d[i]
        return float(np.linalg.norm(Jsharp_T @ log.diagnostics["tau_hat"][i] - truth)), float(np.linalg.norm(truth))

    for hold in result.metrics.holds:
        early, truth = task_error_of_estimate(int(np.searchsorted(log.t, hold.start + 0.05)))
        final, _ = task_error_of_estimate(int(np.searchsorted(log.t, hold.stop)) - 1)
        assert hold.observer_error == pytest.approx(final)
        assert truth > 10.0
        assert final < 0.1 * truth and final < 0.2 * early  # measured: 1-8 % of the truth after 2 s


def test_momentum_observer_estimates_a_constant_torque_quickly(planar: Robot) -> None:
    q0 = planar.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])
    tau_d = np.array([-10.0, -20.0, 10.0])
    controller = PPCController(
        planar, Setpoints([[0.4, 2.0]], move_time=1.0, hold_time=1.0), PPCParams(observer="momentum")
    )
    sim = Simulator(planar, 1e-3, 2.5e-4, "rk4", [JointTorque(tau_d, Window(0.5))])
    log = sim.run(controller, q0, np.zeros(3), 1.0)
    i = int(np.searchsorted(log.t, 0.6))  # 0.1 s after the torque starts (K_O = 50 1/s: 5 time constants)
    estimate = log.diagnostics["tau_hat"][i]
    assert np.linalg.norm(estimate - tau_d) < 0.03 * np.linalg.norm(tau_d)
    assert np.linalg.norm(log.diagnostics["tau_hat"][400]) < 1e-6  # nothing before it acts


def test_singular_configuration_gives_finite_torque_and_a_warning(planar: Robot) -> None:
    q = np.zeros(3)  # stretched out along x: J has rank 1 for the xy task
    controller = PPCController(planar, Setpoints([[3.5, 0.1]]))
    controller.reset(0.0, q, np.zeros(3))
    command = controller.compute(0.0, q, np.zeros(3))
    assert np.all(np.isfinite(command.tau))
    assert command.diagnostics["singular"] == 1.0 and command.diagnostics["sigma_min"] < 1e-9


def test_fixed_rho0_too_small_is_a_clear_error(planar: Robot) -> None:
    q0 = planar.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])
    params = PPCParams(funnel=FunnelSpec(rho_inf=0.01, rho0=0.05))
    controller = PPCController(planar, Setpoints([[0.6, 2.0]]), params)
    controller.reset(0.0, q0, np.zeros(3))
    with pytest.raises(FunnelError, match=r"rho0=0.05 is too small for error component 0 at t=0 s: \|e\|=0.2"):
        controller.compute(0.0, q0, np.zeros(3))


def test_non_finite_measured_state_raises_at_once(planar: Robot) -> None:
    q0 = planar.solve_ik([0.4, 2.0], [0.5, 1.3, 1.3])
    controller = PPCController(planar, Setpoints([[0.4, 2.0]]))
    controller.reset(0.0, q0, np.zeros(3))
    with pytest.raises(ControllerError, match=r"measured v is not finite at t=0.001 s \(entries \[1\]\)"):
        controller.compute(0.001, q0, np.array([0.0, np.nan, 0.0]))


def test_pose_task_bounds_the_orientation_error() -> None:
    result = run("panda_pose")
    e = result.log.diagnostics["e"]
    lower, upper = result.log.diagnostics["lower"], result.log.diagnostics["upper"]
    assert e.shape[1] == 6
    assert np.all((e[:, 3:] > lower[:, 3:]) & (e[:, 3:] < upper[:, 3:]))
    assert np.max(np.abs(e[:, 3:])) > 1e-5  # the push does rotate the hand a little, inside its funnel


def test_config_path_is_the_one_users_run(tmp_path: Path) -> None:
    config = load_config(CONFIGS / "paper_planar_step.yaml")
    short = dataclasses.replace(
        config, reference=dataclasses.replace(config.reference, points=config.reference.points[:1])
    )
    result = run_scenario(build_scenario(short))
    assert result.metrics.steps == 5000 and len(result.metrics.holds) == 1
