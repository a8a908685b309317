"""Quadrotor input map, yaw about the thrust axis, feasibility, and parameter/measurement checks."""

import math

import numpy as np
import pytest

from continuous_loop import INERTIA, rotation_x, rotation_z, skew
from fmu_controller.errors import InfeasibleReferenceError, ParameterError
from fmu_controller.feasibility import check_feasibility
from fmu_controller.quadrotor import (
    ControllerGains,
    MeasurementError,
    QuadrotorController,
    VehicleParameters,
    validate_measurement,
)
from fmu_controller.references import make_reference
from fmu_controller.yaw import yaw_about_thrust_axis

VEHICLE = VehicleParameters(mass=1.3, inertia=INERTIA, k_T=0.9, gravity=9.81)


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def test_input_map_gives_the_thrust_propelled_dynamics():
    """With T, τ applied to f1-f3: v̇ = a n - g e3 - ... and ω̇3 = n × α, ω̇_z = τ3 (docs/controller.md, section 2)."""
    rng = np.random.default_rng(2)
    controller = QuadrotorController(VEHICLE, ControllerGains())
    reference = make_reference("figure8", center=(0, 0, 1), size=1.0, period=9.0, yaw=0.3)
    J = np.array(INERTIA)
    for _ in range(100):
        R = random_rotation(rng)
        if R[2, 2] < -0.95:
            continue
        w = rng.normal(size=3) * 2
        pos, vel = rng.normal(size=3) * 3, rng.normal(size=3)
        t = rng.uniform(0, 9)
        ref = reference.sample(t)
        c = controller.compute(pos, vel, tuple(R.ravel()), tuple(w), ref)
        # translational: m p̈ = k_T T n - m g e3, so p̈ - p̈_d = a n - g(t)
        acc = VEHICLE.k_T * c.thrust * R[:, 2] / VEHICLE.mass - np.array([0, 0, VEHICLE.gravity])
        assert np.allclose(acc - ref.acceleration, c.a * R[:, 2] - (np.array(ref.acceleration) + [0, 0, 9.81]))
        # rotational: ω̇ from f3 with the torque, then ω̇3 = d/dt(Π(n) R ω)
        w_dot = np.linalg.solve(J, -np.cross(w, J @ w) + np.array(c.torque))
        assert w_dot[2] == pytest.approx(c.tau3, abs=1e-9 * (1 + abs(c.tau3)))
        n = R[:, 2]
        R_dot = R @ skew(w)
        n_dot = R_dot[:, 2]
        Rw = R @ w
        Rw_dot = R_dot @ w + R @ w_dot
        w3_dot = Rw_dot - n_dot * (n @ Rw) - n * (n_dot @ Rw + n @ Rw_dot)
        assert np.allclose(w3_dot, np.cross(n, c.alpha), atol=1e-9 * (1 + np.abs(c.alpha).max()))


def test_yaw_about_thrust_axis():
    rng = np.random.default_rng(4)
    for _ in range(200):
        psi = rng.uniform(-math.pi, math.pi)
        tilt = rng.uniform(0, math.radians(175))
        heading = rng.uniform(-math.pi, math.pi)
        # R = Q(n) Rz(ψ): Q(n) is the tilt about the horizontal axis at `heading`
        Q = rotation_z(heading) @ rotation_x(tilt) @ rotation_z(-heading)
        R = Q @ rotation_z(psi)
        assert math.remainder(yaw_about_thrust_axis(tuple(R.ravel())) - psi, 2 * math.pi) == pytest.approx(
            0.0, abs=1e-9)
    # at small tilt it is the ZYX yaw
    R = rotation_z(0.4) @ rotation_x(1e-9)
    assert yaw_about_thrust_axis(tuple(R.ravel())) == pytest.approx(0.4)


def test_yaw_command_undefined_only_near_180_degrees():
    controller = QuadrotorController(VEHICLE, ControllerGains())
    ref = make_reference("hover")
    upright = controller.compute((0, 0, 1), (0, 0, 0), tuple(rotation_z(0.5).ravel()), (0, 0, 0.2), ref.sample(0))
    assert upright.yaw_error == pytest.approx(0.5)
    assert upright.tau3 < 0.0  # turning back towards ψ_d = 0
    flipped = controller.compute((0, 0, 1), (0, 0, 0), tuple(rotation_x(math.radians(179)).ravel()), (0, 0, 0.2),
                                 ref.sample(0))
    assert math.isnan(flipped.yaw_error)
    assert flipped.tau3 == pytest.approx(-ControllerGains().yaw_kd * 0.2)  # pure yaw-rate damping
    assert all(math.isfinite(x) for x in flipped.torque)


