"""vmdsm.render(): the image of a sphere against the analytic disc, depth and normals against the
analytic sphere, bit-identity with `vmdsm render`'s PNG, the GIL released while rendering."""

import json
import sys
import threading
import time

import numpy as np
import pytest

import vmdsm
from conftest import SPHERE_DIMS, SPHERE_RADIUS, run

CENTRE = (SPHERE_DIMS - 1) / 2.0
EYE_DISTANCE = 100.0
VIEW = 64.0  # world units across the orthographic view
SIZE = 128   # pixels


def top_view(**extra):
    """Looking straight down -z at the sphere's centre, orthographic, VIEW world units across."""
    scene = {
        "isovalue": 0.0,
        "camera": {"projection": "orthographic", "eye": [CENTRE, CENTRE, CENTRE + EYE_DISTANCE],
                   "target": [CENTRE, CENTRE, CENTRE], "up": [0, 1, 0], "height": VIEW},
        "image": {"width": SIZE, "height": SIZE},
    }
    scene.update(extra)
    return scene


def pixel_radius():
    """Each pixel centre's distance from the view's centre, in world units."""
    c = (np.arange(SIZE) + 0.5) / SIZE * VIEW - VIEW / 2
    return np.hypot(c[None, :], c[:, None])


def test_mask_is_the_analytic_disc(sphere):
    f = vmdsm.render(top_view(), dataset=sphere, threads=2)
    assert f.rgb.shape == (SIZE, SIZE, 3) and f.rgb.dtype == np.uint8
    assert f.mask.shape == (SIZE, SIZE) and f.mask.dtype == np.bool_
    rho = pixel_radius()
    # Trilinear interpolation of the sampled distance moves the surface by far less than 0.1
    # voxel at this radius; pixels closer than that to the rim may go either way.
    inside, outside = rho < SPHERE_RADIUS - 0.1, rho > SPHERE_RADIUS + 0.1
    assert f.mask[inside].all(), f"{(~f.mask[inside]).sum()} pixels inside the disc missed"
    assert not f.mask[outside].any(), f"{f.mask[outside].sum()} pixels outside the disc hit"
    assert inside.sum() > 0.7 * np.pi * (SPHERE_RADIUS * SIZE / VIEW) ** 2
    assert (f.surface[f.mask] == 0).all() and (f.surface[~f.mask] == -1).all()


def test_depth_and_normals_are_the_analytic_sphere(sphere):
    f = vmdsm.render(top_view(), dataset=sphere, threads=2)
    assert f.depth.dtype == np.float32 and f.normals.dtype == np.float32
    assert f.normals.shape == (SIZE, SIZE, 3)
    rho = pixel_radius()
    well = rho < SPHERE_RADIUS - 2  # away from the rim, where depth is steep
    cap = np.sqrt(SPHERE_RADIUS ** 2 - rho[well] ** 2)
    np.testing.assert_allclose(f.depth[well], EYE_DISTANCE - cap, atol=0.05)
    assert (f.depth[~f.mask] == 0).all() and (f.normals[~f.mask] == 0).all()
    n = f.normals[well]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-4)
    # The outward normal at the top of the sphere points at the viewer (+z) by cap/R.
    np.testing.assert_allclose(n[:, 2], cap / SPHERE_RADIUS, atol=0.02)


def test_rgb_equals_vmdsm_render_png_bit_for_bit(sphere8, program, tmp_path):
    PIL = pytest.importorskip("PIL.Image", reason="python3-pil reads the PNG")
    scene = {"dataset": sphere8.path, "isovalue": 150, "effects": ["phong", "shadows"],
             "lights": [{"type": "directional", "direction": [-0.3, 0.5, -1]}],
             "image": {"width": 96, "height": 80}}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    run([program, "render", str(tmp_path / "scene.json"), "-o", str(tmp_path / "out.png"),
         "--threads", "2"])
    png = np.asarray(PIL.open(tmp_path / "out.png").convert("RGB"))
    f = vmdsm.render(scene, threads=1)  # the image does not depend on the thread count
    assert f.rgb.shape == png.shape
    assert np.array_equal(f.rgb, png), f"{(f.rgb != png).any(axis=2).sum()} pixels differ"
    assert f.counters["shadow_rays"] > 0


