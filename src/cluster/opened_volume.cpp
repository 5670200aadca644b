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
