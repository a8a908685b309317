"""libcosim (libcosimpy) runs the SSP: CosimExecution.from_ssp_file("dist/QuadrotorSystem.ssp").

libcosim takes the step from the SSD's osp:FixedStepAlgorithm annotation
(1 ms) and applies each component's ParameterBinding (the ~1 kg vehicle's
.ssv files). Its fixed-step algorithm steps every FMU, then exchanges the
values (Jacobi): the command applied over [t, t + h] was computed from the
state at t - h, a one-step delay. It is compared with the master run with the
same ordering, `quadfmu simulate --order jacobi` (and the default ordering is
printed too: 6e-4 m apart on the figure-eight).

Quirks (libcosimpy 0.0.6):
* libcosim prints some 65 "[debug]" lines on stdout while it loads the
  FMUs: log_output_level(CosimLogLevel.WARNING) before from_ssp_file;
* times are integer nanoseconds; a variable's type is a plain int
  (CosimVariableType(v.type));
* the C API takes no parameter-set name: for another set than the SSD's
  binding, set its values (quadfmu.system.start_values) with
  real_initial_value, integer_initial_value, string_initial_value,
  boolean_initial_value before the first step.

    python run.py [--dist DIR] [--json FILE]
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

import quadfmu

STOP, H = 10.0, 0.001  # s
XYZ = (1, 2, 3)


def fly(ssp):
    """(plant positions after each step (n, 3), final |position_error| as the controller reports it)."""
    log_output_level(CosimLogLevel.WARNING)  # before anything loads
    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {name: execution.slave_index_from_instance_name(name) for name in ("controller", "plant")}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
    position = [refs["plant"][f"position[{k}]"] for k in XYZ]
    error = [refs["controller"][f"position_error[{k}]"] for k in XYZ]

    positions = []
    for n in range(round(STOP / H)):
        assert execution.step(), f"libcosim failed at step {n}"
        positions.append(observer.last_real_values(index["plant"], position))
    assert execution.status().current_time == round(STOP * 1e9)  # ns
    return np.array(positions), float(np.linalg.norm(observer.last_real_values(index["controller"], error)))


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

    ssp = dist / "QuadrotorSystem.ssp"
    positions, error = fly(ssp)
    reference, reference_error = quadfmu_simulate(ssp, order="jacobi")
    _, sequential_error = quadfmu_simulate(ssp)
    largest = float(np.abs(positions - reference[1:]).max())
    print(f"largest position difference from quadfmu simulate --order jacobi: "
          f"{largest:.3g} m over {len(positions)} communication points")
    print(f"final position error: libcosim {error!r} m, quadfmu simulate {reference_error!r} m (--order jacobi; "
          f"the default --order sequential: {sequential_error!r} m)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"tool": "libcosim", "points": len(positions),
                                          "largest_position_difference": largest,
                                          "final_position_error": error, "master_final_position_error": reference_error,
                                          "master_order": "jacobi",
                                          "sequential_final_position_error": sequential_error}, indent=2) + "\n")


if __name__ == "__main__":
    main()
