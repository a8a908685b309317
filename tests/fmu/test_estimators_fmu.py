"""Unknown force and unknown drag through the controller FMU (docs/controller.md, section 9).

The FMU computes what the law and its estimator do in process, step by step; the estimator's state is
saved, restored and serialized with the FMU state, and memory saved before the estimators existed is
read as "no estimator" or refused; bad parameters latch at exitInitializationMode with their names.
Flown by the master on the project's ideal plant (the issue's "Done when"): hover and the figure-eight
under a constant 25 % force, the 0.3 Hz circle with a drag the controller is not told, and the force
estimate with the adaptive thrust on a 25 % heavier vehicle; the thrust never exceeds the FMU's own
thrust_bound output, and the estimates stay in their sets also when the force is larger than the set.
"""

import json
import math

import numpy as np
import pytest
from support import fly, tilted_state, vehicle_parameters

from fmu_controller.configuration import configure
from fmu_controller.fmu import QuadrotorController
from quadfmu.fmi import FmuError
from quadfmu.fmi.instance import DISCARD
from quadfmu.system.vehicles import fmu_parameters, load_vehicle
from quadfmu_slave.state import FmuState, InvalidState, decode_state

H = 0.001
XYZ = (1, 2, 3)
FORCE = (2.0, -1.2, 0.8)  # N, about 25 % of the 1 kg vehicle's weight
PLANT_FORCE = {f"disturbance_force[{k}]": x for k, x in zip(XYZ, FORCE)}
CIRCLE = {"trajectory": "circle", "trajectory_size": 1.0, "trajectory_period": 1 / 0.3}
BOTH = {"adaptive_force": True, "adaptive_drag": True}
# |FORCE| = 2.466 N inside; the margin it leaves (0.28 m/s² on hover and the figure-eight) is too small for the
# drag estimate the vehicle files turn on as well
FORCE_SET = {"adaptive_force": True, "force_estimate_max": 2.6, "adaptive_drag": False}
DRAG_SET = {"adaptive_drag": True, "drag_estimate_max": 0.5}  # the vehicle files' 0.25 N s/m holds rotor drag, not 0.3
STATE = ([f"position[{k}]" for k in XYZ] + [f"velocity[{k}]" for k in XYZ]
         + [f"R[{i},{j}]" for i in XYZ for j in XYZ] + [f"omega[{k}]" for k in XYZ])
OUTPUTS = (["thrust", "torque[1]", "torque[2]", "torque[3]", "lyapunov", "lyapunov_decrease"]
           + [f"force_estimate[{k}]" for k in XYZ] + ["drag_estimate", "thrust_ratio_estimate"])
ESTIMATES = [f"controller.force_estimate[{k}]" for k in XYZ] + ["controller.drag_estimate"]





@pytest.mark.parametrize("parameters", [CIRCLE | BOTH, CIRCLE | BOTH | {"adaptive_thrust": True},
                                        CIRCLE | {"adaptive_drag": True, "adaptive_thrust": True},
                                        {"trajectory": "figure8"} | FORCE_SET],
                         ids=["force and drag", "with adaptive thrust", "drag with adaptive thrust", "force"])
