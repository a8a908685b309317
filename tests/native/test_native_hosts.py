"""The native controller FMU in hosts with no Python: a C program of the project's (tests/data/native_controller_host.c)
started with an empty environment, on Linux and, with the cross-compiled binaries, on Windows under wine64.

The C host reads the measured inputs from a file, steps the FMU and prints every output; the
pythonfmu controller, given the same inputs through fmpy, must have printed the same numbers.
"""

from __future__ import annotations

import os
import random
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import pytest

from fmu_programs import initialized, rotation, run
from law_cases import OUTPUT_VRS

HOST_SOURCE = Path(__file__).resolve().parents[1] / "data" / "native_controller_host.c"
STEP = 1e-3
# the host reads the outputs as a range of value references (they are contiguous in the adapter's table)
assert OUTPUT_VRS == list(range(OUTPUT_VRS[0], OUTPUT_VRS[0] + len(OUTPUT_VRS)))
OUTPUT_RANGE = [str(OUTPUT_VRS[0]), str(len(OUTPUT_VRS))]


def _inputs(count=300, seed=5):
    rng = random.Random(seed)
    rows = []
    for k in range(count):
        heading, tilt = rotation(rng.uniform(-3.0, 3.0), 2), rotation(rng.uniform(-1.0, 1.0), 0)
        R = [sum(heading[3 * i + m] * tilt[3 * m + j] for m in range(3)) for i in range(3) for j in range(3)]
        state = [rng.gauss(0.0, 1.0) for _ in range(3)] + [rng.gauss(0.0, 0.5) for _ in range(3)] + R + [
            rng.gauss(0.0, 0.5) for _ in range(3)]
        rows.append((k * STEP, state))
    return rows


def _write_inputs(path: Path, rows) -> None:
    path.write_text("".join(" ".join(repr(x) for x in (t, *state)) + "\n" for t, state in rows))


def _parse(stdout: str):
    return [[float(x) for x in line.split()[1:]] for line in stdout.splitlines() if line.startswith("step ")]


def _python_outputs(python_controller, rows):
    program = initialized()
    for t, state in rows:
        program += [["real", list(range(18)), state], ["step", t, STEP]]
    return run(python_controller, program)["outputs"]


def _unzipped(fmu: Path, folder: Path) -> Path:
    folder.mkdir()
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


@pytest.fixture(scope="module")
def c_host(tmp_path_factory, host_compiler):
    binary = tmp_path_factory.mktemp("c_host") / "native_controller_host"
    subprocess.run([host_compiler, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", str(HOST_SOURCE),
                    "-o", str(binary), "-ldl"], check=True, capture_output=True, text=True)
    return binary


