"""Bad input: library errors are vmdsm.Error with the library's message; wrong types and values
are TypeError/ValueError naming the argument; nothing crashes the interpreter."""

import numpy as np
import pytest

import vmdsm

SMALL = {"image": {"width": 16, "height": 16}}


def test_error_classes():
    assert issubclass(vmdsm.Error, RuntimeError)
    assert issubclass(vmdsm.InvalidArgument, vmdsm.Error)
    assert issubclass(vmdsm.InvalidArgument, ValueError)


def test_bad_paths(tmp_path):
    with pytest.raises(vmdsm.Error, match="nope.vmdsm") as e:
        vmdsm.open(tmp_path / "nope.vmdsm")
    assert e.value.code  # the ErrorCode's name
    with pytest.raises(vmdsm.Error):
        vmdsm.open(tmp_path)  # a directory
    scan = tmp_path / "scan.raw"
    scan.write_bytes(b"\x01" * 4096)
    with pytest.raises(vmdsm.Error, match="run vmdsm brick first"):
        vmdsm.open(scan)
    with pytest.raises(TypeError, match="path"):
        vmdsm.open(42)
    with pytest.raises(ValueError, match="path"):
        vmdsm.open("")
    with pytest.raises(ValueError, match="NUL"):
        vmdsm.open("a\0b")
    with pytest.raises(vmdsm.Error, match="cannot open scene file"):
        vmdsm.render(tmp_path / "missing.json")
    with pytest.raises(vmdsm.Error, match="missing.vmdsm"):
        vmdsm.render({"dataset": str(tmp_path / "missing.vmdsm"), **SMALL})


def test_truncated_dataset(sphere8, tmp_path):
    data = open(sphere8.path, "rb").read()
    bad = tmp_path / "cut.vmdsm"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(vmdsm.Error):
        vmdsm.open(bad)


def test_unknown_and_mistyped_scene_fields(sphere8):
    with pytest.raises(vmdsm.InvalidArgument, match="fvoy"):
        sphere8.render(camera={"fvoy": 30})
    with pytest.raises(ValueError, match="colour"):  # a keyword is a top-level field
        sphere8.render(colour=[1, 0, 0])
    with pytest.raises(ValueError, match="camera.fovy: .*number"):
        sphere8.render(camera={"fovy": "wide"})
    with pytest.raises(ValueError, match="mode"):
        sphere8.render(mode="volume")
    with pytest.raises(ValueError, match="isovalue: 1000 is outside the data range"):
        sphere8.render(isovalue=1000, **SMALL)
    with pytest.raises(ValueError, match="isovalue"):
        sphere8.render(isovalue="high")
    with pytest.raises(ValueError, match="effects"):
        sphere8.render(effects=["bloom"])
    with pytest.raises(ValueError, match="camera"):  # eye == target: degenerate
        sphere8.render(camera={"eye": [1, 1, 1], "target": [1, 1, 1]}, **SMALL)
    with pytest.raises(TypeError, match="scene"):
        vmdsm.render([1, 2, 3], dataset=sphere8)
    with pytest.raises(TypeError, match="camera.eye\\[1\\]"):
        sphere8.render(camera={"eye": [1, {2}, 3]})
    with pytest.raises(TypeError, match="keys must be str"):
        sphere8.render({1: 2})
    with pytest.raises(ValueError, match="64 bits"):
        sphere8.render(isovalue=2 ** 70)
    loop = []
    loop.append(loop)
    with pytest.raises(ValueError, match="nested"):
        sphere8.render(lights=loop)


def test_numpy_values_are_numbers(sphere8):
    f = sphere8.render(isovalue=np.float32(150), camera={"eye": np.array([200.0, -100, 90])},
                       image={"width": np.int64(16), "height": 16})
    assert f.width == 16 and f.mask.any()


def test_negative_and_huge_sizes(sphere8, tmp_path):
    with pytest.raises(ValueError, match="image.width"):
        sphere8.render(image={"width": -5, "height": 16})
    with pytest.raises(ValueError, match="image.height"):
        sphere8.render(image={"width": 16, "height": 0})
    with pytest.raises(ValueError, match="image"):  # refused before anything is allocated
        sphere8.render(image={"width": 65536, "height": 65536})
    with pytest.raises(ValueError, match="threads"):
        sphere8.render(threads=-1, **SMALL)
    with pytest.raises(ValueError, match="threads"):
        sphere8.render(threads=0, **SMALL)
    with pytest.raises(TypeError, match="threads"):
        sphere8.render(threads="2", **SMALL)
    with pytest.raises(TypeError, match="threads"):
        sphere8.render(threads=1.5, **SMALL)
    with pytest.raises(ValueError, match="dims"):
        vmdsm.gen("sphere", tmp_path / "x.vmdsm", dims=-1)
    with pytest.raises(ValueError, match="dims"):
        vmdsm.gen("sphere", tmp_path / "x.vmdsm", dims=(64, 64))
    with pytest.raises(ValueError, match="dims\\[2\\]"):
        vmdsm.gen("sphere", tmp_path / "x.vmdsm", dims=(8, 8, 0))
    with pytest.raises(TypeError, match="dims"):
        vmdsm.gen("sphere", tmp_path / "x.vmdsm", dims="big")
    with pytest.raises(ValueError, match="x: 64 is outside"):
        sphere8.voxel(64, 0, 0)
    with pytest.raises(ValueError, match="z: -1"):
        sphere8.voxel(0, 0, -1)
    assert not (tmp_path / "x.vmdsm").exists()


