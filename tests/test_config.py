"""Config parsing: every shipped config loads; bad input gives a ConfigError naming the key path."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from conftest import PLANAR_CONFIG, ROOT
from nsppc import ConfigError, PPCParams
from nsppc.config import load_config, parse_config
from nsppc.experiment import build_scenario

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
BASE = PLANAR_CONFIG


def with_changes(path: str, value: object) -> dict:  # type: ignore[type-arg]
    """BASE with the value at a dotted key path replaced (or added)."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    node = data
    keys = path.split(".")
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value
    return data


def parse(data: dict) -> object:  # type: ignore[type-arg]
    return parse_config(data, ROOT, "test")


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_shipped_config_loads_and_builds(path: Path) -> None:
    config = load_config(path)
    scenario = build_scenario(config)
    assert scenario.duration > 0 and len(scenario.plan.holds) >= 1


def test_paper_config_has_the_paper_gains() -> None:
    config = load_config(ROOT / "configs/paper_planar_step.yaml")
    params = config.controller.params
    assert isinstance(params, PPCParams)
    assert (params.kp, params.k1, params.gamma, params.barrier_weight) == (50.0, 10.0, 0.1, 1.0)
    assert len(config.reference.points) == 6 and config.reference.profile == "step"
    assert config.disturbances[0].torque == (-10.0, -20.0, 10.0) and config.disturbances[0].during == "holds"


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            "robot.ee_frme",
            "ee",
            r"robot.ee_frme: unknown key \(did you mean 'ee_frame'\?\); valid keys here: .*ee_frame",
        ),
        ("controller.k_1", 10, r"controller.k_1: unknown key \(did you mean 'k1'\?\)"),
        ("simulaton", {}, r"simulaton: unknown key \(did you mean 'simulation'\?\)"),
        ("controller.k1", "ten", r"controller.k1: expected a number, got 'ten'"),
        ("controller.k1", -1.0, r"controller: k1 must be > 0 \[1/s\], got -1.0"),
        ("controller.kp", [[50, 1], [0, 50]], r"controller: kp must be symmetric"),
        ("controller.kp", [[1, 0], [0, -1]], r"controller: kp must be positive definite"),
        ("controller.observer", "kalman", r"unknown observer 'kalman'; choose one of adaptive, momentum, none"),
        ("controller.type", "lqr", r"controller.type: 'lqr' is not one of impedance, pid_joint, pid_task, ppc"),
        ("funnel.rho_inf", 0.0, r"funnel: funnel rho_inf must be positive, got 0.0"),
        ("funnel.delta", 1.5, r"funnel: funnel delta must be in \(0, 1\], got 1.5"),
        ("funnel.delta", 0.0, r"funnel delta must be in \(0, 1\]"),
        ("simulation.dt", 0.0, r"simulation.dt: must be > 0 \[s\], got 0.0"),
        ("simulation.dt", -0.001, r"simulation.dt: must be > 0"),
        ("simulation.integrator", "rk45", r"simulation.integrator: 'rk45' is not one of rk4, euler"),
        ("robot.task", "xyzw", r"robot.task: 'xyzw' is not one of xy, xyz, pose"),
        ("robot.gravity", [0, -9.81], r"robot.gravity: expected 3 numbers"),
        ("robot.urdf", "missing.urdf", r"robot.urdf: file not found: missing.urdf"),
        ("reference.profile", "linear", r"reference.profile: 'linear' is not one of step, minjerk"),
        ("reference.move_time", 0, r"reference.move_time: must be > 0 \[s\]"),
        ("reference.setpoints", [[0.3]], r"reference.setpoints: expected a list of \[x, y\] or \[x, y, z\] points"),
        ("disturbances", [{"type": "push"}], r"disturbances\[0\].type: 'push' is not one of force, joint_torque"),
        ("disturbances", [{"type": "force", "link": "link2", "force": [1, 0]}], r"disturbances\[0\].force: expected 3"),
        (
            "disturbances",
            [{"type": "joint_torque", "torque": [1, 2], "start": 2, "stop": 1}],
            r"stop \(1.0 s\) must be after",
        ),
        (
            "disturbances",
            [{"type": "joint_torque", "torque": [1, 2], "strat": 2}],
            r"disturbances\[0\].strat: unknown key",
        ),
        ("output.fps", "fast", r"output.fps: expected a number, got 'fast'"),
        ("output.fps", 0, r"output: fps must be finite, > 0 and <= 240 \[1/s\], got 0"),
        ("output.fps", -5.0, r"output: fps must be finite, > 0 .* got -5.0"),
        ("output.fps", 1e6, r"output: fps must be .*<= 240 \[1/s\], got 1000000.0"),
        ("robot.urdf", "urdf/planar3", r"robot.urdf: urdf/planar3 is a directory \(at .*\), expected a .urdf file"),
        ("robot.x0", [0.4, float("inf")], r"robot.x0: not finite: \[0.4, inf\]"),
        ("robot.gravity", [0, float("-inf"), 0], r"robot.gravity: not finite"),
        ("simulation.torque_rate_limit", 0, r"simulation.torque_rate_limit: must be > 0 \[N m/s\] .*, got 0$"),
        (
            "simulation.torque_rate_limit",
            [100, -1, 100],
            r"simulation.torque_rate_limit: must be > 0 .*\[100, -1, 100\]",
        ),
        (
            "simulation.torque_rate_limit",
            "fast",
            r"torque_rate_limit: expected 'none', a number or one number per joint",
        ),
        ("simulation.torque_rate_limit", True, r"simulation.torque_rate_limit: expected 'none', a number .*, got True"),
        (
            "simulation.torque_rate_limit",
            [100, "a", 1],
            r"simulation.torque_rate_limit\[1\]: expected a number, got 'a'",
        ),
        (
            "simulation.torque_rate_limit",
            [],
            r"simulation.torque_rate_limit: expected a number or one number per joint",
        ),
        ("simulation.torque_rate_limit", float("nan"), r"simulation.torque_rate_limit: expected 'none', a number"),
        ("simulation.velocity_estimate", 50, r"simulation.velocity_estimate: expected 'none' or a mapping .*, got 50"),
        ("simulation.velocity_estimate", {"cutoff_hz": 0}, r"velocity_estimate.cutoff_hz: must be > 0 \[Hz\], got 0.0"),
        ("simulation.velocity_estimate", {"cutoff_hz": float("inf")}, r"velocity_estimate.cutoff_hz: must be > 0 \[Hz"),
        ("simulation.velocity_estimate", {"cutoff_hz": "high"}, r"velocity_estimate.cutoff_hz: expected a number"),
        ("simulation.velocity_estimate", {}, r"simulation.velocity_estimate.cutoff_hz: required"),
        (
            "simulation.velocity_estimate",
            {"cutof_hz": 50},
            r"simulation.velocity_estimate.cutof_hz: unknown key \(did you mean 'cutoff_hz'\?\)",
        ),
    ],
)
def test_bad_values_name_the_key_path(path: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse(with_changes(path, value))


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("reference.setpoints", [[5.0, 0.0]], r"reference.setpoints\[0\]: \[5.0, 0.0\] is out of reach of planar3"),
        ("disturbances", [{"type": "force", "link": "link9", "force": [1, 0, 0]}], r"unknown link 'link9'.*link2"),
        ("disturbances", [{"type": "joint_torque", "torque": [1, 2]}], r"disturbances\[0\].torque: expected 3 values"),
        ("robot.q0", [0.1, 0.2], r"robot.q0: expected 3 values for planar3, got 2"),
        ("controller.kp", [1, 2, 3], r"controller: kp must be a scalar, 2 diagonal entries or 2x2"),
        ("simulation.physics_dt", 0.0003, r"physics_dt \(0.0003 s\) must divide dt \(0.001 s\)"),
        (
            "simulation.torque_rate_limit",
            [100.0, 100.0],
            r"simulation.torque_rate_limit: expected one number or 3 \(one per joint\) \[N m/s\], got 2",
        ),
    ],
)
def test_errors_that_need_the_robot_are_raised_before_the_run(path: str, value: object, message: str) -> None:
    data = with_changes(path, value)
    if path == "robot.q0":
        del data["robot"]["x0"]
    with pytest.raises(ConfigError, match=message):
        build_scenario(parse_config(data, ROOT, "test"))  # type: ignore[arg-type]