def test_defaults_are_vmdsm_renders(sphere8, program, tmp_path):
    """No scene at all: the camera framing the data and Otsu's isovalue, as `vmdsm render DS`."""
    PIL = pytest.importorskip("PIL.Image", reason="python3-pil reads the PNG")
    run([program, "render", sphere8.path, "-o", str(tmp_path / "d.png"), "--width", "64",
         "--height", "64"])
    png = np.asarray(PIL.open(tmp_path / "d.png").convert("RGB"))
    f = sphere8.render(image={"width": 64, "height": 64})
    assert np.array_equal(f.rgb, png)
    assert f.scene["surfaces"][0]["isovalue"] == pytest.approx(sphere8.default_isovalue())
    assert f.mask.any()
    # The resolved scene renders the same frame again.
    again = vmdsm.render(f.scene)
    assert np.array_equal(again.rgb, f.rgb)


def test_mip_and_view_modes(sphere):
    mip = vmdsm.render(top_view(mode="mip"), dataset=sphere)
    rho = pixel_radius()
    # The maximum along a vertical ray through the sphere is its value at the closest approach
    # to the centre: R - rho. Trilinear interpolation rounds off the distance field's cone
    # (below it, by 0.5 at the apex, 0.05 four voxels away), so the centre is left out.
    well = (rho > 4) & (rho < SPHERE_RADIUS - 1)
    np.testing.assert_allclose(mip.value[well], SPHERE_RADIUS - rho[well], atol=0.06)
    assert mip.mask[rho < CENTRE - 1].all()  # every ray through the volume meets it
    # Brighter towards the centre.
    centre = mip.rgb[SIZE // 2, SIZE // 2].astype(int).sum()
    assert centre > mip.rgb[SIZE // 2, SIZE // 2 + 30].astype(int).sum()
    normal = vmdsm.render(top_view(view="normal"), dataset=sphere)
    assert not np.array_equal(normal.rgb, vmdsm.render(top_view(), dataset=sphere).rgb)


def test_effects_and_multiple_surfaces(sphere):
    plain = vmdsm.render(top_view(), dataset=sphere)
    shadowed = vmdsm.render(top_view(effects={"shadows": True, "phong": True, "depth_cue": False},
                                     lights=[{"type": "directional", "direction": [1, 0, -0.2]}]),
                            dataset=sphere)
    assert plain.counters["shadow_rays"] == 0 and shadowed.counters["shadow_rays"] > 0
    two = vmdsm.render(top_view(), dataset=sphere, isovalue=[10.0, 0.0])
    # The inner sphere (value 10: radius 10) is hidden inside the outer one from outside...
    assert (two.surface[two.mask] == 1).sum() > 0
    # ... the first crossing along the ray wins: value 0 is met first, so surface 1 everywhere.
    assert (two.surface[two.mask] == 1).all()
    inner = vmdsm.render(top_view(), dataset=sphere, isovalue=10.0)
    assert inner.mask.sum() < plain.mask.sum()


def test_gil_released_while_rendering(sphere):
    """With a long switch interval the GIL changes hands only when released: the main thread
    runs during the render only if the render let go of it."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(5.0)
    try:
        result = {}
        scene = top_view(image={"width": 384, "height": 384}, effects=["shadows", "phong"],
                         lights=[{"type": "directional", "direction": [1, 0.3, -0.5]}],
                         method="reference")
        t = threading.Thread(target=lambda: result.update(f=vmdsm.render(scene, dataset=sphere,
                                                                         threads=1)))
        ticks = 0
        t.start()
        while t.is_alive():
            ticks += 1
            time.sleep(0.001)
        t.join()
    finally:
        sys.setswitchinterval(old)
    assert result["f"].seconds > 0.02, "the frame was too quick to tell"
    assert ticks >= 5, f"the main thread ran {ticks} times in a {result['f'].seconds:.3f} s render"


def test_threads_do_not_change_the_image(sphere):
    a = vmdsm.render(top_view(effects=["phong"]), dataset=sphere, threads=1)
    b = vmdsm.render(top_view(effects=["phong"]), dataset=sphere, threads=3)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
    assert a.threads == 1 and b.threads == 3


def test_scene_file_and_dataset_path(sphere, tmp_path):
    scene = top_view(dataset="sphere.vmdsm")
    d = tmp_path / "scenes"
    d.mkdir()
    (d / "s.json").write_text(json.dumps(scene))
    import shutil
    shutil.copy(sphere.path, d / "sphere.vmdsm")
    from_file = vmdsm.render(d / "s.json")  # the dataset is relative to the scene file
    from_path = vmdsm.render(top_view(), dataset=sphere.path)
    assert np.array_equal(from_file.rgb, from_path.rgb)


def test_transfer_function_colours_the_mip(sphere):
    """A constant colour at half opacity over the background, on every pixel that meets the
    volume; a grayscale map equals the plain MIP; a bad map is InvalidArgument, named."""
    plain = vmdsm.render(top_view(mode="mip"), dataset=sphere)
    gray = vmdsm.render(top_view(mode="mip", transfer_function={"colormap": "grayscale"}),
                        dataset=sphere)
    assert np.array_equal(plain.rgb, gray.rgb)
    tf = {"points": [[0, 0.8, 0.4, 0.0, 0.5], [1, 0.8, 0.4, 0.0, 0.5]]}
    f = vmdsm.render(top_view(mode="mip", transfer_function=tf, background=[0.2, 0.0, 0.4]),
                     dataset=sphere)
    hit = f.mask
    assert hit.sum() > 100
    want = np.array([0.5, 0.2, 0.2], dtype=np.float32)  # 0.5 * colour + 0.5 * background
    assert np.allclose(f.rgb_float[hit], want, atol=1e-6)
    with pytest.raises(vmdsm.InvalidArgument, match="transfer_function.colormap"):
        vmdsm.render(top_view(mode="mip", transfer_function={"colormap": "nope"}), dataset=sphere)


def test_concurrent_renders_of_one_dataset(sphere):
    """Several Python threads render the same Dataset at once (each call its own render
    threads and framebuffer; the mapping is shared read-only): each gets the serial image."""
    scenes = [top_view(isovalue=float(v)) for v in (0, 5, 10, 15)]
    serial = [vmdsm.render(s, dataset=sphere, threads=1).rgb for s in scenes]
    results = [None] * len(scenes)

    def work(i):
        results[i] = vmdsm.render(scenes[i], dataset=sphere, threads=1).rgb

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(scenes))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, (a, b) in enumerate(zip(serial, results)):
        assert b is not None and np.array_equal(a, b), f"scene {i} differs"
    assert not np.array_equal(serial[0], serial[3])


def test_close_while_another_thread_renders(sphere):
    """close() during a render on another thread: the render finishes on the mapping it holds;
    later uses raise vmdsm.Error."""
    d = vmdsm.open(sphere.path)
    scene = top_view(image={"width": 256, "height": 256}, method="reference")
    out = {}
    t = threading.Thread(target=lambda: out.update(f=d.render(scene, threads=1)))
    t.start()
    time.sleep(0.01)
    d.close()
    t.join()
    assert np.array_equal(out["f"].rgb, vmdsm.render(scene, dataset=sphere, threads=2).rgb)
    with pytest.raises(vmdsm.Error, match="closed"):
        d.render(scene)


def test_save_writes_what_vmdsm_render_writes(sphere8, program, tmp_path):
    scene = {"dataset": sphere8.path, "isovalue": 140, "effects": ["phong"],
             "image": {"width": 40, "height": 30}}
    (tmp_path / "s.json").write_text(json.dumps(scene))
    run([program, "render", str(tmp_path / "s.json"), "-o", str(tmp_path / "cli.png"), "--exr"])
    f = vmdsm.render(scene)
    f.save(tmp_path / "py.png")
    f.save(tmp_path / "py.exr", aux=True)
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    # EXR headers carry the time of writing (capDate): compare the channels.
    py, cli = vmdsm.read_image(tmp_path / "py.exr"), vmdsm.read_image(tmp_path / "cli.exr")
    assert set(py) == {"R", "G", "B", "Z", "N.X", "N.Y", "N.Z", "mask"} and list(cli) == list(py)
    for name in py:
        assert np.array_equal(py[name], cli[name]), name
    np.testing.assert_array_equal(py["Z"], f.depth)
    np.testing.assert_array_equal(py["mask"] == 1, f.mask)
    np.testing.assert_array_equal(np.stack([py["R"], py["G"], py["B"]], axis=2), f.rgb_float)
    png = vmdsm.read_image(tmp_path / "py.png")
    np.testing.assert_array_equal(np.round(png["R"] * 255).astype(np.uint8), f.rgb[:, :, 0])
    with pytest.raises(vmdsm.Error, match="missing.png"):
        vmdsm.read_image(tmp_path / "missing.png")
    assert f.rgb_float.dtype == np.float32 and f.rgb_float.shape == (30, 40, 3)
    np.testing.assert_array_equal(np.clip(np.floor(f.rgb_float * 255 + 0.5), 0, 255), f.rgb)
    with pytest.raises(ValueError, match="aux"):
        f.save(tmp_path / "x.png", aux=True)
    with pytest.raises(vmdsm.Error, match="no-dir"):
        f.save(tmp_path / "no-dir" / "x.png")
    from vmdsm import _vmdsm
    with pytest.raises(ValueError, match="depth"):
        _vmdsm.write_frame(str(tmp_path / "y.png"), f.rgb_float, f.depth[:5], f.normals,
                           f.surface, False)
