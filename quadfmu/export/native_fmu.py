"""Build the native controller FMUs: the C99 law of fmu_controller/native as FMI 2.0 and FMI 3.0 co-simulation FMUs.

``build_native_fmus(out)`` writes ``QuadrotorControllerNative.fmu`` (FMI 2.0, model identifier
``QuadrotorControllerNative``) and ``QuadrotorControllerNative3.fmu`` (FMI 3.0) into ``out``. They
run in any FMI host with no Python: the binaries need only the C library.

The interface is the pythonfmu controller's. The model descriptions are generated from the table
the adapter declares (``fmu_controller.fmu.adapter.QuadrotorController.VARIABLES``, with its units
and descriptions) and the vehicle's defaults (``quadfmu.system.vehicles.fmu_parameters``), the FMI
2.0 one through the same post-processing as ``QuadrotorController.fmu``'s
(``quadfmu.build.model_description.fix_model_description``): the same names, value references,
causalities, variabilities, units, descriptions, start values, model structure and default
experiment, so that one FMU replaces the other without touching a connection or a parameter set.

Each FMU is also a source-code FMU: ``sources/`` holds the C sources, the generated
``qc_variables.h`` and ``qc_variables.c`` (the variable table: names, kinds, causalities and the
value-reference constants the C code uses, from the adapter's table, so that the two cannot drift),
a generated ``qc_defaults.c`` (the start values and the instantiation token) and ``buildDescription.xml``; the
FMI 2.0 model description lists the same files in ``<SourceFiles>``, which is what ``fmpy
compile`` reads for FMI 2.0.

Binaries: with the ``ziglang`` package (``pip install ziglang``) the x86_64-linux binary is built
against glibc 2.17 and the Windows and macOS ones are cross-compiled (for FMI 2.0 ``darwin64`` is a
universal x86_64 + arm64 library); with only a system C compiler (cc, gcc or clang), the binary for
this machine alone. Neither: :class:`NativeBuildError` with a one-line message.
"""

from __future__ import annotations

import hashlib
import importlib.util
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import uuid
import zipfile
from concurrent.futures import Future
from pathlib import Path
from typing import NamedTuple
from xml.etree import ElementTree as ET

from .fmus import COSIMULATION_FLAGS, BuildError
from .model_description import UNITS, fix_model_description
from ..files import atomic_output
from ..system.experiment import DEFAULT_EXPERIMENT
from ..system.vehicles import DEFAULT_VEHICLE, fmu_parameters, load_vehicle

__all__ = ["FMU2_NAME", "FMU3_NAME", "MODEL_IDENTIFIER", "MODEL_IDENTIFIER_3", "NativeBuildError", "NativeFmu",
           "Toolchain", "build_native_fmu", "build_native_fmus", "find_toolchain", "model_description_fmi2",
           "model_description_fmi3", "variable_constant", "variables_header", "variables_source",
           "write_variable_table"]

MODEL_IDENTIFIER = "QuadrotorControllerNative"
MODEL_IDENTIFIER_3 = "QuadrotorControllerNative3"
FMU2_NAME = MODEL_IDENTIFIER + ".fmu"
FMU3_NAME = MODEL_IDENTIFIER_3 + ".fmu"

# Every C file of fmu_controller/native goes into the FMU but the other FMI version's wrapper, the
# in-process API (qc_flat.c) and the tests' helpers (names with "test").
WRAPPERS = {2: "qc_fmi2.c", 3: "qc_fmi3.c"}
IN_PROCESS_API = "qc_flat.c"
DEFAULTS_SOURCE = "qc_defaults.c"
VARIABLES_HEADER = "qc_variables.h"
VARIABLES_SOURCE = "qc_variables.c"
# The project's C standard and warnings; -ffp-contract=off keeps a * b + c two roundings, as in Python.
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off", "-fvisibility=hidden")
LINK_FLAGS = ("-shared", "-s")

