"""Export: any model from its manifest, the system archive, the container FMU, native-host preparation.

:func:`build_all` is ``quadfmu build``; :func:`default_system` is the system
every command flies when none is named: ``./dist/QuadrotorSystem.ssp``, else
the user cache's, built on first use and built again when the sources it was
built from changed (:mod:`.freshness`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..files import LOCAL_DIST, user_cache, writable_folder
from ..system.ssp import ARCHIVE_NAME
from ..system.ssp_writer import write_system_folder
from ..system.vehicles import DEFAULT_VEHICLE
from .container import CONTAINER_NAME, build_closed_loop_fmu
from .fmus import BUILD_RECORD, BuildError, build_fmu, build_model, builder_digest, read_build_record
from .freshness import check_fresh, stale_reason, system_record
from .models import Model, ModelError, load_model, project_model, project_models
from .ssp_archive import package_ssp, write_system_archive

NATIVE_CONTROLLER = "QuadrotorControllerNative"  # the model; its FMI 3.0 FMU is NATIVE_CONTROLLER_3
NATIVE_CONTROLLER_3 = "QuadrotorControllerNative3.fmu"

__all__ = ["ARCHIVE_NAME", "BuildError", "CONTAINER_NAME", "LOCAL_DIST", "Model", "ModelError", "build_all",
           "build_fmu", "build_model", "check_fresh", "default_system", "load_model", "package_ssp",
           "project_model", "project_models", "read_build_record", "stale_reason", "user_cache", "write_ssp_folder",
           "write_system_archive"]

def build_all(out, vehicle: str = DEFAULT_VEHICLE, *, all_platforms: bool = False, reuse_fresh: bool = False
              ) -> list[Path]:
    """Every model's FMU, the system archive QuadrotorSystem.ssp and the container QuadrotorClosedLoop.fmu, into
    ``out``. ``vehicle``: a packaged vehicle or a vehicle file, the FMUs' start values and the SSD's binding.
    ``reuse_fresh``: an FMU already in ``out`` whose build record matches its model's sources and ``vehicle``
    now, for this platform, is kept, not built again (after an edit to the Python controller, the native
    controller is not compiled again).

    The system's controller is the native one (QuadrotorControllerNative.fmu) when it could be built, the
    Python one otherwise (no C compiler and no ziglang: said in one line); the archive carries both, so that
    ``--controller python`` flies the specification itself. ``all_platforms``: the native FMUs' binaries for
    Windows and macOS too (cross-compiled with ziglang; slow on a first run).
    """
    from .native_fmu import NativeBuildError

    from concurrent.futures import ThreadPoolExecutor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmus = {}
    models = project_models()
    if reuse_fresh:
        for model in models:
            if _fresh_in(out, model, vehicle, all_platforms):
                fmus[model.name] = out / f"{model.name}.fmu"
    # the native model's C compilers run in the background while pythonfmu packs the others
    with ThreadPoolExecutor(max_workers=1) as pool:
        native = {model.name: pool.submit(build_model, model, out, vehicle, all_platforms=all_platforms)
                  for model in models if model.kind == "native" and model.name not in fmus}
        for model in (model for model in models if model.name not in fmus):
            try:
                built = native[model.name].result() if model.name in native else build_model(
                    model, out, vehicle, all_platforms=all_platforms)
            except NativeBuildError as error:  # the Python controller flies instead
                print(f"note: {error}; the system's controller is QuadrotorController.fmu (Python)", file=sys.stderr)
                continue
            fmus[model.name] = built
    fmus = {model.name: fmus[model.name] for model in models if model.name in fmus}  # the manifests' order
    python, plant = fmus["QuadrotorController"], fmus["QuadrotorPlant"]
    native = fmus.get(NATIVE_CONTROLLER)
    built = list(fmus.values()) + ([out / NATIVE_CONTROLLER_3] if native else [])
    record = system_record(vehicle, [name for name in fmus])
    system = write_system_archive(native or python, plant, out / ARCHIVE_NAME, vehicle,
                                  extra_fmus=[python] if native else [],
                                  extra_files={BUILD_RECORD: json.dumps(record, indent=1).encode()})
    container = build_closed_loop_fmu(native or python, plant, out)
    return built + [Path(system), Path(container)]


def _fresh_in(out: Path, model, vehicle: str, all_platforms: bool) -> bool:
    """Whether ``out`` holds ``model``'s FMU (both of a native model's) as this build would make it: from its sources
    now, for ``vehicle``, with a binary for this platform (a native model), guarded where a C compiler exists (a
    pythonfmu model)."""
    from fmpy import platform, platform_tuple

    from .guard import NoCompilerError, find_compiler, is_guarded

    native = model.kind == "native"
    if native and all_platforms:
        return False  # the cross-compiled binaries are asked for: built again
    names = [f"{model.name}.fmu"] + ([NATIVE_CONTROLLER_3] if native else [])
    digest = model.digest(vehicle, builder_digest())
    for name, folder in zip(names, (platform, platform_tuple)):
        record = read_build_record(out / name)
        if record is None or record.get("digest") != digest or record.get("vehicle") != vehicle:
            return False
        platforms = record.get("platforms")
        if native and not (isinstance(platforms, dict) and folder in (platforms.get(name) or ())):
            return False
    if not native and not is_guarded(out / names[0]):
        try:
            find_compiler()
        except NoCompilerError:
            return True  # built without a compiler, and there still is none
        return False
    return True


def write_ssp_folder(directory, fmu_dir) -> list[Path]:
    """The SSD and the parameter sets into ``directory``, e.g. ``ssp/``: the system of the two pythonfmu FMUs (the
    controller is the Python specification here, whatever the archive that build_all writes carries), so that the
    folder is the same on every machine, with or without a C compiler."""
    fmu_dir = Path(fmu_dir)
    return write_system_folder(directory, fmu_dir / "QuadrotorController.fmu", fmu_dir / "QuadrotorPlant.fmu")


def default_system() -> Path:
    """./dist/QuadrotorSystem.ssp, else the user cache's; built into ./dist (or the cache) when neither exists, and
    built again, with the vehicle it was built for, when its sources changed."""
    for folder in (LOCAL_DIST, user_cache()):
        archive = folder / ARCHIVE_NAME
        if not archive.is_file():
            continue
        reason = stale_reason(archive)
        if reason is None:
            return archive
        if writable_folder(folder):
            record = read_build_record(archive) or {}
            vehicle = record.get("vehicle") if isinstance(record.get("vehicle"), str) else DEFAULT_VEHICLE
            print(f"{archive}: {reason}: building it again", file=sys.stderr)
            build_all(folder, vehicle, reuse_fresh=True)
            return archive
    folder = LOCAL_DIST if writable_folder(LOCAL_DIST) else user_cache()
    print(f"no {ARCHIVE_NAME} yet: building the FMUs and the system into {folder}/", file=sys.stderr)
    build_all(folder)
    return folder / ARCHIVE_NAME
