"""The model-based state filter (nsppc.control.state_filter): its gain, what it estimates, and a noisy run."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import PLANAR_CONFIG, ROOT
from nsppc import ControllerError, Robot
from nsppc.config import parse_config
from nsppc.control.protocol import Command
from nsppc.control.state_filter import DEFAULT_BANDWIDTH_HZ, Filtered, StateFilter, kalman_gain
from nsppc.errors import ConfigError
from nsppc.experiment import build_scenario, run_experiment, run_scenario
from nsppc.sim.disturbances import JointTorque
from nsppc.sim.simulator import Simulator

DT = 1e-3


def riccati_gain(dt: float, sigma_q: float, sigma_v: float, bandwidth_hz: float, steps: int = 40_000) -> np.ndarray:
    """The Kalman gain of the module docstring's model, by running the covariance recursion to its fixed point."""
    A = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    s = (2.0 * np.pi * bandwidth_hz) ** 6 * sigma_q**2 * dt
    Q = s * np.array(
        [[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2], [dt**3 / 6, dt**2 / 2, dt]]
    )
    H, R = np.eye(3)[:2], np.diag([sigma_q**2, sigma_v**2])
    P = np.eye(3)
    for _ in range(steps):
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        P = A @ (np.eye(3) - K @ H) @ P @ A.T + Q
    return P @ H.T @ np.linalg.inv(H @ P @ H.T + R)


def test_the_gain_is_the_fixed_point_of_the_covariance_recursion() -> None:
    for sigma_q, sigma_v, bandwidth in ((1e-4, 1e-3, 2.0), (1e-3, 1e-2, 5.0)):
        np.testing.assert_allclose(
            kalman_gain(DT, sigma_q, sigma_v, bandwidth), riccati_gain(DT, sigma_q, sigma_v, bandwidth), rtol=1e-6
        )


def test_without_a_velocity_measurement_the_gain_uses_q_alone() -> None:
    K = kalman_gain(DT, 1e-4, float("inf"), 5.0)
    assert np.all(K[:, 1] == 0.0) and np.all(K[:, 0] > 0.0)
    np.testing.assert_allclose(K[:, 0], kalman_gain(DT, 1e-4, 1e6, 5.0)[:, 0], rtol=1e-6)  # a useless sensor


def test_a_higher_bandwidth_trusts_the_measurement_more() -> None:
    gains = [kalman_gain(DT, 1e-4, float("inf"), f)[0, 0] for f in (1.0, 2.0, 5.0, 20.0)]
    assert all(a < b for a, b in itertools.pairwise(gains))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((0.0, 1e-4, 1e-3, 2.0), "dt"),
        ((DT, 0.0, 1e-3, 2.0), "sigma_q"),
        ((DT, 1e-4, -1.0, 2.0), "sigma_v"),
        ((DT, 1e-4, 1e-3, float("nan")), "bandwidth_hz"),
    ],
)
def test_bad_values_are_named(args: tuple[float, float, float, float], needle: str) -> None:
    with pytest.raises(ControllerError, match=needle):
        kalman_gain(*args)


def filter_run(
    planar: Robot, sigma: tuple[float, float], push: float = 15.0, steps: int = 3000
) -> np.ndarray:
    """The planar arm swinging under a torque the filter knows plus ``push`` [N m] on joint 2 it does not know,
    measured with seeded noise ``sigma``: the estimation errors of (q, v), one row per step."""
    plant = Simulator(planar, DT, 2.5e-4, "rk4", [JointTorque([0.0, -push, 0.0])])  # τ_d: τ_ext = +push
    state_filter = StateFilter(planar, DT, (max(sigma[0], 1e-9), max(sigma[1], 1e-9)), DEFAULT_BANDWIDTH_HZ)
    rng = np.random.default_rng(0)
    q, v = np.array([0.5, 1.3, 1.3]), np.zeros(3)
    state_filter.reset(q, v)
    errors = []
    for k in range(steps):
        tau = planar.dynamics_terms(q, np.zeros(3))[2] + 5.0 * np.sin(2.0 * np.pi * 0.5 * k * DT) * np.ones(3)
        state_filter.applied(tau)
        q, v = plant.step(q, v, tau, k * DT)
        q_hat, v_hat = state_filter.update(q + sigma[0] * rng.standard_normal(3), v + sigma[1] * rng.standard_normal(3))
        errors.append(np.concatenate([q_hat - q, v_hat - v]))
    return np.array(errors)


def test_the_estimate_is_better_than_the_measurement_and_learns_an_unmodelled_torque(planar: Robot) -> None:
    sigma = (1e-3, 1e-2)
    errors = filter_run(planar, sigma)
    settled = errors[1500:]
    rms_q, rms_v = np.sqrt(np.mean(settled[:, :3] ** 2)), np.sqrt(np.mean(settled[:, 3:] ** 2))
    assert rms_q < 0.3 * sigma[0] and rms_v < 0.3 * sigma[1], (rms_q, rms_v)
    # unbiased under the push: the mean error is a small fraction of the noise
    assert np.all(np.abs(settled[:, :3].mean(axis=0)) < 0.1 * sigma[0]), settled[:, :3].mean(axis=0)


def test_when_the_model_is_right_the_prediction_is_the_state(planar: Robot) -> None:
    """Exact measurements and nothing unmodelled: every innovation is the model's integration error, O(dt³)."""
    errors = filter_run(planar, (0.0, 0.0), push=0.0, steps=500)
    assert np.abs(errors).max() < 1e-6, np.abs(errors).max()


