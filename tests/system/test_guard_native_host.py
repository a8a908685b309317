"""A C host flies the guarded FMUs with no LD_PRELOAD, and every call that crashed pythonfmu 0.7.0 is refused.

The host (tests/data/guard_host.c) loads the guarded binary with dlopen and no
preload (the guard opens libpython RTLD_GLOBAL itself), flies 1000 steps of
1 ms, then makes the hostile calls: NULL arrays and states, a NULL instance,
bytes that are not UTF-8, a logger that frees and steps the instance whose
refusal it is logging, foreign and freed states, a buffer too small for a
state, another FMU's GUID, a double free and calls after free. Each must
return fmi2Error, the instances must go on, and the outputs must be the
unguarded FMU's to the bit. The same host runs once with the guard built
under AddressSanitizer and UndefinedBehaviorSanitizer.
"""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from guard_support import build_raiser

from quadfmu.export.native_host import NativeHostError, native_host_environment
from quadfmu.export.guard import CFLAGS, CONFIG_NAME, GUARD_SOURCE, LDFLAGS
from quadfmu.fmi import FmuInstance

DATA = Path(__file__).resolve().parents[1] / "data"
STEPS = 1000
HOSTILE_CALLS = 17  # the "refused" lines guard_host.c prints
CASES = {  # FMU -> (its String parameter, the outputs compared)
    "QuadrotorController": ("trajectory", ["thrust", "torque[1]", "lyapunov"]),
    "QuadrotorPlant": ("actuator_model", ["position[3]", "velocity[3]"]),
}


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    return cc


@pytest.fixture(scope="module")
def guard_host(tmp_path_factory):
    binary = tmp_path_factory.mktemp("guard_host") / "guard_host"
    subprocess.run([_cc(), "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O1", "-o", str(binary),
                    str(DATA / "guard_host.c"), "-ldl"], check=True, capture_output=True)
    return binary


def _environment(**extra) -> dict:
    """This process's environment without LD_PRELOAD, with what the embedded Python needs to find numpy."""
    try:
        env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"} | native_host_environment(preload=False)
    except NativeHostError as error:
        pytest.skip(str(error))
    return env | extra


