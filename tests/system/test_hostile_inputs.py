"""A second round of hostile inputs: damaged FMUs inside an SSP, sweeps and tables tampered with, a disk that fills.

Each ends in a status or one line and exit 2 (3 for a sweep whose workers were lost), never a traceback, a hang
or a lost run.
"""

import csv
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
BILLION_LAUGHS = (b'<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
                  + b"".join(b'<!ENTITY lol%d "%s">' % (k, b"&lol%d;" % (k - 1) * 10 if k > 1 else b"&lol;" * 10)
                             for k in range(1, 10))
                  + b']>\n<fmiModelDescription fmiVersion="2.0" modelName="&lol9;" guid="x"/>\n')


def quadfmu(*args, cwd, timeout=300, **kwargs):
    return subprocess.run([sys.executable, "-m", "quadfmu", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, **kwargs)


def one_line(run, fragment, code=2):
    assert run.returncode == code, (run.returncode, run.stdout[-1000:], run.stderr[-2000:])
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr, run.stderr
    assert fragment in run.stderr, run.stderr


def _with_controller(system_ssp: Path, out: Path, replace) -> Path:
    """A copy of the system whose controller FMU member (the one its SSD names) is ``replace(fmu_bytes)``."""
    from quadfmu.system.ssp_reader import read_system

    member = read_system(system_ssp).components["controller"].source
    with zipfile.ZipFile(system_ssp) as source, zipfile.ZipFile(out, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == member:
                data = replace(data)
            target.writestr(info, data)
    return out


def _fmu_with_description(data: bytes, description: bytes | None) -> bytes:
    import io

    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as source, zipfile.ZipFile(out, "w") as target:
        for info in source.infolist():
            if info.filename == "modelDescription.xml":
                if description is not None:
                    target.writestr(info, description)
            else:
                target.writestr(info, source.read(info))
    return out.getvalue()


@pytest.mark.parametrize("case, replace, fragment", [
    ("not a zip", lambda data: b"this is not a zip file", "is not a valid FMU"),
    ("no description", lambda data: _fmu_with_description(data, None), "has no member modelDescription.xml"),
    ("malformed description", lambda data: _fmu_with_description(data, b"<fmiModelDescription"), "is not a valid FMU"),
    ("billion laughs", lambda data: _fmu_with_description(data, BILLION_LAUGHS), "declares a DTD"),
])
@pytest.mark.parametrize("command", ["simulate", "check"])
def test_a_damaged_fmu_inside_the_system_is_one_line(system_ssp, tmp_path, case, replace, fragment, command):
    bad = _with_controller(system_ssp, tmp_path / "bad.ssp", replace)
    began = time.monotonic()
    run = quadfmu(command, "--ssp", str(bad), *(["--stop-time", "0.1", "--no-plot"] if command == "simulate" else []),
                  cwd=tmp_path)
    one_line(run, fragment)
    assert time.monotonic() - began < 60
    assert not (tmp_path / "results").exists()


def _spec(path: Path, ssp: Path, *, runs: int = 2, stop: float = 0.5, extra: str = "") -> Path:
    path.write_text(f'[sweep]\nssp = "{ssp}"\nscenario = "hover"\nstop_time = {stop}\nruns = {runs}\n{extra}'
                    '[random]\n"plant.position_start[1]" = { uniform = [-1.0, 1.0] }\n')
    return path


@pytest.mark.parametrize("args, fragment", [
    (["--timeout", "nan"], "argument --timeout: 'nan' is not a positive number"),
    (["--timeout", "inf"], "argument --timeout: 'inf' is not a positive number"),
    (["--timeout", "-1"], "argument --timeout: '-1' is not a positive number"),
    (["--timeout", "1e308"], "argument --timeout: '1e308' is more than 86400 s"),
    (["--workers", "100000"], "--workers 100000: this machine runs at most"),
    (["--workers", "0"], "argument --workers: '0' must be at least 1"),
    (["--resume", "--overwrite"], "argument --overwrite: not allowed with argument --resume"),
])
def test_sweep_options_out_of_range_are_one_line(system_ssp, tmp_path, args, fragment):
    spec = _spec(tmp_path / "s.toml", system_ssp)
    one_line(quadfmu("sweep", str(spec), "--output", "t.csv", "--no-progress", *args, cwd=tmp_path, timeout=120),
             fragment)
    assert not (tmp_path / "t.csv").exists()


def test_a_sweep_of_a_stop_time_no_master_takes_is_one_line(system_ssp, tmp_path):
    spec = _spec(tmp_path / "s.toml", system_ssp, stop=1e308)
    one_line(quadfmu("sweep", str(spec), "--output", "t.csv", cwd=tmp_path), "more than 1e+09")


def test_report_worst_below_zero_is_one_line(tmp_path):
    one_line(quadfmu("report", "t.csv", "--worst", "-1", cwd=tmp_path), "argument --worst: '-1' must be at least 0")


def _table(system_ssp: Path, tmp_path: Path) -> tuple[Path, Path]:
    spec = _spec(tmp_path / "s.toml", system_ssp, runs=3, stop=0.2)
    run = quadfmu("sweep", str(spec), "--output", "t.csv", "--no-progress", "--workers", "1", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    return spec, tmp_path / "t.csv"


def test_a_tampered_table_is_refused_naming_the_row(system_ssp, tmp_path):
    spec, table = _table(system_ssp, tmp_path)
    lines = table.read_text().splitlines(keepends=True)
    good = "".join(lines)

    def resume(text):
        table.write_text(text)
        return quadfmu("sweep", str(spec), "--output", "t.csv", "--no-progress", "--resume", cwd=tmp_path)

    one_line(resume(good + lines[1]), f"line {len(lines) + 1} repeats run")
    one_line(resume(lines[0] + "garbage,row\n" + "".join(lines[1:])), "line 2 is not a row of this table")
    foreign = lines[1].replace(lines[1].split(",")[0], "7", 1)
    one_line(resume(good + foreign), "run 7 is not a run of this SPEC (it has 3 runs)")
    # a cut-short last line is what a killed sweep leaves: left out, and flown again
    run = resume(good + lines[1][: len(lines[1]) // 2])
    assert run.returncode == 0 and "3 of 3 runs were already in" in run.stdout, run.stderr


def test_a_disk_that_fills_names_the_file_and_leaves_no_partial_result(system_ssp, tmp_path):
    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # an over-large write fails with EFBIG instead of a signal
        resource.setrlimit(resource.RLIMIT_FSIZE, (4_000_000, 4_000_000))  # room for the unpacked FMUs

    # 6,001 rows of about 1.2 kB: more than the 4 MB allowed
    run = quadfmu("simulate", "--ssp", str(system_ssp), "--stop-time", "6", "--output-interval", "0.001", "--no-plot",
                  "--output", "r.csv", cwd=tmp_path, preexec_fn=small_files)
    one_line(run, "cannot write r.csv: File too large")
    assert not any(tmp_path.glob("*r.csv*"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)


def test_a_sweep_whose_workers_die_records_no_unflown_run_and_resume_flies_them(system_ssp, tmp_path):
    spec = _spec(tmp_path / "s.toml", system_ssp, runs=12, stop=2.0)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    started = dict(cwd=tmp_path, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard", "--no-show"], **started)
    worker = second = None
    table = tmp_path / "t.csv"
    try:
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1", "--no-nanny"],
                                  **started)
        sweep = subprocess.Popen([sys.executable, "-m", "quadfmu", "sweep", str(spec), "--output", str(table),
                                  "--scheduler", address, "--no-progress", "--timeout", "5"], cwd=tmp_path,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and (not table.exists() or len(table.read_text().splitlines()) < 3):
            time.sleep(0.2)
        os.killpg(worker.pid, signal.SIGKILL)  # every worker of the cluster, in the middle of the sweep
        out, err = sweep.communicate(timeout=120)
        assert sweep.returncode == 3, (out, err)
        assert "runs were not flown" in err and "--resume" in err and "Traceback" not in err, err
        rows = list(csv.DictReader(table.open()))
        assert 2 <= len(rows) < 12 and all(r["outcome"] == "completed" for r in rows), rows
        # another worker, and --resume flies exactly the missing runs
        second = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], **started)
        run = quadfmu("sweep", str(spec), "--output", str(table), "--scheduler", address, "--no-progress", "--resume",
                      cwd=tmp_path, timeout=300)
        assert run.returncode == 0, run.stderr
        assert f"{len(rows)} of 12 runs were already in" in run.stdout
        assert sorted(int(r["run"]) for r in csv.DictReader(table.open())) == list(range(12))
    finally:
        for process in (second, worker, scheduler):
            if process is not None:
                _stop(process)
