// Performance of the single-node renderer (docs/performance.md): frames per
// second at 512×512 with the macrocell hierarchy against a plain fixed-step ray caster built from
// the same code, and the cost of each effect relative to Lambertian, all measured in the same run.
//
// Variants (same camera, light, isovalue; voxels through PointerAccess, the replicated/page-DSM
// path):
//   lambertian            the renderer's defaults: macrocells on, method exact (double)
//   exact/no-mc           the same intersection, every cell walked (FrameSpec::useMacrocells off)
//   sampled/mc            fixed step dt = --dt voxels with macrocell skipping
//   sampled/no-mc         fixed step dt, every cell walked: the plain ray caster (the baseline)
//   phong, shadows, depthcue, all3   Lambertian plus the effect(s), macrocells, exact
//   mip, mip/no-mc        maximum intensity projection with and without macrocell skipping
//   smooth-normals        lambertian with Normals::kSmooth (central differences interpolated)
//   dvr, dvr/preint       direct volume rendering at step --dt, sampled and pre-integrated,
//                         through a grayscale ramp (--dvr-ramp), early termination at 0.99
//   packets               lambertian through the packet path (FrameSpec::packets); its
//                         vs_lambertian is packet time / scalar time, and its image is checked
//                         bitwise against lambertian's. Scalar vs packets alone: --only packets
//
// Each repetition renders every variant once (round-robin, after one untimed warm-up round whose
// first frame is reported as the cold frame): (a) on the calling thread, timing that thread's CPU
// time, which a loaded machine does not inflate, and (b) with --threads > 0, on a
// RenderThreadPool of that many threads through renderFrame, timing wall time. Medians of
// --repeat. Counters per ray prove where the time goes (cells visited, voxel reads, shadow rays).
// With --save-images DIR each variant's image is written as DIR/<scene>-<variant>.exr and as raw
// float32 RGB rows from the top (.rgbf32, for bench/render/vtk_compare.py), and the DVR variants
// are compared (RMSE, max) against a pre-integrated render at --dvr-reference-step.
//
//   build/h-bench/bench/render_perf_bench --scene ../shared/datasets/bonsai_ct_uint8/bonsai.nii.gz@40
//       --scene build/h-bench/data/rm512.vmdsm@127.5 --csv docs/performance.csv  (one line)
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench_common.h"
#include "bench_volume.h"
#include "render/image_io.h"
#include "render/tile_renderer.h"
#include "render/transfer_function.h"

using namespace vmdsm;
using namespace vmdsm::render;

namespace {

struct Variant {
    std::string name;
    Method method;
    bool macrocells = true;
    Mode mode = Mode::kIsosurface;
    Effects effects = effect::kNone;
    bool packets = false;  // FrameSpec::packets (the packet path; compared with lambertian)
    bool preintegrated = false;  // DVR only
    Normals normals = Normals::kCell;
};

// Root-mean-square and maximum difference over every pixel's RGB.
std::pair<double, double> imageError(const Framebuffer& a, const Framebuffer& b) {
    double sum = 0, mx = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x)
            for (int c = 0; c < 3; ++c) {
                const double d = std::fabs(double(a.at(x, y).rgb[c]) - double(b.at(x, y).rgb[c]));
                sum += d * d;
                mx = std::max(mx, d);
            }
    return {std::sqrt(sum / (3.0 * double(a.width()) * double(a.height()))), mx};
}

bool writeRawRgb(const Framebuffer& fb, const std::string& path) {
    std::ofstream f(path, std::ios::binary);
    for (int y = 0; y < fb.height(); ++y)
        for (int x = 0; x < fb.width(); ++x)
            f.write(reinterpret_cast<const char*>(fb.at(x, y).rgb), 3 * sizeof(float));
    return bool(f);
}

