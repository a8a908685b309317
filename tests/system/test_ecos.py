"""The FMU pair in ecos, a native (C++) host: the guarded FMUs with no preload, the bare ones with one.

ecos steps the pair in the Jacobi ordering (both FMUs step from t with the inputs of the last exchange,
then the connections are copied), so its trajectory is the Jacobi master's. ecos writes its
CSV with 6 decimals, so the agreement is checked to that resolution: |ecos - fmpy| <= 5e-7 (+1e-9),
and every printed position equals the fmpy loop's value printed with 6 decimals.
"""

import os
import subprocess

import numpy as np
import pytest

from support import fly, positions as position_columns, vehicle_parameters

from quadfmu.export import write_system_archive
from quadfmu.export.native_host import NativeHostError, ecos_executable, native_host_environment, read_ecos_csv
from quadfmu.system import read_system

pytestmark = pytest.mark.slow

H = 0.001
N_STEPS = 5_000  # 5 s: long enough for the two orderings to part by more than the 1e-5 m the test asks
STOP = N_STEPS * H + H / 2  # ecos sums its time and stops before a step past the stop time
XYZ = (1, 2, 3)
POSITION = [f"position[{k}]" for k in XYZ]
CSV_RESOLUTION = 5e-7  # ecos prints values with std::to_string: 6 decimals
CSV_CONFIG = """<?xml version="1.0" encoding="UTF-8"?>
<ecos:CsvConfig xmlns:ecos="http://github.com/Ecos-platform/ecos">
  <ecos:components>
    <ecos:component name="plant">{plant}</ecos:component>
    <ecos:component name="controller"><ecos:variable name="thrust"/></ecos:component>
  </ecos:components>
</ecos:CsvConfig>
""".format(plant="".join(f'<ecos:variable name="{name}"/>' for name in POSITION))


@pytest.fixture(scope="module")
def ecos(tmp_path_factory):
    try:
        return ecos_executable(tmp_path_factory.mktemp("ecos"))
    except NativeHostError as error:
        pytest.skip(f"ecos is not available: {error}")


def system_ssp(controller_fmu, plant_fmu, folder):
    """QuadrotorSystem.ssp of the two FMUs and the parameters it gives them."""
    ssp = write_system_archive(controller_fmu, plant_fmu, folder / "QuadrotorSystem.ssp")
    return ssp, read_system(ssp).parameter_sets["quadrotor_1kg"]


@pytest.fixture(scope="module")
def master(guarded_fmu_dir, tmp_path_factory):
    """order -> (positions, thrust) of the master on the system's parameters; the guard changes no number, so
    one flight of each ordering serves the guarded and the bare FMUs."""
    controller, plant = guarded_fmu_dir / "QuadrotorController.fmu", guarded_fmu_dir / "QuadrotorPlant.fmu"
    _, parameters = system_ssp(controller, plant, tmp_path_factory.mktemp("master"))
    out = {}
    for order in ("jacobi", "sequential"):
        columns = fly(controller, plant, vehicle_parameters() | parameters, N_STEPS, h=H, order=order,
                      record=["controller.thrust"] + [f"plant.{n}" for n in POSITION])
        out[order] = position_columns(columns), columns["controller.thrust"]
    return out


def run_ecos(ecos, ssp, cwd, extra_env):
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"} | extra_env
    (cwd / "csv.xml").write_text(CSV_CONFIG)
    result = subprocess.run([str(ecos), "simulate", "--path", str(ssp), "--stepSize", str(H), "--stopTime", str(STOP),
                             "--csvConfig", "csv.xml"], cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    return result, cwd / f"{ssp.stem}.csv"


def check_against_the_master(csv, master):
    columns = read_ecos_csv(csv)
    time = columns["time"]
    assert len(time) == N_STEPS + 1 and time[0] == 0.0 and time[-1] == N_STEPS * H
    positions = np.column_stack([columns[f"plant::{n}"] for n in POSITION])
    jacobi, thrust = master["jacobi"]
    assert np.max(np.abs(positions - jacobi)) <= CSV_RESOLUTION + 1e-9
    # in fact every value is the fmpy loop's, printed the same way
    assert np.array_equal(positions, np.vectorize(lambda x: float(f"{x:f}"))(jacobi))
    assert np.max(np.abs(columns["controller::thrust"] - thrust)) <= CSV_RESOLUTION + 1e-9
    sequential, _ = master["sequential"]
    assert np.max(np.abs(positions - sequential)) > 1e-5  # not the ordering without the command delay
    return np.max(np.abs(positions - jacobi))


def test_ecos_flies_the_guarded_fmus_without_a_preload(ecos, guarded_fmu_dir, master, tmp_path):
    controller, plant = guarded_fmu_dir / "QuadrotorController.fmu", guarded_fmu_dir / "QuadrotorPlant.fmu"
    ssp, _ = system_ssp(controller, plant, tmp_path / "ssp")
    result, csv = run_ecos(ecos, ssp, tmp_path, native_host_environment())
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    check_against_the_master(csv, master)


def test_ecos_with_libpython_preloaded_flies_the_bare_fmus(ecos, unguarded_fmu_dir, master, tmp_path):
    controller, plant = unguarded_fmu_dir / "QuadrotorController.fmu", unguarded_fmu_dir / "QuadrotorPlant.fmu"
    ssp, _ = system_ssp(controller, plant, tmp_path / "ssp")
    result, csv = run_ecos(ecos, ssp, tmp_path, native_host_environment(preload=True))
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    check_against_the_master(csv, master)


def test_ecos_cannot_load_the_bare_fmus_without_the_preload(ecos, unguarded_fmu_dir, tmp_path):
    controller, plant = unguarded_fmu_dir / "QuadrotorController.fmu", unguarded_fmu_dir / "QuadrotorPlant.fmu"
    ssp, _ = system_ssp(controller, plant, tmp_path / "ssp")
    result, csv = run_ecos(ecos, ssp, tmp_path, native_host_environment())
    assert result.returncode != 0  # dlopen: undefined symbol _Py_NoneStruct; ecos 0.7.2 then crashes
    assert not csv.exists() or len(csv.read_text().splitlines()) <= 1


def test_native_host_environment():
    env = native_host_environment(preload=True)
    preload = env["LD_PRELOAD"].split()[0]
    assert os.path.isfile(preload) and "libpython" in os.path.basename(preload)
    assert "LD_PRELOAD" not in native_host_environment()
    assert all(isinstance(v, str) for v in env.values())
