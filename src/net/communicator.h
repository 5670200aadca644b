// Communicator: vmdsm's message layer over TCP (docs/design.md, "Net"; the paper §3, Figure 3).
//
// WHAT IT OWNS. Per process one Communicator: the connections to every other rank (a full mesh
// of TCP connections with TCP_NODELAY, each authenticated with the shared secret, auth.h), plus
// `channelsPerPeer` extra "direct channels" to every peer (see below), and one event-loop thread
// ("vmdsm-net") that owns an io_uring ring, receives on every connection, runs the handlers and
// drains send queues. The loop decodes each completion's user_data (connection index, operation)
// and handles it on its own, as liburing's examples do. An eventfd wakes it for shutdown and for
// sends handed over by other threads.
//
// LIFETIME. Construct, registerType() every message type (both sides must register the same
// types with the same bounds), optionally onPeerLost(), then join(): it connects the mesh,
// authenticates it and starts the loop. Frames that peers send before our loop runs wait in the
// kernel, so no message meets a missing handler. stop() (or the destructor) says Bye to every
// peer, flushes send queues for up to `stopFlushTimeout`, closes everything, joins the loop
// thread and fails every pending request. Registration after join() is refused.
//
// THREADS. After join(), send(), request(), call(), reply(), barrier(), stats() and peerAlive()
// are safe from any thread. Handlers, reply callbacks and the peer-lost callback run on the loop
// thread, one at a time; they must not block for long (the loop receives nothing meanwhile) and
// must not call call() or barrier() (refused with an error: they would wait for the very thread
// they run on). Sending from a handler never blocks: if the peer's queue is full it fails at once.
//
// MESSAGES. A frame is a 16-byte header (type, length, flags, request id; wire.h) and a body.
// Every header is validated against the registered type table before anything is allocated or
// dispatched; a malformed, truncated or oversized frame closes that connection with a logged
// reason; the process lives. A message's body passed to a handler is valid only during the
// call. Bodies of different messages never interleave on a connection: one writer at a time
// owns a connection's socket (its mutex decides), and a message is written whole or queued whole.
//
// SENDING. send() copies nothing when it can: if nobody else is writing to the connection, the
// calling thread writes the header and all body buffers with one sendmsg(MSG_DONTWAIT)
// (scatter/gather, like the paper's sendmsg). If the socket is full mid-message, that thread
// keeps the connection and waits for space itself (poll, up to its timeout), still writing
// straight from the caller's buffers, as a blocking send would; meanwhile other senders append a
// copy of their frame to the connection's send queue, which the loop sends afterwards with
// io_uring. The loop thread never waits: what the socket does not take from a handler is
// queued. The queue is bounded (`sendQueueBytes` per connection): a sender that finds it full
// waits up to its timeout and then gets an error naming the peer; nothing is buffered without
// bound. If the timeout passes mid-message, the rest of that message is queued (a frame is never
// cut) and send() returns OK. When send() returns OK the caller's buffers may be reused at once.
//
// REQUEST/REPLY. A request carries a fresh non-zero id; the handler answers with reply(msg, …)
// (or later, with the ReplyAddress kept from msg). A reply's body may land straight in memory
// the requester names (RequestOptions::replyInto): the loop receives it there, copying only the
// bytes that arrived in its staging buffer behind the header (at most recvStagingBytes - 16). A
// request ends exactly once: with the reply, with the peer's error reply (replyError), when the
// timeout passes, when the peer disappears, or when the Communicator stops. Until it has ended,
// the replyInto memory must stay valid; after it ended nothing writes to it any more.
//
// LATENCY CHOICES (measured in docs/net.md). On these 2-core VMs waking a thread on the other
// core costs tens of microseconds, so the paths avoid hand-offs between threads:
//   * send() writes from the caller's thread; the loop is only involved when another thread
//     holds the socket or a handler's reply does not fit in it.
//   * call() has two paths. kLoop: the loop receives the reply and wakes the caller (two wake-ups
//     on the requesting side: the loop, then the caller). kDirect: the caller takes one of the
//     peer's direct channels -- a separate authenticated connection reserved for blocking calls
//     -- writes the request and blocks in recv() on that socket itself, so the kernel wakes the
//     caller directly when the reply arrives and the reply body is received in place with no
//     staging copy at all. The peer's loop serves direct channels like any other connection. A
//     page-fault handler asking for a brick should use call() with kAuto (direct when a channel
//     is free, otherwise the loop path).
//   * `waitSpin` lets a caller spin briefly before sleeping on the loop path; `loopSpin` lets
//     the loop poll its completion queue before sleeping. Both default to 0 (these machines
//     have 2 cores shared by several processes; spinning steals them).
//
// FAILURE. A peer whose mesh connection closes (EOF, reset, keepalive timeout, malformed frame)
// is reported once to the onPeerLost callback; requests pending on it fail, its direct channels
// are shut down, and sends to it fail. A peer that said Bye (stopped in order) is reported with
// reason "left". Nothing is retried or reconnected.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "net/bootstrap.h"
#include "net/stats.h"
#include "net/wire.h"
#include "base/result.h"

