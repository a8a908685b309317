"""Never fly a stale FMU: editing a model's source makes the next simulate fly a rebuilt FMU, or refuse a named one."""

import json
import shutil
import zipfile
from pathlib import Path

import pytest

from quadfmu import cli
from quadfmu.export import models
from quadfmu.export.fmus import BUILD_RECORD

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
