"""The master (the one engine) on the SSP system, and the quadfmu command line."""

import csv
import os
import signal
import stat
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from support import fly

from quadfmu.engine import ArrayRecorder, CsvRecorder, Master, SimulationError
from quadfmu.engine import read_results as read_csv
from quadfmu.system import read_system


@pytest.fixture(scope="session")
def extracted(system_ssp, tmp_path_factory):
    root = tmp_path_factory.mktemp("system")
    with zipfile.ZipFile(system_ssp) as archive:
        archive.extractall(root)
    system = read_system(system_ssp)
    return system, {name: root / c.source for name, c in system.components.items()}


def quadfmu(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "quadfmu", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_master_records_every_output_and_streams_the_same_numbers(extracted, controller_fmu, plant_fmu, tmp_path):
    system, fmus = extracted
    overrides = {"plant.position_start[1]": 3.0, "plant.euler_start[1]": 2.0}
    parameters = system.parameter_sets["quadrotor_1kg"] | overrides
    memory = ArrayRecorder()
    with Master(system, fmus) as master:
        outcome = master.run(parameters, stop_time=2.0, step=0.001, output_interval=0.01,
                             recorders=[memory, CsvRecorder(tmp_path / "run.csv")])
        assert memory.columns == ["time"] + master.output_columns
    result = memory.result()
    assert outcome.rows == len(result) == 201 and outcome.end_time == 2.0 and not outcome.stopped
    assert np.allclose(result["time"], np.arange(201) * 0.01, rtol=0, atol=1e-12)
    # the SSP's system and the pair wired without SSP are the same system
    pair = fly(controller_fmu, plant_fmu, parameters, 2000, record=[f"plant.position[{k}]" for k in (1, 2, 3)])
    for k in (1, 2, 3):
        assert np.array_equal(result[f"plant.position[{k}]"], pair[f"plant.position[{k}]"][::10])
    # the streamed CSV holds the same numbers as the returned array
    written = read_csv(tmp_path / "run.csv")
    assert set(written) == set(result.dtype.names)
    for name in result.dtype.names:
        assert np.array_equal(written[name], result[name]), name


@pytest.mark.slow
def test_a_warm_master_gives_fresh_results_run_after_run(extracted):
    system, fmus = extracted
    parameters = system.parameter_sets["quadrotor_1kg"]
    record = ["plant.position[1]", "controller.lyapunov"]

    def run(master, extra):
        memory = ArrayRecorder()
        master.run(parameters | extra, stop_time=0.5, step=0.001, record=record, recorders=[memory])
        return memory.result()

    with Master(system, fmus) as warm:
        first = run(warm, {"plant.position_start[1]": 2.0})
        other = run(warm, {"plant.position_start[1]": -1.0, "controller.position_gain": 2.0})
        again = run(warm, {"plant.position_start[1]": 2.0})
    with Master(system, fmus) as fresh:
        reference = run(fresh, {"plant.position_start[1]": -1.0, "controller.position_gain": 2.0})
    for name in record:
        assert np.array_equal(first[name], again[name])
        assert np.array_equal(other[name], reference[name])
    assert not np.array_equal(first["plant.position[1]"], other["plant.position[1]"])


@pytest.mark.slow
def test_jacobi_ordering_delays_the_command_by_one_step(extracted):
    system, fmus = extracted
    parameters = system.parameter_sets["quadrotor_1kg"] | {"plant.position_start[1]": 1.0}
    runs = {}
    for order in ("sequential", "jacobi"):
        memory = ArrayRecorder()
        with Master(system, fmus, order=order) as master:
            master.run(parameters, stop_time=0.2, step=0.001, record=["controller.thrust", "plant.applied_thrust"],
                       recorders=[memory])
        runs[order] = memory.result()
    sequential, jacobi = runs["sequential"], runs["jacobi"]
    # sequential: the plant applies over [t_(n-1), t_n] the command output in row n
    assert np.array_equal(sequential["plant.applied_thrust"][1:], sequential["controller.thrust"][1:])
    # jacobi: the command it applies is the one output a row earlier
    assert np.array_equal(jacobi["plant.applied_thrust"][2:], jacobi["controller.thrust"][1:-1])
    assert not np.array_equal(sequential["plant.applied_thrust"], jacobi["plant.applied_thrust"])


def test_master_refuses_bad_names_and_steps(extracted):
    system, fmus = extracted
    with Master(system, fmus) as master:
        for parameters, message in (({"plant.masss": 1.0}, "'plant.masss': plant has no variable 'masss'"),
                                    ({"rotor.mass": 1.0}, "'rotor.mass'"),
                                    ({"plant.position[1]": 1.0}, "is an output and cannot be set")):
            with pytest.raises(SimulationError, match=message):
                master.run(parameters, stop_time=1.0, step=0.001)
        with pytest.raises(SimulationError, match="output interval 0.0015 must be a multiple of the step 0.001"):
            master.run(stop_time=1.0, step=0.001, output_interval=0.0015)
        with pytest.raises(SimulationError, match="cannot be driven"):
            master.run(stop_time=0.002, step=0.001, inputs={"plant.thrust": [1.0, 1.0]})
        with pytest.raises(SimulationError, match="one per step"):
            master.run(stop_time=0.002, step=0.001, inputs={"plant.disturbance_force[1]": [1.0]})
    with pytest.raises(SimulationError, match="order = 'gauss'"):
        Master(system, fmus, order="gauss")


@pytest.mark.slow
def test_cli_default_run_builds_simulates_summarizes_and_plots(tmp_path):
    """The first command a user runs, in an empty folder, under a umask that is not the usual one: every file it
    builds or writes is whole (no partial file beside it) and readable as the umask says. 0o027 keeps the
    group's read bit and takes its write bit, and leaves others nothing, so a mode written as a constant (0o644,
    0o664, 0o600) fails as well as one that ignores the umask."""
    umask = 0o027
    run = subprocess.run([sys.executable, "-m", "quadfmu", "simulate"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, preexec_fn=lambda: os.umask(umask))
    assert run.returncode == 0, run.stderr
    built = ["QuadrotorController.fmu", "QuadrotorPlant.fmu", "QuadrotorSystem.ssp", "QuadrotorClosedLoop.fmu"]
    native = ["QuadrotorControllerNative.fmu", "QuadrotorControllerNative3.fmu"]  # where a C compiler (or ziglang) is
    assert sorted(p.name for p in (tmp_path / "dist").iterdir()) in (sorted(built), sorted(built + native))
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["simulation.csv", "simulation.png"]
    for path in [*(tmp_path / "dist").iterdir(), *(tmp_path / "results").iterdir()]:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path.name
    out = run.stdout
    assert "simulated 20 s" in out
    assert "certificate holds: V rose beyond the tolerance 1e-12 + 1e-09 V at none of 20000 steps" in out
    assert "(within)" in out
    final = float(out.split("final ")[1].split(" m")[0])
    assert final < 1e-3
    data = read_csv(tmp_path / "results/simulation.csv")
    assert data["time"][-1] == pytest.approx(20.0)
    assert len(data["time"]) == 2001
    # plot again from the CSV
    replot = quadfmu("plot", "results/simulation.csv", "--output", "again.png", cwd=tmp_path)
    assert replot.returncode == 0, replot.stderr
    assert (tmp_path / "again.png").stat().st_size > 10_000


@pytest.mark.slow
def test_cli_interrupted_run_keeps_streamed_rows(system_ssp, tmp_path):
    process = subprocess.Popen([sys.executable, "-m", "quadfmu", "simulate", "--ssp", str(system_ssp),
                                "--stop-time", "600", "--no-plot", "--output", "long.csv"],
                               cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = tmp_path / "long.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # the rows go to a partial file beside the result until the run ends
        partial = list(tmp_path.glob(".long.csv.*.partial"))
        if partial and partial[0].stat().st_size > 20_000:
            break
        time.sleep(0.2)
    assert not csv_path.exists()
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted" in err and err.count("\n") <= 2
    with csv_path.open() as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and len(rows) > 10
    assert all(len(r) == len(rows[0]) for r in rows)  # every row whole
    assert not list(tmp_path.glob("*.partial")) and not list(tmp_path.glob(".*.partial"))


def _bad_archive(path, system_ssp, replace):
    with zipfile.ZipFile(system_ssp) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(*replace)
            dst.writestr(item, data)
    return path


@pytest.mark.slow
def test_cli_bad_inputs_give_one_line_and_exit_2(system_ssp, tmp_path):
    corrupt = tmp_path / "corrupt.ssp"
    corrupt.write_bytes(b"not a zip at all")
    escaping = _bad_archive(tmp_path / "escape.ssp", system_ssp,
                            (b'source="resources/QuadrotorPlant.fmu"', b'source="../QuadrotorPlant.fmu"'))
    missing_fmu = _bad_archive(tmp_path / "missing.ssp", system_ssp,
                               (b'source="resources/QuadrotorPlant.fmu"', b'source="resources/Nothing.fmu"'))
    cases = [
        (["--ssp", str(tmp_path / "none.ssp")], "no SSP file"),
        (["--ssp", str(corrupt)], "corrupt.ssp"),
        (["--ssp", str(escaping)], "../QuadrotorPlant.fmu"),
        (["--ssp", str(missing_fmu)], "Nothing.fmu"),
        (["--ssp", str(system_ssp), "--set", "controller.masss=1"], "has no variable 'masss'"),
        (["--ssp", str(system_ssp), "--set", "plant.mass=heavy"], "mass is a Real variable: 'heavy'"),
        (["--ssp", str(system_ssp), "--set", "controller.double_integrator=1.5"], "Integer variable"),
        (["--ssp", str(system_ssp), "--set", "no_equals_sign"], "expected component.variable=VALUE"),
        (["--ssp", str(system_ssp), "--set", "controller.velocity_bound=6"], "infeasible: sup|u|"),
        (["--ssp", str(system_ssp), "--parameter-set", "nope"], "no parameter set 'nope'"),
    ]
    for args, message in cases:
        run = quadfmu("simulate", "--stop-time", "0.5", "--output", "out.csv", "--plot", "out.png", *args,
                      cwd=tmp_path)
        assert run.returncode == 2, (args, run.stderr)
        assert message in run.stderr, (args, run.stderr)
        assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr, run.stderr
        assert not (tmp_path / "out.csv").exists() and not (tmp_path / "out.png").exists(), args
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("a,b\n1,2\n")
    run = quadfmu("plot", str(bad_csv), cwd=tmp_path)
    assert run.returncode == 2 and "not a result file" in run.stderr


@pytest.mark.slow
def test_the_result_loader_reads_what_the_master_writes(extracted, tmp_path):
    from quadfmu import results

    system, fmus = extracted
    memory = ArrayRecorder()
    with Master(system, fmus) as master:
        master.run(system.parameter_sets["quadrotor_1kg"], stop_time=0.2, step=0.001,
                   recorders=[memory, CsvRecorder(tmp_path / "run.csv")])
    loaded = results.load(tmp_path / "run.csv", pandas=False)
    assert loaded.dtype.names == tuple(memory.columns)  # quoted names such as plant.R[1,2] included
    for name in memory.columns:
        assert np.array_equal(loaded[name], memory.result()[name]), name
    try:
        import pandas  # noqa: F401
    except ImportError:
        return
    frame = results.load(tmp_path / "run.csv")
    assert list(frame.columns) == memory.columns and frame["plant.R[1,2]"].tolist() == loaded["plant.R[1,2]"].tolist()


@pytest.mark.slow
def test_simulate_records_every_step_from_the_start(system_ssp):
    import quadfmu

    record = ["plant.position[3]", "controller.thrust"]

    def rows(**kwargs):
        return quadfmu.simulate(system_ssp, stop_time=0.01, step=0.001, record=record, output_interval=None,
                                **kwargs).data.matrix()

    default = rows()
    assert default.shape == (11, 3)
    assert default[:, 0].tolist() == [n * 0.001 for n in range(11)]
    assert default[0, 1] == 0.0 and default[0, 2] > 0.0  # the plant starts at the origin; the controller lifts it
    crazyflie = rows(parameter_set=["crazyflie"])
    assert crazyflie[0, 2] < 0.1 * default[0, 2]  # 27 g instead of ~1 kg
    jacobi = rows(order="jacobi")
    assert jacobi[-1, 1] != default[-1, 1]
