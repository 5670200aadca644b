#include "cluster/supervisor.h"

#include <algorithm>
#include <map>

namespace vmdsm::cluster {

namespace {
WorkerCounters newest(const WorkerCounters& a, const WorkerCounters& b) {
    WorkerCounters m;
    auto mx = [](uint64_t x, uint64_t y) { return x > y ? x : y; };
    m.tiles = mx(a.tiles, b.tiles);
    m.busyNs = mx(a.busyNs, b.busyNs);
    m.cells = mx(a.cells, b.cells);
    m.accesses = mx(a.accesses, b.accesses);
    m.hits = mx(a.hits, b.hits);
    m.misses = mx(a.misses, b.misses);
    m.resident = mx(a.resident, b.resident);
    m.faults = mx(a.faults, b.faults);
    m.fetches = mx(a.fetches, b.fetches);
    m.fetchedBytes = mx(a.fetchedBytes, b.fetchedBytes);
    m.missNs = mx(a.missNs, b.missNs);
    m.missCount = mx(a.missCount, b.missCount);
    m.cachedBytes = b.cachedBytes;
    m.evictions = mx(a.evictions, b.evictions);
    m.fallbackFills = mx(a.fallbackFills, b.fallbackFills);
    m.failures = mx(a.failures, b.failures);
    m.netBytesIn = mx(a.netBytesIn, b.netBytesIn);
    m.netBytesOut = mx(a.netBytesOut, b.netBytesOut);
    m.peakRssBytes = mx(a.peakRssBytes, b.peakRssBytes);
    // The current resident figures: of the snapshot with the later peak-or-equal, i.e. b's.
    m.rssBytes = b.rssBytes;
    m.rssAnonBytes = b.rssAnonBytes;
    m.rssFileBytes = b.rssFileBytes;
    m.rssShmemBytes = b.rssShmemBytes;
    return m;
}
}  // namespace

SupervisorCore::SupervisorCore(const SupervisorSetup& setup, std::vector<int> workers, Send send,
                               std::function<void(const std::string&)> log)
    : setup_(setup), live_(std::move(workers)), send_(std::move(send)), log_(std::move(log)) {
    std::sort(live_.begin(), live_.end());
    const int maxRank = live_.empty() ? 0 : live_.back();
    last_.resize(size_t(maxRank) + 1);
    lastAlive_.assign(size_t(maxRank) + 1, std::chrono::steady_clock::now());
}

void SupervisorCore::postAlive(int worker) {
    std::lock_guard lk(mu_);
    if (worker >= 0 && size_t(worker) < lastAlive_.size())
        lastAlive_[size_t(worker)] = std::chrono::steady_clock::now();
}

void SupervisorCore::postResult(int worker, std::span<const std::byte> body) {
    Event e;
    e.worker = worker;
    e.body.assign(body.begin(), body.end());
    {
        std::lock_guard lk(mu_);
        events_.push_back(std::move(e));
    }
    cv_.notify_one();
}

void SupervisorCore::postLost(int worker, const std::string& reason) {
    Event e;
    e.worker = worker;
    e.lost = true;
    e.reason = reason;
    {
        std::lock_guard lk(mu_);
        events_.push_back(std::move(e));
    }
    cv_.notify_one();
}

void SupervisorCore::sendAssignments(uint64_t frame, const std::vector<Assignment>& a) {
    // One message per worker with all of its new tasks.
    std::map<int, std::vector<uint32_t>> per;
    for (const Assignment& x : a) per[x.worker].push_back(x.task);
    for (auto& [w, tasks] : per) {
        const auto body = encodeAssign(frame, tasks);
        if (Status s = send_(w, msg::kAssign, body); !s && log_)
            log_("supervisor: could not send tasks to rank " + std::to_string(w) + ": " +
                 s.message());
        // A failed send means the worker is going away; its peer-lost event re-issues them.
    }
}

void SupervisorCore::markLost(int worker, const std::string& reason, TileScheduler* sched) {
    auto it = std::find(live_.begin(), live_.end(), worker);
    if (it == live_.end()) return;
    live_.erase(it);
    lostReasons_.push_back("rank " + std::to_string(worker) + ": " + reason);
    size_t taken = sched ? sched->workerLost(worker) : 0;
    reissuedTotal_ += taken;
    if (log_)
        log_("supervisor: lost worker rank " + std::to_string(worker) + " (" + reason + "); " +
             std::to_string(taken) + " task(s) re-issued, " + std::to_string(live_.size()) +
             " worker(s) left");
}

Status SupervisorCore::renderFrame(FrameParams params, int numTiles,
                                   const std::function<render::Tile(int)>& tile,
                                   render::Framebuffer& out, FrameRecord& record) {
    auto r = renderFrameCancellable(std::move(params), numTiles, tile, out, record, nullptr);
    if (!r) return r.error();
    return {};
}

Result<SupervisorCore::FrameEnd> SupervisorCore::renderFrameCancellable(
    FrameParams params, int numTiles, const std::function<render::Tile(int)>& tile,
    render::Framebuffer& out, FrameRecord& record, const std::atomic<bool>* cancel) {
    auto cancelled = [cancel] { return cancel && cancel->load(std::memory_order_relaxed); };
    const auto slice = cancel ? std::chrono::milliseconds(5) : std::chrono::milliseconds(200);
    // Lost events that arrived between frames.
    {
        std::unique_lock lk(mu_);
        std::deque<Event> keep;
        while (!events_.empty()) {
            Event e = std::move(events_.front());
            events_.pop_front();
            if (e.lost) {
                lk.unlock();
                markLost(e.worker, e.reason, nullptr);
                lk.lock();
            }  // stale results of earlier frames are dropped
        }
    }
    if (live_.empty()) return fail("supervisor: no live worker left");
    if (cancelled()) return FrameEnd::kCancelled;  // nothing sent yet
    const auto t0 = std::chrono::steady_clock::now();
    params.schedule = uint8_t(setup_.schedule);
    params.tilesPerTask = setup_.tilesPerTask;
    params.pixels = setup_.pixels;
    params.workers.assign(live_.begin(), live_.end());
    const auto frameBody = encodeFrame(params);
    for (int w : std::vector<int>(live_)) {
        if (Status s = send_(w, msg::kFrame, frameBody); !s && log_)
            log_("supervisor: could not send frame to rank " + std::to_string(w) + ": " +
                 s.message());
    }
    TileScheduler sched(setup_.schedule, uint32_t(numTiles), setup_.tilesPerTask, setup_.backlog,
                        live_);
    sched.setAffinity(affinity_);
    using Clock = std::chrono::steady_clock;
    // Per worker: when it last made progress (class comment).
    std::map<int, Clock::time_point> progress;
    for (int w : live_) progress[w] = Clock::now();
    auto assign = [&](const std::vector<Assignment>& a) {
        std::map<int, unsigned> given;
        for (const Assignment& x : a) ++given[x.worker];
        for (auto [w, n] : given)
            if (sched.outstanding(w) == n) progress[w] = Clock::now();  // it held none before
        sendAssignments(params.frame, a);
    };
    assign(sched.startFrame());
    const uint64_t reissuedBefore = reissuedTotal_;
    std::map<int, WorkerCounters> latest;
    const size_t bpp = bytesPerPixel(setup_.pixels);
    // Finds a hung worker (header; at most once a slice, so a stream of events that are no
    // progress cannot keep the check from running). Once one is dropped, the others' fetches
    // from it fail at once and they fill its bricks by fallback, so they get a fresh timeout.
    // If every worker really hangs, they are given up on one timeout apart and the frame fails
    // with the last one (bounded).
    auto nextCheck = Clock::now() + slice;
    auto checkHung = [&]() -> Status {
        const auto now = Clock::now();
        if (now < nextCheck) return {};
        nextCheck = now + slice;
        bool stalled = false;
        for (int w : live_)
            stalled |= sched.outstanding(w) > 0 && now - progress[w] > setup_.stallTimeout;
        if (!stalled) return {};
        std::vector<Clock::time_point> alive;
        {
            std::lock_guard lk(mu_);
            alive = lastAlive_;
        }
        const auto silentAfter = setup_.stallTimeout / 2;
        int silent = -1;  // the silent worker quiet longest
        for (int w : live_)
            if (now - alive[size_t(w)] > silentAfter &&
                (silent < 0 || alive[size_t(w)] < alive[size_t(silent)] ||
                 (alive[size_t(w)] == alive[size_t(silent)] && progress[w] < progress[silent])))
                silent = w;
        int stuckLongest = -1;  // holders without progress for twice the timeout
        size_t stuck = 0;
        for (int w : live_)
            if (sched.outstanding(w) > 0 && now - progress[w] > 2 * setup_.stallTimeout) {
                ++stuck;
                if (stuckLongest < 0 || progress[w] < progress[stuckLongest]) stuckLongest = w;
            }
        const int hung = silent >= 0 ? silent : stuckLongest;
        if (hung < 0) return {};
        // The last live worker, or every live worker alive but stuck on this frame (not one hung
        // worker but the frame itself, a message they all refused, say): fail the frame rather
        // than give them up one by one.
        if (live_.size() == 1 || (silent < 0 && stuck == live_.size())) {
            std::string holders;
            for (uint32_t t = 0; t < sched.numTasks(); ++t)
                if (int h = sched.holder(t); h >= 0 &&
                    holders.find("rank " + std::to_string(h) + " ") == std::string::npos)
                    holders += "rank " + std::to_string(h) + " ";
            return fail("supervisor: frame ", params.sessionFrame, " made no progress for ",
                        setup_.stallTimeout.count(), " ms; tasks outstanding on: ", holders);
        }
        const auto heard =
            std::chrono::duration_cast<std::chrono::milliseconds>(now - alive[size_t(hung)]);
        const std::string why = "made no progress for " +
                                std::to_string(setup_.stallTimeout.count()) + " ms (last heard " +
                                std::to_string(heard.count()) + " ms ago, holding " +
                                std::to_string(sched.outstanding(hung)) + " task(s) of frame " +
                                std::to_string(params.sessionFrame) + "; hung, treated as lost)";
        markLost(hung, why, &sched);
        if (onHung_) onHung_(hung, why);
        for (int w : live_) progress[w] = now;
        assign(sched.next());
        return {};
    };

    while (!sched.frameDone()) {
        if (cancelled()) return FrameEnd::kCancelled;
        if (sched.workers().empty())
            return fail("supervisor: frame ", params.sessionFrame, ": every worker is lost (",
                        lostReasons_.empty() ? std::string("?") : lostReasons_.back(), ")");
        Event e;
        {
            std::unique_lock lk(mu_);
            if (!cv_.wait_for(lk, slice, [&] { return !events_.empty(); })) {
                lk.unlock();
                if (cancelled()) return FrameEnd::kCancelled;
                if (Status s = checkHung(); !s) return s.error();
                continue;
            }
            e = std::move(events_.front());
            events_.pop_front();
        }
        if (Status s = checkHung(); !s) return s.error();
        if (e.lost) {
            markLost(e.worker, e.reason, &sched);
            assign(sched.next());
            continue;
        }
        auto r = decodeResult(e.body);
        if (!r) {
            if (log_) log_("supervisor: bad result from rank " + std::to_string(e.worker) + ": " +
                           r.message());
            continue;
        }
        if (r->header.frame != params.frame) continue;  // a late result of an earlier frame
        if (r->unreadable()) {
            // Its pixels would show zeros in place of the volume: the frame cannot be had.
            droppedReason_ = "rank " + std::to_string(e.worker) + ": " + r->reason;
            return FrameEnd::kDropped;
        }
        if (std::find(live_.begin(), live_.end(), e.worker) != live_.end()) {
            // Render threads snapshot and send concurrently, so snapshots may arrive out of
            // order: keep the largest of each cumulative counter (cache occupancy: the latest).
            auto [it, fresh] = latest.try_emplace(e.worker, r->header.counters);
            if (!fresh) it->second = newest(it->second, r->header.counters);
        }
        if (!sched.complete(e.worker, r->header.task)) continue;  // duplicate (re-issued) task
        progress[e.worker] = Clock::now();
        // Copy the tiles into the frame.
        const PixelFormat fmt = PixelFormat(r->header.pixelFormat);
        const size_t rbpp = bytesPerPixel(fmt);
        size_t off = 0;
        for (uint32_t ti : r->tiles) {
            if (ti >= uint32_t(numTiles)) break;
            const render::Tile t = tile(int(ti));
            const size_t n = size_t(t.x1 - t.x0) * size_t(t.y1 - t.y0);
            if (off + n * rbpp > r->pixels.size()) break;
            const std::byte* p = r->pixels.data() + off;
            for (int y = t.y0; y < t.y1; ++y)
                for (int x = t.x0; x < t.x1; ++x, p += rbpp)
                    if (out.contains(x, y)) unpackPixel(fmt, p, out.at(x, y));
            off += n * rbpp;
        }
        (void)bpp;
        assign(sched.next());
    }
    const auto t1 = std::chrono::steady_clock::now();
    affinity_ = sched.doneBy();  // kAffinity's next home lists (a cancelled frame keeps the last)
    record.seconds = std::chrono::duration<double>(t1 - t0).count();
    record.isovalue = params.isovalue;
    record.timestep = params.timestep;
    record.tiles = numTiles;
    record.tasks = int(sched.numTasks());
    record.workers = int(live_.size());
    record.reissued = reissuedTotal_ - reissuedBefore;
    record.perWorker.clear();
    for (int w : live_) {
        WorkerCounters now = last_[size_t(w)];
        if (auto it = latest.find(w); it != latest.end()) now = it->second;
        record.perWorker.push_back(difference(now, last_[size_t(w)]));
        last_[size_t(w)] = now;
    }
    return FrameEnd::kComplete;
}

}  // namespace vmdsm::cluster
