"""Shared fixtures of the Python module's tests: the vmdsm program of this build and small
procedural datasets with exact answers (a float32 sphere: the isosurface at value 0 is the sphere
of the generator's radius around the volume's centre)."""

import os
import shutil
import subprocess

import pytest

import vmdsm

SPHERE_DIMS = 64
SPHERE_RADIUS = 20.0  # voxels; float32, scale 1, offset 0: value = 20 - distance to the centre


@pytest.fixture(scope="session")
def program():
    """The vmdsm program of the build under test (tests/python/CMakeLists.txt sets it)."""
    p = os.environ.get("VMDSM_TEST_PROGRAM") or shutil.which("vmdsm")
    if not p or not os.access(p, os.X_OK):
        pytest.skip("no vmdsm program: run through ctest, which sets VMDSM_TEST_PROGRAM")
    return p


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="session")
def sphere(data_dir):
    """A 64^3 float32 sphere, radius 20 voxels, value 0 on the surface (positive inside)."""
    return vmdsm.gen("sphere", data_dir / "sphere.vmdsm", dims=SPHERE_DIMS, type="float32",
                     radius=SPHERE_RADIUS, threads=2)


@pytest.fixture(scope="session")
def sphere8(data_dir):
    """A 64^3 uint8 sphere with the generator's defaults (surface value 128)."""
    return vmdsm.gen("sphere", data_dir / "sphere8.vmdsm", dims=SPHERE_DIMS, threads=2)


def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, **kw)
    assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r