def _unzip(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def _run(host, folder: Path, name: str, env: dict):
    string, outputs = CASES[name]
    vrs = {v.name: v.valueReference for v in read_model_description(str(folder / "modelDescription.xml"))
           .modelVariables}
    return subprocess.run([str(host), str(folder), str(STEPS), str(vrs[string]),
                           ",".join(str(vrs[o]) for o in outputs)], env=env, capture_output=True, text=True,
                          timeout=300)


def _in_process_outputs(fmu: Path, names) -> list[float]:
    """The unguarded FMU flown the host's way (setup, initialization, STEPS steps) in this Python process."""
    with FmuInstance(fmu, "reference") as instance:
        instance.initialize()
        for k in range(STEPS):
            instance.step(k * 1e-3, 1e-3)
        values = instance.get_values(names)
    return [values[n] for n in names]


def _check(run, fmu_dir, name):
    assert run.returncode == 0, (run.returncode, run.stdout[-3000:], run.stderr[-3000:])
    lines = run.stdout.splitlines()
    assert not [line for line in lines if line.startswith("WRONG")], run.stdout
    assert sum(line.startswith("refused ") for line in lines) == HOSTILE_CALLS, run.stdout
    assert "survived" in lines and lines[-1].startswith("freed"), run.stdout
    outputs = [float(x) for x in next(line for line in lines if line.startswith("outputs")).split()[1:]]
    assert outputs == _in_process_outputs(fmu_dir / f"{name}.fmu", CASES[name][1])  # to the bit


@pytest.mark.parametrize("name", CASES)
def test_a_c_host_flies_a_guarded_fmu_without_preload_and_every_crash_is_refused(guard_host, guarded_fmu_dir, fmu_dir,
                                                                                  tmp_path, name):
    folder = _unzip(guarded_fmu_dir / f"{name}.fmu", tmp_path / name)
    env = _environment()
    assert "LD_PRELOAD" not in env
    _check(_run(guard_host, folder, name, env), fmu_dir, name)


def _set_config(folder: Path, keep) -> None:
    config = folder / CONFIG_NAME
    config.write_text("".join(line for line in config.read_text().splitlines(True) if keep(line)))


def test_libpython_is_found_by_path_soname_or_variable_and_a_missing_one_is_an_error(guard_host, guarded_fmu_dir,
                                                                                    tmp_path):
    name = "QuadrotorPlant"
    folder = _unzip(guarded_fmu_dir / f"{name}.fmu", tmp_path / name)
    config = (folder / CONFIG_NAME).read_text()
    path = next(line.split(" ", 1)[1] for line in config.splitlines() if line.startswith("libpython "))
    libdir = str(Path(path).parent)
    # the recorded path gone: the soname through LD_LIBRARY_PATH
    _set_config(folder, lambda line: not line.startswith("libpython "))
    run = _run(guard_host, folder, name, _environment(LD_LIBRARY_PATH=libdir))
    assert run.returncode == 0, run.stdout[-2000:]
    # nothing recorded: QUADFMU_LIBPYTHON
    _set_config(folder, lambda line: not line.startswith("libpython"))
    run = _run(guard_host, folder, name, _environment(QUADFMU_LIBPYTHON=path))
    assert run.returncode == 0, run.stdout[-2000:]
    # nothing that loads: fmi2Instantiate says so and gives no instance
    (folder / CONFIG_NAME).write_text((folder / CONFIG_NAME).read_text() + "libpython_soname libpython9.99.so.1.0\n")
    run = _run(guard_host, folder, name, _environment(QUADFMU_LIBPYTHON=str(tmp_path / "libpython-missing.so")))
    assert run.returncode == 5 and "fmi2Instantiate failed" in run.stderr, (run.stdout, run.stderr)
    assert "no libpython could be loaded" in run.stdout and "QUADFMU_LIBPYTHON" in run.stdout, run.stdout


def test_a_guarded_pythonfmu_fmu_exits_cleanly_and_survives_its_fatal(tmp_path):
    """pythonfmu's heap corruption at exit is the guard's to prevent: this FMU lacks the project's workaround."""
    cc = _cc()
    host = tmp_path / "native_host"
    subprocess.run([cc, "-O1", "-o", str(host), str(DATA / "native_host.c"), "-ldl"], check=True, capture_output=True)
    _, guarded = build_raiser(tmp_path / "raiser")
    folder = _unzip(guarded, tmp_path / "unzipped")
    y = "1"
    run = subprocess.run([str(host), str(folder), "100", "-", y], env=_environment(), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and "freed" in run.stdout, (run.returncode, run.stdout[-2000:], run.stderr[-2000:])
    # u = 1 makes its doStep raise: pythonfmu's fmi2Fatal, contained as fmi2Error; the host stops (exit 4), no crash
    run = subprocess.run([str(host), str(folder), "100", "0", y], env=_environment(), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 4 and "returned 3" in run.stderr, (run.returncode, run.stdout[-2000:], run.stderr)
    assert "pythonfmu failed fatally" in run.stdout, run.stdout


def _leaks_of(report: str, module: str) -> list[str]:
    """The leak reports whose allocation (the first frame past the allocator) is in ``module``."""
    own = []
    for block in report.split("\n\n"):
        frames = [line for line in block.splitlines() if line.strip().startswith("#")]
        if "leak of" in block and len(frames) > 1 and module in frames[1]:
            own.append(block)
    return own


@pytest.mark.slow
@pytest.mark.release  # a build variant of its own
@pytest.mark.parametrize("name", CASES)
def test_the_guard_is_clean_under_address_and_undefined_behaviour_sanitizers(guarded_fmu_dir, fmu_dir, tmp_path,
                                                                             name):
    cc = _cc()
    sanitize = ["-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined"]
    folder = _unzip(guarded_fmu_dir / f"{name}.fmu", tmp_path / name)
    flags = [f for f in CFLAGS if not f.startswith("-O")] + ["-O1"]
    build = subprocess.run([cc, *flags, *sanitize, "-o", str(folder / "binaries" / "linux64" / f"{name}.so"),
                            str(GUARD_SOURCE), *LDFLAGS], capture_output=True, text=True)
    if build.returncode != 0 and "asan" in build.stderr.lower():
        pytest.skip(f"no sanitizer runtime here: {build.stderr.strip()[-300:]}")
    assert build.returncode == 0, build.stderr
    host = tmp_path / "guard_host_asan"
    subprocess.run([cc, "-std=c99", "-O1", *sanitize, "-o", str(host), str(DATA / "guard_host.c"), "-ldl"],
                   check=True, capture_output=True)
    env = _environment(ASAN_OPTIONS="detect_leaks=1", LSAN_OPTIONS="exitcode=0")  # Python's own leaks are not ours
    run = _run(host, folder, name, env)
    assert "ERROR: AddressSanitizer" not in run.stderr and "runtime error:" not in run.stderr, run.stderr[-5000:]
    _check(run, fmu_dir, name)
    assert _leaks_of(run.stderr, "fmi2_guard.c") == []
