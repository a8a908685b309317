"""Dynamics f1-f3 against an independent numpy transcription; closed-form motions; limits, drag, outputs."""

import math

import numpy as np
import pytest

from fmu_plant import PlantParameters, QuadrotorPlant
from fmu_plant.dynamics import AppliedInputs, RigidBodyState, accelerations, derivative, specific_force
from fmu_plant.rotations import euler_to_matrix, quat_exp, quat_multiply, quat_to_matrix, so3_exp

FULL_J = ((0.012, 0.0008, -0.0005), (0.0008, 0.015, 0.0011), (-0.0005, 0.0011, 0.022))
E3 = np.array([0.0, 0.0, 1.0])


def _random_state(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return RigidBodyState(
        tuple(rng.normal(size=3)),
        tuple(rng.normal(size=3) * 3),
        tuple(float(c) for c in q),
        tuple(rng.normal(size=3) * 4),
    )


def _numpy_derivative(state, inputs, params):
    """Paper eqs. f1-f3 plus drag, transcribed directly with numpy (R from q, J⁻¹ by solve)."""
    m, g, kT = params.mass, params.gravity, params.thrust_coefficient
    J = np.array(params.inertia)
    R = np.array(quat_to_matrix(state.q_WB))
    v = np.array(state.v_W)
    w = np.array(state.w_B)
    T, tau, fd, td = inputs
    f_drag = -R @ np.diag(params.drag_coefficients) @ R.T @ v
    t_drag = -np.diag(params.angular_drag_coefficients) @ w
    p_dd = (kT * T * R @ E3 - m * g * E3 + np.array(fd) + f_drag) / m
    w_d = np.linalg.solve(J, -np.cross(w, J @ w) + np.array(tau) + np.array(td) + t_drag)
    S = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return p_dd, w_d, R @ S


@pytest.mark.parametrize("drag", [False, True])
def test_derivative_matches_independent_transcription(drag):
    extra = {"drag_coefficients": (0.3, 0.5, 0.9), "angular_drag_coefficients": (0.01, 0.02, 0.005)} if drag else {}
    params = PlantParameters(mass=1.3, inertia=FULL_J, thrust_coefficient=2.5, gravity=9.7, **extra)
    rng = np.random.default_rng(10)
    for _ in range(30):
        state = _random_state(rng)
        inputs = AppliedInputs(
            float(rng.uniform(0, 10)),
            tuple(rng.normal(size=3) * 0.1),
            tuple(rng.normal(size=3)),
            tuple(rng.normal(size=3) * 0.05),
        )
        d = derivative(state, inputs, params)
        p_dd, w_d, R_dot = _numpy_derivative(state, inputs, params)
        assert d.p_W == state.v_W
        np.testing.assert_allclose(d.v_W, p_dd, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(d.w_B, w_d, rtol=1e-12, atol=1e-12)
        # q̇ = ½ q ⊗ (0, ω) must be the quaternion form of Ṙ = R S(ω): d/dt R(q) by central differences
        eps = 1e-7
        qp = tuple(c + eps * dc for c, dc in zip(state.q_WB, d.q_WB))
        qm = tuple(c - eps * dc for c, dc in zip(state.q_WB, d.q_WB))
        R_dot_fd = (np.array(quat_to_matrix(qp)) - np.array(quat_to_matrix(qm))) / (2 * eps)
        np.testing.assert_allclose(R_dot_fd, R_dot, atol=1e-7)
        # the specific force is Rᵀ (p̈ + g e3)
        R = np.array(quat_to_matrix(state.q_WB))
        np.testing.assert_allclose(specific_force(state, inputs, params), R.T @ (p_dd + 9.7 * E3), atol=1e-13)


def test_one_tiny_step_follows_the_derivative():
    params = PlantParameters(inertia=FULL_J, drag_coefficients=(0.2, 0.3, 0.4))
    plant = QuadrotorPlant(params)
    plant.reset(position=(1.0, 2.0, 3.0), velocity=(0.5, -1.0, 2.0), euler=(0.3, -0.4, 1.2), omega=(2.0, -1.0, 3.0))
    x0 = plant.get_state()[4]
    state = RigidBodyState(x0[0:3], x0[3:6], x0[6:10], x0[10:13])
    inputs = AppliedInputs(12.0, (0.02, -0.01, 0.005), (0.5, 0.0, -0.3), (0.0, 0.001, 0.0))
    d = derivative(state, inputs, params)
    h = 1e-6
    plant.advance(h, *inputs)
    x1 = plant.get_state()[4]
    fd = [(b - a) / h for a, b in zip(x0, x1)]
    expected = list(d.p_W) + list(d.v_W) + list(d.q_WB) + list(d.w_B)
    np.testing.assert_allclose(fd, expected, rtol=1e-5, atol=1e-5)


# ---------------------------------------------------------------- closed-form motions


def _plant(**kwargs):
    params = PlantParameters(**{"mass": 1.4, "inertia": FULL_J, "thrust_coefficient": 0.8, **kwargs})
    return QuadrotorPlant(params), params


def test_free_fall():
    plant, params = _plant()
    p0, v0 = np.array([1.0, -2.0, 30.0]), np.array([3.0, 1.0, 5.0])
    # spinning body, no thrust: the translation must not care
    plant.reset(position=p0, velocity=v0, euler=(0.5, 0.2, -0.7), omega=(4.0, -3.0, 6.0))
    for k in range(1, 101):
        plant.advance(0.05, 0.0, (0.0, 0.0, 0.0))
        t = 0.05 * k
        # exact up to the round-off of 5000 sub-steps
        np.testing.assert_allclose(plant.p_W, p0 + v0 * t - 0.5 * params.gravity * t * t * E3, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(plant.v_W, v0 - params.gravity * t * E3, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(plant.specific_force_B, (0.0, 0.0, 0.0), atol=1e-12)
    assert plant.time == pytest.approx(5.0, abs=1e-12)


def test_hover_holds_position():
    plant, params = _plant()
    plant.reset(position=(0.5, -0.5, 2.0), euler=(0.0, 0.0, 1.1))
    T = params.mass * params.gravity / params.thrust_coefficient
    assert T == pytest.approx(params.hover_thrust, rel=1e-15)
    for _ in range(100):
        plant.advance(0.1, T, (0.0, 0.0, 0.0))
        np.testing.assert_allclose(plant.p_W, (0.5, -0.5, 2.0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.v_W, (0.0, 0.0, 0.0), rtol=0, atol=1e-13)
        np.testing.assert_allclose(plant.w_B, (0.0, 0.0, 0.0), rtol=0, atol=0)
    np.testing.assert_allclose(plant.rpy, (0.0, 0.0, 1.1), atol=1e-15)
    # the accelerometer reads +g along the body z axis in hover
    np.testing.assert_allclose(plant.specific_force_B, (0.0, 0.0, params.gravity), atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_constant_torque_about_a_principal_axis_spins_up_exactly(axis):
    """ω = ω0 + (τ/λ) t and angle = ω0 t + ½ (τ/λ) t² about the principal axis u, to round-off.

    (Kept to about one turn: about the intermediate axis, round-off grows like e^(k·angle).)
    """
    plant, params = _plant()
    moments, vectors = np.linalg.eigh(np.array(params.inertia))
    u = vectors[:, axis]
    alpha = 0.15 / moments[axis]
    w0 = 0.7
    plant.reset(euler=(0.2, -0.3, 0.4), omega=tuple(w0 * u))
    q0 = plant.q_WB
    for k in range(1, 51):
        plant.advance(0.02, 0.0, tuple(0.15 * u))
        t = 0.02 * k
        np.testing.assert_allclose(plant.w_B, (w0 + alpha * t) * u, rtol=1e-13, atol=1e-14)
        angle = w0 * t + 0.5 * alpha * t * t
        q = quat_multiply(q0, quat_exp(tuple(angle * u)))
        np.testing.assert_allclose(plant.R_WB, quat_to_matrix(q), rtol=0, atol=1e-13)
    assert angle > math.pi


def test_tilted_thrust_at_fixed_attitude_accelerates_uniformly():
    plant, params = _plant()
    euler = (0.4, -0.25, 0.9)
    p0, v0 = np.array([0.0, 1.0, 2.0]), np.array([-1.0, 0.5, 0.0])
    plant.reset(position=p0, velocity=v0, euler=euler)
    T = 25.0
    R = np.array(euler_to_matrix(euler))
    a = params.thrust_coefficient * T / params.mass * R @ E3 - params.gravity * E3
    for k in range(1, 41):
        plant.advance(0.05, T, (0.0, 0.0, 0.0))
        t = 0.05 * k
        np.testing.assert_allclose(plant.p_W, p0 + v0 * t + 0.5 * a * t * t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.v_W, v0 + a * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plant.R_WB, R, atol=1e-15)
    np.testing.assert_allclose(plant.rpy, euler, atol=1e-14)
    np.testing.assert_allclose(
        plant.specific_force_B, (0.0, 0.0, params.thrust_coefficient * T / params.mass), atol=1e-12
    )
    p_dd, w_dd = plant.accelerations()
    np.testing.assert_allclose(p_dd, a, atol=1e-13)
    np.testing.assert_allclose(w_dd, (0.0, 0.0, 0.0), atol=0)


def test_disturbance_force_and_torque():
    plant, params = _plant()
    J = np.array(params.inertia)
    u = np.linalg.eigh(J)[1][:, 1]
    f = np.array([0.3, -0.2, 1.1])
    plant.reset(euler=(0.1, 0.2, 0.3))
    plant.advance(2.0, 0.0, (0.0, 0.0, 0.0), disturbance_force=f, disturbance_torque=tuple(0.01 * u))
    a = f / params.mass - params.gravity * E3
    np.testing.assert_allclose(plant.p_W, 0.5 * a * 4.0, atol=1e-12)
    np.testing.assert_allclose(plant.w_B, 0.01 / np.linalg.eigh(J)[0][1] * 2.0 * u, atol=1e-12)
    R = np.array(plant.R_WB)
    np.testing.assert_allclose(plant.specific_force_B, R.T @ f / params.mass, atol=1e-12)


# ---------------------------------------------------------------- actuator limits and drag


def test_thrust_limits_clip_the_applied_thrust():
    plant, params = _plant(thrust_min=2.0, thrust_max=20.0)
    kT_m = params.thrust_coefficient / params.mass
    for command, applied in [(50.0, 20.0), (-3.0, 2.0), (10.0, 10.0)]:
        plant.reset()
        plant.advance(1.0, command, (0.0, 0.0, 0.0))
        assert plant.applied_wrench[0] == applied
        assert plant.inputs[0] == command
        assert plant.v_W[2] == pytest.approx(kT_m * applied - params.gravity, abs=1e-12)
        assert plant.specific_force_B[2] == pytest.approx(kT_m * applied, abs=1e-12)


def test_torque_bound_clips_each_axis():
    J = ((0.01, 0, 0), (0, 0.02, 0), (0, 0, 0.025))
    plant, _ = _plant(inertia=J, torque_bound=(0.1, None, 0.05))
    plant.advance(0.5, 0.0, (0.3, -0.7, -0.2))
    assert plant.applied_wrench[1] == (0.1, -0.7, -0.05)
    # diagonal J and a torque that is not along one axis: check the rate of the unbounded axis only at t=0
    plant.reset()
    plant.advance(1e-6, 0.0, (0.3, -0.7, -0.2))
    np.testing.assert_allclose(np.array(plant.w_B) / 1e-6, (0.1 / 0.01, -0.7 / 0.02, -0.05 / 0.025), rtol=1e-6)


def test_default_plant_has_no_limits():
    plant, _ = _plant()
    plant.advance(0.01, 1e6, (1e3, -1e3, 1e3))
    assert plant.applied_wrench == (1e6, (1e3, -1e3, 1e3))


def test_linear_drag_decays_the_body_velocity_exponentially():
    d = (0.5, 1.0, 2.0)
    plant, params = _plant(gravity=0.0, drag_coefficients=d)
    euler = (0.3, 0.5, -1.0)
    R = np.array(euler_to_matrix(euler))
    v0_B = np.array([3.0, -2.0, 1.0])
    plant.reset(velocity=R @ v0_B, euler=euler)
    for k in range(1, 21):
        plant.advance(0.1, 0.0, (0.0, 0.0, 0.0))
        t = 0.1 * k
        v_B = v0_B * np.exp(-np.array(d) * t / params.mass)
        p_B = v0_B * params.mass / np.array(d) * (1.0 - np.exp(-np.array(d) * t / params.mass))
        np.testing.assert_allclose(R.T @ np.array(plant.v_W), v_B, rtol=1e-11, atol=0)
        np.testing.assert_allclose(R.T @ np.array(plant.p_W), p_B, rtol=1e-11, atol=0)
    # drag is an aerodynamic force: the accelerometer sees it
    np.testing.assert_allclose(plant.specific_force_B, -np.array(d) * v_B / params.mass, rtol=1e-11)


def test_angular_drag_decays_a_principal_spin_exponentially():
    J = ((0.01, 0, 0), (0, 0.02, 0), (0, 0, 0.025))
    plant, _ = _plant(inertia=J, angular_drag_coefficients=(0.0, 0.0, 0.004))
    plant.reset(omega=(0.0, 0.0, 10.0))
    plant.advance(3.0, 0.0, (0.0, 0.0, 0.0))
    assert plant.w_B[2] == pytest.approx(10.0 * math.exp(-0.004 / 0.025 * 3.0), rel=1e-12)
    # angle = ∫ω = 10 τ (1 - e^{-t/τ}), τ = J/d
    tau = 0.025 / 0.004
    angle = 10.0 * tau * (1.0 - math.exp(-3.0 / tau))
    np.testing.assert_allclose(plant.R_WB, so3_exp((0.0, 0.0, angle)), atol=1e-11)


def test_accelerations_helper_matches_plant_outputs():
    params = PlantParameters(inertia=FULL_J)
    state = RigidBodyState((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    p_dd, w_dd = accelerations(state, AppliedInputs(9.81), params)
    np.testing.assert_allclose(p_dd, (0.0, 0.0, 0.0), atol=1e-15)
    J = np.array(FULL_J)
    w = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(w_dd, np.linalg.solve(J, -np.cross(w, J @ w)), rtol=1e-12)


def test_outputs_bundle():
    plant, _ = _plant()
    plant.reset(position=(1.0, 2.0, 3.0), velocity=(0.1, 0.2, 0.3), euler=(0.1, 0.2, 0.3), omega=(0.3, 0.2, 0.1))
    plant.advance(0.02, 10.0, (0.001, 0.0, 0.0))
    out = plant.outputs()
    assert out.time == plant.time == 0.02
    assert out.p_W == plant.p_W and out.v_W == plant.v_W and out.w_B == plant.w_B
    assert out.q_WB == plant.q_WB and out.R_WB == plant.R_WB and out.rpy == plant.rpy
    assert out.specific_force_B == plant.specific_force_B
    np.testing.assert_allclose(quat_to_matrix(out.q_WB), out.R_WB, atol=0)
    np.testing.assert_allclose(euler_to_matrix(out.rpy), out.R_WB, atol=1e-15)
