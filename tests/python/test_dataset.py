"""vmdsm.open/info, vmdsm.gen and vmdsm.brick against the vmdsm program and the header."""

import json
import subprocess

import numpy as np
import pytest

import vmdsm
from conftest import run


def test_info_is_the_header(sphere8, program):
    info = sphere8.info()
    assert info["dims"] == (64, 64, 64)
    assert sphere8.dims == (64, 64, 64)
    assert sphere8.voxel_type == "uint8" and sphere8.dtype == np.uint8
    assert sphere8.brick_levels == (4, 4, 2) and sphere8.brick_edge == 32
    assert sphere8.bricks == (2, 2, 2) and sphere8.num_bricks == 8
    assert sphere8.padded_dims == (64, 64, 64)
    assert sphere8.timesteps == 1 and sphere8.timestep is None
    assert sphere8.provenance["kind"] == "sphere"
    # The same header `vmdsm info --json` prints.
    r = run([program, "info", "--json", sphere8.path])
    assert json.loads(r.stdout) == sphere8.header
    lo, hi = sphere8.value_range
    assert [lo, hi] == sphere8.header["value_range"]
    assert vmdsm.info(sphere8.path)["value_range"] == sphere8.value_range
    info["dims"] = None  # a copy
    assert sphere8.dims == (64, 64, 64)


def test_voxel_values_are_the_formula(sphere):
    # float32 sphere: value = 20 - distance to the centre (31.5, 31.5, 31.5).
    assert sphere.voxel(31, 31, 31) == pytest.approx(20 - np.sqrt(3 * 0.25), abs=1e-5)
    assert sphere.voxel(0, 31, 31) == pytest.approx(20 - np.sqrt(31.5 ** 2 + 0.5), abs=1e-4)
    assert sphere.voxel_type == "float32"


def test_gen_writes_the_bytes_vmdsm_gen_writes(program, tmp_path):
    py = vmdsm.gen("rm", tmp_path / "py.vmdsm", dims=(48, 40, 32), timestep=90, seed=7,
                   brick_levels=(4, 4, 1), threads=2)
    run([program, "gen", "rm", "--dims", "48", "40", "32", "--timestep", "90", "--seed", "7",
         "--brick-levels", "4", "4", "1", "-o", str(tmp_path / "cli.vmdsm"), "--quiet"])
    assert (tmp_path / "py.vmdsm").read_bytes() == (tmp_path / "cli.vmdsm").read_bytes()
    assert py.timestep == 90 and py.brick_edge == 16 and py.dims == (48, 40, 32)


def test_gen_kinds(tmp_path):
    for kind in ("torus", "ml"):
        d = vmdsm.gen(kind, tmp_path / f"{kind}.vmdsm", dims=24)
        assert d.dims == (24, 24, 24)
    assert vmdsm.open(tmp_path / "ml.vmdsm").voxel_type == "float32"


def test_brick_raw_matches_vmdsm_brick(program, tmp_path):
    rng = np.random.default_rng(3)
    vol = rng.integers(0, 4000, size=(20, 24, 40), dtype=np.int16)  # z, y, x
    raw = tmp_path / "v.raw"
    vol.tofile(raw)
    d = vmdsm.brick(raw, tmp_path / "py.vmdsm", dims=(40, 24, 20), type="int16",
                    spacing=(1, 1, 2.5), memory="256M", threads=2)
    run([program, "brick", str(raw), "--dims", "40", "24", "20", "--type", "int16", "--spacing",
         "1", "1", "2.5", "-o", str(tmp_path / "cli.vmdsm"), "--quiet"])
    cli = vmdsm.open(tmp_path / "cli.vmdsm")
    assert d.dims == (40, 24, 20) and d.voxel_type == "int16" and d.spacing == (1.0, 1.0, 2.5)
    assert d.value_range == (float(vol.min()), float(vol.max()))
    assert d.value_range == cli.value_range
    # The same voxels (the headers differ in their provenance: command and time).
    a, b = (tmp_path / "py.vmdsm").read_bytes(), (tmp_path / "cli.vmdsm").read_bytes()
    off = d.header["data_offset"]
    assert a[off:] == b[off:]
    assert d.voxel(5, 6, 7) == vol[7, 6, 5]
    assert "vmdsm.brick(" in d.provenance["command"]
    assert d.report["threads"] == 2 and d.report["seconds"] >= 0


def test_dataset_lifetime(sphere8):
    d = vmdsm.open(sphere8.path)
    with d:
        assert not d.closed
        d.render(image={"width": 8, "height": 8})
    assert d.closed
    with pytest.raises(vmdsm.Error, match="closed"):
        d.render(image={"width": 8, "height": 8})
    assert "closed" in repr(d)


