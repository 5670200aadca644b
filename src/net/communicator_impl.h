// Communicator::Impl: the core behind the Communicator facade (communicator.h). It holds what the
// parts share and does what happens on the event-loop thread:
//   mesh_join.h ........... the mesh join / bootstrap (join() calls it, then builds connections)
//   connection.h .......... a connection and its send path (send queue, who writes)
//   event_loop.h .......... the io_uring loop; this Impl is its Client: each completion by
//                           user_data, then deadlines and the stop sequence
//   pending_requests.h .... requests in flight, deadlines, completion
//   direct_channel.h ...... blocking calls on a peer's direct channels
// Here: receive completions and their frames (reply pairing, handler dispatch, Bye, barrier
// messages), closing connections and losing peers, request start, and stop (Bye, flush,
// half-close, drain, close).
//
// THREADS. As communicator.h says. Fields say which thread writes them or what guards them;
// "loop thread" fields are touched only by the loop thread while it runs (and by stop() after
// it ended). Everything fixed by join() (conns, meshOf, the tables) is read-only afterwards.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "base/thread_annotations.h"
#include "net/communicator.h"
#include "net/connection.h"
#include "net/direct_channel.h"
#include "net/event_loop.h"
#include "net/net_log.h"
#include "net/pending_requests.h"
#include "net/stats.h"

namespace vmdsm::net {

struct Communicator::Impl final : EventLoop::Client {
    using Clock = std::chrono::steady_clock;

    explicit Impl(Communicator& o);

    Communicator& owner;
    CommunicatorOptions& opt;
    NetLog log;

    // Registration (before join, by the thread that joins).
    TypeTable table;
    std::vector<Handler> handlers = std::vector<Handler>(size_t(kMaxMessageType) + 1);
    PeerLostCallback peerLost;
    bool joined = false;
    int rank = 0, size = 1;

    // Connections: fixed after join(); indexes are stable and objects live until destruction.
    std::vector<std::unique_ptr<Connection>> conns;
    std::vector<uint32_t> meshOf;  // peer -> mesh connection index (kNoConnection for self)
    DirectChannels channels;       // our ends of the direct channels, by peer
    std::unique_ptr<std::atomic<bool>[]> alive;
    mutable base::Mutex peersMu;
    std::vector<std::string> lostReason GUARDED_BY(peersMu);
    // dropPeer() requests, taken by the loop thread after each batch.
    base::Mutex dropMu;
    std::vector<std::pair<int, std::string>> drops GUARDED_BY(dropMu);

    // Loop and stop.
    EventLoop loop;
    std::atomic<bool> stopRequested{false};
    bool stopping = false;  // loop thread: Bye sent, draining
    bool flushed = false;   // loop thread: queues flushed (or given up), FIN sent
    std::atomic<bool> stopped{false};  // stop() finished
    Clock::time_point stopDeadline;    // loop thread

    PendingRequests requests;

    // Barrier (rank 0 counts arrivals; every rank waits for its release).
    base::Mutex barrierMu;
    base::CondVar barrierCv;
    uint64_t barrierCalls GUARDED_BY(barrierMu) = 0;
    uint64_t barrierReleased GUARDED_BY(barrierMu) = 0;
    std::map<uint64_t, int> barrierArrivals GUARDED_BY(barrierMu);  // rank 0
    bool barrierBroken GUARDED_BY(barrierMu) = false;

    // Counters.
    TrafficCounters traffic;
    SendCounters sendCounters;
    std::atomic<uint64_t> framesRejected{0}, authFailures{0};

    // ---- helpers ----
    bool onLoopThread() const { return loop.onLoopThread(); }
    void count(int peer, MessageType type, int dir, size_t bytes) {
        traffic.count(table, peer, type, TrafficCounters::Direction(dir), bytes);
    }
    DirectCallContext callContext() { return {table, requests, traffic}; }
    Status checkPeer(int peer) const;
    Status checkBody(MessageType type, Buffers body, size_t& total) const;

    // ---- join ----
    Status join(const ClusterConfig& cfg);
    Status startLoop();
    void setUpCounters();

    // ---- sending ----
    Status sendFrame(Connection& c, MessageHeader h, Buffers body, Clock::time_point deadline);
    void handOff(Connection& c) { loop.handOff(c.index); }

    // ---- the loop's client (loop thread) ----
    void onLoopStart() override;
    Clock::time_point nextWake(Clock::time_point now) override;
    void onCompletion(uint32_t conn, LoopOp op, int res) override;
    void onHandOff(uint32_t conn) override { startSend(*conns[conn]); }
    bool afterBatch() override;

    void armRecv(Connection& c);
    void startSend(Connection& c);
    void onRecv(Connection& c, int res);
    void onSend(Connection& c, int res);
    void closeConnection(Connection& c, const char* reason);
    void maybeFinalize(Connection& c);
    void peerGone(int peer, const char* reason);
    void expireDeadlines(Clock::time_point now);
    void beginStop();
    bool drained() const;

    // ---- messages (loop thread) ----
    BodyTarget onHeader(Connection& c, const MessageHeader& h);
    bool onMessage(Connection& c, const MessageHeader& h, std::span<const std::byte> body);
    void onBarrierArrive(uint64_t epoch);
    void releaseBarrier(uint64_t epoch);

    // ---- requests ----
    Result<std::shared_ptr<PendingReply::State>> startRequest(int peer, MessageType type,
                                                              Buffers body,
                                                              const RequestOptions& o,
                                                              ReplyCallback cb);
    void complete(const std::shared_ptr<PendingReply::State>& s, Result<Reply> r) {
        requests.complete(s, std::move(r));
    }
    void failAllPending(const std::string& reason);

    // After a failed join: closes what it opened, so the object stays destructible and inert.
    void unjoin();
    void stop();
};

}  // namespace vmdsm::net
