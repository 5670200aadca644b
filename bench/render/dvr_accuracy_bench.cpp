// Accuracy against time of direct volume rendering (docs/accuracy.md, "DVR").
//
// For each case (a volume and a transfer function) it renders a DVR frame per method — point
// samples (dvr.method sampled) and pre-integrated segments (preintegrated), each at several
// steps dt — with the real renderer (one TileRenderer over every tile on the calling thread, as
// each thread of renderFrame does), --repeat times after a warm-up, the methods interleaved
// round-robin so a change of machine load hits all alike, and reports the median CPU ms per frame
// and the time relative to sampling at dt = 0.5 in the same run. Each image is compared with a
// converged reference rendered by the same code at a very small step (--ref-dt, pre-integrated,
// double precision throughout): per-pixel RMSE and the maximum error over the colour channels
// (display values 0..1). The sampled method at the reference step is reported too: its distance
// to the reference says how converged the reference is. Early termination is off (1) in every
// frame, so the errors are the discretisation's alone.
//
//   bash examples/brick.sh build/bench-data        # the shared data sets, bricked once
//   build/release/bench/dvr_accuracy_bench --data build/bench-data --csv docs/accuracy-dvr.csv
//   build/release/bench/dvr_accuracy_bench --data build/bench-data --case bonsai-spike --width 128
//
// Cases (DATA/NAME.vmdsm as examples/brick.sh writes them):
//   bonsai-smooth   CT, uint8, a smooth ramp of opacity and colour
//   bonsai-spike    CT, uint8, an opacity spike 0.4 % of the window wide (a thin shell)
//   bonsai-opaque   CT, uint8, saturating: opacity 1 over the upper 60 % of the window
//   headsq-int16    CT, int16, skin and bone
//   betagal-float   cryo-EM, float32, a narrow band around the density threshold
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench_common.h"
#include "bench_volume.h"
#include "render/tile_renderer.h"

using namespace vmdsm;
using namespace vmdsm::render;

