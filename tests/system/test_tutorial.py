"""The README's "Eight tasks": every command block run as a user runs it, in a folder of its own.

Each block runs in bash with this environment's `quadfmu`, `fmpy` and `python`
first on PATH, in a folder holding the session's FMUs in `dist/` and copies of
the examples it uses; install lines (`python -m pip install ...`) are left out,
since the environment running the tests has the extras. Each task checks what
the README says it shows, so a change that makes the text wrong fails here.
"""

import csv
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
SECTION = "## Eight tasks, step by step"


def blocks() -> dict[int, str]:
    """Task number -> the text of its bash block(s)."""
    text = (REPO / "README.md").read_text()
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    out = {}
    for number, body in re.findall(r"\n\*\*(\d+)\. .*?\n(.*?)(?=\n\*\*\d+\. |\Z)", section, re.S):
        out[int(number)] = "\n".join(re.findall(r"```bash\n(.*?)```", body, re.S))
    return out


def test_the_section_has_eight_tasks_each_with_commands():
    tasks = blocks()
    assert sorted(tasks) == list(range(1, 9))
    assert all(tasks[k].strip() for k in tasks)


# task -> (strings the output must hold, files the commands must leave)
EXPECTED = {
    1: (["certificate holds: V rose beyond the tolerance 1e-12 + 1e-09 V at none of 20000 steps",
         "settles within 0.05 m at t = 5.04 s", "thrust: min 9.706 N, max 10.64 N, design bound 19.66 N",
         "Option 1: feasible", "Option 2: feasible"],
        ["results/simulation.csv", "results/simulation.png"]),
    2: (["certificate holds", "the sampled law's floor", "max 6.326e-05 m",
         "largest after settling 0.0113 deg"], ["results/mission.csv", "results/mission.png"]),
    3: (["Option 1: INFEASIBLE: sup|u| = 10.7518 m/s² is not below", "velocity_bound = 3.467", "exit code 1",
         "the parameters choose Option 1: feasible", "certificate holds"],
        ["results/option1.csv", "results/option1.png"]),
    4: (["NEEDS REVERSIBLE THRUST", "thrust: min -9.661 N", "settles within 0.05 m at t = 15.9 s",
         "certificate holds"], ["results/recovery.csv", "results/recovery.png"]),
    5: (["outside the certified model (rotor-level actuators (speed limits, motor lag)); the estimators take in "
         "drag the controller does not know (0.17 N s/m), by the drag estimate: V is a diagnostic", "V rose beyond the tolerance 1e-12 + 1e-09 V at 3004 of 20000 steps",
         "settles within 0.05 m at t = 5.42 s", "after it: RMS 1.123e-02 m", "final 1.191e-04 m",
         "final 1.126e-04 m", "settles within 0.05 m at t = 5.04 s",
         "outside the certified model (rotor-level actuators (speed limits, motor lag)):"],
        ["results/rotors.png", "results/rotors_known_drag.png"]),
    6: (["30 runs (9 failed)"], ["examples/tutorial/sweep.csv", "examples/tutorial/report.html"]),
    7: (["largest position difference from quadfmu simulate: "], ["results/embedded.json"]),
    8: (["plot: results/container.png"], ["results/container.csv", "results/container.png", "results/libcosim.json"]),
}


@pytest.mark.parametrize("task", sorted(EXPECTED))
def test_task(task, fmu_dir, tmp_path):
    script = "\n".join(line for line in blocks()[task].splitlines() if not line.startswith("python -m pip install"))
    if "examples/libcosim" in script:
        pytest.importorskip("libcosimpy")
    shutil.copytree(fmu_dir, tmp_path / "dist")
    for name in ("tutorial", "embedded_controller", "libcosim"):
        shutil.copytree(REPO / "examples" / name, tmp_path / "examples" / name,
                        ignore=shutil.ignore_patterns("sweep.csv*", "report*"))
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
               MPLBACKEND="Agg")
    run = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=900)
    assert run.returncode == 0, (run.stdout[-3000:], run.stderr[-3000:])
    strings, files = EXPECTED[task]
    for s in strings:
        assert s in run.stdout, (s, run.stdout[-4000:])
    for name in files:
        assert (tmp_path / name).stat().st_size > 0, name
    if task == 6:  # without adaptation 6 of 15 end within 0.5 m (median 0.72 m), with it all 15 (median 1.4 cm)
        rows = list(csv.DictReader((tmp_path / "examples/tutorial/sweep.csv").open()))
        success = {case: sum(r["success"] == "True" for r in rows if r["adaptation"] == case) for case in ("off", "on")}
        assert success == {"off": 6, "on": 15}
        median = {case: statistics.median(float(r["final_position_error"]) for r in rows if r["adaptation"] == case)
                  for case in ("off", "on")}
        assert f"{median['off']:.2f} {median['on'] * 100:.1f}" == "0.72 1.4", median
    if task == 7:  # the script's RK4 on SO(3) by SVD against the plant's RKMK4: the same to round-off
        result = json.loads((tmp_path / "results/embedded.json").read_text())
        assert result["tool"] == "embedded controller" and result["points"] == 10_001
        assert result["largest_position_difference"] < 1e-11
        assert abs(result["final_position_error"] - result["master_final_position_error"]) < 1e-12
    if task == 8:  # libcosim steps Jacobi-style: the master with --order jacobi, to round-off (measured 2.8e-15 m)
        result = json.loads((tmp_path / "results/libcosim.json").read_text())
        assert result["tool"] == "libcosim" and result["points"] == 10_000 and result["master_order"] == "jacobi"
        assert "[debug]" not in run.stdout  # the log level set before the FMUs load
        assert result["largest_position_difference"] < 1e-12
        assert abs(result["final_position_error"] - result["master_final_position_error"]) < 1e-12
        # the one-step delay of the Jacobi ordering shows against the default ordering
        assert abs(result["final_position_error"] - result["sequential_final_position_error"]) > 1e-6
