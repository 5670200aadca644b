// `vmdsm render SCENE.json -o out.png` or `vmdsm render DATASET -o out.png`: renders one frame of
// a scene (render/scene.h) on this machine over a replicated bricked volume (mmapped, read through
// PointerAccess), writes PNG (or EXR), prints the frame time and the renderer's counters.
//
// Without a scene file the frame is the scene file's defaults: the camera frames the data's
// bounds (bindScene), a key and a fill light, and the isovalue the viewer starts with (Otsu's threshold of
// the value histogram, viewer/frame_source.h), also when a scene file gives no isovalue. Every
// scene field has a command-line option, which replaces the scene's value and satisfies a field
// the scene requires (--isovalue for a scene without one). The options are applied to the parsed
// scene, not to its JSON, so an error names the option ("--isovalue[0]: ...").
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/cluster_bootstrap.h"
#include "app/cluster_cli.h"
#include "app/commands.h"
#include "app/dataset_input.h"
#include "app/deprecated_alias.h"
#include "render/image_io.h"
#include "render/scene.h"
#include "cluster/render_instances.h"
#include "viewer/frame_source.h"
#include "volume/bricked_volume.h"

namespace vmdsm::app {

namespace {

namespace fs = std::filesystem;

struct RenderOptions {
    std::string input;  // the positional: a scene file or a bricked dataset ("" with --dataset)
    std::string output, dataset, method, view, effects, projection, mode;
    int width = 0, height = 0, tile = 0, repeat = 1;
    unsigned threads = 0;
    bool exr = false, noMacrocells = false, macrocells = false;
    std::vector<double> isovalues, colors, opacities, eye, target, up, background, mipWindow, mipColor,
        depthCueColor, dvrWindow;
    std::string transferFunction;  // a colour map's name or a JSON file
    std::string dvrMethod, normals;
    double dvrStep = 0, earlyTermination = 0, dvrUnitDistance = 0, surfaceEarlyTermination = 0;
    int samplesPerPixel = 0;
    bool dvrShading = false;
    std::vector<std::string> lights;
    double fov = 0, cameraHeight = 0, ambient = 0, diffuse = 0, specular = 0, shininess = 0,
           depthCueStart = 0, depthCueEnd = 0, depthCueStrength = 0, shadowBias = 0;
    // The options the command line gave, by their long name ("--fov"): a value of 0 is a value.
    std::set<std::string> given;
    std::string packets;  // "on" | "off" | "" (the scene's)
    // Over a cluster (the bootstrap says size > 1): the DSM, scheduling and cluster flags.
    ClusterCliArgs cluster;