_PYTHON_SENTENCE = "Needs a Python 3 runtime with numpy on the host (pythonfmu)."
_NATIVE_SENTENCE = ("Native C99 code (fmu_controller/native), the same law as QuadrotorController.fmu: needs no "
                    "Python on the host, only the C library.")
_GENERATION_TOOL = "quadrotor-fmu (quadfmu.export.native_fmu)"


class NativeBuildError(BuildError):
    """A native FMU could not be built (no compiler, a compiler error, sources missing)."""


class Target(NamedTuple):
    fmi2: str | None  # FMI 2.0 platform folder, or None (darwin64 takes both macOS architectures)
    fmi3: str  # FMI 3.0 platform tuple
    zig: str  # the ziglang target
    suffix: str


# x86_64-linux first: the binary for this machine, which cc can build too.
TARGETS = (
    Target("linux64", "x86_64-linux", "x86_64-linux-gnu.2.17", ".so"),
    Target("win64", "x86_64-windows", "x86_64-windows-gnu", ".dll"),
    Target("darwin64", "x86_64-darwin", "x86_64-macos", ".dylib"),
    Target(None, "aarch64-darwin", "aarch64-macos", ".dylib"),
    Target(None, "aarch64-linux", "aarch64-linux-gnu.2.17", ".so"),
)


class Toolchain(NamedTuple):
    kind: str  # "zig" or "cc"
    command: tuple[str, ...]  # the compiler driver

    def describe(self) -> str:
        return "ziglang" if self.kind == "zig" else Path(self.command[0]).name


class NativeFmu(NamedTuple):
    path: Path
    fmi_version: int
    platforms: tuple[str, ...]  # the binaries inside, by platform folder
    toolchain: str  # what built them
    skipped: tuple[str, ...]  # platforms not built, and why


def find_toolchain() -> Toolchain | None:
    """ziglang if importable (it cross-compiles, and targets glibc 2.17), else the system C compiler, else None."""
    if importlib.util.find_spec("ziglang") is not None:
        return Toolchain("zig", (sys.executable, "-m", "ziglang", "cc"))
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return Toolchain("cc", (path,))
    return None


def product_sources(native: Path, fmi_version: int) -> list[Path]:
    """The C files of ``native`` (fmu_controller/native) that go into the FMI ``fmi_version`` FMU."""
    excluded = {WRAPPERS[5 - fmi_version], IN_PROCESS_API, VARIABLES_SOURCE, DEFAULTS_SOURCE}  # those two: generated
    return [p for p in sorted(native.glob("*.c")) if p.name not in excluded and "test" not in p.name]


def _native_folder() -> Path:
    spec = importlib.util.find_spec("fmu_controller")
    if spec is None or not spec.submodule_search_locations:
        raise NativeBuildError("cannot build the native FMU: the fmu_controller package is not importable")
    return Path(list(spec.submodule_search_locations)[0]) / "native"


# ------------------------------------------------------------------------------------------ variables

def _variables(defaults: dict) -> list:
    """The adapter's variables, parameters with the vehicle's start values (as the pythonfmu slave declares them)."""
    from fmu_controller.fmu.adapter import QuadrotorController

    out = []
    for var in QuadrotorController.VARIABLES:
        if var.causality == "parameter":
            if var.name not in defaults:
                raise NativeBuildError(f"cannot build the native FMU: the vehicle data have no value for {var.name}")
            var = var._replace(start=defaults[var.name])
        out.append(var)
    return out


def _variability(var) -> str:
    # the pythonfmu slave's rule (quadfmu_slave.slave.FmiSlave._declare)
    return var.variability or ("fixed" if var.causality == "parameter" else
                               "continuous" if var.kind == "Real" else "discrete")


def _real_text(x: float) -> str:
    """A Real start as pythonfmu writes it (16 significant digits), or exactly where those do not read back."""
    text = f"{float(x):.16g}"
    return text if float(text) == float(x) else repr(float(x))