def test_the_fmu_computes_the_law_and_advances_the_estimator_as_in_process(controller, parameters):
    configured = configure((fmu_parameters(load_vehicle(), "controller") | parameters).__getitem__)
    law, reference, est, thrust = (configured.controller, configured.reference, configured.disturbance_estimator,
                                   configured.estimator)
    c = controller()
    c.initialize(parameters=parameters)
    assert c.get_values(["thrust_bound"])["thrust_bound"] == configured.thrust_bound
    port_in, port_out = c.real_port(STATE), c.real_port(OUTPUTS)
    t = 0.0
    for k in range(40):
        h = 0.001 * (1 + k % 3)
        state = tilted_state(0.3 + 0.01 * k, (0.5 + 0.01 * k, 0.1, 1.0), (1.0, -2.0 + 0.05 * k, 0.5))
        port_in.set(state)
        c.step(t, h)
        got = law.compute(state[0:3], state[3:6], state[6:15], state[15:18], reference.sample(t),
                          thrust.estimate if thrust is not None else None, est.sample())
        drives = law.observer_drives_thrust
        if thrust is not None and not drives:  # section 6's law, Φ with the drag in ĝ
            thrust.advance(h, got)
        est.advance(h, got, state[3:6], thrust if drives else None)
        assert port_out.get() == [got.thrust, *got.torque, got.lyapunov, got.lyapunov_decrease, *got.force_estimate,
                                  got.drag_estimate, got.thrust_ratio_estimate]
        t += h
    assert est.force_raw != (0.0, 0.0, 0.0) or not est.estimates_force  # the estimates moved
    assert not [m for m in c.messages if m.status >= 1]


def test_the_estimator_is_controller_state_saved_restored_and_serialized(controller):
    parameters = CIRCLE | BOTH | {"adaptive_thrust": True}
    a, b = controller("a"), controller("b")
    for inst in (a, b):
        inst.initialize(parameters=parameters)
    port = a.real_port(STATE)

    def steps(inst, n0, n):
        out = []
        port = inst.real_port(STATE)
        for k in range(n0, n0 + n):
            port.set(tilted_state(0.2, (0.3, 0.2, 1.0), (1.0, -0.5, 0.2 + 0.01 * k)))
            inst.step(k * H, H)
            out.append(inst.get_values(["thrust", "drag_estimate", "force_estimate[1]", "thrust_ratio_estimate"]))
        return out

    port.set(tilted_state(0.2, (0.3, 0.2, 1.0), (1.0, -0.5, 0.2)))
    steps(a, 0, 50)
    saved = a.get_state()
    blob = a.serialize_state(saved)
    first = steps(a, 50, 50)
    assert first[-1]["force_estimate[1]"] != 0.0 and first[-1]["thrust_ratio_estimate"] != 1.0  # they moved
    a.set_state(saved)
    assert steps(a, 50, 50) == first
    b.set_state(b.deserialize_state(blob))  # into another instance
    assert steps(b, 50, 50) == first
    a.free_state(saved)


def test_memory_from_before_the_estimators_is_read_as_none_or_refused(controller):
    """A state's memory of three entries (before the estimators existed) is this state without them: restored
    when the state's parameters have them off, refused (naming them) when on. A damaged estimator state is
    refused when the blob is read."""
    c = controller()
    c.initialize(parameters=CIRCLE | BOTH)
    c.real_port(STATE).set(tilted_state(0.2, (0.3, 0.2, 1.0), (1.0, -0.5, 0.2)))
    c.step(0.0, H)
    raw = json.loads(c.serialize_state(c.get_state()))
    memory = raw["memory"]["tuple"]
    assert len(memory) == 4 and memory[3] is not None
    old = raw | {"memory": {"tuple": memory[:3]}}
    state = decode_state(json.dumps(old).encode(), QuadrotorController)
    assert isinstance(state, FmuState) and state.memory[3] is None
    before = c.get_values(["drag_estimate"])
    with pytest.raises(FmuError, match="fmi2SetFMUstate failed.*do not match adaptive_force and adaptive_drag"):
        c.set_state(c.deserialize_state(json.dumps(old).encode()))
    assert any("do not match adaptive_force and adaptive_drag" in m.message for m in c.messages if m.status >= 3)
    assert c.get_values(["drag_estimate"]) == before  # refused: unchanged
    # the same memory with the estimators off in the state's parameters is restored
    names = [v.name for v in QuadrotorController.VARIABLES]
    values = list(raw["values"])
    for name in ("adaptive_force", "adaptive_drag"):
        values[names.index(name)] = False
    off = old | {"values": values}
    c.set_state(c.deserialize_state(json.dumps(off).encode()))
    assert c.get_values(["drag_estimate", "force_estimate[1]"]) == {"drag_estimate": raw["values"][
        names.index("drag_estimate")], "force_estimate[1]": raw["values"][names.index("force_estimate[1]")]}
    # a damaged estimator state: not seven entries, a NaN, a list for a vector
    for bad in ([memory[3]["tuple"][:6]], [memory[3]["tuple"][:4] + [math.nan] + memory[3]["tuple"][5:]],
                [[None, [0.0, 0.0, 0.0]] + memory[3]["tuple"][2:]]):
        forged = raw | {"memory": {"tuple": memory[:3] + [{"tuple": bad[0]}]}}
        state = decode_state(json.dumps(forged).encode(), QuadrotorController)
        assert isinstance(state, InvalidState) and "memory" in state.reason, getattr(state, "reason", state)


