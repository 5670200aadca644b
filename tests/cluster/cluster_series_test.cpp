// A time series from files (vmdsm brick of several NRRDs: one bricked file per timestep and a
// manifest) over the real `vmdsm` program on a loopback cluster: a session whose frames change
// the timestep renders each frame exactly as a one-process run over that step's own file, in
// every DSM mode (page, object, replicated) and in one process, also with a worker killed in
// the first frame (the others fill its bricks from each step's file); a timestep between two
// steps shows the step before it, the CSV follows the steps rendered; `vmdsm render --timestep`
// of the series equals the step file's image, in one process and over a cluster; a series whose
// step file went missing is refused naming it. Images are compared as EXR (float RGB), exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "image_compare.h"
#include "net/event_loop.h"
#include "render/image_io.h"
#include "testutil/files.h"
#include "testutil/programs.h"
#include "volume/bricked_volume.h"

namespace {

namespace fs = std::filesystem;
using vmdsm::testutil::ProgramResult;
using vmdsm::testutil::readFile;
using vmdsm::testutil::runProgram;

class ClusterSeries : public ::testing::Test {
protected:
    void SetUp() override {
        exe_ = vmdsm::testutil::vmdsmProgram();
        if (exe_.empty()) GTEST_SKIP() << "the vmdsm program is not built next to the tests";
        if (std::string why = vmdsm::net::ioUringUnavailableReason(); !why.empty())
            GTEST_SKIP() << "io_uring unavailable: " << why;
        dir_ = vmdsm::testutil::freshTestDirectory("vmdsm-series-test");
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }
    ProgramResult run(std::vector<std::string> args, const std::string& log, int seconds = 120) {
        return runProgram(args, std::chrono::seconds(seconds), (dir_ / (log + ".log")).string());
    }
    // `launcher`: the vmdsm program, or the lost-worker tests' program (dying_worker_node.cpp)
    // for --test-die-rank, which the launcher then starts for every rank.
    std::vector<std::string> launch(int nodes, std::vector<std::string> cmd,
                                    const std::string& launcher = {}) {
        std::vector<std::string> a{launcher.empty() ? exe_ : launcher, "launch", "--nodes",
                                   std::to_string(nodes), "--timeout", "100"};
        if (!launcher.empty()) a.push_back("--keep-going");
        a.push_back("--");
        a.insert(a.end(), cmd.begin() + 1, cmd.end());
        return a;
    }
    // Three timesteps of the RM-like volume (vmdsm gen rm --timestep T), written out as NRRD
    // files and bricked back as one series: rm.vmdsm with rm.t0000/.t0135/.t0270.vmdsm.
    void makeSeries() {
        for (int t : kSteps) {
            const std::string g = (dir_ / ("g" + std::to_string(t) + ".vmdsm")).string();
            auto r = run({exe_, "gen", "rm", "--cube", "40", "--timestep", std::to_string(t), "-o",
                          g, "--quiet"}, "gen");
            ASSERT_EQ(r.status, 0) << r.output;
            auto v = vmdsm::volume::BrickedVolume::open(g);
            ASSERT_TRUE(v.ok()) << v.message();
            const auto d = v->header().dims;
            std::string nrrd = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: " +
                               std::to_string(d[0]) + " " + std::to_string(d[1]) + " " +
                               std::to_string(d[2]) + "\nencoding: raw\n\n";
            for (uint64_t z = 0; z < d[2]; ++z)
                for (uint64_t y = 0; y < d[1]; ++y)
                    for (uint64_t x = 0; x < d[0]; ++x) nrrd += char(uint8_t(v->voxel(x, y, z)));
            char name[32];
            std::snprintf(name, sizeof name, "rm_%03d.nrrd", t);
            vmdsm::testutil::writeFile((dir_ / name).string(), nrrd);
        }
        auto b = run({exe_, "brick", (dir_ / "rm_%03d.nrrd").string(), "--timesteps", "0:270:135",
                      "-o", (dir_ / "rm.vmdsm").string(), "--quiet"}, "brick");
        ASSERT_EQ(b.status, 0) << b.output;
    }
    std::vector<std::string> session(const std::string& name, const std::string& dataset,
                                     const std::string& frames, std::vector<std::string> extra) {
        std::vector<std::string> a{exe_, "session", "--dataset", (dir_ / dataset).string(),
                                   "--session", (dir_ / frames).string(), "--width", "64",
                                   "--height", "48", "--tile", "8", "--frames-format", "exr",
                                   "--quiet", "--frames-dir", (dir_ / name).string(), "--csv",
                                   (dir_ / (name + ".csv")).string()};
        a.insert(a.end(), extra.begin(), extra.end());
        return a;
    }
    static vmdsm::render::Image image(const fs::path& p) {
        return vmdsm::testing::readImageOrFail(p);
    }
    // The values of one CSV column.
    std::vector<std::string> column(const std::string& csvName, const std::string& col) {
        std::istringstream csv(readFile(dir_ / csvName));
        std::vector<std::vector<std::string>> rows;
        for (std::string line; std::getline(csv, line);) {
            std::vector<std::string> v;
            for (size_t p = 0, q; p <= line.size(); p = q + 1) {
                q = std::min(line.find(',', p), line.size());
                v.push_back(line.substr(p, q - p));
            }
            rows.push_back(v);
        }
        std::vector<std::string> out;
        if (rows.empty()) return out;
        const size_t c = size_t(std::find(rows[0].begin(), rows[0].end(), col) - rows[0].begin());
        for (size_t i = 1; i < rows.size(); ++i)
            if (c < rows[i].size()) out.push_back(rows[i][c]);
        return out;
    }