namespace vmdsm::net {

// One piece of a message body (scatter/gather).
struct ConstBuffer {
    const void* data = nullptr;
    size_t size = 0;

    ConstBuffer() = default;
    ConstBuffer(const void* d, size_t n) : data(d), size(n) {}
    ConstBuffer(std::span<const std::byte> s) : data(s.data()), size(s.size()) {}
};
using Buffers = std::span<const ConstBuffer>;

// A trivially copyable value as a body piece.
template <typename T>
    requires std::is_trivially_copyable_v<T>
ConstBuffer asBuffer(const T& v) {
    return ConstBuffer(&v, sizeof(T));
}

// Where a reply goes: kept from a Message to answer after the handler returned.
struct ReplyAddress {
    int peer = -1;
    uint32_t connection = 0;  // the connection the request came on (mesh or a direct channel)
    uint64_t requestId = 0;
};

struct Message {
    int peer = -1;  // sender's rank
    MessageType type = 0;
    uint64_t requestId = 0;            // non-zero: the sender waits for a reply
    std::span<const std::byte> body;   // valid only during the handler call
    ReplyAddress from;
};

using Handler = std::function<void(const Message&)>;
using PeerLostCallback = std::function<void(int peer, std::string_view reason)>;
// Receives one log line (no trailing newline). Called from any thread; must be thread-safe.
using LogSink = std::function<void(std::string_view line)>;

struct Reply {
    MessageType type = 0;
    size_t size = 0;                 // body bytes
    std::vector<std::byte> body;     // the body, unless it went to RequestOptions::replyInto
};

struct RequestOptions {
    std::chrono::milliseconds timeout{10000};
    // Optional destination of the reply's body; a longer reply fails the request with an
    // error (the body is then discarded and the connection stays up).
    void* replyInto = nullptr;
    size_t replyCapacity = 0;
};

enum class CallPath : uint8_t {
    kAuto,    // a free direct channel to the peer if there is one, otherwise kLoop
    kLoop,    // the loop receives the reply and wakes the caller
    kDirect,  // wait for one of the peer's direct channels; error if it has none that work
};

struct CallOptions : RequestOptions {
    CallPath path = CallPath::kAuto;
};

using ReplyCallback = std::function<void(Result<Reply>)>;

struct CommunicatorOptions {
    size_t sendQueueBytes = size_t(4) << 20;         // per connection
    std::chrono::milliseconds sendTimeout{10000};    // how long send() waits for queue space
    size_t recvStagingBytes = 4096;                  // per connection (>= 256)
    int channelsPerPeer = 1;                         // direct channels this rank opens per peer
    unsigned ringEntries = 256;
    std::chrono::microseconds loopSpin{0};
    std::chrono::microseconds waitSpin{0};
    std::chrono::milliseconds joinTimeout{30000};
    std::chrono::milliseconds handshakeTimeout{5000};
    std::chrono::milliseconds stopFlushTimeout{2000};
    // TCP keepalive and TCP_USER_TIMEOUT so a silent dead peer is noticed (seconds).
    int keepAliveSeconds = 10;
    LogSink log;  // default: stderr, "vmdsm net[rank]: …"
};

// The handle of a request in flight (requestAsync). Movable; wait() once.
class PendingReply {
public:
    struct State;
    PendingReply() = default;
    explicit PendingReply(std::shared_ptr<State> s) : state_(std::move(s)) {}

