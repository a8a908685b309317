"""The FMI guard in front of pythonfmu's binary (quadfmu.export.guard): what it refuses, and what it leaves exactly.

Hostile programs run in the fuzz host (a child process, tests/fmi_child.py),
one for each crash of the host process that pythonfmu 0.7.0's binary had.
Statuses: 0 OK, 2 Discard, 3 Error, 4 Fatal. The guarded FMUs must also stay
what they were: fmpy's validation, and bit-identical results under fmpy and
the project's master.
"""

import importlib.util
import re
import shutil
import subprocess
import sys
import zipfile
from ctypes import byref, c_double, c_uint

import numpy as np
import pytest
from fmi_child import Child
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from guard_support import build_raiser
from hypothesis import given, settings
from hypothesis import strategies as st
from support import fly, vehicle_parameters

from quadfmu.engine import Master
from quadfmu.export import guard
from quadfmu.export.guard import CONFIG_NAME, GuardError, NoCompilerError, guard_fmu, string_limits_of
from quadfmu.fmi import FmuInstance
from quadfmu.system import closed_loop_system

OK, DISCARD, ERROR = 0, 2, 3
INIT = [["setup", 0.0], ["enter"], ["exit"]]
NAMES = ("QuadrotorController", "QuadrotorPlant")
# Every function of FMI 2.0 for co-simulation, which pythonfmu's binary exports.
FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
    "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
}


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler here")
    return [cc]


@pytest.fixture(scope="module")
def children(guarded_fmu_dir):
    out = {}
    for name in NAMES:
        path = guarded_fmu_dir / f"{name}.fmu"
        child = Child(path)
        child.start()
        out[name] = (child, {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables})
    yield out
    for child, _ in out.values():
        child.close()


@pytest.fixture(params=NAMES)
def fmu(request, children):
    return children[request.param]


def errors(result):
    return [text for status, text in result["messages"] if status >= ERROR]


