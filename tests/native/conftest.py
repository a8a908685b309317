"""Fixtures of the native controller's FMU tests: the native FMUs and the pythonfmu controller, built once per session."""

from __future__ import annotations

import shutil

import pytest

from quadfmu.export import build_fmu
from quadfmu.export.native_fmu import build_native_fmu, find_toolchain
from support import shared_build


@pytest.fixture(scope="session")
def toolchain():
    found = find_toolchain()
    if found is None:
        pytest.skip("no C compiler (cc, gcc or clang) and no ziglang: the native FMUs cannot be built")
    return found


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory, worker_id, toolchain):
    """QuadrotorControllerNative.fmu (FMI 2.0) with the binary for this machine."""
    return shared_build(tmp_path_factory, worker_id, "native2", lambda out: build_native_fmu(
        out, fmi_version=2, cross_compile=False, toolchain=toolchain))


@pytest.fixture(scope="session")
def native_fmu3(tmp_path_factory, worker_id, toolchain):
    """QuadrotorControllerNative3.fmu (FMI 3.0) with the binary for this machine."""
    return shared_build(tmp_path_factory, worker_id, "native3", lambda out: build_native_fmu(
        out, fmi_version=3, cross_compile=False, toolchain=toolchain))


@pytest.fixture(scope="session")
def cross_compiled_fmus(tmp_path_factory, toolchain):
    """Both native FMUs with every binary ziglang builds (Windows, macOS, aarch64 Linux)."""
    if toolchain.kind != "zig":
        pytest.skip("cross-compiling needs ziglang (pip install ziglang)")
    out = tmp_path_factory.mktemp("native_cross")
    return {version: build_native_fmu(out, fmi_version=version, toolchain=toolchain)
            for version in (2, 3)}


@pytest.fixture(scope="session")
def python_controller(tmp_path_factory, worker_id):
    """QuadrotorController.fmu, the pythonfmu controller built from the same vehicle data."""
    return shared_build(tmp_path_factory, worker_id, "python_controller",
                        lambda out: build_fmu("QuadrotorController", out))


@pytest.fixture(scope="session")
def host_compiler():
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip("no C compiler (cc, gcc or clang) for the C host")