    bool has(const char* name) const { return given.count(name) > 0; }
};

int error(const std::string& msg) {
    std::fprintf(stderr, "vmdsm render: error: %s\n", msg.c_str());
    return 1;
}

// `v` (from a comma-separated option) as one vector of 3 numbers.
Status vec3From(const std::vector<double>& v, const char* name, render::Vec3& out) {
    if (v.size() != 3) return fail(name, ": needs 3 numbers x,y,z (got ", v.size(), ")");
    out = {v[0], v[1], v[2]};
    return Status::Ok();
}

// --light KIND:X,Y,Z[:INTENSITY[:R,G,B]] with KIND directional (X,Y,Z the direction the light
// travels) or point (X,Y,Z its position); "headlight" alone a light along the view, "default"
// alone no light of the scene's (so the default key and fill lights).
Result<std::optional<render::Light>> parseLight(const std::string& spec) {
    if (spec == "default") return std::optional<render::Light>();
    if (spec == "headlight") {
        render::Light l;
        l.type = render::LightType::kHeadlight;
        return std::optional<render::Light>(l);
    }
    std::vector<std::string> parts;
    for (size_t pos = 0;;) {
        const size_t colon = spec.find(':', pos);
        parts.push_back(spec.substr(pos, colon - pos));
        if (colon == std::string::npos) break;
        pos = colon + 1;
    }
    const std::string where = "--light " + spec;
    auto numbers = [&](const std::string& text, size_t want, std::vector<double>& out) -> Status {
        std::istringstream in(text);
        std::string item;
        while (std::getline(in, item, ',')) {
            size_t used = 0;
            double x = 0;
            try {
                x = std::stod(item, &used);
            } catch (const std::exception&) {
                used = 0;
            }
            if (used == 0 || used != item.size() || !std::isfinite(x))
                return fail(where, ": \"", item, "\" is not a number");
            out.push_back(x);
        }
        if (out.size() != want) return fail(where, ": \"", text, "\" needs ", want, " numbers");
        return Status::Ok();
    };
    if (parts.size() < 2 || parts.size() > 4 || (parts[0] != "directional" && parts[0] != "point"))
        return fail(where, ": expected directional:X,Y,Z or point:X,Y,Z, then optionally "
                           ":INTENSITY and :R,G,B (or headlight, or default)");
    render::Light l;
    l.type = parts[0] == "point" ? render::LightType::kPoint : render::LightType::kDirectional;
    std::vector<double> xyz, intensity, rgb;
    VMDSM_TRY(numbers(parts[1], 3, xyz));
    (l.type == render::LightType::kPoint ? l.position : l.direction) = {xyz[0], xyz[1], xyz[2]};
    if (parts.size() > 2) {
        VMDSM_TRY(numbers(parts[2], 1, intensity));
        l.intensity = intensity[0];
    }
    if (parts.size() > 3) {
        VMDSM_TRY(numbers(parts[3], 3, rgb));
        l.color = {rgb[0], rgb[1], rgb[2]};
    }
    return std::optional<render::Light>(l);
}

// The command line over the scene: each option given replaces the scene's value (the dataset is
// the caller's). Errors name the option.
Status applyOverrides(const RenderOptions& o, render::Scene& s) {
    render::FrameSpec& f = s.frame;
    if (o.width) f.width = o.width;
    if (o.height) f.height = o.height;
    if (o.tile) f.tileSize = o.tile;
    if (!o.method.empty()) {
        auto m = render::Method::parse(o.method);
        if (!m) return fail("--", m.message());  // "--method: ..."
        f.method = *m;
    }
    if (!o.normals.empty()) {
        if (o.normals == "cell") f.normals = render::Normals::kCell;
        else if (o.normals == "smooth") f.normals = render::Normals::kSmooth;
        else return fail("--normals: unknown \"", o.normals, "\" (known: cell, smooth)");
    }
    if (!o.view.empty()) {
        auto v = render::parseView(o.view);
        if (!v) return fail("--", v.message());  // "--view: ..."
        f.view = *v;
    }
    if (!o.effects.empty()) {
        f.effects = render::effect::kNone;
        size_t pos = 0;
        while (pos <= o.effects.size()) {
            const size_t comma = std::min(o.effects.find(',', pos), o.effects.size());
            const std::string e = o.effects.substr(pos, comma - pos);
            pos = comma + 1;
            if (e == "none" || e == "lambertian" || e.empty()) continue;
            if (e == "phong") f.effects |= render::effect::kPhong;
            else if (e == "shadows") f.effects |= render::effect::kShadows;
            else if (e == "depth_cue") f.effects |= render::effect::kDepthCue;
            else if (e == "mip") f.mode = render::Mode::kMip;
            else
                return fail("--effects: unknown effect \"", e,
                            "\" (known: lambertian, phong, shadows, depth_cue, mip, none)");
        }
        if (f.mode == render::Mode::kMip) f.effects = render::effect::kNone;
    }
    if (o.noMacrocells) f.useMacrocells = false;
    if (o.macrocells) f.useMacrocells = true;
    if (!o.packets.empty()) f.packets = o.packets == "on";
    if (!o.isovalues.empty()) {
        if (o.isovalues.size() > size_t(render::kMaxSurfaces))
            return fail("--isovalue: ", o.isovalues.size(), " isovalues (at most ",
                        render::kMaxSurfaces, ")");
        std::vector<render::Surface> surfaces;
        s.isoFields.clear();
        for (size_t i = 0; i < o.isovalues.size(); ++i) {
            render::Surface sf{o.isovalues[i], i < f.surfaces.size() ? f.surfaces[i].color
                                                                     : render::defaultSurfaceColor(i)};
            surfaces.push_back(sf);
            s.isoFields.push_back("--isovalue[" + std::to_string(i) + "]");
        }
        f.surfaces = surfaces;
        f.mode = render::Mode::kIsosurface;
    }
    if (!o.colors.empty()) {
        if (o.colors.size() % 3 != 0)
            return fail("--color: needs 3 numbers r,g,b per surface (got ", o.colors.size(), ")");
        if (o.colors.size() / 3 > f.surfaces.size())
            return fail("--color: ", o.colors.size() / 3, " colours for ", f.surfaces.size(),
                        " surface(s)");
        for (size_t i = 0; i < o.colors.size() / 3; ++i)
            f.surfaces[i].color = {o.colors[3 * i], o.colors[3 * i + 1], o.colors[3 * i + 2]};
    }
    if (!o.opacities.empty()) {
        if (o.opacities.size() > f.surfaces.size())
            return fail("--opacity: ", o.opacities.size(), " opacities for ", f.surfaces.size(),
                        " surface(s)");
        for (size_t i = 0; i < o.opacities.size(); ++i) {
            if (!(o.opacities[i] >= 0 && o.opacities[i] <= 1))
                return fail("--opacity[", i, "]: ", (std::ostringstream() << o.opacities[i]).str(),
                            " must be in [0, 1]");
            f.surfaces[i].opacity = o.opacities[i];
        }
    }
    if (o.has("--surface-early-termination")) f.surfaceEarlyTermination = o.surfaceEarlyTermination;
    if (o.has("--samples-per-pixel")) f.samplesPerPixel = o.samplesPerPixel;
    if (!o.eye.empty()) {
        VMDSM_TRY(vec3From(o.eye, "--eye", f.camera.eye));
        s.hasEye = true;
    }
    if (!o.target.empty()) {
        VMDSM_TRY(vec3From(o.target, "--target", f.camera.target));
        s.hasTarget = true;
    }
    if (!o.up.empty()) {
        VMDSM_TRY(vec3From(o.up, "--up", f.camera.up));
        s.hasUp = true;
    }
    if (o.has("--fov")) f.camera.fovDeg = o.fov;
    if (!o.projection.empty()) {
        if (o.projection == "perspective") f.camera.projection = render::Projection::kPerspective;
        else if (o.projection == "orthographic") f.camera.projection = render::Projection::kOrthographic;
        else return fail("--projection: unknown projection \"", o.projection, "\"");
    }
    if (o.has("--camera-height")) {
        f.camera.height = o.cameraHeight;
        s.hasHeight = true;
    }
    if (!o.lights.empty()) {
        f.lights.clear();
        for (const std::string& spec : o.lights) {
            auto l = parseLight(spec);
            if (!l) return l.error();
            if (*l) f.lights.push_back(**l);
        }
    }
    if (o.has("--ambient")) f.ambient = o.ambient;
    if (o.has("--diffuse")) f.diffuse = o.diffuse;
    if (o.has("--specular")) f.phong.specular = o.specular;
    if (o.has("--shininess")) f.phong.shininess = o.shininess;
    if (o.has("--depth-cue-start")) f.depthCue.start = o.depthCueStart;
    if (o.has("--depth-cue-end")) f.depthCue.end = o.depthCueEnd;
    if (o.has("--depth-cue-strength")) f.depthCue.strength = o.depthCueStrength;
    if (!o.depthCueColor.empty()) {
        VMDSM_TRY(vec3From(o.depthCueColor, "--depth-cue-color", f.depthCue.color));
        f.depthCue.useBackground = false;
    }
    if (!o.mipWindow.empty()) {
        if (o.mipWindow.size() != 2 || !(o.mipWindow[1] > o.mipWindow[0]))
            return fail("--mip-window: needs LO,HI with LO < HI");
        f.mip.lo = o.mipWindow[0];
        f.mip.hi = o.mipWindow[1];
    }
    if (!o.mipColor.empty()) VMDSM_TRY(vec3From(o.mipColor, "--mip-color", f.mip.color));
    if (!o.background.empty()) VMDSM_TRY(vec3From(o.background, "--background", f.background));
    if (o.has("--shadow-bias")) f.shadowBias = o.shadowBias;
    // Last: --mode says what the frame is whatever --effects mip or --isovalue implied.
    if (o.mode == "isosurface") f.mode = render::Mode::kIsosurface;
    if (o.mode == "mip") {
        f.mode = render::Mode::kMip;
        f.effects = render::effect::kNone;
    }
    if (o.mode == "dvr") {
        f.mode = render::Mode::kDvr;
        f.effects = render::effect::kNone;
    }
    if (!o.dvrWindow.empty()) {
        if (o.dvrWindow.size() != 2 || !(o.dvrWindow[1] > o.dvrWindow[0]))
            return fail("--dvr-window: needs LO,HI with LO < HI");
        f.dvr.lo = o.dvrWindow[0];
        f.dvr.hi = o.dvrWindow[1];
    }
    if (o.has("--dvr-step")) f.dvr.step = o.dvrStep;
    if (o.has("--early-termination")) f.dvr.earlyTermination = o.earlyTermination;
    if (o.has("--dvr-unit-distance")) f.dvr.unitDistance = o.dvrUnitDistance;
    if (o.dvrShading) f.dvr.shading = true;
    if (!o.dvrMethod.empty()) f.dvr.preintegrated = o.dvrMethod == "preintegrated";
    if (!o.transferFunction.empty()) {
        // A colour map by name, else a JSON file holding the scene's "transfer_function" object.
        const auto names = render::TransferFunction::presetNames();
        Result<render::TransferFunction> tf = fail("");
        if (std::find(names.begin(), names.end(), o.transferFunction) != names.end()) {
            tf = render::TransferFunction::preset(o.transferFunction, "--transfer-function");
        } else {
            std::ifstream in(o.transferFunction, std::ios::binary);
            if (!in)
                return fail("--transfer-function: \"", o.transferFunction,
                            "\" is neither a colour map (", [&] {
                                std::string all;
                                for (const std::string& n : names) all += (all.empty() ? "" : ", ") + n;
                                return all;
                            }(),
                            ") nor a readable file: ", std::strerror(errno));
            std::stringstream ss;
            ss << in.rdbuf();
            nlohmann::json j;
            try {
                j = nlohmann::json::parse(ss.str());
            } catch (const std::exception& e) {
                return fail(o.transferFunction, ": not valid JSON: ", e.what());
            }
            tf = render::TransferFunction::fromJson(j, o.transferFunction);
        }
        if (!tf) return tf.error();
        f.mip.transfer = std::make_shared<const render::TransferFunction>(std::move(*tf));
        f.dvr.transfer = f.mip.transfer;
    }
    return Status::Ok();
}

// The scene file as JSON, with loadScene's messages for a file that cannot be read or parsed.
Result<nlohmann::json> readSceneJson(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return fail(path, ": cannot open scene file: ", std::strerror(errno));
    std::stringstream ss;
    ss << in.rdbuf();
    if (in.bad()) return fail(path, ": read error");
    try {
        return nlohmann::json::parse(ss.str());
    } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range: 1e400
        return fail(path, ": not valid JSON: ", e.what());
    }
}

std::string exrPathFor(const std::string& out) {
    fs::path p(out);
    return p.replace_extension(".exr").string();
}

// `vmdsm render` launched as a cluster (vmdsm launch, mpirun, a host file): the same image,
// rendered by the workers of cluster::runCluster as a one-frame session of the scene (its
// camera, isovalues, effects, method, view and image size, after the command line's
// overrides); rank 0 writes it. --threads is per worker (default 2), --repeat renders the frame
// that many times.
int runRenderOnCluster(const RenderOptions& o, render::Scene scene) {
    ClusterCliArgs a = o.cluster;
    a.scene = scene.path;
    a.volume = scene.dataset;
    a.width = scene.frame.width;
    a.height = scene.frame.height;
    a.tile = scene.frame.tileSize;
    a.preparedScene = std::move(scene);
    if (o.has("--threads")) a.threads = o.threads;
    if (o.exr && a.pixels == "rgb") a.pixels = "full";  // depth and normals for the aux EXR
    SessionOutputs out;
    out.sessionSpec = "scene";
    out.output = o.output;
    out.repeat = std::max(1, o.repeat);
    if (o.exr) out.auxOutput = fs::path(o.output).extension() == ".exr" ? o.output : exrPathFor(o.output);
    return runSessionCommand(a, out);
}

int runRender(const RenderOptions& o) {
    // What the positional is: a scene file, a bricked dataset, or a file to brick first.
    std::string scenePath, dataset = o.dataset;
    if (!o.input.empty()) {
        switch (classifyInput(o.input)) {
            case InputKind::kScene: scenePath = o.input; break;
            case InputKind::kDataset:
            case InputKind::kSeries:
                if (!o.dataset.empty())
                    return error("two datasets: " + o.input + " and --dataset " + o.dataset);
                dataset = o.input;
                break;
            case InputKind::kOther:
            case InputKind::kMissing: {
                const Status st = checkBrickedDataset(o.input);
                return error(st.ok() ? o.input + ": changed while it was read" : st.message());
            }
        }
    } else if (dataset.empty()) {
        return error("nothing to render: give a bricked dataset (vmdsm render DATASET -o out.png), "
                     "a scene file or --dataset");
    }

    nlohmann::json j = nlohmann::json::object();
    if (!scenePath.empty()) {
        auto text = readSceneJson(scenePath);
        if (!text) return error(text.message());
        j = std::move(*text);
    }
    // The parser demands an isovalue of an isosurface scene; a scene without one (or no scene)
    // gets a stand-in here, which --isovalue or the data's Otsu threshold replaces below.
    const bool isoMissing = j.is_object() && !j.contains("isovalue") && !j.contains("surfaces");
    if (isoMissing) j["isovalue"] = 0.0;
    auto parsed = render::parseScene(j, scenePath.empty() ? "command line" : scenePath);
    if (!parsed) return error(parsed.message());
    render::Scene scene = std::move(*parsed);
    if (Status st = applyOverrides(o, scene); !st.ok()) return error(st.message());
    if (!dataset.empty()) scene.dataset = dataset;
    auto sceneError = [&](const std::string& m) {
        return error(scenePath.empty() ? m : scene.error(m).message);
    };
    if (scene.dataset.empty())
        return sceneError("dataset: missing (give \"dataset\" in the scene or --dataset)");
    if (!fs::exists(scene.dataset))
        return sceneError("dataset: " + scene.dataset + ": no such file");
    // A time series renders one step's file here (--timestep: the last step at or before it);
    // over a cluster the workers open the series and start from that step.
    std::string seriesPath;
    if (classifyInput(scene.dataset) == InputKind::kSeries) {
        auto step = datasetFileFor(scene.dataset, o.cluster.timestep);
        if (!step) return sceneError("dataset: " + step.message());
        seriesPath = scene.dataset;
        scene.dataset = *step;
    }
    if (Status st = checkBrickedDataset(scene.dataset); !st.ok())
        return sceneError("dataset: " + st.message());

    // The viewer's first isovalue: Otsu's threshold of the value histogram. Every rank of a
    // cluster computes it from the same file, so all agree without a message.
    std::optional<volume::BrickedVolume> vol;
    const bool otsu =
        isoMissing && o.isovalues.empty() && scene.frame.mode == render::Mode::kIsosurface;
    if (otsu) {
        auto opened = volume::BrickedVolume::open(scene.dataset);
        if (!opened) return sceneError("dataset: " + opened.message());
        scene.frame.surfaces[0].isovalue = viewer::otsuThreshold(viewer::computeHistogram(*opened));
        scene.isoFields = {"isovalue (Otsu threshold of the data)"};
        vol.emplace(std::move(*opened));
    }
    {
        auto cluster = app::resolveCluster(o.cluster.net);
        if (!cluster) return error(cluster.message());
        if (cluster->size > 1) {
            vol.reset();
            if (!seriesPath.empty()) scene.dataset = seriesPath;
            return runRenderOnCluster(o, std::move(scene));
        }
    }
    if (!vol) {
        auto opened = volume::BrickedVolume::open(scene.dataset);
        if (!opened) return sceneError("dataset: " + opened.message());
        vol.emplace(std::move(*opened));
    }
    if (Status st = render::bindScene(scene, vol->header()); !st.ok()) return error(st.message());

    render::VolumeView view;
    view.indexToWorld = vol->header().indexToWorld;
    view.grid = &vol->macrocells();
    view.spacing = vol->header().spacing;
    view.brickEdge = vol->layout().brickEdge();
    view.valueMin = vol->header().valueMin;
    view.valueMax = vol->header().valueMax;
    auto ctx = render::FrameContext::create(scene.frame, view);
    if (!ctx) return error(scene.error(ctx.message()).message);

    const unsigned threads =
        o.threads ? o.threads : std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
    render::RenderThreadPool pool("render");
    if (Status st = pool.start(threads); !st.ok()) return error(st.message());
    const render::FrameSpec& f = ctx->spec();
    render::Framebuffer fb(f.width, f.height);
    std::vector<double> times, cpuTimes;
    render::FrameStats last;
    for (int i = 0; i < std::max(1, o.repeat); ++i) {
        auto stats = volume::dispatchVoxel(vol->layout().voxelType(), [&](auto tag) {
            using T = decltype(tag);
            return render::renderFrame<volume::PointerAccess<T>>(
                pool, *ctx,
                [&](unsigned) { return volume::PointerAccess<T>(vol->layout(), vol->data()); },
                fb);
        });
        if (!stats) return error(stats.message());
        times.push_back(stats->seconds);
        cpuTimes.push_back(stats->cpuSeconds);
        last = *stats;
    }
    pool.stop();
    std::vector<double> sorted = times;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted[sorted.size() / 2];
    std::sort(cpuTimes.begin(), cpuTimes.end());
    const double cpuMedian = cpuTimes[cpuTimes.size() / 2];

    if (Status st = render::writeImage(fb, o.output); !st.ok()) return error(st.message());
    std::string exr;
    if (o.exr) {
        exr = fs::path(o.output).extension() == ".exr" ? o.output : exrPathFor(o.output);
        if (Status st = render::writeImage(fb, exr, {.aux = true}); !st.ok()) return error(st.message());
    }
    const auto& h = vol->header();
    std::printf("scene        %s\n",
                scenePath.empty() ? "none (defaults and the command line)" : scenePath.c_str());
    std::printf("dataset      %s (%llu x %llu x %llu %s)\n", scene.dataset.c_str(),
                (unsigned long long)h.dims[0], (unsigned long long)h.dims[1],
                (unsigned long long)h.dims[2], std::string(volume::voxelTypeName(h.voxelType)).c_str());
    std::printf("image        %d x %d, %d tiles of %d^2, %u threads\n", f.width, f.height,
                ctx->numTiles(), f.tileSize, threads);
    std::printf("mode         %s, method %s, view %s, macrocells %s\n",
                render::effectsName(ctx->effects()).c_str(), f.method.name().c_str(),
                render::viewName(f.view).c_str(), f.useMacrocells ? "on" : "off");
    if (f.mode == render::Mode::kIsosurface) {
        std::printf("isovalues   ");
        for (const auto& s : f.surfaces) std::printf(" %g", s.isovalue);
        std::printf("%s\n", otsu ? " (Otsu threshold of the data)" : "");
    }
    std::printf("camera       eye %g,%g,%g target %g,%g,%g\n", f.camera.eye.x, f.camera.eye.y,
                f.camera.eye.z, f.camera.target.x, f.camera.target.y, f.camera.target.z);
    const double rays = double(last.counters.primaryRays + last.counters.shadowRays);
    std::printf("frame time   %.2f ms wall (median of %zu, min %.2f ms), %.2f Mrays/s\n",
                median * 1e3, times.size(), sorted.front() * 1e3, rays / median * 1e-6);
    std::printf("cpu time     %.2f ms summed over the render threads (median), %.2f Mrays/s per "
                "CPU second\n",
                cpuMedian * 1e3, rays / cpuMedian * 1e-6);
    std::string counters = last.counters.toString();
    size_t pos = 0;
    while (pos < counters.size()) {
        const size_t nl = counters.find('\n', pos);
        std::printf("  %s\n", counters.substr(pos, nl - pos).c_str());
        pos = nl + 1;
    }
    std::printf("wrote        %s%s%s\n", o.output.c_str(), exr.empty() ? "" : " and ",
                exr.c_str());
    return 0;
}

}  // namespace

