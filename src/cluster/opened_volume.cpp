#include "cluster/opened_volume.h"

#include <string>
#include <utility>

#include "cluster/macrocell_exchange.h"
#include "vmdsm/procedural_source.h"
#include "volume/bricked_volume.h"
#include "volume/procedural.h"

namespace vmdsm::cluster {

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
    if (volume::TimeSeries::isSeries(v.file)) {
        auto ts = volume::TimeSeries::open(v.file);
        if (!ts) return ts.error();
        o.series = std::make_shared<const volume::TimeSeries>(std::move(*ts));
        const volume::VolumeHeader& h = o.series->firstHeader();
        auto layout = h.layout();
        if (!layout) return fail(v.file, ": ", layout.message());
        o.layoutOpt = *layout;
        o.spacing = h.spacing;
        o.indexToWorld = h.indexToWorld;
        o.mc = h.macrocell;
        auto step = loadSeriesStep(o, v.timestep);
        if (!step) return step.error();
        VMDSM_TRY(installSeriesStep(o, std::move(*step), nullptr));
        // One default isovalue for every step (the series' whole range), so a session keeps it.
        o.defaultIso = 0.5 * (o.series->valueMin() + o.series->valueMax());
        return o;
    }
    auto bv = volume::BrickedVolume::open(v.file);
    if (!bv) return bv.error();
    o.layoutOpt = bv->layout();
    o.spacing = bv->header().spacing;
    o.indexToWorld = bv->header().indexToWorld;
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

Result<SeriesStepData> loadSeriesStep(const OpenedVolume& v, int timestep) {
    if (!v.series) return fail("timestep ", timestep, ": the volume is not a time series");
    const size_t i = v.series->stepAtOrBefore(timestep);
    const std::string file = v.series->stepPath(i);
    auto bv = volume::BrickedVolume::open(file);
    if (!bv) return fail(v.series->path(), ": timestep ", v.series->steps()[i].timestep, ": ",
                         bv.message());
    if (bv->layout().dims() != v.layout().dims() ||
        bv->layout().voxelType() != v.layout().voxelType() ||
        bv->layout().bytesPerBrick() != v.layout().bytesPerBrick() ||
        !(bv->header().macrocell == v.mc))
        return fail(file, ": another layout than the series' first step");
    auto src = dsm::FileBrickSource::open(file);
    if (!src) return src.error();
    SeriesStepData d;
    d.timestep = v.series->steps()[i].timestep;
    d.source = std::move(*src);
    d.header = bv->header();
    d.grid = bv->macrocells();
    return d;
}

Status installSeriesStep(OpenedVolume& v, SeriesStepData step, dsm::VolumeStore* store) {
    if (store)
        if (Status s = store->reload(*step.source); !s)
            return fail("timestep ", step.timestep, ": ", s.message());
    v.source = std::move(step.source);
    v.grid = std::move(step.grid);
    v.valueMin = step.header.valueMin;
    v.valueMax = step.header.valueMax;
    v.timestep = step.timestep;
    return {};
}

render::VolumeView viewOf(const OpenedVolume& v) {
    render::VolumeView view;
    view.grid = &*v.grid;
    view.spacing = v.spacing;
    view.indexToWorld = v.indexToWorld;
    view.brickEdge = v.layout().brickEdge();
    view.valueMin = v.valueMin;
    view.valueMax = v.valueMax;
    return view;
}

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

}  // namespace vmdsm::cluster
