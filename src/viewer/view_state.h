// ViewState: everything one frame of the viewer depends on (camera, isovalue, timestep, mode,
// effects, transfer function, DVR and MIP settings, diagnostic view, frame size and resolution
// scale), and its strict JSON form.
//
// The browser sends a whole ViewState in every "view" message (docs/viewer.md, "Protocol");
// parseViewState() is the only way untrusted input becomes a ViewState, and it checks every
// field against ViewLimits: finite numbers, camera not degenerate, isovalue inside the data's
// value range, timestep inside the data's timesteps, frame size inside the server's limits,
// transfer-function points bounded in number, finite, sorted and with opacities in [0, 1], a
// colour map the renderer has, windows finite with lo < hi, no unknown fields. Errors name the
// field ("transfer_function.opacity[2]: opacity 1.5 is outside [0, 1]").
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
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "render/view_json.h"
#include "volume/result.h"

namespace vmdsm::viewer {

using Vec3 = std::array<double, 3>;

enum class RenderMode : uint8_t { kIsosurface, kMip, kDvr };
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

// The page's transfer function: a colour map of the renderer's (render/transfer_function.h) and
// an opacity curve of control points (x in [0, 1] of the value window, strictly increasing from
// 0 to 1; opacity in [0, 1]). Used by DVR (classification) and MIP (colour of the maximum).
// The opacity ramp from 0 at the bottom of the window to 1 at its top. (Built by a function, not
// an initializer list: GCC 12 reports the list's temporaries as maybe-uninitialized.)
std::vector<std::pair<double, double>> opacityRamp();

struct TransferState {
    std::string colormap = "grayscale";
    std::vector<std::pair<double, double>> opacity = opacityRamp();
    bool operator==(const TransferState&) const = default;
};

// A value window [lo, hi] (lo < hi, finite) mapped to the transfer function's [0, 1].
struct Window {
    double lo = 0, hi = 1;
    bool operator==(const Window&) const = default;
};

struct DvrState {
    Window window;
    double step = 0.5;           // voxels, [kMinDvrStep, kMaxDvrStep]
    bool preintegrated = false;  // JSON "method": "sampled" | "preintegrated"
    bool shading = false;        // gradient (Lambert) shading of the samples
    bool operator==(const DvrState&) const = default;
};

struct MipState {
    Window window;
    bool operator==(const MipState&) const = default;
};

// A surface added beyond the first (whose isovalue is ViewState::isovalue, the slider's, in the
// house colour): its isovalue inside the data range and its linear RGB colour in [0, 1].
struct SurfaceState {
    double isovalue = 0;
    Vec3 color{0.85, 0.85, 0.85};
    bool operator==(const SurfaceState&) const = default;
};

struct ViewState {
    Camera camera;
    double isovalue = 0;
    std::vector<SurfaceState> surfaces;  // the added ones: 0 .. kMaxAddedSurfaces
    int timestep = 0;
    RenderMode mode = RenderMode::kIsosurface;
    Effects effects;
    TransferState transfer;
    DvrState dvr;
    MipState mip;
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
// Control points of the opacity curve a page may send (the editor needs a handful).
inline constexpr size_t kMaxTfPoints = 64;
inline constexpr double kMinDvrStep = 0.1, kMaxDvrStep = 4.0;
// Surfaces beyond the first: the renderer draws up to render::kMaxSurfaces in all.
inline constexpr size_t kMaxAddedSurfaces = 7;

std::string_view modeName(RenderMode m);
std::string_view diagnosticName(DiagnosticView d);

// JSON form: {"camera": {"eye": [x,y,z], "target": [..], "up": [..], "fovy": deg},
//  "isovalue": v, "surfaces": [{"isovalue": v, "color": [r, g, b]}, ...] (the added ones),
//  "timestep": t, "mode": "iso"|"mip"|"dvr", "effects": {"shadows": b, "phong": b,
//  "depth_cue": b}, "transfer_function": {"colormap": name, "opacity": [[x, a], ...]},
//  "dvr": {"window": [lo, hi], "step": s, "method": "sampled"|"preintegrated", "shading": b},
//  "mip": {"window": [lo, hi]}, "diagnostic": "off"|"tiles"|"bricks", "width": w, "height": h}
// (the names of scene files: "transfer_function" pastes into a scene as it is, and "dvr" and
// "mip" are the scene's objects restricted to what the page sets).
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
Result<TransferState> parseTransfer(const nlohmann::json& j);
nlohmann::json toJson(const TransferState& t);

// Checks a camera built in C++ (same rules as parseCamera).
Status validateCamera(const Camera& c, const ViewLimits& limits);

}  // namespace vmdsm::viewer
