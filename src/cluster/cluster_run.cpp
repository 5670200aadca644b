#include "cluster/cluster_run.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include "cluster/macrocell_exchange.h"
#include "cluster/protocol.h"
#include "cluster/timestep_change.h"
#include "cluster/worker.h"
#include "net/communicator.h"
#include "render/image_io.h"
#include "render/thread_pool.h"
#include "render/tile_renderer.h"
#include "vmdsm/brick_source.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/net_transport.h"
#include "vmdsm/procedural_source.h"
#include "vmdsm/volume_store.h"
#include "volume/bricked_volume.h"

namespace vmdsm::cluster {

std::string VolumeSource::describe() const {
    if (gen) return "procedural " + gen->kind + " t=" + std::to_string(gen->timestep);
    return "file " + file;
}

namespace {

void say(bool quiet, const char* fmt, const std::string& s) {
    if (!quiet) std::fprintf(stderr, fmt, s.c_str());
}

// Everything a rank knows about the volume before any brick is read.
struct OpenedVolume {
    std::optional<volume::BrickLayout> layoutOpt;
    const volume::BrickLayout& layout() const { return *layoutOpt; }
    std::array<double, 3> spacing{1, 1, 1};
    double valueMin = 0, valueMax = 255;
    double defaultIso = 128;
    int timestep = 0;
    volume::MacrocellParams mc{};
    std::optional<volume::MacrocellGrid> grid;  // from the file; procedural: assembled later
    std::unique_ptr<dsm::BrickSource> source;
    // Switches every rank to another timestep (procedural volumes: timestep_change.h); empty
    // for a dataset file (one timestep).
    std::function<Status(int timestep)> switchTimestep;
};

Result<OpenedVolume> openVolume(const VolumeSource& v) {
    OpenedVolume o;
    if (v.gen) {
        auto pv = volume::ProceduralVolume::create(*v.gen);
        if (!pv) return fail("volume: ", pv.message());
        std::shared_ptr<const volume::ProceduralVolume> shared(std::move(*pv));
        o.layoutOpt = shared->layout();
        o.defaultIso = shared->defaultIsovalue();
        o.timestep = shared->spec().timestep;
        o.source = std::make_unique<dsm::ProceduralBrickSource>(shared);
        return o;
    }
    if (v.file.empty()) return fail("volume: give a dataset file or a procedural volume (--gen)");
    auto bv = volume::BrickedVolume::open(v.file);
    if (!bv) return bv.error();
    o.layoutOpt = bv->layout();
    o.spacing = bv->header().spacing;
    o.valueMin = bv->header().valueMin;
    o.valueMax = bv->header().valueMax;
    o.defaultIso = 0.5 * (o.valueMin + o.valueMax);
    o.mc = bv->header().macrocell;
    o.grid = bv->macrocells();
    auto src = dsm::FileBrickSource::open(v.file);
    if (!src) return src.error();
    o.source = std::move(*src);
    return o;
}

render::VolumeView viewOf(const OpenedVolume& v) {
    render::VolumeView view;
    view.grid = &*v.grid;
    view.spacing = v.spacing;
    view.brickEdge = v.layout().brickEdge();
    view.valueMin = v.valueMin;
    view.valueMax = v.valueMax;
    return view;
}

// The finest macrocell level over the bricks `rank` owns, read through the store (owned bricks
// are always present: no fault, no fetch).
std::vector<volume::MinMax> partialLevel(const OpenedVolume& v, const dsm::VolumeStore& store,
                                         int rank) {
    auto level = emptyFinestLevel(v.layout().dims(), v.mc);
    const dsm::OwnershipMap* own = store.ownership();
    const uint64_t nb = v.layout().numBricks();
    for (uint64_t b = 0; b < nb; ++b) {
        if (own && !own->owns(rank, b)) continue;
        if (store.object()) {
            auto pin = store.object()->acquire(b);
            accumulateBrick(v.layout(), v.mc, b, pin.data, level);
            store.object()->release(pin);
        } else {
            accumulateBrick(v.layout(), v.mc, b, store.data() + b * v.layout().bytesPerBrick(), level);
        }
    }
    return level;
}

Status finishGrid(OpenedVolume& v, std::vector<volume::MinMax> level0) {
    auto g = volume::MacrocellGrid::fromFinestLevel(v.layout().dims(), v.mc, std::move(level0));
    if (!g) return g.error();
    v.grid = std::move(*g);
    v.valueMin = v.grid->root().min;
    v.valueMax = v.grid->root().max;
    return {};
}

void fillDsmCounters(const dsm::VolumeStore& store, WorkerCounters& c) {
    if (const dsm::PageDsm* p = store.page()) {
        const dsm::PageDsmStats s = p->stats();
        c.faults = s.faults;
        c.fetches = s.fetches;
        c.misses = s.fetches;
        c.hits = c.accesses > s.fetches ? c.accesses - s.fetches : 0;
        c.fetchedBytes = s.fetchedBytes;
        c.cachedBytes = s.cachedBytes;
        c.evictions = s.evictions;
        c.fallbackFills = s.fallbackFills;
        c.failures = s.failures;
        const auto& h = p->faultLatency();
        c.missCount = h.count();
        c.missNs = uint64_t(h.meanNs() * double(h.count()));
    } else if (const dsm::ObjectDsm* o = store.object()) {
        const dsm::ObjectDsmStats s = o->stats();
        c.accesses = s.access.acquires;
        c.hits = s.access.hits;
        c.misses = s.access.misses;
        c.resident = s.access.resident;
        c.faults = s.access.misses;
        c.fetches = s.fetches;
        c.fetchedBytes = s.fetchedBytes;
        c.cachedBytes = std::min<uint64_t>(s.slots, s.fetches) * o->brickBytes();
        c.evictions = s.replacements;
        c.fallbackFills = s.fallbackFills;
        c.failures = s.failures;
        const auto& h = o->missLatency();
        c.missCount = h.count();
        c.missNs = uint64_t(h.meanNs() * double(h.count()));
    } else {
        c.hits = c.accesses;
    }
}

// The supervisor's (or a single process's) frame loop. renderOne returns true for a complete
// frame, false for a cancelled one; `ranks` gets the rank of each record.perWorker entry.
using RenderOne = std::function<Result<bool>(const FrameParams&, const render::FrameContext&,
                                             const std::atomic<bool>* cancel,
                                             render::Framebuffer&, FrameRecord&,
                                             std::vector<int>& ranks)>;

// A recorded session as a feed: its frames in order, each `repeat` times.
class SessionFeed final : public FrameFeed {
public:
    SessionFeed(Session s, int repeat) : s_(std::move(s)), repeat_(std::max(1, repeat)) {}
    std::optional<FrameJob> next() override {
        if (i_ >= s_.frames.size()) return std::nullopt;
        FrameJob j;
        j.frame = s_.frames[i_];
        j.rep = rep_;
        if (++rep_ == repeat_) {
            rep_ = 0;
            ++i_;
        }
        return j;
    }
    void done(FrameDone&&) override {}
    const std::string& name() const { return s_.name; }

private:
    Session s_;
    int repeat_;
    size_t i_ = 0;
    int rep_ = 0;
};

Result<RunSummary> frameLoop(const RunOptions& o, const OpenedVolume& v, int workers,
                             const RenderOne& renderOne, const FrameCallback& onFrame) {
    FeedVolume fv;
    SessionVolume& sv = fv.volume;
    sv.dims = v.layout().dims();
    sv.spacing = v.spacing;
    sv.valueMin = v.valueMin;
    sv.valueMax = v.valueMax;
    sv.isovalue = v.defaultIso;
    sv.timestep = v.timestep;
    fv.voxelType = std::string(volume::voxelTypeName(v.layout().voxelType()));
    fv.workers = workers;
    fv.dsm = o.dsm.describe();
    if (v.switchTimestep) fv.timesteps = volume::kMaxTimestep + 1;
    const int runTimestep = v.timestep;  // a frame that gives none (SessionFrame::timestep < 0)
    // The frames: the interactive feed if there is one, else the session.
    std::unique_ptr<SessionFeed> sessionFeed;
    FrameFeed* feed = o.feed.get();
    if (!feed) {
        if (!o.session) return fail("no session to render");
        auto session = o.session(sv);
        if (!session) return session.error();
        sessionFeed = std::make_unique<SessionFeed>(std::move(*session), o.repeat);
        feed = sessionFeed.get();
    }
    const std::string feedName = sessionFeed ? sessionFeed->name() : std::string("interactive");
    // The feed hears of every way out of here.
    struct Ender {
        FrameFeed* f;
        Status status;
        ~Ender() { f->ended(status); }
    } ender{feed, {}};
    auto failed = [&](Error e) -> Result<RunSummary> {
        ender.status = e;
        return e;
    };
    CsvWriter csv;
    if (!o.csvPath.empty())
        if (Status s = csv.open(o.csvPath); !s) return failed(s.error());
    if (!o.framesDir.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(o.framesDir, ec);
        if (ec)
            return failed(fail(o.framesDir, ": cannot create the frames directory: ", ec.message()));
    }
    feed->started(fv);
    render::VolumeView view = viewOf(v);
    RunSummary sum;
    sum.supervisor = true;
    uint64_t seq = 0;
    bool warnedTimestep = false;
    render::Framebuffer fb;
    while (std::optional<FrameJob> job = feed->next()) {
        const SessionFrame& sf = job->frame;
        const int rep = job->rep;
        const int wantTimestep = sf.timestep < 0 ? runTimestep : sf.timestep;
        double timestepSeconds = 0;  // the CSV's timestep_s
        if (wantTimestep != v.timestep && v.switchTimestep) {  // a phase between two frames
            const auto t0 = std::chrono::steady_clock::now();
            if (Status ts = v.switchTimestep(wantTimestep); !ts)
                return failed(fail("frame ", sf.index, ": ", ts.message()));
            view = viewOf(v);
            timestepSeconds =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        } else if (wantTimestep != v.timestep && !warnedTimestep) {
            say(o.quiet, "vmdsm: %s\n",
                "note: the session asks for timestep " + std::to_string(wantTimestep) +
                    " but the volume is timestep " + std::to_string(v.timestep) +
                    "; a dataset file has one timestep: it is rendered for every frame");
            warnedTimestep = true;
        }
        FrameParams p;
        p.frame = ++seq;
        p.sessionFrame = sf.index;
        p.camera = sf.camera;
        p.isovalue = sf.isovalue;
        p.timestep = v.timestep;  // the timestep rendered
        p.width = job->width ? job->width : uint32_t(o.base.width);
        p.height = job->height ? job->height : uint32_t(o.base.height);
        p.tileSize = uint32_t(o.base.tileSize);
        p.look = job->look;
        FrameDone done;
        if (job->cancel && job->cancel->load()) {  // cancelled while waiting: nothing to do
            done.cancelled = true;
            feed->done(std::move(done));
            continue;
        }
        auto ctx = render::FrameContext::create(frameSpecFor(o.base, p), view);
        if (!ctx) {
            Error e = fail(feedName, ": frame ", sf.index, ": ", ctx.message());
            if (sessionFeed) return failed(e);
            done.status = e;  // a view the renderer refuses: the run goes on
            feed->done(std::move(done));
            continue;
        }
        fb = render::Framebuffer(int(p.width), int(p.height));
        FrameRecord rec;
        rec.frame = sf.index;
        rec.rep = rep;
        auto complete = renderOne(p, *ctx, job->cancel, fb, rec, done.ranks);
        if (!complete) {
            Error e = fail("frame ", sf.index, ": ", complete.message());
            done.status = e;
            feed->done(std::move(done));
            return failed(e);
        }
        if (!*complete) {
            done.cancelled = true;
            feed->done(std::move(done));
            continue;
        }
        rec.timestepSeconds = timestepSeconds;
        ++sum.frames;
        sum.seconds += rec.seconds;
        sum.timestepSeconds += timestepSeconds;
        sum.reissued += rec.reissued;
        if (!o.csvPath.empty())
            if (Status s = csv.write(rec); !s) return failed(s.error());
        const bool lastRep = rep + 1 == std::max(1, o.repeat);
        if (lastRep && !o.framesDir.empty() && sf.index % std::max(1, o.framesEvery) == 0) {
            char name[64];
            std::snprintf(name, sizeof name, "frame_%04d.%s", sf.index, o.framesExt.c_str());
            if (Status s = render::writeImage(fb, o.framesDir + "/" + name); !s)
                return failed(s.error());
        }
        if (onFrame) onFrame(sf, rec, fb);
        if (!o.quiet && sessionFeed && (sum.frames % 50 == 0))
            std::fprintf(stderr, "vmdsm: frame %d (%d rendered), %.3f s, %.2f f/s\n", sf.index,
                         sum.frames, rec.seconds, rec.seconds > 0 ? 1 / rec.seconds : 0.0);
        if (!sessionFeed) {
            done.record = rec;
            done.threadsPerWorker = o.threads;
            done.image = std::move(fb);
            fb = render::Framebuffer();
            feed->done(std::move(done));
        }
    }
    if (!o.lastFramePath.empty())
        if (Status s = render::writeImage(fb, o.lastFramePath); !s) return failed(s.error());
    sum.meanFps = sum.seconds > 0 ? sum.frames / sum.seconds : 0;
    return sum;
}

// ---- a cluster of one process ---------------------------------------------------------------

Result<RunSummary> runLocal(const RunOptions& o, OpenedVolume& v, const FrameCallback& onFrame) {
    dsm::LocalTransportHub hub(1);
    dsm::StoreContext ctx;
    ctx.layout = &v.layout();
    ctx.source = v.source.get();
    ctx.transport = &hub.endpoint(0);
    ctx.rank = 0;
    ctx.firstOwner = 0;
    ctx.owners = 1;
    auto store = dsm::VolumeStore::create(o.dsm, ctx);
    if (!store) return store.error();
    if (!v.grid)
        if (Status s = finishGrid(v, partialLevel(v, **store, 0)); !s) return s.error();
    render::RenderThreadPool pool("render");
    if (Status s = pool.start(o.threads); !s) return s.error();
    uint64_t cellsTotal = 0;
    WorkerCounters last;
    Result<RunSummary> out = fail("no frames");
    volume::dispatchVoxel(v.layout().voxelType(), [&](auto tag) {
        using T = decltype(tag);
        dsm::visitAccess<T>(**store, [&](auto makeAccess) {
            using A = decltype(makeAccess());
            // One process: frames are not cancellable (the renderer runs every tile).
            RenderOne one = [&](const FrameParams& fp, const render::FrameContext& fc,
                                const std::atomic<bool>*, render::Framebuffer& fb,
                                FrameRecord& rec, std::vector<int>& ranks) -> Result<bool> {
                auto st = render::renderFrame<A>(pool, fc, [&](unsigned) { return makeAccess(); },
                                                 fb);
                if (!st) return st.error();
                if (Status s = (*store)->status(); !s) return s.error();
                cellsTotal += st->counters.cellsVisited;
                WorkerCounters now;
                now.tiles = last.tiles + uint64_t(st->tiles);
                now.busyNs = last.busyNs + uint64_t(st->seconds * 1e9 * st->threads);
                now.cells = cellsTotal;
                now.accesses = cellsTotal;
                fillDsmCounters(**store, now);
                rec.seconds = st->seconds;
                rec.isovalue = fc.spec().surfaces[0].isovalue;
                rec.timestep = fp.timestep;
                rec.tiles = st->tiles;
                rec.tasks = st->tiles;
                rec.workers = 1;
                rec.perWorker = {difference(now, last)};
                ranks = {0};
                last = now;
                return true;
            };
            if (dynamic_cast<const dsm::ProceduralBrickSource*>(v.source.get()))
                v.switchTimestep = [&](int t) -> Status {
                    auto src = reloadAtTimestep(*v.source, t, **store);
                    if (!src) return src.error();
                    v.source = std::move(*src);
                    v.timestep = t;
                    return finishGrid(v, ownedFinestLevel(v.layout(), v.mc, **store, 0));
                };
            out = frameLoop(o, v, 0, one, onFrame);
        });
    });
    pool.stop();
    return out;
}

// ---- rank 0 and the workers -------------------------------------------------------------------

struct StartState {
    std::mutex mu;
    std::condition_variable cv;
    // supervisor
    int partials = 0;
    std::vector<volume::MinMax> merged;
    std::set<int> ready;
    std::vector<std::string> errors;
    std::set<int> lost;
    // worker
    bool haveFull = false;
    std::vector<volume::MinMax> full;
    bool shutdown = false;
    bool supervisorLost = false;
    std::string supervisorReason;
};

std::vector<volume::MinMax> asMinMax(std::span<const std::byte> body) {
    std::vector<volume::MinMax> v(body.size() / sizeof(volume::MinMax));
    std::memcpy(v.data(), body.data(), v.size() * sizeof(volume::MinMax));
    return v;
}

}  // namespace

Result<RunSummary> runCluster(const net::ClusterConfig& cluster, const RunOptions& o,
                              const FrameCallback& onFrame) {
    if (Status s = o.dsm.validate(); !s) return s.error();
    auto opened = openVolume(o.volume);
    if (!opened) return opened.error();
    OpenedVolume& v = *opened;
    if (Status s = o.dsm.validateFor(v.layout()); !s) return s.error();
    if (cluster.size <= 1) return runLocal(o, v, onFrame);
    if (o.dsm.mode != dsm::DsmMode::kReplicated && cluster.size < 2)
        return fail("a DSM run needs at least one worker");

    const int rank = cluster.rank, size = cluster.size;
    const bool isSupervisor = rank == 0;
    const bool procedural = !v.grid.has_value();
    net::CommunicatorOptions copt;
    copt.keepAliveSeconds = 3;
    copt.joinTimeout = o.startTimeout;
    net::Communicator comm(copt);
    auto transport = dsm::NetTransport::create(comm, uint32_t(v.layout().bytesPerBrick()));
    if (!transport) return transport.error();

    StartState st;
    std::atomic<SupervisorCore*> core{nullptr};
    std::atomic<WorkerCore*> worker{nullptr};
    std::atomic<TimestepChange*> tsChange{nullptr};  // supervisor, during the frame loop
    TimestepFollower tsFollow;                       // worker
    Handlers h;
    if (isSupervisor) {
        h.result = [&](const net::Message& m) {
            if (SupervisorCore* c = core.load()) c->postResult(m.peer, m.body);
        };
        h.ready = [&](const net::Message& m) {
            std::lock_guard lk(st.mu);
            if (!m.body.empty())
                st.errors.push_back("rank " + std::to_string(m.peer) + ": " +
                                    std::string(reinterpret_cast<const char*>(m.body.data()),
                                                m.body.size()));
            st.ready.insert(m.peer);
            st.cv.notify_all();
        };
        h.partialMc = [&](const net::Message& m) {
            auto part = asMinMax(m.body);
            std::lock_guard lk(st.mu);
            if (st.merged.empty())
                st.merged = std::move(part);
            else
                mergeFinestLevel(st.merged, part);
            ++st.partials;
            st.cv.notify_all();
        };
    } else {
        h.frame = [&](const net::Message& m) {
            if (WorkerCore* w = worker.load())
                if (Status s = w->onFrame(m.body); !s)
                    std::fprintf(stderr, "vmdsm worker %d: %s\n", rank, s.message().c_str());
        };
        h.assign = [&](const net::Message& m) {
            if (WorkerCore* w = worker.load())
                if (Status s = w->onAssign(m.body); !s)
                    std::fprintf(stderr, "vmdsm worker %d: %s\n", rank, s.message().c_str());
        };
        h.fullMc = [&](const net::Message& m) {
            std::lock_guard lk(st.mu);
            st.full = asMinMax(m.body);
            st.haveFull = true;
            st.cv.notify_all();
        };
        h.shutdown = [&](const net::Message&) {
            std::lock_guard lk(st.mu);
            st.shutdown = true;
            st.cv.notify_all();
        };
        h.timestep = [&](const net::Message& m) { tsFollow.onRequest(m); };
        h.timestepGrid = [&](const net::Message& m) { tsFollow.onGrid(m); };
    }
    if (isSupervisor) {
        h.timestepMc = [&](const net::Message& m) {
            if (TimestepChange* c = tsChange.load()) c->onMc(m);
        };
        h.timestepDone = [&](const net::Message& m) {
            if (TimestepChange* c = tsChange.load()) c->onDone(m);
        };
    }
    if (Status s = registerTypes(comm, h); !s) return s.error();
    comm.onPeerLost([&](int peer, std::string_view why) {
        if (isSupervisor) {
            if (SupervisorCore* c = core.load()) c->postLost(peer, std::string(why));
            if (TimestepChange* c = tsChange.load()) c->onLost(peer);
            std::lock_guard lk(st.mu);
            st.lost.insert(peer);
            st.cv.notify_all();
        } else if (peer == 0) {
            tsFollow.onSupervisorLost();
            std::lock_guard lk(st.mu);
            st.supervisorLost = true;
            st.supervisorReason = std::string(why);
            st.cv.notify_all();
        }
    });
    if (Status s = comm.join(cluster); !s) {
        // Name whom we were waiting for: the message layer says which ranks never connected;
        // add each one's host-file address (o.peerAddresses) when there is one.
        std::string who;
        for (int r : comm.unjoinedPeers()) {
            who += (who.empty() ? "" : ", ") + std::string("rank ") + std::to_string(r);
            if (size_t(r) < o.peerAddresses.size())
                who += " (" + o.peerAddresses[size_t(r)].toString() + " in the host file)";
        }
        if (!who.empty())
            who = "; rank " + std::to_string(rank) + " never heard from " + who + " (launched by " +
                  cluster.source + ")";
        else if (!isSupervisor)
            who = "; could not join rank 0" +
                  (cluster.coordinator ? " at " + cluster.coordinator->toString() : std::string());
        return fail("joining the cluster: ", s.message(), who);
    }
    // Everyone has read rank 0's address: the rendezvous file has served (none is left behind).
    if (isSupervisor && !cluster.rendezvousFile.empty()) (void)::unlink(cluster.rendezvousFile.c_str());

    auto waitFor = [&](auto pred, const char* what) -> Status {
        std::unique_lock lk(st.mu);
        if (!st.cv.wait_for(lk, o.startTimeout, [&] { return pred() || st.supervisorLost; }))
            return fail("timed out after ", o.startTimeout.count(), " ms waiting for ", what);
        if (st.supervisorLost) return fail("lost the supervisor: ", st.supervisorReason);
        return {};
    };

    // ---------------- supervisor ----------------
    if (isSupervisor) {
        std::vector<int> workers;
        for (int r = 1; r < size; ++r) workers.push_back(r);
        auto missing = [&](const std::set<int>& have) {
            std::string s;
            for (int r : workers)
                if (!have.count(r)) s += (s.empty() ? "rank " : ", rank ") + std::to_string(r);
            return s;
        };
        if (procedural) {
            Status s = waitFor([&] { return st.partials == size - 1 || !st.lost.empty(); },
                               "the workers' macrocells");
            std::unique_lock lk(st.mu);
            if (!s || !st.lost.empty()) {
                std::set<int> have;  // who sent: unknown per rank; name the lost ones
                return fail("start-up: ", s ? std::string("") : s.message() + "; ",
                            st.lost.empty() ? std::string("")
                                            : "lost " + std::to_string(*st.lost.begin()));
            }
            std::vector<volume::MinMax> merged = std::move(st.merged);
            lk.unlock();
            for (int r : workers)
                if (Status e = comm.send(r, msg::kFullMc,
                                         std::span<const std::byte>(
                                             reinterpret_cast<const std::byte*>(merged.data()),
                                             merged.size() * sizeof(volume::MinMax)));
                    !e)
                    return fail("sending macrocells to rank ", r, ": ", e.message());
            if (Status e = finishGrid(v, std::move(merged)); !e) return e.error();
        }
        {
            Status s = waitFor([&] { return int(st.ready.size()) == size - 1 || !st.lost.empty(); },
                               "every worker to be ready");
            std::lock_guard lk(st.mu);
            if (!s) return fail("start-up: ", s.message(), "; not ready: ", missing(st.ready));
            if (!st.lost.empty())
                return fail("start-up: lost rank ", *st.lost.begin(), " before it was ready");
            if (!st.errors.empty()) return fail("start-up: ", st.errors.front());
        }
        say(o.quiet, "vmdsm: %s\n",
            std::to_string(size - 1) + " workers ready (" + o.dsm.describe() + ", " +
                std::to_string(o.threads) + " threads each, " +
                std::string(scheduleName(o.schedule.schedule)) + " schedule)");
        SupervisorCore sup(
            o.schedule, workers,
            [&](int w, net::MessageType type, std::span<const std::byte> body) {
                return comm.send(w, type, body);
            },
            [&](const std::string& line) { say(false, "vmdsm: %s\n", line); });
        core.store(&sup);
        {  // workers lost between ready and now
            std::lock_guard lk(st.mu);
            for (int r : st.lost) sup.postLost(r, "lost during start-up");
        }
        RenderOne one = [&](const FrameParams& p, const render::FrameContext& fc,
                            const std::atomic<bool>* cancel, render::Framebuffer& fb,
                            FrameRecord& rec, std::vector<int>& ranks) -> Result<bool> {
            auto end = sup.renderFrameCancellable(
                p, fc.numTiles(), [&](int i) { return fc.tile(i); }, fb, rec, cancel);
            if (!end) return end.error();
            ranks = sup.liveWorkers();
            return *end == SupervisorCore::FrameEnd::kComplete;
        };
        std::optional<TimestepChange> tsc;  // per-frame timesteps of a procedural volume
        if (procedural && o.volume.gen) {
            tsc.emplace(TimestepChange::Setup{*o.volume.gen, v.mc, o.dsm, size, o.startTimeout,
                                              [&](int w, net::MessageType t,
                                                  std::span<const std::byte> b) {
                                                  return comm.send(w, t, b);
                                              }});
            tsChange.store(&*tsc);
            v.switchTimestep = [&](int t) -> Status {
                auto level = tsc->run(t, sup.liveWorkers());
                if (!level) return level.error();
                v.timestep = t;
                return finishGrid(v, std::move(*level));
            };
        }
        auto sum = frameLoop(o, v, size - 1, one, onFrame);
        tsChange.store(nullptr);
        for (int w : sup.liveWorkers()) (void)comm.send(w, msg::kShutdown, std::span<const std::byte>());
        core.store(nullptr);
        comm.stop();
        if (!sum) return sum.error();
        sum->lost = sup.lostReasons();
        return sum;
    }

    // ---------------- worker ----------------
    dsm::StoreContext sctx;
    sctx.layout = &v.layout();
    sctx.source = v.source.get();
    sctx.transport = transport->get();
    sctx.rank = rank;
    sctx.firstOwner = 1;
    sctx.owners = size - 1;
    auto store = dsm::VolumeStore::create(o.dsm, sctx);
    auto reportError = [&](const std::string& why) {
        (void)comm.send(0, msg::kReady,
                        std::span<const std::byte>(reinterpret_cast<const std::byte*>(why.data()),
                                                   why.size()));
        comm.stop();
        return fail(why);
    };
    if (!store) return reportError(store.message());
    if (procedural) {
        auto part = partialLevel(v, **store, rank);
        if (Status s = comm.send(0, msg::kPartialMc,
                                 std::span<const std::byte>(
                                     reinterpret_cast<const std::byte*>(part.data()),
                                     part.size() * sizeof(volume::MinMax)));
            !s)
            return reportError("sending macrocells: " + s.message());
        if (Status s = waitFor([&] { return st.haveFull; }, "the merged macrocells"); !s)
            return reportError(s.message());
        std::vector<volume::MinMax> full;
        {
            std::lock_guard lk(st.mu);
            full = std::move(st.full);
        }
        if (Status s = finishGrid(v, std::move(full)); !s) return reportError(s.message());
    }
    WorkerSetup ws;
    ws.rank = rank;
    ws.base = o.base;
    ws.view = viewOf(v);
    ws.threads = o.threads;
    ws.tilesPerSubtask = o.tilesPerSubtask;
    dsm::VolumeStore& storeRef = **store;
    auto dsmCounters = [&storeRef, &comm](WorkerCounters& c) {
        fillDsmCounters(storeRef, c);
        const net::NetStats ns = comm.stats();
        c.netBytesIn = ns.totalReceived().bytes;
        c.netBytesOut = ns.totalSent().bytes;
    };
    auto sendResult = [&comm](std::span<const net::ConstBuffer> body) {
        return comm.send(0, msg::kResult, body);
    };
    Result<std::unique_ptr<WorkerCore>> wc = fail("no worker");
    volume::dispatchVoxel(v.layout().voxelType(), [&](auto tag) {
        using T = decltype(tag);
        dsm::visitAccess<T>(storeRef, [&](auto makeAccess) {
            using A = decltype(makeAccess());
            wc = WorkerCore::create<A>(ws, makeAccess, dsmCounters, sendResult);
        });
    });
    if (!wc) return reportError(wc.message());
    worker.store(wc->get());
    if (Status s = comm.send(0, msg::kReady, std::span<const std::byte>()); !s) {
        worker.store(nullptr);
        (*wc)->stop();
        comm.stop();
        return fail("reporting ready: ", s.message());
    }
    // A timestep change between frames (timestep_change.h), run on this thread.
    TimestepFollower::Steps tsSteps;
    tsSteps.waitIdle = [&] { return (*wc)->waitIdle(o.startTimeout); };
    tsSteps.regenerate = [&](int t) -> Result<std::vector<volume::MinMax>> {
        auto src = reloadAtTimestep(*v.source, t, storeRef);
        if (!src) return src.error();
        v.source = std::move(*src);
        v.timestep = t;
        return ownedFinestLevel(v.layout(), v.mc, storeRef, rank);
    };
    tsSteps.install = [&](std::vector<volume::MinMax> level) -> Status {
        VMDSM_TRY(finishGrid(v, std::move(level)));
        (*wc)->setView(viewOf(v));
        return {};
    };
    tsSteps.sendToSupervisor = [&](net::MessageType t, std::span<const std::byte> b) {
        return comm.send(0, t, b);
    };
    // Serve and render until the supervisor says stop (or is gone).
    std::string endReason, tsError;
    {
        std::unique_lock lk(st.mu);
        while (!st.shutdown && !st.supervisorLost) {
            st.cv.wait_for(lk, std::chrono::milliseconds(5));
            if (tsFollow.pending()) {
                lk.unlock();
                Status ts = tsFollow.run(tsSteps, o.startTimeout);
                lk.lock();
                if (!ts) {
                    tsError = ts.message();
                    break;
                }
            }
            if (o.dieRank == rank && (*wc)->counters().tiles >= uint64_t(o.dieAfterTiles)) {
                std::fprintf(stderr, "vmdsm worker %d: dying on purpose (test hook)\n", rank);
                std::fflush(stderr);
                _exit(3);
            }
        }
        // The supervisor's Bye follows its shutdown message on the same connection: a shutdown
        // seen means an orderly end, whatever the peer-lost callback said after it.
        if (st.supervisorLost && !st.shutdown) endReason = st.supervisorReason;
    }
    worker.store(nullptr);
    (*wc)->stop();
    const std::string dsmSummary = storeRef.statsSummary();
    wc->reset();
    if (Status s = storeRef.status(); !s)
        say(o.quiet, "vmdsm worker: %s\n", s.message());
    say(o.quiet, "vmdsm worker: %s\n", "rank " + std::to_string(rank) + ": " + dsmSummary);
    store->reset();
    comm.stop();
    if (!endReason.empty()) return fail("worker ", rank, ": lost the supervisor (", endReason, ")");
    if (!tsError.empty()) return fail("worker ", rank, ": ", tsError);
    RunSummary sum;
    return sum;
}

}  // namespace vmdsm::cluster