    uint64_t id() const;
    bool ready() const;
    // Blocks until the request ended (the Communicator enforces the timeout).
    Result<Reply> wait();

private:
    std::shared_ptr<State> state_;
};

class Communicator {
public:
    explicit Communicator(CommunicatorOptions options = {});
    ~Communicator();
    Communicator(const Communicator&) = delete;
    Communicator& operator=(const Communicator&) = delete;

    // ---- before join(), from one thread ----

    // type in [kFirstUserType, kMaxMessageType]; maxBodyBytes bounds what may be received.
    // A type without handler may only arrive as a reply; a non-reply frame of it closes the
    // connection.
    Status registerType(MessageType type, std::string_view name, uint32_t maxBodyBytes,
                        Handler handler = {});
    void onPeerLost(PeerLostCallback callback);

    // Connects and authenticates the mesh and the direct channels, then starts the loop.
    // Blocks until all peers are connected or options.joinTimeout passes. The error's code says
    // why a join failed: kTimeout when it timed out waiting for peers, and then the message
    // names them: "…; never heard from rank 2 (host:port in the host file); connected: rank 1
    // at host:port" (addresses as far as this rank knows them: rank 0 learns a peer's from its
    // registration, the others from the peer table; else cluster.hostFile's); kAuth when the
    // secrets differ; kNotFound when no rank 0 answered at its address.
    Status join(const ClusterConfig& cluster);

    // ---- after join(), from any thread ----

    int rank() const { return rank_; }
    int size() const { return size_; }
    bool peerAlive(int peer) const;
    // Gives up on a peer that is still connected but no longer useful (a worker the supervisor
    // found hung, docs/reliability.md): its mesh connection and direct channels are closed and
    // it is handled exactly as a peer whose connection broke (FAILURE above: onPeerLost with
    // `reason`, pending requests fail, later sends fail). Returns at once; the loop thread does
    // the closing, so peerAlive() may say true for a moment after. Idempotent; a peer already
    // lost is left alone.
    void dropPeer(int peer, std::string_view reason);

    // One-way message. timeout: how long to wait for queue space (default options.sendTimeout;
    // zero on the loop thread).
    Status send(int peer, MessageType type, Buffers body);
    Status send(int peer, MessageType type, Buffers body, std::chrono::milliseconds timeout);
    Status send(int peer, MessageType type, std::span<const std::byte> body);

    // Asynchronous request; on OK `done` runs exactly once on the loop thread; on error it
    // never runs.
    Status request(int peer, MessageType type, Buffers body, const RequestOptions& options,
                   ReplyCallback done);
    // Asynchronous request with a handle to wait on (e.g. several bricks at once).
    Result<PendingReply> requestAsync(int peer, MessageType type, Buffers body,
                                      const RequestOptions& options = {});
    // Blocking request; not from the loop thread.
    Result<Reply> call(int peer, MessageType type, Buffers body, const CallOptions& options = {});

    // Answers a request (msg.requestId != 0) on the connection it came from.
    Status reply(const Message& request, MessageType type, Buffers body);
    Status reply(const ReplyAddress& to, MessageType type, Buffers body);
    Status replyError(const ReplyAddress& to, std::string_view reason);

    // Returns when every rank called barrier() as often as this one, or fails on timeout or a
    // lost peer. Not from the loop thread.
    Status barrier(std::chrono::milliseconds timeout = std::chrono::milliseconds(30000));

    NetStats stats() const;

    // Bye, flush, close, join the loop; idempotent. Not from the loop thread.
    void stop();

    struct Impl;

private:
    CommunicatorOptions options_;
    int rank_ = 0;
    int size_ = 1;
    std::unique_ptr<Impl> impl_;
};

}  // namespace vmdsm::net
