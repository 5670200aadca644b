// `vmdsm render SCENE.json -o out.png`: renders one frame of a scene (render/scene.h) on this
// machine over a replicated bricked volume (mmapped, read through PointerAccess), writes PNG (or
// EXR), prints the frame time and the renderer's counters. Command-line options override the
// scene's image size, method, view, effects, isovalues and camera.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/cluster_cli.h"
#include "app/commands.h"
#include "app/deprecated_alias.h"
#include "render/image_io.h"
#include "render/scene.h"
#include "render/tile_renderer.h"
#include "volume/bricked_volume.h"

namespace vmdsm::app {

namespace {

namespace fs = std::filesystem;

struct RenderOptions {
    std::string scene, output, dataset, method, view, effects, projection;
    int width = 0, height = 0, tile = 0, repeat = 1;
    unsigned threads = 0;
    bool exr = false, noMacrocells = false;
    std::vector<double> isovalues, eye, target, up;
    double fov = 0;
    bool fovGiven = false;
    // Over a cluster (the bootstrap says size > 1): the DSM, scheduling and cluster flags.
    ClusterCliArgs cluster;
    bool threadsGiven = false;
};

int error(const std::string& msg) {
    std::fprintf(stderr, "vmdsm render: error: %s\n", msg.c_str());
    return 1;
}

Status applyOverrides(const RenderOptions& o, render::Scene& s) {
    render::FrameSpec& f = s.frame;
    if (!o.dataset.empty()) s.dataset = o.dataset;
    if (o.width) f.width = o.width;
    if (o.height) f.height = o.height;
    if (o.tile) f.tileSize = o.tile;
    if (!o.method.empty()) {
        auto m = render::Method::parse(o.method);
        if (!m) return fail("--", m.message());
        f.method = *m;
    }
    if (!o.view.empty()) {
        auto v = render::parseView(o.view);
        if (!v) return fail("--", v.message());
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
    if (!o.isovalues.empty()) {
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
    auto vec3 = [](const std::vector<double>& v, const char* name, render::Vec3& out,
                   bool& given) -> Status {
        if (v.empty()) return Status::Ok();
        if (v.size() != 3) return fail("--", name, ": needs 3 numbers x,y,z");
        out = {v[0], v[1], v[2]};
        given = true;
        return Status::Ok();
    };
    VMDSM_TRY(vec3(o.eye, "eye", f.camera.eye, s.hasEye));
    VMDSM_TRY(vec3(o.target, "target", f.camera.target, s.hasTarget));
    VMDSM_TRY(vec3(o.up, "up", f.camera.up, s.hasUp));
    if (o.fovGiven) f.camera.fovDeg = o.fov;
    if (!o.projection.empty()) {
        if (o.projection == "perspective") f.camera.projection = render::Projection::kPerspective;
        else if (o.projection == "orthographic") f.camera.projection = render::Projection::kOrthographic;
        else return fail("--projection: unknown projection \"", o.projection, "\"");
    }
    return Status::Ok();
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
    if (o.threadsGiven) a.threads = o.threads;
    if (o.exr && a.pixels == "rgb") a.pixels = "full";  // depth and normals for the aux EXR
    SessionOutputs out;
    out.sessionSpec = "scene";
    out.output = o.output;
    out.repeat = std::max(1, o.repeat);
    if (o.exr) out.auxOutput = fs::path(o.output).extension() == ".exr" ? o.output : exrPathFor(o.output);
    return runSessionCommand(a, out);
}

int runRender(const RenderOptions& o) {
    auto loaded = render::loadScene(o.scene);
    if (!loaded) return error(loaded.message());
    render::Scene scene = std::move(*loaded);
    if (Status st = applyOverrides(o, scene); !st.ok()) return error(st.message());
    if (scene.dataset.empty())
        return error(scene.error("dataset: missing (give \"dataset\" in the scene or --dataset)").message);
    if (!fs::exists(scene.dataset))
        return error(scene.error("dataset: " + scene.dataset + ": no such file").message);
    {
        auto cluster = net::resolveCluster(o.cluster.net);
        if (!cluster) return error(cluster.message());
        if (cluster->size > 1) return runRenderOnCluster(o, std::move(scene));
    }
    auto vol = volume::BrickedVolume::open(scene.dataset);
    if (!vol) return error(scene.error("dataset: " + vol.message()).message);
    if (Status st = render::bindScene(scene, vol->header()); !st.ok()) return error(st.message());

    render::VolumeView view;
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
    std::printf("scene        %s\n", o.scene.c_str());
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
        std::printf("\n");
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
    "Examples:\n"
    "  vmdsm render scene.json -o out.png\n"
    "  vmdsm render scene.json -o out.png --exr --view tiles+bricks --threads 4\n"
    "  vmdsm render scene.json -o out.png --effects phong,shadows --isovalue 40,90\n"
    "  vmdsm render scene.json -o base.png --method sampled:0.5 --no-macrocells --repeat 5\n"
    "  vmdsm render scene.json -o mip.png --effects mip";

void addRenderCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "render", "Render one frame of a scene file (isosurfaces or MIP) on this machine and write "
                  "a PNG or EXR; prints the frame time and the renderer's counters");
    auto o = std::make_shared<RenderOptions>();
    cmd->add_option("SCENE", o->scene, "Scene file (JSON, see docs/renderer.md)")->required();
    cmd->add_option("-o,--output", o->output, "Output image (.png, or .exr)")->required();
    cmd->add_option("--dataset", o->dataset, "Bricked dataset (overrides the scene's)");
    cmd->add_option("--width", o->width, "Image width in pixels")->check(CLI::Range(1, 65536));
    cmd->add_option("--height", o->height, "Image height in pixels")->check(CLI::Range(1, 65536));
    cmd->add_option("--tile", o->tile, "Tile edge in pixels (default 16)")->check(CLI::Range(1, 4096));
    cmd->add_option("--threads", o->threads, "Render threads (default: cores, at most 8)")
        ->check(CLI::Range(1, 256));
    cmd->add_option("--method", o->method,
                    "Intersection: exact | exact-float | reference | neubauer:K | linear | "
                    "sampled:DT (default: the scene's, else exact)");
    cmd->add_option("--view", o->view,
                    "shaded | normal | tiles | bricks | tiles+bricks (default: the scene's, else "
                    "shaded)");
    cmd->add_option("--effects", o->effects,
                    "Comma list replacing the scene's: phong,shadows,depth_cue (lambertian is "
                    "always on), mip, or none");
    cmd->add_option("--isovalue", o->isovalues, "Isovalue(s), comma separated (replace the scene's)")
        ->delimiter(',');
    cmd->add_option("--eye", o->eye, "Camera position x,y,z (world units)")->delimiter(',');
    cmd->add_option("--target", o->target, "Camera target x,y,z")->delimiter(',');
    cmd->add_option("--up", o->up, "Camera up vector x,y,z")->delimiter(',');
    auto* fov = cmd->add_option("--fov", o->fov, "Vertical field of view in degrees");
    cmd->add_option("--projection", o->projection, "perspective | orthographic");
    cmd->add_flag("--exr", o->exr,
                  "Also write an OpenEXR file (next to the output, .exr) with depth (Z), normal "
                  "(N.X, N.Y, N.Z) and mask channels");
    cmd->add_flag("--no-macrocells", o->noMacrocells,
                  "Walk every cell (the plain ray caster baseline)");
    cmd->add_option("--repeat", o->repeat, "Render the frame N times and report the median")
        ->check(CLI::Range(1, 100000));
    deprecateAlias(cmd->add_option("--frames", o->repeat)->check(CLI::Range(1, 100000)), "render",
                   "--repeat");
    cmd->add_flag("-q,--quiet", o->cluster.quiet, "Cluster runs: less logging");
    addClusterOnlyOptions(cmd, o->cluster);
    auto* threads = cmd->get_option("--threads");
    cmd->footer(
        render::sceneFileHelp() + "\n\n" + kRenderOutputHelp + "\n\n" +
        "Over a cluster (vmdsm launch --nodes N -- render ..., mpirun, --hostfile): rank 0 "
        "supervises and writes the image, the other ranks own the volume's bricks (--dsm "
        "page|object|replicated) and render; --threads is then per worker. Example: vmdsm launch "
        "--nodes 3 -- render scene.json -o out.png --dsm page");
    cmd->callback([o, fov, threads, &exitCode] {
        o->fovGiven = fov->count() > 0;
        o->threadsGiven = threads->count() > 0;
        exitCode = runRender(*o);
    });
}

}  // namespace vmdsm::app