def _dynamic_symbols(binary: bytes, tmp_path) -> set[str]:
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    path = tmp_path / "binary.so"
    path.write_bytes(binary)
    run = subprocess.run([nm, "-D", "--defined-only", str(path)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in run.stdout.splitlines() if line.strip()}


# ---------------------------------------------------------------------------------------------- the build
@pytest.mark.release  # every build already compiles it under the strict flags at -O2
@pytest.mark.parametrize("flags", [["-O0"], ["-O1"], ["-O3"], ["-Os"], ["-O1", "-fsanitize=address,undefined"]])
def test_the_guard_compiles_warning_free_under_the_strict_flags_at_every_level(tmp_path, flags):
    out = guard.compile_guard(tmp_path / "guard.so", _cc(), flags)  # CFLAGS has -Werror: a warning fails
    assert out.stat().st_size > 0


def test_the_guard_exports_every_fmi2_function_and_nothing_else(guarded_fmu_dir, unguarded_fmu_dir, tmp_path):
    for name in NAMES:
        with zipfile.ZipFile(guarded_fmu_dir / f"{name}.fmu") as fmu:
            ours = _dynamic_symbols(fmu.read(f"binaries/linux64/{name}.so"), tmp_path)
            theirs = _dynamic_symbols(fmu.read(f"binaries/linux64/{name}.pythonfmu.so"), tmp_path)
        assert ours == FMI2_FUNCTIONS
        assert FMI2_FUNCTIONS <= theirs


@pytest.mark.parametrize("name", NAMES)
def test_guarding_changes_only_the_linux_binary_and_adds_the_config(unguarded_fmu_dir, guarded_fmu_dir, tmp_path, name):
    original, copy = unguarded_fmu_dir / f"{name}.fmu", tmp_path / f"{name}.fmu"
    shutil.copy(guarded_fmu_dir / f"{name}.fmu", copy)
    first = zipfile.ZipFile(copy).read(f"binaries/linux64/{name}.so")
    guard_fmu(copy)  # again: the same pythonfmu binary stays inside
    with zipfile.ZipFile(original) as before, zipfile.ZipFile(copy) as after:
        old = {i.filename: before.read(i) for i in before.infolist()}
        new = {i.filename: after.read(i) for i in after.infolist()}
        modes = {i.filename: i.external_attr >> 16 for i in after.infolist()}
    binary, inner = f"binaries/linux64/{name}.so", f"binaries/linux64/{name}.pythonfmu.so"
    assert set(new) == set(old) | {inner, CONFIG_NAME}
    assert new[inner] == old[binary] and new[binary] == first != old[binary]
    assert all(new[k] == old[k] for k in old if k != binary)
    assert modes[binary] & 0o111 and modes[inner] & 0o111


def test_the_config_holds_the_guid_and_the_slaves_own_string_limits(guarded_fmu_dir):
    from fmu_controller.fmu import QuadrotorController
    from fmu_plant.fmu import QuadrotorPlant
    from quadfmu_slave.state import MAX_STATE_BYTES

    for cls in (QuadrotorController, QuadrotorPlant):
        path = guarded_fmu_dir / f"{cls.__name__}.fmu"
        lines = zipfile.ZipFile(path).read(CONFIG_NAME).decode().splitlines()
        md = read_model_description(str(path))
        vrs = {v.name: v.valueReference for v in md.modelVariables if v.type == "String"}
        strings = {(int(vr), name): int(limit) for _, vr, limit, name in
                   (line.split(" ", 3) for line in lines if line.startswith("string "))}
        assert strings == {(vrs[name], name): limit for name, limit in string_limits_of(cls).items()}
        assert f"guid {md.guid}" in lines and f"state_max_bytes {MAX_STATE_BYTES}" in lines
    assert string_limits_of(QuadrotorController)["waypoints"] == 400_000


def test_without_a_compiler_the_fmu_is_left_as_it_was(unguarded_fmu_dir, tmp_path, monkeypatch):
    copy = tmp_path / "QuadrotorPlant.fmu"
    shutil.copy(unguarded_fmu_dir / "QuadrotorPlant.fmu", copy)
    before = copy.read_bytes()
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    real_find_spec = guard.importlib.util.find_spec
    monkeypatch.setattr(guard.importlib.util, "find_spec",
                        lambda name, *a: None if name == "ziglang" else real_find_spec(name, *a))
    with pytest.raises(NoCompilerError, match="no C compiler"):
        guard_fmu(copy)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    with pytest.raises(GuardError, match="compiling the FMI guard failed"):
        guard_fmu(copy, compiler=["false"])
    assert copy.read_bytes() == before and not list(tmp_path.glob(".*guarding"))


# ---------------------------------------------------------------------------------------------- unchanged results
def test_the_guarded_fmus_pass_fmpy_validation(guarded_fmu_dir):
    for name in NAMES:
        assert validate_fmu(str(guarded_fmu_dir / f"{name}.fmu")) == []


def test_the_guarded_pair_flies_bit_identically_under_the_master(unguarded_fmu_dir, guarded_fmu_dir):
    parameters = vehicle_parameters()
    pair = {"controller": unguarded_fmu_dir / "QuadrotorController.fmu", "plant": unguarded_fmu_dir / "QuadrotorPlant.fmu"}
    with Master(closed_loop_system(), pair) as master:
        every_output = master.output_columns
    bare = fly(pair["controller"], pair["plant"], parameters, 400, record=every_output)
    guarded = fly(guarded_fmu_dir / "QuadrotorController.fmu", guarded_fmu_dir / "QuadrotorPlant.fmu", parameters,
                  400, record=every_output)
    assert bare.keys() == guarded.keys() and len(bare) > 30
    for name in bare:
        assert np.array_equal(bare[name], guarded[name]), name
    assert np.ptp(bare["plant.position[3]"]) > 0  # it flew


@pytest.mark.parametrize("name", NAMES)
def test_each_guarded_fmu_simulates_bit_identically_under_fmpy(unguarded_fmu_dir, guarded_fmu_dir, name):
    bare = simulate_fmu(str(unguarded_fmu_dir / f"{name}.fmu"), stop_time=0.2, step_size=1e-3, output_interval=1e-3)
    guarded = simulate_fmu(str(guarded_fmu_dir / f"{name}.fmu"), stop_time=0.2, step_size=1e-3,
                           output_interval=1e-3)
    assert bare.dtype == guarded.dtype and len(bare) == 201
    for column in bare.dtype.names:
        assert np.array_equal(bare[column], guarded[column]), column


# ---------------------------------------------------------------------------------------------- the crashes
def test_a_second_free_and_calls_after_free_are_refused(fmu):
    child, _ = fmu
    result = child.run(INIT + [["step", 0.0, 1e-3], ["freeInstance"], ["step", 1e-3, 1e-3], ["getReal", [0]],
                               ["getState"], ["reset"], ["terminate"]])  # and the host's cleanup frees again
    assert result["statuses"] == [OK] * 4 + [None] + [ERROR] * 5, result
    assert child.run(INIT + [["step", 0.0, 1e-3]])["statuses"] == [OK] * 4  # the process goes on


def test_bytes_that_are_not_utf8_are_refused_and_the_instance_goes_on(fmus_string):
    child, vr, name = fmus_string
    result = child.run([["rawString", vr, "fffe"]] + INIT + [["step", 0.0, 1e-3]])
    assert result["statuses"] == [ERROR, OK, OK, OK, OK], result
    assert errors(result) == [f'fmi2SetString: value[0] for {name} (vr {vr}) = "\\xFF\\xFE" is not UTF-8 '
                              "(byte 0xFF at offset 0)"]


@pytest.fixture(params=[("QuadrotorController", "trajectory"), ("QuadrotorPlant", "actuator_model")])
def fmus_string(request, children):
    name, variable = request.param
    child, vrs = children[name]
    return child, vrs[variable], variable


@pytest.mark.parametrize("call, fragment", [
    (["null", "fmi2GetReal", "vr", 0], "fmi2GetReal: vr is NULL with nvr = 1"),
    (["null", "fmi2GetReal", "value", 0], "fmi2GetReal: value is NULL with nvr = 1"),
    (["null", "fmi2GetFMUstate", "FMUstate", 0], "fmi2GetFMUstate: FMUstate is NULL"),
    (["null", "fmi2SetFMUstate", "FMUstate", 0], "fmi2SetFMUstate: FMUstate is NULL"),
    (["null", "fmi2SerializedFMUstateSize", "FMUstate", 0], "fmi2SerializedFMUstateSize: FMUstate is NULL"),
    (["null", "fmi2SerializedFMUstateSize", "size", 0], "fmi2SerializedFMUstateSize: size is NULL"),
    (["null", "fmi2SetString", "value[0]", 0], "is NULL"),
    (["null", "fmi2SetDebugLogging", "categories[1]", 0], "fmi2SetDebugLogging: categories[1] is NULL"),
    (["null", "fmi2GetRealStatus", "value", 0], "fmi2GetRealStatus: value is NULL"),
    (["nullComponent", "fmi2DoStep", 0], None),  # no instance: no logger to tell
])
def test_a_null_pointer_is_refused_by_name_and_the_instance_goes_on(fmu, call, fragment):
    child, _ = fmu
    result = child.run(INIT + [["step", 0.0, 1e-3], call, ["step", 1e-3, 1e-3]])
    assert result["statuses"] == [OK] * 4 + [ERROR, OK], result
    if fragment is not None:
        assert any(fragment in m for m in errors(result)), errors(result)


def test_freed_and_foreign_states_are_refused(fmu):
    child, _ = fmu
    result = child.run(INIT + [["step", 0.0, 1e-3], ["getState"], ["freeState", 0], ["staleState", 0, "set"],
                               ["staleState", 0, "free"], ["staleState", 0, "serialize"], ["foreignState", 0],
                               ["foreignState", 1], ["getState"], ["setState", 0], ["step", 1e-3, 1e-3]])
    assert result["statuses"] == [OK] * 6 + [ERROR] * 5 + [OK] * 3, result
    messages = errors(result)
    assert sum("was freed" in m for m in messages) == 3, messages
    assert sum("belongs to instance 'fuzz-other'" in m for m in messages) == 2, messages


def test_a_refusal_pythonfmu_could_only_log_now_returns_error_and_a_refused_step_stays_discard(fmu):
    child, vrs = fmu
    result = child.run(INIT + [["getReal", [len(vrs) + 7]], ["setReal", [len(vrs) + 7], [1.0]],
                               ["step", 0.0, float("nan")], ["step", 0.0, 1e-3]])
    assert result["statuses"] == [OK] * 3 + [ERROR, ERROR, DISCARD, OK], result


def test_strings_are_limited_in_characters_not_bytes(children):
    """A string a little too long reaches the slave, which refuses it in its own words; one with no end in sight
    (64 times the limit) is refused by the guard, which reads no further."""
    child, vrs = children["QuadrotorController"]
    trajectory, waypoints = vrs["trajectory"], vrs["waypoints"]
    result = child.run([["longString", trajectory, 256, "\u00e9"], ["longString", trajectory, 257, "\u00e9"],
                        ["longString", trajectory, 64, "\U0001f600"], ["longString", waypoints, 400_000, "x"],
                        ["longString", waypoints, 400_001, "x"], ["longString", trajectory, 256 * 64 + 1, "\u00e9"]])
    assert result["statuses"] == [OK, ERROR, OK, OK, ERROR, ERROR], result
    by_slave = [m for m in errors(result) if "characters, more than the" in m]
    assert len(by_slave) == 2 and "257 characters, more than the 256" in by_slave[0], by_slave
    assert "400001 characters, more than the 400000" in by_slave[1], by_slave
    by_guard = [m for m in errors(result) if "characters, the most it takes" in m]
    assert len(by_guard) == 1 and f"more than {256 * 64} characters" in by_guard[0], by_guard


@settings(max_examples=25, deadline=None)
@given(texts=st.lists(st.one_of(st.binary(max_size=10), st.text(max_size=5).map(lambda t: t.encode("utf-8",
                                                                                                     "surrogatepass"))),
                      min_size=20, max_size=40))
def test_the_guards_utf8_check_agrees_with_pythons_decoder(children, texts):
    child, vrs = children["QuadrotorController"]
    texts = [t.replace(b"\0", b"") for t in texts]
    result = child.run([["rawString", vrs["trajectory"], t.hex()] for t in texts])

    def valid(t):
        try:
            t.decode("utf-8")
            return True
        except UnicodeDecodeError:
            return False

    assert result["statuses"] == [OK if valid(t) else ERROR for t in texts], (texts, result)


def test_a_bad_instantiation_gives_no_instance(fmu):
    child, _ = fmu
    calls = [["badInstantiation", which] for which in ("emptyName", "nameNotUtf8", "wrongGuid", "modelExchange",
                                                       "notAUri", "missingFolder", "badEscape", "otherFmusResources")]
    calls += [["null", "fmi2Instantiate", argument, 0] for argument in ("instanceName", "fmuGUID",
                                                                      "fmuResourceLocation", "functions")]
    result = child.run(calls + INIT)
    assert result["statuses"] == [ERROR] * len(calls) + [OK] * 3, result


# ---------------------------------------------------------------------------------------------- fmi2Fatal contained
@pytest.fixture(scope="module")
def raiser(tmp_path_factory):
    bare, guarded = build_raiser(tmp_path_factory.mktemp("raiser"))
    child = Child(guarded)
    child.start()
    yield child
    child.close()


def test_an_fmi2fatal_of_pythonfmus_is_contained(raiser):
    u, y = 0, 1  # pythonfmu numbers variables in registration order
    program = INIT + [["step", 0.0, 1e-3], ["setReal", [u], [1.0]], ["step", 1e-3, 1e-3], ["step", 1e-3, 1e-3],
                      ["getReal", [y]], ["getState"], ["reset"], ["freeInstance"]]
    result = raiser.run(program)
    assert result["statuses"] == [OK] * 5 + [ERROR] * 5 + [None], result
    messages = errors(result)
    assert any("RuntimeError('u is positive')" in m for m in messages), messages
    assert any("fmi2DoStep: pythonfmu failed fatally" in m for m in messages), messages
    assert sum("refused: pythonfmu failed fatally in fmi2DoStep" in m for m in messages) == 4, messages
    again = raiser.run(INIT + [["step", 0.0, 1e-3], ["getReal", [y]]])  # a new instance in the same process
    assert again["statuses"] == [OK] * 5 and again["nonfinite"] == [], again


def test_the_raiser_makes_pythonfmus_bare_binary_return_fatal(tmp_path):
    """The case above is a real one: unguarded, that doStep is fmi2Fatal (the next call would use freed objects)."""
    bare, _ = build_raiser(tmp_path)
    code = ("import os, sys\n"
            "from quadfmu.fmi import FmuInstance\n"
            "i = FmuInstance(sys.argv[1], 'bare')\n"
            "i.initialize(); i.step(0.0, 1e-3); i.set_values({'u': 1.0})\n"
            "print(i.do_step(1e-3, 1e-3), flush=True)\n"
            "os._exit(0)  # not a call more on the broken instance\n")
    run = subprocess.run([sys.executable, "-c", code, str(bare)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.split() == ["4"], (run.stdout, run.stderr[-2000:])


def _readelf(path, *args) -> str:
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf (binutils) is not installed")
    return subprocess.run([readelf, *args, str(path)], capture_output=True, text=True, check=True).stdout


def test_the_guard_needs_only_libc_and_libdl(guarded_fmu_dir, tmp_path):
    binary = tmp_path / "guard.so"
    binary.write_bytes(zipfile.ZipFile(guarded_fmu_dir / "QuadrotorPlant.fmu").read(
        "binaries/linux64/QuadrotorPlant.so"))
    dynamic = _readelf(binary, "-d")
    needed = {line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line}
    assert needed <= {"libc.so.6", "libdl.so.2"} and "NODELETE" in dynamic, dynamic


def test_zig_cc_builds_a_guard_for_glibc_2_17_that_flies_the_same(unguarded_fmu_dir, tmp_path):
    if importlib.util.find_spec("ziglang") is None:
        pytest.skip("the ziglang package is not installed")
    zig = [sys.executable, "-m", "ziglang", "cc", "-target", guard.ZIG_TARGET]
    copy = tmp_path / "QuadrotorPlant.fmu"
    shutil.copy(unguarded_fmu_dir / "QuadrotorPlant.fmu", copy)
    guard_fmu(copy, compiler=zig)
    binary = tmp_path / "guard.so"
    binary.write_bytes(zipfile.ZipFile(copy).read("binaries/linux64/QuadrotorPlant.so"))
    versions = {tuple(map(int, v.split("_")[1].split("."))) for v in
                re.findall(r"GLIBC_[0-9.]+[0-9]", _readelf(binary, "--dyn-syms", "-W"))}
    assert versions and max(versions) <= (2, 17), versions
    bare = simulate_fmu(str(unguarded_fmu_dir / "QuadrotorPlant.fmu"), stop_time=0.05, step_size=1e-3)
    guarded = simulate_fmu(str(copy), stop_time=0.05, step_size=1e-3)
    assert all(np.array_equal(bare[c], guarded[c]) for c in bare.dtype.names)


# ---------------------------------------------------------------------------------------------- FMI semantics kept
def test_a_state_handed_back_to_get_fmu_state_is_updated_in_place(guarded_fmu_dir):
    with FmuInstance(guarded_fmu_dir / "QuadrotorPlant.fmu", "update") as plant:
        plant.initialize()
        plant.step(0.0, 1e-3)
        state = plant.get_state()
        handle = state.value
        plant.step(1e-3, 1e-3)
        plant.step(2e-3, 1e-3)
        later = plant.get_values(["position[3]", "velocity[3]"])
        assert plant.raw("fmi2GetFMUstate")(plant.component, byref(state)) == OK and state.value == handle
        for k in range(3, 6):
            plant.step(k * 1e-3, 1e-3)
        plant.set_state(state)
        assert plant.get_values(["position[3]", "velocity[3]"]) == later != {"position[3]": 0.0, "velocity[3]": 0.0}
        plant.free_state(state)


def test_last_successful_time_before_any_step_is_discard_not_nan(guarded_fmu_dir):
    with FmuInstance(guarded_fmu_dir / "QuadrotorPlant.fmu", "status") as plant:
        plant.initialize()
        inquire, value = plant.raw("fmi2GetRealStatus"), c_double()
        assert inquire(plant.component, 2, byref(value)) == DISCARD  # fmi2LastSuccessfulTime
        assert any("no doStep has finished yet" in m.message for m in plant.messages)
        plant.step(0.0, 1e-3)
        assert inquire(plant.component, 2, byref(value)) == OK and value.value == 1e-3


def test_errors_are_logged_even_with_logging_off(unguarded_fmu_dir, guarded_fmu_dir):
    def refusals(path):
        with FmuInstance(path, "quiet", logging_on=False) as plant:
            set_real = plant.raw("fmi2SetReal")
            vr, value = (c_uint * 1)(10**6), (c_double * 1)(1.0)
            status = set_real(plant.component, vr, 1, value)
            return status, [m.message for m in plant.messages if m.status >= ERROR]

    assert refusals(unguarded_fmu_dir / "QuadrotorPlant.fmu") == (OK, [])  # pythonfmu drops every message with logging off
    status, messages = refusals(guarded_fmu_dir / "QuadrotorPlant.fmu")
    assert status == ERROR and messages == ["fmi2SetReal: value reference 1000000 is not a variable of this FMU"]