    static constexpr int kSteps[3] = {0, 135, 270};
    static constexpr const char* kCamera =
        R"("camera": {"eye": [95, -60, 70], "target": [19.5, 19.5, 19.5], "up": [0, 0, 1], "fovy": 38}, "isovalue": 120)";
    std::string exe_;
    fs::path dir_;
};

TEST_F(ClusterSeries, TimestepChangesRenderEachFrameAsItsStepsFileInEveryMode) {
    makeSeries();
    {
        std::ofstream s(dir_ / "steps.jsonl");
        // 200 lies between two steps: it shows 135, the step at or before it.
        for (int t : {0, 270, 135, 200, 0}) s << "{" << kCamera << ", \"timestep\": " << t << "}\n";
        std::ofstream(dir_ / "one.jsonl") << "{" << kCamera << "}\n";
    }
    // References: one process over each step's own file, no series and no switching.
    std::vector<vmdsm::render::Image> ref;
    for (int t : kSteps) {
        char f[32];
        std::snprintf(f, sizeof f, "rm.t%04d.vmdsm", t);
        const std::string name = "ref" + std::to_string(t);
        auto r = run(session(name, f, "one.jsonl", {"--dsm", "replicated"}), name);
        ASSERT_EQ(r.status, 0) << r.output;
        ref.push_back(image(dir_ / name / "frame_0000.exr"));
        ASSERT_GT(vmdsm::testing::litValues(ref.back()), 100u) << "timestep " << t;
    }
    ASSERT_FALSE(ref[0].data == ref[2].data) << "timesteps 0 and 270 look the same";
    ASSERT_FALSE(ref[1].data == ref[2].data) << "timesteps 135 and 270 look the same";
    struct Config {
        std::string name;
        int nodes;
        std::vector<std::string> args;
    };
    for (const Config& c : std::vector<Config>{
             {"local", 1, {"--dsm", "page", "--cache-bytes", "64k"}},
             {"page", 3, {"--dsm", "page", "--cache-bytes", "64k"}},
             {"object", 3, {"--dsm", "object", "--access", "many", "--cache-bytes", "128k"}},
             {"object8", 4, {"--dsm", "object", "--access", "8", "--cache-bytes", "64k",
                             "--threads", "1"}},
             {"replicated", 3, {"--dsm", "replicated"}},
             // Rank 2 dies in frame 0: the changes run without it, the others fill its bricks
             // from each step's file when they fault on them.
             {"killed", 4, {"--dsm", "page", "--cache-bytes", "64k", "--tiles-per-task", "1",
                            "--test-die-rank", "2", "--test-die-after-tiles", "5",
                            "--fetch-timeout-ms", "3000"}}}) {
        auto cmd = session(c.name, "rm.vmdsm", "steps.jsonl", c.args);
        const bool killed = c.name == "killed";
        auto r = run(c.nodes > 1 ? launch(c.nodes, cmd, killed ? VMDSM_DYING_WORKER_NODE_PATH : "")
                                 : cmd,
                     c.name);
        ASSERT_EQ(r.status, 0) << c.name << ":\n" << r.output;
        if (killed) {
            EXPECT_NE(r.output.find("lost worker rank 2"), std::string::npos) << r.output;
        }
        EXPECT_EQ(r.output.find("note: the session asks"), std::string::npos) << r.output;
        const std::vector<size_t> want{0, 2, 1, 1, 0};
        for (size_t i = 0; i < want.size(); ++i) {
            char f[32];
            std::snprintf(f, sizeof f, "frame_%04zu.exr", i);
            EXPECT_TRUE(image(dir_ / c.name / f).data == ref[want[i]].data)
                << c.name << " frame " << i << " is not the one-process image of its step";
        }
        EXPECT_EQ(column(c.name + ".csv", "timestep"),
                  (std::vector<std::string>{"0", "270", "135", "135", "0"}))
            << c.name;
        // The run starts at the last step (--timestep 270 by default): frame 0 changes it, frame
        // 3 (200 -> 135) does not; frames 1, 2 and 4 do.
        const auto phase = column(c.name + ".csv", "timestep_s");
        ASSERT_EQ(phase.size(), 5u) << c.name;
        for (size_t i : {0u, 1u, 2u, 4u}) EXPECT_GT(std::stod(phase[i]), 0.0) << c.name << " " << i;
        EXPECT_EQ(std::stod(phase[3]), 0.0) << c.name;
    }
}

TEST_F(ClusterSeries, RenderTimestepOfASeriesEqualsItsStepFileInOneProcessAndOverACluster) {
    makeSeries();
    std::ofstream(dir_ / "scene.json") << "{" << kCamera
                                       << R"(, "image": {"width": 64, "height": 48, "tile": 8}})";
    const std::string scene = (dir_ / "scene.json").string();
    auto ref = run({exe_, "render", scene, "--dataset", (dir_ / "rm.t0135.vmdsm").string(), "-o",
                    (dir_ / "ref.exr").string()}, "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    const auto refImg = image(dir_ / "ref.exr");
    ASSERT_GT(vmdsm::testing::litValues(refImg), 100u);
    auto one = run({exe_, "render", scene, "--dataset", (dir_ / "rm.vmdsm").string(),
                    "--timestep", "150", "-o", (dir_ / "one.exr").string()}, "one");
    ASSERT_EQ(one.status, 0) << one.output;
    EXPECT_TRUE(image(dir_ / "one.exr").data == refImg.data);
    for (const char* mode : {"page", "object", "replicated"}) {
        const std::string out = (dir_ / (std::string(mode) + ".exr")).string();
        auto r = run(launch(3, {exe_, "render", scene, "--dataset", (dir_ / "rm.vmdsm").string(),
                                "--timestep", "135", "-o", out, "--dsm", mode, "--quiet"}),
                     mode);
        ASSERT_EQ(r.status, 0) << mode << ":\n" << r.output;
        EXPECT_TRUE(image(out).data == refImg.data) << mode;
    }
}

TEST_F(ClusterSeries, ASeriesWithAMissingStepFileIsRefusedNamingIt) {
    makeSeries();
    fs::remove(dir_ / "rm.t0135.vmdsm");
    std::ofstream(dir_ / "one.jsonl") << "{" << kCamera << "}\n";
    auto r = run(launch(3, session("bad", "rm.vmdsm", "one.jsonl", {"--dsm", "page"})), "bad");
    EXPECT_NE(r.status, 0);
    EXPECT_NE(r.output.find("rm.t0135.vmdsm"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("timestep 135"), std::string::npos) << r.output;
    auto info = run({exe_, "info", (dir_ / "rm.vmdsm").string()}, "info");
    EXPECT_EQ(info.status, 1);
    EXPECT_NE(info.output.find("rm.t0135.vmdsm: cannot open"), std::string::npos) << info.output;
}

}  // namespace
