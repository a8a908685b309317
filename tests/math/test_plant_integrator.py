"""The integrator: invariants of torque-free tumbling, convergence against solve_ivp, split invariance, save/restore."""

import math
import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_plant import PlantParameters, QuadrotorPlant
from fmu_plant.integrator import substep_count
from rigid_body import angular_acceleration, inertia_and_inverse, rotation_rate

# Asymmetric, non-diagonal inertia (principal moments about 0.0116, 0.0151, 0.0223 kg·m²).
FULL_J = ((0.012, 0.0008, -0.0005), (0.0008, 0.015, 0.0011), (-0.0005, 0.0011, 0.022))


def _orthogonality_error(R):
    """max |RᵀR - I| entry, in plain floats (cheap enough to call at every step)."""
    worst = 0.0
    for i in range(3):
        for j in range(i, 3):
            d = R[0][i] * R[0][j] + R[1][i] * R[1][j] + R[2][i] * R[2][j] - (1.0 if i == j else 0.0)
            worst = max(worst, abs(d))
    return worst


# ---------------------------------------------------------------- sub-step count


def test_substep_count():
    assert substep_count(1e-4, 1e-3) == 1
    assert substep_count(1e-3, 1e-3) == 1
    assert substep_count(1.0000001e-3, 1e-3) == 2
    assert substep_count(0.0105, 1e-3) == 11
    assert substep_count(0.1, 1e-3) == 100
    assert substep_count(0.01, 1e-3) == 10
    # spans that are multiples of h_max up to round-off get exactly that many sub-steps
    for k in range(1, 2001):
        assert substep_count(k * 1e-3, 1e-3) == k
        assert substep_count(k * 0.001, 0.001) == k
        assert substep_count(k / 3.0 * 0.003, 0.001) == k


# ---------------------------------------------------------------- invariants


@pytest.mark.slow
def test_torque_free_tumbling_conserves_energy_and_angular_momentum():
    """40 s of torque-free tumbling with an asymmetric J, at every step of h = max_substep = 1 ms."""
    params = PlantParameters(inertia=FULL_J)
    plant = QuadrotorPlant(params)
    w0 = (3.0, -2.0, 5.0)
    plant.reset(euler=(0.3, 0.2, -1.0), omega=w0)
    E0 = plant.rotational_energy
    L0 = np.array(plant.angular_momentum_W)
    worst_orthogonality = 0.0
    worst_norm = 0.0
    w_far = 0.0
    h = params.max_substep
    steps = round(40.0 / h)
    for _ in range(steps):
        plant.advance(h, 0.0, (0.0, 0.0, 0.0))
        worst_orthogonality = max(worst_orthogonality, _orthogonality_error(plant.R_WB))
        qw, qx, qy, qz = plant.q_WB
        worst_norm = max(worst_norm, abs(qw * qw + qx * qx + qy * qy + qz * qz - 1.0))
        w_far = max(w_far, math.dist(plant.w_B, w0))
    assert plant.time == 40.0  # 40000 steps of 1 ms, compensated summation
    energy_error = abs(plant.rotational_energy - E0) / E0
    momentum_error = np.linalg.norm(np.array(plant.angular_momentum_W) - L0) / np.linalg.norm(L0)
    print(f"energy {energy_error:.1e}, momentum {momentum_error:.1e}, |RᵀR-I| {worst_orthogonality:.1e}")
    assert energy_error < 1e-9
    assert momentum_error < 1e-9
    assert worst_orthogonality < 1e-12
    assert worst_norm < 1e-14
    # the motion is a real tumble, not a near-steady spin
    assert w_far > 1.0


# ---------------------------------------------------------------- convergence against solve_ivp

MANOEUVRE_PARAMS = dict(mass=1.2, inertia=FULL_J, thrust_coefficient=1.0, gravity=9.81)
X0_EULER = (0.2, -0.1, 0.5)
X0_V = (1.0, -0.5, 0.2)
X0_W = (0.5, -0.3, 0.2)
SPAN = 10.0


def _inputs(t, hover):
    """An aggressive open-loop manoeuvre: thrust 0.1-1.9 hover, body rates up to ~16 rad/s."""
    thrust = hover * (1.0 + 0.6 * math.sin(1.3 * t) + 0.3 * math.sin(3.7 * t + 0.5))
    torque = (0.3 * math.sin(2.0 * t), 0.25 * math.cos(1.7 * t + 0.3), 0.1 * math.sin(0.9 * t + 1.0))
    return thrust, torque


def _reference_rhs(params):
    """f1-f3 with the attitude as the 9 entries of R (no quaternions), in plain floats."""
    m, g, kT = params.mass, params.gravity, params.thrust_coefficient
    J, Ji = inertia_and_inverse(params.inertia)

    def rhs(t, y, T, tau):
        s = y.tolist()
        R, w = s[6:15], s[15:18]
        a = kT * T / m
        return s[3:6] + [a * R[2], a * R[5], a * R[8] - g] + rotation_rate(R, w) + angular_acceleration(J, Ji, w, tau)

    return rhs


