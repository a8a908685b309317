"""Parameter sweeps (quadfmu sweep) on dask.distributed, and their report (quadfmu report)."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadfmu import cli
from quadfmu.engine import ArrayRecorder, Master
from quadfmu.engine import read_results as read_csv
from quadfmu.sweeps.cases import prepare
from quadfmu.monitors.metrics import run_metrics
from quadfmu.engine import Outcome
from quadfmu.sweeps.runner import RECORDED, SspPayload, WarmSystem, run_case, run_sweep, simulate_case
from quadfmu.sweeps.spec import METRICS, SpecError, load_spec
from quadfmu.sweeps.table import read_table
from quadfmu.system import read_system

REPO = Path(__file__).resolve().parents[2]
OPTION1 = {"controller.double_integrator": 1, "controller.position_gain": 0.8, "controller.position_bound": 1.0,
           "controller.velocity_bound": 2.0, "controller.k_sigma": 0.5}
# Quantities that differ from run to run of the same SPEC (the machine's timing).
UNTIMED = [c for c in METRICS if c != "wall_time"]


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def write_spec(path: Path, ssp: Path, *, runs=4, seed=7, stop_time=3.0, extra="", law=True, random=True) -> Path:
    text = [f'[sweep]\nssp = "{ssp}"\nscenario = "hover"\nstop_time = {stop_time}\nruns = {runs}\nseed = {seed}\n',
            '[set]\n"plant.position_start[1]" = 2.0\n']
    if law:
        text.append("[grid.law.option1]\n" + "".join(f'"{k}" = {_toml(v)}\n' for k, v in OPTION1.items())
                    + '[grid.law.option2]\n"controller.double_integrator" = 2\n')
    if random:
        text.append('[random]\n'
                    '"plant.mass" = { uniform = [-0.2, 0.2], relative_to = "controller.mass" }\n'
                    '"plant.euler_start[1]" = { uniform = [-170, 170], unit = "deg" }\n'
                    '"plant.disturbance_force[1]" = { choice = [0.0, 0.3] }\n')
    path.write_text("\n".join(text) + extra)
    return path


def table_rows(path: Path) -> dict:
    columns, rows = read_table(path)
    return {r["run"]: r for r in rows}


def same_row(a: dict, b: dict) -> bool:
    for key in set(a) - {"wall_time"}:
        x, y = a[key], b[key]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            return False
    return True


# ------------------------------------------------------------------------------------------ the SPEC


@pytest.mark.parametrize("body, fragment", [
    ('[random]\n"plant.masss" = { uniform = [0.9, 1.1] }\n', "'plant.masss': plant has no variable 'masss'"),
    ('[grid]\n"rotor.mass" = [1.0]\n', "no component 'rotor'"),
    ('[grid]\n"controller.position_gain" = []\n', "'controller.position_gain': the grid is empty"),
    ('[grid.law.a]\n', "[grid.law.a] is empty"),
    ('[random]\n"plant.mass" = { uniform = [0.9, 1.1], spread = 2 }\n', "unknown key 'spread'"),
    ('[random]\n"plant.mass" = { triangular = [0.9, 1.1] }\n', "unknown key 'triangular'"),
    ('[random]\n"controller.double_integrator" = { uniform = [1, 2] }\n', "is a Integer parameter"),
    ('[set]\n"controller.position[1]" = 1.0\n', "input fed by a connection"),
    ('[grid]\n"controller.thrust" = [1.0]\n', "is an output and cannot be set"),
    ('[set]\n"plant.mass" = 1.0\n[grid]\n"plant.mass" = [1.0, 2.0]\n', "'plant.mass' is given twice"),
    ('[random]\n"plant.mass" = { uniform = [-0.1, 0.1], relative_to = "controller.mas" }\n',
     "relative_to 'controller.mas': controller has no variable 'mas'"),
    ('[random]\n"plant.mass" = { uniform = [-0.1, 0.1], relative_to = "controller" }\n'
     '"controller.mass" = { uniform = [-0.1, 0.1], relative_to = "plant" }\n', "goes round in a circle"),
    ('[set]\n"controller.trajectory" = 3.0\n', "String variable"),
    ('[random]\n"wind.gust_speed" = { uniform = [0, 1] }\n', "wind has no parameter 'gust_speed'"),
    ('[set]\n"wind.gust_time_constant" = 0.0\n', "must be positive (s)"),
    ('[grid]\n"wind.gust_std[1]" = [0.1, -0.1]\n', "must be a finite number >= 0"),
    ('[random]\n"wind.gust_std[2]" = { normal = [0.2, 0.1] }\n', "a normal draw can be negative"),
    ('[random]\n"wind.gust_time_constant" = { uniform = [0.0, 2.0] }\n', "the lower bound 0.0 must be positive"),
    ('[sweep]\nruns = 0\n', "runs = 0 must be a whole number >= 1"),
    ('[sweep\n', "not valid TOML"),
])
@pytest.mark.slow
def test_bad_spec_is_one_line_and_runs_nothing(system_ssp, tmp_path, capsys, body, fragment):
    spec = tmp_path / "bad.toml"
    spec.write_text(body if body.startswith("[sweep") else f'[sweep]\nstop_time = 1.0\n{body}')
    table = tmp_path / "table.csv"
    code = cli.main(["sweep", str(spec), "--ssp", str(system_ssp), "--output", str(table), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("quadfmu: "), err
    assert fragment in err, err
    assert not table.exists()


@pytest.mark.slow
def test_bad_spec_from_the_command_line(system_ssp, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nstop_time = 1.0\n[grid]\n"plant.position_start[1]" = []\n')
    run = subprocess.run([sys.executable, "-m", "quadfmu", "sweep", str(spec), "--ssp", str(system_ssp)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        f"quadfmu: {spec} [grid]: 'plant.position_start[1]': the grid is empty"]
    assert not (tmp_path / "results").exists()


@pytest.mark.slow
def test_runs_are_reproducible_paired_and_relative(system_ssp, tmp_path):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=6)
    prepared = prepare(load_spec(spec), system_ssp)
    cases = [prepared.case(r) for r in range(load_spec(spec).total_runs)]
    assert len(cases) == 12
    again = prepare(load_spec(spec), system_ssp)
    assert [again.case(r) for r in range(12)] == cases
    other = prepare(load_spec(write_spec(tmp_path / "o.toml", system_ssp, runs=6, seed=8)), system_ssp)
    assert other.case(0)["parameters"]["plant.mass"] != cases[0]["parameters"]["plant.mass"]
    for case in cases:
        p = case["parameters"]
        assert 0.8 * p["controller.mass"] <= p["plant.mass"] <= 1.2 * p["controller.mass"]
        assert abs(p["plant.euler_start[1]"]) <= math.radians(170)
        assert p["plant.disturbance_force[1]"] in (0.0, 0.3)
        assert p["plant.position_start[1]"] == 2.0 and p["controller.trajectory"] == "hover"
        assert case["labels"]["law"] == ("option1" if case["point"] == 0 else "option2")
        assert p["controller.double_integrator"] == (1 if case["point"] == 0 else 2)
    # the two laws of one sample see the same draws; more runs keep the earlier ones
    for a, b in zip(cases[::2], cases[1::2]):
        assert a["sample"] == b["sample"] and a["parameters"]["plant.mass"] == b["parameters"]["plant.mass"]
    more = prepare(load_spec(write_spec(tmp_path / "m.toml", system_ssp, runs=9)), system_ssp)
    assert [more.case(r) for r in range(12)] == cases


# ------------------------------------------------------------------------------------------ one run


@pytest.mark.slow
def test_reset_instances_give_the_results_of_fresh_ones_and_of_the_master(system_ssp, tmp_path):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=2,
                      extra='"wind.gust_std[2]" = { uniform = [0.1, 0.3] }\n')
    prepared = prepare(load_spec(spec), system_ssp)
    reused = WarmSystem(system_ssp)
    try:
        instances = dict(reused.simulator.master.instances)
        flight = simulate_case(prepared, 0, reused)
        assert flight.outcome is Outcome.COMPLETED and flight.message == ""
        first = dict(flight.data)
        simulate_case(prepared, 3, reused)
        again = dict(simulate_case(prepared, 0, reused).data)
        assert reused.simulator.master.instances == instances  # reset, not instantiated again
        fresh_runner = WarmSystem(system_ssp)
        fresh = dict(simulate_case(prepared, 0, fresh_runner).data)
        fresh_runner.close()
        for name in first:
            assert np.array_equal(first[name], again[name]), name
            assert np.array_equal(first[name], fresh[name]), name
        # the gusts are the seed's: the same run twice is the same, another sample is not
        assert not np.array_equal(first["plant.position[2]"], simulate_case(prepared, 2, reused).data["plant.position[2]"])

        # without gusts, a run is the master's run of the same parameters (constant wind included)
        calm = prepare(load_spec(write_spec(tmp_path / "c.toml", system_ssp, runs=2)), system_ssp)
        case = next(calm.case(r) for r in range(4) if calm.case(r)["parameters"]["plant.disturbance_force[1]"] > 0)
        calm_flight = simulate_case(calm, case["run"], reused)
        assert calm_flight.outcome is Outcome.COMPLETED
        ours = dict(calm_flight.data)
    finally:
        reused.close()
    system = read_system(system_ssp)
    root = tmp_path / "x"
    with zipfile.ZipFile(system_ssp) as archive:
        archive.extractall(root)
    fmus = {name: root / c.source for name, c in system.components.items()}
    memory = ArrayRecorder()
    with Master(system, fmus) as master:
        master.run(case["parameters"], stop_time=3.0, step=0.001, output_interval=0.01, recorders=[memory])
    result = memory.result()
    assert list(ours) == ["time"] + RECORDED
    for name in ours:
        assert np.array_equal(ours[name], result[name]), name


@pytest.mark.slow
def test_failed_runs_are_rows_with_the_reason(system_ssp, tmp_path):
    payload = SspPayload.of(system_ssp)
    spec = write_spec(tmp_path / "f.toml", system_ssp, runs=1, law=False, random=False, stop_time=2.0,
                      extra='[grid]\n"controller.position_bound" = [1.5, 20.0]\n'
                            '"plant.mass" = { values = [0.0, 2.0], relative_to = "controller.mass" }\n'
                            '[criteria]\ndivergence = 3.0\nfinal_position_error = 0.5\n')
    prepared = prepare(load_spec(spec), system_ssp)
    settings = prepared.settings()
    rows = [run_case(payload, prepared.case(r), settings) for r in range(4)]
    by = {(r["controller.position_bound"], r["plant.mass"]): r for r in rows}
    assert by[1.5, 1.0]["success"] is False and by[1.5, 1.0]["reason"].startswith("not converged: final position")
    infeasible = by[20.0, 1.0]
    assert infeasible["success"] is False and "infeasible: sup|u|" in infeasible["reason"]
    assert infeasible["reason"].startswith("initialization failed") and math.isnan(infeasible["rms_position_error"])
    heavy = by[1.5, 3.0]
    assert heavy["success"] is False and heavy["reason"].startswith("diverged: position error")
    assert heavy["max_position_error"] > 3.0
    # a failed run leaves the cached instances usable: the same run again gives the same row
    again = run_case(payload, prepared.case(0), settings)
    assert same_row(again, rows[0])


# ------------------------------------------------------------------------------------------ sweeps


@pytest.mark.slow
def test_small_sweep_on_a_local_cluster(system_ssp, tmp_path, capsys):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=4, stop_time=2.0)
    table = tmp_path / "sweep.csv"
    result = run_sweep(spec, table, workers=2, progress=False)
    assert (result.total, result.ran, result.workers) == (8, 8, 2)
    columns, rows = read_table(table)
    assert columns[:4] == ["run", "sample", "point", "law"]
    assert sorted(r["run"] for r in rows) == list(range(8))
    assert all(r["success"] for r in rows), [r["reason"] for r in rows]
    with table.open() as f:
        assert sum(1 for _ in f) == 9

    # a row is what a single 'quadfmu simulate' of its parameters gives
    prepared = prepare(load_spec(spec), system_ssp)
    by_run = {r["run"]: r for r in rows}
    for run in (0, 5):
        case = prepared.case(run)
        sets = [f"{k}={v}" for k, v in case["parameters"].items() if prepared.base.get(k) != v]
        out = tmp_path / f"single{run}.csv"
        args = ["simulate", "--ssp", str(system_ssp), "--parameter-set", "quadrotor_1kg", "--parameter-set",
                "scenario_hover", "--stop-time", "2", "--output", str(out), "--no-plot", "--json"]
        for item in sets:
            args += ["--set", item]
        capsys.readouterr()
        assert cli.main(args) == 0
        single = json.loads(capsys.readouterr().out)
        for name in ("rms_position_error", "max_position_error", "final_position_error", "settling_time",
                     "steady_rms_position_error", "min_thrust", "max_thrust", "thrust_bound", "max_torque",
                     "final_yaw_error", "time_at_limits"):
            value = single[name]
            assert by_run[run][name] == value or (value is None and math.isnan(by_run[run][name])), (run, name)
        verdict = single["verdict"]
        assert by_run[run]["certificate"] == verdict["label"] and by_run[run]["lyapunov_rises"] == verdict["rises"]
        # the same run's recorded rows give the same metrics but V, which the master checks at every step
        recorded = run_metrics(read_csv(out))
        assert recorded["final_position_error"] == single["final_position_error"]
        for name in case["labels"]:
            assert by_run[run][name] == case["labels"][name]

    # the seed's reproducibility: another sweep (one worker) writes the same rows
    again = tmp_path / "again.csv"
    run_sweep(spec, again, workers=1, progress=False)
    first, second = table_rows(table), table_rows(again)
    assert first.keys() == second.keys()
    assert all(same_row(first[k], second[k]) for k in first)

    # an existing table is not overwritten by accident
    with pytest.raises(SpecError, match="exists: pass --resume"):
        run_sweep(spec, table, workers=1, progress=False)

    # the report, in both formats (the worst runs flown again for one of them: the renderers share the figures)
    for name, worst in (("report.html", "2"), ("report.md", "0")):
        assert cli.main(["report", str(table), "--output", str(tmp_path / name), "--worst", worst]) == 0
        text = (tmp_path / name).read_text()
        assert "8 runs, 8 succeeded" in text and ("worst" in text) == (worst != "0")
        for png in ("errors.png", "success.png", "final_error.png") + (("worst.png",) if worst != "0" else ()):
            assert (tmp_path / f"{Path(name).stem}_files" / png).stat().st_size > 1000, png


def _wait_for_rows(table: Path, n: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if table.exists() and len(table.read_text().splitlines()) > n:
            return
        time.sleep(0.05)
    raise AssertionError(f"{table} did not get {n} rows in {timeout} s")


def _group_gone(pgid: int, timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_resume_after_a_killed_sweep(system_ssp, tmp_path):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=12, stop_time=2.0)
    table = tmp_path / "sweep.csv"
    process = subprocess.Popen([sys.executable, "-m", "quadfmu", "sweep", str(spec), "--output", str(table),
                                "--workers", "2", "--no-progress"], cwd=REPO, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_rows(table, 3, timeout=120)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the client, its cluster and its workers
        process.wait(timeout=30)
        process.stderr.close()
    assert _group_gone(process.pid), "processes of the killed sweep are still running"
    kept = table_rows(table)
    assert 3 <= len(kept) < 24
    with table.open("a") as f:
        f.write("23,11,1,option2,1.01")  # a row cut short by the kill
    result = run_sweep(spec, table, workers=2, resume=True, progress=False)
    assert result.skipped == len(kept) and result.ran == 24 - len(kept)
    done = table_rows(table)
    assert sorted(done) == list(range(24))
    assert len(table.read_text().splitlines()) == 25
    assert all(same_row(kept[k], done[k]) for k in kept)
    # nothing left to do
    assert run_sweep(spec, table, resume=True, progress=False).ran == 0
    # another SPEC cannot resume this table
    other = write_spec(tmp_path / "o.toml", system_ssp, runs=12, stop_time=2.0, seed=99)
    copied = tmp_path / "copied" / "k2.csv"  # the table alone, without its .spec.json
    copied.parent.mkdir()
    copied.write_bytes(table.read_bytes())
    with pytest.raises(SpecError, match="holds runs of another SPEC"):
        run_sweep(other, copied, workers=1, resume=True, progress=False)
    with pytest.raises(SpecError, match="another SPEC"):
        run_sweep(other, table, resume=True, progress=False)


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_its_workers(system_ssp, tmp_path):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=12, stop_time=2.0)
    table = tmp_path / "sweep.csv"
    process = subprocess.Popen([sys.executable, "-m", "quadfmu", "sweep", str(spec), "--output", str(table),
                                "--workers", "2", "--no-progress"], cwd=REPO, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_rows(table, 2, timeout=120)
        os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C sends to the terminal's process group
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)
    assert process.returncode == 130, (process.returncode, out[-2000:], err[-3000:])
    assert err.strip().splitlines() == ["quadfmu: interrupted; the finished runs are in the table (--resume adds "
                                        "the others)"], err
    assert _group_gone(process.pid)
    assert 2 <= len(table_rows(table)) < 24


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=20)


@pytest.mark.slow
def test_sweep_through_a_separate_scheduler_and_worker(system_ssp, tmp_path):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=2, stop_time=2.0)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    started = dict(cwd=tmp_path, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard", "--no-show"], **started)
    worker = None
    try:
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1",
                                   "--death-timeout", "60"], **started)
        table = tmp_path / "remote.csv"
        run = subprocess.run([sys.executable, "-m", "quadfmu", "sweep", str(spec), "--output", str(table),
                              "--scheduler", address, "--no-progress"], cwd=REPO, capture_output=True, text=True,
                             timeout=180)
        assert run.returncode == 0, run.stderr
        assert "on 1 workers" in run.stdout
    finally:
        if worker is not None:
            _stop(worker)
        _stop(scheduler)
    rows = table_rows(table)
    assert sorted(rows) == [0, 1, 2, 3]
    # the same rows as the runs made in this process
    prepared = prepare(load_spec(spec), system_ssp)
    payload = SspPayload.of(system_ssp)
    for run in rows:
        local = run_case(payload, prepared.case(run), prepared.settings())
        assert same_row({k: rows[run][k] for k in local}, local), run


@pytest.mark.slow
def test_bad_scheduler_address_is_one_line(system_ssp, tmp_path, capsys):
    spec = write_spec(tmp_path / "s.toml", system_ssp, runs=1)
    port = _free_port()
    code = cli.main(["sweep", str(spec), "--output", str(tmp_path / "t.csv"), "--scheduler",
                     f"tcp://127.0.0.1:{port}", "--timeout", "3", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot reach the scheduler" in err, err


@pytest.mark.slow
def test_report_groups_by_two_columns_with_a_heatmap_a_paired_view_and_the_worst_runs_it_plots(system_ssp,
                                                                                                tmp_path):
    spec = write_spec(tmp_path / "g.toml", system_ssp, runs=2, stop_time=1.0, random=False,
                      extra='[grid.adaptation.off]\n"controller.adaptive_thrust" = false\n'
                            '[grid.adaptation.on]\n"controller.adaptive_thrust" = true\n'
                            '[criteria]\nfinal_position_error = 0.001\n')  # nothing converges in 1 s: 0 % bars
    table = tmp_path / "g.csv"
    run_sweep(spec, table, workers=1, progress=False)
    out = tmp_path / "g.md"
    assert cli.main(["report", str(table), "--output", str(out), "--worst", "3", "--group-by", "law",
                     "--group-by", "adaptation"]) == 0
    text = out.read_text()
    for group in ("law = option1, adaptation = off", "law = option2, adaptation = on"):
        assert group in text
    assert "heatmap.png" in text and "paired.png" in text
    worst = text.split("## The 3 worst runs")[1]
    assert worst.count("\n| ") - 2 == 3  # header and rule, then the 3 runs the figure shows
    with pytest.raises(SpecError, match="not a swept column"):
        from quadfmu.sweeps.report import write_report

        write_report(table, tmp_path / "x.md", group_by=["mass"], worst=0)