@pytest.mark.parametrize("parameters, message", [
    ({"adaptive_force": True, "force_estimate_max": 0.0}, "force_estimate_max = 0.0 must be positive"),
    ({"adaptive_force": True, "force_estimate_max": 2.9, "trajectory": "hover"},
     r"inf\|g e3 \+ p̈_d\| - force_estimate_max/m = 9.81 - 2.9"),
    ({"adaptive_drag": True, "drag_adaptation_gain": -1.0}, "drag_adaptation_gain = -1.0 must be positive"),
    ({"adaptive_drag": True, "drag_estimate_max": 3.0} | CIRCLE, r"sup\|ṗ_d\| = 1.88496 m/s is not below"),
    ({"adaptive_force": True, "disturbance_observer_gain": 0.0}, "disturbance_observer_gain = 0.0 must be positive"),
])
def test_bad_estimator_parameters_fail_at_exit_initialization(controller, parameters, message):
    c = controller()
    with pytest.raises(FmuError, match=message):
        c.initialize(parameters=parameters)
    assert c.do_step(0.0, H) == DISCARD


def test_an_external_reference_leaves_room_for_the_force_estimate(controller):
    """Feasibility at every step with an external reference: |g e3 + p̈_d| must exceed sup|u| + F, F the force
    estimate's bound over m (2.6 N on 1 kg here): 9.81 - 0.5 = 9.31 > 6.93 without it, not with it."""
    c = controller()
    c.initialize(parameters={"reference_source": "external"} | FORCE_SET)
    c.set_values(dict(zip(STATE, tilted_state(0.1, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)))))
    c.step(0.0, H)  # at rest: 9.81 > 6.93 + 2.6
    c.set_values({"reference.acceleration[3]": -0.5})
    with pytest.raises(FmuError, match=r"is not above sup\|u\| \+ force_estimate_max/mass = 6.9282\d* \+ 2.6 m/s2"):
        c.step(H, H)


# ---------------------------------------------------------------------------------------------- flown


def flight(controller_fmu, plant_fmu, controller, plant, seconds=20.0):
    parameters = vehicle_parameters(controller=controller, plant=plant)
    record = (["controller.thrust", "controller.thrust_bound", "controller.thrust_ratio_estimate"] + ESTIMATES
              + [f"controller.position_error[{k}]" for k in XYZ])
    columns = fly(controller_fmu, plant_fmu, parameters, round(seconds / H), h=H, record=record)
    columns["error"] = np.sqrt(sum(columns[f"controller.position_error[{k}]"] ** 2 for k in XYZ))
    columns["force"] = np.column_stack([columns[f"controller.force_estimate[{k}]"] for k in XYZ])
    # the thrust never exceeds the FMU's own bound (rows: the command held over each step)
    assert np.max(np.abs(columns["controller.thrust"])) <= columns["controller.thrust_bound"][-1]
    return columns


