"""Never fly a stale FMU: editing a model's source makes the next simulate fly a rebuilt FMU, or refuse a named one."""

import json
import shutil
import zipfile
from pathlib import Path

import pytest

from quadfmu import cli
from quadfmu.export import models
from quadfmu.export.fmus import BUILD_RECORD
from quadfmu.export.native_fmu import find_toolchain

pytestmark = pytest.mark.slow


@pytest.fixture
def editable_controller(tmp_path, monkeypatch):
    """The controller's sources copied to a folder of the test's own, which the project's build then uses."""
    source = models.project_manifests()[0].parent
    copy = tmp_path / "fmu_controller"
    shutil.copytree(source, copy, ignore=shutil.ignore_patterns("__pycache__"))
    original = models.project_manifests
    monkeypatch.setattr(models, "project_manifests",
                        lambda: [copy / models.MANIFEST if p.parent == source else p for p in original()])
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return copy


def _controller_record(ssp):
    with zipfile.ZipFile(ssp) as archive, zipfile.ZipFile(archive.open("resources/QuadrotorController.fmu")) as fmu:
        return json.loads(fmu.read(BUILD_RECORD)), fmu.read("resources/quadrotor_controller_fmu/saturation.py")


def test_an_edited_source_rebuilds_the_default_system_and_a_named_one_is_refused(editable_controller, capsys):
    run = ["simulate", "--stop-time", "0.05", "--no-plot", "--json"]
    assert cli.main(run) == 0
    assert "building the FMUs" in capsys.readouterr().err
    before, carried = _controller_record("dist/QuadrotorSystem.ssp")
    untouched = {path.name: path.read_bytes() for path in Path("dist").glob("QuadrotorControllerNative*.fmu")}
    assert len(untouched) == (2 if find_toolchain() is not None else 0)
    plant = Path("dist/QuadrotorPlant.fmu").read_bytes()
    assert cli.main(run) == 0
    assert capsys.readouterr().err == ""  # fresh: flown as built

    with (editable_controller / "saturation.py").open("a") as f:
        f.write("\n# an edit after the build\n")
    assert cli.main(run) == 0
    err = capsys.readouterr().err
    assert "QuadrotorController.fmu was built from other sources than this installation's: building it again" in err
    after, carried_now = _controller_record("dist/QuadrotorSystem.ssp")
    assert after["digest"] != before["digest"] and carried_now.endswith(b"# an edit after the build\n")
    assert not carried.endswith(b"# an edit after the build\n")
    # only the stale FMU is built again: the plant and the native controller (its C compilers) are kept
    assert Path("dist/QuadrotorPlant.fmu").read_bytes() == plant
    assert {name: Path("dist", name).read_bytes() for name in untouched} == untouched

    shutil.copy("dist/QuadrotorSystem.ssp", "mine.ssp")
    with (editable_controller / "saturation.py").open("a") as f:
        f.write("# and another\n")
    assert cli.main(["simulate", "--ssp", "mine.ssp", "--stop-time", "0.05", "--no-plot"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err == ("quadfmu: mine.ssp: QuadrotorController.fmu was built from other sources than this installation's; "
                   "build it again with 'quadfmu build --out .'")


def test_a_kept_fmu_is_one_this_build_would_make(fmu_dir, tmp_path):
    """What a rebuild of the default system keeps: the FMUs of these sources, for this vehicle and platform, guarded
    where a compiler exists; anything else is built again."""
    from quadfmu.export import NATIVE_CONTROLLER, _fresh_in, project_model
    from quadfmu.export.guard import NoCompilerError, find_compiler, unguard_fmu
    from quadfmu.system.vehicles import DEFAULT_VEHICLE

    plant = project_model("QuadrotorPlant")
    assert _fresh_in(fmu_dir, plant, DEFAULT_VEHICLE, False)
    assert not _fresh_in(fmu_dir, plant, "crazyflie", False)  # the start values of another vehicle
    assert not _fresh_in(tmp_path, plant, DEFAULT_VEHICLE, False)  # none there
    try:
        find_compiler()
    except NoCompilerError:
        pass
    else:  # pythonfmu's bare binary where the build would guard it
        unguard_fmu(fmu_dir / "QuadrotorPlant.fmu", tmp_path / "QuadrotorPlant.fmu")
        assert not _fresh_in(tmp_path, plant, DEFAULT_VEHICLE, False)
    if (fmu_dir / f"{NATIVE_CONTROLLER}.fmu").is_file():
        native = project_model(NATIVE_CONTROLLER)
        assert _fresh_in(fmu_dir, native, DEFAULT_VEHICLE, False)
        assert not _fresh_in(fmu_dir, native, DEFAULT_VEHICLE, True)  # the cross-compiled binaries asked for
        shutil.copy(fmu_dir / f"{NATIVE_CONTROLLER}.fmu", tmp_path)  # its FMI 3.0 twin missing
        assert not _fresh_in(tmp_path, native, DEFAULT_VEHICLE, False)