def test_an_unmodelled_push_is_learned_at_the_bandwidth(planar: Robot) -> None:
    errors = filter_run(planar, (0.0, 0.0), steps=3000)
    early, late = np.abs(errors[:500, 3:]).max(), np.abs(errors[2500:, 3:]).max()
    assert late < 0.01 * early, (early, late)  # (M⁻¹ τ_ext changes as the arm swings: 3e-3 measured)


class Recording:
    """A controller that asks for a fixed torque and records what it was given."""

    name = "recording"

    def __init__(self, tau: np.ndarray) -> None:
        self.tau, self.seen, self.warnings = tau, [], ["a warning"]

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.seen.append((q.copy(), v.copy()))

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> Command:
        self.seen.append((q.copy(), v.copy()))
        return Command(self.tau.copy())


def test_filtered_feeds_the_estimate_and_integrates_the_clipped_torque(planar: Robot) -> None:
    inner = Recording(np.array([500.0, -500.0, 1.0]))
    told: list[np.ndarray] = []

    class Spy(StateFilter):
        def applied(self, tau: Any) -> None:
            told.append(np.array(tau))
            super().applied(tau)

    spy = Spy(planar, DT, (1e-4, 1e-3), 2.0)
    filtered = Filtered(
        inner, spy, torque_limits=np.array([300.0, 300.0, 300.0]), rate_limits=np.array([1e5, 1e5, 1e5])
    )
    q0 = np.array([0.5, 1.3, 1.3])
    filtered.reset(0.0, q0, np.zeros(3))
    np.testing.assert_array_equal(inner.seen[0][0], q0)
    for k in range(3):
        command = filtered.compute(k * DT, q0 + 1e-4, np.zeros(3))
        np.testing.assert_array_equal(command.tau, inner.tau)  # the command itself is the controller's
    assert not np.array_equal(inner.seen[1][0], q0 + 1e-4)  # the controller sees the estimate, not the sample
    np.testing.assert_array_equal(told[0], [300.0, -300.0, 1.0])  # torque limits (no previous torque yet)
    np.testing.assert_array_equal(told[0], told[2])
    assert filtered.name == "recording" and filtered.warnings == ["a warning"]
    stepping = Recording(np.array([500.0, -500.0, 1.0]))
    rated = Filtered(stepping, Spy(planar, DT, (1e-4, 1e-3), 2.0), None, np.full(3, 1000.0))
    told.clear()
    rated.reset(0.0, q0, np.zeros(3))
    rated.compute(0.0, q0, np.zeros(3))
    stepping.tau = np.zeros(3)  # a step of 500 N m in one period
    rated.compute(DT, q0, np.zeros(3))
    np.testing.assert_allclose(told[1], [499.0, -499.0, 0.0])  # within 1000 N m/s · 1 ms of the previous


def planar_config(simulation: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(PLANAR_CONFIG)
    data["simulation"] = {**data.get("simulation", {}), **simulation}
    return data


def test_state_filter_key(tmp_path: Path) -> None:
    noisy = {"measurement_noise": [1e-4, 1e-3]}
    assert parse_config(planar_config({}), tmp_path, "x").simulation.state_filter_hz is None  # auto, noiseless
    quiet = parse_config(planar_config({}), tmp_path, "x").simulation
    later = dataclasses.replace(quiet, measurement_noise=(1e-4, 0.0))
    assert later.state_filter_hz == DEFAULT_BANDWIDTH_HZ  # auto follows a noise set after parsing
    assert parse_config(planar_config(noisy), tmp_path, "x").simulation.state_filter_hz == DEFAULT_BANDWIDTH_HZ
    assert (
        parse_config(planar_config({**noisy, "state_filter": "none"}), tmp_path, "x").simulation.state_filter_hz is None
    )
    explicit = planar_config({"state_filter": {"bandwidth_hz": 4.0}})
    assert parse_config(explicit, tmp_path, "x").simulation.state_filter_hz == 4.0
    for bad, needle in (
        ("on", "expected 'auto', 'none'"),
        ({"bandwidth": 2}, "bandwidth"),
        ({}, "bandwidth_hz: required"),
        ({"bandwidth_hz": -1.0}, "simulation.state_filter.bandwidth_hz: must be > 0"),
    ):
        with pytest.raises(ConfigError, match=needle):
            parse_config(planar_config({"state_filter": bad}), tmp_path, "x")


def minjerk(noise: tuple[float, float], state_filter: str) -> dict[str, Any]:
    from nsppc.config.load import read_yaml

    path = ROOT / "configs" / "paper_planar_minjerk.yaml"
    data = read_yaml(path.read_text(), path)
    data["controller"] = {"type": "ppc"}  # PPC's defaults
    data["reference"]["circle"]["count"] = 3
    data["simulation"].update(measurement_noise=list(noise), seed=0, state_filter=state_filter)
    return data


def test_with_the_filter_noise_no_longer_drives_the_error_out_of_the_funnel(tmp_path: Path) -> None:
    """ROBUSTNESS.md's worst noise level on the planar arm: out of the funnel without the filter, inside with it."""
    path = ROOT / "configs" / "paper_planar_minjerk.yaml"
    raw = run_scenario(build_scenario(parse_config(minjerk((1e-3, 1e-2), "none"), path.parent, "raw")))
    assert raw.metrics.funnel_violations > 0
    result = run_experiment(parse_config(minjerk((1e-3, 1e-2), "auto"), path.parent, "filtered"), tmp_path, plots=False)
    assert result.metrics.funnel_violations == 0 and not result.metrics.diverged
    assert np.abs(result.log.tau_cmd).max() < 0.2 * np.abs(raw.log.tau_cmd).max()
    assert json.loads((tmp_path / "metrics.json").read_text())["state_filter_hz"] == DEFAULT_BANDWIDTH_HZ
