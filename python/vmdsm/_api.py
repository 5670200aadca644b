"""Datasets, bricking, generating and rendering: the Python face of the extension _vmdsm.

Everything heavy happens in C++ with the GIL released; this file checks arguments (naming them
in TypeError/ValueError) and shapes the results (docs/python.md).
"""

import builtins
import copy
import json
import os
import warnings

from . import _args
from . import _vmdsm

# The voxel types of a bricked dataset, and their NumPy spelling (the same names).
VOXEL_TYPES = ("uint8", "uint16", "int16", "float32")
GEN_KINDS = ("rm", "sphere", "torus", "marschner-lobb", "ml")
BRICK_FORMATS = ("auto", "raw", "nrrd", "mhd", "nifti", "vtk", "mrc", "tiff", "vti", "hdf5",
                 "dicom")


class Dataset:
    """A bricked dataset opened read-only: its header as attributes, and rendering.

    The file stays mapped until close() (or the end of a `with` block, or the object going
    away); a render running on another thread keeps it mapped until it is done.

    Attributes (from the header; info() has them all as a dict): path, dims (x, y, z),
    voxel_type ('uint8', 'uint16', 'int16' or 'float32'), spacing, value_range (min, max),
    brick_levels (n, m, o), brick_edge (voxels of a level-3 brick), bricks (per axis),
    num_bricks, padded_dims, timesteps (1: a file holds one timestep), timestep (the one a
    procedural rm volume was generated at, else None), provenance (dict).
    """

    def __init__(self, path):
        self._native = _vmdsm.Dataset.open(_args.path(path, "path"))
        self._info = self._native.info()
        self.report = None  # what vmdsm.brick() said, for a dataset it made

    @classmethod
    def _adopt(cls, path, report=None):
        d = cls(path)
        d.report = report
        return d

    def __getattr__(self, name):
        info = self.__dict__.get("_info")
        if info is not None and name in info and name != "header":
            return info[name]
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self._info))

    @property
    def dtype(self):
        """The voxel type as a NumPy dtype."""
        import numpy
        return numpy.dtype(self._info["voxel_type"])

    @property
    def header(self):
        """The raw JSON header, as `vmdsm info --json` prints it."""
        return self._info["header"]

    @property
    def closed(self):
        return self._native.closed

    def info(self):
        """A dict of everything the header says (a copy)."""
        return copy.deepcopy(self._info)

    def default_isovalue(self):
        """Otsu's threshold of the value histogram: the isovalue `vmdsm render` and the viewer
        start from when a scene gives none."""
        return self._native.default_isovalue()

    def voxel(self, x, y, z):
        """The value of voxel (x, y, z)."""
        return self._native.voxel(_args.integer(x, "x"), _args.integer(y, "y"),
                                  _args.integer(z, "z"))

    def read(self, x=None, y=None, z=None):
        """Voxels as a NumPy array of the voxel type, indexed [z, y, x] (the order of a raw
        file): each of x, y, z is None (all), a slice (step 1) or an int (that plane, the axis
        dropped). ds.read(z=32) is the slice z = 32 as a (y, x) image for imshow."""
        box, drop = [], []
        for axis, (name, sel) in enumerate((("x", x), ("y", y), ("z", z))):
            n = self._info["dims"][axis]
            if sel is None:
                box += [0, n]
            elif isinstance(sel, slice):
                lo, hi, step = sel.indices(n)
                if step != 1:
                    raise ValueError(f"{name}: only slices with step 1 are read")
                if hi <= lo:
                    raise ValueError(f"{name}: the slice {sel} selects no voxel of 0..{n - 1}")
                box += [lo, hi]
            else:
                i = _args.integer(sel, name)
                if i < -n or i >= n:
                    raise ValueError(f"{name}: {i} is outside 0..{n - 1}")
                i %= n
                box += [i, i + 1]
                drop.append(2 - axis)  # the array's axes are z, y, x
        a = self._native.read(*box)
        return a.squeeze(axis=tuple(drop)) if drop else a

    def render(self, scene=None, *, threads=None, **fields):
        """vmdsm.render(scene, dataset=self, ...): see there."""
        return render(scene, dataset=self, threads=threads, **fields)

    def close(self):
        self._native.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = "closed" if self.closed else "open"
        x, y, z = self._info["dims"]
        return (f"<vmdsm.Dataset {self._info['path']!r} {x}x{y}x{z} {self._info['voxel_type']} "
                f"values {self._info['value_range']}, {state}>")


def open(path):  # noqa: A001 (the module's verb, as in vmdsm.open("x.vmdsm"))
    """Opens a bricked dataset (made by vmdsm.brick, vmdsm.gen, `vmdsm brick`, `vmdsm gen`).

    Raises vmdsm.Error naming the file and the reason; a file that is a scan rather than a
    bricked dataset gets the hint "run vmdsm brick first".
    """
    return Dataset(path)


