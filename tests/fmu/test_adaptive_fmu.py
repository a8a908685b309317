"""Adaptive thrust through the FMUs: a vehicle heavier or lighter than the controller's model flies onto the reference.

The plant's mass is 0.7, 1.3 and 1.5 times the controller's; the controller
estimates m/k_T (output thrust_ratio_estimate) and the test forms, from the
plant's true mass, V_a = V + (k_T/m) (theta - theta^)^2 / (2 gamma): it must never
rise beyond round-off of the sampled loop. Without adaptation the same
vehicles end far off the reference: the contrast is part of the test.
"""

import math

import numpy as np
import pytest
from support import fly, vehicle_parameters

from quadfmu.system.vehicles import load_vehicle

pytestmark = pytest.mark.slow
H = 0.001
STOP = 20.0
START = {"position_start[1]": 3.9, "position_start[3]": 1.0, "euler_start[1]": math.radians(20.0)}
CIRCLE = {"trajectory": "circle", "trajectory_size": 1.0, "trajectory_period": 8.0}
RECORD = ["controller.lyapunov", "controller.thrust_ratio_estimate"] + [f"controller.position_error[{k}]"
                                                                          for k in (1, 2, 3)]


def run(controller_fmu, plant_fmu, ratio, adaptive, **controller):
    data = load_vehicle()
    m, kT = data["vehicle"]["mass"], data["vehicle"]["k_T"]
    parameters = vehicle_parameters(controller=CIRCLE | {"adaptive_thrust": adaptive} | controller,
                                    plant=START | {"mass": ratio * m})
    columns = fly(controller_fmu, plant_fmu, parameters, round(STOP / H), h=H, record=RECORD, output_interval=0.01)
    gamma = parameters["controller.adaptation_gain"]
    theta, theta_hat = ratio * m / kT, columns["controller.thrust_ratio_estimate"] * m / kT
    Va = columns["controller.lyapunov"] + (theta_hat - theta) ** 2 / (2.0 * gamma * theta)
    error = np.sqrt(sum(columns[f"controller.position_error[{k}]"] ** 2 for k in (1, 2, 3)))
    return error, columns["controller.thrust_ratio_estimate"], Va


@pytest.mark.parametrize("ratio", [0.7, 1.3, 1.5])
def test_the_estimate_converges_and_the_vehicle_flies_onto_the_reference(controller_fmu, plant_fmu, ratio):
    limits = {"thrust_ratio_max": 1.6, "thrust_limit": 0.0} if ratio > 1.15 else {}
    error, estimate, Va = run(controller_fmu, plant_fmu, ratio, True, **limits)
    assert error[-1] < 1e-3, error[-1]
    assert abs(estimate[-1] - ratio) < 0.01 * ratio, estimate[-1]
    # V_a, formed from the true m/k_T, never rises beyond the sampled loop's round-off
    assert np.max(np.diff(Va)) <= 1e-6 * Va[0], np.max(np.diff(Va))
    assert Va[-1] < 1e-4 * Va[0]


@pytest.mark.parametrize("ratio", [0.7, 1.3])
def test_without_adaptation_the_same_vehicles_end_far_off(controller_fmu, plant_fmu, ratio):
    error, estimate, _ = run(controller_fmu, plant_fmu, ratio, False)
    assert np.all(estimate == 1.0)
    assert error[-1] > 0.5, error[-1]


def test_the_estimate_is_controller_state_saved_restored_and_serialized(controller_fmu):
    from quadfmu.fmi import FmuInstance

    state = {"position[3]": 0.5, "velocity[1]": 0.3, "R[1,1]": 1.0, "R[2,2]": 1.0, "R[3,3]": 1.0}
    with FmuInstance(controller_fmu, "adaptive_a") as a, FmuInstance(controller_fmu, "adaptive_b") as b:
        for inst in (a, b):
            inst.initialize(parameters={"adaptive_thrust": True, "adaptation_gain": 0.5})
        a.set_values(state)

        def steps(inst, n0, n):
            out = []
            for k in range(n0, n0 + n):
                inst.step(k * H, H)
                out.append(inst.get_values(["thrust_ratio_estimate", "thrust"]))
            return out

        steps(a, 0, 50)
        saved = a.get_state()
        blob = a.serialize_state(saved)
        first = steps(a, 50, 50)
        assert first[-1]["thrust_ratio_estimate"] != 1.0  # it moved
        a.set_state(saved)
        assert steps(a, 50, 50) == first
        b.set_state(b.deserialize_state(blob))  # into another instance
        assert steps(b, 50, 50) == first
        a.free_state(saved)