struct Result_ {
    std::vector<double> cpu, wall, pool;
    RenderCounters counters;
    double coldWall = 0;
};

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Frames per second of the single-node renderer: macrocells against a plain ray "
                 "caster, and the cost of each effect"};
    std::vector<std::string> scenes, only;
    int width = 512, height = 512, repeat = 3;
    unsigned threads = 2;
    double dt = 0.5;
    std::string csvPath, cacheDir = "build/h-bench/data", imageDir;
    std::vector<double> dvrRamp;
    double dvrReferenceStep = 0.05;
    std::vector<double> from{-0.8, 0.55, 0.45};
    app.add_option("--scene", scenes, "VOLUME[@ISO], repeatable")->required();
    app.add_option("--only", only, "Run only these variants (names as printed)");
    app.add_option("--width", width)->capture_default_str();
    app.add_option("--height", height)->capture_default_str();
    app.add_option("--repeat", repeat, "Timed rounds (median)")->capture_default_str();
    app.add_option("--threads", threads, "Pool threads for the wall-clock frames (0: none)")
        ->capture_default_str();
    app.add_option("--dt", dt, "Step of the fixed-step variants, voxels")->capture_default_str();
    app.add_option("--from", from, "Camera direction from the volume centre")->expected(3);
    app.add_option("--csv", csvPath, "Append the results as CSV (header written if new)");
    app.add_option("--dvr-ramp", dvrRamp,
                   "DVR transfer function: opacity 0 at value LO rising linearly to A at HI, "
                   "grayscale over [LO, HI] (default: the isovalue, the data maximum, 0.2)")
        ->expected(3);
    app.add_option("--dvr-reference-step", dvrReferenceStep,
                   "Step of the pre-integrated DVR reference for --save-images")
        ->capture_default_str();
    app.add_option("--save-images", imageDir, "Write every variant's image into this directory");
    app.add_option("--cache", cacheDir, "Where imported volumes are bricked")->capture_default_str();
    CLI11_PARSE(app, argc, argv);

    std::vector<Variant> variants = {
        {"lambertian", Method::exact(), true},
        {"exact/no-mc", Method::exact(), false},
        {"sampled/mc", Method::sampled(dt), true},
        {"sampled/no-mc", Method::sampled(dt), false},
        {"phong", Method::exact(), true, Mode::kIsosurface, effect::kPhong},
        {"shadows", Method::exact(), true, Mode::kIsosurface, effect::kShadows},
        {"depthcue", Method::exact(), true, Mode::kIsosurface, effect::kDepthCue},
        {"all3", Method::exact(), true, Mode::kIsosurface, effect::kAllSurface},
        {"mip", Method::exact(), true, Mode::kMip},
        {"mip/no-mc", Method::exact(), false, Mode::kMip},
        {"packets", Method::exact(), true, Mode::kIsosurface, effect::kNone, true},
        {"smooth-normals", Method::exact(), true, Mode::kIsosurface, effect::kNone, false, false,
         Normals::kSmooth},
        {"dvr", Method::exact(), true, Mode::kDvr},
        {"dvr/preint", Method::exact(), true, Mode::kDvr, effect::kNone, false, true},
    };
    if (!only.empty()) {
        std::vector<Variant> keep;
        for (const Variant& v : variants)
            if (v.name == "lambertian" || std::find(only.begin(), only.end(), v.name) != only.end())
                keep.push_back(v);
        variants = keep;
    }

    RenderThreadPool pool("perf");
    if (threads > 0) {
        if (Status st = pool.start(threads); !st.ok()) {
            std::fprintf(stderr, "render_perf_bench: %s\n", st.error().message.c_str());
            return 1;
        }
    }
    const bool csvNew = !csvPath.empty() && !std::ifstream(csvPath).good();
    std::ofstream csv;
    if (!csvPath.empty()) {
        csv.open(csvPath, std::ios::app);
        if (csvNew)
            csv << "scene,dims,isovalue,variant,method,macrocells,effects,width,height,cpu_ms,"
                   "fps_1thread_cpu,wall_ms_1thread,pool_threads,pool_wall_ms,pool_fps,"
                   "vs_baseline,vs_lambertian,cold_first_frame_ms,cells_per_ray,"
                   "voxel_reads_per_ray,macrocells_per_ray,shadow_rays,hits,load_avg\n";
    }

    for (const std::string& sceneArg : scenes) {
        std::string volSpec = sceneArg;
        std::optional<double> isoArg;
        if (size_t at = sceneArg.rfind('@'); at != std::string::npos) {
            volSpec = sceneArg.substr(0, at);
            isoArg = std::stod(sceneArg.substr(at + 1));
        }
        auto loaded = bench::BenchVolume::load(volSpec, cacheDir, 2);
        if (!loaded.ok()) {
            std::fprintf(stderr, "render_perf_bench: %s\n", loaded.message().c_str());
            return 1;
        }
        const bench::BenchVolume& vol = **loaded;
        const double iso = isoArg.value_or(vol.defaultIso);
        const volume::Dims3 dims = vol.layout->dims();
        char dimsText[64];
        std::snprintf(dimsText, sizeof dimsText, "%llux%llux%llu", (unsigned long long)dims[0],
                      (unsigned long long)dims[1], (unsigned long long)dims[2]);

        VolumeView view;
        view.grid = &vol.macrocells();
        view.brickEdge = vol.layout->brickEdge();
        view.valueMin = vol.valueMin;
        view.valueMax = vol.valueMax;
        FrameSpec base;
        base.width = width;
        base.height = height;
        base.camera = bench::frameVolume(dims, Vec3(from[0], from[1], from[2]));
        base.surfaces = {Surface{iso}};
        Light sun;
        sun.direction = Vec3(-0.3, -0.8, -0.6) - Vec3(from[0], from[1], from[2]);  // travels
        base.lights = {sun};

        {
            const double lo = dvrRamp.empty() ? iso : dvrRamp[0];
            const double hi = dvrRamp.empty() ? vol.valueMax : dvrRamp[1];
            const double a = dvrRamp.empty() ? 0.2 : dvrRamp[2];
            auto tf = TransferFunction::fromPoints({{0, Vec3(0.0), 0}, {1, Vec3(1.0), a}},
                                                   "--dvr-ramp");
            if (!tf.ok()) {
                std::fprintf(stderr, "render_perf_bench: %s\n", tf.message().c_str());
                return 1;
            }
            base.dvr.transfer = std::make_shared<const TransferFunction>(std::move(*tf));
            base.dvr.lo = lo;
            base.dvr.hi = hi;
            base.dvr.step = dt;
        }
        std::vector<FrameContext> frames;
        for (const Variant& v : variants) {
            FrameSpec s = base;
            s.dvr.preintegrated = v.preintegrated;
            s.normals = v.normals;
            s.method = v.method;
            s.useMacrocells = v.macrocells;
            s.mode = v.mode;
            s.effects = v.effects;
            s.packets = v.packets;
            auto fc = FrameContext::create(s, view);
            if (!fc.ok()) {
                std::fprintf(stderr, "render_perf_bench: %s: %s\n", v.name.c_str(), fc.message().c_str());
                return 1;
            }
            frames.push_back(*fc);
        }
        const std::string loadStart = bench::loadAverage();
        std::printf("# %s %s %s iso %g, %dx%d, load %.1f s; load average %s\n", vol.name.c_str(),
                    dimsText, std::string(volume::voxelTypeName(vol.type())).c_str(), iso, width,
                    height, vol.loadSeconds, loadStart.c_str());
        std::fflush(stdout);

        std::vector<Result_> res(variants.size());
        Framebuffer fb(width, height);
        for (int rep = 0; rep < repeat + 1; ++rep) {
            for (size_t i = 0; i < variants.size(); ++i) {
                const bench::FrameTime ft = vol.withAccess(
                    [&](auto access) { return bench::renderOnThisThread(frames[i], access, fb); });
                double poolWall = 0;
                if (threads > 0) {
                    Result<FrameStats> st = vol.withAccess([&](auto access) {
                        using Acc = decltype(access);
                        return renderFrame<Acc>(pool, frames[i], [&](unsigned) { return access; }, fb);
                    });
                    if (!st.ok()) {
                        std::fprintf(stderr, "render_perf_bench: %s\n", st.message().c_str());
                        return 1;
                    }
                    poolWall = st->seconds;
                }
                if (rep == 0) {
                    res[i].coldWall = ft.wall;
                    if (i == 0) {
                        std::printf("#   first frame (cold) %.1f ms wall\n", ft.wall * 1e3);
                        std::fflush(stdout);
                    }
                    continue;
                }
                res[i].cpu.push_back(ft.cpu);
                res[i].wall.push_back(ft.wall);
                if (threads > 0) res[i].pool.push_back(poolWall);
                res[i].counters = ft.counters;
            }
        }
        const std::string loadEnd = bench::loadAverage();
        // The packet path must give the scalar path's image, bit for bit.
        for (size_t i = 0; i < variants.size(); ++i) {
            if (!variants[i].packets) continue;
            Framebuffer a(width, height), b(width, height);
            vol.withAccess([&](auto access) { return bench::renderOnThisThread(frames[0], access, a); });
            vol.withAccess([&](auto access) { return bench::renderOnThisThread(frames[i], access, b); });
            std::printf("# %s: image %s the scalar (lambertian) one\n", variants[i].name.c_str(),
                        b.identical(a) ? "bitwise identical to" : "DIFFERS FROM");
        }
        if (!imageDir.empty()) {
            FrameSpec rs = base;
            rs.mode = Mode::kDvr;
            rs.dvr.preintegrated = true;
            rs.dvr.step = dvrReferenceStep;
            rs.dvr.earlyTermination = 1;
            auto refCtx = FrameContext::create(rs, view);
            if (!refCtx.ok()) {
                std::fprintf(stderr, "render_perf_bench: reference: %s\n", refCtx.message().c_str());
                return 1;
            }
            Framebuffer ref(width, height), img(width, height);
            vol.withAccess([&](auto access) { return bench::renderOnThisThread(*refCtx, access, ref); });
            auto save = [&](const Framebuffer& image, const std::string& name) {
                std::string file = name;
                std::replace(file.begin(), file.end(), '/', '_');
                const std::string stem = imageDir + "/" + vol.name + "-" + file;
                if (Status st = writeImage(image, stem + ".exr"); !st.ok())
                    std::fprintf(stderr, "render_perf_bench: %s\n", st.error().message.c_str());
                if (!writeRawRgb(image, stem + ".rgbf32"))
                    std::fprintf(stderr, "render_perf_bench: %s.rgbf32: write failed\n", stem.c_str());
            };
            save(ref, "dvr-reference");
            for (size_t i = 0; i < variants.size(); ++i) {
                vol.withAccess([&](auto access) { return bench::renderOnThisThread(frames[i], access, img); });
                save(img, variants[i].name);
                if (variants[i].mode != Mode::kDvr) continue;
                const auto [rmse, mx] = imageError(img, ref);
                std::printf("# %s against the pre-integrated dt=%g reference: RMSE %.5f, max %.4f\n",
                            variants[i].name.c_str(), dvrReferenceStep, rmse, mx);
            }
            std::printf("# images in %s\n", imageDir.c_str());
        }
        auto idx = [&](const std::string& n) -> int {
            for (size_t i = 0; i < variants.size(); ++i)
                if (variants[i].name == n) return int(i);
            return -1;
        };
        const int iBase = idx("sampled/no-mc"), iLam = idx("lambertian");
        const double baseCpu = iBase >= 0 ? bench::median(res[size_t(iBase)].cpu) : 0;
        const double lamCpu = bench::median(res[size_t(iLam)].cpu);
        const double rays = double(width) * double(height);
        std::printf("%-14s %10s %8s %10s %8s %8s %8s %9s %9s %9s %10s\n", "variant", "cpu ms",
                    "fps(1t)", "pool ms", "fps", "vs base", "vs lamb", "cells/ray", "reads/ray",
                    "mc/ray", "shadowrays");
        for (size_t i = 0; i < variants.size(); ++i) {
            const Variant& v = variants[i];
            const Result_& r = res[i];
            const double cpu = bench::median(r.cpu), wall = bench::median(r.wall);
            const double pw = threads > 0 ? bench::median(r.pool) : 0;
            const RenderCounters& c = r.counters;
            const double vsBase = baseCpu > 0 ? baseCpu / cpu : 0;  // speed-up over the baseline
            const double vsLam = cpu / lamCpu;                      // cost relative to Lambertian
            std::printf("%-14s %10.1f %8.2f %10.1f %8.2f %8.2f %8.2f %9.1f %9.1f %9.2f %10llu\n",
                        v.name.c_str(), cpu * 1e3, 1.0 / cpu, pw * 1e3, pw > 0 ? 1.0 / pw : 0.0,
                        vsBase, vsLam, double(c.cellsVisited) / rays, double(c.voxelReads) / rays,
                        double(c.macrocellsVisited) / rays, (unsigned long long)c.shadowRays);
            if (csv.is_open()) {
                char buf[1024];
                std::snprintf(buf, sizeof buf,
                              "%s,%s,%g,%s,%s,%d,%s,%d,%d,%.2f,%.3f,%.2f,%u,%.2f,%.3f,%.3f,%.3f,%.1f,"
                              "%.2f,%.2f,%.3f,%llu,%llu,\"%s | %s\"\n",
                              vol.name.c_str(), dimsText, iso, v.name.c_str(), v.method.name().c_str(),
                              int(v.macrocells),
                              v.mode == Mode::kMip ? "mip" : v.mode == Mode::kDvr ? "dvr" : effectsName(v.effects).c_str(), width,
                              height, cpu * 1e3, 1.0 / cpu, wall * 1e3, threads, pw * 1e3,
                              pw > 0 ? 1.0 / pw : 0.0, vsBase, vsLam, r.coldWall * 1e3,
                              double(c.cellsVisited) / rays, double(c.voxelReads) / rays,
                              double(c.macrocellsVisited) / rays, (unsigned long long)c.shadowRays,
                              (unsigned long long)c.hits, loadStart.c_str(), loadEnd.c_str());
                csv << buf;
                csv.flush();
            }
        }
        std::printf("# load average at end: %s\n", loadEnd.c_str());
        std::fflush(stdout);
    }
    return 0;
}
