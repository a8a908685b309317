"""The controller FMU as the policy of a gymnasium environment: fmugym wraps the plant FMU, fmpy steps the controller.

fmugym makes one co-simulation FMU a gymnasium.Env: the action goes to the
FMU's inputs (the plant's thrust and torque), step() calls doStep, the
observation is the outputs read after it (the state at t + dt). The policy
is QuadrotorController.fmu: observation at t -> controller doStep(t) ->
command -> env.step, the no-delay ordering of `quadfmu simulate`. A learning
agent would take the controller's place, or add a residual to its command;
compute_reward is where its objective goes.

Both FMUs keep their start values: the ~1 kg vehicle and the figure-eight,
the parameter set the SSD binds.

Quirks (fmugym 0.2.0, gymnasium 0.29.1):
* observations are float32: the controller would see a rounded state (R
  about 1e-7 from orthonormal; 5e-8 m off after 10 s). _get_fmu_output is
  overridden below to keep the doubles;
* _noisy_init writes self.init_states, which FMUGym never creates: set it
  before super().__init__ (it sets Real values only);
* compute_reward is abstract; observations and actions are in the FMU's
  variable order, not the config's; reset() frees and extracts the FMU again.

    python run.py [--dist DIR] [--json FILE]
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
from fmugym import FMUGym, FMUGymConfig, VarSpace

import quadfmu

STOP, H = 10.0, 0.001  # s
XYZ = (1, 2, 3)
STATE = ([f"position[{k}]" for k in XYZ] + [f"velocity[{k}]" for k in XYZ]
         + [f"R[{i},{j}]" for i in XYZ for j in XYZ] + [f"omega[{k}]" for k in XYZ])
COMMAND = ["thrust"] + [f"torque[{k}]" for k in XYZ]


class QuadrotorEnv(FMUGym):
    """The plant: action thrust and torque[1..3], observation the state (position, velocity, R, omega)."""

    def __init__(self, config):
        self.init_states = {}  # value reference -> Real start value, read by _noisy_init
        super().__init__(config)

    def compute_reward(self, obs, info):
        return -float(np.linalg.norm(obs[:3] - [0.0, 0.0, 1.0]))  # e.g. distance to a hover point

    def _get_fmu_output(self):  # the doubles, not float32
        values = self.fmu.getReal(list(self.output_dict.values()))
        self.observation = {name: np.array([value]) for name, value in zip(self.output_dict, values)}
        return self.observation


def make_env(plant_fmu):
    inputs, outputs = VarSpace("inputs"), VarSpace("outputs")
    inputs.add_var_box("thrust", -100.0, 100.0)
    for name in COMMAND[1:]:
        inputs.add_var_box(name, -10.0, 10.0)
    for name in STATE:
        outputs.add_var_box(name, -1e6, 1e6)
    config = FMUGymConfig(fmu_path=plant_fmu, start_time=0.0, stop_time=STOP, sim_step_size=H, action_step_size=H,
                          inputs=inputs, outputs=outputs, random_vars=VarSpace("random_vars"))
    env = QuadrotorEnv(config)
    assert list(env.output_dict) == STATE and list(env.input_dict) == COMMAND  # the FMU's order
    return env


def fly(dist):
    """(plant positions (n + 1, 3), final |position_error| as the controller reports it)."""
    env = make_env(str(dist / "QuadrotorPlant.fmu"))
    fmu = str(dist / "QuadrotorController.fmu")
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(fmu)
    policy = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                       instanceName="controller")
    policy.instantiate(loggingOn=True)
    policy.setupExperiment(startTime=0.0)
    policy.enterInitializationMode()
    obs, _ = env.reset()
    policy.setReal([vr[n] for n in STATE], list(obs))
    policy.exitInitializationMode()

    positions = [obs[:3]]
    for n in range(round(STOP / H)):
        policy.setReal([vr[n] for n in STATE], list(obs))
        policy.doStep(n * H, H)
        action = np.array(policy.getReal([vr[name] for name in COMMAND]))
        obs, reward, terminated, truncated, _ = env.step(action)
        positions.append(obs[:3])
    error = float(np.linalg.norm(policy.getReal([vr[f"position_error[{k}]"] for k in XYZ])))  # sampled at T - h
    env.close()
    policy.terminate()
    policy.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    return np.array(positions), error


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

    positions, error = fly(dist)
    reference, reference_error = quadfmu_simulate(dist / "QuadrotorSystem.ssp")
    largest = float(np.abs(positions - reference).max())
    print(f"largest position difference from quadfmu simulate: {largest:.3g} m "
          f"over {len(positions)} communication points")
    print(f"final position error: fmugym {error!r} m, quadfmu simulate {reference_error!r} m")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"tool": "fmugym", "points": len(positions),
                                          "largest_position_difference": largest,
                                          "final_position_error": error, "master_final_position_error": reference_error,
                                          "master_order": "sequential"}, indent=2) + "\n")


if __name__ == "__main__":
    main()
