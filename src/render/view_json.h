// The JSON spelling of a view, the camera and the shading effects, shared by scene files
// (render/scene.h), session files (cluster/session.h) and the viewer's state (viewer/view_state.h
// and viewer/page/viewer.js, which write and read the same names), so that a camera copied from
// a recording or from the viewer works in a scene file as it is.
//
//   camera   {"eye": [x, y, z], "target": [x, y, z], "up": [x, y, z],
//             "fovy": vertical field of view in degrees (kDefaultFovY),
//             "projection": "perspective" | "orthographic", "height": world units (orthographic)}
//   effects  the names "phong", "shadows", "depth_cue" ("lambertian" is always on), either as an
//            array of names (a scene file: ["phong", "shadows"]) or as an object of booleans
//            (the viewer: {"shadows": true, "phong": false, "depth_cue": false})
//
// Deprecated spellings, accepted on input only and never written: "fov" for "fovy" (scene files
// before the codec), "highlights" for "phong" and "depthCue" for "depth_cue" (the viewer's
// state before the codec). Giving a name and its old spelling together is an error.
//
// Errors name the field by its path under the `path` the caller gives ("camera.fovy: expected a
// number, got string", "s.jsonl:3: camera.eye: missing"); the reading is base::JsonReader's.
// Pure functions, safe from any thread.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "render/camera.h"
#include "render/frame_spec.h"

namespace vmdsm::render {

// The field of view of a camera that gives none, everywhere (scenes, sessions, the viewer).
inline constexpr double kDefaultFovY = 40.0;

// Which fields a camera object gave; the others kept the value they had.
struct CameraGiven {
    bool eye = false, target = false, up = false, fovy = false, projection = false,
         height = false;
};

// What a reader demands of a camera object.
struct CameraRules {
    bool requireLookAt = false;     // eye and target must be given (a session's first frame)
    bool requireAll = false;        // eye, target, up and fovy must be given (the viewer)
    bool allowProjection = true;    // "projection" and "height" (the viewer is perspective only)
    bool rejectUnknownKeys = true;  // false: other keys are ignored (session files)
};

// Reads the camera object `j` into `camera`, which holds the defaults (or the previous frame's
// camera) for the fields `j` does not give. `path` names `j` in errors ("camera").
Status readCamera(const nlohmann::json& j, const std::string& path, const CameraRules& rules,
                  CameraSpec& camera, CameraGiven* given = nullptr);

// {"eye", "target", "up", "fovy"}, and "projection" and "height" for an orthographic camera.
nlohmann::json cameraToJson(const CameraSpec& camera);

// The effect one name stands for, new or deprecated spelling ("lambertian": kNone); nullopt for
// a name that is none (and for "mip", a mode).
std::optional<Effects> effectFromName(std::string_view name);
// "phong", "shadows", "depth_cue" for one of kPhong, kShadows, kDepthCue.
std::string_view effectName(Effects single);

// Reads effects given as an array of names or an object of booleans (see above). With
// `requireAll` an object must give every effect (the viewer's state is complete).
Result<Effects> readEffects(const nlohmann::json& j, const std::string& path,
                            bool requireAll = false);

// The object form, every effect present: {"phong": b, "shadows": b, "depth_cue": b}.
nlohmann::json effectsToJson(Effects effects);

}  // namespace vmdsm::render
