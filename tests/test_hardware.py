"""What a controller is told of its hardware (nsppc.hardware): only the fields its params class has and left unset."""

from __future__ import annotations

import dataclasses

import pytest

from conftest import PLANAR_CONFIG, ROOT
from nsppc import ConfigError, PPCParams, Robot
from nsppc.config import parse_config
from nsppc.hardware import hardware_params, rate_limits


@dataclasses.dataclass(frozen=True)
class Plain:
    """A params class that knows nothing of its hardware."""

    gain: float = 1.0


@dataclasses.dataclass(frozen=True)
class LimitsOnly:
    """A params class with torque limits but no rate limit (as PPCParams was before issue 15)."""

    torque_limits: tuple[float, ...] | None = None


def config(**simulation: object):  # type: ignore[no-untyped-def]
    data = {**PLANAR_CONFIG, "simulation": dict(simulation)}
    return parse_config(data, ROOT, "test")


def test_the_rate_limit_is_told_when_the_params_class_has_the_field(planar: Robot) -> None:
    told = hardware_params(config(torque_rate_limit=800.0, torque_limits=[50, 60, 70], dt=0.002), planar, PPCParams())
    assert told.torque_rate_limit == (800.0, 800.0, 800.0)
    assert told.torque_limits == (50.0, 60.0, 70.0) and told.control_period == 0.002
    own = PPCParams(torque_rate_limit=5.0)  # the controller's section set its own: kept
    assert hardware_params(config(torque_rate_limit=800.0), planar, own).torque_rate_limit == 5.0
    assert hardware_params(config(), planar, PPCParams()).torque_rate_limit is None


def test_a_params_class_without_the_fields_is_left_alone(planar: Robot) -> None:
    settings = config(torque_rate_limit=[1.0, 2.0, 3.0], torque_limits="urdf")
    assert hardware_params(settings, planar, Plain()) == Plain()
    told = hardware_params(settings, planar, LimitsOnly())
    assert told == LimitsOnly(torque_limits=tuple(float(x) for x in planar.effort_limits))


def test_rate_limits_per_joint_and_their_count(planar: Robot) -> None:
    assert rate_limits(config(), 3) is None
    assert rate_limits(config(torque_rate_limit=[1.0, 2.0, 3.0]), 3) == (1.0, 2.0, 3.0)
    with pytest.raises(
        ConfigError, match=r"simulation.torque_rate_limit: expected one number or 3 .* got 2: \[1.0, 2.0\]"
    ):
        rate_limits(config(torque_rate_limit=[1.0, 2.0]), 3)
    with pytest.raises(ConfigError, match=r"simulation.torque_limits: expected 3 values, got 2"):
        hardware_params(config(torque_limits=[1.0, 2.0]), planar, PPCParams())
