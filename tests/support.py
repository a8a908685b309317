"""Helpers the tests share: the pair flown through the product's one engine, and vehicle parameters."""

from __future__ import annotations

import math
import pickle
import shutil

import numpy as np

from quadfmu.flight import Simulator
from quadfmu.system import fmu_parameters, load_vehicle
from quadfmu.system.names import XYZ, vector

POSITION = vector("position")


def vehicle_parameters(vehicle: str = "quadrotor_1kg", controller=None, plant=None) -> dict:
    """Qualified parameters of a vehicle ('controller.mass', 'plant.position_start[1]'), with overrides."""
    data = load_vehicle(vehicle)
    out = {f"controller.{k}": v for k, v in (fmu_parameters(data, "controller") | (controller or {})).items()}
    out |= {f"plant.{k}": v for k, v in (fmu_parameters(data, "plant") | (plant or {})).items()}
    return out


def fly(controller_fmu, plant_fmu, parameters: dict, n_steps: int, *, h: float = 0.001, order: str = "sequential",
        record=(), output_interval: float | None = None, start_time: float = 0.0) -> dict:
    """The pair run by the master for ``n_steps`` steps of ``h``: qualified name -> column, and 'time'.

    Row n is the plant's state at t_n; the controller's outputs in row n are the command it held
    over [t_(n-1), t_n] (row 0: the command after initialization).
    """
    with Simulator(fmus={"controller": controller_fmu, "plant": plant_fmu}, order=order) as simulator:
        flight = simulator.fly(parameters=parameters, stop_time=start_time + n_steps * h, step=h,
                               start_time=start_time, output_interval=output_interval or h, record=list(record),
                               monitors=False)
    if flight.message:
        raise AssertionError(f"the flight did not complete: {flight.message}")
    return dict(flight.data)


def positions(columns: dict, component: str = "plant") -> np.ndarray:
    """(rows, 3) positions of a flown pair."""
    return np.column_stack([columns[f"{component}.position[{k}]"] for k in XYZ])


def tilted_state(angle=0.4, offset=(0.5, -0.3, 0.8), velocity=(0.2, -0.1, 0.05)) -> list[float]:
    """The controller's 18 measured inputs: position, velocity, R rolled by ``angle`` (row-major), omega."""
    c, s = math.cos(angle), math.sin(angle)
    return list(offset) + list(velocity) + [1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c] + [0.1, -0.2, 0.3]


def shared_build(tmp_path_factory, worker_id: str, name: str, build):
    """build(folder) once per test session, whatever the number of pytest-xdist workers, and its result.

    Under xdist the first worker to ask builds into a folder beside the workers' own, under a file lock; the
    others wait and take its (pickled) result. Without xdist, or where there is no fcntl, each process builds.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        fcntl = None
    if worker_id == "master" or fcntl is None:
        return build(tmp_path_factory.mktemp(name))
    root = tmp_path_factory.getbasetemp().parent / "shared"
    root.mkdir(exist_ok=True)
    folder, done = root / name, root / f"{name}.pickle"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.exists():
            return pickle.loads(done.read_bytes())
        shutil.rmtree(folder, ignore_errors=True)  # what a build that failed in another worker left
        folder.mkdir()
        result = build(folder)
        done.write_bytes(pickle.dumps(result))
        return result
