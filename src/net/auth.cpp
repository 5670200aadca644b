#include "net/auth.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <sys/random.h>

#include <cerrno>
#include <cstring>

#include "net/socket.h"

namespace vmdsm::net {

namespace {

constexpr char kMagic[8] = {'V', 'M', 'D', 'S', 'M', 'N', 'E', 'T'};
constexpr std::string_view kAcceptorLabel = "vmdsm-net-v1 acceptor";
constexpr std::string_view kConnectorLabel = "vmdsm-net-v1 connector";

void put32(std::byte* p, uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = std::byte(v >> (8 * i));
}
uint32_t get32(const std::byte* p) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(p[i]) << (8 * i);
    return v;
}

std::span<const std::byte> bytesOf(std::string_view s) {
    return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

Mac labelledMac(std::span<const uint8_t> secret, std::string_view label,
                std::span<const std::byte> hello, const Nonce& nonce) {
    std::span<const std::byte> parts[] = {
        bytesOf(label), hello, {reinterpret_cast<const std::byte*>(nonce.data()), nonce.size()}};
    return hmacSha256(secret, parts);
}

TypeTable makeHandshakeTypes() {
    TypeTable t;
    t.add(wire_type::kHello, "hello", kHelloBytes);
    t.add(wire_type::kChallenge, "challenge", kChallengeBytes);
    t.add(wire_type::kProof, "proof", kProofBytes);
    t.add(wire_type::kWelcome, "welcome", 0);
    return t;
}

Result<std::vector<std::byte>> expectFrame(int fd, MessageType type, size_t length,
                                           Deadline deadline, const char* what) {
    std::vector<std::byte> body;
    auto h = readFrame(fd, handshakeTypes(), body, deadline);
    if (!h) return fail(what, ": ", h.message());
    if (h->type != type || h->length != length || h->flags != 0)
        return fail(what, ": unexpected message type ", h->type, " of ", h->length, " bytes");
    return body;
}

}  // namespace

std::array<std::byte, kHelloBytes> encodeHello(const Hello& h) {
    std::array<std::byte, kHelloBytes> b{};
    std::memcpy(b.data(), kMagic, 8);
    put32(b.data() + 8, h.clusterSize);
    put32(b.data() + 12, uint32_t(h.fromRank));
    put32(b.data() + 16, uint32_t(h.toRank));
    b[20] = std::byte(h.purpose);
    b[21] = std::byte(h.channelIndex);
    std::memcpy(b.data() + 24, h.nonce.data(), h.nonce.size());
    return b;
}

Result<Hello> decodeHello(std::span<const std::byte> body) {
    if (body.size() != kHelloBytes) return fail("hello of ", body.size(), " bytes");
    if (std::memcmp(body.data(), kMagic, 8) != 0) return fail("hello without the vmdsm magic");
    Hello h;
    h.clusterSize = get32(body.data() + 8);
    h.fromRank = int32_t(get32(body.data() + 12));
    h.toRank = int32_t(get32(body.data() + 16));
    uint8_t purpose = uint8_t(body[20]);
    if (purpose != uint8_t(ConnectionPurpose::kMesh) && purpose != uint8_t(ConnectionPurpose::kChannel))
        return fail("hello with unknown purpose ", int(purpose));
    h.purpose = ConnectionPurpose(purpose);
    h.channelIndex = uint8_t(body[21]);
    if (body[22] != std::byte{0} || body[23] != std::byte{0}) return fail("hello with reserved bytes set");
    std::memcpy(h.nonce.data(), body.data() + 24, h.nonce.size());
    return h;
}

Mac hmacSha256(std::span<const uint8_t> key, std::span<const std::span<const std::byte>> parts) {
    // The inputs are small (under 200 bytes); one contiguous buffer keeps to the one-shot API.
    std::vector<unsigned char> data;
    for (auto p : parts) {
        auto* b = reinterpret_cast<const unsigned char*>(p.data());
        data.insert(data.end(), b, b + p.size());
    }
    Mac mac{};
    unsigned int len = 0;
    HMAC(EVP_sha256(), key.data(), int(key.size()), data.data(), data.size(), mac.data(), &len);
    return mac;
}

Mac acceptorMac(std::span<const uint8_t> secret, std::span<const std::byte> helloBody,
                const Nonce& acceptorNonce) {
    return labelledMac(secret, kAcceptorLabel, helloBody, acceptorNonce);
}

Mac connectorMac(std::span<const uint8_t> secret, std::span<const std::byte> helloBody,
                 const Nonce& acceptorNonce) {
    return labelledMac(secret, kConnectorLabel, helloBody, acceptorNonce);
}

bool macEqual(const Mac& a, const Mac& b) { return CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0; }

Nonce randomNonce() {
    Nonce n{};
    size_t got = 0;
    while (got < n.size()) {
        ssize_t r = ::getrandom(n.data() + got, n.size() - got, 0);
        if (r > 0) got += size_t(r);
        // EINTR: retry. getrandom(2) cannot otherwise fail for 32 bytes once the pool is ready.
    }
    return n;
}

const TypeTable& handshakeTypes() {
    static const TypeTable table = makeHandshakeTypes();
    return table;
}

Status connectHandshake(int fd, std::span<const uint8_t> secret, const Hello& hello,
                        Deadline deadline) {
    auto helloBody = encodeHello(hello);
    MessageHeader h;
    h.type = wire_type::kHello;
    VMDSM_TRY(writeFrame(fd, h, helloBody, deadline));
    auto challenge =
        expectFrame(fd, wire_type::kChallenge, kChallengeBytes, deadline, "waiting for the challenge");
    if (!challenge) return challenge.error();
    Nonce na;
    Mac macA;
    std::memcpy(na.data(), challenge->data(), na.size());
    std::memcpy(macA.data(), challenge->data() + na.size(), macA.size());
    if (!macEqual(macA, acceptorMac(secret, helloBody, na))) {
        return fail(ErrorCode::kAuth, "rank ", hello.toRank,
                    " failed to prove it holds the cluster secret (is the secret the same on "
                    "every rank?)");
    }
    Mac macC = connectorMac(secret, helloBody, na);
    h.type = wire_type::kProof;
    VMDSM_TRY(writeFrame(fd, h, {reinterpret_cast<const std::byte*>(macC.data()), macC.size()},
                         deadline));
    auto welcome = expectFrame(fd, wire_type::kWelcome, 0, deadline,
                               "waiting for the welcome (is the secret the same on every rank?)");
    if (!welcome) {
        Error e = welcome.error();
        e.code = ErrorCode::kAuth;
        return e;
    }
    return {};
}

Result<ReceivedHello> acceptHello(int fd, int myRank, int clusterSize, Deadline deadline) {
    auto helloBody = expectFrame(fd, wire_type::kHello, kHelloBytes, deadline, "waiting for hello");
    if (!helloBody) return helloBody.error();
    auto hello = decodeHello(*helloBody);
    if (!hello) return hello.error();
    if (hello->toRank != myRank || hello->clusterSize != uint32_t(clusterSize) ||
        hello->fromRank < 0 || hello->fromRank >= clusterSize || hello->fromRank == myRank)
        return fail("hello from rank ", hello->fromRank, " of ", hello->clusterSize, " to rank ",
                    hello->toRank, " does not fit this cluster (rank ", myRank, " of ",
                    clusterSize, ")");
    return ReceivedHello{*hello, std::move(*helloBody)};
}

Result<Hello> finishAcceptHandshake(int fd, std::span<const uint8_t> secret,
                                    const ReceivedHello& received, Deadline deadline) {
    const Hello& hello = received.hello;
    Nonce na = randomNonce();
    Mac macA = acceptorMac(secret, received.body, na);
    std::byte challenge[kChallengeBytes];
    std::memcpy(challenge, na.data(), na.size());
    std::memcpy(challenge + na.size(), macA.data(), macA.size());
    MessageHeader h;
    h.type = wire_type::kChallenge;
    VMDSM_TRY(writeFrame(fd, h, challenge, deadline));
    auto proof = expectFrame(fd, wire_type::kProof, kProofBytes, deadline, "waiting for the proof");
    if (!proof) return proof.error();
    Mac macC;
    std::memcpy(macC.data(), proof->data(), macC.size());
    if (!macEqual(macC, connectorMac(secret, received.body, na)))
        return fail(ErrorCode::kAuth, "connection claiming to be rank ", hello.fromRank,
                    " failed authentication (wrong secret)");
    h.type = wire_type::kWelcome;
    VMDSM_TRY(writeFrame(fd, h, {}, deadline));
    return hello;
}

Result<Hello> acceptHandshake(int fd, std::span<const uint8_t> secret, int myRank,
                              int clusterSize, Deadline deadline) {
    auto received = acceptHello(fd, myRank, clusterSize, deadline);
    if (!received) return received.error();
    return finishAcceptHandshake(fd, secret, *received, deadline);
}

}  // namespace vmdsm::net
