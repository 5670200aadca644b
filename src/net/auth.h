// Authentication of a connection: mutual HMAC-SHA256 challenge-response over the shared secret
// (docs/design.md, "Net": peers authenticate before any other message counts).
//
//   connector -> acceptor  Hello      magic "VMDSMNET", cluster size, from rank, to rank, purpose,
//                                     channel index, 32-byte nonce Nc
//   acceptor -> connector  Challenge  32-byte nonce Na, MAC_a = HMAC(secret, "acceptor" | Hello | Na)
//   connector -> acceptor  Proof      MAC_c = HMAC(secret, "connector" | Hello | Na)
//   acceptor -> connector  Welcome    (empty)
//
// Both sides prove they hold the secret on a nonce the other side picked, so recorded traffic
// cannot be replayed and a reflected message does not verify (the role label differs). The MACs
// cover the whole Hello, so rank, size and purpose cannot be altered in flight. The traffic
// after the handshake is not encrypted or MACed: the threat this stops is a stray or foreign
// process joining or speaking to the cluster, not an attacker on the wire (use a private
// network or a tunnel for that; docs/net.md).
//
// During the handshake only these four types, each with a small fixed body, are accepted, so an
// unauthenticated peer can make us allocate nothing beyond the connection's fixed buffers. The
// blocking functions below run during join() with a deadline; they never read past the
// handshake's last byte, so frames that follow stay in the socket for the event loop.
//
// All functions are thread-safe (no shared state).
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "net/wire.h"
#include "base/result.h"

namespace vmdsm::net {

using Mac = std::array<uint8_t, 32>;
using Nonce = std::array<uint8_t, 32>;

enum class ConnectionPurpose : uint8_t { kMesh = 1, kChannel = 2 };

struct Hello {
    uint32_t clusterSize = 0;
    int32_t fromRank = -1;
    int32_t toRank = -1;
    ConnectionPurpose purpose = ConnectionPurpose::kMesh;
    uint8_t channelIndex = 0;
    Nonce nonce{};
};

inline constexpr size_t kHelloBytes = 56;
inline constexpr size_t kChallengeBytes = 64;
inline constexpr size_t kProofBytes = 32;

std::array<std::byte, kHelloBytes> encodeHello(const Hello& h);
// Fails on a wrong magic, an unknown purpose or a wrong length.
Result<Hello> decodeHello(std::span<const std::byte> body);

Mac hmacSha256(std::span<const uint8_t> key, std::span<const std::span<const std::byte>> parts);
Mac acceptorMac(std::span<const uint8_t> secret, std::span<const std::byte> helloBody,
                const Nonce& acceptorNonce);
Mac connectorMac(std::span<const uint8_t> secret, std::span<const std::byte> helloBody,
                 const Nonce& acceptorNonce);
bool macEqual(const Mac& a, const Mac& b);  // constant time
Nonce randomNonce();

// The type table of the handshake phase (Hello, Challenge, Proof, Welcome with exact bounds).
const TypeTable& handshakeTypes();

using Deadline = std::chrono::steady_clock::time_point;

// Blocking handshakes on a connected socket. The acceptor checks that hello.toRank == myRank
// and hello.clusterSize == clusterSize and returns the verified Hello.
// A failure that shows the two sides hold different secrets has code ErrorCode::kAuth: for the
// connector, the acceptor's proof did not verify or it hung up right after our proof; for the
// acceptor, the connector's proof did not verify.
Status connectHandshake(int fd, std::span<const uint8_t> secret, const Hello& hello,
                        Deadline deadline);
Result<Hello> acceptHandshake(int fd, std::span<const uint8_t> secret, int myRank,
                              int clusterSize, Deadline deadline);

// acceptHandshake in its two steps, so that a caller serving many handshakes at once can tell a
// connection that has not yet sent a whole Hello (a stranger, a slowloris: the first to evict,
// mesh_join.cpp) from one that is answering a challenge. acceptHello reads and checks the Hello
// as acceptHandshake does; finishAcceptHandshake sends the challenge and verifies the proof.
struct ReceivedHello {
    Hello hello;
    std::vector<std::byte> body;  // the Hello as received, which both MACs cover
};
Result<ReceivedHello> acceptHello(int fd, int myRank, int clusterSize, Deadline deadline);
Result<Hello> finishAcceptHandshake(int fd, std::span<const uint8_t> secret,
                                    const ReceivedHello& received, Deadline deadline);

}  // namespace vmdsm::net
