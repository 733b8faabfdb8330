"""One-step checks of the closed loop the control law is designed to produce (docs/derivation.md).

For a state inside the funnel, the commanded torque is applied to the exact plant with a random disturbance
τ_d; the resulting q̈ gives ż, ξ̇ and λ̇ by central differences, which must satisfy

    Mx ż = −(½Ṁx + Kp) z − L̇Pξ/ρ + J#ᵀ(τ̂ − τ_d)           (eq. 30, corrected)
    ξ̇   = L̇ z/ρ − k1 L̇ ξ                                    (eq. 28, corrected)
    Mλ λ̇ + (½Ṁλ + Kλ) λ + Zᵀ (Kv q̃ + ∂U/∂q) = −Zᵀ τ_d       (eq. 33, corrected)

with ``Kλ = 2ζω Mλ + Zᵀ D Z`` (``D``: the stiffness floor's damping) and ``U`` the joint-limit potential
(docs/derivation.md §6.1).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PANDA_READY
from nsppc import PPCController, PPCParams, Robot, Setpoints
from nsppc.control.nullspace import NullSpaceBasis
from nsppc.control.task import task_error


def closed_loop_residuals(robot: Robot, q0: np.ndarray, reference: Setpoints, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    controller = PPCController(robot, reference, PPCParams(observer="momentum", control_period=1e-3))
    n = robot.nv
    v0 = 0.1 * rng.standard_normal(n)
    controller.reset(0.0, q0, v0)
    controller.compute(0.0, q0, v0)
    t = 0.1
    q = robot.integrate(q0, 0.01 * rng.standard_normal(n))
    v = v0 + 0.05 * rng.standard_normal(n)
    command = controller.compute(t, q, v)
    assert command.diagnostics["inside"] == 1.0
    tau_d = 3.0 * rng.standard_normal(n)
    terms = robot.terms(q, v)
    qdd = np.linalg.solve(terms.M, command.tau - terms.C @ v - terms.g - tau_d)  # plant, eq. (1)
    funnel, p, plan = controller.funnel, controller.params, controller.plan
    assert funnel is not None and plan is not None

    def evaluate(s: float, Z_previous: np.ndarray | None = None):  # type: ignore[no-untyped-def]
        qq = robot.integrate(q, s * v + 0.5 * s**2 * qdd)
        vv = v + s * qdd
        tt = robot.terms(qq, vv)
        err = task_error(tt, plan.sample(t + s))
        rho, rho_dot, _ = funnel.rho(t + s)
        xi, slope, _, _ = funnel.transform(err.e, rho)
        z = err.edot - (err.e * rho_dot / rho - p.k1 * rho * xi)
        basis = NullSpaceBasis(p.singularity)
        if Z_previous is not None:
            basis.decompose(tt.M, tt.Minv, tt.C + tt.C.T, err.J, err.Jdot, vv)  # prime with the same span
            basis._previous = Z_previous
        dec = basis.decompose(tt.M, tt.Minv, tt.C + tt.C.T, err.J, err.Jdot, vv)
        return z, xi, slope, rho, dec, qq

    h = 1e-6
    z, xi, slope, rho, dec, _ = evaluate(0.0, controller.null_space_basis)
    zp, xip, _, _, decp, _ = evaluate(h, dec.Z)
    zm, xim, _, _, decm, _ = evaluate(-h, dec.Z)
    z_dot, xi_dot, lam_dot = (zp - zm) / (2 * h), (xip - xim) / (2 * h), (decp.lam - decm.lam) / (2 * h)
    Kp = p.kp_rate * dec.Mx
    tau_hat = np.asarray(command.diagnostics["tau_hat"])
    task_rhs = -(0.5 * dec.Mx_dot + Kp) @ z - slope * controller.P * xi / rho + dec.Jsharp.T @ (tau_hat - tau_d)
    xi_rhs = slope * z / rho - p.k1 * slope * xi
    gains = controller.posture_gains
    assert gains is not None
    Klam = 2 * p.null_damping * p.null_frequency * dec.Mlam + dec.Z.T @ np.diag(gains.D_floor) @ dec.Z
    q_tilde = robot.difference(controller.posture, q)
    spring = gains.Kv @ q_tilde + gains.limit_force(q_tilde)[1]
    null_lhs = dec.Mlam @ lam_dot + (0.5 * dec.Mlam_dot + Klam) @ dec.lam + dec.Z.T @ spring
    return {
        "task": float(np.linalg.norm(dec.Mx @ z_dot - task_rhs) / np.linalg.norm(task_rhs)),
        "xi": float(np.linalg.norm(xi_dot - xi_rhs) / np.linalg.norm(xi_rhs)),
        "null": float(np.linalg.norm(null_lhs + dec.Z.T @ tau_d) / np.linalg.norm(dec.Z.T @ tau_d)),
    }


def test_closed_loop_of_the_planar_arm(planar: Robot) -> None:
    q0 = np.array([0.3, 0.8, 0.6])
    x0 = planar.task_position(q0)
    residuals = closed_loop_residuals(planar, q0, Setpoints([x0 + [0.2, -0.1]]), seed=1)
    for name, value in residuals.items():
        assert value < 1e-5, (name, value)


@pytest.mark.parametrize("task", ["xyz", "pose"])
def test_closed_loop_of_the_panda(task: str) -> None:
    robot = Robot.from_example("panda", task=task)  # type: ignore[arg-type]
    x0 = robot.task_position(PANDA_READY)
    orientations = [[0.2, -0.1, 0.3]] if task == "pose" else None
    reference = Setpoints([x0 + [0.1, 0.05, -0.05]], orientations=orientations)
    residuals = closed_loop_residuals(robot, PANDA_READY, reference, seed=2)
    for name, value in residuals.items():
        assert value < 1e-5, (name, value)
