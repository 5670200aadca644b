#include "net/bootstrap.h"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include "base/errno_text.h"

namespace vmdsm::net {

namespace {

using base::errnoText;

Result<int> parseInt(std::string_view s, const char* what) {
    int v = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size() || s.empty())
        return fail(what, " '", s, "' is not an integer");
    return v;
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n'))
        s.remove_suffix(1);
    return s;
}

Result<std::vector<uint8_t>> checkSecret(std::vector<uint8_t> s, const std::string& from) {
    if (s.size() < kMinSecretBytes)
        return fail("secret from ", from, " has ", s.size(), " bytes; at least ", kMinSecretBytes,
                    " are needed (e.g. head -c 32 /dev/urandom > FILE; chmod 600 FILE)");
    return s;
}

}  // namespace

std::string HostPort::toString() const {
    if (host.find(':') != std::string::npos) return "[" + host + "]:" + std::to_string(port);
    return host + ":" + std::to_string(port);
}

Result<HostPort> HostPort::parse(std::string_view text, bool allowNoPort) {
    text = trim(text);
    HostPort hp;
    std::string_view portText;
    if (!text.empty() && text.front() == '[') {
        size_t close = text.find(']');
        if (close == std::string_view::npos) return fail("address '", text, "': missing ']'");
        hp.host = std::string(text.substr(1, close - 1));
        std::string_view rest = text.substr(close + 1);
        if (!rest.empty()) {
            if (rest.front() != ':') return fail("address '", text, "': expected ':' after ']'");
            portText = rest.substr(1);
        }
    } else {
        size_t colon = text.rfind(':');
        if (colon != std::string_view::npos && text.find(':') != colon)
            return fail("address '", text, "': write IPv6 addresses as [addr]:port");
        if (colon == std::string_view::npos) {
            hp.host = std::string(text);
        } else {
            hp.host = std::string(text.substr(0, colon));
            portText = text.substr(colon + 1);
            if (portText.empty()) return fail("address '", text, "': empty port");
        }
    }
    if (hp.host.empty()) return fail("address '", text, "': empty host");
    if (portText.empty()) {
        if (!allowNoPort) return fail("address '", text, "': expected host:port");
        return hp;
    }
    auto port = parseInt(portText, "port");
    if (!port || *port < 0 || *port > 65535) return fail("address '", text, "': bad port");
    hp.port = uint16_t(*port);
    return hp;
}

Environment processEnvironment() {
    return [](const char* name) -> const char* { return std::getenv(name); };
}

Result<std::vector<HostPort>> readHostFile(const std::string& path) {
    std::ifstream in(path);
    if (!in) return fail("reading host file ", path, ": ", errnoText(errno));
    std::vector<HostPort> hosts;
    std::string line;
    int lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        std::string_view l = line;
        if (size_t hash = l.find('#'); hash != std::string_view::npos) l = l.substr(0, hash);
        l = trim(l);
        if (l.empty()) continue;
        auto hp = HostPort::parse(l);
        if (!hp) return fail("host file ", path, " line ", lineNo, ": ", hp.message());
        if (hp->port == 0)
            return fail("host file ", path, " line ", lineNo, ": port 0 cannot be reached by peers");
        hosts.push_back(*hp);
    }
    if (hosts.empty()) return fail("host file ", path, " lists no hosts");
    return hosts;
}

Status writeRendezvousFile(const std::string& path, const HostPort& address) {
    std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return fail("creating rendezvous file ", tmp, ": ", errnoText(errno));
    std::string text = address.toString() + "\n";
    bool ok = ::write(fd, text.data(), text.size()) == ssize_t(text.size()) && ::fsync(fd) == 0;
    int e = errno;
    ::close(fd);
    if (!ok) {
        ::unlink(tmp.c_str());
        return fail("writing rendezvous file ", tmp, ": ", errnoText(e));
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        e = errno;
        ::unlink(tmp.c_str());
        return fail("renaming ", tmp, " to ", path, ": ", errnoText(e));
    }
    return {};
}

Result<HostPort> readRendezvousFile(const std::string& path) {
    std::ifstream in(path);
    if (!in) return fail("reading rendezvous file ", path, ": ", errnoText(errno));
    std::string line;
    std::getline(in, line);
    auto hp = HostPort::parse(line);
    if (!hp) return fail("rendezvous file ", path, ": ", hp.message());
    return hp;
}

