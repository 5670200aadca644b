#include "cluster/frame_loop.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "cluster/run_log.h"
#include "cluster/worker.h"
#include "render/image_io.h"

namespace vmdsm::cluster {
namespace {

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

// Where a complete frame goes, in this order: the statistics CSV, the frames directory (the
// last repeat of every k-th session frame), the caller's callback; and, after the last frame,
// the last-frame image. Each is off when its option is empty.
class OutputSinks {
public:
    OutputSinks(const RunOptions& o, const FrameCallback& onFrame) : o_(o), onFrame_(onFrame) {}

    // Opens the CSV and creates the frames directory.
    Status open() {
        if (!o_.csvPath.empty())
            if (Status s = csv_.open(o_.csvPath); !s) return s;
        if (!o_.framesDir.empty()) {
            std::error_code ec;
            std::filesystem::create_directories(o_.framesDir, ec);
            if (ec) return fail(o_.framesDir, ": cannot create the frames directory: ", ec.message());
        }
        return {};
    }

    Status frame(const SessionFrame& sf, int rep, const FrameRecord& rec,
                 const render::Framebuffer& fb) {
        if (!o_.csvPath.empty())
            if (Status s = csv_.write(rec); !s) return s;
        const bool lastRep = rep + 1 == std::max(1, o_.repeat);
        if (lastRep && !o_.framesDir.empty() && sf.index % std::max(1, o_.framesEvery) == 0) {
            char name[64];
            std::snprintf(name, sizeof name, "frame_%04d.%s", sf.index, o_.framesExt.c_str());
            if (Status s = render::writeImage(fb, o_.framesDir + "/" + name); !s) return s;
        }
        if (onFrame_) onFrame_(sf, rec, fb);
        return {};
    }

    // `last`: the last frame rendered (empty when an interactive feed took it or it was
    // dropped: then nothing is written).
    Status finish(const render::Framebuffer& last) {
        if (!o_.lastFramePath.empty() && last.width() > 0)
            if (Status s = render::writeImage(last, o_.lastFramePath); !s) return s;
        return {};
    }

private:
    const RunOptions& o_;
    const FrameCallback& onFrame_;
    CsvWriter csv_;
};

}  // namespace

Result<RunSummary> frameLoop(const RunOptions& o, const OpenedVolume& v, int workers,
                             const RenderOne& renderOne, const FrameCallback& onFrame) {
    FeedVolume fv;
    SessionVolume& sv = fv.volume;
    sv.dims = v.layout().dims();
    sv.spacing = v.spacing;
    sv.indexToWorld = v.indexToWorld;
    sv.valueMin = v.series ? v.series->valueMin() : v.valueMin;  // a series: every step's range
    sv.valueMax = v.series ? v.series->valueMax() : v.valueMax;
    sv.isovalue = v.defaultIso;
    sv.timestep = v.timestep;
    fv.voxelType = std::string(volume::voxelTypeName(v.layout().voxelType()));
    fv.workers = workers;
    fv.dsm = o.dsm.describe();
    if (v.switchTimestep)
        fv.timesteps = v.series ? v.series->steps().back().timestep + 1 : volume::kMaxTimestep + 1;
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
    OutputSinks sinks(o, onFrame);
    if (Status s = sinks.open(); !s) return failed(s.error());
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
            const int before = v.timestep;
            if (Status ts = v.switchTimestep(wantTimestep); !ts)
                return failed(fail("frame ", sf.index, ": ", ts.message()));
            // A time series shows its step at or before the timestep: maybe no change at all.
            if (v.timestep != before) {
                view = viewOf(v);
                timestepSeconds =
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            }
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
        p.tilesPerTask = o.schedule.tilesPerTask;  // as the supervisor will send it
        // What the workers would refuse (net/message_limits.h) is refused here, with the limit.
        Status fits = checkFrameLimits(p);
        auto ctx = fits ? render::FrameContext::create(frameSpecFor(o.base, p), view)
                        : Result<render::FrameContext>(fits.error());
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
        if (complete->end == FrameOutcome::End::kCancelled) {
            done.cancelled = true;
            feed->done(std::move(done));
            continue;
        }
        if (complete->end == FrameOutcome::End::kDropped) {
            // Never written anywhere: its image would show zeros in place of the volume.
            if (sum.dropped++ == 0) {
                sum.firstDropped = "frame " + std::to_string(sf.index) + ": " + complete->dropped;
                say(false, "vmdsm: %s\n",
                    "frame " + std::to_string(sf.index) + " dropped: " + complete->dropped);
            } else if (!o.quiet) {
                say(false, "vmdsm: %s\n", "frame " + std::to_string(sf.index) +
                                               " dropped (unreadable voxels, as above)");
            }
            done.status = fail("frame ", sf.index, " dropped: ", complete->dropped);
            feed->done(std::move(done));
            fb = render::Framebuffer();  // not the last frame's image either
            continue;
        }
        rec.timestepSeconds = timestepSeconds;
        ++sum.frames;
        sum.seconds += rec.seconds;
        sum.timestepSeconds += timestepSeconds;
        sum.reissued += rec.reissued;
        if (Status s = sinks.frame(sf, rep, rec, fb); !s) return failed(s.error());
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
    if (Status s = sinks.finish(fb); !s) return failed(s.error());
    sum.meanFps = sum.seconds > 0 ? sum.frames / sum.seconds : 0;
    return sum;
}

}  // namespace vmdsm::cluster
