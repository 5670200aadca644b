#include "cluster/local_run.h"

#include <vector>

#include "cluster/dsm_counters.h"
#include "cluster/frame_loop.h"
#include "cluster/timestep_change.h"
#include "render/thread_pool.h"
#include "cluster/render_instances.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/procedural_source.h"
#include "vmdsm/volume_store.h"

namespace vmdsm::cluster {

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
                                FrameRecord& rec, std::vector<int>& ranks) -> Result<FrameOutcome> {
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
                fillMemoryCounters(now);
                rec.seconds = st->seconds;
                rec.isovalue = fc.spec().surfaces[0].isovalue;
                rec.timestep = fp.timestep;
                rec.tiles = st->tiles;
                rec.tasks = st->tiles;
                rec.workers = 1;
                rec.perWorker = {difference(now, last)};
                ranks = {0};
                last = now;
                return FrameOutcome{};
            };
            if (dynamic_cast<const dsm::ProceduralBrickSource*>(v.source.get()))
                v.switchTimestep = [&](int t) -> Status {
                    auto src = reloadAtTimestep(*v.source, t, **store);
                    if (!src) return src.error();
                    v.source = std::move(*src);
                    v.timestep = t;
                    return finishGrid(v, ownedFinestLevel(v.layout(), v.mc, **store, 0));
                };
            else if (v.series)
                v.switchTimestep = [&](int t) -> Status {
                    const volume::TimeSeries& ts = *v.series;
                    if (ts.steps()[ts.stepAtOrBefore(t)].timestep == v.timestep) return {};
                    auto step = loadSeriesStep(v, t);
                    if (!step) return step.error();
                    return installSeriesStep(v, std::move(*step), store->get());
                };
            out = frameLoop(o, v, 0, one, onFrame);
            if (out) out->memory = {RankMemory{0, "renders", processMemory()}};
        });
    });
    pool.stop();
    return out;
}

}  // namespace vmdsm::cluster