def _initial_R():
    roll, pitch, yaw = X0_EULER
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


_REFERENCES = {}


def _reference(h):
    """Positions at t = k h (and the final R) by DOP853, rtol 1e-12, one solve per hold interval."""
    if h not in _REFERENCES:
        params = PlantParameters(**MANOEUVRE_PARAMS)
        rhs = _reference_rhs(params)
        y = np.concatenate([(0.0, 0.0, 0.0), X0_V, _initial_R().ravel(), X0_W])
        positions = [y[:3].copy()]
        for k in range(round(SPAN / h)):
            T, tau = _inputs(k * h, params.hover_thrust)
            sol = solve_ivp(rhs, (k * h, (k + 1) * h), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(T, tau))
            y = sol.y[:, -1]
            positions.append(y[:3].copy())
        _REFERENCES[h] = (np.array(positions), y[6:15].reshape(3, 3), y[15:18])
    return _REFERENCES[h]


def _run_plant(h, max_substep=None):
    extra = {} if max_substep is None else {"max_substep": max_substep}
    params = PlantParameters(**MANOEUVRE_PARAMS, **extra)
    plant = QuadrotorPlant(params)
    plant.reset(velocity=X0_V, euler=X0_EULER, omega=X0_W)
    positions = [plant.p_W]
    w_max = 0.0
    for k in range(round(SPAN / h)):
        T, tau = _inputs(k * h, params.hover_thrust)
        plant.advance(h, T, tau)
        positions.append(plant.p_W)
        w_max = max(w_max, math.hypot(*plant.w_B))
    return np.array(positions), plant, w_max


@pytest.mark.slow
@pytest.mark.parametrize("h", [0.01, 0.0037, 0.001])
def test_position_error_below_a_micrometre_for_master_steps_up_to_10ms(h):
    ref_positions, ref_R, ref_w = _reference(h)
    positions, plant, w_max = _run_plant(h)
    error = float(np.abs(positions - ref_positions).max())
    print(f"h = {h}: max position error {error:.2e} m, |ω| up to {w_max:.1f} rad/s")
    assert w_max > 10.0, "the manoeuvre should be aggressive"
    assert float(np.abs(ref_positions).max()) > 100.0
    assert error < 1e-6
    np.testing.assert_allclose(plant.R_WB, ref_R, atol=1e-6)
    np.testing.assert_allclose(plant.w_B, ref_w, atol=1e-5)


def test_convergence_order_on_the_manoeuvre():
    """Same 40 ms hold intervals, sub-steps of 5, 2.5, 1.25 ms: the error falls by about 2⁴ per halving."""
    H = 0.04
    ref_positions, _, _ = _reference(H)
    substeps = [H / n for n in (8, 16, 32)]
    errors = []
    for h in substeps:
        positions, _, _ = _run_plant(H, max_substep=h)
        errors.append(float(np.abs(positions - ref_positions).max()))
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    print("errors", errors, "orders", orders)
    # the reference (rtol 1e-12) is good to about 2e-10 m here, well below the smallest error
    assert errors[-1] > 5e-9
    for p in orders:
        assert 3.7 < p < 4.3


def test_convergence_order_with_constant_inputs():
    """2 s of thrust and torque held constant (no hold boundaries): final-state error against
    DOP853 at rtol 1e-13, sub-steps 20, 10, 5, 2.5 ms; the order approaches 4."""
    params = PlantParameters(**MANOEUVRE_PARAMS)
    T, tau, w0 = 15.0, (0.05, -0.03, 0.02), (3.0, -4.0, 5.0)
    y0 = np.concatenate([(0.0, 0.0, 0.0), X0_V, _initial_R().ravel(), w0])
    sol = solve_ivp(_reference_rhs(params), (0.0, 2.0), y0, method="DOP853", rtol=1e-13, atol=1e-13, args=(T, tau))
    y_ref = sol.y[:, -1]
    errors = []
    for n in (100, 200, 400, 800):
        plant = QuadrotorPlant(PlantParameters(**MANOEUVRE_PARAMS, max_substep=2.0 / n))
        plant.reset(velocity=X0_V, euler=X0_EULER, omega=w0)
        plant.advance(2.0, T, tau)
        errors.append(
            max(
                float(np.abs(np.array(plant.p_W) - y_ref[:3]).max()),
                float(np.abs(np.array(plant.R_WB).ravel() - y_ref[6:15]).max()),
                float(np.abs(np.array(plant.w_B) - y_ref[15:18]).max()),
            )
        )
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    print("errors", errors, "orders", orders)
    assert errors[-1] > 1e-9
    for p in orders:
        assert 3.85 < p < 4.15


