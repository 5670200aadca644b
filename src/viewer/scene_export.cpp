#include "viewer/scene_export.h"

#include "render/view_json.h"
#include "viewer/tile_renderer_source.h"

namespace vmdsm::viewer {

namespace {
nlohmann::json vec(const render::Vec3& v) { return {v.x, v.y, v.z}; }
}  // namespace

nlohmann::json sceneJson(const ViewState& view, const std::string& dataset) {
    ViewState full = view;
    full.scale = 1.0;  // the scene is the full-resolution frame
    const render::FrameSpec s = TileRendererSource::fromView(full);
    nlohmann::json j;
    j["description"] = "saved by vmdsm view";
    j["dataset"] = dataset;
    j["mode"] = s.mode == render::Mode::kMip ? "mip" : s.mode == render::Mode::kDvr ? "dvr" : "isosurface";
    nlohmann::json surfaces = nlohmann::json::array();
    for (const render::Surface& f : s.surfaces)
        surfaces.push_back({{"isovalue", f.isovalue}, {"color", vec(f.color)}});
    j["surfaces"] = surfaces;
    j["camera"] = render::cameraToJson(s.camera);
    j["image"] = {{"width", s.width}, {"height", s.height}, {"tile", s.tileSize}};
    nlohmann::json lights = nlohmann::json::array();
    for (const render::Light& l : s.lights) {
        nlohmann::json o{{"color", vec(l.color)}, {"intensity", l.intensity}};
        if (l.type == render::LightType::kPoint) {
            o["type"] = "point";
            o["position"] = vec(l.position);
        } else {
            o["type"] = "directional";
            o["direction"] = vec(l.direction);
        }
        lights.push_back(o);
    }
    j["lights"] = lights;
    j["ambient"] = s.ambient;
    j["diffuse"] = s.diffuse;
    nlohmann::json fx = nlohmann::json::array();
    for (render::Effects e : {render::effect::kPhong, render::effect::kShadows, render::effect::kDepthCue})
        if (s.effects & e) fx.push_back(render::effectName(e));
    j["effects"] = fx;
    j["mip"] = {{"window", {s.mip.lo, s.mip.hi}}, {"color", vec(s.mip.color)}};
    j["dvr"] = {{"window", {s.dvr.lo, s.dvr.hi}},
                {"step", s.dvr.step},
                {"unit_distance", s.dvr.unitDistance},
                {"early_termination", s.dvr.earlyTermination},
                {"shading", s.dvr.shading},
                {"method", s.dvr.preintegrated ? "preintegrated" : "sampled"}};
    j["transfer_function"] = toJson(view.transfer);
    j["background"] = vec(s.background);
    j["view"] = render::viewName(s.view);
    return j;
}

}  // namespace vmdsm::viewer