def info(path):
    """The info dict of a dataset file (as Dataset.info()), without keeping it open."""
    with Dataset(path) as d:
        return d.info()


class Frame:
    """One rendered frame: NumPy arrays, row 0 at the top of the image, and its statistics.

    rgb      (H, W, 3) uint8    the image (what `vmdsm render` writes as PNG, byte for byte)
    rgb_float (H, W, 3) float32 the same before 8-bit quantisation (display values, 0..1)
    depth    (H, W) float32     hit distance along the ray, world units; 0 on a miss
    normals  (H, W, 3) float32  outward unit surface normal; 0 on a miss
    mask     (H, W) bool        a surface was hit (MIP: the ray met the volume)
    surface  (H, W) int32       index of the surface hit, -1 on a miss
    value    (H, W) float32     isovalue of the surface hit, or the MIP maximum
    seconds, cpu_seconds        wall time of the frame, CPU time of the render threads
    threads, tiles              render threads used, tiles rendered
    counters                    the renderer's counters (dict: primary_rays, hits, ...)
    scene                       the scene as rendered (camera filled in, isovalues resolved):
                                vmdsm.render(frame.scene) renders the same frame again
    """

    __slots__ = ("rgb", "rgb_float", "depth", "normals", "mask", "surface", "value", "seconds", "cpu_seconds",
                 "threads", "tiles", "counters", "scene")

    def __init__(self, d):
        for k in self.__slots__:
            setattr(self, k, d[k])

    @property
    def width(self):
        return self.rgb.shape[1]

    def save(self, path, *, aux=False):
        """Writes the image as `vmdsm render -o path` does: PNG (8-bit RGB) or, for a name
        ending in .exr, OpenEXR float RGB; with aux=True (EXR only) also the Z (depth), N.X,
        N.Y, N.Z (normal) and mask channels of `vmdsm render --exr`."""
        p = _args.path(path, "path")
        if aux and not p.lower().endswith(".exr"):
            raise ValueError("aux: the depth, normal and mask channels need an .exr file")
        _vmdsm.write_frame(p, self.rgb_float, self.depth, self.normals, self.surface, bool(aux))

    @property
    def height(self):
        return self.rgb.shape[0]

    def __repr__(self):
        return (f"<vmdsm.Frame {self.width}x{self.height}, {int(self.mask.sum())} pixels hit, "
                f"{self.seconds * 1e3:.1f} ms on {self.threads} threads>")


def _load_scene(scene):
    """A scene argument as a fresh dict: a dict (copied), a scene file's path, or None."""
    if scene is None:
        return {}
    if isinstance(scene, dict):
        return dict(scene)
    if isinstance(scene, (str, bytes, os.PathLike)):
        p = _args.path(scene, "scene")
        try:
            with builtins.open(p, "rb") as f:  # open() here is vmdsm.open
                d = json.loads(f.read())
        except OSError as e:
            raise _vmdsm.Error(f"{p}: cannot open scene file: {e.strerror}") from None
        except ValueError as e:
            raise _vmdsm.InvalidArgument(f"{p}: not valid JSON: {e}") from None
        if not isinstance(d, dict):
            raise _vmdsm.InvalidArgument(f"{p}: scene: must be an object")
        # A relative dataset is relative to the scene file's directory, as for `vmdsm render`.
        ds = d.get("dataset")
        if isinstance(ds, str) and ds and not os.path.isabs(ds):
            d["dataset"] = os.path.normpath(os.path.join(os.path.dirname(p), ds))
        return d
    raise TypeError(f"scene: expected a dict, a scene file's path or None, got "
                    f"{_args.type_name(scene)}")