def test_gen_bad_values(tmp_path):
    out = tmp_path / "g.vmdsm"
    with pytest.raises(ValueError, match="kind: unknown kind 'cube'"):
        vmdsm.gen("cube", out, dims=8)
    with pytest.raises(ValueError, match="timestep: 300"):
        vmdsm.gen("rm", out, dims=8, timestep=300)
    with pytest.raises(ValueError, match="seed"):
        vmdsm.gen("rm", out, dims=8, seed=-3)
    with pytest.raises(ValueError, match="type: unknown voxel type 'int64'"):
        vmdsm.gen("rm", out, dims=8, type="int64")
    with pytest.raises(ValueError, match="brick_levels"):
        vmdsm.gen("rm", out, dims=8, brick_levels=(4, 4, 100))
    with pytest.raises(ValueError, match="sphere and torus only"):
        vmdsm.gen("rm", out, dims=8, radius=3)
    with pytest.raises(ValueError, match="radius"):
        vmdsm.gen("sphere", out, dims=8, radius=float("nan"))
    with pytest.raises(ValueError, match="output"):
        vmdsm.gen("rm", dims=8)
    with pytest.raises(vmdsm.InvalidArgument, match="exceeds the limit"):
        vmdsm.gen("rm", out, dims=10 ** 6)
    with pytest.raises(vmdsm.InvalidArgument, match="exceeds the limit"):
        vmdsm.gen("rm", out, dims=(2 ** 40, 1, 1))
    with pytest.raises(vmdsm.Error, match="no-such-dir"):
        vmdsm.gen("rm", tmp_path / "no-such-dir" / "g.vmdsm", dims=8)
    assert not out.exists()


def test_brick_bad_values(tmp_path):
    raw = tmp_path / "v.raw"
    raw.write_bytes(bytes(1000))
    out = tmp_path / "b.vmdsm"
    with pytest.raises(ValueError, match="raw input needs dims"):
        vmdsm.brick(raw, out, format="raw")
    with pytest.raises(vmdsm.Error, match="v.raw"):  # 1000 bytes are not 20^3
        vmdsm.brick(raw, out, dims=(20, 20, 20), type="uint8")
    with pytest.raises(ValueError, match="format"):
        vmdsm.brick(raw, out, format="png")
    with pytest.raises(ValueError, match="endian"):
        vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", endian="middle")
    with pytest.raises(vmdsm.InvalidArgument, match="lots"):
        vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", memory="lots")
    with pytest.raises(ValueError, match="memory"):
        vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", memory=-1)
    with pytest.raises(ValueError, match="skip"):
        vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", skip=-4)
    with pytest.raises(ValueError, match="spacing"):
        vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", spacing=(1, 0, 1))
    with pytest.raises(vmdsm.Error, match="missing.nrrd"):
        vmdsm.brick(tmp_path / "missing.nrrd", out)
    with pytest.raises(ValueError, match="overwrite the input"):
        vmdsm.brick(raw, raw, dims=(10, 10, 10), type="uint8")
    assert not out.exists()
    # memory in bytes; the interpreter's own resident memory counts against it.
    d = vmdsm.brick(raw, out, dims=(10, 10, 10), type="uint8", memory=512 << 20)
    assert d.dims == (10, 10, 10)


def test_direct_extension_calls_are_safe(sphere8):
    """The extension's own checks, without the Python layer's."""
    from vmdsm import _vmdsm
    with pytest.raises(TypeError):
        _vmdsm.render("not a dict", None, 0)
    with pytest.raises(ValueError, match="threads"):
        _vmdsm.render({}, sphere8._native, -3)
    with pytest.raises(ValueError, match="dataset: missing"):
        _vmdsm.render({}, None, 0)
    with pytest.raises(ValueError, match="dims"):
        _vmdsm.gen("rm", "/tmp/never.vmdsm", [1, -2, 3], None, 0, 1, None, 0, None, None, None,
                   None)
    with pytest.raises(TypeError):
        _vmdsm.gen("rm", "/tmp/never.vmdsm", "abc", None, 0, 1, None, 0, None, None, None, None)
