"""Build QuadrotorController.fmu and QuadrotorPlant.fmu with pythonfmu, and complete their model descriptions.

Each FMU carries, in its resources, a generated entry script, its model
package under a name no other FMU uses (``quadrotor_controller_fmu``: a
plain copy of ``fmu_controller/``, whose ``fmu/plumbing`` folder is a plain
copy of ``quadfmu_slave/``) and its default parameters, from the vehicle
data. Every FMU's modules share one interpreter in the host, where modules
are keyed by name alone: private names keep two FMUs, or an FMU and the
host's own installed ``fmu_controller``, from ever sharing a module. All
imports inside the copied packages are relative, so nothing is rewritten.

pythonfmu's generated modelDescription.xml lacks units, InitialUnknowns and
output dependencies; :mod:`.model_description` adds them.
"""

from __future__ import annotations

import importlib
import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

from ..errors import QuadfmuError
from ..system.experiment import DEFAULT_EXPERIMENT
from ..system.vehicles import DEFAULT_VEHICLE, fmu_parameters, load_vehicle
from .model_description import rewrite_fmu_model_description

__all__ = ["BuildError", "COSIMULATION_FLAGS", "FMUS", "FmuSpec", "build_fmu"]

COSIMULATION_FLAGS = dict(
    needsExecutionTool=True,  # a Python 3 runtime with numpy must be on the host
    canHandleVariableCommunicationStepSize=True,
    canGetAndSetFMUstate=True,
    canSerializeFMUstate=True,
)


class BuildError(QuadfmuError):
    """An FMU, the system archive or the container could not be built."""


class FmuSpec(NamedTuple):
    component: str  # table of the vehicle file
    package: str  # the model package (math and adapter) the FMU carries
    private: str  # its name inside the FMU
    script: str  # the generated pythonfmu entry script (a name unique to the FMU)
    defaults: str  # defaults file name read by the slave (its DEFAULTS_FILE)


FMUS = {
    "QuadrotorController": FmuSpec("controller", "fmu_controller", "quadrotor_controller_fmu",
                                   "quadrotor_controller_slave.py", "quadrotor_controller_defaults.json"),
    "QuadrotorPlant": FmuSpec("plant", "fmu_plant", "quadrotor_plant_fmu", "quadrotor_plant_slave.py",
                              "quadrotor_plant_defaults.json"),
}
_PLUMBING = "quadfmu_slave"
_IGNORED = shutil.ignore_patterns("__pycache__", "*.pyc")

# The script pythonfmu loads at instantiation. pythonfmu 0.7.0 executes it again at every
# fmi2Instantiate and releases one reference to its namespace more than it takes, so the
# namespace is freed (and the next instantiation crashes) unless something holds extra
# references: the buffer below, plus one per execution. The class is defined once, in the
# package, and only bound here, so that re-executing the script creates nothing new.
ENTRY_SCRIPT = '''"""pythonfmu entry point of {name}.fmu; the slave class lives in {module}."""

import {plumbing} as _plumbing
from {module} import {name}

if not _plumbing.ENTRY_NAMESPACES:
    _plumbing.ENTRY_NAMESPACES.extend([globals()] * 64)
_plumbing.ENTRY_NAMESPACES.append(globals())

__all__ = ["{name}"]
'''


def _source(package: str) -> Path:
    return Path(importlib.import_module(package).__file__).parent


def _stage(name: str, spec: FmuSpec, stage: Path, defaults: dict) -> tuple[Path, list[Path]]:
    package = stage / spec.private
    shutil.copytree(_source(spec.package), package, ignore=_IGNORED)
    plumbing = package / "fmu" / "plumbing"
    shutil.rmtree(plumbing)
    shutil.copytree(_source(_PLUMBING), plumbing, ignore=_IGNORED)
    script = stage / spec.script
    script.write_text(ENTRY_SCRIPT.format(name=name, module=f"{spec.private}.fmu",
                                          plumbing=f"{spec.private}.fmu.plumbing"))
    defaults_file = stage / spec.defaults
    defaults_file.write_text(json.dumps(defaults, indent=1, sort_keys=True))
    return script, [package, defaults_file]


def _forget(spec: FmuSpec) -> None:
    """Drop the staged modules pythonfmu's builder imported, so that a host in this process loads the FMU's own."""
    for module in list(sys.modules):
        if module == spec.script[:-3] or module == spec.private or module.startswith(spec.private + "."):
            del sys.modules[module]


def build_fmu(name: str, out: Path, vehicle: str = DEFAULT_VEHICLE) -> Path:
    """Build one FMU into ``out`` and return its path."""
    from pythonfmu.builder import FmuBuilder

    spec = FMUS[name]
    defaults = fmu_parameters(load_vehicle(vehicle), spec.component)
    with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
        script, project_files = _stage(name, spec, Path(tmp), defaults)
        try:
            fmu = Path(FmuBuilder.build_FMU(script, dest=out, project_files=project_files, **COSIMULATION_FLAGS))
            cls = getattr(sys.modules[spec.script[:-3]], name)
            rewrite_fmu_model_description(
                fmu,
                meta=cls.units_and_descriptions(),
                initial_dependencies=cls.INITIAL_DEPENDENCIES,
                output_dependencies=None,  # dependencies="" on every output: no feedthrough within a step
                default_experiment=dict(startTime=DEFAULT_EXPERIMENT.start, stopTime=DEFAULT_EXPERIMENT.stop,
                                        stepSize=DEFAULT_EXPERIMENT.step),
                cosim_flags=COSIMULATION_FLAGS,
            )
        finally:
            _forget(spec)
    return fmu