def test_a_c_host_with_no_python_flies_it_as_the_pythonfmu_controller(c_host, native_fmu, python_controller, tmp_path):
    rows = _inputs()
    _write_inputs(tmp_path / "inputs.txt", rows)
    fmu = _unzipped(native_fmu.path, tmp_path / "fmu")
    result = subprocess.run([str(c_host), str(fmu), "run", str(tmp_path / "inputs.txt"), repr(STEP), *OUTPUT_RANGE],
                            env={}, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    lines = result.stdout.splitlines()
    assert lines[0] == "python absent" and lines[-1] == "freed"
    assert [line for line in lines if line.startswith("status ")] == ["status 0"] * len(rows)
    assert _parse(result.stdout) == _python_outputs(python_controller, rows)


def test_a_careless_c_host_is_refused_without_a_crash(c_host, native_fmu, tmp_path):
    fmu = _unzipped(native_fmu.path, tmp_path / "fmu")
    result = subprocess.run([str(c_host), str(fmu), "abuse"], env={}, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    checks = [line for line in result.stdout.splitlines() if line.startswith("check ")]
    assert len(checks) == 35 and result.stdout.splitlines()[-1] == "freed"


def _wine():
    for path in ("/usr/lib/wine/wine64", shutil.which("wine64"), shutil.which("wine")):
        if path and os.path.exists(path):
            return path
    return None


# Six minutes on a fresh machine (ziglang builds the MinGW runtime, wine makes its prefix): -m release.
@pytest.mark.slow
@pytest.mark.release
def test_the_win64_binary_runs_under_wine(cross_compiled_fmus, python_controller, toolchain, tmp_path):
    """The zig-built DLL, loaded by the zig-built host under wine64, gives the pythonfmu controller's outputs."""
    wine = _wine()
    if wine is None:
        pytest.skip("wine64 is not installed (Debian: apt-get install wine64)")
    host = tmp_path / "native_controller_host.exe"
    subprocess.run([*toolchain.command, "-target", "x86_64-windows-gnu", "-std=c99", "-O2", str(HOST_SOURCE), "-o",
                    str(host)], check=True, capture_output=True, text=True)
    rows = _inputs(count=100)
    _write_inputs(tmp_path / "inputs.txt", rows)
    fmu = _unzipped(cross_compiled_fmus[2].path, tmp_path / "fmu")
    environment = {"WINEPREFIX": str(tmp_path / "wine"), "WINEDEBUG": "-all", "HOME": str(tmp_path),
                   "PATH": "/usr/bin:/bin"}
    result = subprocess.run([wine, str(host), "fmu", "run", "inputs.txt", repr(STEP), *OUTPUT_RANGE], cwd=tmp_path,
                            env=environment,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    native, python = _parse(result.stdout), _python_outputs(python_controller, rows)
    assert len(native) == len(rows)
    # Windows' C library (mingw-w64 / UCRT) computes sin, tanh, atan2, exp, log1p itself: its last bits may
    # differ from glibc's
    worst = max(abs(a - b) / max(abs(a), 1.0) for x, y in zip(python, native) for a, b in zip(x, y))
    print(f"\nwin64 under wine against the pythonfmu controller: worst relative difference {worst:.3g}")
    assert worst < 1e-12


def _mach_o_architectures(data: bytes) -> list[int]:
    if data[:4] == b"\xca\xfe\xba\xbe":  # universal
        count = struct.unpack(">I", data[4:8])[0]
        return [struct.unpack(">i", data[8 + 20 * k:12 + 20 * k])[0] for k in range(count)]
    assert data[:4] == b"\xcf\xfa\xed\xfe"  # 64-bit Mach-O, little-endian
    return [struct.unpack("<i", data[4:8])[0]]


# Four minutes on a fresh machine (ziglang builds the C runtimes of four targets): -m release.
@pytest.mark.slow
@pytest.mark.release
def test_the_cross_compiled_binaries_are_there(cross_compiled_fmus):
    x86_64, arm64 = 0x01000007, 0x0100000C
    with zipfile.ZipFile(cross_compiled_fmus[2].path) as archive:
        names = set(archive.namelist())
        assert {"binaries/linux64/QuadrotorControllerNative.so", "binaries/win64/QuadrotorControllerNative.dll",
                "binaries/darwin64/QuadrotorControllerNative.dylib"} <= names
        assert archive.read("binaries/win64/QuadrotorControllerNative.dll")[:2] == b"MZ"
        assert sorted(_mach_o_architectures(archive.read("binaries/darwin64/QuadrotorControllerNative.dylib"))) == [
            x86_64, arm64]
    with zipfile.ZipFile(cross_compiled_fmus[3].path) as archive:
        assert _mach_o_architectures(archive.read("binaries/x86_64-darwin/QuadrotorControllerNative3.dylib")) == [x86_64]
        assert _mach_o_architectures(archive.read("binaries/aarch64-darwin/QuadrotorControllerNative3.dylib")) == [arm64]
        elf = archive.read("binaries/aarch64-linux/QuadrotorControllerNative3.so")
        assert elf[:4] == b"\x7fELF" and struct.unpack("<H", elf[18:20])[0] == 183  # EM_AARCH64
        assert archive.read("binaries/x86_64-windows/QuadrotorControllerNative3.dll")[:2] == b"MZ"
