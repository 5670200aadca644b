"""vmdsm from Python: open and inspect bricked datasets, brick and generate volumes, render
scenes into NumPy arrays, and replay sessions over a local cluster (docs/python.md).

    import vmdsm
    ds = vmdsm.gen("sphere", "sphere.vmdsm", dims=64)
    frame = ds.render(isovalue=128, image={"width": 256, "height": 256})
    frame.rgb, frame.depth, frame.normals, frame.mask      # NumPy arrays
    stats = vmdsm.session(gen="rm", dims=128, nodes=3, max_frames=10)
    stats.frames, stats.to_numpy(), stats.to_pandas()      # per-frame statistics

Errors: vmdsm.Error (a RuntimeError) carries the library's message; vmdsm.InvalidArgument
(both a vmdsm.Error and a ValueError) is a value the library refused, such as a scene field;
a wrong argument type or value raises TypeError/ValueError naming the argument.

`from vmdsm import *` leaves out vmdsm.open, which would hide the builtin open().
"""

from ._vmdsm import Error, InvalidArgument, MAX_TIMESTEP, __version__
from ._api import (BRICK_FORMATS, GEN_KINDS, VOXEL_TYPES, Dataset, Frame, brick, brick_array,
                   gen, info, open, read_image, render)
from ._session import DSM_MODES, SCHEDULES, SessionResult, program, session, set_program

__all__ = ["Error", "InvalidArgument", "MAX_TIMESTEP", "__version__", "BRICK_FORMATS",
           "GEN_KINDS", "VOXEL_TYPES", "Dataset", "Frame", "brick", "brick_array", "gen", "info",
           "read_image", "render", "DSM_MODES", "SCHEDULES", "SessionResult", "program", "session",
           "set_program"]