Result<HostPort> waitForRendezvousFile(const std::string& path, std::chrono::milliseconds timeout) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    auto pause = std::chrono::milliseconds(10);
    for (;;) {
        auto hp = readRendezvousFile(path);
        if (hp) return hp;
        if (std::chrono::steady_clock::now() >= deadline)
            return fail("waiting ", timeout.count(), " ms for rank 0 to publish its address: ",
                        hp.message());
        std::this_thread::sleep_for(pause);
        pause = std::min(pause * 2, std::chrono::milliseconds(200));
    }
}

Result<std::vector<uint8_t>> readSecretFile(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail("opening secret file ", path, ": ", errnoText(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        int e = errno;
        ::close(fd);
        return fail("stat of secret file ", path, ": ", errnoText(e));
    }
    if ((st.st_mode & 077) != 0) {
        ::close(fd);
        char mode[8];
        std::snprintf(mode, sizeof mode, "%03o", unsigned(st.st_mode & 0777));
        return fail("secret file ", path, " is accessible by group or others (mode ", mode,
                    "); run chmod 600 ", path);
    }
    auto s = readSecretFd(fd);
    ::close(fd);
    if (!s) return fail("secret file ", path, ": ", s.message());
    return checkSecret(std::move(*s), path);
}

Result<std::vector<uint8_t>> readSecretFd(int fd) {
    std::vector<uint8_t> s;
    uint8_t buf[4096];
    off_t off = 0;
    for (;;) {
        ssize_t n = ::pread(fd, buf, sizeof buf, off);
        if (n < 0) {
            if (errno == EINTR) continue;
            return fail("reading secret from descriptor ", fd, ": ", errnoText(errno));
        }
        if (n == 0) break;
        s.insert(s.end(), buf, buf + n);
        off += n;
        if (s.size() > 65536) return fail("secret from descriptor ", fd, " is larger than 64 KiB");
    }
    return checkSecret(std::move(s), "descriptor " + std::to_string(fd));
}

Result<std::vector<uint8_t>> generateSecret(size_t bytes) {
    std::vector<uint8_t> s(bytes);
    size_t got = 0;
    while (got < bytes) {
        ssize_t n = ::getrandom(s.data() + got, bytes - got, 0);
        if (n < 0) {
            if (errno == EINTR) continue;
            return fail("getrandom: ", errnoText(errno));
        }
        got += size_t(n);
    }
    return s;
}

Result<ClusterConfig> resolveCluster(const BootstrapOptions& o, const Environment& env) {
    auto get = [&](const char* name) -> std::optional<std::string> {
        const char* v = env ? env(name) : nullptr;
        if (!v || !*v) return std::nullopt;
        return std::string(v);
    };
    ClusterConfig c;
    std::optional<int> rank, size;
    std::string source = "single";
    struct EnvSource {
        const char* rank;
        const char* size;
        const char* name;
    };
    // In this order: vmdsm launch; Open MPI's mpirun; MPICH's Hydra and Intel MPI's mpiexec
    // (PMI_RANK/PMI_SIZE); a PMIx launcher (PRRTE, Open MPI 5, srun --mpi=pmix), which sets
    // PMIX_RANK but has no standard variable for the size (a PMIx client asks its server for
    // PMIX_JOB_SIZE), so the size is PMIX_SIZE where a launcher sets one, else the size variable
    // of the launcher beside it; Slurm's srun.
    const EnvSource sources[] = {{env_name::kRank, env_name::kSize, "launch"},
                                 {"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE", "mpirun"},
                                 {"PMI_RANK", "PMI_SIZE", "mpiexec"},
                                 {"PMIX_RANK", "PMIX_SIZE", "pmix"},
                                 {"PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "mpirun"},
                                 {"PMIX_RANK", "PMI_SIZE", "pmix"},
                                 {"PMIX_RANK", "SLURM_NTASKS", "srun"},
                                 {"SLURM_PROCID", "SLURM_NTASKS", "srun"}};
    // A rank with no size beside it: used with --size, else refused (N processes that each
    // believed they were alone would each render everything).
    const EnvSource* rankWithoutSize = nullptr;
    for (const auto& s : sources) {
        auto r = get(s.rank);
        auto n = get(s.size);
        if (r && !n && !rankWithoutSize) rankWithoutSize = &s;
        if (!r || !n) continue;
        auto rv = parseInt(*r, s.rank);
        if (!rv) return rv.error();
        auto nv = parseInt(*n, s.size);
        if (!nv) return nv.error();
        rank = *rv;
        size = *nv;
        source = s.name;
        break;
    }
    if (!rank && rankWithoutSize && !o.rank) {
        const EnvSource& s = *rankWithoutSize;
        if (!o.size && o.hostFile.empty())
            return fail(s.rank, " is set but no variable gives the number of processes (", s.size,
                        s.size == std::string_view("PMIX_SIZE")
                            ? ", OMPI_COMM_WORLD_SIZE, PMI_SIZE, SLURM_NTASKS"
                            : "",
                        "): pass --size N");
        auto rv = parseInt(*get(s.rank), s.rank);
        if (!rv) return rv.error();
        rank = *rv;
        source = s.name;
    }
    bool fromLauncher = source == "launch";

    std::vector<HostPort> hosts;
    if (!o.hostFile.empty()) {
        auto h = readHostFile(o.hostFile);
        if (!h) return h.error();
        hosts = std::move(*h);
        if (!o.size && !size) size = int(hosts.size());
        source = source == "single" ? "hostfile" : source + "+hostfile";
    }
    if (o.rank) {
        rank = o.rank;
        if (source == "single") source = "explicit";
    }
    if (o.size) size = o.size;
    if (!size) size = 1;
    if (!rank) {
        if (*size > 1) return fail("cluster of ", *size, " processes but no rank: pass --rank or start "
                                   "under vmdsm launch, mpirun or srun");
        rank = 0;
    }
    if (*size < 1) return fail("cluster size ", *size, " is not positive");
    if (*rank < 0 || *rank >= *size) return fail("rank ", *rank, " is outside 0..", *size - 1);
    if (!hosts.empty() && int(hosts.size()) != *size)
        return fail("host file ", o.hostFile, " lists ", hosts.size(), " hosts for ", *size, " ranks");
    c.rank = *rank;
    c.size = *size;
    c.source = source;
    c.hostFile = hosts;

    // Where this rank listens.
    if (!o.listen.empty()) {
        auto l = HostPort::parse(o.listen, true);
        if (!l) return fail("--listen: ", l.message());
        c.listen = *l;
    } else if (auto h = get(env_name::kListenHost)) {
        c.listen = HostPort{*h, 0};
    }
    if (!hosts.empty()) {
        c.listen.port = hosts[c.rank].port;
        if (o.listen.empty()) c.listen.host = hosts[c.rank].host;
        c.coordinator = hosts[0];
    }

    // Where rank 0 is.
    if (!o.coordinator.empty()) {
        auto co = HostPort::parse(o.coordinator);
        if (!co) return fail("--coordinator: ", co.message());
        c.coordinator = *co;
        if (c.rank == 0) c.listen = *co;  // rank 0 listens where the others will look
    } else if (auto co = get(env_name::kCoordinator); co && fromLauncher) {
        auto parsed = HostPort::parse(*co);
        if (!parsed) return fail(env_name::kCoordinator, ": ", parsed.message());
        c.coordinator = *parsed;
    }
    if (fromLauncher && c.rank == 0) {
        if (auto fd = get(env_name::kListenFd)) {
            auto v = parseInt(*fd, env_name::kListenFd);
            if (!v) return v.error();
            c.listenFd = *v;
        }
    }
    c.rendezvousFile = o.rendezvousFile;
    if (c.size > 1 && c.rank > 0 && !c.coordinator && c.rendezvousFile.empty())
        return fail("rank ", c.rank, " of ", c.size, " cannot find rank 0: pass --coordinator "
                    "HOST:PORT, --rendezvous FILE or --hostfile FILE");

    // The secret.
    if (!o.secretFile.empty()) {
        auto s = readSecretFile(o.secretFile);
        if (!s) return s.error();
        c.secret = std::move(*s);
    } else if (auto fdText = get(env_name::kSecretFd)) {
        auto fd = parseInt(*fdText, env_name::kSecretFd);
        if (!fd) return fd.error();
        auto s = readSecretFd(*fd);
        if (!s) return s.error();
        c.secret = std::move(*s);
        ::fcntl(*fd, F_SETFD, FD_CLOEXEC);  // do not hand it on to programs we start
    } else if (auto path = get(env_name::kSecretFile)) {
        auto s = readSecretFile(*path);
        if (!s) return s.error();
        c.secret = std::move(*s);
    }
    if (c.size > 1 && c.secret.empty())
        return fail("a cluster of ", c.size, " processes needs a shared secret: pass --secret-file "
                    "FILE (e.g. head -c 32 /dev/urandom > FILE; chmod 600 FILE) or start under "
                    "vmdsm launch, which makes one");
    return c;
}

}  // namespace vmdsm::net
