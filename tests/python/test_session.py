"""vmdsm.session(): a session replayed over a local cluster (the vmdsm program as a subprocess,
docs/python.md) and its per-frame statistics as a table."""

import os

import numpy as np
import pytest

import vmdsm


@pytest.fixture(autouse=True)
def this_build(program):
    vmdsm.set_program(program)
    yield
    vmdsm.set_program(None)


FRAMES = [
    {"camera": {"eye": [120, -80, 90], "target": [31.5, 31.5, 31.5]}, "isovalue": 128},
    {"camera": {"eye": [-80, 120, 90], "target": [31.5, 31.5, 31.5]}, "isovalue": 140},
    {"isovalue": 110},
]


def test_one_process(sphere8):
    r = vmdsm.session(sphere8, session=FRAMES, width=48, height=40, threads=2)
    assert len(r) == 3 and r.summary["frames"] == 3 and r.summary["processes"] == 1
    assert [f["frame"] for f in r.frames] == [0, 1, 2]
    assert [f["isovalue"] for f in r.frames] == [128, 140, 110]
    assert all(isinstance(f["tiles"], int) and f["tiles"] == 3 * 3 for f in r.frames)
    assert r.columns[:3] == ["frame", "rep", "seconds"]
    assert r.frames[0]["hit_rate"] == 1.0


def test_a_cluster_of_three_with_the_page_dsm(sphere8):
    r = vmdsm.session(sphere8, nodes=3, session=FRAMES, dsm="page", width=32, height=32,
                      repeat=2, timeout=120)
    assert r.summary["processes"] == 3 and r.summary["dsm"].startswith("page")
    assert len(r) == 6  # 3 frames, each twice
    assert {f["workers"] for f in r.frames} == {2}
    # The first frame's workers fetch each other's bricks; the repeat finds them cached.
    assert r.frames[0]["fetches"] > 0 and r.frames[1]["fetches"] == 0
    table = r.to_numpy()
    assert table.dtype["fetched_bytes"] == np.int64 and table.dtype["hit_rate"] == np.float64
    assert np.array_equal(table["rep"], [0, 1, 0, 1, 0, 1])
    assert np.array_equal(r["isovalue"], table["isovalue"])


def test_procedural_volume_and_frames_written(tmp_path):
    r = vmdsm.session(gen="rm", dims=48, timestep=0, session="builtin:fig9", max_frames=2,
                      width=24, height=24, frames_dir=tmp_path / "frames",
                      output=tmp_path / "last.png")
    assert len(r) == 2 and r.summary["volume"].startswith("procedural rm")
    assert {f["timestep"] for f in r.frames} <= set(range(0, vmdsm.MAX_TIMESTEP + 1))
    assert (tmp_path / "last.png").exists() and os.listdir(tmp_path / "frames")


def test_to_pandas():
    pandas = pytest.importorskip("pandas", reason="pandas is optional (python3-pandas)")
    r = vmdsm.session(gen="sphere", dims=32, session="builtin:fig9", max_frames=2, width=16,
                      height=16)
    df = r.to_pandas()
    assert list(df.columns) == r.columns and len(df) == 2
    assert isinstance(df, pandas.DataFrame)


def test_errors(sphere8, tmp_path):
    with pytest.raises(ValueError, match="exactly one"):
        vmdsm.session()
    with pytest.raises(ValueError, match="exactly one"):
        vmdsm.session(sphere8, gen="rm")
    with pytest.raises(ValueError, match="dsm"):
        vmdsm.session(sphere8, dsm="magic")
    with pytest.raises(ValueError, match="nodes"):
        vmdsm.session(sphere8, nodes=0)
    with pytest.raises(TypeError, match="session"):
        vmdsm.session(sphere8, session=42)
    with pytest.raises(TypeError, match="args"):
        vmdsm.session(sphere8, args="--bogus")
    # The program's own errors come back as vmdsm.Error with its message.
    with pytest.raises(vmdsm.Error, match="missing.vmdsm"):
        vmdsm.session(tmp_path / "missing.vmdsm", max_frames=1)
    with pytest.raises(vmdsm.Error, match="isovalue"):
        vmdsm.session(sphere8, session=[dict(FRAMES[0], isovalue="high")])
    with pytest.raises(vmdsm.Error, match="bogus"):
        vmdsm.session(sphere8, max_frames=1, args=["--bogus"])
    with pytest.raises(ValueError, match="not an executable"):
        vmdsm.set_program(tmp_path)


def test_program_is_found_next_to_the_module(program):
    vmdsm.set_program(None)
    # In the build tree the program sits two levels above the package (build/release/vmdsm).
    assert os.path.samefile(vmdsm.program(), program)


def _processes_naming(marker):
    n = 0
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    n += marker.encode() in f.read()
            except OSError:
                pass
    return n


def test_timeout_stops_the_whole_cluster(tmp_path):
    """A run that outlives `timeout` ends in vmdsm.Error, and no rank is left behind."""
    import time
    marker = str(tmp_path / "timeout-marker-frames")
    t0 = time.monotonic()
    with pytest.raises(vmdsm.Error, match="timed out"):
        vmdsm.session(gen="rm", dims=160, nodes=3, session="builtin:fig9", repeat=50,
                      width=256, height=256, frames_dir=marker, timeout=3)
    assert time.monotonic() - t0 < 30
    deadline = time.monotonic() + 10
    while _processes_naming(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_naming(marker) == 0
    # One process: the module's own timeout stops it.
    with pytest.raises(vmdsm.Error, match="no result within 2 s"):
        vmdsm.session(gen="rm", dims=160, session="builtin:fig9", repeat=50, width=256,
                      height=256, frames_dir=marker, timeout=2)
    deadline = time.monotonic() + 10
    while _processes_naming(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_naming(marker) == 0
