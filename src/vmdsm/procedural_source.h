// ProceduralBrickSource: the "procedural source" — owners generate the bricks they own from a
// volume::ProceduralVolume (src/volume/procedural.h), with no file anywhere. Any node can
// regenerate any brick, so it also serves as the fallback when an owner is gone.
//
// Thread safety: as ProceduralVolume (fillBrick is thread-safe and deterministic).
#pragma once

#include <memory>

#include "vmdsm/brick_source.h"

namespace vmdsm::volume {
class ProceduralVolume;
struct GenSpec;
}  // namespace vmdsm::volume

namespace vmdsm::dsm {

class ProceduralBrickSource final : public BrickSource {
public:
    explicit ProceduralBrickSource(std::shared_ptr<const volume::ProceduralVolume> volume);
    static Result<std::unique_ptr<ProceduralBrickSource>> create(const volume::GenSpec& spec);

    const volume::BrickLayout& layout() const override;
    Status fillBrick(uint64_t b, void* dst) const override;
    std::string describe() const override;
    bool anyNodeCanFill() const override { return true; }
    const volume::ProceduralVolume& volume() const { return *volume_; }
    // The same volume at another timestep (rm; other kinds have one: the same bytes).
    Result<std::unique_ptr<ProceduralBrickSource>> atTimestep(int timestep) const;

private:
    std::shared_ptr<const volume::ProceduralVolume> volume_;
};

}  // namespace vmdsm::dsm
