#!/usr/bin/env python3
"""
Comparison runs of the distributed renderer (the paper's Tables 2-6, Figures 10-11).

Runs `vmdsm launch --nodes N -- session ...` on the Richtmyer-Meshkov-like procedural volume with
every worker's memory budget (owned share + cache) smaller than the volume, for replicated, object
DSM and page DSM, and writes per-run CSVs, plots and a Markdown report (tables + the headline
ratios) into OUT. Every number in the report comes from this one invocation.

  python3 bench/compare.py --out out/compare            # defaults that run here in minutes
  python3 bench/compare.py --cube 512 --size 512 --subsample 4 --out out/compare512

Default: 256^3 uint8 (16 MiB), 4 workers + supervisor, each worker owning 1/4 (4 MiB) plus a
2 MiB cache, 256x256 images, builtin:fig9 subsampled every 8th frame.
"""
import os as _os
import sys as _sys
try:
    import matplotlib  # noqa: F401
except ImportError:  # a pyenv/venv python without it: use the system's (python3-matplotlib)
    if _os.path.exists("/usr/bin/python3") and _os.path.realpath(_sys.executable) != _os.path.realpath("/usr/bin/python3"):
        _os.execv("/usr/bin/python3", ["/usr/bin/python3"] + _sys.argv)

import argparse
import atexit
import csv
import json
import os
import signal
import statistics
import subprocess
import sys
import time

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--vmdsm", default=None, help="the vmdsm program (default: build/release/vmdsm)")
p.add_argument("--out", default="out/compare")
p.add_argument("--cube", type=int, default=256, help="volume edge (voxels)")
p.add_argument("--size", type=int, default=256, help="image edge (pixels)")
p.add_argument("--workers", type=int, default=4)
p.add_argument("--threads", type=int, default=2)
p.add_argument("--cache", default=None, help="cache budget per worker (default: volume/8)")
p.add_argument("--subsample", type=int, default=8, help="replay every k-th frame of fig9")
p.add_argument("--table-frames", type=int, default=12, help="frames per table run")
p.add_argument("--timestep", type=int, default=270)
p.add_argument("--only", default="", help="comma list: t2,t3,t4,t5,t6,fig,steady,dvr,scaling,targets "
               "(default: all but targets)")
p.add_argument("--scaling-nodes", default="1,2,4,8", help="worker counts for the scaling runs")
p.add_argument("--net", choices=["loopback", "netns"], default="loopback",
               help="loopback: `vmdsm launch` on this machine's loopback; netns: every rank in its own network "
                    "namespace, links shaped to --rate (bench/netns_cluster.py; needs root)")
p.add_argument("--rate", default="1gbit", help="--net netns: each link's rate each way (default 1gbit, the paper's gigabit Ethernet)")
p.add_argument("--schedule", default="dynamic", choices=["dynamic", "static", "affinity"],
               help="task assignment of every run but Table 6's (which compares them)")
p.add_argument("--caches", default="2M,4M,8M", help="--only targets: cache budgets per worker to compare")
p.add_argument("--reps", type=int, default=3, help="--only targets: repetitions (runs interleaved, ratios taken within one repetition)")
a = p.parse_args()

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exe = a.vmdsm or next((c for c in [os.path.join(root, "build/release/vmdsm"),
                                    os.path.join(root, "build/h-cluster/vmdsm")] if os.path.exists(c)), None)
if not exe:
    sys.exit("compare.py: no vmdsm program; build it (cmake --preset release && cmake --build --preset release)")