def test_the_module_from_a_fresh_interpreter(sphere8):
    """Import, render and exit in a child process: nothing is left that hangs or crashes at
    interpreter shutdown (the render threads, the exception classes)."""
    import sys
    code = ("import vmdsm; d = vmdsm.open(%r); f = d.render(threads=2, image={'width': 16, "
            "'height': 16}); print(int(f.mask.sum()))" % sphere8.path)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout) > 0


def test_read_voxels(sphere, program, tmp_path):
    whole = sphere.read()
    assert whole.shape == (64, 64, 64) and whole.dtype == np.float32
    z, y, x = np.mgrid[0:64, 0:64, 0:64]
    expected = 20 - np.sqrt((x - 31.5) ** 2 + (y - 31.5) ** 2 + (z - 31.5) ** 2)
    np.testing.assert_allclose(whole, expected, atol=1e-4)
    plane = sphere.read(z=10)
    assert plane.shape == (64, 64) and np.array_equal(plane, whole[10])
    box = sphere.read(x=slice(3, 40), y=slice(-10, None), z=5)
    assert np.array_equal(box, whole[5, 54:, 3:40])
    assert sphere.read(x=1, y=2, z=3) == pytest.approx(sphere.voxel(1, 2, 3))
    # A raw volume comes back as it went in (int16, padded bricks cut off).
    vol = np.arange(30 * 20 * 10, dtype=np.int16).reshape(10, 20, 30)
    vol.tofile(tmp_path / "r.raw")
    d = vmdsm.brick(tmp_path / "r.raw", tmp_path / "r.vmdsm", dims=(30, 20, 10), type="int16")
    assert np.array_equal(d.read(), vol)
    with pytest.raises(ValueError, match="x: 64 is outside"):
        sphere.read(x=64)
    with pytest.raises(ValueError, match="step 1"):
        sphere.read(y=slice(0, 10, 2))
    with pytest.raises(ValueError, match="selects no voxel"):
        sphere.read(z=slice(10, 5))
    with pytest.raises(ValueError, match="x: \\[0, 65\\)"):
        sphere._native.read(0, 65, 0, 1, 0, 1)  # the extension checks too


def test_brick_array_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    for dtype in (np.uint8, np.int16, np.uint16, np.float32):
        vol = (rng.random((9, 17, 33)) * 200).astype(dtype)
        d = vmdsm.brick_array(vol, tmp_path / f"{np.dtype(dtype).name}.vmdsm", spacing=(1, 2, 3))
        assert d.voxel_type == np.dtype(dtype).name and d.dims == (33, 17, 9)
        assert np.array_equal(d.read(), vol) and d.spacing == (1.0, 2.0, 3.0)
    # Big-endian and non-contiguous input, converted types.
    be = np.arange(8 * 8 * 8, dtype=">u2").reshape(8, 8, 8)
    assert np.array_equal(vmdsm.brick_array(be, tmp_path / "be.vmdsm").read(), be)
    t = np.arange(6 * 7 * 8, dtype=np.float64).reshape(8, 7, 6).transpose(2, 1, 0)
    d = vmdsm.brick_array(t, tmp_path / "t.vmdsm")
    assert d.voxel_type == "float32" and np.array_equal(d.read(), t.astype(np.float32))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".vmdsm-array-")]


def test_brick_array_wrong_dtypes_and_shapes(tmp_path):
    out = tmp_path / "a.vmdsm"
    with pytest.raises(TypeError, match="array: dtype complex128"):
        vmdsm.brick_array(np.zeros((4, 4, 4), complex), out)
    with pytest.raises(TypeError, match="array: dtype bool"):
        vmdsm.brick_array(np.zeros((4, 4, 4), bool), out)
    with pytest.raises(TypeError, match="array: dtype int64"):
        vmdsm.brick_array(np.zeros((4, 4, 4), np.int64), out)
    with pytest.raises(TypeError, match="array: dtype object"):
        vmdsm.brick_array(np.zeros((4, 4, 4), object), out)
    with pytest.raises(ValueError, match="3 dimensions"):
        vmdsm.brick_array(np.zeros((4, 4), np.uint8), out)
    with pytest.raises(ValueError, match="no voxel"):
        vmdsm.brick_array(np.zeros((0, 4, 4), np.uint8), out)
    with pytest.raises(TypeError, match="numpy.ndarray"):
        vmdsm.brick_array([[[1]]], out)
    with pytest.raises(vmdsm.Error, match="NaN"):
        vmdsm.brick_array(np.full((4, 4, 4), np.nan, np.float32), out)
    assert not out.exists()
    assert vmdsm.brick_array(np.full((4, 4, 4), np.nan, np.float32), out, nan_to=0).value_range \
        == (0.0, 0.0)
