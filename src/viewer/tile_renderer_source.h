// TileRendererSource: the viewer's frames from the project's renderer (src/render), on one node,
// with the whole volume local (replicated mode): the dataset file is mmapped and read through
// volume::PointerAccess, exactly as `vmdsm render` reads it.
//
// A ViewState becomes a render::FrameSpec (fromView): the camera as given, one surface at the
// isovalue, a key light above and to the left of the camera (so shadows fall visibly), the effects
// the page switched on (render::effect bits; the renderer is specialised for that set, so
// disabled effects cost nothing), the diagnostic view, MIP and DVR as modes of their own (their
// windows, the DVR step, method and shading, and one transfer function for both). Each frame runs on a
// render::RenderThreadPool owned by the source; each pool thread makes its own TileRenderer and
// pulls tiles from a shared counter, reading `cancel` before every tile, so a cancelled frame
// stops after the tiles in flight. Pixels are the renderer's display values, as `vmdsm render`
// writes them to PNG.
//
// Threads: render() from any thread; frames are serialised by a mutex (one pool), which a caller
// waits for in 5 ms slices while watching its own cancel flag. info(),
// histogram() and description() are immutable. Owns the mapping and the pool (stopped and joined
// by the destructor).
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "render/frame_spec.h"
#include "render/thread_pool.h"
#include "viewer/frame_source.h"
#include "volume/bricked_volume.h"

namespace vmdsm::viewer {

// The renderer's transfer function for the page's (its colour map with the page's opacity
// curve); nullopt for one that breaks the rules of parseTransfer.
std::optional<std::shared_ptr<const render::TransferFunction>> transferOf(const TransferState& t);

class TileRendererSource final : public FrameSource {
public:
    // Opens the dataset and starts `threads` render threads; errors name the file.
    static Result<std::unique_ptr<TileRendererSource>> open(const std::string& path, unsigned threads);
    ~TileRendererSource() override;

    const DataInfo& info() const override { return info_; }
    const Histogram& histogram() const override { return histogram_; }
    std::string description() const override;
    Result<std::optional<Frame>> render(const ViewState& view, const std::atomic<bool>& cancel) override;

    // The renderer's frame description of a view (exposed for tests and for `vmdsm session`).
    static render::FrameSpec fromView(const ViewState& view);

private:
    TileRendererSource(volume::BrickedVolume vol, unsigned threads);

    volume::BrickedVolume vol_;
    DataInfo info_;
    Histogram histogram_;
    std::timed_mutex frameMutex_;  // one frame at a time on the pool
    render::RenderThreadPool pool_{"vmdsm-render"};
};

}  // namespace vmdsm::viewer
