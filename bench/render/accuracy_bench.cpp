// Accuracy against time of the cell intersection methods (docs/accuracy.md).
//
// For each scene (a volume and an isovalue) and each method (method.h) it renders a 512×512
// Lambertian frame with the real renderer (one TileRenderer over every tile on the calling
// thread, which is what each thread of renderFrame does), --repeat times after one warm-up, the
// methods interleaved round-robin so that a change of machine load hits all of them alike, and
// reports the median CPU ms per frame of that thread (wall time too, in the CSV), rays/s and the
// time relative to the baseline method (exact, double) measured in the same run. Then, per pixel, it compares the method's first hit
// (Traverser::first on the frame's primary ray: the same code the frame ran, in double) with the
// independent long-double oracle of reference_trace.h: hit-distance error in voxels (mean, 99th
// percentile and max over pixels where both hit the same sheet, i.e. within 1 voxel), % of
// pixels with a wrong hit or miss (one hits, the other misses, or both hit more than 1 voxel
// apart: another sheet), and the normal-angle error in degrees.
//
//   build/h-bench/bench/accuracy_bench --csv docs/accuracy.csv
//   build/h-bench/bench/accuracy_bench --scene sphere:128 --scene ../shared/datasets/ironprot_uint8/ironProt.vtk@100
//
// A scene is VOLUME[@ISOVALUE] (bench_volume.h); without @ the generator's isovalue (procedural)
// or the middle of the data range is used.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench_common.h"
#include "bench_volume.h"
#include "reference_trace.h"
#include "render/tile_renderer.h"

using namespace vmdsm;
using namespace vmdsm::render;

namespace {

struct Row {
    std::string scene, method;
    double iso = 0;
    double msMedian = 0, msMin = 0, wallMs = 0, raysPerSec = 0, relTime = 0;
    uint64_t pixels = 0, refHits = 0, hits = 0;
    uint64_t missed = 0, spurious = 0, otherSheet = 0;
    double wrongPct = 0;
    double errMean = 0, errP99 = 0, errMax = 0;
    double normalMeanDeg = 0, normalMaxDeg = 0;
    // The oracle's normal at ray.at(t) of the method's own hit, against the oracle's normal at the
    // true root: the part of the normal error that comes from the hit position alone.
    double normalAtHitMeanDeg = 0, normalAtHitMaxDeg = 0;
    double cellsPerRay = 0, rootItersPerRay = 0;
    uint64_t fbMismatch = 0;  // pixels whose timed-frame depth differs from the accuracy pass
    // Crossing::voxel against ray.at(Crossing::t): where the normal was evaluated vs the hit.
    double posMax = 0;
    uint64_t posOff = 0;  // hits where they differ by more than 1e-6 voxels
};

std::vector<Method> defaultMethods() {
    return {Method::exact(),      Method::exactFloat(), Method::reference(),
            Method::neubauer(1),  Method::neubauer(2),  Method::neubauer(3),
            Method::linear(),     Method::sampled(1.0), Method::sampled(0.5),
            Method::sampled(0.25), Method::sampled(0.1)};
}

double angleDeg(const double a[3], const long double b[3]) {
    // atan2(|a × b|, a · b): accurate for small angles, unlike acos.
    const long double cx = a[1] * b[2] - a[2] * b[1], cy = a[2] * b[0] - a[0] * b[2],
                      cz = a[0] * b[1] - a[1] * b[0];
    const long double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    return double(std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), dot)) * 180.0 / M_PI;
}

