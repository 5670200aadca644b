// Harness: the acceptor's side of the handshake (net/auth.h acceptHandshake) against a hostile
// connector. The input is everything the connector sends, written into one end of a socketpair
// that is then shut for writing, so the acceptor reads the input and then end-of-stream and
// never waits for its deadline. Byte 0 chooses the cluster size (2..8) and the acceptor's rank;
// the secret is fixed. The acceptor's nonce is random, so no input passes the proof: what is
// fuzzed is the framing, the Hello and the checks before the MACs. Every refusal is an error
// value; nothing may crash, hang or leak (descriptors included).
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "net/auth.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm::net;
    if (size < 1 || size > 64 * 1024) return 0;  // the socket buffer holds the whole input
    const int ranks = 2 + data[0] % 7;
    const int rank = (data[0] / 7) % ranks;
    int fds[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) std::abort();
    size_t off = 1;
    while (off < size) {
        const ssize_t n = ::write(fds[1], data + off, size - off);
        if (n <= 0) std::abort();
        off += size_t(n);
    }
    ::shutdown(fds[1], SHUT_WR);
    static const uint8_t kSecret[] = "fuzzing secret, 32 bytes long..";
    auto r = acceptHandshake(fds[0], kSecret, rank, ranks,
                             std::chrono::steady_clock::now() + std::chrono::seconds(5));
    if (r) std::abort();  // a proof that verifies without the nonce: impossible
    ::close(fds[0]);
    ::close(fds[1]);
    return 0;
}
