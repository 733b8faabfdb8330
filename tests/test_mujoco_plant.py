"""The MuJoCo engine against the Pinocchio one: the same dynamics, the same closed-loop runs (issue 19)."""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import ROOT
from nsppc.config import load_config
from nsppc.errors import SimulationError
from nsppc.experiment import RunResult, build_scenario, run_scenario
from nsppc.model.robot import Robot
from nsppc.sim.disturbances import Disturbance, JointTorque, PointForce, Window
from nsppc.sim.mujoco_model import check_agreement, compile_plant
from nsppc.sim.obstacles import Obstacle
from nsppc.sim.simulator import Simulator

#: The engines' dynamics agree to this relative difference (issue 19; measured: ~1e-14).
DYNAMICS_TOL = 1e-10


def relative(got: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(got - expected)) / max(np.max(np.abs(expected)), 1e-300))


def mujoco_terms(mj_model: Any, q: np.ndarray, v: np.ndarray, body: str) -> tuple[np.ndarray, ...]:
    """MuJoCo's M(q), bias forces ``C q̇ + g`` and the world pose of ``body`` at ``(q, v)``."""
    data = mujoco.MjData(mj_model)
    data.qpos[:], data.qvel[:] = q, v
    mujoco.mj_forward(mj_model, data)
    inertia = np.zeros((mj_model.nv, mj_model.nv))
    mujoco.mj_fullM(mj_model, data, inertia)
    index = mj_model.body(body).id
    return inertia, data.qfrc_bias.copy(), data.xpos[index].copy(), data.xmat[index].reshape(3, 3).copy()


@pytest.mark.parametrize("name", ["planar", "panda"])
def test_inertia_bias_and_end_effector_pose_agree(name: str, request: pytest.FixtureRequest) -> None:
    robot: Robot = request.getfixturevalue(name)
    mj_model = compile_plant(robot)
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(19)
    for _ in range(10):
        q, v = rng.uniform(-2.0, 2.0, model.nq), rng.uniform(-3.0, 3.0, model.nv)
        inertia, bias, position, rotation = mujoco_terms(mj_model, q, v, robot.ee_frame)
        expected = pin.crba(model, data, q)
        expected = np.triu(expected) + np.triu(expected, 1).T
        assert relative(inertia, expected) < DYNAMICS_TOL
        assert relative(bias, pin.nonLinearEffects(model, data, q, v)) < DYNAMICS_TOL
        pin.forwardKinematics(model, data, q)
        pose = pin.updateFramePlacement(model, data, robot.frame_id)
        assert relative(position, pose.translation) < DYNAMICS_TOL
        assert np.max(np.abs(rotation - pose.rotation)) < DYNAMICS_TOL


def test_accelerations_agree_with_armature_and_every_kind_of_disturbance(panda: Robot) -> None:
    plant = panda.copy()
    plant.model.armature[:] = np.linspace(0.05, 0.4, plant.nv)  # the MuJoCo plant must carry it over
    disturbances: list[Disturbance] = [
        JointTorque(np.linspace(-2.0, 2.0, plant.nv), Window(0.0, 1.0)),
        PointForce("panda_link4", [0.02, -0.05, 0.1], [3.0, 20.0, -7.0], [0.5, 0.0, 1.0]),
        PointForce("panda_link6", [0.0, 0.03, 0.0], [-5.0, 0.0, 4.0]),
    ]
    engines = {e: Simulator(plant, 1e-3, engine=e, disturbances=disturbances) for e in ("pinocchio", "mujoco")}
    rng = np.random.default_rng(7)
    for t in (0.5, 1.5):  # with and without the joint torque
        q, v, tau = rng.uniform(-1.5, 1.5, 7), rng.uniform(-2.0, 2.0, 7), rng.uniform(-20.0, 20.0, 7)
        expected = engines["pinocchio"].acceleration(q, v, tau, t)
        assert relative(engines["mujoco"].acceleration(q, v, tau, t), expected) < DYNAMICS_TOL
        stepped = [engines[e].step(q, v, tau, t) for e in ("pinocchio", "mujoco")]
        assert np.max(np.abs(stepped[0][0] - stepped[1][0])) < 1e-12


def test_the_joint_inertias_carry_over_and_another_plant_is_refused(panda: Robot) -> None:
    plant = panda.copy(mass_scale=0.8, mass_scales=np.linspace(1.3, 0.7, 7).tolist())
    assert check_agreement(plant, compile_plant(plant), samples=5) < DYNAMICS_TOL
    moved = panda.copy()
    inertia = moved.model.inertias[3]
    moved.model.inertias[3] = pin.Inertia(inertia.mass, inertia.lever + 0.05, inertia.inertia)  # not the URDF's
    assert check_agreement(moved, compile_plant(moved), samples=5) < DYNAMICS_TOL  # as a payload would move it
    placed = panda.copy()
    placed.model.jointPlacements[3] = pin.SE3(np.eye(3), placed.model.jointPlacements[3].translation + 0.05)
    with pytest.raises(SimulationError, match="differs from its Pinocchio plant"):
        Simulator(placed, 1e-3, engine="mujoco")  # a joint where the URDF has none
    with pytest.raises(SimulationError, match="choose one of pinocchio, mujoco"):
        Simulator(panda, 1e-3, engine="bullet")  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match="need the mujoco engine"):
        Simulator(panda, 1e-3, obstacles=[Obstacle("box", [0.1, 0.1, 0.1], [0.5, 0.0, 0.5])])


def first_hold(name: str, engine: str) -> RunResult:
    """The first move and hold of a shipped scenario on ``engine``."""
    config = load_config(ROOT / "configs" / f"{name}.yaml")
    duration = config.reference.move_time + config.reference.hold_time
    simulation = dataclasses.replace(config.simulation, engine=engine, duration=duration)
    return run_scenario(build_scenario(dataclasses.replace(config, simulation=simulation)))


def hold_values(result: RunResult) -> list[float]:
    """Every number of every hold's metrics."""
    values = []
    for hold in result.metrics.to_json_dict()["holds"]:
        values += [float(x) for x in hold.values() if isinstance(x, (int, float)) and not isinstance(x, bool)]
    return values


@pytest.mark.parametrize("name", ["paper_planar_force", "panda_push"])
def test_the_shipped_pushes_run_the_same_on_both_engines(name: str) -> None:
    pinocchio, mujoco_run = first_hold(name, "pinocchio"), first_hold(name, "mujoco")
    assert mujoco_run.log.meta["engine"] == "mujoco"
    assert len(pinocchio.log) == len(mujoco_run.log) > 0
    assert np.max(np.linalg.norm(pinocchio.log.x - mujoco_run.log.x, axis=1)) < 1e-5  # [m]
    expected, got = hold_values(pinocchio), hold_values(mujoco_run)
    assert len(expected) == len(got) > 0
    assert np.max(np.abs(np.array(expected) - np.array(got))) < 1e-6  # 0.001 mm
