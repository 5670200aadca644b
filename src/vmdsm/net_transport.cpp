#include "vmdsm/net_transport.h"

#include <cstring>
#include <string>
#include <thread>

#include "net/message_limits.h"

namespace vmdsm::dsm {

namespace {
struct RequestBody {
    uint64_t offset;
    uint64_t bytes;
};
static_assert(sizeof(RequestBody) == 16);
}  // namespace

Result<std::unique_ptr<NetTransport>> NetTransport::create(net::Communicator& comm,
                                                           uint32_t maxReplyBytes,
                                                           net::MessageType typeBase) {
    if (maxReplyBytes == 0 || maxReplyBytes > net::limits::kMaxBrickRequestBytes)
        return fail(ErrorCode::kInvalidArgument, "brick transport: replies of ", maxReplyBytes,
                    " bytes (one brick) are outside 1..", net::limits::kMaxBrickRequestBytes,
                    " (kMaxBrickRequestBytes)");
    std::unique_ptr<NetTransport> t(new NetTransport(comm, typeBase, maxReplyBytes));
    NetTransport* self = t.get();
    VMDSM_TRY(comm.registerType(typeBase, "dsm-brick-request", sizeof(RequestBody),
                                [self](const net::Message& m) { self->onRequest(m); }));
    VMDSM_TRY(comm.registerType(net::MessageType(typeBase + 1), "dsm-brick-reply", maxReplyBytes));
    return t;
}

void NetTransport::setServer(ServeFn serve) {
    std::shared_ptr<ServeFn> old;
    {
        std::lock_guard<std::mutex> lk(serveMu_);
        old = std::move(serve_);
        if (serve) serve_ = std::make_shared<ServeFn>(std::move(serve));
    }
    // Wait for requests still being served by the old function (they hold a reference). The
    // lock is never held while serving: a loop serving back-to-back requests would otherwise
    // starve this thread (a cross-core wake-up here takes longer than the gap between requests).
    while (old && old.use_count() > 1) std::this_thread::yield();
}

void NetTransport::onRequest(const net::Message& m) {
    if (m.requestId == 0) return;  // not a request: nothing to answer
    if (m.body.size() != sizeof(RequestBody)) {
        (void)comm_.replyError(m.from, "malformed brick request");
        return;
    }
    RequestBody req;
    std::memcpy(&req, m.body.data(), sizeof req);
    if (req.bytes > maxReplyBytes_) {  // before anything is looked up or queued for it
        (void)comm_.replyError(m.from, "brick request of " + std::to_string(req.bytes) +
                                           " bytes, beyond the limit of one brick (" +
                                           std::to_string(maxReplyBytes_) + " bytes)");
        return;
    }
    std::shared_ptr<ServeFn> serve;
    {
        std::lock_guard<std::mutex> lk(serveMu_);
        serve = serve_;
    }
    if (!serve) {
        (void)comm_.replyError(m.from, "not serving bricks (its DSM is not running)");
        return;
    }
    Result<const uint8_t*> src = (*serve)(req.offset, req.bytes);
    if (!src.ok()) {
        (void)comm_.replyError(m.from, src.message());
        return;
    }
    served_.fetch_add(1, std::memory_order_relaxed);
    const net::ConstBuffer body(*src, size_t(req.bytes));
    // Sent from owned memory (always present) before reply() returns, or copied to the queue.
    (void)comm_.reply(m, net::MessageType(base_ + 1), net::Buffers(&body, 1));
}

Status NetTransport::fetch(int owner, uint64_t offset, void* dst, uint64_t bytes,
                           std::chrono::milliseconds timeout) {
    const RequestBody req{offset, bytes};
    const net::ConstBuffer body = net::asBuffer(req);
    net::CallOptions o;
    o.timeout = timeout;
    o.replyInto = dst;
    o.replyCapacity = size_t(bytes);
    o.path = net::CallPath::kAuto;
    auto r = comm_.call(owner, base_, net::Buffers(&body, 1), o);
    if (!r.ok()) return fail("request to rank ", owner, " for bytes ", offset, "+", bytes, ": ", r.message());
    if (r->size != bytes)
        return fail("rank ", owner, " answered ", r->size, " bytes for a request of ", bytes);
    return {};
}

}  // namespace vmdsm::dsm