exe = os.path.abspath(exe)
signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so atexit tears an emulated cluster down
os.makedirs(a.out, exist_ok=True)
volume_bytes = a.cube ** 3
cache = a.cache or str(max(64 * 1024, volume_bytes // 8))
only = set(x for x in a.only.split(",") if x)
want = lambda k: k in only if (only or k == "targets") else True
log = open(os.path.join(a.out, "commands.txt"), "w")
loads = []  # (run, load average before, after)


def run(name, workers=None, extra=(), frames=None, subsample=None, timestep=None, repeat=1, session="builtin:fig9"):
    """One session run; returns (rows, summary)."""
    workers = a.workers if workers is None else workers
    nodes = workers + 1 if workers > 0 else 1
    csvp = os.path.join(a.out, name + ".csv")
    sump = os.path.join(a.out, name + ".json")
    sub = ["session",
           "--gen", "rm", "--cube", str(a.cube), "--timestep", str(a.timestep if timestep is None else timestep),
           "--width", str(a.size), "--height", str(a.size), "--threads", str(a.threads),
           "--session", session, "--frames-subsample", str(subsample or a.subsample),
           "--repeat", str(repeat), "--csv", csvp, "--summary-file", sump, "--quiet"]
    if frames:
        sub += ["--max-frames", str(frames)]
    sub += list(extra)
    if "--schedule" not in sub:
        sub += ["--schedule", a.schedule]
    if a.net == "netns":
        shown = f"python3 bench/netns_cluster.py --nodes {nodes} --rate {a.rate} -- " + " ".join(sub)
    else:
        shown = f"vmdsm launch --nodes {nodes} --timeout 1800 -- " + " ".join(sub)
    print("+", shown, flush=True)
    log.write(shown + "\n")
    log.flush()
    t0 = time.time()
    load0 = loadavg()
    if a.net == "netns":
        status, text = netns_cluster(nodes).run(exe, sub, timeout=1800)
    else:
        r = subprocess.run([exe, "launch", "--nodes", str(nodes), "--timeout", "1800", "--"] + sub,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        status, text = r.returncode, r.stdout
    if status != 0:
        print(text[-3000:])
        raise SystemExit(f"compare.py: run {name} failed ({status})")
    rows = list(csv.DictReader(open(csvp)))
    summ = json.load(open(sump))
    summ["wall"] = time.time() - t0
    load1 = loadavg()
    log.write(f"#   {name}: {summ['wall']:.0f} s, load average before {load0}, after {load1}\n")
    log.flush()
    loads.append((name, load0, load1))
    return rows, summ


_netns = {}  # the emulated cluster of the current size (one at a time: the names are shared)


def netns_cluster(nodes):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from netns_cluster import NetnsCluster
    if nodes not in _netns:
        for c in _netns.values():
            c.teardown()
        _netns.clear()
        _netns[nodes] = NetnsCluster(nodes, a.rate).__enter__()
        atexit.register(_netns[nodes].teardown)
    return _netns[nodes]


def loadavg():  # the 1, 5 and 15 minute load averages (the machine is shared)
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "?"


def mean(rows, key):
    v = [float(r[key]) for r in rows]
    return sum(v) / len(v) if v else 0.0


def fps(rows):  # session average: frames over their summed time
    t = sum(float(r["seconds"]) for r in rows)
    return len(rows) / t if t else 0.0


PAGE = ["--dsm", "page", "--cache-bytes", cache]
OBJ = ["--dsm", "object", "--access", "many", "--assoc", "1", "--cache-bytes", cache]
REP = ["--dsm", "replicated"]
md = []
results = {}
md.append(f"Volume: procedural rm {a.cube}^3 uint8 ({volume_bytes/2**20:.0f} MiB), timestep {a.timestep}; "
          f"{a.workers} workers + 1 supervisor on this machine ({os.cpu_count()} cores); each worker owns "
          f"1/{a.workers} ({volume_bytes/a.workers/2**20:.1f} MiB) plus a cache of {int(cache)/2**20:.2f} MiB "
          f"(budget {(volume_bytes/a.workers+int(cache))/2**20:.1f} MiB < volume); images {a.size}x{a.size}, "
          f"16x16 tiles, {a.threads} render threads per worker, {a.schedule} schedule; network: "
          + (f"one network namespace per rank, links shaped to {a.rate} each way (bench/netns_cluster.py)"
             if a.net == "netns" else "loopback (`vmdsm launch`)") + ".\n")

if want("t2"):
    md.append("\n### Table 2: consolidation (object DSM, direct mapped)\n\n| pattern | accesses/worker/frame | hit rate % | f/s |\n|---|---|---|---|")
    for acc in ["1", "8", "many"]:
        rows, s = run(f"t2-access-{acc}", extra=["--dsm", "object", "--access", acc, "--cache-bytes", cache],
                      frames=a.table_frames)
        results[f"t2-{acc}"] = fps(rows)
        md.append(f"| Access {acc} | {mean(rows,'accesses_per_worker'):.0f} | {100*mean(rows,'hit_rate'):.2f} | {fps(rows):.3f} |")

if want("t3"):
    md.append("\n### Table 3: associativity (object DSM, Access Many)\n\n| assoc | hit rate % | miss us | f/s |\n|---|---|---|---|")
    for k in ["1", "4", "8", "16"]:
        rows, s = run(f"t3-assoc-{k}", extra=["--dsm", "object", "--access", "many", "--assoc", k, "--cache-bytes", cache],
                      frames=a.table_frames)
        md.append(f"| {'direct' if k=='1' else k} | {100*mean(rows,'hit_rate'):.3f} | {mean(rows,'miss_us'):.1f} | {fps(rows):.3f} |")

if want("t4"):
    md.append("\n### Table 4: data granularity\n\n| mode | unit | hit rate % | miss us | f/s |\n|---|---|---|---|---|")
    for edge, kb in [("16", 4), ("32", 32), ("48", 108)]:
        rows, s = run(f"t4-object-{kb}k", extra=OBJ + ["--brick-edge", edge], frames=a.table_frames)
        md.append(f"| object | {kb} KB brick | {100*mean(rows,'hit_rate'):.3f} | {mean(rows,'miss_us'):.1f} | {fps(rows):.3f} |")
    for pg in ["4k", "32k"]:
        rows, s = run(f"t4-page-{pg}", extra=PAGE + ["--page", pg], frames=a.table_frames)
        md.append(f"| page | {pg} unit | {100*mean(rows,'hit_rate'):.3f} | {mean(rows,'miss_us'):.1f} | {fps(rows):.3f} |")

if want("t5") or want("t6"):
    steps = [0, 45, 90, 135, 180, 225, 270]
    md.append("\n### Tables 5 and 6: timesteps; dynamic, static and affinity assignment\n\n"
              "| timestep | mode | accesses/worker | hit rate % dynamic | f/s dynamic | hit rate % static | f/s static "
              "| hit rate % affinity | f/s affinity |\n|---|---|---|---|---|---|---|---|---|")
    for t in steps:
        for mname, m in [("object", OBJ), ("page", PAGE)]:
            rd, _ = run(f"t5-{mname}-t{t}-dynamic", extra=m + ["--schedule", "dynamic"], frames=a.table_frames, timestep=t)
            rs, _ = run(f"t6-{mname}-t{t}-static", extra=m + ["--schedule", "static"], frames=a.table_frames, timestep=t)
            ra, _ = run(f"t6-{mname}-t{t}-affinity", extra=m + ["--schedule", "affinity"], frames=a.table_frames, timestep=t)
            md.append(f"| {t} | {mname} | {mean(rd,'accesses_per_worker'):.0f} | {100*mean(rd,'hit_rate'):.3f} | {fps(rd):.3f} | "
                      f"{100*mean(rs,'hit_rate'):.3f} | {fps(rs):.3f} | {100*mean(ra,'hit_rate'):.3f} | {fps(ra):.3f} |")

if want("fig"):
    session_rows = {}
    for mname, m in [("replicated", REP), ("object", OBJ), ("page", PAGE)]:
        rows, s = run(f"fig-{mname}", extra=m)
        session_rows[mname] = rows
        results[f"session-{mname}"] = fps(rows)
    one_thread = None
    if a.threads != 1:
        saved = a.threads
        a.threads = 1
        one_thread, _ = run("fig-page-1thread", extra=PAGE)
        a.threads = saved
    md.append("\n### Figures 10 and 11: the session (every %d-th frame of builtin:fig9)\n\n| mode | session average f/s | MB fetched / frame |\n|---|---|---|" % a.subsample)
    for k, rows in session_rows.items():
        md.append(f"| {k} | {fps(rows):.3f} | {mean(rows,'fetched_bytes')/1e6:.3f} |")
    if one_thread:
        md.append(f"| page, 1 thread/worker | {fps(one_thread):.3f} | {mean(one_thread,'fetched_bytes')/1e6:.3f} |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for k, rows in session_rows.items():
            f = [int(r["frame"]) for r in rows]
            ax[0].plot(f, [float(r["fps"]) for r in rows], label=k)
            ax[1].plot(f, [float(r["fetched_bytes"]) / 1e6 for r in rows], label=k)
        if one_thread:
            ax[0].plot([int(r["frame"]) for r in one_thread], [float(r["fps"]) for r in one_thread], "--", label="page, 1 thread")
        rows = session_rows["page"]
        ax[2].plot([int(r["frame"]) for r in rows], [float(r["isovalue"]) for r in rows], color="k")
        for lo, hi, lab in [(161, 233, "rotate"), (286, 344, "zoom"), (500, 555, "pan")]:
            for x in ax:
                x.axvspan(lo, hi, color="0.9")
            ax[2].text((lo + hi) / 2, ax[2].get_ylim()[0], lab, ha="center", va="bottom")
        ax[0].set_ylabel("frames/s"); ax[0].legend(); ax[0].set_title("Frame rate over the session (Figures 10, 11)")
        ax[1].set_ylabel("MB fetched / frame (all workers)"); ax[1].legend()
        ax[2].set_ylabel("isovalue"); ax[2].set_xlabel("session frame")
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, "session.png"), dpi=110)
        md.append("\n![frame rate and traffic over the session](session.png)")
    except Exception as e:  # noqa
        md.append(f"\n(plot failed: {e})")

if want("steady"):
    # Steady state: every frame repeated 3 times, the last repetition counted (warm caches).
    st = {}
    for mname, m in [("replicated", REP), ("page", PAGE), ("object", OBJ)]:
        rows, _ = run(f"steady-{mname}", extra=m, repeat=3, subsample=a.subsample * 4)
        last = [r for r in rows if r["rep"] == "2"]
        st[mname] = fps(last)
    results.update({f"steady-{k}": v for k, v in st.items()})
    md.append("\n### Steady state (each frame rendered 3 times, the third counted)\n\n| mode | f/s |\n|---|---|")
    for k, v in st.items():
        md.append(f"| {k} | {v:.3f} |")

if want("dvr"):
    # Direct volume rendering (issue 15 item 5): the same session, every view rendered as DVR
    # through a viridis map whose opacity rises over the upper half of the data range. DVR reads
    # every visible cell along a ray, not up to the first hit, so it touches many more bricks.
    scene = os.path.join(a.out, "dvr-scene.json")
    with open(scene, "w") as f:
        json.dump({"mode": "dvr", "transfer_function": {"colormap": "viridis",
                                                        "opacity": [[0, 0], [0.5, 0], [1, 0.25]]},
                   "dvr": {"step": 0.5}}, f)
    dvr_rows = {}
    for mname, m in [("replicated", REP), ("object", OBJ), ("page", PAGE)]:
        rows, s = run(f"dvr-{mname}", extra=m + ["--scene", scene])
        dvr_rows[mname] = rows
        results[f"dvr-{mname}"] = fps(rows)
    md.append("\n### DVR session (every %d-th frame of builtin:fig9, `mode: dvr`, step 0.5, %s)\n\n"
              "| mode | session average f/s | MB fetched / frame | vs object |\n|---|---|---|---|"
              % (a.subsample, os.path.basename(scene)))
    for k, rows in dvr_rows.items():
        md.append(f"| {k} | {fps(rows):.3f} | {mean(rows,'fetched_bytes')/1e6:.3f} | "
                  f"{fps(rows)/max(fps(dvr_rows['object']), 1e-12):.2f} |")

if want("scaling"):
    md.append("\n### Scaling (page DSM, session subsampled x%d): workers x threads per worker\n\n| workers | threads | f/s |\n|---|---|---|" % (a.subsample * 2))
    saved = a.threads
    pts = []
    for w in [int(x) for x in a.scaling_nodes.split(",")]:
        for t in [1, 2]:
            a.threads = t
            rows, _ = run(f"scaling-w{w}-t{t}", workers=w, extra=["--dsm", "page", "--cache-bytes", cache],
                          subsample=a.subsample * 2)
            pts.append((w, t, fps(rows)))
            md.append(f"| {w} | {t} | {fps(rows):.3f} |")
    a.threads = saved
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        plt.figure(figsize=(6, 4))
        for t in [1, 2]:
            plt.plot([p[0] for p in pts if p[1] == t], [p[2] for p in pts if p[1] == t], "o-", label=f"{t} thread(s)/worker")
        plt.xlabel("workers"); plt.ylabel("session f/s"); plt.legend(); plt.title(f"Scaling on {os.cpu_count()} cores")
        plt.tight_layout(); plt.savefig(os.path.join(a.out, "scaling.png"), dpi=110)
        md.append("\n![scaling](scaling.png)")
    except Exception as e:  # noqa
        md.append(f"\n(plot failed: {e})")

def parse_bytes(t):
    t = t.strip().upper()
    mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(t[-1:], 1)
    return int(float(t[:-1] if t[-1:] in "KMG" else t) * mult)


if want("targets"):
    # The three DSM targets (docs/results.md), for every cache budget, each ratio taken within one
    # repetition (its runs back to back), the repetitions interleaved over the budgets so a
    # slow minute of this shared machine hits every budget alike; medians over repetitions.
    caches = [parse_bytes(c) for c in a.caches.split(",") if c]
    per = {c: [] for c in caches}
    for rep in range(a.reps):
        order = caches[rep % len(caches):] + caches[:rep % len(caches)]
        for c in order:
            cb = str(c)
            tag = f"targets-r{rep}-c{c >> 10}k"
            obj = ["--dsm", "object", "--access", "many", "--assoc", "1", "--cache-bytes", cb]
            pg = ["--dsm", "page", "--cache-bytes", cb]
            x = {}
            rows, _ = run(f"{tag}-steady-replicated", extra=REP, repeat=3, subsample=a.subsample * 4)
            x["steady-replicated"] = fps([r for r in rows if r["rep"] == "2"])
            rows, _ = run(f"{tag}-steady-page", extra=pg, repeat=3, subsample=a.subsample * 4)
            last = [r for r in rows if r["rep"] == "2"]
            x["steady-page"] = fps(last)
            x["steady-page-faults"] = mean(last, "faults")
            rows, _ = run(f"{tag}-session-page", extra=pg)
            x["session-page"] = fps(rows)
            x["session-page-mb"] = mean(rows, "fetched_bytes") / 1e6
            rows, _ = run(f"{tag}-session-object", extra=obj)
            x["session-object"] = fps(rows)
            x["session-object-mb"] = mean(rows, "fetched_bytes") / 1e6
            for acc in ["1", "many"]:
                rows, _ = run(f"{tag}-t2-access-{acc}", extra=["--dsm", "object", "--access", acc, "--assoc", "1",
                                                               "--cache-bytes", cb], frames=a.table_frames)
                x[f"t2-{acc}"] = fps(rows)
            x["c"] = x["steady-page"] / x["steady-replicated"]
            x["b"] = x["session-page"] / x["session-object"]
            x["a"] = x["t2-many"] / x["t2-1"]
            per[c].append(x)
    results["targets"] = {str(c): v for c, v in per.items()}
    med = lambda c, k: statistics.median(v[k] for v in per[c])
    md.append(f"\n### The three targets per cache budget ({a.reps} repetitions, interleaved; medians, "
              "each ratio within one repetition)\n\n"
              "| cache / worker | budget / worker | (a) Many / Access 1 (>= 10) | (b) page / object session (>= 2) "
              "| (c) page / replicated steady (>= 0.9) | session f/s page, object | MB fetched / frame page, object "
              "| steady f/s page, replicated | steady page faults / frame |\n|---|---|---|---|---|---|---|---|---|")
    share = volume_bytes / a.workers
    for c in caches:
        reps_txt = lambda k: ", ".join(f"{v[k]:.2f}" for v in per[c])
        md.append(f"| {c / 2**20:.1f} MiB | {(share + c) / 2**20:.1f} MiB | **{med(c,'a'):.2f}** ({reps_txt('a')}) "
                  f"| **{med(c,'b'):.2f}** ({reps_txt('b')}) | **{med(c,'c'):.2f}** ({reps_txt('c')}) "
                  f"| {med(c,'session-page'):.2f}, {med(c,'session-object'):.2f} "
                  f"| {med(c,'session-page-mb'):.2f}, {med(c,'session-object-mb'):.2f} "
                  f"| {med(c,'steady-page'):.2f}, {med(c,'steady-replicated'):.2f} | {med(c,'steady-page-faults'):.0f} |")

md.append("\n### Headline ratios (this run)\n")
def ratio(x, y, label, target):
    if x in results and y in results and results[y] > 0:
        r = results[x] / results[y]
        md.append(f"- {label}: **{r:.2f}**" + (f" (target {target})" if target else ""))
        results["ratio " + label] = r
ratio("steady-page", "steady-replicated", "page DSM steady-state f/s / replicated", ">= 0.90")
ratio("session-page", "session-object", "page DSM session average / object DSM (Access Many, direct)", ">= 2")
ratio("dvr-page", "dvr-object", "DVR session: page DSM / object DSM (Access Many, direct)", "")
ratio("t2-many", "t2-1", "object DSM Access Many / Access 1", ">= 10")
md.append("\n### Load average (1, 5, 15 min) around each run\n\n| run | before | after |\n|---|---|---|")
for name, l0, l1 in loads:
    md.append(f"| {name} | {l0} | {l1} |")
open(os.path.join(a.out, "report.md"), "w").write("\n".join(md) + "\n")
json.dump(results, open(os.path.join(a.out, "results.json"), "w"), indent=2)
print("\n".join(md))
