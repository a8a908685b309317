"""Shared fixtures: FMUs built once per test session into a temporary folder; markers by folder."""

import os
import sys
from pathlib import Path

# The suite starts hundreds of Python processes (xdist workers, CLI runs, dask workers, FMU hosts). Under
# PYTHONDONTWRITEBYTECODE each compiles the project's sources and rewrites the test modules again (collection
# alone: 11 s instead of 3 s, in every worker). The session writes bytecode as Python does by default, into the
# __pycache__ folders git ignores. Dropping the variable here reaches the subprocesses the tests start (but the
# children multiprocessing starts from this process, which it passes -B as this interpreter was started with).
if sys.dont_write_bytecode or os.environ.get("PYTHONDONTWRITEBYTECODE"):
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    sys.dont_write_bytecode = False

import pytest  # noqa: E402

from quadfmu.export import build_all
from support import shared_build

_FOLDER_MARKERS = {"fmu": "fmu", "system": "system", "native": "native"}
# Files each of whose tests build an FMU or a library of their own, compile with fmpy, fuzz or fly closed loops:
# seconds to tens of seconds each, so out of the fast subset (-m "not slow") as a whole.
_SLOW_FILES = {"test_native_closed_loop.py", "test_native_export.py", "test_native_fmi3.py", "test_native_fmu.py",
               "test_native_fuzz.py", "test_native_hosts.py", "test_native_law.py", "test_native_reference.py",
               "test_fuzz.py", "test_guard.py", "test_guard_native_host.py"}


def pytest_xdist_auto_num_workers(config):
    """-n auto: the cores this process may run on (a container's share, not the host's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def pytest_collection_modifyitems(config, items):
    # tests/fmu/* load the FMUs through a host; tests/system/* run the system.
    for item in items:
        folder = Path(str(item.fspath)).parent.name
        if folder in _FOLDER_MARKERS:
            item.add_marker(getattr(pytest.mark, _FOLDER_MARKERS[folder]))
        if Path(str(item.fspath)).name in _SLOW_FILES:
            item.add_marker(pytest.mark.slow)
    # The release checks run only when a -m expression names them (-m release, -m "native and not release"):
    # not by default, nor under another marker such as -m native or -m slow.
    if "release" not in (config.getoption("markexpr") or ""):
        released = [item for item in items if item.get_closest_marker("release")]
        if released:
            config.hook.pytest_deselected(items=released)
            items[:] = [item for item in items if not item.get_closest_marker("release")]


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory, worker_id):
    def build(out):
        build_all(out)
        return out

    return shared_build(tmp_path_factory, worker_id, "dist", build)


@pytest.fixture(scope="session")
def guarded_fmu_dir(fmu_dir):
    """fmu_dir, whose FMUs the build guards (quadfmu.export.guard) where a C compiler exists."""
    from quadfmu.export.guard import is_guarded

    if not all(is_guarded(fmu_dir / f"{name}.fmu") for name in ("QuadrotorController", "QuadrotorPlant")):
        pytest.skip("the FMUs are not guarded: no C compiler (cc, or the ziglang package)")
    return fmu_dir


@pytest.fixture(scope="session")
def unguarded_fmu_dir(tmp_path_factory, guarded_fmu_dir):
    """The session's FMUs with pythonfmu's binary alone (the guard taken out), to compare with."""
    from quadfmu.export.guard import unguard_fmu

    out = tmp_path_factory.mktemp("unguarded")
    for name in ("QuadrotorController", "QuadrotorPlant"):
        unguard_fmu(guarded_fmu_dir / f"{name}.fmu", out / f"{name}.fmu")
    return out


@pytest.fixture(scope="session")
def controller_fmu(fmu_dir):
    return fmu_dir / "QuadrotorController.fmu"


@pytest.fixture(scope="session")
def plant_fmu(fmu_dir):
    return fmu_dir / "QuadrotorPlant.fmu"


@pytest.fixture(scope="session")
def system_ssp(fmu_dir):
    return fmu_dir / "QuadrotorSystem.ssp"
