"""Both FMUs in closed loop (the master, and libcosim) against the math cores called in process."""

import math

import numpy as np
import pytest

from support import POSITION, fly, positions

from fmu_controller.configuration import configure
from fmu_plant.parameters import PlantParameters
from fmu_plant.plant import QuadrotorPlant
from quadfmu.system.names import COMMAND, STATE, XYZ
from quadfmu.system.vehicles import fmu_parameters, load_vehicle

pytestmark = pytest.mark.slow

H = 0.001
SCENARIOS = {
    "hover": {"trajectory": "hover"},
    "circle": {"trajectory": "circle", "trajectory_size": 1.0, "trajectory_period": 8.0},
    "figure8": {"trajectory": "figure8", "trajectory_size": 1.0, "trajectory_period": 10.0},
}
# 3 m from the reference's start point and tilted by 120 degrees about x
START = {"position_start[1]": 3.0, "position_start[2]": 0.0, "position_start[3]": 1.0,
         "euler_start[1]": math.radians(120.0)}


def in_process(controller_parameters, plant_parameters, n_steps, order="sequential"):
    """The same loop with the math cores called directly."""
    configured = configure(controller_parameters.__getitem__)
    law, reference = configured.controller, configured.reference
    estimator = configured.disturbance_estimator  # the vehicle files' drag estimate (docs/controller.md, section 9)
    p = plant_parameters
    plant = QuadrotorPlant(PlantParameters(
        mass=p["mass"], inertia=[[p[f"inertia[{i},{j}]"] for j in XYZ] for i in XYZ], thrust_coefficient=p["k_T"],
        gravity=p["gravity"]))
    plant.reset(position=[p[f"position_start[{k}]"] for k in XYZ], velocity=[p[f"velocity_start[{k}]"] for k in XYZ],
                euler=[p[f"euler_start[{k}]"] for k in XYZ], omega=[p[f"omega_start[{k}]"] for k in XYZ])
    positions, V = [plant.p_W], []
    previous = None
    for n in range(n_steps + 1):
        c = law.compute(plant.p_W, plant.v_W, [x for row in plant.R_WB for x in row], plant.w_B,
                        reference.sample(n * H), None, estimator.sample() if estimator is not None else None)
        V.append(c.lyapunov)
        if n == n_steps:
            break
        if estimator is not None:  # the controller's own step, whatever the order the master runs
            estimator.advance(H, c, plant.v_W)
        command = c if order == "sequential" or previous is None else previous
        previous = c
        plant.advance(H, command.thrust, command.torque)
        positions.append(plant.p_W)
    return np.array(positions), np.array(V)


def parameters(scenario):
    data = load_vehicle()
    controller = fmu_parameters(data, "controller") | SCENARIOS[scenario]
    plant = fmu_parameters(data, "plant") | START
    return controller, plant


def master_loop(controller_fmu, plant_fmu, scenario, n_steps, order="sequential"):
    """Positions at t_0..t_N and the V the controller output over [t_(n-1), t_n] (row 0: after initialization)."""
    controller_parameters, plant_parameters = parameters(scenario)
    qualified = ({f"controller.{k}": v for k, v in controller_parameters.items()}
                 | {f"plant.{k}": v for k, v in plant_parameters.items()})
    columns = fly(controller_fmu, plant_fmu, qualified, n_steps, h=H, order=order,
                  record=["controller.lyapunov"] + [f"plant.{n}" for n in POSITION])
    return positions(columns), columns["controller.lyapunov"]


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_fmus_fly_and_match_the_math_cores(controller_fmu, plant_fmu, scenario):
    n_steps = 15_000
    flown, V = master_loop(controller_fmu, plant_fmu, scenario, n_steps)
    expected_positions, expected_V = in_process(*parameters(scenario), n_steps)
    assert np.max(np.abs(flown - expected_positions)) < 1e-9
    # row n holds the V of the command held over [t_(n-1), t_n]: the cores' V at t_(n-1)
    assert V[0] == V[1]
    assert np.max(np.abs(V[1:] - expected_V[:-1])) < 1e-9 * V[0]
    # the certificate, sampled: V never increases beyond round-off
    assert np.max(np.diff(V)) <= 1e-9 * V[0]
    assert V[-1] < 1e-6 * V[0]
    configured = configure(parameters(scenario)[0].__getitem__)
    final_error = np.linalg.norm(flown[-1] - configured.reference.sample(n_steps * H).position)
    assert final_error < 1e-3


def test_libcosim_runs_the_pair_like_the_jacobi_master(controller_fmu, plant_fmu):
    libcosim = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    assert libcosim
    n_steps = 2000
    controller_parameters, plant_parameters = parameters("figure8")
    execution = CosimExecution.from_step_size(step_size=int(H * 1e9))
    slaves = [CosimLocalSlave(fmu_path=str(controller_fmu), instance_name="controller"),
              CosimLocalSlave(fmu_path=str(plant_fmu), instance_name="plant")]
    ic, ip = (execution.add_local_slave(s) for s in slaves)
    vc = {v.name.decode(): v.reference for v in execution.slave_variables(ic)}
    vp = {v.name.decode(): v.reference for v in execution.slave_variables(ip)}
    for name in STATE:
        assert execution.connect_real_variables(ip, vp[name], ic, vc[name]) == 0  # C status: 0 is success
    for name in COMMAND:
        assert execution.connect_real_variables(ic, vc[name], ip, vp[name]) == 0
    for index, names, values in ((ic, vc, controller_parameters), (ip, vp, plant_parameters)):
        for name, value in values.items():
            if isinstance(value, str):
                assert execution.string_initial_value(index, names[name], value)
            elif isinstance(value, bool):
                assert execution.boolean_initial_value(index, names[name], value)
            elif isinstance(value, int) and name == "double_integrator":
                assert execution.integer_initial_value(index, names[name], value)
            else:
                assert execution.real_initial_value(index, names[name], float(value))
    series = CosimObserver.create_time_series()
    execution.add_observer(series)
    for name in POSITION:
        series.start_time_series(ip, vp[name], CosimVariableType.REAL)
    assert execution.simulate_until(target_time=int(n_steps * H * 1e9))
    libcosim_positions = np.column_stack([
        series.time_series_real_samples(ip, vp[name], from_step=0, sample_count=n_steps + 1)[2] for name in POSITION])
    master_positions, _ = master_loop(controller_fmu, plant_fmu, "figure8", n_steps, order="jacobi")
    rows = min(len(libcosim_positions), len(master_positions))
    assert rows >= n_steps
    assert np.max(np.abs(libcosim_positions[:rows] - master_positions[:rows])) < 1e-9
    # and the Jacobi ordering is itself the in-process loop with a one-step command delay
    delayed, _ = in_process(controller_parameters, plant_parameters, n_steps, order="jacobi")
    assert np.max(np.abs(master_positions - delayed)) < 1e-9