def test_feasibility_names_both_numbers():
    controller = QuadrotorController(VEHICLE, ControllerGains(position_bound=3.0, velocity_bound=3.0))
    # a 10 m drop in 1.5 s: the downward acceleration nearly cancels gravity
    drop = make_reference("waypoints", waypoints="0 0 0 10; 1.5 0 0 0")
    with pytest.raises(InfeasibleReferenceError) as err:
        check_feasibility(controller.u_norm_bound, drop, 9.81, VEHICLE.mass, VEHICLE.k_T)
    message = str(err.value)
    assert f"sup|u| = {controller.u_norm_bound:.6g} m/s²" in message
    inf_g = min(np.linalg.norm(np.add(drop.sample(t).acceleration, [0, 0, 9.81])) for t in np.linspace(0, 1.5, 20001))
    reported = float(message.split("inf|g e3 + p̈_d| = ")[1].split()[0])
    # the vertical acceleration crosses -g here, so the true infimum is 0: refinement must find the dip
    assert reported <= inf_g and reported < 1e-6
    with pytest.raises(InfeasibleReferenceError, match="10.3923 m/s² is not below inf|g e3 + p̈_d| = 9.81"):
        check_feasibility(controller.u_norm_bound, make_reference("hover"), 9.81, VEHICLE.mass, VEHICLE.k_T)
    controller = QuadrotorController(VEHICLE, ControllerGains())
    ok = check_feasibility(controller.u_norm_bound, make_reference("hover"), 9.81, VEHICLE.mass, VEHICLE.k_T)
    assert ok.min_gravity_norm == pytest.approx(9.81)
    assert ok.thrust_bound == pytest.approx(VEHICLE.mass * (9.81 + controller.u_norm_bound) / VEHICLE.k_T)
    with pytest.raises(InfeasibleReferenceError, match="thrust limit 20"):
        check_feasibility(controller.u_norm_bound, make_reference("hover"), 9.81, VEHICLE.mass, VEHICLE.k_T,
                          thrust_limit=20.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mass=0.0), "mass = 0.0 must be positive"),
        (dict(mass=math.nan), "mass = nan must be finite"),
        (dict(k_T=-1.0), "k_T = -1.0"),
        (dict(gravity=0.0), "gravity = 0.0"),
        (dict(inertia=((1, 0.5, 0), (0, 1, 0), (0, 0, 1))), r"inertia\[1,2\] = 0.5 differs"),
        (dict(inertia=((1, 0, 0), (0, -1, 0), (0, 0, 1))), "positive definite"),
        (dict(inertia=((1, 0), (0, 1))), "expected 3x3"),
        (dict(inertia=((1, 0, 0), (0, math.inf, 0), (0, 0, 1))), r"inertia\[2,2\] = inf"),
    ],
)
def test_bad_vehicle_parameters(kwargs, match):
    args = dict(mass=1.0, inertia=INERTIA, k_T=1.0, gravity=9.81)
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        VehicleParameters(**args)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(double_integrator=3), "double_integrator = 3"),
        (dict(saturation="cubic"), "'cubic'"),
        (dict(position_bound=-1.0), "position_bound = -1.0"),
        (dict(velocity_gain=0.0), "velocity_gain = 0.0"),
        (dict(beta=1.5), "beta = 1.5"),
        (dict(double_integrator=1, k_sigma=0.0), "k_sigma = 0.0"),
        (dict(k_omega=math.inf), "k_omega = inf"),
        (dict(yaw_kp=-2.0), "yaw_kp = -2.0"),
    ],
)
def test_bad_gains(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        QuadrotorController(VEHICLE, ControllerGains(**kwargs))


def test_measurement_validation():
    R = tuple(rotation_z(0.3).ravel())
    validate_measurement((0, 0, 1), (0, 0, 0), R, (0, 0, 0))
    with pytest.raises(MeasurementError, match=r"velocity\[2\] = nan"):
        validate_measurement((0, 0, 1), (0, math.nan, 0), R, (0, 0, 0))
    with pytest.raises(MeasurementError, match=r"R\[2,3\] = inf"):
        validate_measurement((0, 0, 1), (0, 0, 0), R[:5] + (math.inf,) + R[6:], (0, 0, 0))
    with pytest.raises(MeasurementError, match="not a rotation matrix"):
        validate_measurement((0, 0, 1), (0, 0, 0), (0.0,) * 9, (0, 0, 0))
    with pytest.raises(MeasurementError, match="det -1"):
        validate_measurement((0, 0, 1), (0, 0, 0), tuple((-np.eye(3)).ravel()), (0, 0, 0))
