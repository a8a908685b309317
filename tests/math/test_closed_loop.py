"""Full quadrotor closed loop: Lyapunov certificate, convergence, thrust bound, yaw independence."""

import math

import numpy as np
import pytest

from continuous_loop import INERTIA, rotation_x, rotation_z, simulate
from fmu_controller.feasibility import check_feasibility
from fmu_controller.quadrotor import ControllerGains, QuadrotorController, VehicleParameters
from fmu_controller.references import make_reference

pytestmark = pytest.mark.slow

VEHICLE = VehicleParameters(mass=1.0, inertia=INERTIA, k_T=1.0, gravity=9.81)
GAINS = {
    2: ControllerGains(double_integrator=2),
    1: ControllerGains(double_integrator=1, position_gain=0.8, position_bound=1.0, velocity_gain=2.0,
                       velocity_bound=2.0, k_sigma=0.5),
}
REFERENCES = {
    "hover": dict(center=(0.0, 0.0, 1.0)),
    "circle": dict(center=(0.0, 0.0, 1.0), size=1.0, period=8.0),
    "figure8": dict(center=(0.0, 0.0, 1.0), size=1.5, period=10.0),
}
CASES = [
    # (offset m, tilt deg, about which axis in the horizontal plane)
    ((10.0, 0.0, 0.0), 170.0, 0.0),
    ((-3.0, 4.0, -2.0), 120.0, 1.0),
]


@pytest.mark.parametrize("option", [1, 2])
@pytest.mark.parametrize("kind", sorted(REFERENCES))
@pytest.mark.parametrize("offset, tilt, heading", CASES)
def test_certificate_and_convergence(option, kind, offset, tilt, heading):
    reference = make_reference(kind, **REFERENCES[kind])
    controller = QuadrotorController(VEHICLE, GAINS[option])
    feasible = check_feasibility(controller.u_norm_bound, reference, VEHICLE.gravity, VEHICLE.mass, VEHICLE.k_T)
    R0 = rotation_z(heading) @ rotation_x(math.radians(tilt))
    run = simulate(controller, reference, offset, R0, t_end=60.0)

    V0 = run.V[0]
    # dV/dt = -W: V(t) - V(0) = -∫W to integration accuracy
    assert np.max(np.abs(run.V - V0 + run.integral_W)) < 1e-7 * V0
    # V non-increasing between samples
    assert np.max(np.diff(run.V)) <= 1e-12 * V0
    assert np.all(run.W >= 0.0)
    assert run.position_error[-1] < 1e-3
    assert run.V[-1] < 1e-6 * V0
    # thrust never exceeds the design bound of docs/controller.md section 5
    assert np.max(np.abs(run.thrust)) <= feasible.thrust_bound
    # orthonormality drift of the reference integrator stays negligible
    R = run.rotation[:, -1].reshape(3, 3)
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-7


def test_yaw_gains_leave_position_unchanged_and_yaw_converges():
    reference = make_reference("circle", center=(0.0, 0.0, 1.0), size=1.0, period=8.0, yaw=0.7, yaw_rate=0.2)
    R0 = rotation_z(-2.0) @ rotation_x(math.radians(60.0))
    runs = []
    for kp, kd in ((1.0, 1.5), (9.0, 6.0)):
        gains = ControllerGains(yaw_kp=kp, yaw_kd=kd)
        runs.append(simulate(QuadrotorController(VEHICLE, gains), reference, (2.0, -1.0, 0.5), R0, t_end=30.0))
    slow, fast = runs
    assert np.max(np.abs(slow.position - fast.position)) < 1e-7
    # the attitudes differ (yaw differs), so the runs are not trivially identical
    assert np.max(np.abs(slow.rotation - fast.rotation)) > 1e-2
    for run in runs:
        assert abs(run.yaw_error[-1]) < 1e-4
    # the faster yaw loop reaches the yaw reference first
    k = np.searchsorted(slow.t, 3.0)
    assert abs(fast.yaw_error[k]) < abs(slow.yaw_error[k])