def test_missing_file_invalid_yaml_and_unsafe_tags(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"config file not found: .*nope.yaml"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: invalid YAML at line 2"):
        load_config(bad)
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text("robot: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match=r"unsafe.yaml: invalid YAML .*python/object/apply"):
        load_config(unsafe)


def test_required_sections_and_exclusive_keys() -> None:
    with pytest.raises(ConfigError, match=r"reference: required section"):
        parse({"robot": BASE["robot"]})
    data = with_changes("robot.example", "panda")
    with pytest.raises(ConfigError, match=r"robot: give exactly one of 'urdf' .* or 'example'"):
        parse(data)
    with pytest.raises(ConfigError, match=r"controller.funnel: the funnel is a top-level section"):
        parse(with_changes("controller.funnel", {"rho_inf": 0.1}))


def test_configs_are_frozen() -> None:
    config = parse(BASE)
    with pytest.raises(AttributeError):
        config.name = "other"  # type: ignore[attr-defined]


def test_yaml_1_2_numbers_and_duplicate_keys(tmp_path: Path) -> None:
    text = "simulation:\n  dt: 1e-3\n  physics_dt: 5e-4\n" + yaml.safe_dump(BASE)
    good = tmp_path / "good.yaml"
    good.write_text(text)
    config = load_config(good)
    assert config.simulation.dt == 0.001 and config.simulation.physics_dt == 0.0005
    twice = tmp_path / "twice.yaml"
    twice.write_text(text.replace("  dt: 1e-3\n", "  dt: 1e-3\n  dt: 2e-3\n"))
    with pytest.raises(ConfigError, match=r"twice.yaml: duplicate key 'dt' at line 3 \(first at line 2\)"):
        load_config(twice)
    top = tmp_path / "top.yaml"
    top.write_text(text + "name: a\nname: b\n")
    with pytest.raises(ConfigError, match=r"top.yaml: duplicate key 'name'"):
        load_config(top)


def test_q0_not_finite_and_a_directory_as_config(tmp_path: Path) -> None:
    data = with_changes("robot.q0", [0.5, float("inf"), 1.3])
    del data["robot"]["x0"]
    with pytest.raises(ConfigError, match=r"robot.q0: not finite: \[0.5, inf, 1.3\]"):
        parse(data)
    with pytest.raises(ConfigError, match=r"config file .* is a directory, expected a YAML file"):
        load_config(tmp_path)


def test_fps_above_the_control_rate_is_lowered_to_it() -> None:
    data = with_changes("simulation.dt", 0.01)
    data["output"] = {"fps": 240}
    assert parse(data).output.fps == 100.0  # type: ignore[attr-defined]
    assert parse(with_changes("output.fps", 60)).output.fps == 60.0  # type: ignore[attr-defined]


def planar_urdf(tmp_path: Path, joints: int) -> Path:
    """A planar arm of ``joints`` revolute joints about z, links 0.5 m along x, tip frame ``ee``."""
    inertia = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    parts = ['<?xml version="1.0"?>', f'<robot name="planar{joints}">', '<link name="base"/>']
    for i in range(joints):
        parent = "base" if i == 0 else f"link{i - 1}"
        parts += [
            f'<joint name="joint{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>',
            f'<origin xyz="{0.0 if i == 0 else 0.5} 0 0"/><axis xyz="0 0 1"/>',
            '<limit lower="-3.1" upper="3.1" effort="100" velocity="10"/></joint>',
            f'<link name="link{i}"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>{inertia}</inertial></link>',
        ]
    parts += [f'<joint name="tip" type="fixed"><parent link="link{joints - 1}"/><child link="ee"/>']
    parts += ['<origin xyz="0.5 0 0"/></joint>', '<link name="ee"/>', "</robot>"]
    path = tmp_path / f"planar{joints}.urdf"
    path.write_text("\n".join(parts) + "\n")
    return path


def test_a_task_the_arm_cannot_span_is_an_error_before_the_run(tmp_path: Path) -> None:
    robot = {"urdf": str(planar_urdf(tmp_path, 4)), "ee_frame": "ee", "task": "xyz", "q0": [0.3, 0.4, 0.5, 0.6]}
    data = {"robot": robot, "reference": {"setpoints": [[1.0, 1.0, 0.0], [0.8, 1.2, 0.1]]}}
    message = (
        r"robot.task: task 'xyz' cannot be spanned by planar4: J has rank 2 < 3 at the start posture and the set "
        r"points \(2 postures\), so task row\(s\) z cannot move \(direction \[0.0, 0.0, [-]?1.0\]"
    )
    with pytest.raises(ConfigError, match=message):
        build_scenario(parse(data))  # type: ignore[arg-type]
    robot["task"] = "xy"  # the same arm on the task it spans builds
    data["reference"] = {"setpoints": [[1.0, 1.0]]}
    assert build_scenario(parse(data)).robot.task == "xy"  # type: ignore[arg-type]


def test_continuous_joints_take_one_angle_each_in_q0() -> None:
    import numpy as np

    from nsppc import Robot

    angles = [0.3, 2.9, 1.0, 0.5, 2.0, 0.1]
    robot = Robot.from_example("kinova", "j2s6s200_end_effector", "xyz")
    q = robot.integrate(robot.neutral(), np.array(angles))
    point = robot.task_position(q).tolist()
    data = {
        "robot": {"example": "kinova", "ee_frame": "j2s6s200_end_effector", "task": "xyz", "q0": angles},
        "reference": {"setpoints": [point]},
    }
    scenario = build_scenario(parse(data))  # type: ignore[arg-type]
    assert scenario.q0.shape == (9,) and np.allclose(scenario.q0[:2], [np.cos(0.3), np.sin(0.3)])
    data["robot"]["q0"] = angles[:5]  # type: ignore[index]
    message = (
        r"robot.q0: expected 9 values or 6 \(one per joint\) for kinova, got 5; continuous joints \(two numbers each "
        r"in q: cos, sin\): j2s6s200_joint_1, j2s6s200_joint_4, j2s6s200_joint_6"
    )
    with pytest.raises(ConfigError, match=message):
        build_scenario(parse(data))  # type: ignore[arg-type]


@pytest.mark.parametrize("controller", ["ppc", "pid_task", "impedance"])
def test_continuous_joints_take_one_angle_each_in_the_posture(controller: str) -> None:
    import numpy as np

    from nsppc import Robot

    angles = [0.3, 2.9, 1.0, 0.5, 2.0, 0.1]
    robot = Robot.from_example("kinova", "j2s6s200_end_effector", "xyz")
    q = robot.integrate(robot.neutral(), np.array(angles))
    posture = [0.2, 2.8, 1.1, 0.4, 2.1, -0.2]  # nv angles for nq = 9 numbers
    data = {
        "robot": {"example": "kinova", "ee_frame": "j2s6s200_end_effector", "task": "xyz", "q0": angles},
        "controller": {"type": controller, "posture": posture},
        "reference": {"setpoints": [robot.task_position(q).tolist()]},
    }
    scenario = build_scenario(parse(data))  # type: ignore[arg-type]
    scenario.controller.reset(0.0, scenario.q0, np.zeros(robot.nv))
    wanted = robot.integrate(robot.neutral(), np.array(posture))
    assert scenario.controller.posture.shape == (9,)  # type: ignore[attr-defined]
    np.testing.assert_allclose(scenario.controller.posture, wanted, atol=1e-15)  # type: ignore[attr-defined]
    np.testing.assert_allclose(scenario.controller.posture[:2], [np.cos(0.2), np.sin(0.2)])  # type: ignore[attr-defined]
    data["controller"]["posture"] = posture[:5]  # type: ignore[index]
    message = (
        r"^controller: posture: expected 9 values or 6 \(one per joint\) for kinova, got 5; continuous joints "
        r"\(two numbers each in q: cos, sin\): j2s6s200_joint_1, j2s6s200_joint_4, j2s6s200_joint_6$"
    )
    with pytest.raises(ConfigError, match=message):
        build_scenario(parse(data))  # type: ignore[arg-type]


def test_funnel_adapt_to_limits_is_a_boolean_off_by_default() -> None:
    assert parse(BASE).adapt_to_limits is False  # type: ignore[attr-defined]
    assert parse(with_changes("funnel.adapt_to_limits", True)).adapt_to_limits is True  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match=r"^funnel.adapt_to_limits: expected true or false, got 'yes'"):
        parse(with_changes("funnel.adapt_to_limits", "yes"))


def test_actuator_limits_and_the_velocity_estimate_reach_the_simulator_and_the_controller() -> None:
    import numpy as np

    data = with_changes("simulation.torque_rate_limit", [1000.0, 500.0, 2000.0])
    data["simulation"]["velocity_estimate"] = {"cutoff_hz": 40}
    config = parse(data)
    assert config.simulation.torque_rate_limit == (1000.0, 500.0, 2000.0)  # type: ignore[attr-defined]
    assert config.simulation.velocity_cutoff_hz == 40.0  # type: ignore[attr-defined]
    scenario = build_scenario(config)  # type: ignore[arg-type]
    np.testing.assert_array_equal(scenario.simulator.torque_rate_limit, [1000.0, 500.0, 2000.0])  # type: ignore[arg-type]
    assert scenario.simulator.velocity_cutoff_hz == 40.0
    assert scenario.controller.params.torque_rate_limit == (1000.0, 500.0, 2000.0)  # type: ignore[attr-defined]
    one = build_scenario(parse(with_changes("simulation.torque_rate_limit", 250)))  # type: ignore[arg-type]
    np.testing.assert_array_equal(one.simulator.torque_rate_limit, [250.0] * 3)  # type: ignore[arg-type]
    assert one.controller.params.torque_rate_limit == (250.0,) * 3  # type: ignore[attr-defined]
    default = build_scenario(parse(with_changes("simulation.dt", 0.001)))  # type: ignore[arg-type]
    assert default.simulator.torque_rate_limit is None and default.simulator.velocity_cutoff_hz is None
    assert default.controller.params.torque_rate_limit is None  # type: ignore[attr-defined]
    for value in ("none", None):
        assert parse(with_changes("simulation.velocity_estimate", value)).simulation.velocity_cutoff_hz is None  # type: ignore[attr-defined]
        assert parse(with_changes("simulation.torque_rate_limit", value)).simulation.torque_rate_limit is None  # type: ignore[attr-defined]
