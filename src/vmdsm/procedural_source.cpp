#include "vmdsm/procedural_source.h"

#include "volume/procedural.h"

namespace vmdsm::dsm {

ProceduralBrickSource::ProceduralBrickSource(std::shared_ptr<const volume::ProceduralVolume> v)
    : volume_(std::move(v)) {}

Result<std::unique_ptr<ProceduralBrickSource>> ProceduralBrickSource::create(
    const volume::GenSpec& spec) {
    auto v = volume::ProceduralVolume::create(spec);
    if (!v) return v.error();
    return std::make_unique<ProceduralBrickSource>(
        std::shared_ptr<const volume::ProceduralVolume>(std::move(v.value())));
}

Result<std::unique_ptr<ProceduralBrickSource>> ProceduralBrickSource::atTimestep(
    int timestep) const {
    volume::GenSpec spec = volume_->spec();
    spec.timestep = timestep;
    return create(spec);
}

const volume::BrickLayout& ProceduralBrickSource::layout() const { return volume_->layout(); }

Status ProceduralBrickSource::fillBrick(uint64_t b, void* dst) const {
    if (b >= volume_->layout().numBricks())
        return fail(describe(), ": brick ", b, " out of range");
    volume_->fillBrick(b, dst);
    return {};
}

std::string ProceduralBrickSource::describe() const {
    const auto& s = volume_->spec();
    std::string d = "procedural " + s.kind;
    if (s.kind == "rm") d += "(t=" + std::to_string(s.timestep) + ", seed=" + std::to_string(s.seed) + ")";
    return d;
}

}  // namespace vmdsm::dsm
