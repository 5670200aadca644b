"""vmdsm.session(): replays a session over a local cluster and returns its per-frame statistics.

A cluster is several processes (rank 0 supervises, the others own the volume's bricks and
render), and the library's local launcher (net/local_launcher.h) starts them by executing a
program, the vmdsm program, not by forking the caller: forking an interpreter that holds
threads, NumPy and a GIL is not something the launcher can do safely. So this runs
`vmdsm launch --nodes N -- session ...` (or `vmdsm session ...` for one process) as a
subprocess with --csv and --summary-file in a temporary directory, and reads them back. The
program is the one installed next to this package (a build tree, `cmake --install`, a wheel's
bin/), else the one on PATH, else what set_program() or program= says (docs/python.md).
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import tempfile

from . import _args
from . import _vmdsm
from ._api import Dataset

_program = None

# The CSV's integer columns (cluster/frame_stats.h); every other column is a float.
_INT_COLUMNS = {"frame", "rep", "timestep", "workers", "tiles", "tasks", "reissued", "faults",
                "fetches", "fetched_bytes", "net_bytes", "cache_bytes", "evictions",
                "fallback_fills", "failures"}
DSM_MODES = ("page", "object", "replicated")
SCHEDULES = ("dynamic", "static", "affinity")


def set_program(path):
    """Uses this vmdsm program for sessions (None: look for it again)."""
    global _program
    if path is None:
        _program = None
        return
    p = _args.path(path, "path")
    if not (os.path.isfile(p) and os.access(p, os.X_OK)):
        raise ValueError(f"path: {p} is not an executable file")
    _program = os.path.abspath(p)


def _is_program(p):
    return os.path.isfile(p) and os.access(p, os.X_OK)


def program():
    """The vmdsm program sessions run: set_program()'s, else the one installed with this
    package (<prefix>/bin/vmdsm of cmake --install or of a wheel's environment, or the build
    tree's), else `vmdsm` on PATH. Raises vmdsm.Error when there is none."""
    return _lookup()


def _lookup():
    if _program:
        return _program
    d = os.path.dirname(os.path.abspath(__file__))
    for _ in range(5):
        d = os.path.dirname(d)
        for p in (os.path.join(d, "bin", "vmdsm"), os.path.join(d, "vmdsm")):
            if _is_program(p):
                return p
    p = shutil.which("vmdsm")
    if p:
        return p
    raise _vmdsm.Error("the vmdsm program was not found next to the vmdsm package nor on PATH; "
                       "install it (cmake --install, pip install .) or call "
                       "vmdsm.set_program('/path/to/vmdsm')")


class SessionResult:
    """The statistics of a replayed session.

    frames    one dict per rendered frame (repeats included), the columns of `vmdsm session
              --csv` (docs/sessions.md): frame, rep, seconds, fps, isovalue, timestep, workers,
              tiles, tasks, reissued, accesses_per_worker, accesses_max, hit_rate, miss_us,
              faults, fetches, fetched_bytes, net_bytes, cache_bytes, evictions,
              fallback_fills, failures, busy_s, imbalance, timestep_s
    columns   the column names, in order
    summary   the run's summary (frames, seconds, mean_fps, reissued, dropped, lost, dsm,
              volume, processes)
    command   the command line that ran; stdout and stderr: what it printed
    """

    def __init__(self, columns, frames, summary, command, stdout, stderr):
        self.columns = columns
        self.frames = frames
        self.summary = summary
        self.command = command
        self.stdout = stdout
        self.stderr = stderr

    def __len__(self):
        return len(self.frames)

    def __iter__(self):
        return iter(self.frames)

    def __getitem__(self, key):
        """result[i]: frame i's dict; result["hit_rate"]: that column as a NumPy array."""
        if isinstance(key, str):
            return self.to_numpy()[key]
        return self.frames[key]

    def to_numpy(self):
        """The table as a NumPy structured array (int64 and float64 fields)."""
        import numpy
        dtype = [(c, numpy.int64 if c in _INT_COLUMNS else numpy.float64) for c in self.columns]
        return numpy.array([tuple(f[c] for c in self.columns) for f in self.frames], dtype=dtype)

    def to_pandas(self):
        """The table as a pandas DataFrame (ImportError when pandas is not installed)."""
        try:
            import pandas
        except ImportError as e:
            raise ImportError("to_pandas() needs pandas (apt-get install python3-pandas or pip "
                              "install pandas); to_numpy() and .frames do not") from e
        return pandas.DataFrame(self.frames, columns=self.columns)

    def __repr__(self):
        s = self.summary
        return (f"<vmdsm.SessionResult {len(self.frames)} frames, "
                f"{s.get('mean_fps', 0):.1f} f/s, {s.get('processes')} process(es), "
                f"{s.get('dsm')}>")


def _value(column, text):
    if column in _INT_COLUMNS:
        return int(text)
    return float(text)


def _error_message(stderr, status):
    lines = [ln for ln in stderr.splitlines() if "error:" in ln]
    if lines:
        return "\n".join(lines)
    tail = "\n".join(stderr.strip().splitlines()[-5:])
    return f"vmdsm exited with status {status}" + (f": {tail}" if tail else "")


def session(dataset=None, *, gen=None, nodes=1, session="builtin:fig9", scene=None,
            dsm=None, cache_bytes=None, threads=None, width=None, height=None, tile=None,
            isovalue=None, max_frames=None, subsample=None, repeat=None, schedule=None,
            dims=None, timestep=None, seed=None, brick_edge=None, frames_dir=None, output=None,
            timeout=600, program=None, args=()):
    """Replays a session over a local cluster of `nodes` processes and returns its statistics.

    dataset     a Dataset or a dataset file's path, or
    gen         a procedural volume instead ("rm", "sphere", "torus", "marschner-lobb"), every
                owner generating its own bricks: dims (an int n for n^3, or (x, y, z)),
                timestep (rm: 0..270), seed, brick_edge (16, 32, 48)
    nodes       processes: 1 renders in one process; N > 1 is a supervisor and N-1 workers
                (`vmdsm launch --nodes N`)
    session     "builtin:fig9" (the paper's Figure 9), "scene" (the scene's one view), a
                session file (JSON lines), or a list of frame dicts ({"camera": {...},
                "isovalue": 128, "timestep": 270}; docs/sessions.md)
    scene       a dict of scene fields or a scene file (lights, effects, colours, ...)
    dsm         "page", "object" or "replicated"; cache_bytes: the remote cache ("8M" or bytes)
    threads     render threads per worker; width, height, tile: the image
    isovalue    the starting isovalue; max_frames, subsample, repeat: which frames, how often
    schedule    "dynamic", "static" or "affinity"
    frames_dir  write the frames there; output: write the last frame there
    timeout     seconds before the whole cluster is stopped (vmdsm.Error)
    program     the vmdsm program (default: program())
    args        further `vmdsm session` flags, as a list of strings

    Raises vmdsm.Error with the program's error lines when the run fails.
    """
    exe = _args.path(program, "program") if program is not None else _lookup()
    nodes = _args.integer(nodes, "nodes", lo=1, hi=64)
    if (dataset is None) == (gen is None):
        raise ValueError("dataset, gen: give exactly one (a dataset, or gen='rm' etc.)")
    if isinstance(args, (str, bytes)) or not all(isinstance(a, str) for a in args):
        raise TypeError("args: expected a list of str")
    with tempfile.TemporaryDirectory(prefix="vmdsm-session-") as tmp:
        cmd = ["session"]
        if dataset is not None:
            path = dataset.path if isinstance(dataset, Dataset) else _args.path(dataset,
                                                                                "dataset")
            cmd += ["--dataset", os.path.abspath(path)]
        else:
            cmd += ["--gen", _args.string(gen, "gen")]
            if dims is not None:
                d = _args.dims(dims, "dims")
                cmd += ["--dims"] + [str(v) for v in d]
            if timestep is not None:
                cmd += ["--timestep", str(_args.integer(timestep, "timestep", 0,
                                                        _vmdsm.MAX_TIMESTEP))]
            if seed is not None:
                cmd += ["--seed", str(_args.integer(seed, "seed", lo=0))]
            if brick_edge is not None:
                cmd += ["--brick-edge", str(_args.integer(brick_edge, "brick_edge", lo=1))]
        if not isinstance(session, str) and not isinstance(session, os.PathLike):
            if isinstance(session, (bytes, dict)) or not hasattr(session, "__iter__"):
                raise TypeError("session: expected 'builtin:fig9', 'scene', a session file or a "
                                f"list of frame dicts, got {_args.type_name(session)}")
            frames = list(session)
            if not frames or not all(isinstance(f, dict) for f in frames):
                raise ValueError("session: a list of frame dicts needs at least one dict")
            spec = os.path.join(tmp, "session.jsonl")
            with open(spec, "w") as f:
                for fr in frames:
                    f.write(json.dumps(fr, default=_json_default) + "\n")
        elif isinstance(session, str) and (session.startswith("builtin:") or session == "scene"):
            spec = session
        else:
            spec = os.path.abspath(_args.path(session, "session"))
        cmd += ["--session", spec]
        if scene is not None:
            if isinstance(scene, dict):
                sp = os.path.join(tmp, "scene.json")
                with open(sp, "w") as f:
                    json.dump(scene, f, default=_json_default)
                cmd += ["--scene", sp]
            else:
                cmd += ["--scene", os.path.abspath(_args.path(scene, "scene"))]
        if dsm is not None:
            cmd += ["--dsm", _args.string(dsm, "dsm", DSM_MODES)]
        if cache_bytes is not None:
            cb = _vmdsm.parse_bytes(cache_bytes) if isinstance(cache_bytes, str) else \
                _args.integer(cache_bytes, "cache_bytes", lo=0)
            cmd += ["--cache-bytes", str(cb)]
        if schedule is not None:
            cmd += ["--schedule", _args.string(schedule, "schedule", SCHEDULES)]
        for name, value, lo in (("threads", threads, 1), ("width", width, 1),
                                ("height", height, 1), ("tile", tile, 1),
                                ("max_frames", max_frames, 0), ("subsample", subsample, 1),
                                ("repeat", repeat, 1)):
            if value is not None:
                flag = "--frames-subsample" if name == "subsample" else \
                    "--" + name.replace("_", "-")
                cmd += [flag, str(_args.integer(value, name, lo=lo))]
        if isovalue is not None:
            cmd += ["--isovalue", repr(_args.number(isovalue, "isovalue"))]
        if frames_dir is not None:
            cmd += ["--frames-dir", os.path.abspath(_args.path(frames_dir, "frames_dir"))]
        if output is not None:
            cmd += ["--output", os.path.abspath(_args.path(output, "output"))]
        csv_path = os.path.join(tmp, "stats.csv")
        summary_path = os.path.join(tmp, "summary.json")
        cmd += ["--csv", csv_path, "--summary-file", summary_path, "--quiet"] + list(args)
        limit = _args.number(timeout, "timeout") if timeout is not None else None
        if limit is not None and limit <= 0:
            raise ValueError(f"timeout: {limit} is not a positive number of seconds")
        if nodes > 1:
            launch = ["launch", "--nodes", str(nodes)]
            if limit is not None:
                launch += ["--timeout", repr(limit)]
            cmd = launch + ["--"] + cmd
        cmd = [exe] + cmd
        # A cluster's launcher enforces the limit itself (and stops its ranks); the grace here
        # only covers a launcher that does not exit.
        wait = None if limit is None else (limit + 10 if nodes > 1 else limit)
        stdout, stderr, status = _run(cmd, wait)
        if status != 0:
            raise _vmdsm.Error(_error_message(stderr, status))
        try:
            with open(csv_path, newline="") as f:
                rows = list(csv.reader(f))
            with open(summary_path) as f:
                summary = json.load(f)
        except (OSError, ValueError) as e:
            raise _vmdsm.Error(f"vmdsm session wrote no statistics ({e}); it said:\n{stderr}") \
                from None
        columns = rows[0] if rows else []
        frames = [{c: _value(c, v) for c, v in zip(columns, r)} for r in rows[1:] if r]
        return SessionResult(columns, frames, summary, cmd, stdout, stderr)


def _json_default(o):
    """NumPy values in a scene or session dict."""
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"{_args.type_name(o)} is not JSON serialisable")


def _run(cmd, timeout):
    """Runs cmd in its own process group; on a timeout or an interrupt the whole group is
    stopped (the launcher forwards SIGTERM to its ranks), so no rank outlives the call."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         errors="replace", start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _stop(p)
        out, err = p.communicate()
        raise _vmdsm.Error(f"vmdsm session: no result within {timeout:g} s; the cluster was "
                           f"stopped. It said:\n{err.strip()}") from None
    except BaseException:
        _stop(p)
        p.communicate()
        raise
    return out, err, p.returncode


def _stop(p):
    try:
        os.killpg(p.pid, signal.SIGTERM)
        p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