def _start_text(var) -> str:
    if var.kind == "Real":
        return _real_text(var.start)
    if var.kind == "Integer":
        return str(int(var.start))
    if var.kind == "Boolean":
        return "true" if var.start else "false"
    return str(var.start)


def _adapter():
    from fmu_controller.fmu.adapter import QuadrotorController

    return QuadrotorController


def _model_text() -> str:
    text = _adapter().MODEL_DESCRIPTION
    return text.replace(_PYTHON_SENTENCE, _NATIVE_SENTENCE) if _PYTHON_SENTENCE in text else f"{text} {_NATIVE_SENTENCE}"


def model_description_fmi2(defaults: dict, token: str, source_files) -> bytes:
    """modelDescription.xml (FMI 2.0): pythonfmu's layout, completed by the same post-processing as QuadrotorController.fmu's."""
    adapter = _adapter()
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_IDENTIFIER, "guid": token, "generationTool": _GENERATION_TOOL,
        "variableNamingConvention": "structured", "description": _model_text(), "author": adapter.AUTHOR})
    cosim = ET.SubElement(root, "CoSimulation", {
        "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "modelIdentifier": MODEL_IDENTIFIER,
        "canNotUseMemoryManagementFunctions": "true", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cosim, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    categories = ET.SubElement(root, "LogCategories")
    for name, description in adapter.log_categories.items():
        ET.SubElement(categories, "Category", name=name, description=description)
    variables = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(_variables(defaults)):
        sv = ET.SubElement(variables, "ScalarVariable", {"name": var.name, "valueReference": str(vr),
                                                         "causality": var.causality,
                                                         "variability": _variability(var)})
        attributes = {"start": _start_text(var)} if var.causality in ("input", "parameter") else {}
        ET.SubElement(sv, var.kind, attributes)
    ET.SubElement(root, "ModelStructure")
    flags = dict(COSIMULATION_FLAGS, needsExecutionTool=False)
    return fix_model_description(
        ET.tostring(root, encoding="UTF-8", xml_declaration=True), meta=adapter.units_and_descriptions(),
        initial_dependencies=adapter.INITIAL_DEPENDENCIES, output_dependencies=None,
        default_experiment=dict(startTime=DEFAULT_EXPERIMENT.start, stopTime=DEFAULT_EXPERIMENT.stop,
                                stepSize=DEFAULT_EXPERIMENT.step),
        cosim_flags=flags)


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def model_description_fmi3(defaults: dict, token: str) -> bytes:
    """modelDescription.xml (FMI 3.0) from the same table: the same names, value references, units and starts."""
    adapter = _adapter()
    variables = _variables(defaults)
    meta = adapter.units_and_descriptions()
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": MODEL_IDENTIFIER_3, "instantiationToken": token,
        "description": _model_text(), "author": adapter.AUTHOR, "generationTool": _GENERATION_TOOL,
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER_3, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    used = sorted({unit for unit, _ in meta.values() if unit})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in adapter.log_categories.items():
        ET.SubElement(categories, "Category", name=name, description=description)
    ET.SubElement(root, "DefaultExperiment", {"startTime": repr(float(DEFAULT_EXPERIMENT.start)),
                                              "stopTime": repr(float(DEFAULT_EXPERIMENT.stop)),
                                              "stepSize": repr(float(DEFAULT_EXPERIMENT.step))})
    model_variables = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(variables):
        unit, description = meta[var.name]
        attributes = {"name": var.name, "valueReference": str(vr), "description": description,
                      "causality": var.causality, "variability": _variability(var)}
        element = ET.SubElement(model_variables, _FMI3_TYPES[var.kind], attributes)
        if var.kind == "Real" and unit:
            element.set("unit", unit)
        if var.causality in ("input", "parameter"):
            if var.kind == "String":
                ET.SubElement(element, "Start", value=_start_text(var))
            else:
                element.set("start", _start_text(var))
    # FMI 3.0 wants its independent variable declared: after the others, so that their value references
    # stay those of the FMI 2.0 FMUs
    ET.SubElement(model_variables, "Float64", {"name": "time", "valueReference": str(len(variables)),
                                               "description": "Simulation time (the communication point)",
                                               "causality": "independent", "variability": "continuous",
                                               "unit": "s"})
    if "s" not in used:
        unit = ET.SubElement(units, "Unit", name="s")
        ET.SubElement(unit, "BaseUnit", s="1")
    structure = ET.SubElement(root, "ModelStructure")
    vrs = {var.name: vr for vr, var in enumerate(variables)}
    outputs = [var for var in variables if var.causality == "output"]
    for var in outputs:  # no output depends on an input within a step
        ET.SubElement(structure, "Output", valueReference=str(vrs[var.name]), dependencies="")
    for var in outputs:
        knowns = sorted(vrs[n] for n in adapter.INITIAL_DEPENDENCIES[var.name])
        ET.SubElement(structure, "InitialUnknown", valueReference=str(vrs[var.name]),
                      dependencies=" ".join(map(str, knowns)))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_description(model_identifier: str, source_files) -> bytes:
    """sources/buildDescription.xml (the FMI 3.0 format, which FMI 2.0.4 also uses)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# ------------------------------------------------------------------------------------------ C sources

def _c_string(text: str) -> str:
    """A C expression for the text: a literal for short ones, an array initializer beyond what compilers must take."""
    data = text.encode("utf-8")
    if len(data) < 2000:
        out = []
        for b in data:
            ch = chr(b)
            out.append(ch if 32 <= b < 127 and ch not in '"\\?' else f"\\{b:03o}")
        return '"' + "".join(out) + '"'
    return None


_C_KINDS = {"Real": "QC_REAL", "Integer": "QC_INTEGER", "Boolean": "QC_BOOLEAN", "String": "QC_STRING"}
_C_CAUSALITIES = {"input": "QC_INPUT", "output": "QC_OUTPUT", "parameter": "QC_PARAMETER"}
_GENERATED = ("/* Generated by quadfmu.export.native_fmu from fmu_controller.fmu.adapter.QuadrotorController.VARIABLES"
              " (do not edit: the build writes it again). */")


def variable_constant(name: str) -> str:
    """The C constant of a variable's value reference: 'R[1,2]' -> QC_VR_R_1_2, 'reference.yaw' -> QC_VR_REFERENCE_YAW."""
    return "QC_VR_" + re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").upper()


def variables_header() -> str:
    """qc_variables.h: the number of variables and a constant per value reference, from the adapter's table."""
    variables = _adapter().VARIABLES
    constants = [variable_constant(var.name) for var in variables]
    if len(set(constants)) != len(constants):
        raise NativeBuildError("cannot build the native FMU: two variable names give the same C constant")
    count = {causality: sum(var.causality == causality for var in variables) for causality in _C_CAUSALITIES}
    lines = [_GENERATED, "#ifndef QC_VARIABLES_H", "#define QC_VARIABLES_H", "",
             f"#define QC_VARIABLE_COUNT {len(variables)}",
             f"#define QC_INPUT_COUNT {count['input']}",
             f"#define QC_OUTPUT_COUNT {count['output']}",
             f"#define QC_PARAMETER_COUNT {count['parameter']}", "", "enum {"]
    lines += [f"    {constant} = {vr}," for vr, constant in enumerate(constants)]
    lines += ["};", "", "#endif", ""]
    return "\n".join(lines)


def variables_source() -> str:
    """qc_variables.c: the variable table (name, kind, causality, String length limit, Real start of inputs and
    outputs) in value-reference order."""
    adapter = _adapter()
    lines = [_GENERATED, '#include "qc_adapter.h"', "", "const qc_variable qc_variables[QC_VARIABLE_COUNT] = {"]
    for vr, var in enumerate(adapter.VARIABLES):
        length = adapter.max_length(var) if var.kind == "String" else 0
        start = repr(float(var.start)) if var.kind == "Real" and var.start is not None else "0.0"
        lines.append(f'    {{"{var.name}", {_C_KINDS[var.kind]}, {_C_CAUSALITIES[var.causality]}, {length}, {start}}},'
                     f" /* {vr} */")
    return "\n".join(lines + ["};", ""])


def write_variable_table(folder) -> list[Path]:
    """qc_variables.h and qc_variables.c into ``folder`` (for a build of fmu_controller/native outside an FMU)."""
    folder = Path(folder)
    written = []
    for name, text in ((VARIABLES_HEADER, variables_header()), (VARIABLES_SOURCE, variables_source())):
        (folder / name).write_text(text, encoding="utf-8")
        written.append(folder / name)
    return written


def defaults_source(defaults: dict, token: str) -> str:
    """qc_defaults.c: every variable's start value, in value-reference order, and the instantiation token."""
    lines = ["/* Generated by quadfmu.export.native_fmu from the vehicle data: the FMU's start values. */",
             '#include "qc_slave.h"', ""]
    arrays = []
    entries = []
    for vr, var in enumerate(_variables(defaults)):
        real, integer, string = "0.0", "0", "NULL"
        if var.kind == "Real":
            real = repr(float(var.start))
        elif var.kind in ("Integer", "Boolean"):
            integer = str(int(bool(var.start)) if var.kind == "Boolean" else int(var.start))
        else:
            literal = _c_string(str(var.start))
            if literal is None:  # long text: a char array (no string literal length limit applies)
                name = f"start_{vr}"
                data = ", ".join(str(b) for b in str(var.start).encode("utf-8"))
                arrays.append(f"static const char {name}[] = {{{data}, 0}};")
                literal = name
            string = literal
        entries.append(f'    {{"{var.name}", {real}, {integer}, {string}}}, /* {vr} */')
    lines += arrays + ["", "const qc_start_value qc_start_values[QC_VARIABLE_COUNT] = {"] + entries + ["};", ""]
    lines.append(f"const char qc_instantiation_token[] = {_c_string(token)};")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------ compiling

def _driver(toolchain: Toolchain, target: Target | None) -> tuple[list[str], bool]:
    """The compiler command for ``target`` (None: this machine, with the system compiler) and whether it makes ELF."""
    command = list(toolchain.command)
    if toolchain.kind == "zig":
        command += ["-target", target.zig]
    return command, target is None or target.suffix == ".so"


def _run_compiler(command, target: Target | None, toolchain: Toolchain) -> None:
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        where = target.fmi3 if target else "this machine"
        detail = (result.stderr or result.stdout).strip().splitlines()
        raise NativeBuildError(f"compiling the native controller for {where} with {toolchain.describe()} failed: "
                               f"{detail[0] if detail else 'exit status ' + str(result.returncode)}")


class ObjectFiles:
    """Object files shared by the FMI 2.0 and 3.0 builds that run side by side: all but the wrapper and the start
    values are the same bytes in both, so each (target, source, headers) compiles once. A build asking for an
    object the other is compiling waits for it; the builds take the sources in opposite orders, so that the two
    compilers work on different files."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self._lock = threading.Lock()
        self._objects: dict[str, Future] = {}

    def compile(self, toolchain: Toolchain, target: Target | None, source: Path, include: Path) -> Path:
        h = hashlib.sha256(repr((toolchain, target, FLAGS)).encode())
        h.update(source.name.encode() + b"\0" + source.read_bytes())
        for header in sorted(include.glob("*.h")):
            h.update(header.name.encode() + b"\0" + header.read_bytes())
        key = h.hexdigest()
        with self._lock:
            future = self._objects.get(key)
            owner = future is None
            if owner:
                future = self._objects[key] = Future()
        if owner:
            try:
                command, elf = _driver(toolchain, target)
                output = self.folder / f"{key[:24]}.o"
                _run_compiler(command + [*FLAGS, *(["-fPIC"] if elf else []), f"-I{include}", "-c", str(source),
                                         "-o", str(output)], target, toolchain)
            except BaseException as error:
                future.set_exception(error)
                raise
            future.set_result(output)
        return future.result()


def _compile(toolchain: Toolchain, target: Target | None, sources, include: Path, output: Path,
             objects: ObjectFiles) -> None:
    compiled = [objects.compile(toolchain, target, source, include) for source in sources]
    command, elf = _driver(toolchain, target)
    _run_compiler(command + [*LINK_FLAGS, *(["-fPIC"] if elf else []), *map(str, compiled), "-o", str(output)]
                  + (["-lm"] if elf else []), target, toolchain)


def _fat_macho(thin: list[bytes]) -> bytes:
    """A universal Mach-O library of the given thin ones (the cputype and subtype read from each header)."""
    align = 14  # 16 KiB, the arm64 page
    header = struct.pack(">II", 0xCAFEBABE, len(thin))
    offset = 1 << align
    entries, blobs = [], []
    for data in thin:
        cputype, subtype = struct.unpack("<ii", data[4:12])
        entries.append(struct.pack(">iiIII", cputype, subtype, offset, len(data), align))
        blobs.append((offset, data))
        offset = (offset + len(data) + (1 << align) - 1) & ~((1 << align) - 1)
    out = bytearray(header + b"".join(entries))
    for position, data in blobs:
        out += b"\0" * (position - len(out)) + data
    return bytes(out)


# ------------------------------------------------------------------------------------------ the FMUs

def _token(fmi_version: int, parts) -> str:
    digest = hashlib.sha256()
    digest.update(f"QuadrotorControllerNative FMI {fmi_version}".encode())
    for part in parts:
        digest.update(part if isinstance(part, bytes) else part.encode())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def build_native_fmu(out, vehicle: str = DEFAULT_VEHICLE, fmi_version: int = 2, *, cross_compile: bool = True,
                     toolchain: Toolchain | None = None, objects: ObjectFiles | None = None) -> NativeFmu:
    """One native FMU (FMI 2.0 or 3.0) into ``out``.

    ``cross_compile``: with ziglang, also the Windows, macOS (and, for FMI 3.0, aarch64 Linux) binaries.
    ``objects``: object files shared with a build of the other FMI version (default: this build's own).
    """
    if fmi_version not in WRAPPERS:
        raise NativeBuildError(f"fmi_version = {fmi_version!r}: the native FMU is built for FMI 2 or 3")
    toolchain = toolchain or find_toolchain()
    name = FMU2_NAME if fmi_version == 2 else FMU3_NAME
    identifier = MODEL_IDENTIFIER if fmi_version == 2 else MODEL_IDENTIFIER_3
    if toolchain is None:
        raise NativeBuildError(f"cannot build {name}: no C compiler (cc, gcc or clang) and no ziglang "
                               "(pip install ziglang)")
    native = _native_folder()
    sources = {p.name: p for p in product_sources(native, fmi_version)}
    headers = {p.name: p for p in sorted(native.glob("*.h")) if p.name != VARIABLES_HEADER}
    missing = [str(p) for p in sources.values() if not p.is_file()]
    if missing or WRAPPERS[fmi_version] not in sources:
        raise NativeBuildError(f"cannot build {name}: missing source {missing[0] if missing else WRAPPERS[fmi_version]}")
    defaults = fmu_parameters(load_vehicle(vehicle), "controller")
    source_names = sorted(sources) + [VARIABLES_SOURCE, DEFAULTS_SOURCE]
    table = {VARIABLES_HEADER: variables_header(), VARIABLES_SOURCE: variables_source()}
    token = _token(fmi_version, [p.read_bytes() for p in sources.values()] + [p.read_bytes() for p in headers.values()]
                   + list(table.values()) + [repr(sorted(defaults.items()))])
    if fmi_version == 2:
        description = model_description_fmi2(defaults, token, source_names)
    else:
        description = model_description_fmi3(defaults, token)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    built, skipped = [], []
    with tempfile.TemporaryDirectory(prefix=f"build_{identifier}_") as tmp:
        stage = Path(tmp) / "fmu"
        src = stage / "sources"
        src.mkdir(parents=True)
        for file_name, path in {**sources, **headers}.items():
            shutil.copyfile(path, src / file_name)
        for file_name, text in table.items():
            (src / file_name).write_text(text, encoding="utf-8")
        (src / DEFAULTS_SOURCE).write_text(defaults_source(defaults, token), encoding="utf-8")
        (src / "buildDescription.xml").write_bytes(build_description(identifier, source_names))
        (stage / "modelDescription.xml").write_bytes(description)
        c_files = [src / n for n in source_names]
        if fmi_version == 3:
            c_files.reverse()  # the other order from the FMI 2.0 build's, which shares the objects
        binaries = Path(tmp) / "binaries"
        binaries.mkdir()
        if objects is None:
            (Path(tmp) / "objects").mkdir()
            objects = ObjectFiles(Path(tmp) / "objects")
        darwin = []
        for target in TARGETS:
            platform = target.fmi2 if fmi_version == 2 else target.fmi3
            if target is not TARGETS[0] and (toolchain.kind != "zig" or not cross_compile):
                skipped.append(f"{target.fmi3}: {'not asked for' if not cross_compile else 'needs ziglang'}")
                continue
            if fmi_version == 2 and target.fmi3 == "aarch64-linux":
                continue  # FMI 2.0 names no aarch64 Linux platform
            thin = binaries / f"{target.fmi3}{target.suffix}"
            try:
                _compile(toolchain, target if toolchain.kind == "zig" else None, c_files, src, thin, objects)
            except NativeBuildError as error:
                if target is TARGETS[0]:
                    raise
                skipped.append(f"{target.fmi3}: {error}")
                continue
            if fmi_version == 2 and target.suffix == ".dylib":
                darwin.append(thin.read_bytes())
                continue
            folder = stage / "binaries" / platform
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(thin, folder / f"{identifier}{target.suffix}")
            built.append(platform)
        if darwin:  # FMI 2.0's one macOS platform: both architectures in one universal library
            folder = stage / "binaries" / "darwin64"
            folder.mkdir(parents=True, exist_ok=True)
            (folder / f"{identifier}.dylib").write_bytes(_fat_macho(darwin) if len(darwin) > 1 else darwin[0])
            built.append("darwin64")
        path = out / name
        with atomic_output(path) as partial:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
                for file in sorted(stage.rglob("*")):
                    if file.is_file():
                        archive.write(file, file.relative_to(stage).as_posix())
    return NativeFmu(path, fmi_version, tuple(built), toolchain.describe(), tuple(skipped))


def build_native_fmus(out, vehicle: str = DEFAULT_VEHICLE, *, cross_compile: bool = True) -> list[NativeFmu]:
    """QuadrotorControllerNative.fmu (FMI 2.0) and QuadrotorControllerNative3.fmu (FMI 3.0) into ``out``."""
    from concurrent.futures import ThreadPoolExecutor

    toolchain = find_toolchain()
    # the two builds run side by side, each in its own temporary folder, compiling the sources they share once
    with tempfile.TemporaryDirectory(prefix="build_native_objects_") as shared, ThreadPoolExecutor(max_workers=2) as pool:
        objects = ObjectFiles(Path(shared))
        builds = [pool.submit(build_native_fmu, out, vehicle, version, cross_compile=cross_compile,
                              toolchain=toolchain, objects=objects) for version in (2, 3)]
        return [build.result() for build in builds]
