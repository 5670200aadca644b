// The MPI bootstrap (cluster_bootstrap.h), compiled once per MPI implementation found
// (VMDSM_MPI_FLAVOUR names it). MPI_Init, then every rank binds its listening socket and the
// ranks allgather the addresses; rank 0 draws a fresh secret and broadcasts it; MPI_Finalize.
// Nothing of MPI is used after this function returns, and no file is written or read.
// The C API only: without these, Open MPI's mpi.h declares its removed C++ bindings, which
// would need libmpi_cxx.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "app/cluster_bootstrap.h"
#include "net/socket.h"

#ifndef VMDSM_MPI_FLAVOUR
#error "VMDSM_MPI_FLAVOUR must name the MPI implementation (src/app/CMakeLists.txt)"
#endif

namespace vmdsm::app {
namespace {

constexpr int kAddressBytes = 256;
constexpr size_t kSecretBytes = 32;

// The address other hosts reach this one at when --listen is a wildcard: the first IPv4
// address of an interface that is up and not loopback, else loopback (one machine).
std::string outwardAddress() {
    std::string found = "127.0.0.1";
    ifaddrs* list = nullptr;
    if (::getifaddrs(&list) != 0) return found;
    for (ifaddrs* a = list; a; a = a->ifa_next) {
        if (!a->ifa_addr || a->ifa_addr->sa_family != AF_INET) continue;
        if (!(a->ifa_flags & IFF_UP) || (a->ifa_flags & IFF_LOOPBACK)) continue;
        char text[INET_ADDRSTRLEN] = {};
        auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
        if (::inet_ntop(AF_INET, &in->sin_addr, text, sizeof text)) {
            found = text;
            break;
        }
    }
    ::freeifaddrs(list);
    return found;
}

// Ends MPI on every path out, so that mpirun never reports a rank that "exited without
// finalize" as a crash when it only reported an error of ours.
struct MpiSession {
    bool started = false;
    ~MpiSession() {
        int finalized = 0;
        MPI_Finalized(&finalized);
        if (started && !finalized) MPI_Finalize();
    }
};

Result<net::ClusterConfig> resolveThroughMpi(const net::BootstrapOptions& o, int envSize) {
    const std::string flavour = VMDSM_MPI_FLAVOUR;
    MpiSession session;
    int initialized = 0;
    MPI_Initialized(&initialized);
    if (!initialized) {
        if (MPI_Init(nullptr, nullptr) != MPI_SUCCESS)
            return fail("MPI_Init (", flavour, ") failed");
        session.started = true;
    }
    int rank = 0, size = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    if (size != envSize) {
        // A program built for one MPI started by another's launcher initialises as a singleton.
        return fail("this vmdsm is built with ", flavour, ", whose MPI_Init sees a world of ",
                    size, " process", size == 1 ? "" : "es", ", but the launcher's variables say ",
                    envSize, ": it was started by a launcher ", flavour, " does not talk to "
                    "(another MPI's mpirun/mpiexec, or srun without --mpi=pmix/pmi2). Start it "
                    "with ", flavour, "'s launcher, rebuild vmdsm against the launcher's MPI, or "
                    "pass --coordinator or --rendezvous with --secret-file (or set VMDSM_MPI=0)");
    }
    if (o.size && *o.size != size)
        return fail("--size ", *o.size, " but MPI_COMM_WORLD has ", size, " processes");

    net::ClusterConfig c;
    c.rank = rank;
    c.size = size;
    c.source = "mpi";
    if (!o.listen.empty()) {
        auto l = net::HostPort::parse(o.listen, true);
        if (!l) return fail("--listen: ", l.message());
        c.listen = *l;
    }
    if (net::isWildcardHost(c.listen.host)) c.listen.host = outwardAddress();

    // Every rank listens before anybody connects; a failure here is reported by all ranks
    // together (the allgather carries it), so no rank waits for a peer that has given up.
    std::array<char, kAddressBytes> mine{};
    std::string failure;
    net::Fd listener;
    if (auto l = net::listenOn(c.listen); !l) {
        failure = l.message();
    } else if (auto bound = net::localAddress(l->get()); !bound) {
        failure = bound.message();
    } else {
        listener = std::move(*l);
        c.listen.port = bound->port;
        std::snprintf(mine.data(), mine.size(), "+%s", c.listen.toString().c_str());
    }
    if (!failure.empty()) std::snprintf(mine.data(), mine.size(), "-%s", failure.c_str());
    std::vector<char> all(size_t(size) * kAddressBytes);
    MPI_Allgather(mine.data(), kAddressBytes, MPI_CHAR, all.data(), kAddressBytes, MPI_CHAR,
                  MPI_COMM_WORLD);
    std::vector<net::HostPort> addresses;
    for (int r = 0; r < size; ++r) {
        const char* entry = all.data() + size_t(r) * kAddressBytes;
        std::string text(entry, strnlen(entry, kAddressBytes));
        if (text.empty() || text[0] != '+')
            return fail("rank ", r, " could not listen on ", o.listen.empty() ? "127.0.0.1" : o.listen,
                        ": ", text.empty() ? "(no reply)" : text.substr(1));
        auto hp = net::HostPort::parse(text.substr(1));
        if (!hp) return fail("rank ", r, " sent the address '", text.substr(1), "': ", hp.message());
        addresses.push_back(*hp);
    }
    c.coordinator = addresses[0];

    // The secret: a file if one is given (every rank reads its own), else fresh from rank 0.
    if (!o.secretFile.empty()) {
        auto s = net::readSecretFile(o.secretFile);
        if (!s) return s.error();
        c.secret = std::move(*s);
    } else {
        std::array<unsigned char, 1 + kSecretBytes> packet{};
        if (rank == 0) {
            if (auto s = net::generateSecret(kSecretBytes); s && s->size() == kSecretBytes) {
                packet[0] = 1;
                std::memcpy(packet.data() + 1, s->data(), kSecretBytes);
            }
        }
        MPI_Bcast(packet.data(), int(packet.size()), MPI_UNSIGNED_CHAR, 0, MPI_COMM_WORLD);
        if (packet[0] != 1) return fail("rank 0 could not draw a cluster secret (getrandom)");
        c.secret.assign(packet.begin() + 1, packet.end());
        std::memset(packet.data(), 0, packet.size());
    }
    if (MPI_Finalize() != MPI_SUCCESS) return fail("MPI_Finalize (", flavour, ") failed");
    c.listenFd = listener.release();
    return c;
}

}  // namespace

void installMpiBootstrap() { setMpiBootstrap(MpiBootstrap{VMDSM_MPI_FLAVOUR, &resolveThroughMpi}); }

}  // namespace vmdsm::app
