// The viewer's WebSocket protocol (docs/viewer.md, "Protocol"): what the page may send, how it
// is validated, and the messages the server sends back.
//
// Page → server: text messages, each one JSON object of at most kMaxMessageBytes, nested at most
// kMaxJsonDepth deep, with "type" one of
//   {"type": "view", "seq": n, "interacting": bool, <ViewState fields, see view_state.h>}
//   {"type": "snapshot", "seq": n}     (a lossless PNG of the current view at full resolution)
//   {"type": "scene", "seq": n, <ViewState fields>}   (the view's scene file, for a recording)
// Anything else (binary messages, bad JSON, unknown types or fields, non-finite or out-of-range
// numbers) is answered with {"type": "error", "seq": n|null, "message": "..."} and otherwise
// ignored; the connection stays open.
//
// Server → page:
//   text   {"type": "hello", ...}    once, after the connection opens: data set, histogram,
//                                     default view, the renderer's colour maps, limits, source
//                                     description
//   binary frame packet               [uint32 little-endian n][n bytes of JSON header][image]
//                                     header {"type": "frame"|"snapshot", "seq", "frame", ...}
//   text   {"type": "stats", ...}    after every frame
//   text   {"type": "scene", "seq", "scene": {...}}   the answer to a scene request
//   text   {"type": "error", ...}
//
// Pure functions; safe from any thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "viewer/frame_source.h"
#include "viewer/view_state.h"
#include "volume/result.h"

namespace vmdsm::viewer {

inline constexpr size_t kMaxMessageBytes = 16 * 1024;
inline constexpr int kMaxJsonDepth = 8;
inline constexpr uint64_t kMaxSeq = (uint64_t(1) << 53);  // exact in a JavaScript number

struct ViewRequest {
    uint64_t seq = 0;
    bool interacting = false;  // the user is dragging: reduced resolution is fine
    ViewState view;
};

struct SnapshotRequest {
    uint64_t seq = 0;
};

// The scene file of a view (viewer/scene_export.h), which the page puts into its recordings.
struct SceneRequest {
    uint64_t seq = 0;
    ViewState view;
};

using ClientMessage = std::variant<ViewRequest, SnapshotRequest, SceneRequest>;

// A rejected message: the reason, and the message's "seq" when it could be read.
struct ProtocolError {
    std::string message;
    std::optional<uint64_t> seq;
};

// Validates and decodes one text message from the page.
std::variant<ClientMessage, ProtocolError> parseClientMessage(std::string_view text,
                                                              const ViewLimits& limits);

// One WebSocket message from the page, text or binary, as the server takes it: text is decoded by
// parseClientMessage; binary messages are refused.
std::variant<ClientMessage, ProtocolError> parsePageMessage(bool text, std::string_view data,
                                                            const ViewLimits& limits);

// Largest nesting depth of arrays/objects in `text` (strings are skipped), computed without
// building anything, so that deeply nested input is refused before it is parsed.
int jsonNestingDepth(std::string_view text);

std::string errorMessage(std::string_view message, std::optional<uint64_t> seq);
std::string sceneMessage(uint64_t seq, const nlohmann::json& scene);
// The renderer's colour maps (render::TransferFunction::presetNames) as the page draws them:
// [{"name": "viridis", "points": [[x, r, g, b], ...]}, ...]. The page keeps no copy of its own.
nlohmann::json colormapsJson();
std::string helloMessage(const DataInfo& info, const Histogram& h, const ViewState& defaults,
                         const ViewLimits& limits, std::string_view source);

// Everything the page shows about one delivered frame.
struct FrameReport {
    uint64_t seq = 0;
    uint64_t frame = 0;
    uint32_t width = 0, height = 0;          // as sent
    uint32_t fullWidth = 0, fullHeight = 0;  // the view's full resolution
    double scale = 1;
    bool final = true;
    double encodeMs = 0;
    size_t imageBytes = 0;
    double fps = 0;               // frames delivered in the last second
    uint64_t cancelled = 0;       // frames cancelled so far on this connection
    FrameStats stats;
};
std::string statsMessage(const FrameReport& r);
nlohmann::json frameHeader(const FrameReport& r, std::string_view type, std::string_view format);

// [uint32 LE header length][header][payload].
std::vector<uint8_t> packFrame(const std::string& header, const std::vector<uint8_t>& payload);

}  // namespace vmdsm::viewer