namespace {

struct Case {
    std::string name, volume;
    std::vector<TfPoint> points;  // colour and opacity over the window
    double lo = 0, hi = -1;       // window; hi < lo: the data range
};

std::vector<TfPoint> pts(std::initializer_list<std::array<double, 5>> list) {
    std::vector<TfPoint> v;
    for (const auto& p : list) v.push_back({p[0], Vec3(p[1], p[2], p[3]), p[4]});
    return v;
}

std::vector<Case> allCases(const std::string& data) {
    const std::string bonsai = data + "/bonsai.vmdsm";
    return {
        {"bonsai-smooth", bonsai,
         pts({{0, 0, 0, 0, 0}, {0.15, 0.3, 0.2, 0.1, 0}, {0.25, 0.6, 0.45, 0.2, 0.04},
              {0.5, 0.35, 0.6, 0.2, 0.3}, {1, 1, 1, 0.9, 0.9}})},
        {"bonsai-spike", bonsai,
         pts({{0, 0.9, 0.8, 0.6, 0}, {0.298, 0.9, 0.8, 0.6, 0}, {0.3, 0.9, 0.8, 0.6, 0.8},
              {0.302, 0.9, 0.8, 0.6, 0}, {1, 0.9, 0.8, 0.6, 0}})},
        {"bonsai-opaque", bonsai,
         pts({{0, 0.2, 0.3, 0.8, 0}, {0.2, 0.2, 0.3, 0.8, 0}, {0.4, 0.9, 0.6, 0.3, 1},
              {1, 1, 1, 1, 1}})},
        {"headsq-int16", data + "/headsq.vmdsm",
         pts({{0, 0, 0, 0, 0}, {0.25, 0.8, 0.5, 0.4, 0}, {0.3, 0.9, 0.6, 0.5, 0.08},
              {0.5, 0.9, 0.6, 0.5, 0.02}, {0.7, 1, 1, 0.9, 0.5}, {1, 1, 1, 1, 0.9}})},
        {"betagal-float", data + "/betagal.vmdsm",
         pts({{0, 0, 0, 0, 0}, {0.55, 0.2, 0.4, 0.9, 0}, {0.6, 0.3, 0.8, 0.6, 0.5},
              {0.65, 0.9, 0.9, 0.3, 0}, {1, 1, 1, 1, 0}})},
    };
}

struct Variant {
    std::string name;
    bool pre = false;
    double dt = 0.5;
};

struct Row {
    std::string kase, method;
    double dt = 0, ms = 0, rel = 0, rmse = 0, maxErr = 0, samplesPerRay = 0;
};

std::vector<float> rgbOf(const Framebuffer& fb, int w, int h) {
    std::vector<float> v;
    v.reserve(size_t(w) * size_t(h) * 3);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) v.push_back(fb.at(x, y).rgb[c]);
    return v;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"DVR accuracy against time: sampled and pre-integrated, several steps, against a "
                 "converged reference"};
    std::vector<std::string> only;
    int width = 256, height = 256, repeat = 3;
    double refDt = 0.02;
    std::string csvPath, cacheDir = "build/bench-cache", data = "build/bench-data";
    std::vector<double> dts{2, 1, 0.5, 0.25, 0.1};
    app.add_option("--case", only, "Run only these cases (names above)");
    app.add_option("--width", width)->capture_default_str();
    app.add_option("--height", height)->capture_default_str();
    app.add_option("--repeat", repeat, "Timed rounds (median)")->capture_default_str();
    app.add_option("--dt", dts, "Steps in voxels")->capture_default_str();
    app.add_option("--ref-dt", refDt, "Step of the reference")->capture_default_str();
    app.add_option("--data", data, "Where examples/brick.sh wrote the bricked data sets")
        ->capture_default_str();
    app.add_option("--cache", cacheDir, "Where imported volumes are bricked")->capture_default_str();
    app.add_option("--csv", csvPath, "Write the rows as CSV");
    CLI11_PARSE(app, argc, argv);

    std::vector<Variant> variants;
    for (double dt : dts) variants.push_back({"sampled", false, dt});
    for (double dt : dts) variants.push_back({"preintegrated", true, dt});
    const auto base05 = std::find_if(variants.begin(), variants.end(),
                                     [](const Variant& v) { return !v.pre && v.dt == 0.5; });
    std::printf("# dvr_accuracy_bench %dx%d, one render thread (CPU time), median of %d, "
                "reference: preintegrated dt %g; load average at start: %s\n",
                width, height, repeat, refDt, bench::loadAverage().c_str());
    std::printf("%-14s %-14s %5s %9s %7s %10s %10s %8s\n", "case", "method", "dt", "cpu_ms",
                "vs_s0.5", "rmse", "max_err", "samp/ray");
    std::vector<Row> rows;
    for (const Case& kase : allCases(data)) {
        if (!only.empty() && std::find(only.begin(), only.end(), kase.name) == only.end()) continue;
        auto loaded = bench::BenchVolume::load(kase.volume, cacheDir, 2);
        if (!loaded.ok()) {
            std::fprintf(stderr, "dvr_accuracy_bench: %s: %s\n", kase.name.c_str(),
                         loaded.message().c_str());
            return 1;
        }
        const bench::BenchVolume& vol = **loaded;
        VolumeView view;
        view.grid = &vol.macrocells();
        view.brickEdge = vol.layout->brickEdge();
        view.valueMin = vol.valueMin;
        view.valueMax = vol.valueMax;
        auto tf = TransferFunction::fromPoints(kase.points, kase.name);
        if (!tf.ok()) {
            std::fprintf(stderr, "dvr_accuracy_bench: %s\n", tf.message().c_str());
            return 1;
        }
        FrameSpec base;
        base.mode = Mode::kDvr;
        base.width = width;
        base.height = height;
        base.camera = bench::frameVolume(vol.layout->dims(), Vec3(-0.8, 0.55, 0.45));
        base.dvr.transfer = std::make_shared<const TransferFunction>(std::move(*tf));
        base.dvr.lo = kase.lo;
        base.dvr.hi = kase.hi;
        base.dvr.earlyTermination = 1;
        auto make = [&](bool pre, double dt) {
            FrameSpec s = base;
            s.dvr.preintegrated = pre;
            s.dvr.step = dt;
            return FrameContext::create(s, view);
        };
        auto render = [&](const FrameContext& fc, bench::FrameTime* t) {
            Framebuffer fb(width, height);
            vol.withAccess([&](auto access) {
                bench::FrameTime ft = bench::renderOnThisThread(fc, access, fb);
                if (t) *t = ft;
                return 0;
            });
            return rgbOf(fb, width, height);
        };
        auto refCtx = make(true, refDt);
        if (!refCtx.ok()) {
            std::fprintf(stderr, "dvr_accuracy_bench: reference: %s\n", refCtx.message().c_str());
            return 1;
        }
        const std::vector<float> ref = render(*refCtx, nullptr);
        auto compare = [&](const std::vector<float>& img, Row& row) {
            double se = 0, mx = 0;
            for (size_t i = 0; i < img.size(); i += 3) {
                double pe = 0;
                for (int c = 0; c < 3; ++c) {
                    const double d = double(img[i + c]) - double(ref[i + c]);
                    pe += d * d;
                    mx = std::max(mx, std::abs(d));
                }
                se += pe / 3;
            }
            row.rmse = std::sqrt(se / double(img.size() / 3));
            row.maxErr = mx;
        };
        // The sampled method at the reference step: how far the reference is from converged.
        {
            auto c = make(false, refDt);
            Row r{kase.name, "sampled (ref)", refDt};
            compare(render(*c, nullptr), r);
            std::printf("%-14s %-14s %5g %9s %7s %10.2e %10.2e %8s\n", r.kase.c_str(),
                        r.method.c_str(), r.dt, "-", "-", r.rmse, r.maxErr, "-");
            rows.push_back(r);
        }
        std::vector<FrameContext> ctx;
        for (const Variant& v : variants) {
            auto c = make(v.pre, v.dt);
            if (!c.ok()) {
                std::fprintf(stderr, "dvr_accuracy_bench: %s: %s\n", v.name.c_str(), c.message().c_str());
                return 1;
            }
            ctx.push_back(*c);
        }
        std::vector<std::vector<double>> cpu(variants.size());
        std::vector<std::vector<float>> images(variants.size());
        std::vector<RenderCounters> counters(variants.size());
        for (int round = -1; round < repeat; ++round)
            for (size_t i = 0; i < variants.size(); ++i) {
                bench::FrameTime t;
                images[i] = render(ctx[i], &t);
                counters[i] = t.counters;
                if (round >= 0) cpu[i].push_back(t.cpu);
            }
        const double baseMs = bench::median(cpu[size_t(base05 - variants.begin())]) * 1e3;
        for (size_t i = 0; i < variants.size(); ++i) {
            Row r{kase.name, variants[i].name, variants[i].dt};
            r.ms = bench::median(cpu[i]) * 1e3;
            r.rel = base05 != variants.end() ? r.ms / baseMs : 0;
            r.samplesPerRay = double(counters[i].samples) / double(std::max<uint64_t>(1, counters[i].primaryRays));
            compare(images[i], r);
            std::printf("%-14s %-14s %5g %9.1f %7.2f %10.2e %10.2e %8.1f\n", r.kase.c_str(),
                        r.method.c_str(), r.dt, r.ms, r.rel, r.rmse, r.maxErr, r.samplesPerRay);
            rows.push_back(r);
        }
        std::fflush(stdout);
    }
    if (!csvPath.empty()) {
        std::ofstream out(csvPath);
        out << "case,method,dt,cpu_ms,vs_sampled_0.5,rmse,max_err,samples_per_ray,width,height,"
               "reference_dt\n";
        for (const Row& r : rows)
            out << r.kase << ',' << r.method << ',' << r.dt << ',' << r.ms << ',' << r.rel << ','
                << r.rmse << ',' << r.maxErr << ',' << r.samplesPerRay << ',' << width << ','
                << height << ',' << refDt << '\n';
        if (!out) {
            std::fprintf(stderr, "dvr_accuracy_bench: %s: write failed\n", csvPath.c_str());
            return 1;
        }
    }
    return 0;
}