def render(scene=None, *, dataset=None, threads=None, **fields):
    """Renders one frame on this machine and returns a Frame of NumPy arrays.

    scene     a dict with the fields of a scene file (docs/renderer.md: "isovalue", "surfaces",
              "mode" ("isosurface", "mip" or "dvr"), "camera", "image", "lights", "effects",
              "phong", "depth_cue", "mip", "dvr", "transfer_function", "background", "method",
              "view", ...), a scene file's path, or
              None for the defaults (`vmdsm render DATASET`: the camera framing the data, a
              key and a fill light, Otsu's isovalue)
    dataset   a Dataset or a dataset file's path (else the scene's "dataset")
    threads   render threads (default: the cores, at most 8); the image does not depend on it
    **fields  scene fields given as keywords, replacing the scene's: isovalue=40,
              camera={"eye": [..], "target": [..]}, effects=["phong", "shadows"], mode="mip",
              image={"width": 256, "height": 256}. isovalue=[40, 90] is two surfaces.

    The GIL is released while the frame renders. A wrong scene field raises
    vmdsm.InvalidArgument (a ValueError) with the scene parser's message naming the field; a
    file that cannot be read raises vmdsm.Error. A MIP is coloured through
    transfer_function={"colormap": "viridis"} or {"points": [[x, r, g, b, opacity], ...]}
    over its value window ("mip": {"window": [lo, hi]}); direct volume rendering is not built.
    """
    s = _load_scene(scene)
    iso = fields.pop("isovalue", None)
    if iso is not None:
        if isinstance(iso, (list, tuple)):
            if not iso:
                raise ValueError("isovalue: an empty list")
            s.pop("isovalue", None)
            old = s.get("surfaces") if isinstance(s.get("surfaces"), list) else []
            surfaces = []
            for i, v in enumerate(iso):
                sf = {"isovalue": v}
                if i < len(old) and isinstance(old[i], dict) and "color" in old[i]:
                    sf["color"] = old[i]["color"]
                surfaces.append(sf)
            s["surfaces"] = surfaces
        else:
            s.pop("surfaces", None)
            s["isovalue"] = iso
    s.update(fields)
    native = None
    if dataset is not None:
        if isinstance(dataset, Dataset):
            native = dataset._native
        else:
            native = Dataset(_args.path(dataset, "dataset"))._native
    return Frame(_vmdsm.render(s, native, _args.threads(threads)))


def _levels(brick_levels):
    return None if brick_levels is None else _args.triple(brick_levels, "brick_levels",
                                                          _args.integer, lo=1, hi=64)


def gen(kind="rm", output=None, *, dims=256, type=None, timestep=_vmdsm.MAX_TIMESTEP, seed=1,
        brick_levels=None, threads=None, radius=None, minor_radius=None, scale=None,
        offset=None):
    """Generates a procedural volume into a bricked dataset (`vmdsm gen`) and opens it.

    kind          "rm" (the Richtmyer-Meshkov-like mixing layer; timestep 0..270, seed),
                  "sphere", "torus" (truncated signed distances: radius, minor_radius, scale,
                  offset) or "marschner-lobb" ("ml"); docs/generators.md
    output        the dataset file to write (written under a temporary name, then renamed)
    dims          an int n (n^3 voxels) or (x, y, z)
    type          "uint8" (default; float32 for marschner-lobb), "uint16", "int16", "float32"
    brick_levels  (n, m, o): level-1 edge n voxels, level-2 m, level-3 o (default 4, 4, 2)

    Writes the same bytes as `vmdsm gen` with the same flags. The GIL is released meanwhile.
    """
    kind = _args.string(kind, "kind")
    out = _args.path(output, "output") if output is not None else None
    if out is None:
        raise ValueError("output: give the dataset file to write (output='name.vmdsm')")
    _vmdsm.gen(kind, out, _args.dims(dims, "dims"), _args.optional_string(type, "type"),
               _args.integer(timestep, "timestep"), _args.integer(seed, "seed", lo=0),
               _levels(brick_levels), _args.threads(threads, hi=1024),
               _args.optional_number(radius, "radius"),
               _args.optional_number(minor_radius, "minor_radius"),
               _args.optional_number(scale, "scale"), _args.optional_number(offset, "offset"))
    return Dataset._adopt(out)


