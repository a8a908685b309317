"""Memory stays flat: over long simulate runs (rows are streamed, metrics accumulated) and over many sweep runs."""

import os
import subprocess
import sys

import pytest

from quadfmu.sweeps.runner import WarmSystem

pytestmark = pytest.mark.slow

PEAK = """
import resource, runpy, sys
sys.argv = ["quadfmu"] + sys.argv[1:]
try:
    runpy.run_module("quadfmu", run_name="__main__")
except SystemExit as end:
    assert not end.code, end.code
print("peak", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def _peak_kb(args, cwd) -> int:
    run = subprocess.run([sys.executable, "-c", PEAK, *args], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return int(run.stdout.split("peak")[-1])


def _resident_mb() -> float:
    with open(f"/proc/{os.getpid()}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def test_a_long_simulate_run_needs_no_more_memory_than_a_short_one(system_ssp, tmp_path):
    common = ["simulate", "--ssp", str(system_ssp), "--no-plot", "--output-interval", "0.001"]
    short = _peak_kb(common + ["--stop-time", "2", "--output", "short.csv"], tmp_path)
    long = _peak_kb(common + ["--stop-time", "20", "--output", "long.csv"], tmp_path)
    # 20 000 rows of 60 outputs held in memory as Python floats would be 20 MB or more
    assert long - short < 4 * 1024, (short, long)
    assert (tmp_path / "long.csv").stat().st_size > 10 * (tmp_path / "short.csv").stat().st_size * 0.9


def test_a_warm_sweep_worker_stays_the_same_size_run_after_run(system_ssp):
    system = WarmSystem(system_ssp)
    try:
        def runs(n):
            for k in range(n):
                flight = system.run({"plant.position_start[1]": 0.01 * (k % 7)}, start=0.0, stop=0.02,
                                    step=0.001, output_interval=0.01)
                assert flight.message == "", flight.message

        runs(100)
        after_100 = _resident_mb()
        runs(900)
        # 4.6 kB a run before (a structure class made per instantiation): 4.1 MB here
        assert _resident_mb() - after_100 < 1.5, (after_100, _resident_mb())
    finally:
        system.close()
