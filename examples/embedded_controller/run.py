"""Embed QuadrotorController.fmu in your own simulation: fmpy's FMU2Slave steps the controller, numpy the vehicle.

The controller FMU is the only FMU. Your vehicle is a plain rigid body
(RK4 on p, v, R, omega; R put back onto SO(3) after every step) and your
planner gives the reference: reference_source = "external" and the
reference.* inputs (position to snap, yaw to yaw acceleration) from this
script's figure-eight.

Each step: set the measured state and the reference at t, doStep(t, h), read
thrust and torque (the command computed from the state at t), hold them over
[t, t + h] while the vehicle moves. That is `quadfmu simulate`'s no-delay
ordering. (Applying the command from t + h on instead delays it one step.)

fmpy 0.3.32: FMU2Slave.doStep raises FMICallException when the FMU refuses a
step; instantiate(loggingOn=True) shows its reason. String parameters such
as reference_source go in before enterInitializationMode.

    python run.py [--dist DIR] [--json FILE]   # DIR holds the FMUs (default ./dist, built there if missing)
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import quadfmu

STOP, H = 10.0, 0.001  # s
XYZ = (1, 2, 3)
STATE = ([f"position[{k}]" for k in XYZ] + [f"velocity[{k}]" for k in XYZ]
         + [f"R[{i},{j}]" for i in XYZ for j in XYZ] + [f"omega[{k}]" for k in XYZ])
REFERENCE = ([f"reference.{q}[{k}]" for q in ("position", "velocity", "acceleration", "jerk", "snap") for k in XYZ]
             + ["reference.yaw", "reference.yaw_rate", "reference.yaw_acceleration"])

# Your vehicle: here the ~1 kg quadrotor the project's plant flies by default.
MASS, GRAVITY, K_T = 1.0, 9.81, 1.0
J = np.diag([0.0082, 0.0082, 0.0148])
J_INV = np.linalg.inv(J)


def figure_eight(t):
    """Your planner: a lemniscate of Gerono 1 m by 0.5 m at 1 m height, 10 s a lap, with its derivatives to snap."""
    a, w = 1.0, 2 * np.pi / 10.0
    x = [a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t), -a * w**3 * np.cos(w * t),
         a * w**4 * np.sin(w * t)]
    y = [a / 2 * np.sin(2 * w * t), a * w * np.cos(2 * w * t), -2 * a * w**2 * np.sin(2 * w * t),
         -4 * a * w**3 * np.cos(2 * w * t), 8 * a * w**4 * np.sin(2 * w * t)]
    z = [1.0, 0.0, 0.0, 0.0, 0.0]
    return [c for k in range(5) for c in (x[k], y[k], z[k])] + [0.0, 0.0, 0.0]  # yaw, its rate and acceleration


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def derivative(state, thrust, torque):
    p, v, R, w = state
    return [v, K_T * thrust / MASS * R[:, 2] - [0.0, 0.0, GRAVITY], R @ hat(w), J_INV @ (torque - np.cross(w, J @ w))]


def rk4(state, thrust, torque, h):
    k1 = derivative(state, thrust, torque)
    k2 = derivative([x + h / 2 * d for x, d in zip(state, k1)], thrust, torque)
    k3 = derivative([x + h / 2 * d for x, d in zip(state, k2)], thrust, torque)
    k4 = derivative([x + h * d for x, d in zip(state, k3)], thrust, torque)
    p, v, R, w = (x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(state, k1, k2, k3, k4))
    u, _, vt = np.linalg.svd(R)  # back onto SO(3): the controller refuses an R 1e-6 from orthonormal
    return [p, v, u @ vt, w]


def fly(fmu):
    """Your loop: (positions (n + 1, 3), final |position_error| as the controller reports it)."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(fmu)
    controller = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName="controller")
    controller.instantiate(loggingOn=True)  # the FMU's messages, e.g. why it refused a step
    controller.setString([vr["reference_source"]], ["external"])
    controller.setReal([vr["mass"], vr["k_T"], vr["gravity"]], [MASS, K_T, GRAVITY])  # your vehicle's values
    controller.setReal([vr[f"inertia[{i},{j}]"] for i in XYZ for j in XYZ], J.ravel())
    state = [np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3)]  # at rest at the origin, 1 m below the path

    def measure(t):
        p, v, R, w = state
        controller.setReal([vr[n] for n in STATE], [*p, *v, *R.ravel(), *w])  # R row by row: R[1,1], R[1,2], ...
        controller.setReal([vr[n] for n in REFERENCE], figure_eight(t))

    controller.setupExperiment(startTime=0.0)
    controller.enterInitializationMode()
    measure(0.0)
    controller.exitInitializationMode()
    positions = [state[0]]
    for n in range(round(STOP / H)):
        measure(n * H)
        controller.doStep(currentCommunicationPoint=n * H, communicationStepSize=H)
        thrust, *torque = controller.getReal([vr["thrust"]] + [vr[f"torque[{k}]"] for k in XYZ])
        state = rk4(state, thrust, np.array(torque), H)  # the command held over [t, t + h]
        positions.append(state[0])
    error = np.linalg.norm(controller.getReal([vr[f"position_error[{k}]"] for k in XYZ]))  # sampled at T - h
    controller.terminate()
    controller.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    return np.array(positions), float(error)


def quadfmu_simulate(ssp, order="sequential"):
    """The project's master on the same scenario, every step: (positions (n + 1, 3), final |position_error|)."""
    record = [f"plant.position[{k}]" for k in XYZ] + [f"controller.position_error[{k}]" for k in XYZ]
    flight = quadfmu.simulate(ssp, stop_time=STOP, step=H, record=record, order=order,
                              output_interval=None, monitors=False)  # every step
    rows = flight.data.matrix()
    return rows[:, 1:4], float(np.linalg.norm(rows[-1, 4:7]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dist", type=Path, default=Path("dist"), help="folder of the FMUs (default: ./dist)")
    parser.add_argument("--json", type=Path, metavar="FILE",
                        help="also write the comparison to FILE as JSON (the numbers printed, unrounded)")
    args = parser.parse_args()
    dist = args.dist
    if not (dist / "QuadrotorSystem.ssp").is_file():
        subprocess.run([sys.executable, "-m", "quadfmu", "build", "--out", str(dist)], check=True)

    positions, error = fly(str(dist / "QuadrotorController.fmu"))
    reference, reference_error = quadfmu_simulate(dist / "QuadrotorSystem.ssp")
    largest = float(np.abs(positions - reference).max())
    print(f"largest position difference from quadfmu simulate: {largest:.3g} m "
          f"over {len(positions)} communication points")
    print(f"final position error: embedded controller {error!r} m, quadfmu simulate {reference_error!r} m")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"tool": "embedded controller", "points": len(positions),
                                          "largest_position_difference": largest,
                                          "final_position_error": error, "master_final_position_error": reference_error,
                                          "master_order": "sequential"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
