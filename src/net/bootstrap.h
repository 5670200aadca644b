// Bootstrap: who am I (rank), how many are we (size), where is everybody, and which secret
// proves membership (docs/design.md, "Launch"). The transport is always our TCP layer; only the way
// the processes were started differs:
//
//   (a) `vmdsm launch --nodes N -- CMD…` (local_launcher.h) sets VMDSM_RANK, VMDSM_SIZE,
//       VMDSM_COORDINATOR (rank 0's host:port), VMDSM_LISTEN_HOST, VMDSM_SECRET_FD (an inherited
//       memfd holding the secret) and, for rank 0 only, VMDSM_LISTEN_FD (a socket the launcher
//       already bound to an ephemeral port, so no port is guessed and none can race).
//   (b) mpirun (OMPI_COMM_WORLD_RANK / OMPI_COMM_WORLD_SIZE) or srun (SLURM_PROCID /
//       SLURM_NTASKS). Rank 0's address comes from --coordinator HOST:PORT (rank 0 binds it), or
//       from --rendezvous FILE on a shared file system: rank 0 binds an ephemeral port and writes
//       "host:port" to FILE atomically (write to a temporary name, fsync, rename); the others
//       poll FILE until it appears or the join timeout passes.
//   (c) --hostfile FILE: line r is rank r's host:port (blank lines and '#' comments skipped);
//       rank 0's line is the coordinator; the rank comes from --rank or (a)/(b); the size is the
//       number of lines unless given.
//
// Precedence: explicit options (--rank/--size/--coordinator/--hostfile) over the launcher's
// variables over OpenMPI's over Slurm's. No option means a cluster of one.
//
// The secret: --secret-file F (at least 16 bytes, the file must not be readable by group or
// others), else VMDSM_SECRET_FD, else VMDSM_SECRET_FILE. A cluster of more than one process
// without a secret is refused: peers must authenticate (auth.h).
//
// Listening addresses are explicit: --listen HOST[:PORT], default 127.0.0.1 port 0 (loopback,
// ephemeral). A wildcard listen host (0.0.0.0) is advertised to the peers as the local address
// of this rank's connection to rank 0.
//
// All functions are thread-safe (they read the environment through the Environment given).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.h"

namespace vmdsm::net {

struct HostPort {
    std::string host;
    uint16_t port = 0;

    std::string toString() const;  // "host:port" ("[v6]:port" for IPv6 literals)
    // "host:port", "[v6]:port" or, with allowNoPort, just "host" (port 0).
    static Result<HostPort> parse(std::string_view text, bool allowNoPort = false);
    bool operator==(const HostPort&) const = default;
};

// Everything join() needs. Filled by resolveCluster() or by hand (tests, benchmarks).
struct ClusterConfig {
    int rank = 0;
    int size = 1;
    HostPort listen{"127.0.0.1", 0};      // this rank's listening address
    int listenFd = -1;                     // an already-bound listening socket to use instead
    std::optional<HostPort> coordinator;   // rank 0's address (needed by ranks > 0 unless
                                           // rendezvousFile is set)
    std::string rendezvousFile;            // rank 0 publishes its address here; others poll
    std::vector<uint8_t> secret;           // the cluster's shared secret
    std::string source = "single";         // "launch", "mpirun", "srun", "hostfile", "explicit"
    std::vector<HostPort> hostFile;        // every rank's address from a host file, if there
                                           // was one (join() names a missing rank by it)
};

// What a subcommand's command line said (see app/net_options.h for the flags).
struct BootstrapOptions {
    std::optional<int> rank;
    std::optional<int> size;
    std::string coordinator;     // HOST:PORT of rank 0
    std::string rendezvousFile;  // FILE on a shared file system
    std::string hostFile;        // one host:port per rank
    std::string listen;          // HOST[:PORT]; default 127.0.0.1:0
    std::string secretFile;
};

// Reads environment variables; tests pass their own.
using Environment = std::function<const char*(const char* name)>;
Environment processEnvironment();

Result<ClusterConfig> resolveCluster(const BootstrapOptions& options,
                                     const Environment& env = processEnvironment());

// Host file: one host:port per rank.
Result<std::vector<HostPort>> readHostFile(const std::string& path);

// Rendezvous file: written atomically by rank 0, polled by the others until `timeout`.
Status writeRendezvousFile(const std::string& path, const HostPort& address);
Result<HostPort> readRendezvousFile(const std::string& path);
Result<HostPort> waitForRendezvousFile(const std::string& path, std::chrono::milliseconds timeout);

// Secrets. readSecretFile refuses files readable by group/others and secrets under 16 bytes.
inline constexpr size_t kMinSecretBytes = 16;
Result<std::vector<uint8_t>> readSecretFile(const std::string& path);
Result<std::vector<uint8_t>> readSecretFd(int fd);  // pread from offset 0; does not close fd
Result<std::vector<uint8_t>> generateSecret(size_t bytes = 32);  // getrandom(2)

// Names of the launcher's environment variables (local_launcher.h sets them).
namespace env_name {
inline constexpr const char* kRank = "VMDSM_RANK";
inline constexpr const char* kSize = "VMDSM_SIZE";
inline constexpr const char* kCoordinator = "VMDSM_COORDINATOR";
inline constexpr const char* kListenHost = "VMDSM_LISTEN_HOST";
inline constexpr const char* kListenFd = "VMDSM_LISTEN_FD";
inline constexpr const char* kSecretFd = "VMDSM_SECRET_FD";
inline constexpr const char* kSecretFile = "VMDSM_SECRET_FILE";
}  // namespace env_name

}  // namespace vmdsm::net
