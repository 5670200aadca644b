// The scene file of a view (docs/renderer.md, "Scene file"): what the page's look is, written so
// that `vmdsm render SCENE` and `vmdsm session --scene SCENE` render the frame the viewer shows.
//
// The page's recording (docs/viewer.md, "Session files") carries it as its "scene" key, which
// `vmdsm session` takes as the look of the replay when no --scene is given: the replay has the
// recording's mode, transfer function, windows, DVR settings, surfaces, effects and lights.
// The JSON is TileRendererSource::fromView's FrameSpec in the scene's spelling (numbers written
// by nlohmann::json, which round-trip exactly), so parseScene + bindScene give that spec back.
//
// Pure function; safe from any thread.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "viewer/view_state.h"

namespace vmdsm::viewer {

// `dataset` is the "dataset" written (the data set's file name; a replay gives --dataset).
nlohmann::json sceneJson(const ViewState& view, const std::string& dataset);

}  // namespace vmdsm::viewer
