// NetTransport: BrickTransport over src/net's Communicator. One request type (body: offset and
// length, 16 bytes) and one reply type (the bytes) per channel, so several DSMs (e.g. one per
// timestep) can share a Communicator with different type bases.
//
// Requests are served on the Communicator's loop thread: the serve function returns a pointer
// into owned (always present) memory and the reply is sent straight from there with
// sendmsg (copied into the send queue if the socket is full); nothing is ever sent from a page
// that is not present. A fetch is a blocking Communicator::call with the reply's body received
// straight into the caller's buffer (CallPath::kAuto: a direct channel when one is free, so the
// kernel wakes the faulting handler itself); it ends on the reply, the owner's error, the
// timeout, or the owner's connection closing.
//
// Limits (net/message_limits.h): a request for more than maxReplyBytes (one brick) or
// kMaxBrickRequestBytes is answered with an error naming the limit, before the serve function
// sees it; create() refuses a maxReplyBytes beyond kMaxBrickRequestBytes.
//
// Lifetime: create() before Communicator::join() (types must be registered first); fetch and
// setServer after join. setServer({}) waits for a request being served to finish, so a DSM can
// be destroyed while peers still ask (they get "not serving").
// Thread safety: fetch and setServer from any thread except the Communicator's loop thread.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>

#include "net/communicator.h"
#include "vmdsm/transport.h"

namespace vmdsm::dsm {

class NetTransport final : public BrickTransport {
public:
    // Default type base for the volume's DSM; a second DSM on the same Communicator uses
    // kDefaultTypeBase + 2, and so on.
    static constexpr net::MessageType kDefaultTypeBase = 200;

    // Registers types typeBase (request) and typeBase + 1 (reply, up to maxReplyBytes).
    static Result<std::unique_ptr<NetTransport>> create(net::Communicator& comm,
                                                        uint32_t maxReplyBytes,
                                                        net::MessageType typeBase = kDefaultTypeBase);

    int rank() const override { return comm_.rank(); }
    int size() const override { return comm_.size(); }
    void setServer(ServeFn serve) override;
    Status fetch(int owner, uint64_t offset, void* dst, uint64_t bytes,
                 std::chrono::milliseconds timeout) override;
    std::string describe() const override { return "tcp"; }

    uint64_t requestsServed() const { return served_.load(); }

private:
    NetTransport(net::Communicator& comm, net::MessageType base, uint32_t maxReplyBytes)
        : comm_(comm), base_(base), maxReplyBytes_(maxReplyBytes) {}
    void onRequest(const net::Message& m);

    net::Communicator& comm_;
    net::MessageType base_;
    uint32_t maxReplyBytes_;
    std::mutex serveMu_;  // guards serve_ (never held while serving)
    std::shared_ptr<ServeFn> serve_;
    std::atomic<uint64_t> served_{0};
};

}  // namespace vmdsm::dsm
