"""Build outputs as other users and tools expect them: complete, and readable as the umask says."""

import os
import stat

import pytest

from quadfmu.export import build_all

pytestmark = pytest.mark.slow


# One build (about 12 s): 0o027 keeps the group's read bit and takes its write bit, and leaves others nothing,
# so a mode written as a constant (0o644, 0o664, 0o600) fails as well as one that ignores the umask.
@pytest.mark.parametrize("umask", [0o027])
def test_build_outputs_respect_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        paths = build_all(tmp_path / "dist")
    finally:
        os.umask(previous)
    names = [p.name for p in paths]
    native = ["QuadrotorControllerNative.fmu", "QuadrotorControllerNative3.fmu"]
    # the native controller is there when a C compiler (or ziglang) is
    assert names in (["QuadrotorController.fmu", "QuadrotorPlant.fmu", "QuadrotorSystem.ssp", "QuadrotorClosedLoop.fmu"],
                     ["QuadrotorController.fmu", "QuadrotorPlant.fmu", *native, "QuadrotorSystem.ssp",
                      "QuadrotorClosedLoop.fmu"]), names
    for path in paths:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path.name
    assert sorted(p.name for p in (tmp_path / "dist").iterdir()) == sorted(p.name for p in paths)  # no partial file
