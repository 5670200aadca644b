// Recorded interactive sessions (paper §5, Figure 9): per frame a camera, an isovalue and a
// timestep. `vmdsm session` replays one through the cluster and writes per-frame statistics.
//
// File format (docs/sessions.md): JSON lines, one frame per line,
//   {"camera": {"eye": [x,y,z], "target": [x,y,z], "up": [x,y,z], "fovy": 40},
//    "isovalue": 128, "timestep": 270}
// or one JSON document: an array of such objects, or {"frames": [ ... ]}. The camera is read and
// written by the codec scene files and the viewer share (render/view_json.h: "fovy", default 40;
// the old "fov" is read too), so a frame's camera pasted into a scene file works. It is in world
// space (voxel (x, y, z) at (x·sx, y·sy, z·sz)), as in the viewer's ViewState; other keys of a
// viewer's recording ("mode", "effects", "width", "seq", "t", …) are accepted and ignored, so the
// viewer's recordings replay as they are. A missing "timestep" keeps the previous frame's (the
// run's own, kRunTimestep, at first); "isovalue" and "camera" are required in the first frame
// and default to the previous frame's after that. Errors name the file, the line and the field.
//
// builtin:fig9 reproduces the shape of the paper's session over any volume (560 frames): the
// whole volume in view; the isovalue changes suddenly at frame 44 and gradually over 95–107;
// the view rotates around the volume over 161–233; zooms in on a small region over 286–344;
// the isovalue changes over 414–434 and at 460; the view pans over 500–555.
//
// Plain values and pure functions.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "render/camera.h"
#include "volume/brick_layout.h"
#include "volume/result.h"
#include "volume/world_transform.h"

namespace vmdsm::cluster {

// A frame's timestep when neither it nor an earlier frame gave one: the run's (--timestep).
inline constexpr int kRunTimestep = -1;

struct SessionFrame {
    render::CameraSpec camera;
    double isovalue = 0;
    int timestep = kRunTimestep;  // a procedural volume switches to it (timestep_change.h)
    int index = 0;  // frame number in the recording
};

struct Session {
    std::string name;  // file name, or "builtin:fig9"
    std::vector<SessionFrame> frames;
};

// What builtin:fig9 needs to know about the volume.
struct SessionVolume {
    volume::Dims3 dims{256, 256, 256};
    std::array<double, 3> spacing{1, 1, 1};
    // The dataset's index-to-world transform; none: spacing only. Cameras frame its world box.
    std::optional<volume::WorldTransform> indexToWorld;
    double valueMin = 0, valueMax = 255;
    double isovalue = 128;  // the session's starting isovalue
    int timestep = 270;
};

inline constexpr int kFig9Frames = 560;

Session builtinFig9(const SessionVolume& v);

Result<Session> parseSession(const std::string& text, const std::string& name);
Result<Session> loadSession(const std::string& path);
// "builtin:fig9" or a file.
Result<Session> resolveSession(const std::string& spec, const SessionVolume& v);
// One JSON line per frame (the format above).
std::string toJsonLines(const Session& s);
nlohmann::json frameToJson(const SessionFrame& f);

// Keeps every k-th frame (k >= 1; frame 0 always kept) and, if limit > 0, at most `limit`
// frames.
Session subsample(const Session& s, int every, int limit = 0);

}  // namespace vmdsm::cluster