def brick(input, output, *, format="auto", array=None, dims=None, type=None,  # noqa: A002
          endian=None, skip=0, brick_levels=None, spacing=None, memory="1G", threads=None,
          nan_to=None):
    """Imports a volume file into a bricked dataset (`vmdsm brick`), out of core, and opens it.

    input    the volume: raw, NRRD, MetaImage, NIfTI-1, VTK legacy, MRC/CCP4, a TIFF stack (a
             file or a directory), VTK XML .vti, HDF5 ("file.h5:/path" or array=), DICOM (a
             directory or DICOMDIR); docs/formats.md
    output   the dataset file to write
    format   one of BRICK_FORMATS (default: from the name, else the contents)
    array    VTK XML: the PointData array; HDF5: the dataset path; DICOM: the series
    dims, type, endian, skip   raw input: (x, y, z), the sample type, "little"/"big", bytes
             before the first voxel
    brick_levels (n, m, o); spacing (sx, sy, sz) overriding the file's
    memory   the bound for the whole process: bytes, or "512M", "2G" (default "1G")
    threads  bricking threads (default: one per core)
    nan_to   store NaN/Inf float voxels as this value (default: refuse them)

    The importer's warnings are issued as UserWarning; the returned Dataset's `report` says what
    the bricker did (seconds, threads, input_bytes, memory_plan_bytes, non_finite_mapped).
    """
    src = _args.path(input, "input")
    out = _args.path(output, "output")
    fmt = _args.string(format, "format", BRICK_FORMATS)
    if isinstance(memory, str):
        mem = _vmdsm.parse_bytes(memory)
    else:
        mem = _args.integer(memory, "memory")
    if mem <= 0:
        raise ValueError(f"memory: {memory!r} is not a size (e.g. '1G', '512M', or bytes)")
    nums = None if dims is None else _args.triple(dims, "dims", _args.integer, lo=1)
    sp = None if spacing is None else _args.triple(spacing, "spacing", _args.number)
    args = [repr(src), repr(out)] + [f"{k}={v!r}" for k, v in (
        ("format", format), ("array", array), ("dims", dims), ("type", type),
        ("endian", endian), ("skip", skip), ("brick_levels", brick_levels),
        ("spacing", spacing), ("memory", memory), ("threads", threads), ("nan_to", nan_to))
        if v is not None and not (k == "format" and v == "auto") and not (k == "skip" and v == 0)]
    command = "python: vmdsm.brick(" + ", ".join(args) + ")"
    report = _vmdsm.brick(
        src, out, fmt, "" if array is None else _args.string(array, "array"), nums,
        _args.optional_string(type, "type"),
        "" if endian is None else _args.string(endian, "endian", ("little", "big")),
        _args.integer(skip, "skip", lo=0), _levels(brick_levels), sp, mem,
        _args.threads(threads, hi=1024), _args.optional_number(nan_to, "nan_to"), command)
    for w in report.pop("warnings"):
        warnings.warn(w, UserWarning, stacklevel=2)
    return Dataset._adopt(out, report)


def read_image(path):
    """An image file vmdsm wrote (vmdsm render, Frame.save, a session's frames_dir): its
    channels as a dict {name: (H, W) float32 array}, e.g. R, G, B (PNG: 0..1) and, in an EXR
    with the auxiliary channels, Z, N.X, N.Y, N.Z and mask. Read through OpenImageIO."""
    return _vmdsm.read_image(_args.path(path, "path"))


# NumPy sample types the raw importer reads (importers/import_source.h: int8, int32, uint32 and
# float64 are converted to the nearest stored type, as for `vmdsm brick --type`).
_ARRAY_TYPES = {"u1": "uint8", "i1": "int8", "u2": "uint16", "i2": "int16", "u4": "uint32",
                "i4": "int32", "f4": "float32", "f8": "float64"}


def brick_array(array, output, *, spacing=None, brick_levels=None, memory="1G", threads=None,
                nan_to=None):
    """Bricks a 3-D NumPy array indexed [z, y, x] (the order read() returns and a raw file
    holds) into a dataset and opens it.

    The dtype must be one of uint8, int8, uint16, int16, uint32, int32, float32, float64 (the
    raw importer's; int8, the 32-bit integers and float64 are converted to the stored types as
    `vmdsm brick` converts them). The array goes through a temporary raw file next to `output`,
    which is removed afterwards. Other arguments as for brick().
    """
    import numpy
    import tempfile
    if not isinstance(array, numpy.ndarray):
        raise TypeError(f"array: expected a numpy.ndarray, got {_args.type_name(array)}")
    if array.ndim != 3:
        raise ValueError(f"array: expected 3 dimensions (z, y, x), got {array.ndim}")
    if array.size == 0:
        raise ValueError(f"array: the shape {array.shape} holds no voxel")
    key = f"{array.dtype.kind}{array.dtype.itemsize}"
    if key not in _ARRAY_TYPES:
        raise TypeError(f"array: dtype {array.dtype} is not one of "
                        f"{', '.join(sorted(set(_ARRAY_TYPES.values())))}")
    out = _args.path(output, "output")
    endian = "big" if array.dtype.byteorder == ">" else "little"
    nz, ny, nx = array.shape
    fd, raw = tempfile.mkstemp(suffix=".raw", prefix=".vmdsm-array-",
                               dir=os.path.dirname(os.path.abspath(out)))
    try:
        with builtins.open(fd, "wb") as f:
            numpy.ascontiguousarray(array).tofile(f)
        return brick(raw, out, format="raw", dims=(nx, ny, nz), type=_ARRAY_TYPES[key],
                     endian=endian, spacing=spacing, brick_levels=brick_levels, memory=memory,
                     threads=threads, nan_to=nan_to)
    finally:
        os.unlink(raw)


__all__ = ["Dataset", "Frame", "open", "info", "render", "read_image", "gen", "brick",
           "brick_array",
           "VOXEL_TYPES", "GEN_KINDS", "BRICK_FORMATS"]