@pytest.mark.slow
@pytest.mark.parametrize("trajectory, tolerance", [("hover", 1e-4), ("figure8", 1e-3)])
def test_hover_and_the_figure_eight_under_a_constant_force(controller_fmu, plant_fmu, trajectory, tolerance):
    run = flight(controller_fmu, plant_fmu, {"trajectory": trajectory} | FORCE_SET, PLANT_FORCE)
    assert run["error"][-1] < tolerance, run["error"][-1]
    assert np.linalg.norm(run["force"][-1] - FORCE) < 0.01 * np.linalg.norm(FORCE), run["force"][-1]
    assert np.max(np.linalg.norm(run["force"], axis=1)) <= 2.6
    print(f"{trajectory}: error after 20 s {run['error'][-1]:.2e} m, force estimate {run['force'][-1]}")
    # without the estimate the bounded law cannot push the force back (issue 18: 2.86 m, 2.84 m)
    off = flight(controller_fmu, plant_fmu, {"trajectory": trajectory}, PLANT_FORCE, seconds=10.0)
    assert off["error"][-1] > 1.0


@pytest.mark.slow
def test_the_circle_with_a_drag_the_controller_is_not_told(controller_fmu, plant_fmu):
    drag = {f"drag[{k}]": 0.3 for k in XYZ}
    run = flight(controller_fmu, plant_fmu, CIRCLE | BOTH | DRAG_SET, drag)
    last = run["error"][-10000:]
    rms = float(np.sqrt(np.mean(last ** 2)))
    estimate = run["controller.drag_estimate"][-1]
    assert rms < 5e-3, rms
    assert abs(estimate - 0.3) < 0.05 * 0.3, estimate
    assert np.all((run["controller.drag_estimate"] >= 0.0) & (run["controller.drag_estimate"] <= 0.5))
    print(f"circle with unknown drag 0.3 N s/m: RMS over the last 10 s {rms:.2e} m, drag estimate {estimate:.6g}")
    off = flight(controller_fmu, plant_fmu, CIRCLE | {"adaptive_drag": False}, drag, seconds=20.0)
    assert np.sqrt(np.mean(off["error"][-5000:] ** 2)) > 0.05  # the unmodelled drag's steady error


@pytest.mark.slow
def test_the_force_estimate_with_the_adaptive_thrust_on_a_heavier_vehicle(controller_fmu, plant_fmu):
    """25 % heavier than the controller's model, with and without the constant force: at hover the thrust scale
    and a vertical force are the same force, and the vehicle converges whatever the split."""
    controller = {"trajectory": "hover", "adaptive_thrust": True, "thrust_ratio_max": 1.6, "thrust_limit": 0.0} | FORCE_SET
    for plant in ({"mass": 1.25}, {"mass": 1.25} | PLANT_FORCE):
        run = flight(controller_fmu, plant_fmu, controller, plant)
        assert run["error"][-1] < 1e-4, run["error"][-1]
        print(f"25 % heavier, {'with' if len(plant) > 1 else 'without'} the force: error after 20 s "
              f"{run['error'][-1]:.2e} m, thrust ratio {run['controller.thrust_ratio_estimate'][-1]:.4g}, "
              f"force {run['force'][-1]}")


@pytest.mark.slow
def test_a_force_larger_than_the_set_keeps_the_estimates_in_it(controller_fmu, plant_fmu):
    """force_estimate_max below the force: the estimate stays in its ball, the drag estimate in its interval,
    the thrust under its bound; the vehicle is left with what the set cannot hold."""
    run = flight(controller_fmu, plant_fmu, CIRCLE | BOTH | DRAG_SET | {"force_estimate_max": 1.2}, PLANT_FORCE,
                 seconds=20.0)
    assert np.max(np.linalg.norm(run["force"], axis=1)) <= 1.2 * (1 + 1e-12)
    assert np.linalg.norm(run["force"][-1]) > 1.19  # held on the sphere
    assert np.all((run["controller.drag_estimate"] >= 0.0) & (run["controller.drag_estimate"] <= 0.5))
