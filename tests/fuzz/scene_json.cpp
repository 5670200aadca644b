// Harness: scene files (render/scene.h parseScene, with the camera and effects codec of
// render/view_json.h), then bindScene against a 16³ uint8 dataset's header and
// FrameContext::create over a 16³ volume, which check what the parser leaves to them (isovalues
// against the data range, a degenerate camera, image and tile sizes). Every refusal is an error
// value; nothing may crash or leak.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "render/frame_spec.h"
#include "render/scene.h"
#include "volume/macrocell_grid.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace vmdsm;
    static const volume::Dims3 kDims{16, 16, 16};
    static const volume::MacrocellGrid grid = volume::MacrocellGrid::buildFrom(
        kDims, {}, [](uint64_t x, uint64_t y, uint64_t z) { return float((x + y + z) * 5); });
    static const volume::VolumeHeader header = [] {
        volume::VolumeHeader h;
        h.dims = kDims;
        h.valueMin = 0;
        h.valueMax = 225;
        return h;
    }();

    auto scene = render::parseScene(std::string(reinterpret_cast<const char*>(data), size),
                                    "fuzz.json");
    if (!scene) return 0;
    if (!render::bindScene(*scene, header)) return 0;
    render::VolumeView view;
    view.grid = &grid;
    view.valueMin = header.valueMin;
    view.valueMax = header.valueMax;
    auto ctx = render::FrameContext::create(scene->frame, view);
    if (!ctx) return 0;
    if (ctx->numTiles() < 1) std::abort();
    const render::Tile last = ctx->tile(ctx->numTiles() - 1);
    if (last.x1 != scene->frame.width || last.y1 != scene->frame.height) std::abort();
    (void)ctx->primaryRay(last.x1 - 1, last.y1 - 1);
    return 0;
}
