#!/usr/bin/env python3
"""
An emulated cluster on one machine: every rank in its own network namespace, the namespaces
joined by a bridge, every link shaped to a given rate (default 1 Gbit/s each way, the paper's
gigabit Ethernet; its measured effective bandwidth was 636 Mbit/s) with a token bucket (tbf:
this kernel has no netem, so no added latency; veth + bridge give a round trip of about 50 us
against 8 us on loopback).

    sudo python3 bench/netns_cluster.py --nodes 5 -- session --gen rm --cube 256 --dsm page ...
    sudo python3 bench/netns_cluster.py --nodes 5 --rate 636mbit -- render scene.json -o a.png

Runs `vmdsm ARGS --hostfile H --rank R --secret-file S` in namespace R for R = 0..N-1 (rank R
listens on 10.77.0.(R+1):7700), prints rank 0's output, and exits with the first failing rank's
status. The namespaces, bridge and files are removed at the end, also after Ctrl-C or a failure.
Needs root (ip netns, tc); ip and tc are in iproute2 (scripts/setup.sh).

bench/compare.py --net netns uses the same class.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

DEFAULT_PREFIX = "vmdsmns"  # namespaces PREFIX0.., host-side veth ends PREFIX-h0.., bridge PREFIXbr
SUBNET = "10.77.0."
PORT = 7700


def sh(*cmd, check=True):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"netns_cluster: `{' '.join(cmd)}` failed ({r.returncode}): {r.stdout.strip()}")
    return r


class NetnsCluster:
    """N namespaces on one bridge; use as a context manager (teardown on exit, always)."""

    def __init__(self, nodes, rate="1gbit", burst="256kb", prefix=DEFAULT_PREFIX):
        if nodes < 1 or nodes > 200:
            raise ValueError(f"netns_cluster: --nodes {nodes}: must be 1..200")
        # Interface names are at most 15 bytes: PREFIX-h<rank> and PREFIXbr must fit.
        if not prefix.isalnum() or len(prefix) > 10:
            raise ValueError(f"netns_cluster: --prefix {prefix!r}: letters and digits, at most 10")
        self.nodes, self.rate, self.burst, self.prefix = nodes, rate, burst, prefix
        self.bridge = prefix + "br"
        self.dir = None

    def addr(self, rank):
        return f"{SUBNET}{rank + 1}"

    def __enter__(self):
        if os.geteuid() != 0:
            raise RuntimeError("netns_cluster: needs root (ip netns add, tc)")
        for tool in ("ip", "tc"):
            if not shutil.which(tool):
                raise RuntimeError(f"netns_cluster: `{tool}` not found (apt-get install iproute2)")
        self.teardown()  # leftovers of an interrupted earlier run
        try:
            sh("ip", "link", "add", self.bridge, "type", "bridge")
            sh("ip", "link", "set", self.bridge, "up")
            for r in range(self.nodes):
                ns, host = f"{self.prefix}{r}", f"{self.prefix}-h{r}"
                sh("ip", "netns", "add", ns)
                sh("ip", "link", "add", host, "type", "veth", "peer", "name", "eth0", "netns", ns)
                sh("ip", "link", "set", host, "master", self.bridge, "up")
                sh("ip", "-n", ns, "addr", "add", f"{self.addr(r)}/24", "dev", "eth0")
                sh("ip", "-n", ns, "link", "set", "eth0", "up")
                sh("ip", "-n", ns, "link", "set", "lo", "up")
                if self.rate not in ("", "none"):
                    # Both directions: the node's sending side and the switch port towards it.
                    tbf = ["root", "tbf", "rate", self.rate, "burst", self.burst, "latency", "10ms"]
                    sh("ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", "eth0", *tbf)
                    sh("tc", "qdisc", "add", "dev", host, *tbf)
            self.dir = tempfile.mkdtemp(prefix="vmdsm-netns-")
            self.hostfile = os.path.join(self.dir, "hosts")
            with open(self.hostfile, "w") as f:
                for r in range(self.nodes):
                    f.write(f"{self.addr(r)}:{PORT}\n")
            self.secret = os.path.join(self.dir, "secret")
            fd = os.open(self.secret, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            os.write(fd, os.urandom(32))
            os.close(fd)
        except BaseException:
            self.teardown()
            raise
        return self

    def __exit__(self, *exc):
        self.teardown()
        return False

    def teardown(self):
        for r in range(200):
            ns = f"{self.prefix}{r}"
            if not os.path.exists(f"/run/netns/{ns}"):
                if r >= self.nodes:
                    break
                continue
            # Anything still running in the namespace goes first (a rank of a failed run).
            pids = sh("ip", "netns", "pids", ns, check=False).stdout.split()
            for p in pids:
                try:
                    os.kill(int(p), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            sh("ip", "netns", "del", ns, check=False)
            sh("ip", "link", "del", f"{self.prefix}-h{r}", check=False)
        sh("ip", "link", "del", self.bridge, check=False)
        if self.dir:
            shutil.rmtree(self.dir, ignore_errors=True)
            self.dir = None

    def run(self, exe, args, timeout=1800, out=None):
        """Runs `exe args` as ranks 0..N-1; returns (status, rank 0's output). `out`: a file
        that gets every rank's output, prefixed [rank]."""
        procs = []
        logs = []
        try:
            for r in range(self.nodes):
                log = tempfile.TemporaryFile(mode="w+")
                logs.append(log)
                cmd = ["ip", "netns", "exec", f"{self.prefix}{r}", exe, *args,
                       "--hostfile", self.hostfile, "--rank", str(r), "--secret-file", self.secret]
                procs.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                              start_new_session=True))
            deadline = time.time() + timeout
            status = 0
            while True:
                codes = [p.poll() for p in procs]
                failed = [c for c in codes if c not in (None, 0)]
                if failed and status == 0:
                    status = failed[0]  # the first failure stops the others
                    self._stop(procs)
                if all(c is not None for c in codes):
                    break
                if time.time() > deadline:
                    status = status or 124
                    self._stop(procs)
                time.sleep(0.05)
        except BaseException:
            self._stop(procs)
            raise
        texts = []
        for r, log in enumerate(logs):
            log.seek(0)
            texts.append(log.read())
            log.close()
        if out:
            for r, t in enumerate(texts):
                for line in t.splitlines():
                    out.write(f"[{r}] {line}\n")
        return status, texts[0]

    @staticmethod
    def _stop(procs):
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        t = time.time() + 3
        for p in procs:
            try:
                p.wait(max(0.1, t - time.time()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--nodes", type=int, required=True, help="ranks (rank 0 is the supervisor of a session)")
    p.add_argument("--rate", default="1gbit", help="each link's rate each way (tc units: 1gbit, 636mbit; 'none': unshaped)")
    p.add_argument("--vmdsm", default=None, help="the vmdsm program (default: build/release/vmdsm)")
    p.add_argument("--timeout", type=float, default=1800, help="seconds before every rank is stopped (status 124)")
    p.add_argument("--prefix", default=DEFAULT_PREFIX,
                   help="names of the namespaces (PREFIX0..), veths and bridge; two runs at once need two")
    p.add_argument("--probe", action="store_true",
                   help="only check that the namespaces can be made here: exit 0, or 77 saying why not")
    p.add_argument("args", nargs=argparse.REMAINDER, help="-- SUBCOMMAND ARGS (as for vmdsm launch)")
    a = p.parse_args()
    args = a.args[1:] if a.args[:1] == ["--"] else a.args
    if a.probe:
        try:
            with NetnsCluster(a.nodes, a.rate, prefix=a.prefix):
                pass
        except (RuntimeError, ValueError) as e:
            print(e)
            sys.exit(77)
        sys.exit(0)
    if not args:
        p.error("no subcommand: give -- session|render|net-test ARGS")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    exe = a.vmdsm or os.path.join(root, "build/release/vmdsm")
    if not os.access(exe, os.X_OK):
        sys.exit(f"netns_cluster: {exe}: no vmdsm program there (build it, or give --vmdsm)")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        with NetnsCluster(a.nodes, a.rate, prefix=a.prefix) as c:
            status, text = c.run(os.path.abspath(exe), args, a.timeout, out=sys.stdout)
    except KeyboardInterrupt:
        sys.exit(130)
    except (RuntimeError, ValueError) as e:
        sys.exit(str(e))
    sys.exit(status)


if __name__ == "__main__":
    main()
