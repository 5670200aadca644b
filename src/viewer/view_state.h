// ViewState: everything one frame of the viewer depends on (camera, isovalue, timestep, mode,
// effects, diagnostic view, frame size and resolution scale), and its strict JSON form.
//
// The browser sends a whole ViewState in every "view" message (docs/viewer.md, "Protocol");
// parseViewState() is the only way untrusted input becomes a ViewState, and it checks every
// field against ViewLimits: finite numbers, camera not degenerate, isovalue inside the data's
// value range, timestep inside the data's timesteps, frame size inside the server's limits,
// no unknown fields. Errors name the field.
//
// World space: voxel (x, y, z) sits at (x·sx, y·sy, z·sz) with (sx, sy, sz) the dataset's spacing,
// so the volume is the box [0, (dims-1)·spacing]. The camera is given in world space.
//
// Plain value types; pure functions, safe from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "render/view_json.h"
#include "volume/result.h"

namespace vmdsm::viewer {

using Vec3 = std::array<double, 3>;

enum class RenderMode : uint8_t { kIsosurface, kMip };
// The paper's Figure 6: tiles coloured by brightness per render thread/worker, bricks by hue.
enum class DiagnosticView : uint8_t { kOff, kTiles, kBricks };

struct Effects {
    bool shadows = false;     // hard shadows from the key light
    bool highlights = false;  // Phong (Blinn) specular highlights: JSON "phong"
    bool depthCue = false;    // fade to the background with distance: JSON "depth_cue"
    bool operator==(const Effects&) const = default;
};

struct Camera {
    Vec3 eye{0, 0, 1};
    Vec3 target{0, 0, 0};
    Vec3 up{0, 1, 0};
    double fovY = render::kDefaultFovY;  // vertical field of view, degrees
    bool operator==(const Camera&) const = default;
};

struct ViewState {
    Camera camera;
    double isovalue = 0;
    int timestep = 0;
    RenderMode mode = RenderMode::kIsosurface;
    Effects effects;
    DiagnosticView diagnostic = DiagnosticView::kOff;
    uint32_t width = 512;   // full-resolution frame size in pixels
    uint32_t height = 512;
    double scale = 1.0;     // resolution scale in (0, 1]; the frame is round(width·scale) wide
    bool operator==(const ViewState&) const = default;

    uint32_t scaledWidth() const;
    uint32_t scaledHeight() const;
    // Same picture (everything but the resolution scale).
    bool samePicture(const ViewState& o) const;
};

// What a ViewState may contain; set by the server from the data set and its options.
struct ViewLimits {
    double valueMin = 0, valueMax = 1;  // isovalue range (inclusive)
    int timesteps = 1;                  // valid timesteps are 0 .. timesteps-1
    uint32_t maxWidth = 4096, maxHeight = 4096;
    double maxCoordinate = 1e8;         // |component| of eye/target (world units)
};

inline constexpr double kMinFovY = 1.0, kMaxFovY = 170.0;
inline constexpr double kMinScale = 1.0 / 16.0;

std::string_view modeName(RenderMode m);
std::string_view diagnosticName(DiagnosticView d);

// JSON form: {"camera": {"eye": [x,y,z], "target": [..], "up": [..], "fovy": deg},
//  "isovalue": v, "timestep": t, "mode": "iso"|"mip", "effects": {"shadows": b, "phong": b,
//  "depth_cue": b}, "diagnostic": "off"|"tiles"|"bricks", "width": w, "height": h}
// (scale is server-side and not part of it). The camera and the effects are the codec's that
// scene and session files share (render/view_json.h), which also reads the effects' old
// spellings "highlights" and "depthCue".
render::CameraSpec toCameraSpec(const Camera& c);
render::Effects toEffectMask(const Effects& e);
nlohmann::json toJson(const ViewState& v);
nlohmann::json toJson(const Camera& c);
nlohmann::json toJson(const Effects& e);

// Reads the fields above from `j` (an object), rejecting unknown keys except those listed in
// `allowedExtra` (the envelope of the message, e.g. "type", "seq"). Every field is required.
Result<ViewState> parseViewState(const nlohmann::json& j, const ViewLimits& limits,
                                 std::initializer_list<std::string_view> allowedExtra = {});
Result<Camera> parseCamera(const nlohmann::json& j, const ViewLimits& limits);

// Checks a camera built in C++ (same rules as parseCamera).
Status validateCamera(const Camera& c, const ViewLimits& limits);

}  // namespace vmdsm::viewer
