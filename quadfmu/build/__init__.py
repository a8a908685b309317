"""Build: the two FMUs, the system archive, the container FMU, native-host preparation, interface docs."""

from __future__ import annotations

from pathlib import Path

from ..system.ssp import ARCHIVE_NAME
from ..system.ssp_writer import write_system_folder
from ..system.vehicles import DEFAULT_VEHICLE
from .container import CONTAINER_NAME, build_closed_loop_fmu
from .fmus import FMUS, BuildError, build_fmu
from .ssp_archive import package_ssp, write_system_archive

__all__ = ["ARCHIVE_NAME", "BuildError", "CONTAINER_NAME", "FMUS", "build_all", "build_fmu", "package_ssp",
           "write_ssp_folder", "write_system_archive"]


def build_all(out, vehicle: str = DEFAULT_VEHICLE, native_hosts: bool = False) -> list[Path]:
    """Both FMUs, the system archive QuadrotorSystem.ssp and the container QuadrotorClosedLoop.fmu, into ``out``.

    With ``native_hosts`` the FMU binaries are also patched to load in hosts that are not Python
    programs without LD_PRELOAD (see :mod:`.native_host`); that ties them to this machine's Python.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmus = [build_fmu(name, out, vehicle) for name in FMUS]
    if native_hosts:
        from .native_host import prepare_fmu_for_native_hosts

        for fmu in fmus:
            prepare_fmu_for_native_hosts(fmu)
    controller, plant = out / "QuadrotorController.fmu", out / "QuadrotorPlant.fmu"
    system = write_system_archive(controller, plant, out / ARCHIVE_NAME, vehicle)
    container = build_closed_loop_fmu(controller, plant, out)
    return fmus + [Path(system), Path(container)]


def write_ssp_folder(directory, fmu_dir) -> list[Path]:
    """The SSD and the parameter sets (the archive's contents but the FMUs) into ``directory``, e.g. ``ssp/``."""
    fmu_dir = Path(fmu_dir)
    return write_system_folder(directory, fmu_dir / "QuadrotorController.fmu", fmu_dir / "QuadrotorPlant.fmu")