const char* const kRenderOutputHelp =
    "Output: the image at -o (PNG, or OpenEXR RGB for .exr); --exr also writes <output>.exr with\n"
    "Z (hit distance in world units, 0 on a miss), N.X N.Y N.Z (unit normal) and mask channels.\n"
    "Prints the wall and CPU time per frame and the counters (primary and shadow rays, hits,\n"
    "macrocells visited/skipped, cells visited, voxel reads, loadCell/loadCells calls, root\n"
    "iterations, degenerate normals). The image is the same for any --threads.\n"
    "Without a scene file (or with one that gives no isovalue) the isovalue is Otsu's threshold\n"
    "of the data's histogram (the viewer's first isovalue); the camera frames the data's bounds;\n"
    "a key light from above left of the camera and a weak fill light light it. Every scene field\n"
    "has an option, which replaces the scene's value.\n"
    "Examples: (examples/ holds scenes for the shared data sets, examples/brick.sh bricks them)\n"
    "  vmdsm render bonsai.vmdsm -o out.png\n"
    "  vmdsm render bonsai.vmdsm -o out.png --isovalue 40 --effects phong,shadows --width 1024\n"
    "  vmdsm render scene.json -o out.png\n"
    "  vmdsm render scene.json -o out.png --exr --view tiles+bricks --threads 4\n"
    "  vmdsm render scene.json -o out.png --effects phong,shadows --isovalue 40,90\n"
    "  vmdsm render scene.json -o base.png --method sampled:0.5 --no-macrocells --repeat 5\n"
    "  vmdsm render scene.json -o mip.png --mode mip --mip-window 20,200";

void addRenderCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "render", "Render one frame of a bricked dataset or a scene file (isosurfaces or MIP) on "
                  "this machine and write a PNG or EXR; prints the frame time and the counters");
    auto o = std::make_shared<RenderOptions>();
    cmd->add_option("SCENE_OR_DATASET", o->input,
                    "Scene file (JSON, see docs/renderer.md) or a bricked dataset (.vmdsm; vmdsm "
                    "brick makes one)");
    cmd->add_option("-o,--output", o->output, "Output image (.png, or .exr)")->required();
    cmd->add_option("--dataset", o->dataset, "Bricked dataset (overrides the scene's)");
    cmd->add_option("--timestep", o->cluster.timestep,
                    "A time series (the manifest vmdsm brick writes from several inputs): the "
                    "timestep to render, its last step at or before this (default 270)");
    auto* image = "Image";
    cmd->add_option("--width", o->width, "Image width in pixels (default 512)")
        ->check(CLI::Range(1, 65536))->group(image);
    cmd->add_option("--height", o->height, "Image height in pixels (default 512)")
        ->check(CLI::Range(1, 65536))->group(image);
    cmd->add_option("--tile", o->tile, "Tile edge in pixels (default 16)")
        ->check(CLI::Range(1, 4096))->group(image);
    cmd->add_option("--threads", o->threads, "Render threads (default: cores, at most 8)")
        ->check(CLI::Range(1, 256));
    auto* what = "What to draw";
    cmd->add_option("--mode", o->mode,
                    "isosurface | mip | dvr (direct volume rendering; default: the scene's, else "
                    "isosurface)")
        ->check(CLI::IsMember({"isosurface", "mip", "dvr"}))->group(what);
    cmd->add_option("--isovalue", o->isovalues,
                    "Isovalue(s), comma separated (replace the scene's; default: Otsu's threshold "
                    "of the data)")
        ->delimiter(',')->group(what);
    cmd->add_option("--color", o->colors,
                    "Surface colours r,g,b[,r,g,b...] in [0, 1], one per isovalue in order")
        ->delimiter(',')->group(what);
    cmd->add_option("--opacity", o->opacities,
                    "Surface opacities a[,a...] in [0, 1], one per isovalue in order (default 1; "
                    "any below 1: every crossing composited front to back)")
        ->delimiter(',')->group(what);
    cmd->add_option("--surface-early-termination", o->surfaceEarlyTermination,
                    "Transparent surfaces: stop a ray at this opacity (default 0.99; 1: never)")
        ->check(CLI::Range(0.0, 1.0))->group(what);
    cmd->add_option("--samples-per-pixel", o->samplesPerPixel,
                    "Antialiasing: rays per pixel at stratified positions (default 1)")
        ->check(CLI::Range(1, 256))->group(what);
    cmd->add_option("--mip-window", o->mipWindow,
                    "MIP: value window LO,HI (default: the data range)")
        ->delimiter(',')->group(what);
    cmd->add_option("--mip-color", o->mipColor, "MIP: colour r,g,b of the window's top")
        ->delimiter(',')->group(what);
    cmd->add_option("--transfer-function", o->transferFunction,
                    "MIP and DVR: a colour map (grayscale, viridis, inferno, plasma, cool-warm, "
                    "hot, jet) or a JSON file of the scene's transfer_function object")
        ->group(what);
    cmd->add_option("--dvr-window", o->dvrWindow,
                    "DVR: value window LO,HI the transfer function spans (default: the data range)")
        ->delimiter(',')->group(what);
    cmd->add_option("--dvr-step", o->dvrStep, "DVR: sample spacing in voxels (default 0.5)")
        ->check(CLI::Range(0.01, 8.0))->group(what);
    cmd->add_option("--dvr-unit-distance", o->dvrUnitDistance,
                    "DVR: the transfer function's opacity is per this many voxels (default 1)")
        ->check(CLI::Range(1e-6, 1e6))->group(what);
    cmd->add_option("--early-termination", o->earlyTermination,
                    "DVR: stop a ray at this opacity (default 0.99; 1: never)")
        ->check(CLI::Range(0.0, 1.0))->group(what);
    cmd->add_option("--dvr-method", o->dvrMethod,
                    "DVR: sampled (point samples, default) | preintegrated (segments through "
                    "pre-integrated tables)")
        ->check(CLI::IsMember({"sampled", "preintegrated"}))->group(what);
    cmd->add_flag("--dvr-shading", o->dvrShading,
                  "DVR: light each sample by its gradient (Lambert, the scene's lights)")
        ->group(what);
    cmd->add_option("--method", o->method,
                    "Intersection: exact | exact-float | reference | neubauer:K | linear | "
                    "sampled:DT (default: the scene's, else exact)")->group(what);
    cmd->add_option("--normals", o->normals,
                    "Surface normals: cell (the hit cell's trilinear gradient, the default) | "
                    "smooth (central differences at the cell's corners, interpolated: no "
                    "terraces on 8-bit data)")->group(what);
    cmd->add_option("--view", o->view,
                    "shaded | normal | tiles | bricks | tiles+bricks (default: the scene's, else "
                    "shaded)")->group(what);
    cmd->add_flag("--no-macrocells", o->noMacrocells,
                  "Walk every cell (the plain ray caster baseline)")->group(what);
    cmd->add_flag("--macrocells", o->macrocells,
                  "Skip empty space with the macrocells (the default; overrides a scene's "
                  "\"macrocells\": false)")->group(what);
    auto* camera = "Camera (default: framing the data's bounds)";
    cmd->add_option("--eye", o->eye, "Camera position x,y,z (world units)")
        ->delimiter(',')->group(camera);
    cmd->add_option("--target", o->target, "Camera target x,y,z")->delimiter(',')->group(camera);
    cmd->add_option("--up", o->up, "Camera up vector x,y,z (default +z)")
        ->delimiter(',')->group(camera);
    cmd->add_option("--fov", o->fov, "Vertical field of view in degrees (default 40)")
        ->group(camera);
    cmd->add_option("--projection", o->projection, "perspective | orthographic")->group(camera);
    cmd->add_option("--camera-height", o->cameraHeight,
                    "Orthographic: the view's height in world units (default: framing the data)")
        ->check(CLI::PositiveNumber)->group(camera);
    auto* shading = "Lights and shading";
    cmd->add_option("--light", o->lights,
                    "A light, replacing the scene's (repeat for more): directional:X,Y,Z (the "
                    "direction it travels) or point:X,Y,Z, then :INTENSITY and :R,G,B if wanted; "
                    "headlight (along the view); default for none of the scene's (a key and a "
                    "fill light, moving with the camera)")
        ->group(shading);
    cmd->add_option("--effects", o->effects,
                    "Comma list replacing the scene's: phong,shadows,depth_cue (lambertian is "
                    "always on), mip, or none")->group(shading);
    cmd->add_option("--ambient", o->ambient, "Ambient term (default 0.15)")
        ->check(CLI::NonNegativeNumber)->group(shading);
    cmd->add_option("--diffuse", o->diffuse, "Diffuse weight (default 0.85)")
        ->check(CLI::NonNegativeNumber)->group(shading);
    cmd->add_option("--specular", o->specular, "Phong: specular weight (default 0.4)")
        ->check(CLI::NonNegativeNumber)->group(shading);
    cmd->add_option("--shininess", o->shininess, "Phong: exponent (default 32)")
        ->check(CLI::NonNegativeNumber)->group(shading);
    cmd->add_option("--depth-cue-start", o->depthCueStart,
                    "Depth cue: distance where it begins (default: the volume's nearest point)")
        ->group(shading);
    cmd->add_option("--depth-cue-end", o->depthCueEnd,
                    "Depth cue: distance where it is strongest (default: the farthest point)")
        ->group(shading);
    cmd->add_option("--depth-cue-strength", o->depthCueStrength,
                    "Depth cue: blend weight at the end, 0..1 (default 0.75)")
        ->check(CLI::Range(0.0, 1.0))->group(shading);
    cmd->add_option("--depth-cue-color", o->depthCueColor,
                    "Depth cue: colour r,g,b to fade to (default: the background)")
        ->delimiter(',')->group(shading);
    cmd->add_option("--background", o->background, "Background colour r,g,b")
        ->delimiter(',')->group(shading);
    cmd->add_option("--shadow-bias", o->shadowBias,
                    "Shadow rays start this many voxels off the surface (default 0.05)")
        ->check(CLI::NonNegativeNumber)->group(shading);
    cmd->add_flag("--exr", o->exr,
                  "Also write an OpenEXR file (next to the output, .exr) with depth (Z), normal "
                  "(N.X, N.Y, N.Z) and mask channels");
    cmd->add_option("--packets", o->packets,
                    "Primary rays in packets of 8: on | off (default: the scene's, else off; "
                    "the same image, see docs/renderer.md)")
        ->check(CLI::IsMember({"on", "off"}));
    cmd->add_option("--repeat", o->repeat, "Render the frame N times and report the median")
        ->check(CLI::Range(1, 100000));
    deprecateAlias(cmd->add_option("--frames", o->repeat)->check(CLI::Range(1, 100000)), "render",
                   "--repeat");
    cmd->add_flag("-q,--quiet", o->cluster.quiet, "Cluster runs: less logging");
    addClusterOnlyOptions(cmd, o->cluster);
    cmd->footer(
        render::sceneFileHelp() + "\n\n" + kRenderOutputHelp + "\n\n" +
        "Over a cluster (vmdsm launch --nodes N -- render ..., mpirun, --hostfile): rank 0 "
        "supervises and writes the image, the other ranks own the volume's bricks (--dsm "
        "page|object|replicated) and render; --threads is then per worker. Example: vmdsm launch "
        "--nodes 3 -- render scene.json -o out.png --dsm page");
    cmd->callback([o, cmd, &exitCode] {
        for (const CLI::Option* opt : cmd->get_options())
            if (opt->count() > 0) o->given.insert(opt->get_name());
        exitCode = runRender(*o);
    });
}

}  // namespace vmdsm::app