# ---------------------------------------------------------------- split invariance and save / restore


def _tumbling_plant(**kwargs):
    plant = QuadrotorPlant(PlantParameters(inertia=FULL_J, **kwargs))
    plant.reset(position=(1.0, -2.0, 3.0), velocity=(0.5, 0.1, -0.2), euler=(0.4, -0.3, 2.0), omega=(3.0, -4.0, 5.0))
    return plant


INPUTS = (14.0, (0.02, -0.01, 0.03), (0.3, -0.1, 0.2), (0.001, 0.0, -0.002))


@pytest.mark.parametrize("max_substep", [1e-3, 2.5e-3, 1e-2])
def test_result_does_not_depend_on_how_a_span_is_split(max_substep):
    one = _tumbling_plant(max_substep=max_substep)
    one.advance(0.1, *INPUTS)
    ten = _tumbling_plant(max_substep=max_substep)
    for _ in range(10):
        ten.advance(0.01, *INPUTS)
    mixed = _tumbling_plant(max_substep=max_substep)
    for h in (0.05, 0.02, 0.03):
        mixed.advance(h, *INPUTS)
    for other in (ten, mixed):
        np.testing.assert_allclose(other.p_W, one.p_W, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(other.v_W, one.v_W, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(other.q_WB, one.q_WB, rtol=0, atol=1e-14)
        np.testing.assert_allclose(other.w_B, one.w_B, rtol=1e-14, atol=1e-14)
        assert other.time == pytest.approx(0.1, abs=1e-15)


def test_splits_off_the_substep_grid_agree_to_integration_accuracy():
    one = _tumbling_plant()
    one.advance(0.1, *INPUTS)
    odd = _tumbling_plant()
    for h in (0.0333, 0.0667):
        odd.advance(h, *INPUTS)
    np.testing.assert_allclose(odd.p_W, one.p_W, atol=1e-10)
    np.testing.assert_allclose(odd.q_WB, one.q_WB, atol=1e-10)
    assert max(abs(a - b) for a, b in zip(odd.w_B, one.w_B)) > 0.0  # different sub-steps, not bit-equal


def test_get_set_state_continues_bit_identically():
    plant = _tumbling_plant(thrust_max=20.0, torque_bound=0.05)
    plant.advance(0.0137, *INPUTS)
    saved = pickle.loads(pickle.dumps(plant.get_state()))
    outputs_at_save = plant.outputs()
    plant.advance(0.05, 30.0, (0.1, 0.0, -0.1))
    first = (plant.get_state(), plant.outputs())
    # restore into the same plant, and into a fresh one
    plant.set_state(saved)
    assert plant.get_state() == saved
    assert plant.outputs() == outputs_at_save  # latched inputs are part of the state
    assert plant.inputs == INPUTS
    plant.advance(0.05, 30.0, (0.1, 0.0, -0.1))
    fresh = _tumbling_plant(thrust_max=20.0, torque_bound=0.05)
    fresh.advance(0.3, 1.0, (0.0, 0.0, 0.0))
    fresh.set_state(saved)
    assert fresh.outputs() == outputs_at_save
    fresh.advance(0.05, 30.0, (0.1, 0.0, -0.1))
    assert (plant.get_state(), plant.outputs()) == first
    assert (fresh.get_state(), fresh.outputs()) == first


def test_long_span_in_one_call_matches_many_calls():
    one = _tumbling_plant()
    one.advance(2.0, *INPUTS)
    many = _tumbling_plant()
    for _ in range(2000):
        many.advance(0.001, *INPUTS)
    np.testing.assert_allclose(many.p_W, one.p_W, rtol=1e-12)
    np.testing.assert_allclose(many.q_WB, one.q_WB, atol=1e-12)
    np.testing.assert_allclose(many.w_B, one.w_B, rtol=1e-12)


def test_time_varying_actuator_path_matches_the_constant_one():
    """The path a stateful actuator model takes (substep() at every sub-step) integrates the same
    equations: with a constant wrench it must reproduce the ideal actuator bit for bit."""
    from fmu_plant.actuators import IdealActuator

    class SampledIdeal(IdealActuator):
        time_invariant = False
        calls = 0

        def substep(self, h):
            SampledIdeal.calls += 1
            return super().substep(h)

    ideal = _tumbling_plant(torque_bound=0.025)
    sampled = _tumbling_plant(torque_bound=0.025)
    sampled._actuator = SampledIdeal(sampled.params)
    x0 = ideal.get_state()
    sampled.set_state(x0)
    for h in (0.0105, 0.0007, 0.02):
        ideal.advance(h, *INPUTS)
        sampled.advance(h, *INPUTS)
    assert SampledIdeal.calls == 11 + 1 + 20
    assert sampled.get_state() == ideal.get_state()
    assert sampled.specific_force_B == ideal.specific_force_B
