"""The closed-loop container FMU: its interface, fmpy's validator and CLI, and the Jacobi master it reproduces."""

import json
import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from fmpy import read_model_description

from quadfmu.results import load
from quadfmu.export.container import CONTAINER_NAME, NOT_EXPOSED, build_closed_loop_fmu, exposed_variables
from quadfmu.system.experiment import DEFAULT_EXPERIMENT
from support import fly, positions, vehicle_parameters

pytestmark = pytest.mark.slow


H = 0.001
# The default experiment of this test's container: long enough to end on the reference from 3 m off and tilted
# by 120 degrees (0.68 mm off at 12 s, 4.7 mm at 10 s), shorter than the 20 s the built container defaults to.
STOP = 12.0
N_STEPS = 12_000
XYZ = (1, 2, 3)
POSITION = [f"position[{k}]" for k in XYZ]
# 3 m from the figure-eight's start point and tilted by 120 degrees about x
PARAMETERS = {"trajectory": "figure8", "position_start[1]": 3.0, "position_start[3]": 1.0,
              "euler_start[1]": math.radians(120.0)}


def fmpy_cli(*args, cwd):
    # Never --debug-logging: with it, the container crashes when a nested Python FMU logs.
    return subprocess.run([sys.executable, "-m", "fmpy", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def read_csv(path):
    data = load(path)  # quoted names such as "R[1,1]" included
    return data["time"], np.column_stack([data[name] for name in POSITION]), data


def container_parameters(controller_fmu, plant_fmu):
    return exposed_variables({"controller": read_model_description(str(controller_fmu)),
                              "plant": read_model_description(str(plant_fmu))})[1]


def master_loop(controller_fmu, plant_fmu, n_steps, order, overrides=None):
    """(time, plant positions, thrust) of the master on the container's parameters (plus ``overrides``)."""
    parameters = vehicle_parameters()
    targets = container_parameters(controller_fmu, plant_fmu)
    for name, value in (PARAMETERS | (overrides or {})).items():
        for component in targets[name]:
            parameters[f"{component}.{name}"] = value
    columns = fly(controller_fmu, plant_fmu, parameters, n_steps, h=H, order=order,
                  record=["controller.thrust"] + [f"plant.{n}" for n in POSITION])
    return columns["time"], positions(columns), columns["controller.thrust"]


@pytest.fixture(scope="module")
def closed_loop_fmu(controller_fmu, plant_fmu, tmp_path_factory):
    return build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path_factory.mktemp("container"), PARAMETERS,
                                stop_time=STOP)


@pytest.fixture(scope="module")
def jacobi_positions(controller_fmu, plant_fmu):
    return master_loop(controller_fmu, plant_fmu, N_STEPS, "jacobi")[1]


def test_the_built_container_defaults_to_the_default_experiment(fmu_dir):
    experiment = read_model_description(str(fmu_dir / f"{CONTAINER_NAME}.fmu")).defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == (
        DEFAULT_EXPERIMENT.start, DEFAULT_EXPERIMENT.stop, DEFAULT_EXPERIMENT.step) == (0.0, 20.0, H)


def test_container_interface(closed_loop_fmu, controller_fmu, plant_fmu):
    import fmpy

    assert closed_loop_fmu.name == f"{CONTAINER_NAME}.fmu"
    md = fmpy.read_model_description(str(closed_loop_fmu))
    assert md.coSimulation.modelIdentifier == "container_fmu"
    assert md.coSimulation.needsExecutionTool
    assert (float(md.defaultExperiment.startTime), float(md.defaultExperiment.stopTime),
            float(md.defaultExperiment.stepSize)) == (0.0, STOP, H)
    variables = {v.name: v for v in md.modelVariables}
    assert md.modelVariables[0].name == "time" and md.modelVariables[0].causality == "independent"
    required_outputs = (POSITION + [f"velocity[{k}]" for k in XYZ] + [f"euler[{k}]" for k in XYZ]
                        + ["thrust", "lyapunov", "lyapunov_decrease"] + [f"torque[{k}]" for k in XYZ]
                        + [f"position_error[{k}]" for k in XYZ])
    for name in required_outputs:
        assert variables[name].causality == "output", name
    for name in ["mass", "trajectory"] + [f"position_start[{k}]" for k in XYZ]:
        assert variables[name].causality == "parameter", name
    # every output and every parameter of both FMUs (but the external reference switch), under its own name
    for fmu, component in ((controller_fmu, "controller"), (plant_fmu, "plant")):
        for v in read_model_description(str(fmu)).modelVariables:
            if v.causality in ("output", "parameter") and v.name not in NOT_EXPOSED:
                assert variables[v.name].causality == v.causality and variables[v.name].type == v.type, v.name
    assert "reference_source" not in variables
    assert variables["trajectory"].type == "String" and variables["trajectory"].start == "figure8"
    assert float(variables["position_start[1]"].start) == 3.0
    assert variables["position[1]"].unit == "m" and variables["thrust"].unit == "N"

    # only the platforms both nested FMUs have binaries for (pythonfmu: Linux and Windows, not macOS)
    names = zipfile.ZipFile(closed_loop_fmu).namelist()
    assert {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") == 2} == {"linux64", "win64"}
    configuration = json.loads(zipfile.ZipFile(closed_loop_fmu).read("resources/container.json"))
    assert [c["name"] for c in configuration["components"]] == ["controller", "plant"]
    assert configuration["fixedStepSize"] == H and configuration["parallelDoStep"] is False
    # the connection types the runtime understands (fmpy 0.3.32 writes "Real")
    assert {c["variableType"] for c in configuration["connections"]} == {"Float64"}
    # plant -> controller first: the controller's initial command sees the initial state
    assert [(c["srcComponent"], c["size"]) for c in configuration["connections"]] == [(1, 18), (0, 4)]
    # vehicle mass fanned out to both FMUs: container vr k is configuration variable k - 1
    mass = configuration["variables"][variables["mass"].valueReference - 1]
    assert sorted(component for component, _ in mass["mappings"]) == [0, 1]


def test_fmpy_validate_accepts_the_container(closed_loop_fmu):
    result = fmpy_cli("validate", closed_loop_fmu, cwd=closed_loop_fmu.parent)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "No problems found" in result.stdout


def test_fmpy_simulate_runs_the_jacobi_loop(closed_loop_fmu, controller_fmu, plant_fmu, jacobi_positions, tmp_path):
    """fmpy's CLI stepping the container at 1 ms for 4 s; the next test checks the whole 12 s flight on fmpy's
    default grid."""
    out = tmp_path / "out.csv"
    result = fmpy_cli("simulate", closed_loop_fmu, "--stop-time", 4.0, "--output-interval", H, "--output-file", out,
                      cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    time, positions, _ = read_csv(out)
    assert len(time) == 4001 and time[-1] == 4.0
    np.testing.assert_allclose(time, H * np.arange(4001), rtol=0, atol=1e-12)
    assert np.max(np.abs(positions - jacobi_positions[:4001])) < 1e-9
    # the ordering is Jacobi, not the loop without the command delay (which shows within the first 2 s)
    sequential = master_loop(controller_fmu, plant_fmu, 2000, "sequential")[1]
    assert np.max(np.abs(positions[:2001] - sequential)) > 1e-5


def test_fmpy_simulate_default_communication_step(closed_loop_fmu, jacobi_positions, tmp_path):
    """Without --output-interval fmpy steps at the DefaultExperiment step doubled to <= 1000 intervals;
    --step-size does not apply to co-simulation. The container still steps internally at 1 ms."""
    out = tmp_path / "out.csv"
    result = fmpy_cli("simulate", closed_loop_fmu, "--step-size", H, "--output-file", out, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    time, positions, data = read_csv(out)
    assert len(time) == 751 and time[-1] == STOP  # 0.001 s doubled four times: 750 intervals
    np.testing.assert_allclose(np.diff(time), 0.016, rtol=0, atol=1e-12)
    rows = np.rint(time / H).astype(int)
    assert np.max(np.abs(positions - jacobi_positions[rows])) < 1e-9
    # from 3 m off, the vehicle ends on the reference
    assert positions[0].tolist() == [3.0, 0.0, 1.0]
    assert np.hypot.reduce([data[f"position_error[{k}]"][-1] for k in XYZ]) < 1e-3


def test_parameters_set_at_simulation_time_reach_both_fmus(closed_loop_fmu, controller_fmu, plant_fmu, tmp_path):
    out = tmp_path / "out.csv"
    result = fmpy_cli("simulate", closed_loop_fmu, "--stop-time", 2.0, "--output-interval", H,
                      "--start-values", "trajectory", "circle", "mass", 1.3, "--output-file", out, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    time, positions, data = read_csv(out)
    assert len(time) == 2001
    _, expected, thrust = master_loop(controller_fmu, plant_fmu, 2000, "jacobi", {"trajectory": "circle", "mass": 1.3})
    assert np.max(np.abs(positions - expected)) < 1e-9
    assert np.max(np.abs(data["thrust"] - thrust)) < 1e-9
    # The controller knows the mass exactly, so with the same mass in both FMUs the thrust scales with it
    # and the flight does not change; a mass reaching only one of them would change the flight.
    _, default_positions, default_thrust = master_loop(controller_fmu, plant_fmu, 2000, "jacobi",
                                                     {"trajectory": "circle"})
    np.testing.assert_allclose(data["thrust"], 1.3 * default_thrust, rtol=1e-12)
    assert np.max(np.abs(positions - default_positions)) < 1e-12


def test_a_failing_nested_fmu_fails_the_run_cleanly(closed_loop_fmu, tmp_path):
    result = fmpy_cli("simulate", closed_loop_fmu, "--stop-time", 0.1, "--start-values", "trajectory", "bogus",
                      "--output-file", tmp_path / "out.csv", cwd=tmp_path)
    assert result.returncode == 1, (result.returncode, result.stderr[-2000:])  # an exception, not a crash
    # the nested controller refuses the configuration when initialization ends, naming it
    assert "fmi2ExitInitializationMode failed with status 3" in result.stderr
    # (fmpy prints the FMU's log on stdout, its exception on stderr)
    assert "trajectory: reference kind 'bogus' is not one of" in result.stdout + result.stderr


def test_parameter_names_are_checked(controller_fmu, plant_fmu, tmp_path):
    with pytest.raises(KeyError, match="not a container parameter"):
        build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path, {"nope": 1.0})
    with pytest.raises(KeyError, match="not a parameter"):
        build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path, {"plant.position[1]": 1.0})
    with pytest.raises(TypeError, match="Real"):
        build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path, {"mass": "heavy"})
    path = build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path / "extra.fmu", {"controller.k_theta": 5.0})
    import fmpy

    variables = {v.name: v for v in fmpy.read_model_description(str(path)).modelVariables}
    assert variables["controller.k_theta"].causality == "parameter"
    assert float(variables["controller.k_theta"].start) == 5.0


def test_gains_law_and_actuators_are_container_parameters(closed_loop_fmu, controller_fmu, plant_fmu, tmp_path):
    """Option 1 with tanh and lower bounds, on the rotor plant with drag: set through the container's own
    parameters, the run equals the Jacobi master given the same values."""
    values = {"double_integrator": 1, "saturation": "tanh", "position_bound": 1.2, "velocity_bound": 2.0,
              "actuator_model": "rotors", "drag[1]": 0.17, "drag[2]": 0.17, "drag[3]": 0.17}
    out = tmp_path / "out.csv"
    flat = [str(x) for item in values.items() for x in item]
    result = fmpy_cli("simulate", closed_loop_fmu, "--stop-time", 2.0, "--output-interval", H,
                      "--start-values", *flat, "--output-file", out, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    _, positions, data = read_csv(out)
    _, expected, thrust = master_loop(controller_fmu, plant_fmu, 2000, "jacobi", values)
    assert np.max(np.abs(positions - expected)) < 1e-9
    assert np.max(np.abs(data["thrust"] - thrust)) < 1e-9
    assert np.max(data["rotor_speed[1]"]) > 0  # the rotors turn: the plant's rotor model is on
    _, default_positions, _ = master_loop(controller_fmu, plant_fmu, 2000, "jacobi")
    assert np.max(np.abs(positions - default_positions)) > 1e-3  # and the values changed the flight


def test_a_component_qualified_parameter_sets_that_fmu_alone(controller_fmu, plant_fmu, tmp_path):
    """plant.mass = 1.2 with the controller's mass left alone: the mass parameter then sets the controller only."""
    path = build_closed_loop_fmu(controller_fmu, plant_fmu, tmp_path / "heavy.fmu", {"plant.mass": 1.2})
    configuration = json.loads(zipfile.ZipFile(path).read("resources/container.json"))
    variables = {v.name: v for v in read_model_description(str(path)).modelVariables}
    components = [c["name"] for c in configuration["components"]]
    mass = configuration["variables"][variables["mass"].valueReference - 1]
    plant_mass = configuration["variables"][variables["plant.mass"].valueReference - 1]
    assert [components[c] for c, _ in mass["mappings"]] == ["controller"]
    assert [components[c] for c, _ in plant_mass["mappings"]] == ["plant"]
    assert float(variables["plant.mass"].start) == 1.2
