"""FMU Manipulation Toolbox: `fmutool -check` of both FMUs, and the pair in one container FMU built by `fmucontainer`.

The container is described by a CSV (rule;from_fmu;from_port;to_fmu;to_port):
the two FMU rows, controller first; a LINK row per connection of the SSD;
OUTPUT rows for what the container exposes. With `-sequential` the container
steps its FMUs one after the other in the CSV's order, each with the outputs
just computed: `quadfmu simulate`'s no-delay ordering. fmpy runs the container.

Quirks (fmu-manipulation-toolbox 2.0):
* without -sequential the FMUs step in parallel with the values of the last
  exchange (a one-step delay), and the controller is initialized from
  all-zero inputs (R = 0: it commands hover thrust for the first step);
* `-container QuadrotorSystem.ssp` reads the SSD's connections, but drops
  -sequential and ignores the parameter bindings: use the CSV;
* the build logs the controller's unconnected inputs (reference.*) as ERROR
  with -no-auto-input and still succeeds: they keep their start values.

    python run.py [--dist DIR] [--json FILE]   # writes container/QuadrotorLoop.csv and container/QuadrotorLoop.fmu
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

import quadfmu

STOP, H = 10.0, 0.001  # s
XYZ = (1, 2, 3)
STATE = ([f"position[{k}]" for k in XYZ] + [f"velocity[{k}]" for k in XYZ]
         + [f"R[{i},{j}]" for i in XYZ for j in XYZ] + [f"omega[{k}]" for k in XYZ])
COMMAND = ["thrust"] + [f"torque[{k}]" for k in XYZ]
CONTROLLER, PLANT = "QuadrotorController.fmu", "QuadrotorPlant.fmu"


def tool(name):
    """A command of the toolbox: beside this Python (a virtual environment not activated) or on the PATH."""
    beside = Path(sys.executable).parent / name
    return str(beside) if beside.exists() else name


def check(fmu):
    done = subprocess.run([tool("fmutool"), "-input", str(fmu), "-check"], capture_output=True, text=True)
    verdict = [line.split("|", 1)[-1].strip() for line in (done.stdout + done.stderr).splitlines()
               if "compliant" in line or "semantic error" in line.lower() or "ERROR" in line]
    print(f"fmutool -check {fmu.name}: exit {done.returncode}: {' '.join(verdict)}")
    if done.returncode != 0:
        sys.exit(f"fmutool -check {fmu.name} failed:\n{done.stdout}{done.stderr}")
    return {"exit": done.returncode, "verdict": " ".join(verdict)}


def build_container(dist, folder):
    folder.mkdir(exist_ok=True)
    for name in (CONTROLLER, PLANT):
        shutil.copyfile(dist / name, folder / name)
    rows = ["rule;from_fmu;from_port;to_fmu;to_port", f"FMU;{CONTROLLER};;;", f"FMU;{PLANT};;;"]
    rows += [f"LINK;{PLANT};{name};{CONTROLLER};{name}" for name in STATE]
    rows += [f"LINK;{CONTROLLER};{name};{PLANT};{name}" for name in COMMAND]
    rows += [f"OUTPUT;{PLANT};position[{k}];;plant.position[{k}]" for k in XYZ]
    rows += [f"OUTPUT;{CONTROLLER};position_error[{k}];;controller.position_error[{k}]" for k in XYZ]
    (folder / "QuadrotorLoop.csv").write_text("\n".join(rows) + "\n")
    subprocess.run([tool("fmucontainer"), "-fmu-directory", str(folder), "-container", f"QuadrotorLoop.csv:{H}",
                    "-sequential", "-no-auto-input", "-no-auto-output", "-no-auto-link"],
                   check=True, capture_output=True)
    return folder / "QuadrotorLoop.fmu"


def fly(container):
    """(plant positions (n + 1, 3), final |position_error| as the controller reports it), fmpy running it."""
    outputs = [f"plant.position[{k}]" for k in XYZ] + [f"controller.position_error[{k}]" for k in XYZ]
    result = simulate_fmu(str(container), stop_time=STOP, step_size=H, output_interval=H, output=outputs)
    positions = np.column_stack([result[name] for name in outputs[:3]])
    return positions, float(np.linalg.norm([result[name][-1] for name in outputs[3:]]))  # sampled at T - h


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

    checks = {name: check(dist / name) for name in (CONTROLLER, PLANT)}
    container = build_container(dist, Path("container"))
    positions, error = fly(container)
    reference, reference_error = quadfmu_simulate(dist / "QuadrotorSystem.ssp")
    largest = float(np.abs(positions - reference).max())
    print(f"largest position difference from quadfmu simulate: {largest:.3g} m "
          f"over {len(positions)} communication points")
    print(f"final position error: fmucontainer -sequential {error!r} m, quadfmu simulate {reference_error!r} m")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"tool": "fmucontainer -sequential", "points": len(positions),
                                          "largest_position_difference": largest,
                                          "final_position_error": error, "master_final_position_error": reference_error,
                                          "master_order": "sequential",
                                          "checks": checks}, indent=2) + "\n")


if __name__ == "__main__":
    main()