template <class Fn>
void parallelRows(int height, unsigned threads, Fn&& fn) {
    std::atomic<int> next{0};
    auto work = [&] {
        for (int y; (y = next.fetch_add(1)) < height;) fn(y);
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Accuracy against time of the isosurface intersection methods"};
    std::vector<std::string> scenes;
    std::vector<std::string> methodNames;
    int width = 512, height = 512, repeat = 5;
    unsigned refThreads = 2;
    int dump = 0;
    std::string csvPath, cacheDir = "build/h-bench/data";
    std::vector<double> from{0.57, 0.45, 0.68};
    app.add_option("--scene", scenes, "VOLUME[@ISO], repeatable (default: the five of docs/accuracy.md)");
    app.add_option("--method", methodNames, "Methods (default: all eleven settings)");
    app.add_option("--width", width)->capture_default_str();
    app.add_option("--height", height)->capture_default_str();
    app.add_option("--repeat", repeat, "Timed frames per method (median)")->capture_default_str();
    app.add_option("--ref-threads", refThreads, "Threads for the oracle")->capture_default_str();
    app.add_option("--from", from, "Camera direction from the volume centre")->expected(3);
    app.add_option("--dump", dump, "Print up to N pixels where exact and the oracle disagree, "
                                 "with the oracle re-run at 4096 samples per cell segment");
    app.add_option("--csv", csvPath, "Write the table as CSV");
    app.add_option("--cache", cacheDir, "Where imported volumes are bricked")->capture_default_str();
    CLI11_PARSE(app, argc, argv);

    if (scenes.empty()) {
        const std::string ds = VMDSM_DATASETS_DIR;
        scenes = {"sphere:128", "torus:128", "ml:41", ds + "/bonsai_ct_uint8/bonsai.nii.gz@40",
                  ds + "/ironprot_uint8/ironProt.vtk@100"};
    }
    std::vector<Method> methods;
    if (methodNames.empty()) {
        methods = defaultMethods();
    } else {
        for (const std::string& n : methodNames) {
            auto m = Method::parse(n);
            if (!m.ok()) {
                std::fprintf(stderr, "accuracy_bench: --method %s: %s\n", n.c_str(), m.message().c_str());
                return 2;
            }
            methods.push_back(*m);
        }
    }
    int baseline = 0;
    for (size_t i = 0; i < methods.size(); ++i)
        if (methods[i] == Method::exact()) baseline = int(i);

    std::printf("# accuracy_bench %dx%d, one render thread (CPU time), median of %d, load average at "
                "start: %s\n",
                width, height, repeat, bench::loadAverage().c_str());
    std::vector<Row> rows;
    for (const std::string& sceneArg : scenes) {
        std::string volSpec = sceneArg;
        std::optional<double> isoArg;
        if (size_t at = sceneArg.rfind('@'); at != std::string::npos) {
            volSpec = sceneArg.substr(0, at);
            isoArg = std::stod(sceneArg.substr(at + 1));
        }
        auto loaded = bench::BenchVolume::load(volSpec, cacheDir, 2);
        if (!loaded.ok()) {
            std::fprintf(stderr, "accuracy_bench: %s\n", loaded.message().c_str());
            return 1;
        }
        const bench::BenchVolume& vol = **loaded;
        const double iso = isoArg.value_or(vol.defaultIso);
        const volume::Dims3 dims = vol.layout->dims();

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

        std::vector<FrameContext> frames;
        for (const Method& m : methods) {
            FrameSpec s = base;
            s.method = m;
            auto fc = FrameContext::create(s, view);
            if (!fc.ok()) {
                std::fprintf(stderr, "accuracy_bench: %s: %s\n", m.name().c_str(), fc.message().c_str());
                return 1;
            }
            frames.push_back(*fc);
        }

        // The oracle, per pixel.
        std::vector<bench::RefHit> ref(size_t(width) * size_t(height));
        const auto r0 = std::chrono::steady_clock::now();
        vol.withAccess([&](auto access) {
            parallelRows(height, refThreads, [&](int y) {
                for (int x = 0; x < width; ++x)
                    ref[size_t(y) * width + x] =
                        bench::referenceFirstHit(access, dims, frames[0].primaryRay(x, y), iso);
            });
            return 0;
        });
        const double refSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
        uint64_t refHits = 0;
        for (const auto& r : ref) refHits += r.hit;
        std::printf("# %s (%llux%llux%llu %s) iso %g: oracle %.1f s on %u threads, %.1f%% of pixels hit\n",
                    vol.name.c_str(), (unsigned long long)dims[0], (unsigned long long)dims[1],
                    (unsigned long long)dims[2],
                    std::string(volume::voxelTypeName(vol.type())).c_str(), iso, refSeconds,
                    refThreads, 100.0 * double(refHits) / double(ref.size()));
        std::fflush(stdout);

        // Timed frames, round-robin over the methods, on this thread (CPU time and wall time).
        std::vector<std::vector<double>> times(methods.size()), walls(methods.size());
        std::vector<Framebuffer> fbs(methods.size(), Framebuffer(width, height));
        std::vector<RenderCounters> counters(methods.size());
        for (int rep = 0; rep < repeat + 1; ++rep) {
            for (size_t i = 0; i < methods.size(); ++i) {
                const bench::FrameTime ft = vol.withAccess([&](auto access) {
                    return bench::renderOnThisThread(frames[i], access, fbs[i]);
                });
                if (rep == 0) continue;  // warm-up
                times[i].push_back(ft.cpu);
                walls[i].push_back(ft.wall);
                counters[i] = ft.counters;
            }
        }

        const double baseMs = bench::median(times[size_t(baseline)]) * 1e3;
        for (size_t i = 0; i < methods.size(); ++i) {
            Row row;
            row.scene = vol.name;
            row.method = methods[i].name();
            row.iso = iso;
            row.msMedian = bench::median(times[i]) * 1e3;
            row.msMin = *std::min_element(times[i].begin(), times[i].end()) * 1e3;
            row.wallMs = bench::median(walls[i]) * 1e3;
            row.pixels = uint64_t(width) * uint64_t(height);
            row.raysPerSec = double(row.pixels) / (row.msMedian * 1e-3);
            row.relTime = row.msMedian / baseMs;
            row.refHits = refHits;
            row.cellsPerRay = double(counters[i].cellsVisited) / double(row.pixels);
            row.rootItersPerRay = double(counters[i].rootIterations) / double(row.pixels);

            std::vector<double> errs;
            double nSum = 0, nMax = 0, hSum = 0, hMax = 0;
            uint64_t nCount = 0, hCount = 0;
            std::vector<Crossing> hitsOf(row.pixels);
            std::vector<char> hitFlag(row.pixels, 0);
            vol.withAccess([&](auto access) {
                using Acc = decltype(access);
                TileRenderer<Acc> r(frames[i], access);
                for (int y = 0; y < height; ++y)
                    for (int x = 0; x < width; ++x) {
                        auto c = r.traverser().first(frames[i].primaryRay(x, y));
                        if (c) {
                            hitsOf[size_t(y) * width + x] = *c;
                            hitFlag[size_t(y) * width + x] = 1;
                        }
                    }
                return 0;
            });
            int dumped = 0;
            auto dumpPixel = [&](int x, int y, bool hit, double t) {
                const Ray ray = frames[i].primaryRay(x, y);
                const bench::RefHit& rf = ref[size_t(y) * width + x];
                const bench::RefHit fine = vol.withAccess([&](auto access) {
                    return bench::referenceFirstHit(access, dims, ray, iso, 4096);
                });
                std::printf("  pixel (%d, %d): %s %s t=%.9f | oracle(64) %s t=%.9Lf | oracle(4096) %s "
                            "t=%.9Lf\n",
                            x, y, methods[i].name().c_str(), hit ? "hit" : "miss", t,
                            rf.hit ? "hit" : "miss", rf.t, fine.hit ? "hit" : "miss", fine.t);
                if (hit) {
                    const Vec3 q = ray.at(t);
                    std::printf("    renderer hit point (%.6f, %.6f, %.6f)\n", q.x, q.y, q.z);
                }
                if (rf.hit) {
                    const Vec3 q = ray.at(double(rf.t));
                    std::printf("    oracle hit point   (%.6f, %.6f, %.6f)\n", q.x, q.y, q.z);
                }
                // f along the ray around the point in question (long double, from the corners of
                // the cell holding each sample), and that cell's corners.
                const long double tc = hit ? (long double)t : rf.t;
                vol.withAccess([&](auto access) {
                    for (int k = -5; k <= 5; ++k) {
                        const long double tk = tc + (long double)k * 2e-3L;
                        long double pnt[3] = {ray.origin.x + (long double)ray.dir.x * tk,
                                              ray.origin.y + (long double)ray.dir.y * tk,
                                              ray.origin.z + (long double)ray.dir.z * tk};
                        int64_t c[3];
                        bool in = true;
                        for (int a = 0; a < 3; ++a) {
                            in &= pnt[a] >= 0 && pnt[a] <= (long double)(dims[a] - 1);
                            c[a] = std::clamp<int64_t>(int64_t(std::floor(pnt[a])), 0,
                                                       int64_t(dims[a]) - 2);
                        }
                        volume::CellCorners cc;
                        access.loadCell(uint64_t(c[0]), uint64_t(c[1]), uint64_t(c[2]), cc);
                        long double fv = 0;
                        for (int q = 0; q < 8; ++q) {
                            long double w = 1;
                            for (int a = 0; a < 3; ++a) {
                                const long double u = std::clamp(pnt[a] - (long double)c[a], 0.0L, 1.0L);
                                w *= ((q >> (2 - a)) & 1) ? u : 1 - u;
                            }
                            fv += w * cc.v[q];
                        }
                        std::printf("    t%+.3f f=%.9Lf %s cell (%lld,%lld,%lld)", double(k) * 2e-3,
                                    fv, in ? "in " : "out", (long long)c[0], (long long)c[1],
                                    (long long)c[2]);
                        if (k == 0 || k == 1) {
                            std::printf(" corners");
                            for (int q = 0; q < 8; ++q) std::printf(" %g", double(cc.v[q]));
                        }
                        std::printf("\n");
                    }
                    return 0;
                });
            };
            for (int y = 0; y < height; ++y)
                for (int x = 0; x < width; ++x) {
                    const size_t p = size_t(y) * width + x;
                    const bench::RefHit& rf = ref[p];
                    const Pixel& px = fbs[i].at(x, y);
                    if (px.hit() != bool(hitFlag[p]) || (px.hit() && px.depth != hitsOf[p].t))
                        ++row.fbMismatch;
                    if (!hitFlag[p]) {
                        if (rf.hit && dumped < dump && methods[i] == Method::exact()) {
                            ++dumped;
                            dumpPixel(x, y, false, 0.0);
                        }
                        row.missed += rf.hit;
                        continue;
                    }
                    ++row.hits;
                    {
                        const Crossing& h = hitsOf[p];
                        const Vec3 at = frames[i].primaryRay(x, y).at(h.t);
                        const double dev = std::max({std::fabs(at.x - h.voxel.x),
                                                     std::fabs(at.y - h.voxel.y),
                                                     std::fabs(at.z - h.voxel.z)});
                        row.posMax = std::max(row.posMax, dev);
                        row.posOff += dev > 1e-6;
                    }
                    if (!rf.hit) {
                        if (dumped < dump && methods[i] == Method::exact()) {
                            ++dumped;
                            dumpPixel(x, y, true, hitsOf[p].t);
                        }
                        ++row.spurious;
                        continue;
                    }
                    const Crossing& c = hitsOf[p];
                    const double err = double(std::fabs((long double)c.t - rf.t));
                    if (err > 1.0 && dumped < dump && methods[i] == Method::exact()) {
                        ++dumped;
                        dumpPixel(x, y, true, c.t);
                    }
                    if (err > 1.0) {
                        ++row.otherSheet;
                        continue;
                    }
                    errs.push_back(err);
                    if (!rf.degenerate && !c.degenerateNormal) {
                        const double n[3] = {c.normal.x, c.normal.y, c.normal.z};
                        const double ang = angleDeg(n, rf.n);
                        nSum += ang;
                        nMax = std::max(nMax, ang);
                        ++nCount;
                    }
                    if (!rf.degenerate) {
                        const Vec3 q = frames[i].primaryRay(x, y).at(c.t);
                        const long double pq[3] = {q.x, q.y, q.z};
                        long double nq[3];
                        const bool ok = vol.withAccess([&](auto access) {
                            return bench::referenceNormalAt(access, dims, pq, nq);
                        });
                        if (ok) {
                            const double nd[3] = {double(nq[0]), double(nq[1]), double(nq[2])};
                            const double ang = angleDeg(nd, rf.n);
                            hSum += ang;
                            hMax = std::max(hMax, ang);
                            ++hCount;
                        }
                    }
                }
            row.wrongPct = 100.0 * double(row.missed + row.spurious + row.otherSheet) / double(row.pixels);
            if (!errs.empty()) {
                double s = 0;
                for (double e : errs) s += e;
                row.errMean = s / double(errs.size());
                std::sort(errs.begin(), errs.end());
                row.errMax = errs.back();
                row.errP99 = errs[std::min(errs.size() - 1, size_t(0.99 * double(errs.size())))];
            }
            row.normalMeanDeg = nCount ? nSum / double(nCount) : 0;
            row.normalMaxDeg = nMax;
            row.normalAtHitMeanDeg = hCount ? hSum / double(hCount) : 0;
            row.normalAtHitMaxDeg = hMax;
            rows.push_back(row);
            std::printf("%-10s %-14s %9.2f ms (x%5.2f) %7.2f Mrays/s  wrong %6.3f%% (miss %llu, extra %llu, "
                        "sheet %llu)  err mean %.2e p99 %.2e max %.2e  normal %.2e deg (max %.2e)  "
                        "at-hit normal %.2e (max %.2e)  cells/ray %.1f  pos-off %llu (max %.1e)%s\n",
                        row.scene.c_str(), row.method.c_str(), row.msMedian, row.relTime,
                        row.raysPerSec * 1e-6, row.wrongPct, (unsigned long long)row.missed,
                        (unsigned long long)row.spurious, (unsigned long long)row.otherSheet,
                        row.errMean, row.errP99, row.errMax, row.normalMeanDeg, row.normalMaxDeg,
                        row.normalAtHitMeanDeg, row.normalAtHitMaxDeg, row.cellsPerRay, (unsigned long long)row.posOff, row.posMax,
                        row.fbMismatch ? "  FRAME/QUERY MISMATCH" : "");
            std::fflush(stdout);
        }
    }
    std::printf("# load average at end: %s\n", bench::loadAverage().c_str());

    if (!csvPath.empty()) {
        std::ofstream csv(csvPath);
        csv << "scene,isovalue,method,cpu_ms_median,cpu_ms_min,wall_ms_median,rays_per_s,time_vs_exact,pixels,ref_hits,hits,"
               "missed,spurious,other_sheet,wrong_pct,err_mean_vox,err_p99_vox,err_max_vox,"
               "normal_mean_deg,normal_max_deg,cells_per_ray,root_iters_per_ray,frame_query_mismatch,hit_point_off,hit_point_off_max_vox,"
               "normal_at_hit_mean_deg,normal_at_hit_max_deg\n";
        char buf[1024];
        for (const Row& r : rows) {
            std::snprintf(buf, sizeof buf,
                          "%s,%g,%s,%.3f,%.3f,%.3f,%.0f,%.4f,%llu,%llu,%llu,%llu,%llu,%llu,%.4f,%.3e,%.3e,"
                          "%.3e,%.3e,%.3e,%.2f,%.3f,%llu,%llu,%.3e,%.3e,%.3e\n",
                          r.scene.c_str(), r.iso, r.method.c_str(), r.msMedian, r.msMin, r.wallMs,
                          r.raysPerSec,
                          r.relTime, (unsigned long long)r.pixels, (unsigned long long)r.refHits,
                          (unsigned long long)r.hits, (unsigned long long)r.missed,
                          (unsigned long long)r.spurious, (unsigned long long)r.otherSheet, r.wrongPct,
                          r.errMean, r.errP99, r.errMax, r.normalMeanDeg, r.normalMaxDeg,
                          r.cellsPerRay, r.rootItersPerRay, (unsigned long long)r.fbMismatch,
                          (unsigned long long)r.posOff, r.posMax, r.normalAtHitMeanDeg,
                          r.normalAtHitMaxDeg);
            csv << buf;
        }
        std::printf("# wrote %s\n", csvPath.c_str());
    }
    return 0;
}
