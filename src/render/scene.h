// Scene: a frame described in a JSON file (docs/renderer.md, "Scene file"): the dataset, the
// isosurfaces and their colours (or MIP), camera, image, lights, effects, method, view.
//
// Parsing is strict: an unknown key anywhere, a value of the wrong type, an unknown effect, mode,
// method or view is an error naming the file and the field ("scene.json: camera: unknown field
// \"fvoy\" (known: eye, target, up, ...)"). The camera and the effects are read by the codec the
// session files and the viewer share (render/view_json.h). Geometry and ranges are checked by
// FrameContext::create (degenerate camera) and bindScene (isovalues against the data range), with
// the same naming.
//
// Plain values and pure functions (loadScene reads one file).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "render/frame_spec.h"
#include "volume/result.h"
#include "volume/volume_header.h"

namespace vmdsm::render {

struct Scene {
    std::string path;     // the scene file, for messages ("" when parsed from memory)
    std::string dataset;  // resolved: absolute, or relative to the scene file's directory
    FrameSpec frame;
    // Which camera fields the file gave; bindScene fills the others from the volume.
    bool hasEye = false, hasTarget = false, hasUp = false, hasHeight = false;
    // The field each surface's isovalue came from ("surfaces[1].isovalue", "isovalue", or a
    // command-line option), for error messages.
    std::vector<std::string> isoFields;

    // "<path>: " (or "scene: ") + message.
    Error error(const std::string& message) const;
};

Result<Scene> loadScene(const std::string& path);
Result<Scene> parseScene(const std::string& text, const std::string& path);
Result<Scene> parseScene(const nlohmann::json& j, const std::string& path);

// Completes the camera from the dataset's box (target: its centre; eye: outside it, looking at
// it; up: +z) and checks every isovalue against the data range [valueMin, valueMax].
Status bindScene(Scene& scene, const volume::VolumeHeader& header);

// Default colours for surfaces without one (by index).
Vec3 defaultSurfaceColor(size_t index);

// The scene file in brief, for `vmdsm render --help` (keys, defaults, a minimal example; the full
// reference is docs/renderer.md). Plain text, lines under 100 columns.
std::string sceneFileHelp();

}  // namespace vmdsm::render
